//! Routes and handlers. Each handler takes the current snapshot, calls one library
//! function (on a compute pool when it is CPU work) and answers JSON, PNG or bytes.

use std::collections::HashMap;
use std::path::{Component, Path, PathBuf};
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Instant;

use axum::body::Bytes;
use axum::extract::{DefaultBodyLimit, FromRequest, MatchedPath, Multipart, Request, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use heatseek_mesh::{Format, TriMesh};
use heatseek_query::report;
use heatseek_query::QueryError;
use serde_json::{json, Value};

use crate::compute::Refused;
use crate::library::Snapshot;
use crate::metrics::Gauges;
use crate::{page, thumbs, App};

/// Shapes per page of `/api/shapes` unless `per_page` says otherwise.
pub const PER_PAGE: usize = 48;
/// The most hits a query may ask for.
pub const MAX_K: usize = 1000;

type AppState = State<Arc<App>>;

/// The routes of the service and the page.
pub fn router(app: Arc<App>) -> Router {
    let limit = app.config.max_upload;
    Router::new()
        .route("/", get(page::index))
        .route("/app.js", get(page::app_js))
        .route("/viewer.js", get(page::viewer_js))
        .route("/style.css", get(page::style_css))
        .route("/healthz", get(healthz))
        .route("/metrics", get(metrics))
        .route("/api/library", get(library))
        .route("/api/shapes", get(shapes))
        .route("/api/shapes/{id}", get(shape))
        .route("/api/shapes/{id}/mesh", get(shape_mesh))
        .route("/api/shapes/{id}/thumbnail.png", get(thumbnail))
        .route(
            "/api/query",
            post(query).layer(DefaultBodyLimit::max(limit)),
        )
        .route(
            "/api/preview",
            post(preview).layer(DefaultBodyLimit::max(limit)),
        )
        .fallback(not_found)
        .layer(middleware::from_fn_with_state(app.clone(), track))
        .with_state(app)
}

async fn track(State(app): AppState, req: Request, next: Next) -> Response {
    let route = req
        .extensions()
        .get::<MatchedPath>()
        .map(|p| p.as_str().to_string())
        .unwrap_or_else(|| "unmatched".into());
    let t0 = Instant::now();
    let mut res = next.run(req).await;
    if app.shutting_down.load(Ordering::SeqCst) {
        res.headers_mut()
            .insert(header::CONNECTION, HeaderValue::from_static("close"));
    }
    app.metrics
        .request(&route, res.status().as_u16(), t0.elapsed().as_secs_f64());
    res
}

/// An error answer: `{"ok": false, "error": message}`.
fn error(status: StatusCode, message: impl Into<String>) -> Response {
    (status, Json(json!({"ok": false, "error": message.into()}))).into_response()
}

fn refused(app: &App, r: Refused) -> Response {
    match r {
        Refused::Busy => {
            app.metrics.refused("busy");
            let mut res = error(
                StatusCode::SERVICE_UNAVAILABLE,
                "the server is busy (every worker is computing and the queue is full); retry shortly",
            );
            res.headers_mut()
                .insert(header::RETRY_AFTER, HeaderValue::from_static("1"));
            res
        }
        Refused::Timeout => {
            app.metrics.refused("timeout");
            let secs = app.config.timeout.map(|t| t.as_secs_f64()).unwrap_or(0.0);
            let mut res = error(
                StatusCode::SERVICE_UNAVAILABLE,
                format!("the request took longer than the server's --timeout of {secs} s"),
            );
            res.headers_mut()
                .insert(header::RETRY_AFTER, HeaderValue::from_static("5"));
            res
        }
        Refused::Panicked => error(
            StatusCode::INTERNAL_SERVER_ERROR,
            "internal error while computing (a bug: please report it)",
        ),
    }
}

async fn not_found(req: Request) -> Response {
    let path = req.uri().path().to_string();
    error(StatusCode::NOT_FOUND, format!("no such route: {path}"))
}

async fn healthz(State(app): AppState) -> Response {
    let snap = app.library.snapshot();
    Json(json!({
        "ok": true,
        "shapes": snap.searcher.index().shapes.len(),
        "generation": snap.generation,
        "reload_error": app.library.last_error(),
        "shutting_down": app.shutting_down.load(Ordering::SeqCst),
    }))
    .into_response()
}

async fn metrics(State(app): AppState) -> Response {
    let snap = app.library.snapshot();
    let pools = [&app.queries, &app.assets]
        .iter()
        .map(|p| {
            let (w, q) = p.capacity();
            (p.name(), p.running(), p.waiting(), w, q)
        })
        .collect();
    let text = app.metrics.render(&Gauges {
        pools,
        library_shapes: snap.searcher.index().shapes.len(),
        library_generation: snap.generation,
    });
    (
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("text/plain; version=0.0.4; charset=utf-8"),
        )],
        text,
    )
        .into_response()
}

fn library_name(app: &App) -> String {
    app.library
        .path()
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

async fn library(State(app): AppState) -> Response {
    let snap = app.library.snapshot();
    let mut v = report::library_json(&library_name(&app), snap.searcher.index(), false);
    v["generation"] = json!(snap.generation);
    Json(v).into_response()
}

/// Parses a decimal parameter in `lo..=hi`, naming it in the error.
fn number(
    params: &HashMap<String, String>,
    name: &str,
    default: usize,
    lo: usize,
    hi: usize,
) -> Result<usize, Response> {
    match params.get(name) {
        None => Ok(default),
        Some(v) => match v.parse::<usize>() {
            Ok(n) if (lo..=hi).contains(&n) => Ok(n),
            _ => Err(error(
                StatusCode::BAD_REQUEST,
                format!("{name} must be a whole number from {lo} to {hi}, not {v:?}"),
            )),
        },
    }
}

fn params(uri: &axum::http::Uri) -> Result<HashMap<String, String>, Response> {
    let q = uri.query().unwrap_or("");
    let mut out = HashMap::new();
    for pair in q.split('&').filter(|p| !p.is_empty()) {
        let (k, v) = pair.split_once('=').unwrap_or((pair, ""));
        let (k, v) = (decode(k), decode(v));
        match (k, v) {
            (Some(k), Some(v)) => {
                out.insert(k, v);
            }
            _ => {
                return Err(error(
                    StatusCode::BAD_REQUEST,
                    "the query string is not valid percent-encoded UTF-8",
                ))
            }
        }
    }
    Ok(out)
}

/// Percent-decoding of one query-string component ('+' is a space).
fn decode(s: &str) -> Option<String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'+' => out.push(b' '),
            b'%' => {
                let h = std::str::from_utf8(b.get(i + 1..i + 3)?).ok()?;
                out.push(u8::from_str_radix(h, 16).ok()?);
                i += 2;
            }
            c => out.push(c),
        }
        i += 1;
    }
    String::from_utf8(out).ok()
}

async fn shapes(State(app): AppState, uri: axum::http::Uri) -> Response {
    let p = match params(&uri) {
        Ok(p) => p,
        Err(r) => return r,
    };
    let page = match number(&p, "page", 1, 1, usize::MAX >> 1) {
        Ok(n) => n,
        Err(r) => return r,
    };
    let per_page = match number(&p, "per_page", PER_PAGE, 1, 500) {
        Ok(n) => n,
        Err(r) => return r,
    };
    let class = p.get("class").filter(|c| !c.is_empty());
    let snap = app.library.snapshot();
    let index = snap.searcher.index();
    let chosen: Vec<_> = index
        .shapes
        .iter()
        .filter(|s| class.is_none_or(|c| &s.class == c))
        .collect();
    let total = chosen.len();
    let list: Vec<Value> = chosen
        .iter()
        .skip((page - 1).saturating_mul(per_page))
        .take(per_page)
        .map(|s| report::shape_json(index, s))
        .collect();
    Json(json!({
        "class": class,
        "page": page,
        "per_page": per_page,
        "total": total,
        "pages": total.div_ceil(per_page),
        "classes": index.class_counts().into_iter().collect::<std::collections::BTreeMap<_, _>>(),
        "shapes": list,
    }))
    .into_response()
}

/// A shape id from the URL: decimal digits only, present in the snapshot.
fn shape_id(snap: &Snapshot, raw: &str) -> Result<u32, Response> {
    let digits = !raw.is_empty() && raw.len() <= 10 && raw.bytes().all(|b| b.is_ascii_digit());
    let id = raw.parse::<u32>().ok().filter(|_| digits).ok_or_else(|| {
        error(
            StatusCode::BAD_REQUEST,
            format!("a shape id is a whole number, not {raw:?}"),
        )
    })?;
    match snap.shape(id) {
        Some(_) => Ok(id),
        None => Err(error(
            StatusCode::NOT_FOUND,
            format!("no shape with id {id} in the library"),
        )),
    }
}

async fn shape(
    State(app): AppState,
    axum::extract::Path(raw): axum::extract::Path<String>,
) -> Response {
    let snap = app.library.snapshot();
    let id = match shape_id(&snap, &raw) {
        Ok(id) => id,
        Err(r) => return r,
    };
    let Some(s) = snap.shape(id) else {
        return error(StatusCode::NOT_FOUND, format!("no shape with id {id}"));
    };
    let mut v = report::shape_json(snap.searcher.index(), s);
    v["mesh"] = json!(format!("/api/shapes/{id}/mesh"));
    v["thumbnail"] = json!(format!("/api/shapes/{id}/thumbnail.png"));
    Json(v).into_response()
}

/// `root` joined with a library-relative path (from the index, never from a client), if
/// it is a plain relative path: no root, no `..`, no `.`, no empty component.
pub(crate) fn shape_file(root: &Path, rel: &str) -> Option<PathBuf> {
    if rel.is_empty() || rel.contains('\\') || rel.contains('\0') {
        return None;
    }
    let p = Path::new(rel);
    if !p.components().all(|c| matches!(c, Component::Normal(_)))
        || rel
            .split('/')
            .any(|c| c.is_empty() || c == "." || c == "..")
    {
        return None;
    }
    Some(root.join(p))
}

/// Loads shape `id`'s mesh from the meshes folder (on the assets pool).
async fn load_shape(app: &Arc<App>, raw: &str) -> Result<(Arc<Snapshot>, u32, TriMesh), Response> {
    let snap = app.library.snapshot();
    let id = shape_id(&snap, raw)?;
    let rec = snap
        .shape(id)
        .ok_or_else(|| error(StatusCode::NOT_FOUND, "gone"))?;
    let rel = rec.path.clone();
    let file = shape_file(app.meshes(), &rel).ok_or_else(|| {
        error(
            StatusCode::INTERNAL_SERVER_ERROR,
            format!("shape {id}'s stored path {rel:?} is not a plain relative path"),
        )
    })?;
    let loaded = app
        .assets
        .run(app.config.timeout, move || heatseek_mesh::load(&file))
        .await
        .map_err(|r| refused(app, r))?;
    match loaded {
        Ok((mesh, _)) => Ok((snap, id, mesh)),
        Err(e) => Err(error(
            StatusCode::NOT_FOUND,
            format!(
                "the mesh of shape {id} ({rel}) is not available under the --meshes folder: {}",
                e.to_string()
                    .replace(&app.meshes().display().to_string(), "<meshes>")
            ),
        )),
    }
}

/// The compact mesh the page's viewer reads: "HSM1", u32 vertex count n, u32 face count
/// m, n × 3 f32 positions, m × 3 u32 vertex indices, all little-endian.
pub fn compact_mesh(mesh: &TriMesh) -> Vec<u8> {
    let mut out = Vec::with_capacity(12 + 12 * mesh.positions.len() + 12 * mesh.faces.len());
    out.extend_from_slice(b"HSM1");
    out.extend_from_slice(&(mesh.positions.len() as u32).to_le_bytes());
    out.extend_from_slice(&(mesh.faces.len() as u32).to_le_bytes());
    for p in &mesh.positions {
        for c in p {
            out.extend_from_slice(&(*c as f32).to_le_bytes());
        }
    }
    for f in &mesh.faces {
        for i in f {
            out.extend_from_slice(&i.to_le_bytes());
        }
    }
    out
}

fn octets(bytes: Vec<u8>) -> Response {
    (
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/octet-stream"),
        )],
        bytes,
    )
        .into_response()
}

async fn shape_mesh(
    State(app): AppState,
    axum::extract::Path(raw): axum::extract::Path<String>,
) -> Response {
    match load_shape(&app, &raw).await {
        Ok((_, _, mesh)) => octets(compact_mesh(&mesh)),
        Err(r) => r,
    }
}

fn is_hex(s: &str) -> bool {
    (16..=128).contains(&s.len()) && s.bytes().all(|b| b.is_ascii_hexdigit())
}

async fn thumbnail(
    State(app): AppState,
    axum::extract::Path(raw): axum::extract::Path<String>,
) -> Response {
    let snap = app.library.snapshot();
    let id = match shape_id(&snap, &raw) {
        Ok(id) => id,
        Err(r) => return r,
    };
    let hash = snap
        .shape(id)
        .map(|s| s.content_hash.clone())
        .unwrap_or_default();
    // Cached by the source file's content hash (from the library, checked to be hex).
    let cached = is_hex(&hash).then(|| app.thumbnails().join(format!("{hash}.png")));
    if let Some(p) = &cached {
        if let Ok(bytes) = std::fs::read(p) {
            return png_response(bytes);
        }
    }
    let (_, _, mesh) = match load_shape(&app, &raw).await {
        Ok(x) => x,
        Err(r) => return r,
    };
    let rendered = app
        .assets
        .run(app.config.timeout, move || thumbs::thumbnail(&mesh))
        .await;
    let bytes = match rendered {
        Ok(Ok(b)) => b,
        Ok(Err(e)) => {
            return error(
                StatusCode::INTERNAL_SERVER_ERROR,
                format!("cannot encode the thumbnail: {e}"),
            )
        }
        Err(r) => return refused(&app, r),
    };
    if let Some(p) = cached {
        // Temp file + rename: concurrent renders of one shape never leave half a PNG.
        let dir = app.thumbnails().to_path_buf();
        let tmp = dir.join(format!(".{hash}.{}.{id}.tmp", std::process::id()));
        let b = bytes.clone();
        let _ = std::fs::create_dir_all(&dir)
            .and_then(|_| std::fs::write(&tmp, &b))
            .and_then(|_| std::fs::rename(&tmp, &p))
            .inspect_err(|_| {
                let _ = std::fs::remove_file(&tmp);
            });
    }
    png_response(bytes)
}

fn png_response(bytes: Vec<u8>) -> Response {
    (
        [
            (header::CONTENT_TYPE, HeaderValue::from_static("image/png")),
            (
                header::CACHE_CONTROL,
                HeaderValue::from_static("max-age=300"),
            ),
        ],
        bytes,
    )
        .into_response()
}

/// The file name of an upload as a label only (its last component, at most 200 chars).
fn label(name: &str) -> String {
    let base = name.rsplit(['/', '\\']).next().unwrap_or(name);
    let base: String = base.chars().filter(|c| !c.is_control()).take(200).collect();
    if base.is_empty() {
        "upload".into()
    } else {
        base
    }
}

fn format_named(s: &str) -> Option<Format> {
    Format::from_extension(Path::new(&format!("x.{}", s.trim().to_ascii_lowercase())))
}

fn format_of_type(ct: &str) -> Option<Format> {
    let ct = ct
        .split(';')
        .next()
        .unwrap_or("")
        .trim()
        .to_ascii_lowercase();
    Some(match ct.as_str() {
        "model/obj" | "text/x-obj" | "application/x-tgif" => Format::Obj,
        "model/x-off" | "model/off" | "application/x-off" => Format::Off,
        "model/x-ply" | "model/ply" | "application/ply" | "application/x-ply" | "text/x-ply" => {
            Format::Ply
        }
        "model/stl"
        | "model/x.stl-binary"
        | "model/x.stl-ascii"
        | "application/sla"
        | "application/vnd.ms-pki.stl" => Format::Stl,
        // No registered type; what point-cloud tools send (not chemical/x-xyz: molecules).
        "text/x-xyz" | "application/x-xyz" | "model/x-xyz" => Format::Xyz,
        _ => return None,
    })
}

/// An uploaded mesh: its label, bytes and format.
struct Upload {
    name: String,
    data: Bytes,
    format: Format,
}

fn too_large(app: &App) -> Response {
    error(
        StatusCode::PAYLOAD_TOO_LARGE,
        format!(
            "the upload is larger than the server's limit of {} bytes (--max-upload)",
            app.config.max_upload
        ),
    )
}

/// Reads the body: raw bytes, or the first file field of a multipart form. The format
/// comes from `?format=`, else the file name (multipart, `?name=`), else the part's or
/// the request's Content-Type, else the content.
async fn upload(app: &Arc<App>, req: Request) -> Result<Upload, Response> {
    let p = params(req.uri())?;
    let explicit = match p.get("format") {
        Some(f) => Some(format_named(f).ok_or_else(|| {
            error(
                StatusCode::BAD_REQUEST,
                format!("format must be obj, off, ply or stl, not {f:?}"),
            )
        })?),
        None => None,
    };
    let headers: HeaderMap = req.headers().clone();
    let ct = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("")
        .to_string();
    let declared = headers
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    if declared.is_some_and(|n| n > app.config.max_upload as u64) {
        return Err(too_large(app));
    }
    let (name, data, part_type) = if ct.to_ascii_lowercase().starts_with("multipart/form-data") {
        let mut mp = Multipart::from_request(req, &())
            .await
            .map_err(|e| error(e.status(), format!("bad multipart form: {}", e.body_text())))?;
        let mut found = None;
        loop {
            let field = match mp.next_field().await {
                Ok(Some(f)) => f,
                Ok(None) => break,
                Err(e) if e.status() == StatusCode::PAYLOAD_TOO_LARGE => {
                    return Err(too_large(app))
                }
                Err(e) => {
                    return Err(error(
                        e.status(),
                        format!("bad multipart form: {}", e.body_text()),
                    ))
                }
            };
            if field.file_name().is_none() && field.name() != Some("mesh") {
                continue;
            }
            let name = field
                .file_name()
                .or(field.name())
                .unwrap_or("upload")
                .to_string();
            let part_type = field.content_type().map(str::to_string);
            let data = match field.bytes().await {
                Ok(d) => d,
                Err(e) if e.status() == StatusCode::PAYLOAD_TOO_LARGE => {
                    return Err(too_large(app))
                }
                Err(e) => {
                    return Err(error(
                        e.status(),
                        format!("bad multipart form: {}", e.body_text()),
                    ))
                }
            };
            found = Some((name, data, part_type));
            break;
        }
        found.ok_or_else(|| {
            error(
                StatusCode::BAD_REQUEST,
                "the form has no file field (send the mesh as field \"mesh\")",
            )
        })?
    } else {
        let data = Bytes::from_request(req, &()).await.map_err(|e| {
            if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
                too_large(app)
            } else {
                error(
                    e.status(),
                    format!("cannot read the upload: {}", e.body_text()),
                )
            }
        })?;
        let name = p.get("name").cloned().unwrap_or_else(|| "upload".into());
        (name, data, None)
    };
    if data.is_empty() {
        return Err(error(
            StatusCode::BAD_REQUEST,
            "the upload is empty: send a mesh file (OBJ, OFF, PLY or STL) or a point cloud (XYZ, or PLY/OBJ with vertices only)",
        ));
    }
    let name = label(&name);
    let format = explicit
        .or_else(|| Format::from_extension(Path::new(&name)))
        .or_else(|| part_type.as_deref().and_then(format_of_type))
        .or_else(|| format_of_type(&ct))
        .or_else(|| Format::sniff(&data))
        .ok_or_else(|| {
            error(
                StatusCode::BAD_REQUEST,
                format!("{name}: cannot tell the mesh format: name the file .obj, .off, .ply, .stl or .xyz, or pass ?format="),
            )
        })?;
    Ok(Upload { name, data, format })
}

/// [`upload`] within the server's timeout (a client that sends too slowly gets 503).
async fn read_upload(app: &Arc<App>, req: Request) -> Result<Upload, Response> {
    match app.config.timeout {
        Some(t) => match tokio::time::timeout(t, upload(app, req)).await {
            Ok(r) => r,
            Err(_) => Err(refused(app, Refused::Timeout)),
        },
        None => upload(app, req).await,
    }
}

async fn query(State(app): AppState, req: Request) -> Response {
    let p = match params(req.uri()) {
        Ok(p) => p,
        Err(r) => return r,
    };
    let k = match number(&p, "k", 10, 1, MAX_K) {
        Ok(k) => k,
        Err(r) => return r,
    };
    // A place in the queue before the upload is read: at most workers + queue uploads
    // are in memory at once, and the deadline covers reading it too.
    let ticket = match app.queries.admit() {
        Ok(t) => t,
        Err(r) => return refused(&app, r),
    };
    let up = match read_upload(&app, req).await {
        Ok(u) => u,
        Err(r) => return r,
    };
    let snap = app.library.snapshot();
    let name = up.name.clone();
    let answer = ticket
        .run(app.config.timeout, move || {
            snap.searcher.search_bytes(&up.data, up.format, &up.name, k)
        })
        .await;
    match answer {
        Ok(Ok(r)) => {
            app.metrics.query(&r.timings);
            Json(report::query_json(&name, &r)).into_response()
        }
        Ok(Err(e)) => {
            let status = match e {
                QueryError::Mesh(_) | QueryError::Index(_) => StatusCode::BAD_REQUEST,
                _ => StatusCode::INTERNAL_SERVER_ERROR,
            };
            (
                status,
                Json(report::query_error_json(&name, &e.to_string())),
            )
                .into_response()
        }
        Err(r) => refused(&app, r),
    }
}

async fn preview(State(app): AppState, req: Request) -> Response {
    let ticket = match app.assets.admit() {
        Ok(t) => t,
        Err(r) => return refused(&app, r),
    };
    let up = match read_upload(&app, req).await {
        Ok(u) => u,
        Err(r) => return r,
    };
    let loaded = ticket
        .run(app.config.timeout, move || {
            heatseek_mesh::load_bytes(&up.data, up.format)
                .map_err(|e| e.with_path(Path::new(&up.name)).to_string())
        })
        .await;
    match loaded {
        Ok(Ok((mesh, _))) => octets(compact_mesh(&mesh)),
        Ok(Err(msg)) => error(StatusCode::BAD_REQUEST, msg),
        Err(r) => refused(&app, r),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_plain_relative_paths_are_joined() {
        let root = Path::new("/srv/lib");
        assert_eq!(
            shape_file(root, "a/b.ply"),
            Some(PathBuf::from("/srv/lib/a/b.ply"))
        );
        for bad in [
            "",
            "/etc/passwd",
            "../x.ply",
            "a/../../x",
            "a//b",
            "./a",
            "a\\..\\b",
            "a\0b",
        ] {
            assert_eq!(shape_file(root, bad), None, "{bad:?}");
        }
    }

    #[test]
    fn query_strings_decode_and_labels_are_names_only() {
        assert_eq!(decode("a%20b+c").as_deref(), Some("a b c"));
        assert_eq!(decode("%zz"), None);
        assert_eq!(decode("%e2%82"), None);
        assert_eq!(label("../../etc/passwd"), "passwd");
        assert_eq!(label("C:\\x\\cat.obj"), "cat.obj");
        assert_eq!(label(""), "upload");
        assert_eq!(format_named("PLY"), Some(Format::Ply));
        assert_eq!(format_named("exe"), None);
        assert_eq!(format_of_type("model/stl; x=y"), Some(Format::Stl));
        assert_eq!(format_named("xyz"), Some(Format::Xyz));
        assert_eq!(format_of_type("text/x-xyz"), Some(Format::Xyz));
    }

    #[test]
    fn compact_mesh_layout() {
        let m = TriMesh::new(
            vec![[0.0, 1.0, 2.0], [3.0, 4.0, 5.0], [6.0, 7.0, 8.0]],
            vec![[0, 1, 2]],
        );
        let b = compact_mesh(&m);
        assert_eq!(&b[..4], b"HSM1");
        assert_eq!(u32::from_le_bytes(b[4..8].try_into().unwrap()), 3);
        assert_eq!(u32::from_le_bytes(b[8..12].try_into().unwrap()), 1);
        assert_eq!(b.len(), 12 + 36 + 12);
        assert_eq!(
            f32::from_le_bytes(b[12 + 4 * 4..12 + 5 * 4].try_into().unwrap()),
            4.0
        );
    }
}
