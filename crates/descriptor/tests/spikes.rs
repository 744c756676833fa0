//! Spikes (`heatseek_mesh::spikes`, issue 12): the spectrum describes a mesh without its
//! spikes, so a sphere with vertices thrown far off it has about the clean sphere's
//! spectrum, and a clean mesh is described exactly as given.

use heatseek_descriptor::spectrum::despiked;
use heatseek_descriptor::{spectrum, ShapeSpectrum, SpectrumParams};
use heatseek_mesh::subdivide::icosphere;
use std::borrow::Cow;

fn params() -> SpectrumParams {
    SpectrumParams {
        k: 20,
        ..Default::default()
    }
}

/// λᵢ · area: the scale-free spectrum.
fn normalised(s: &ShapeSpectrum) -> Vec<f64> {
    let c = &s.components[0];
    c.values[1..].iter().map(|l| l * c.area).collect()
}

fn relative_error(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| ((x - y) / y).abs())
        .sum::<f64>()
        / a.len() as f64
}

#[test]
fn a_sphere_with_spikes_has_the_clean_spectrum() {
    let clean = icosphere(3); // 642 vertices on the unit sphere, edges ≈ 0.16
    let mut spiky = clean.clone();
    // 12 vertices (about 2%) thrown 2–4 radii out, or through the centre to half a radius
    // beyond it, and tilted.
    for (i, v) in (0..642).step_by(53).enumerate() {
        let p = spiky.positions[v];
        let f = [3.0, 5.0, -0.5][i % 3];
        let tilt = [0.3, -0.2, 0.1];
        spiky.positions[v] = [0, 1, 2].map(|d| p[d] * f + tilt[(d + i) % 3]);
    }
    let reference = normalised(&spectrum(&clean, &params()).unwrap());
    let described = normalised(&spectrum(&spiky, &params()).unwrap());
    let err = relative_error(&described, &reference);
    assert!(err < 0.02, "despiked spectrum off the clean one by {err}");
    // The spikes were found (else the spectrum above would be the spiky one's: its area
    // alone is far off the sphere's).
    let Cow::Owned(fixed) = despiked(&spiky) else {
        panic!("no spikes found")
    };
    assert!((fixed.total_area() / clean.total_area() - 1.0).abs() < 0.01);
    assert!(spiky.total_area() > 1.1 * clean.total_area());
    // A clean mesh is described as given.
    assert!(matches!(despiked(&clean), Cow::Borrowed(_)));
}
