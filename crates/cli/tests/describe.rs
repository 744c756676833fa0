//! End-to-end tests of `heatseek describe` on small generated meshes (and one bundled pose
//! pair for `--compare`).

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_heatseek"))
}

/// An icosphere (level 3, 642 vertices) as OBJ, scaled by `s`.
fn sphere_obj(dir: &Path, name: &str, s: f64) -> PathBuf {
    let mut m = heatseek_mesh::subdivide::icosphere(3);
    heatseek_mesh::transform::scale(&mut m, s);
    let p = dir.join(name);
    heatseek_mesh::io::write(&p, &m, heatseek_mesh::io::Format::Obj).unwrap();
    p
}

/// Reads a `.npy` written by describe: (shape, little-endian payload bytes, descr).
fn read_npy(p: &Path) -> (Vec<usize>, Vec<u8>, String) {
    let b = std::fs::read(p).unwrap();
    assert_eq!(&b[..8], b"\x93NUMPY\x01\x00", "{}", p.display());
    let hl = u16::from_le_bytes([b[8], b[9]]) as usize;
    assert_eq!((10 + hl) % 64, 0, "header not 64-aligned");
    let h = std::str::from_utf8(&b[10..10 + hl]).unwrap();
    assert!(h.ends_with('\n') && h.contains("'fortran_order': False"));
    let descr = h.split("'descr': '").nth(1).unwrap()[..3].to_string();
    let shape_txt = h
        .split("'shape': (")
        .nth(1)
        .unwrap()
        .split(')')
        .next()
        .unwrap();
    let shape = shape_txt
        .split(',')
        .filter(|x| !x.trim().is_empty())
        .map(|x| x.trim().parse().unwrap())
        .collect();
    (shape, b[10 + hl..].to_vec(), descr)
}

#[test]
fn writes_arrays_plys_and_a_plot() {
    let dir = tempfile::tempdir().unwrap();
    let obj = sphere_obj(dir.path(), "s.obj", 1.0);
    let out = dir.path().join("out");
    let o = bin()
        .args([
            "describe",
            obj.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (shape, data, descr) = read_npy(&out.join("descriptors.npy"));
    assert_eq!((shape.as_slice(), descr.as_str()), (&[642, 6][..], "<f4"));
    assert_eq!(data.len(), 642 * 6 * 4);
    let vals: Vec<f32> = data
        .chunks(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect();
    assert!(vals.iter().all(|x| x.is_finite()) && vals.iter().any(|&x| x > 0.0));
    let (ashape, adata, adescr) = read_npy(&out.join("area.npy"));
    assert_eq!((ashape.as_slice(), adescr.as_str()), (&[642][..], "<f8"));
    let area: f64 = adata
        .chunks(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .sum();
    let want = heatseek_mesh::subdivide::icosphere(3).total_area();
    assert!((area - want).abs() < 1e-9 * want, "{area} vs {want}");
    for ply in ["descriptor.ply", "hks.ply"] {
        let (m, _) = heatseek_mesh::load(&out.join(ply)).unwrap();
        assert_eq!(m.vertex_count(), 642);
        let head = std::fs::read(out.join(ply)).unwrap();
        let head = String::from_utf8_lossy(&head[..400]);
        assert!(head.contains("property uchar red"), "{ply}: {head}");
    }
    let svg = std::fs::read_to_string(out.join("signatures.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("HKS h(x, t)") && svg.contains("vertex "));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["vertices"], 642);
}

/// `--compare` with a scaled copy: the printed difference is tiny, the plot has dashes.
#[test]
fn compare_with_a_scaled_copy_reports_a_tiny_difference() {
    let dir = tempfile::tempdir().unwrap();
    let a = sphere_obj(dir.path(), "a.obj", 1.0);
    let b = sphere_obj(dir.path(), "b.obj", 7.0);
    let out = dir.path().join("out");
    let o = bin()
        .args([
            "describe",
            a.to_str().unwrap(),
            "--compare",
            b.to_str().unwrap(),
        ])
        .args(["--out", out.to_str().unwrap(), "--vertices", "0,10,600"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let line = stdout
        .lines()
        .find(|l| l.contains("difference to --compare"))
        .expect("difference line");
    let r: f64 = line.rsplit(' ').next().unwrap().parse().unwrap();
    assert!(r < 1e-3, "{line}");
    let svg = std::fs::read_to_string(out.join("signatures.svg")).unwrap();
    assert!(svg.contains("stroke-dasharray") || svg.matches("<polyline").count() >= 12);
    assert!(svg.contains("vertex 600"));
    assert!(out.join("compare_descriptors.npy").is_file());
}

#[test]
fn bad_input_fails_with_a_clear_message() {
    let dir = tempfile::tempdir().unwrap();
    let a = sphere_obj(dir.path(), "a.obj", 1.0);
    let out = dir.path().join("out");
    // Missing file.
    let o = bin()
        .args([
            "describe",
            "/nonexistent/x.obj",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("x.obj"));
    // Vertex out of range.
    let o = bin()
        .args([
            "describe",
            a.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--vertices", "0,1,99999"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("99999"));
    // Compare with a different vertex count.
    let small = dir.path().join("small.obj");
    heatseek_mesh::io::write(
        &small,
        &heatseek_mesh::subdivide::icosphere(2),
        heatseek_mesh::io::Format::Obj,
    )
    .unwrap();
    let o = bin()
        .args([
            "describe",
            a.to_str().unwrap(),
            "--compare",
            small.to_str().unwrap(),
        ])
        .args(["--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("same vertex count"));
}

/// The reference cat against a re-posed cat, as a person would run it.
#[test]
fn compare_two_cat_poses() {
    let fx = heatseek_suite::fixtures();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = bin()
        .arg("describe")
        .arg(fx.pose("cat", "reference"))
        .arg("--compare")
        .arg(fx.pose("cat", "02"))
        .args(["--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    let line = stdout
        .lines()
        .find(|l| l.contains("difference to --compare"))
        .unwrap();
    let r: f64 = line.rsplit(' ').next().unwrap().parse().unwrap();
    assert!(r > 1e-4 && r < 0.1, "{line}");
}
