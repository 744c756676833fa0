//! Scaling a mesh by 2^k changes its spectrum by exact powers of two only: every part is
//! solved at unit area (`spectrum`), so `ShapeSpectrum::scale_pow2` reproduces the
//! spectrum of the scaled mesh bit for bit without a second eigensolve, and its band moves
//! by exactly 2k in τ. This is what lets a query at any scale be described in the library's
//! τ window (`placement`).

use heatseek_descriptor::{
    band, placement, shift_band, sihks, spectrum, SiHksParams, SpectrumParams, TauWindow,
};
use heatseek_mesh::subdivide::icosphere;
use heatseek_mesh::{transform, TriMesh};

/// Two parts: a 642-vertex sphere and a 162-vertex ellipsoid (semi-axes 2, 1, 0.5) beside
/// it, so the eigensolver's Lanczos path and two different unit-area factors are used.
fn two_parts() -> TriMesh {
    let mut m = icosphere(3);
    let mut e = icosphere(2);
    for p in &mut e.positions {
        *p = [2.0 * p[0] + 5.0, p[1], 0.5 * p[2]];
    }
    m.append(&e);
    m
}

#[test]
fn spectrum_of_mesh_times_pow2_is_the_rescaled_spectrum_bit_for_bit() {
    let mesh = two_parts();
    let p = SpectrumParams::default();
    let base = spectrum(&mesh, &p).unwrap();
    assert_eq!(base.components.len(), 2);
    assert!(base.components.iter().all(|c| c.k() > 50));
    let b0 = band(&base);
    for k in [-100, -20, -1, 1, 7, 50, 100] {
        let mut scaled = mesh.clone();
        transform::scale(&mut scaled, 2f64.powi(k));
        let direct = spectrum(&scaled, &p).unwrap();
        let mut moved = base.clone();
        moved.scale_pow2(k);
        // PartialEq on f64 vectors: every eigenvalue, eigenvector entry and area equal.
        assert!(direct == moved, "2^{k}: spectra differ");
        let bits = |s: &heatseek_descriptor::ShapeSpectrum| -> Vec<u64> {
            s.components
                .iter()
                .flat_map(|c| c.values.iter().chain(&c.vectors).chain([&c.area]))
                .chain(&s.vertex_area)
                .map(|x| x.to_bits())
                .collect()
        };
        assert_eq!(bits(&direct), bits(&moved), "2^{k}");
        let b = band(&moved);
        let want = shift_band(b0, k);
        assert!(
            (b.0 - want.0).abs() < 1e-12 && (b.1 - want.1).abs() < 1e-12,
            "2^{k}: band {b:?}, expected {want:?}"
        );
    }
}

#[test]
fn an_out_of_window_mesh_placed_by_pow2_gets_the_descriptors_of_the_original() {
    let mesh = two_parts();
    let sp = SpectrumParams::default();
    let base = spectrum(&mesh, &sp).unwrap();
    let b0 = band(&base);
    // A window a library of this mesh would choose (its band, 0.01×..100×).
    let window: TauWindow = heatseek_descriptor::choose_window(&[b0], (0.01, 100.0), 0.125);
    assert_eq!(placement(b0, &window).exponent, 0);
    let params = SiHksParams {
        window,
        ..Default::default()
    };
    let want = sihks(&base, &params);
    // Decimal scales far outside the promise: 10^-6 .. 10^30.
    for s in [1e-6, 1e-3, 1e3, 1e6, 1e30] {
        let mut scaled = mesh.clone();
        transform::scale(&mut scaled, s);
        let mut sp_s = spectrum(&scaled, &sp).unwrap();
        let b = band(&sp_s);
        let p = placement(b, &window);
        assert!(p.fits, "×{s}: band {b:?} cannot be placed in {window:?}");
        assert_ne!(p.exponent, 0, "×{s} should be out of the window as given");
        sp_s.scale_pow2(p.exponent);
        let got = sihks(&sp_s, &params);
        let d = want.mean_relative_difference(&got);
        eprintln!(
            "×{s:e}: rescaled by 2^{}, SI-HKS change {d:.2e}",
            p.exponent
        );
        // The moved shape is the original scaled by s·2^k ∈ [2^-1.5, 2^1.5] or so, deep
        // inside the window: SI-HKS changes by what the flat margins leave (≈ 1e-8).
        assert!(d < 1e-6, "×{s} (rescaled by 2^{}): {d:.2e}", p.exponent);
    }
}
