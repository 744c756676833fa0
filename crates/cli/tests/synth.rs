//! End-to-end: `heatseek synth` writes a labelled collection and `heatseek variants` its
//! variants with a manifest; the same seed gives the same bytes.

use std::process::Command;

fn heatseek(args: &[&str]) -> std::process::Output {
    let out = Command::new(env!("CARGO_BIN_EXE_heatseek"))
        .args(args)
        .output()
        .expect("run heatseek");
    assert!(
        out.status.success(),
        "heatseek {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

#[test]
fn synth_then_variants() {
    let dir = tempfile::tempdir().unwrap();
    let col = dir.path().join("col");
    let col_s = col.to_str().unwrap();
    heatseek(&[
        "synth",
        "--out",
        col_s,
        "--classes",
        "ring,ball-on-stand",
        "--poses",
        "2",
        "--resolution",
        "24",
        "-q",
    ]);
    for f in [
        "ring/ring-00.ply",
        "ring/ring-01.ply",
        "ball-on-stand/ball-on-stand-01.ply",
        "synth.json",
    ] {
        assert!(col.join(f).is_file(), "{f}");
    }
    let (mesh, _) = heatseek_mesh::load(&col.join("ball-on-stand/ball-on-stand-01.ply")).unwrap();
    assert_eq!(heatseek_mesh::connected_components(&mesh).count, 2);

    let again = dir.path().join("again");
    heatseek(&[
        "synth",
        "--out",
        again.to_str().unwrap(),
        "--classes",
        "ring,ball-on-stand",
        "--poses",
        "2",
        "--resolution",
        "24",
        "-q",
    ]);
    assert_eq!(
        std::fs::read(col.join("ring/ring-01.ply")).unwrap(),
        std::fs::read(again.join("ring/ring-01.ply")).unwrap()
    );

    let var = dir.path().join("var");
    let out = heatseek(&[
        "variants",
        col_s,
        "--out",
        var.to_str().unwrap(),
        "--kinds",
        "scale,split,articulation",
        "--strengths",
        "1,5",
        "--only",
        "ring/ring-00.ply",
        "-q",
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("wrote 6 variants of 1 shapes"), "{text}");
    let csv = std::fs::read_to_string(var.join("manifest.csv")).unwrap();
    assert_eq!(csv.lines().count(), 7, "{csv}");
    assert!(csv.contains("ring/ring-00--split-5.ply"));
    let (split, _) = heatseek_mesh::load(&var.join("ring/ring-00--split-5.ply")).unwrap();
    assert!(heatseek_mesh::connected_components(&split).count >= 2);

    let picked = dir.path().join("picked");
    heatseek(&[
        "variants",
        col_s,
        "--out",
        picked.to_str().unwrap(),
        "--pick",
        "ring/ring-01.ply=twist:3",
        "-q",
    ]);
    let csv = std::fs::read_to_string(picked.join("manifest.csv")).unwrap();
    assert_eq!(csv.lines().count(), 2);

    // Bad input: a clear error, not a panic.
    let bad = Command::new(env!("CARGO_BIN_EXE_heatseek"))
        .args([
            "variants",
            col_s,
            "--out",
            picked.to_str().unwrap(),
            "--kinds",
            "melt",
        ])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("unknown variant kind"));
}
