//! End-to-end tests of `heatseek index|add|remove|info` on small synthetic libraries.

use std::path::Path;
use std::process::{Command, Output};

use heatseek_mesh::io::{write, Format};
use heatseek_mesh::subdivide::icosphere;
use heatseek_mesh::TriMesh;

fn heatseek(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_heatseek"))
        .args(args)
        .output()
        .expect("run heatseek")
}

fn text(o: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn ellipsoid(a: f64, b: f64, c: f64) -> TriMesh {
    let mut m = icosphere(2);
    for p in m.positions.iter_mut() {
        *p = [p[0] * a, p[1] * b, p[2] * c];
    }
    m
}

/// "round/" and "long/" with three shapes each.
fn library(dir: &Path) {
    for (class, ax) in [("round", (1.0, 1.0, 0.9)), ("long", (3.0, 0.6, 0.5))] {
        std::fs::create_dir_all(dir.join(class)).unwrap();
        for i in 0..3 {
            let s = 1.0 + 0.1 * i as f64;
            let m = ellipsoid(ax.0 * s, ax.1, ax.2 / s);
            write(
                &dir.join(format!("{class}/{class}-{i}.obj")),
                &m,
                Format::Obj,
            )
            .unwrap();
        }
    }
}

fn p(x: &Path) -> &str {
    x.to_str().unwrap()
}

#[test]
fn index_info_add_remove_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let lib = dir.path().join("lib");
    library(&lib);
    let out = dir.path().join("lib.hsx");

    let o = heatseek(&["index", p(&lib), "-o", p(&out), "--jobs", "2", "--json"]);
    assert!(o.status.success(), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON summary");
    assert_eq!(v["shapes"], 6);
    assert_eq!(v["classes"]["round"], 3);
    assert_eq!(v["summary"]["indexed"], 6);
    assert_eq!(v["summary"]["window_source"], "area-normalised");
    assert!(
        dir.path().join("lib.hsx.cache").is_dir(),
        "default cache beside the index"
    );
    let original = std::fs::read(&out).unwrap();

    // Same collection, one job, separate process: byte-identical (cache hits).
    let out1 = dir.path().join("one.hsx");
    let o = heatseek(&[
        "index",
        p(&lib),
        "-o",
        p(&out1),
        "--jobs",
        "1",
        "--quiet",
        "--cache",
        p(&dir.path().join("lib.hsx.cache")),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("0 computed, 6 from cache"),
        "{}",
        text(&o)
    );
    assert!(
        std::fs::read(&out1).unwrap() == original,
        "jobs 1 vs 2 differ"
    );

    let o = heatseek(&["info", p(&out)]);
    assert!(o.status.success(), "{}", text(&o));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("shapes       6 in 2 class(es)"), "{s}");
    assert!(
        s.contains("48 words in 8 dimensions (each standardised)"),
        "{s}"
    );
    assert!(s.contains("      3  long"), "{s}");
    assert!(s.contains("(format version 10)"), "{s}");
    assert!(
        s.contains("and 4 plane views, 30% cut away by a plane"),
        "{s}"
    );
    // A format-8 file (no plane views) is read and named as what it is.
    let old = dir.path().join("old.hsx");
    let index = heatseek_index::Index::open(&out).unwrap();
    let bytes = heatseek_index::legacy::encode_before_planes(&index).unwrap();
    std::fs::write(&old, bytes).unwrap();
    let o = heatseek(&["info", p(&old)]);
    assert!(o.status.success(), "{}", text(&o));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(
        s.contains("(format version 8; rebuilding writes 10)"),
        "{s}"
    );
    let o = heatseek(&["info", p(&old), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["format_version"], 8);

    // add a shape from outside the library with an explicit class, then remove it.
    let extra = dir.path().join("extra.off");
    write(&extra, &ellipsoid(2.0, 1.0, 1.0), Format::Off).unwrap();
    let o = heatseek(&[
        "add",
        p(&out),
        p(&extra),
        "--root",
        p(dir.path()),
        "--class",
        "egg",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let o = heatseek(&["info", p(&out), "--json", "--shapes"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["shapes"], 7);
    assert_eq!(v["classes"]["egg"], 1);
    let added = v["shape_list"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["path"] == "extra.off")
        .expect("added shape listed");
    assert_eq!(added["id"], 6);

    let o = heatseek(&["remove", p(&out), "extra.off"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        std::fs::read(&out).unwrap() == original,
        "add then remove must restore the file byte for byte"
    );
    let o = heatseek(&["remove", p(&out), "not/there.obj"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not/there.obj"));
}

#[test]
fn broken_files_are_listed_and_strict_fails() {
    let dir = tempfile::tempdir().unwrap();
    let lib = dir.path().join("lib");
    library(&lib);
    std::fs::write(lib.join("round/bad.obj"), "v 0 0 0\nv 1 0 x\nf 1 2 3\n").unwrap();
    std::fs::write(lib.join("long/empty.stl"), "").unwrap();
    let out = dir.path().join("lib.hsx");
    let o = heatseek(&["index", p(&lib), "-o", p(&out), "--no-cache", "-q"]);
    assert!(o.status.success(), "{}", text(&o));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("skipped 2 file(s)"), "{s}");
    assert!(s.contains("round/bad.obj: "), "{s}");
    assert!(s.contains("long/empty.stl: "), "{s}");

    let o = heatseek(&[
        "index",
        p(&lib),
        "-o",
        p(&out),
        "--no-cache",
        "-q",
        "--strict",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(out.is_file());
    let o = heatseek(&["info", p(&out)]);
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("skipped (2):"),
        "{}",
        text(&o)
    );
}

#[test]
fn nothing_indexed_exits_non_zero_with_reasons() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("a.obj"), "v 0 0 0\n").unwrap();
    let out = dir.path().join("x.hsx");
    let o = heatseek(&["index", p(dir.path()), "-o", p(&out), "-q"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("nothing indexed") && e.contains("a.obj"), "{e}");
    assert!(!out.exists());
}

#[test]
fn overrides_are_stored_and_bad_files_are_refused_by_info() {
    let dir = tempfile::tempdir().unwrap();
    let lib = dir.path().join("lib");
    library(&lib);
    let out = dir.path().join("lib.hsx");
    let o = heatseek(&[
        "index",
        p(&lib),
        "-o",
        p(&out),
        "-q",
        "--no-cache",
        "--tau",
        "-30:12:0.25",
        "--vocab",
        "16",
        "--k",
        "40",
        "--bins",
        "4",
        "--seed",
        "7",
        "--distance",
        "tfidf",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let o = heatseek(&["info", p(&out), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let prm = &v["params"];
    assert_eq!(prm["vocab_size"], 16);
    assert_eq!(prm["seed"], 7);
    assert_eq!(prm["distance"], "TfIdf");
    assert_eq!(prm["descriptor"]["spectrum"]["k"], 40);
    assert_eq!(prm["descriptor"]["sihks"]["bins"], 4);
    assert_eq!(prm["descriptor"]["sihks"]["window"]["min"], -30.0);
    assert_eq!(prm["descriptor"]["sihks"]["window"]["max"], 12.0);
    assert_eq!(v["vocabulary"]["dim"], 4);

    let o = heatseek(&["index", p(&lib), "-o", p(&out), "--tau", "5:1"]);
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("--tau"),
        "{}",
        text(&o)
    );

    // Corrupt the file: info refuses it and says why.
    let mut b = std::fs::read(&out).unwrap();
    let n = b.len();
    b[n - 3] ^= 0x10;
    std::fs::write(&out, &b).unwrap();
    let o = heatseek(&["info", p(&out)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("checksum mismatch"),
        "{}",
        text(&o)
    );
    std::fs::write(&out, &b[..n / 2]).unwrap();
    let o = heatseek(&["info", p(&out)]);
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("truncated"),
        "{}",
        text(&o)
    );
    std::fs::write(&out, "ply\nformat ascii 1.0\n").unwrap();
    let o = heatseek(&["info", p(&out)]);
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("not a heatseek index"),
        "{}",
        text(&o)
    );
}

#[test]
fn more_bins_than_the_window_has_samples_is_a_clear_error() {
    // `--bins 100000000000` sized N × 2·bins matrices and aborted on the allocation; now
    // it is refused once the τ window is known, naming the window's samples, and no
    // library is written.
    let dir = tempfile::tempdir().unwrap();
    let lib = dir.path().join("lib");
    library(&lib);
    let out = dir.path().join("lib.hsx");
    let o = heatseek(&[
        "index",
        p(&lib),
        "-o",
        p(&out),
        "--bins",
        "100000000000",
        "-q",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("do not fit the τ window's") && e.contains("samples"),
        "{e}"
    );
    assert!(!out.exists());
}
