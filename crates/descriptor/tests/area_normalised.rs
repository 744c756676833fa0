//! Area-normalised SI-HKS (`SiHksParams::area_normalised`): time in units of each part's
//! area, so a scaled shape gives the same descriptors on the same fixed window at any
//! scale — no window has to be chosen for the scale, and none can be run off.

use heatseek_descriptor::{sihks, sihks_band, spectrum, SiHksParams, SpectrumParams};
use heatseek_mesh::subdivide::icosphere;
use heatseek_mesh::transform::{scale, translate};
use heatseek_mesh::TriMesh;

/// A bumpy ellipsoid and a small sphere beside it: two parts of different size.
fn shape() -> TriMesh {
    let mut m = icosphere(3);
    for p in m.positions.iter_mut() {
        let bump = 1.0 + 0.1 * (3.0 * p[0]).sin() * (2.0 * p[1]).cos();
        *p = [2.0 * p[0] * bump, p[1] * bump, 0.7 * p[2]];
    }
    let mut ball = icosphere(2);
    scale(&mut ball, 0.4);
    translate(&mut ball, [4.0, 0.0, 0.0]);
    m.append(&ball);
    m
}

#[test]
fn same_descriptors_and_band_at_any_scale() {
    let sp = SpectrumParams {
        k: 40,
        ..Default::default()
    };
    let p = SiHksParams::area_normalised();
    let m0 = shape();
    let s0 = spectrum(&m0, &sp).unwrap();
    let d0 = sihks(&s0, &p);
    let b0 = sihks_band(&s0, &p);
    // The window is (about) the informative band itself, not the band plus margins:
    // two thirds of it lie inside this shape's band (k = 40 here), and the band is not inside it.
    let w = p.window;
    let overlap = b0.1.min(w.max) - b0.0.max(w.min);
    assert!(
        overlap >= 2.0 / 3.0 * (w.max - w.min) && !(b0.0 - w.min >= 3.0 && w.max - b0.1 >= 3.0),
        "band {b0:?}, window {w:?}"
    );
    let big = d0.values.iter().fold(0f32, |a, &x| a.max(x.abs()));
    for f in [1e-6, 1e-3, 3.7, 1e3, 1e6, 1e30] {
        let mut m = m0.clone();
        scale(&mut m, f);
        let s = spectrum(&m, &sp).unwrap();
        let d = sihks(&s, &p);
        let worst = d
            .values
            .iter()
            .zip(&d0.values)
            .fold(0f32, |a, (x, y)| a.max((x - y).abs()));
        assert!(worst <= 1e-6 * big, "x{f:e}: max change {worst} of {big}");
        let b = sihks_band(&s, &p);
        assert!(
            (b.0 - b0.0).abs() < 1e-9 && (b.1 - b0.1).abs() < 1e-9,
            "x{f:e}: band {b:?} vs {b0:?}"
        );
    }
}

#[test]
fn absolute_time_moves_the_band_by_twice_the_log_scale() {
    // The contrast: without normalisation the band shifts by 2·log2(f).
    let sp = SpectrumParams {
        k: 40,
        ..Default::default()
    };
    let p = SiHksParams::default();
    let m0 = shape();
    let b0 = sihks_band(&spectrum(&m0, &sp).unwrap(), &p);
    let mut m = m0.clone();
    scale(&mut m, 8.0);
    let b = sihks_band(&spectrum(&m, &sp).unwrap(), &p);
    assert!((b.0 - b0.0 - 6.0).abs() < 1e-9 && (b.1 - b0.1 - 6.0).abs() < 1e-9);
}
