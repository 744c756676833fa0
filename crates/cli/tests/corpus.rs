//! The bad-input corpus (`tests/corpus/`, README there): `heatseek index` and
//! `heatseek query` over a folder of what users really have — CAD meshes of a few
//! vertices, n-gons, soups, a non-manifold fan and vertex, 1e±30 coordinates, NaN and inf,
//! out-of-range and negative indices, headers promising billions of elements, an empty
//! and an all-degenerate file, 3000 tiny tetrahedra, names with spaces and non-ASCII
//! letters, a hidden file, a symlink back up the tree, and point clouds (a good one, one
//! too small, one with a short line). No panic; every mesh file is answered exactly once
//! (indexed, or refused with its own cause); the good ones indexed.
//!
//! The symlink loop (`sub dir/loop -> ..`) and the good point cloud are made by the test
//! in its temporary copy: a committed loop makes cargo warn "File system loop found" on
//! every build of the package.

use std::path::{Path, PathBuf};
use std::process::Command;

/// Expected outcome of every mesh file of the corpus (paths relative to it): `None` =
/// indexed (and answered as a query), `Some(text)` = refused with a message containing it.
const EXPECTED: &[(&str, Option<&str>)] = &[
    ("good/cube.obj", None),
    ("good/cube-1e30.off", None),
    ("good/cube-1e-30.off", None),
    ("good/fan.obj", None),
    ("good/icosahedron.off", None),
    ("good/octaèdre ünï.ply", None),
    ("good/pentagon.off", None),
    ("good/quad cube.obj", None),
    ("good/relative.obj", None),
    ("good/soup.stl", None),
    ("good/two cones.obj", None),
    ("sub dir/cube copy.obj", None),
    ("clouds/sphere.xyz", None),
    (
        "clouds/few points.xyz",
        Some("is too small: at least 50 are needed"),
    ),
    (
        "clouds/bad line.xyz",
        Some("line 3: point line has fewer than 3 coordinates"),
    ),
    ("bad/empty.obj", Some("the file is empty")),
    ("bad/flat.off", Some("no faces")),
    (
        "bad/huge-count.off",
        Some("line 4: header says 999999999999 vertices, the body has 2"),
    ),
    (
        "bad/huge-count.ply",
        Some("truncated: data ends here (header says 4000000000 vertex elements)"),
    ),
    ("bad/inf.off", Some("line 5: coordinate is NaN or infinite")),
    ("bad/nan.obj", Some("line 3: coordinate is NaN or infinite")),
    (
        "bad/negative out of range.obj",
        Some("line 4: face index -9 out of range (the file has 3 vertices)"),
    ),
    ("bad/out-of-range.off", Some("face index 7 out of range")),
    (
        "noise/dust.obj",
        Some("all 3000 connected component(s) are noise"),
    ),
];

fn corpus() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/corpus")
}

/// Copies the corpus (symlinks as symlinks) and adds the generated file.
fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let (src, dst) = (e.path(), to.join(e.file_name()));
        let ft = e.file_type().unwrap();
        if ft.is_symlink() {
            std::os::unix::fs::symlink(std::fs::read_link(&src).unwrap(), &dst).unwrap();
        } else if ft.is_dir() {
            copy_tree(&src, &dst);
        } else {
            std::fs::copy(&src, &dst).unwrap();
        }
    }
}

/// 3000 tetrahedra of side 0.01 on a grid: every component is noise.
fn dust(path: &Path) {
    let mut s = String::new();
    for i in 0..3000 {
        let (x, y) = ((i % 50) as f64, (i / 50) as f64);
        for p in [
            [0.0, 0.0, 0.0],
            [0.01, 0.0, 0.0],
            [0.0, 0.01, 0.0],
            [0.0, 0.0, 0.01],
        ] {
            s += &format!("v {} {} {}\n", x + p[0], y + p[1], p[2]);
        }
        let b = 4 * i + 1;
        for f in [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]] {
            s += &format!("f {} {} {}\n", b + f[0], b + f[1], b + f[2]);
        }
    }
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, s).unwrap();
}

fn heatseek(args: &[&std::ffi::OsStr]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_heatseek"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn index_and_query_answer_every_corpus_file_once() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("corpus");
    copy_tree(&corpus(), &root);
    dust(&root.join("noise/dust.obj"));
    std::os::unix::fs::symlink("..", root.join("sub dir/loop")).unwrap();
    // The good cloud comes from `heatseek sample` (an icosphere written outside the corpus).
    let ball = tmp.path().join("ball.off");
    heatseek_mesh::io::write(
        &ball,
        &heatseek_mesh::subdivide::icosphere(3),
        heatseek_mesh::Format::Off,
    )
    .unwrap();
    let cloud = root.join("clouds/sphere.xyz");
    let out = heatseek(&[
        "sample".as_ref(),
        ball.as_os_str(),
        "-n".as_ref(),
        "800".as_ref(),
        "-o".as_ref(),
        cloud.as_os_str(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (shape, _) = heatseek_mesh::load_shape(&cloud).unwrap();
    assert!(matches!(shape, heatseek_mesh::Shape::Cloud(ref c) if c.len() == 800));
    assert!(std::fs::symlink_metadata(root.join("sub dir/loop"))
        .unwrap()
        .file_type()
        .is_symlink());
    let lib = tmp.path().join("lib.hsx");
    let out = heatseek(&[
        "index".as_ref(),
        root.as_os_str(),
        "-o".as_ref(),
        lib.as_os_str(),
        "--json".as_ref(),
        "-q".as_ref(),
        "--no-cache".as_ref(),
        "--vocab".as_ref(),
        "8".as_ref(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "index failed: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stdout)));
    let index = heatseek_index::Index::open(&lib).unwrap();
    let indexed: Vec<&str> = index.shapes.iter().map(|s| s.path.as_str()).collect();
    let skipped: Vec<(String, String)> = index
        .skipped
        .iter()
        .map(|s| (s.path.clone(), s.reason.clone()))
        .collect();
    let mut table = String::from("| file | outcome |\n|---|---|\n");
    for (path, want) in EXPECTED {
        let n_idx = indexed.iter().filter(|p| *p == path).count();
        let refused: Vec<&(String, String)> = skipped.iter().filter(|s| s.0 == *path).collect();
        match want {
            None => {
                assert_eq!((n_idx, refused.len()), (1, 0), "{path}: {refused:?}");
                table += &format!("| {path} | indexed |\n");
            }
            Some(text) => {
                assert_eq!((n_idx, refused.len()), (0, 1), "{path} should be refused");
                assert!(
                    refused[0].1.contains(text),
                    "{path}: {:?} lacks {text:?}",
                    refused[0].1
                );
                table += &format!("| {path} | refused: {} |\n", refused[0].1);
            }
        }
    }
    assert_eq!(
        indexed.len() + skipped.len(),
        EXPECTED.len(),
        "{indexed:?} {skipped:?}"
    );
    eprintln!("{table}");
    let summary = &summary["summary"];
    assert_eq!(
        summary["indexed"],
        EXPECTED.iter().filter(|e| e.1.is_none()).count()
    );
    // Coarse files say they were refined.
    let notes = summary["notes"].as_array().unwrap();
    assert!(
        notes
            .iter()
            .any(|n| n[0] == "good/cube.obj" && n[1].as_str().unwrap().contains("refined")),
        "{notes:?}"
    );

    let out = heatseek(&[
        "query".as_ref(),
        lib.as_os_str(),
        root.as_os_str(),
        "--json".as_ref(),
        "-k".as_ref(),
        "3".as_ref(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(
        lines.len(),
        EXPECTED.len(),
        "each file answered once: {lines:#?}"
    );
    for (path, want) in EXPECTED {
        let q = root.join(path).display().to_string();
        let mine: Vec<&serde_json::Value> = lines.iter().filter(|l| l["query"] == q).collect();
        assert_eq!(mine.len(), 1, "{path}");
        assert_eq!(mine[0]["ok"], want.is_none(), "{path}: {}", mine[0]);
        if want.is_none() {
            // A library shape given as a query finds itself first.
            let top = &mine[0]["hits"][0];
            assert_eq!(top["distance"].as_f64().unwrap(), 0.0, "{path}: {top}");
        }
    }
}
