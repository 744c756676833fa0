//! SI-HKS invariance on the real meshes (issue 4): scale, pose, the refpy reference JSON,
//! and the Weyl band estimate, on the bundled fixtures; pose invariance over all ten
//! shared cats as an extra. Each test prints what it measured (`--nocapture`).
//!
//! ```text
//! cargo test --release --test descriptor_invariance -- --nocapture
//! ```

use heatseek_descriptor::{
    band, choose_window, hks, hks_curves, sihks, spectrum, weyl_band, Derivative, Descriptors,
    HksParams, ShapeSpectrum, SiHksParams, SpectrumParams, TauWindow, WINDOW_MARGIN,
};
use heatseek_mesh::{transform, TriMesh};
use heatseek_suite::{fixtures, shared, Data};

fn load_from(data: &Data, class: &str, name: &str) -> TriMesh {
    let path = data.pose(class, name);
    let (m, _) = heatseek_mesh::load(&path).unwrap_or_else(|e| panic!("{e}"));
    m
}

fn load(class: &str, name: &str) -> TriMesh {
    load_from(&fixtures(), class, name)
}

fn spec(m: &TriMesh) -> ShapeSpectrum {
    spectrum(m, &SpectrumParams::default()).expect("spectrum")
}

fn params(window: TauWindow) -> SiHksParams {
    SiHksParams {
        window,
        ..Default::default()
    }
}

/// Window edges widened by exactly `margin` around the band moved across `range`.
fn window_with_margin(b: (f64, f64), range: (f64, f64), margin: f64, step: f64) -> TauWindow {
    TauWindow {
        min: ((b.0 + 2.0 * range.0.log2() - margin) / step).floor() * step,
        max: ((b.1 + 2.0 * range.1.log2() + margin) / step).ceil() * step,
        step,
    }
}

const SCALES: [f64; 5] = [0.01, 0.5, 2.0, 11.0, 100.0];

#[test]
fn scale_invariance_on_the_cat() {
    let cat = load("cat", "reference");
    let s0 = spec(&cat);
    let scaled: Vec<ShapeSpectrum> = SCALES
        .iter()
        .map(|&f| {
            let mut m = cat.clone();
            transform::scale(&mut m, f);
            spec(&m)
        })
        .collect();
    let b = band(&s0);
    println!("cat band τ ∈ [{:.2}, {:.2}]", b.0, b.1);

    // Measurements behind WINDOW_MARGIN and the default step (printed, not asserted).
    println!("margin sweep (step 1/8): mean relative SI-HKS change at each scale");
    for margin in [0.0, 1.0, 2.0, 3.0, 4.0, 6.0] {
        let p = params(window_with_margin(b, (0.01, 100.0), margin, 0.125));
        let d0 = sihks(&s0, &p);
        let row: Vec<String> = scaled
            .iter()
            .map(|s| format!("{:.1e}", d0.mean_relative_difference(&sihks(s, &p))))
            .collect();
        println!("  margin {margin:3}: {}", row.join("  "));
    }
    println!("step sweep (one window, margin {WINDOW_MARGIN}): samples, change vs step 1/16, worst scale change");
    let base = window_with_margin(b, (0.01, 100.0), WINDOW_MARGIN, 0.5);
    let at = |step: f64| params(TauWindow { step, ..base });
    let fine = sihks(&s0, &at(1.0 / 16.0));
    for step in [1.0 / 16.0, 0.125, 0.25, 0.5] {
        let p = at(step);
        let d0 = sihks(&s0, &p);
        let worst = scaled
            .iter()
            .map(|s| d0.mean_relative_difference(&sihks(s, &p)))
            .fold(0.0, f64::max);
        println!(
            "  step {step:6}: {:4} samples, vs 1/16 {:.1e}, worst scale {worst:.1e}",
            p.window.len(),
            fine.mean_relative_difference(&d0)
        );
    }

    // The claim: with the window chosen for 0.01×..100×, SI-HKS stays, HKS does not.
    let window = choose_window(&[b], (0.01, 100.0), 0.125);
    let p = params(window);
    let d0 = sihks(&s0, &p);
    let hp = HksParams {
        times: window
            .taus()
            .iter()
            .step_by(8)
            .map(|&t| 2f64.powf(t))
            .collect(),
    };
    let h0 = hks(&s0, &hp);
    println!(
        "window [{}, {}] ({} samples)",
        window.min,
        window.max,
        window.len()
    );
    let mut failures = Vec::new();
    for (f, s) in SCALES.iter().zip(&scaled) {
        let r = d0.mean_relative_difference(&sihks(s, &p));
        let rh = h0.mean_relative_difference(&hks(s, &hp));
        println!("  ×{f:<5}: SI-HKS {r:.2e}   HKS at the same times {rh:.3}");
        if r.is_nan() || r >= 1e-3 {
            failures.push(format!("SI-HKS ×{f}: {r}"));
        }
        if rh.is_nan() || rh <= 0.5 {
            failures.push(format!("HKS ×{f} changed only {rh}"));
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}

/// Mean relative difference of descriptor rows `v` and `perm[v]` of the same mesh.
fn random_pairs(d: &Descriptors, seed: u64) -> f64 {
    let n = d.len();
    let mut state = seed | 1;
    let mut perm: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        perm.swap(i, (state % (i as u64 + 1)) as usize);
    }
    let mut shuffled = d.clone();
    for (v, &src) in perm.iter().enumerate() {
        shuffled.values[v * d.dim..(v + 1) * d.dim].copy_from_slice(d.row(src));
    }
    d.mean_relative_difference(&shuffled)
}

#[test]
fn pose_invariance_on_the_cat() {
    pose_invariance(&fixtures(), &["reference", "01", "02"]);
}

#[test]
fn extra_pose_invariance_on_ten_cats() {
    let Some(shared) = shared() else { return };
    let names: Vec<String> = std::iter::once("reference".to_string())
        .chain((1..=9).map(|i| format!("{i:02}")))
        .collect();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    pose_invariance(&shared, &names);
}

/// Each cat pose in `names` (the first is the reference) against the reference, with the
/// window a library of these cats would choose: well under half the random-pair change.
fn pose_invariance(data: &Data, names: &[&str]) {
    let spectra: Vec<ShapeSpectrum> = names
        .iter()
        .map(|n| spec(&load_from(data, "cat", n)))
        .collect();
    let bands: Vec<(f64, f64)> = spectra.iter().map(band).collect();
    // The window a library of these cats would choose.
    let window = choose_window(&bands, (0.01, 100.0), 0.125);
    let skip_dc = params(window);
    let with_dc = SiHksParams {
        first_bin: 0,
        ..skip_dc.clone()
    };
    let r0 = sihks(&spectra[0], &skip_dc);
    let r0_dc = sihks(&spectra[0], &with_dc);
    let base = random_pairs(&r0, 7);
    let base_dc = random_pairs(&r0_dc, 7);
    println!(
        "window [{}, {}]; random vertex pairs of cat-reference: bins 1..=6 {base:.3}, bins 0..=5 {base_dc:.3}",
        window.min, window.max
    );
    let mut failures = Vec::new();
    for (name, s) in names.iter().zip(&spectra).skip(1) {
        let r = r0.mean_relative_difference(&sihks(s, &skip_dc));
        let r_dc = r0_dc.mean_relative_difference(&sihks(s, &with_dc));
        println!(
            "  cat-{name}: bins 1..=6 {r:.4} ({:.2} of random)   bins 0..=5 {r_dc:.4}",
            r / base
        );
        if r.is_nan() || r >= 0.5 * base {
            failures.push(format!("cat-{name}: {r} vs random {base}"));
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}

/// refpy's stored output (igl-bary: barycentric mass; τ = −19..5 step 1/16; finite
/// difference; bins 0..6 with DC at bin 0) at its five vertices, for all three classes.
#[test]
fn matches_the_refpy_reference_json() {
    let window = TauWindow {
        min: -19.0,
        max: 5.0,
        step: 1.0 / 16.0,
    };
    let p = SiHksParams {
        window,
        first_bin: 0,
        bins: 6,
        derivative: Derivative::FiniteDifference,
        ..Default::default()
    };
    let mut worst: f64 = 0.0;
    let mut worst_logh: f64 = 0.0;
    for class in ["cat", "lion", "horse"] {
        let path = fixtures().reference(class);
        let text = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("reference JSON missing: {}: {e}", path.display()));
        let json: serde_json::Value = serde_json::from_str(&text).expect("JSON");
        let refs = &json["backends"]["igl-bary"]["vertices"];
        let mesh = load(class, "reference");
        assert_eq!(
            mesh.vertex_count() as u64,
            json["checks"]["n_vertices"].as_u64().unwrap(),
            "{class}: vertex count differs from the reference (vertex order must match)"
        );
        let s = spec(&mesh);
        let d = sihks(&s, &p);
        let verts = [0u32, 100, 1000, 2000, 3000];
        let curves = hks_curves(&s, &p, &verts, 6);
        for (v, c) in verts.iter().zip(&curves) {
            let want: Vec<f64> = refs[v.to_string()]["sihks6"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            for (b, &wb) in want.iter().enumerate() {
                let got = d.row(*v as usize)[b] as f64;
                let rel = (got - wb).abs() / wb.abs();
                let rel64 = (c.spectrum[b] - wb).abs() / wb.abs();
                worst = worst.max(rel).max(rel64);
                assert!(
                    rel < 1e-6 && rel64 < 1e-6,
                    "{class} vertex {v} bin {b}: {got} (f64 {}) vs refpy {} (rel {rel:.2e}, {rel64:.2e})",
                    c.spectrum[b],
                    wb
                );
            }
            let logh: Vec<f64> = refs[v.to_string()]["log_hks"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            assert_eq!(logh.len(), c.hks.len());
            for (a, b) in c.hks.iter().zip(&logh) {
                let e = (a.ln() - b).abs() / b.abs().max(1.0);
                worst_logh = worst_logh.max(e);
                assert!(e < 1e-6, "{class} vertex {v}: log h {} vs {b}", a.ln());
            }
        }
    }
    println!(
        "refpy reference: worst relative SI-HKS difference {worst:.2e}, log h {worst_logh:.2e}"
    );
}

/// λ₁·area/4π on the three reference poses (what WEYL_LAMBDA1 rests on) and how far the
/// Weyl estimate's lower edge is from the measured band.
#[test]
fn weyl_band_against_measured_bands() {
    let mut bands = Vec::new();
    for class in ["cat", "lion", "horse"] {
        let m = load(class, "reference");
        let s = spec(&m);
        let area = m.total_area();
        let c = &s.components[0];
        let l1 = c.first_nonzero().unwrap();
        let b = band(&s);
        let w = weyl_band(area, c.k());
        println!(
            "{class}: area {area:.4}, λ1 {l1:.2}, λ1·A/4π {:.3}, band [{:.2}, {:.2}], weyl [{:.2}, {:.2}]",
            l1 * area / (4.0 * std::f64::consts::PI),
            b.0,
            b.1,
            w.0,
            w.1
        );
        assert!(
            (w.0 - b.0).abs() < 1.0,
            "{class}: weyl lower edge {} vs {}",
            w.0,
            b.0
        );
        assert!(
            w.1 >= b.1,
            "{class}: weyl upper edge {} below measured {}",
            w.1,
            b.1
        );
        bands.push(b);
    }
    // The documented default window is the one these three bands choose.
    assert_eq!(
        choose_window(&bands, (0.01, 100.0), 0.125),
        TauWindow::default(),
        "TauWindow::default() no longer matches the reference poses' bands"
    );
}
