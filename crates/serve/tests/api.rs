//! The HTTP API against a server on an ephemeral loopback port: every route and every
//! error the service promises.

mod common;

use std::time::Duration;

use common::*;
use heatseek_query::{report, Searcher};
use heatseek_serve::client::{get, multipart, request};
use serde_json::Value;

fn json(r: &heatseek_serve::client::Response) -> Value {
    r.json()
        .unwrap_or_else(|e| panic!("not JSON ({e}): {}", r.text()))
}

fn post_file(
    addr: std::net::SocketAddr,
    path: &str,
    file: &std::path::Path,
) -> heatseek_serve::client::Response {
    let data = std::fs::read(file).unwrap();
    let name = file.file_name().unwrap().to_str().unwrap();
    let (ct, body) = multipart("mesh", name, &data);
    request(addr, "POST", path, &[("Content-Type", &ct)], &body).unwrap()
}

#[test]
fn every_read_route_answers() {
    let l = libs("serve-api");
    let s = serve(config(l, &l.a));
    let a = s.addr;
    assert!(a.ip().is_loopback());

    let h = get(a, "/healthz").unwrap();
    assert_eq!(h.status, 200);
    let hv = json(&h);
    assert_eq!(
        (hv["ok"].as_bool(), hv["shapes"].as_u64()),
        (Some(true), Some(12))
    );

    let lib = json(&get(a, "/api/library").unwrap());
    assert_eq!(lib["shapes"], 12);
    assert_eq!(
        lib["library"], "a.hsx",
        "the file name only, no server path"
    );
    assert_eq!(lib["classes"]["hand"], 3);
    // The same object `heatseek info --json` prints (plus the generation).
    let mut expected = report::library_json("a.hsx", Searcher::open(&l.a).unwrap().index(), false);
    expected["generation"] = 1.into();
    assert_eq!(lib, expected);

    let page = json(&get(a, "/api/shapes?per_page=5&page=3").unwrap());
    assert_eq!(
        (page["total"].as_u64(), page["pages"].as_u64()),
        (Some(12), Some(3))
    );
    assert_eq!(page["shapes"].as_array().unwrap().len(), 2);
    let hands = json(&get(a, "/api/shapes?class=hand").unwrap());
    let list = hands["shapes"].as_array().unwrap();
    assert_eq!(list.len(), 3);
    assert!(list.iter().all(|s| s["class"] == "hand"));
    let none = json(&get(a, "/api/shapes?class=no%20such").unwrap());
    assert_eq!(none["total"], 0);

    let id = list[0]["id"].as_u64().unwrap();
    let meta = json(&get(a, &format!("/api/shapes/{id}")).unwrap());
    assert_eq!(meta["class"], "hand");
    assert_eq!(meta["thumbnail"], format!("/api/shapes/{id}/thumbnail.png"));

    let mesh = get(a, &format!("/api/shapes/{id}/mesh")).unwrap();
    assert_eq!(mesh.status, 200);
    let b = &mesh.body;
    assert_eq!(&b[..4], b"HSM1");
    let n = u32::from_le_bytes(b[4..8].try_into().unwrap()) as u64;
    let m = u32::from_le_bytes(b[8..12].try_into().unwrap()) as u64;
    assert_eq!(
        (n, m),
        (
            meta["vertices"].as_u64().unwrap(),
            meta["faces"].as_u64().unwrap()
        )
    );
    assert_eq!(b.len() as u64, 12 + 12 * n + 12 * m);

    let t = get(a, &format!("/api/shapes/{id}/thumbnail.png")).unwrap();
    assert_eq!(
        (t.status, t.header("content-type")),
        (200, Some("image/png"))
    );
    assert_eq!(&t.body[..8], b"\x89PNG\r\n\x1a\n");
    let cached: Vec<_> = std::fs::read_dir(s.app.thumbnails()).unwrap().collect();
    assert_eq!(cached.len(), 1, "one cached thumbnail beside the library");
    let again = get(a, &format!("/api/shapes/{id}/thumbnail.png")).unwrap();
    assert_eq!(again.body, t.body);

    let page = get(a, "/").unwrap();
    assert_eq!(page.status, 200);
    let html = page.text();
    assert!(html.contains("<canvas") && html.contains("type=\"file\""));
    assert!(
        !html.contains("http://") && !html.contains("https://"),
        "no CDN"
    );
    for asset in ["/app.js", "/viewer.js", "/style.css"] {
        let r = get(a, asset).unwrap();
        assert_eq!(r.status, 200, "{asset}");
        assert!(r.body.len() > 500, "{asset}");
    }

    let missing = get(a, "/api/nothing").unwrap();
    assert_eq!(missing.status, 404);
    assert!(json(&missing)["error"]
        .as_str()
        .unwrap()
        .contains("/api/nothing"));
    assert_eq!(
        request(a, "DELETE", "/api/library", &[], &[])
            .unwrap()
            .status,
        405
    );

    let metrics = get(a, "/metrics").unwrap();
    assert_eq!(metrics.status, 200);
    let text = metrics.text();
    assert!(text.contains("heatseek_http_requests_total{route=\"/api/shapes/{id}/thumbnail.png\",status=\"200\"} 2"), "{text}");
    assert!(text.contains("heatseek_http_requests_total{route=\"unmatched\",status=\"404\"} 1"));
    assert!(text.contains("heatseek_library_shapes 12"));
    assert!(text.contains("heatseek_queue_depth{pool=\"query\"} 0"));
    s.stop().unwrap();
}

#[test]
fn a_query_answers_what_the_library_call_answers() {
    let l = libs("serve-api");
    let s = serve(config(l, &l.a));
    let q = biped_query();
    let r = post_file(s.addr, "/api/query?k=5", &q);
    assert_eq!(r.status, 200, "{}", r.text());
    let v = json(&r);
    let expected = Searcher::open(&l.a).unwrap().search_file(&q, 5).unwrap();
    let want = report::query_json("biped-02--articulation-5.ply", &expected);
    // Same keys, same hits (timings differ run to run).
    let keys = |v: &Value| v.as_object().unwrap().keys().cloned().collect::<Vec<_>>();
    assert_eq!(keys(&v), keys(&want));
    assert_eq!(v["hits"], want["hits"]);
    assert_eq!(v["query"], "biped-02--articulation-5.ply");
    assert_eq!(v["hits"][0]["class"], "biped");
    assert_eq!(v["hits"].as_array().unwrap().len(), 5);

    // Raw body: the format from ?format=, from ?name=, from Content-Type, from the bytes.
    let data = std::fs::read(&q).unwrap();
    for (path, ct) in [
        ("/api/query?k=3&format=ply", "application/octet-stream"),
        ("/api/query?k=3&name=x.ply", "application/octet-stream"),
        ("/api/query?k=3", "model/x-ply"),
        ("/api/query?k=3", "application/octet-stream"),
    ] {
        let r = request(s.addr, "POST", path, &[("Content-Type", ct)], &data).unwrap();
        assert_eq!(r.status, 200, "{path} {ct}: {}", r.text());
        assert_eq!(
            json(&r)["hits"],
            Value::Array(want["hits"].as_array().unwrap()[..3].to_vec())
        );
    }
    let metrics = get(s.addr, "/metrics").unwrap().text();
    assert!(
        metrics.contains("heatseek_query_stage_seconds_count{stage=\"spectrum\"} 5"),
        "{metrics}"
    );
}

#[test]
fn bad_requests_get_400_with_the_reason() {
    let l = libs("serve-api");
    let s = serve(config(l, &l.a));
    let a = s.addr;
    let post = |path: &str, ct: &str, body: &[u8]| {
        let r = request(a, "POST", path, &[("Content-Type", ct)], body).unwrap();
        let v = json(&r);
        (
            r.status,
            v["error"].as_str().unwrap_or_default().to_string(),
        )
    };
    let bad_off = b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n";
    let (st, msg) = post(
        "/api/query?name=broken.off",
        "application/octet-stream",
        bad_off,
    );
    assert_eq!(st, 400);
    assert_eq!(
        msg,
        "broken.off: line 6: face index 7 out of range (the file has 3 vertices)"
    );
    let (ct, body) = multipart("mesh", "broken.off", bad_off);
    let (st, msg) = post("/api/query", &ct, &body);
    assert_eq!(
        (st, msg.contains("face index 7 out of range")),
        (400, true),
        "{msg}"
    );
    let (st, msg) = post(
        "/api/preview?name=broken.off",
        "application/octet-stream",
        bad_off,
    );
    assert_eq!((st, msg.contains("line 6")), (400, true), "{msg}");

    let (st, msg) = post("/api/query", "application/octet-stream", b"");
    assert_eq!((st, msg.contains("empty")), (400, true), "{msg}");
    let (st, msg) = post(
        "/api/query",
        "application/octet-stream",
        b"\x00\x01 what is this",
    );
    assert_eq!(
        (st, msg.contains("cannot tell the mesh format")),
        (400, true),
        "{msg}"
    );
    let (st, msg) = post("/api/query?format=exe", "application/octet-stream", bad_off);
    assert_eq!(
        (st, msg.contains("obj, off, ply or stl")),
        (400, true),
        "{msg}"
    );
    for k in ["0", "abc", "1001", "-3"] {
        let (st, msg) = post(
            &format!("/api/query?k={k}"),
            "application/octet-stream",
            bad_off,
        );
        assert_eq!(
            (st, msg.starts_with("k must be")),
            (400, true),
            "k={k}: {msg}"
        );
    }
    let (st, msg) = post("/api/query?k=%zz", "application/octet-stream", bad_off);
    assert_eq!((st, msg.contains("percent-encoded")), (400, true), "{msg}");
    let (ct, _) = multipart("mesh", "x.off", b"");
    let (st, _) = post("/api/query", &ct, b"not a form at all");
    assert_eq!(st, 400);
    let (ct, body) = multipart("comment", "", b"hi");
    let body = String::from_utf8_lossy(&body).replace("; filename=\"\"", "");
    let (st, msg) = post("/api/query", &ct, body.as_bytes());
    assert_eq!((st, msg.contains("no file field")), (400, true), "{msg}");
    // A mesh that parses but has no surface to describe (one triangle with collinear
    // corners) is the client's problem too. (A single proper triangle is refined and
    // answered since coarse meshes are refined, issue 13.)
    let (st, msg) = post(
        "/api/query?name=tri.off",
        "text/plain",
        b"OFF\n3 1 0\n0 0 0\n1 0 0\n2 0 0\n3 0 1 2\n",
    );
    assert_eq!(st, 400, "{msg}");
    assert!(!msg.is_empty());

    // Shape ids: numbers only, and present.
    for (path, status) in [
        ("/api/shapes/abc", 400),
        ("/api/shapes/-1", 400),
        ("/api/shapes/1e3", 400),
        ("/api/shapes/99999", 404),
        ("/api/shapes/4294967296", 400),
        ("/api/shapes/..%2F..%2Fetc%2Fpasswd", 400),
        ("/api/shapes/..%2F..%2Fetc%2Fpasswd/mesh", 400),
        ("/api/shapes/%2Fetc%2Fpasswd/thumbnail.png", 400),
        ("/api/shapes/99999/mesh", 404),
        ("/api/shapes/99999/thumbnail.png", 404),
        ("/api/shapes?page=0", 400),
        ("/api/shapes?per_page=100000", 400),
        ("/../../etc/passwd", 404),
    ] {
        let r = get(a, path).unwrap();
        assert_eq!(r.status, status, "{path}: {}", r.text());
        assert!(json(&r)["error"].is_string(), "{path}");
    }
}

#[test]
fn a_missing_mesh_file_is_a_clear_error_not_a_crash() {
    let l = libs("serve-api");
    let mut c = config(l, &l.a);
    c.meshes = Some(std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("no-such-folder"));
    c.thumbnails =
        Some(std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("serve-api-no-thumbs"));
    let s = serve(c);
    assert!(s.app.meshes_warning().unwrap().contains("--meshes"));
    let id = json(&get(s.addr, "/api/shapes").unwrap())["shapes"][0]["id"]
        .as_u64()
        .unwrap();
    for route in ["mesh", "thumbnail.png"] {
        let r = get(s.addr, &format!("/api/shapes/{id}/{route}")).unwrap();
        assert_eq!(r.status, 404, "{}", r.text());
        let msg = json(&r)["error"].as_str().unwrap().to_string();
        assert!(
            msg.contains("not available under the --meshes folder"),
            "{msg}"
        );
        assert!(
            !msg.contains(env!("CARGO_TARGET_TMPDIR")),
            "no server path: {msg}"
        );
    }
}

#[test]
fn uploads_over_the_limit_get_413() {
    let l = libs("serve-api");
    let mut c = config(l, &l.a);
    c.max_upload = 4096;
    let s = serve(c);
    let data = std::fs::read(biped_query()).unwrap();
    assert!(data.len() > 4096);
    let r = request(s.addr, "POST", "/api/query?name=q.ply", &[], &data).unwrap();
    assert_eq!(r.status, 413, "{}", r.text());
    assert!(json(&r)["error"].as_str().unwrap().contains("4096"));
    let (ct, body) = multipart("mesh", "q.ply", &data);
    let r = request(
        s.addr,
        "POST",
        "/api/query",
        &[("Content-Type", &ct)],
        &body,
    )
    .unwrap();
    assert_eq!(r.status, 413, "{}", r.text());
    // Under the limit still works.
    let small = b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n";
    let r = request(s.addr, "POST", "/api/query?name=s.off", &[], small).unwrap();
    assert_eq!(r.status, 400);
}

#[test]
fn a_query_past_the_timeout_gets_503() {
    let l = libs("serve-api");
    let mut c = config(l, &l.a);
    c.timeout = Some(Duration::from_millis(1));
    let s = serve(c);
    let r = post_file(s.addr, "/api/query", &slow_query());
    assert_eq!(r.status, 503, "{}", r.text());
    assert!(r.header("retry-after").is_some());
    assert!(json(&r)["error"].as_str().unwrap().contains("--timeout"));
    assert!(get(s.addr, "/metrics")
        .unwrap()
        .text()
        .contains("heatseek_refused_total{reason=\"timeout\"} 1"));
}

#[test]
fn a_full_queue_gets_503_with_retry_after_and_the_rest_are_answered() {
    let l = libs("serve-api");
    let mut c = config(l, &l.a);
    c.workers = 1;
    c.queue = 1;
    let s = serve(c);
    let addr = s.addr;
    let q = slow_query();
    let barrier = std::sync::Arc::new(std::sync::Barrier::new(6));
    let threads: Vec<_> = (0..6)
        .map(|_| {
            let (q, b) = (q.clone(), barrier.clone());
            std::thread::spawn(move || {
                b.wait();
                post_file(addr, "/api/query?k=3", &q)
            })
        })
        .collect();
    let answers: Vec<_> = threads.into_iter().map(|t| t.join().unwrap()).collect();
    let ok = answers.iter().filter(|r| r.status == 200).count();
    let busy: Vec<_> = answers.iter().filter(|r| r.status == 503).collect();
    assert_eq!(ok + busy.len(), 6, "only 200 and 503");
    assert!((1..=4).contains(&ok), "{ok} answered");
    assert!(busy.len() >= 2, "{} refused", busy.len());
    for r in &busy {
        assert_eq!(r.header("retry-after"), Some("1"));
        assert!(json(r)["error"].as_str().unwrap().contains("busy"));
    }
    // The server is still responsive, and the queue drained.
    assert_eq!(get(addr, "/healthz").unwrap().status, 200);
    assert_eq!(
        post_file(addr, "/api/query?k=3", &biped_query()).status,
        200
    );
}

#[test]
fn the_library_reloads_atomically_and_a_corrupt_file_is_refused() {
    let l = libs("serve-api");
    let file = copy_of(&l.a, "serve-api-reload");
    let mut c = config(l, &file);
    c.workers = 1;
    let s = serve(c);
    let a = s.addr;
    let shapes = || {
        json(&get(a, "/healthz").unwrap())["shapes"]
            .as_u64()
            .unwrap()
    };
    assert_eq!(shapes(), 12);

    // A corrupt new file: refused, the old library kept and still answering.
    replace(&file, b"HEATSEEK but not an index");
    assert!(eventually(5.0, || !json(&get(a, "/healthz").unwrap())
        ["reload_error"]
        .is_null()));
    let h = json(&get(a, "/healthz").unwrap());
    assert_eq!(
        (h["shapes"].as_u64(), h["generation"].as_u64()),
        (Some(12), Some(1))
    );
    assert!(
        h["reload_error"].as_str().unwrap().contains("library.hsx"),
        "{h}"
    );
    assert_eq!(post_file(a, "/api/query?k=12", &biped_query()).status, 200);
    assert!(get(a, "/metrics")
        .unwrap()
        .text()
        .contains("heatseek_library_reloads_total{result=\"refused\"} 1"));

    // In flight across a swap: a slow query holds the one worker, a second waits in the
    // queue with the old snapshot; the file is replaced (B: 6 shapes) while both are in
    // flight; both answer from A; a query after the swap answers from B.
    let slow = std::thread::spawn(move || post_file(a, "/api/query?k=12", &slow_query()));
    assert!(eventually(5.0, || get(a, "/metrics")
        .unwrap()
        .text()
        .contains("heatseek_jobs_running{pool=\"query\"} 1")));
    let queued = std::thread::spawn(move || post_file(a, "/api/query?k=12", &biped_query()));
    assert!(eventually(5.0, || get(a, "/metrics")
        .unwrap()
        .text()
        .contains("heatseek_queue_depth{pool=\"query\"} 1")));
    replace(&file, &std::fs::read(&l.b).unwrap());
    assert!(eventually(5.0, || shapes() == 6), "B was not loaded");
    let (r1, r2) = (slow.join().unwrap(), queued.join().unwrap());
    assert_eq!((r1.status, r2.status), (200, 200));
    assert_eq!(
        json(&r1)["hits"].as_array().unwrap().len(),
        12,
        "running across the swap: old snapshot"
    );
    assert_eq!(
        json(&r2)["hits"].as_array().unwrap().len(),
        12,
        "queued before the swap: old snapshot"
    );
    let after = json(&post_file(a, "/api/query?k=12", &biped_query()));
    assert_eq!(after["hits"].as_array().unwrap().len(), 6, "new snapshot");
    let h = json(&get(a, "/healthz").unwrap());
    assert_eq!(
        (h["generation"].as_u64(), h["reload_error"].is_null()),
        (Some(2), true)
    );
}

#[test]
fn shutdown_finishes_the_requests_in_flight_and_refuses_new_ones() {
    let l = libs("serve-api");
    let mut c = config(l, &l.a);
    c.workers = 1;
    let s = serve(c);
    let a = s.addr;
    let inflight = std::thread::spawn(move || post_file(a, "/api/query?k=4", &slow_query()));
    assert!(eventually(5.0, || get(a, "/metrics")
        .unwrap()
        .text()
        .contains("heatseek_jobs_running{pool=\"query\"} 1")));
    s.stop().unwrap();
    let r = inflight.join().unwrap();
    assert_eq!(r.status, 200, "{}", r.text());
    assert_eq!(json(&r)["hits"].as_array().unwrap().len(), 4);
    assert!(std::net::TcpStream::connect_timeout(&a, Duration::from_millis(500)).is_err());
}

#[test]
fn the_default_address_is_loopback() {
    let c = heatseek_serve::Config::new("x.hsx");
    assert!(c.addr.ip().is_loopback());
    assert_eq!(c.addr.port(), 7878);
}

#[test]
fn point_cloud_uploads_answer_what_the_library_call_answers() {
    // A cloud sampled from the biped query, as .xyz, a vertex-only PLY and a `v`-only OBJ:
    // each upload is read by the same `heatseek_mesh::load_shape_bytes` as `heatseek query`
    // (through `Searcher::search_bytes`), so it must get the hits `search_file` gives.
    let l = libs("serve-api");
    let s = serve(config(l, &l.a));
    let (mesh, _) = heatseek_mesh::load(&biped_query()).unwrap();
    let cloud = heatseek_mesh::sample::sample_surface(&mesh, 3000, 4).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let xyz = dir.path().join("biped cloud.xyz");
    let ply = dir.path().join("biped-cloud.ply");
    let obj = dir.path().join("biped-cloud.obj");
    use heatseek_mesh::io::write_points;
    use heatseek_mesh::Format;
    write_points(&xyz, &cloud.positions, Format::Xyz).unwrap();
    write_points(&ply, &cloud.positions, Format::Ply).unwrap();
    let v: String = cloud
        .positions
        .iter()
        .map(|p| format!("v {:?} {:?} {:?}\n", p[0], p[1], p[2]))
        .collect();
    std::fs::write(&obj, v).unwrap();
    let searcher = Searcher::open(&l.a).unwrap();
    let expected = searcher.search_file(&xyz, 5).unwrap();
    assert_eq!(expected.hits[0].class, "biped", "{:?}", expected.hits);
    let want = report::query_json("biped cloud.xyz", &expected);
    for file in [&xyz, &ply, &obj] {
        let r = post_file(s.addr, "/api/query?k=5", file);
        assert_eq!(r.status, 200, "{}: {}", file.display(), r.text());
        // The same points in three formats (the OBJ's `{:?}` prints each f64 exactly).
        same_hits(
            &json(&r)["hits"],
            &want["hits"],
            &file.display().to_string(),
        );
    }
    // Raw bodies: the format from ?format=xyz and from a Content-Type.
    let data = std::fs::read(&xyz).unwrap();
    for (path, ct) in [
        ("/api/query?k=5&format=xyz", "application/octet-stream"),
        ("/api/query?k=5", "text/x-xyz"),
    ] {
        let r = request(s.addr, "POST", path, &[("Content-Type", ct)], &data).unwrap();
        assert_eq!(r.status, 200, "{path} {ct}: {}", r.text());
        same_hits(&json(&r)["hits"], &want["hits"], &format!("{path} {ct}"));
    }
    // A broken cloud is refused with the reader's own message, naming the file and line.
    let r = request(
        s.addr,
        "POST",
        "/api/query?name=bad.xyz",
        &[("Content-Type", "application/octet-stream")],
        b"0 0 0\n1 0 0\n1 2\n",
    )
    .unwrap();
    assert_eq!(r.status, 400, "{}", r.text());
    let msg = json(&r)["error"].as_str().unwrap().to_string();
    assert!(
        msg.starts_with("bad.xyz: line 3:") && msg.contains("fewer than 3 coordinates"),
        "{msg}"
    );
}

/// The same hits (paths, ids, classes, ranks) at the same distances up to the eigensolver's
/// last bits, which vary between solves of the same points (~1e-14 relative).
fn same_hits(got: &Value, want: &Value, what: &str) {
    let (g, w) = (got.as_array().unwrap(), want.as_array().unwrap());
    assert_eq!(g.len(), w.len(), "{what}: {got} vs {want}");
    for (a, b) in g.iter().zip(w) {
        for key in ["path", "shape_id", "class", "rank"] {
            assert_eq!(a[key], b[key], "{what}: {got} vs {want}");
        }
        let (da, db) = (
            a["distance"].as_f64().unwrap(),
            b["distance"].as_f64().unwrap(),
        );
        assert!(
            (da - db).abs() <= 1e-9 * db.abs().max(1.0),
            "{what}: distance {da} vs {db}"
        );
    }
}
