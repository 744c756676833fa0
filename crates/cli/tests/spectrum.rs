//! End-to-end: `heatseek spectrum` on the bundled reference poses.

use std::process::Command;

fn read_npy(path: &std::path::Path) -> (String, Vec<f64>) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[..8], b"\x93NUMPY\x01\x00");
    let hl = u16::from_le_bytes([b[8], b[9]]) as usize;
    assert_eq!((10 + hl) % 64, 0);
    let header = String::from_utf8(b[10..10 + hl].to_vec()).unwrap();
    let data = b[10 + hl..]
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect();
    (header, data)
}

#[test]
fn spectrum_json_and_npy_match_reference() {
    let mesh = heatseek_suite::fixtures().pose("lion", "reference");
    let dir = std::env::temp_dir().join(format!("heatseek-spectrum-test-{}", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_heatseek"))
        .args([
            "spectrum",
            mesh.to_str().unwrap(),
            "--k",
            "20",
            "--mass",
            "voronoi",
            "--json",
            "--npy",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let vals: Vec<f64> = j["eigenvalues"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(vals.len(), 20);
    let refj: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(heatseek_suite::fixtures().reference("lion")).unwrap(),
    )
    .unwrap();
    let want = refj["backends"]["igl"]["eigenvalues"].as_array().unwrap();
    assert_eq!(vals[0], 0.0);
    for i in 1..20 {
        let w = want[i].as_f64().unwrap();
        assert!((vals[i] - w).abs() <= 1e-8 * w, "λ_{i}: {} vs {w}", vals[i]);
    }
    assert!(j["quality"]["residual"].as_f64().unwrap() < 1e-10);
    for stage in ["load", "laplacian", "factorization", "lanczos"] {
        assert!(j["timings_s"][stage].as_f64().unwrap() >= 0.0, "{stage}");
    }
    let (h, ev) = read_npy(&dir.join("evals.npy"));
    assert!(h.contains("'shape': (20,)"), "{h}");
    // The .npy holds the exact bits; serde_json's default float parsing may be 1 ulp off.
    assert_eq!(ev.len(), vals.len());
    for (a, b) in ev.iter().zip(&vals) {
        assert!((a - b).abs() <= 1e-15 * b.abs(), "{a} vs {b}");
    }
    let n = j["vertices"].as_u64().unwrap() as usize;
    let (h, vecs) = read_npy(&dir.join("evecs.npy"));
    assert!(h.contains(&format!("'shape': ({n}, 20)")), "{h}");
    assert_eq!(vecs.len(), n * 20);
    // Column 0 is the constant mode 1/sqrt(area) (C order: every 20th entry).
    let c0 = vecs[0];
    assert!((0..n).all(|i| (vecs[i * 20] - c0).abs() < 1e-12 * c0.abs()));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn spectrum_text_and_missing_file() {
    let mesh = heatseek_suite::fixtures().pose("cat", "reference");
    let out = Command::new(env!("CARGO_BIN_EXE_heatseek"))
        .args(["spectrum", mesh.to_str().unwrap(), "--k", "10"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    for word in [
        "factorization",
        "lanczos",
        "residual",
        "orthogonality",
        "eigenvalues (10)",
    ] {
        assert!(text.contains(word), "missing {word:?} in:\n{text}");
    }
    let out = Command::new(env!("CARGO_BIN_EXE_heatseek"))
        .args(["spectrum", "/nonexistent/shape.obj"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/shape.obj"));
}
