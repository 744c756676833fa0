//! End-to-end tests of `heatseek query`: table and JSON output, --exclude-self, -k,
//! --distance, folders as queries, and a failing query among good ones.
//!
//! The library is built here with heatseek-ingest (6 bundled poses copied to a temp folder)
//! so the test does not depend on `heatseek index`.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use heatseek_index::IndexParams;
use heatseek_ingest::{ingest_dir, IngestOptions};

struct Lib {
    _dir: tempfile::TempDir,
    root: PathBuf,
    file: PathBuf,
}

/// A library of cat-01, cat-02, horse-01, horse-02, lion-01, lion-02 (copied to a temp dir).
fn lib() -> &'static Lib {
    static L: OnceLock<Lib> = OnceLock::new();
    L.get_or_init(|| make_lib(IndexParams::default()))
}

/// The same library in absolute time (`heatseek index --absolute-time`).
fn lib_absolute() -> &'static Lib {
    static L: OnceLock<Lib> = OnceLock::new();
    L.get_or_init(|| make_lib(IndexParams::absolute_time()))
}

fn make_lib(params: IndexParams) -> Lib {
    {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().join("poses");
        for class in ["cat", "horse", "lion"] {
            std::fs::create_dir_all(root.join(class)).unwrap();
            for n in ["01", "02"] {
                let src = heatseek_suite::fixtures().pose(class, n);
                let name = src.file_name().unwrap();
                std::fs::copy(&src, root.join(class).join(name))
                    .unwrap_or_else(|e| panic!("{}: {e}", src.display()));
            }
        }
        let opts = IngestOptions {
            params,
            ..Default::default()
        };
        let (index, _) = ingest_dir(&root, &opts).expect("ingest");
        assert_eq!(index.shapes.len(), 6);
        let file = dir.path().join("library.hsx");
        index.save(&file).unwrap();
        Lib {
            _dir: dir,
            root,
            file,
        }
    }
}

fn heatseek(args: &[&std::ffi::OsStr]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_heatseek"))
        .arg("query")
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn os(p: &Path) -> &std::ffi::OsStr {
    p.as_os_str()
}

#[test]
fn table_json_exclude_self_k_and_distance() {
    let l = lib();
    let q = l.root.join("cat/cat-02.ply");
    // Table.
    let (code, out, err) = heatseek(&[os(&l.file), os(&q)]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("rank") && out.contains("distance") && out.contains("class"),
        "{out}"
    );
    let rows: Vec<&str> = out
        .lines()
        .filter(|l| l.trim_start().starts_with(char::is_numeric))
        .collect();
    assert_eq!(rows.len(), 6, "{out}");
    // The query itself is in the library: rank 1 at distance 0 without --exclude-self.
    assert!(
        rows[0].contains("cat/cat-02.ply") && rows[0].contains("0.00000"),
        "{out}"
    );

    // JSON + exclude-self + k.
    let (code, out, err) = heatseek(&[
        os(&l.file),
        os(&q),
        "--json".as_ref(),
        "--exclude-self".as_ref(),
        "-k".as_ref(),
        "3".as_ref(),
    ]);
    assert_eq!(code, 0, "{err}");
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 1, "{out}");
    let v: serde_json::Value = serde_json::from_str(lines[0]).unwrap();
    assert_eq!(v["query"], q.display().to_string());
    let hits = v["hits"].as_array().unwrap();
    assert_eq!(hits.len(), 3);
    assert!(hits.iter().all(|h| h["path"] != "cat/cat-02.ply"));
    assert_eq!(hits[0]["rank"], 1);
    assert_eq!(hits[0]["class"], "cat", "{out}");
    for stage in [
        "load_s",
        "spectrum_s",
        "sihks_s",
        "bag_s",
        "search_s",
        "total_s",
    ] {
        assert!(
            v["timings"][stage].as_f64().is_some_and(|t| t >= 0.0),
            "{stage}: {out}"
        );
    }
    assert!(v["warnings"].as_array().unwrap().is_empty());
    let d: Vec<f64> = hits
        .iter()
        .map(|h| h["distance"].as_f64().unwrap())
        .collect();
    assert!(d.windows(2).all(|w| w[0] <= w[1]), "{d:?}");

    // Distance override.
    let (code, out, err) = heatseek(&[
        os(&l.file),
        os(&q),
        "--json".as_ref(),
        "--distance".as_ref(),
        "l2".as_ref(),
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.lines().next().unwrap()).unwrap();
    assert_eq!(v["distance"], "L2");
}

/// The fixture cat-02 and a copy of it scaled by 1e-3 (in a temporary folder).
fn cat_in_kilometres() -> (PathBuf, tempfile::TempDir, PathBuf) {
    let q = heatseek_suite::fixtures().pose("cat", "02");
    let (mut m, _) = heatseek_mesh::load(&q).unwrap();
    heatseek_mesh::transform::scale(&mut m, 1e-3);
    let dir = tempfile::tempdir().unwrap();
    let small = dir.path().join("cat-02-km.obj");
    heatseek_mesh::io::write(&small, &m, heatseek_mesh::io::Format::Obj).unwrap();
    (q, dir, small)
}

/// `heatseek query LIB FILE --json`, its first line parsed.
fn query_json(l: &Lib, f: &Path) -> serde_json::Value {
    let (code, out, err) = heatseek(&[os(&l.file), os(f), "--json".as_ref()]);
    assert_eq!(code, 0, "{err}");
    serde_json::from_str(out.lines().next().unwrap()).unwrap()
}

#[test]
fn a_query_in_other_units_needs_no_rescale_in_area_normalised_time() {
    let l = lib();
    let (q, _dir, small) = cat_in_kilometres();
    let json = |f: &Path| query_json(l, f);
    let (a, b) = (json(&q), json(&small));
    assert_eq!(b["rescale_exponent"], 0, "{b}");
    assert!(
        b["notes"].as_array().unwrap().is_empty() && b["warnings"].as_array().unwrap().is_empty()
    );
    let (ha, hb) = (a["hits"].as_array().unwrap(), b["hits"].as_array().unwrap());
    for (x, y) in ha.iter().zip(hb) {
        assert_eq!(x["path"], y["path"]);
        let d = x["distance"].as_f64().unwrap() - y["distance"].as_f64().unwrap();
        assert!(d.abs() < 1e-6, "{x} vs {y}");
    }
}

#[test]
fn a_query_in_other_units_is_rescaled_with_a_note_not_a_warning() {
    let l = lib_absolute();
    let (q, _dir, small) = cat_in_kilometres();

    // Table: one note line naming the power of two, nothing on stderr.
    let (code, out, err) = heatseek(&[os(&l.file), os(&small)]);
    assert_eq!(code, 0, "{err}");
    let notes: Vec<&str> = out.lines().filter(|l| l.starts_with("note: ")).collect();
    assert_eq!(notes.len(), 1, "{out}");
    assert!(notes[0].contains("rescaled by ×2"), "{out}");
    assert!(!err.contains("warning"), "{err}");

    // JSON: the same hits as the mesh at the library's scale, and the rescale.
    let json = |f: &Path| query_json(l, f);
    let (a, b) = (json(&q), json(&small));
    assert_eq!(a["rescale_exponent"], 0);
    assert!(a["rescaled_by"].is_null() && a["notes"].as_array().unwrap().is_empty());
    let k = b["rescale_exponent"].as_i64().unwrap();
    assert!((1e-3 * 2f64.powi(k as i32)).log2().abs() < 2.0, "{b}");
    assert_eq!(b["rescaled_by"], format!("2^{k}"));
    assert_eq!(b["notes"].as_array().unwrap().len(), 1);
    assert!(b["warnings"].as_array().unwrap().is_empty(), "{b}");
    let (ha, hb) = (a["hits"].as_array().unwrap(), b["hits"].as_array().unwrap());
    assert_eq!(ha.len(), hb.len());
    for (x, y) in ha.iter().zip(hb) {
        assert_eq!(x["path"], y["path"]);
        let (dx, dy) = (
            x["distance"].as_f64().unwrap(),
            y["distance"].as_f64().unwrap(),
        );
        assert!((dx - dy).abs() < 1e-6, "{x} vs {y}");
    }
}

#[test]
fn a_failing_query_reports_and_the_others_still_run() {
    let l = lib();
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("broken.obj");
    std::fs::write(&bad, "v 0 0 0\nv 1 0 0\nf 1 2 9\n").unwrap();
    let missing = dir.path().join("missing.off");
    let good = l.root.join("lion"); // a folder: expands to lion-01, lion-02
    let (code, out, err) = heatseek(&[
        os(&l.file),
        os(&bad),
        os(&good),
        os(&missing),
        "--json".as_ref(),
    ]);
    assert_ne!(code, 0, "a failed query must fail the run");
    println!("{out}\n{err}");
    let objs: Vec<serde_json::Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(objs.len(), 4, "{out}");
    assert_eq!(objs[0]["ok"], false);
    assert!(
        objs[0]["error"].as_str().unwrap().contains("broken.obj"),
        "{out}"
    );
    assert_eq!(objs[1]["ok"], true);
    assert_eq!(objs[2]["ok"], true);
    assert!(objs[1]["query"].as_str().unwrap().ends_with("lion-01.ply"));
    assert_eq!(objs[3]["ok"], false);
    assert!(
        err.contains("broken.obj") && err.contains("missing.off"),
        "{err}"
    );
    assert!(err.contains("2 of 4 queries failed"), "{err}");
}

#[test]
fn a_missing_library_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let (code, _, err) = heatseek(&[
        os(&dir.path().join("nope.hsx")),
        os(&dir.path().join("q.obj")),
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("nope.hsx"), "{err}");
}
