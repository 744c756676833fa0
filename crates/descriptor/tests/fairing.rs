//! What the spectrum does to a noisy mesh first (issue 12). The fairing step
//! (`SpectrumParams::fairing`) brings a noisy mesh's spectrum back toward the clean one's, is
//! exact under power-of-two scaling, and a part's faired spectrum does not depend on another
//! part beside it. Spikes (`heatseek_mesh::spikes`) are put back, so a sphere with vertices
//! thrown far off it has about the clean sphere's spectrum. Small spheres (dense eigensolver
//! path) keep this fast.

use std::borrow::Cow;

use heatseek_descriptor::spectrum::despiked;
use heatseek_descriptor::{spectrum, ShapeSpectrum, SpectrumParams};
use heatseek_mesh::subdivide::icosphere;
use heatseek_mesh::{transform, TriMesh};

fn params(fairing: f64) -> SpectrumParams {
    SpectrumParams {
        k: 20,
        fairing,
        ..Default::default()
    }
}

/// λᵢ · area of the first component: the scale-free spectrum.
fn normalised(s: &ShapeSpectrum) -> Vec<f64> {
    let c = &s.components[0];
    c.values[1..].iter().map(|l| l * c.area).collect()
}

fn noisy(mesh: &TriMesh, sigma: f64) -> TriMesh {
    let mut m = mesh.clone();
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    for p in &mut m.positions {
        for x in p.iter_mut() {
            s = s
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            *x += sigma * (((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5);
        }
    }
    m
}

fn relative_error(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| ((x - y) / y).abs())
        .sum::<f64>()
        / a.len() as f64
}

#[test]
fn fairing_brings_a_noisy_spectrum_back_toward_the_clean_one() {
    let clean = icosphere(3); // 642 vertices, edges ≈ 0.16
    let noise = noisy(&clean, 0.1);
    let reference = normalised(&spectrum(&clean, &params(0.0)).unwrap());
    let raw = relative_error(
        &normalised(&spectrum(&noise, &params(0.0)).unwrap()),
        &reference,
    );
    // 1e-3 × area is about half a squared edge here, the step 1e-4 is on the shared
    // poses (7k–10k vertices).
    let faired = relative_error(
        &normalised(&spectrum(&noise, &params(1e-3)).unwrap()),
        &reference,
    );
    assert!(
        faired < 0.5 * raw,
        "mean relative error of λ·A: {raw:.4} unfaired, {faired:.4} faired"
    );
}

#[test]
fn a_shape_scaled_by_a_power_of_two_gets_the_same_faired_spectrum_exactly() {
    let m = noisy(&icosphere(3), 0.05);
    let a = spectrum(&m, &params(1e-4)).unwrap();
    let mut big = m.clone();
    transform::scale(&mut big, 1024.0);
    let b = spectrum(&big, &params(1e-4)).unwrap();
    let (ca, cb) = (&a.components[0], &b.components[0]);
    for (x, y) in ca.values.iter().zip(&cb.values) {
        assert_eq!(*x, y * 1024.0 * 1024.0);
    }
    for (x, y) in ca.vectors.iter().zip(&cb.vectors) {
        assert_eq!(*x, y * 1024.0);
    }
}

#[test]
fn a_part_is_faired_on_its_own_whatever_lies_beside_it() {
    let body = noisy(&icosphere(3), 0.05);
    let mut ball = icosphere(2);
    transform::scale(&mut ball, 0.5);
    transform::translate(&mut ball, [4.0, 0.0, 0.0]);
    let mut both = body.clone();
    both.append(&ball);
    let alone = spectrum(&body, &params(1e-4)).unwrap();
    let with_ball = spectrum(&both, &params(1e-4)).unwrap();
    assert_eq!(with_ball.components.len(), 2);
    assert_eq!(alone.components[0], with_ball.components[0]);
    // ... while the shape as a whole did change: the body is faired, not left alone.
    let unfaired = spectrum(&body, &params(0.0)).unwrap();
    assert_ne!(unfaired.components[0].values, alone.components[0].values);
}

/// `fairing_only_noisy` (the index's default): a smooth mesh is described exactly as
/// without fairing, a noisy one exactly as with it, and a point cloud is not faired.
#[test]
fn only_noisy_fairing_leaves_a_smooth_mesh_as_given_and_fairs_a_noisy_one() {
    let only_noisy = SpectrumParams {
        fairing_only_noisy: true,
        ..params(1e-3)
    };
    let clean = icosphere(3);
    assert!(!heatseek_descriptor::roughness::looks_noisy(&clean));
    assert_eq!(only_noisy.for_shape(&clean), params(0.0));
    assert_eq!(
        spectrum(&clean, &only_noisy).unwrap(),
        spectrum(&clean, &params(0.0)).unwrap()
    );
    // Noise of about an edge (0.16 here) at every vertex: it bends both ways.
    let rough = noisy(&clean, 0.2);
    assert!(heatseek_descriptor::roughness::looks_noisy(&rough));
    assert_eq!(only_noisy.for_shape(&rough), params(1e-3));
    let faired = spectrum(&rough, &only_noisy).unwrap();
    assert_eq!(faired, spectrum(&rough, &params(1e-3)).unwrap());
    assert_ne!(faired, spectrum(&rough, &params(0.0)).unwrap());
    let cloud = heatseek_mesh::PointCloud {
        positions: rough.positions.clone(),
    };
    assert_eq!(only_noisy.for_shape(&cloud).fairing, 0.0);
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
    let reference = normalised(&spectrum(&clean, &params(0.0)).unwrap());
    let described = normalised(&spectrum(&spiky, &params(0.0)).unwrap());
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

/// A mesh is judged noisy or not once its spikes are put back: shot noise the spike rule
/// takes out leaves a smooth mesh, which is then described unfaired, exactly as the
/// despiked mesh is.
#[test]
fn shot_noise_the_spike_rule_takes_out_is_not_faired_as_well() {
    let only_noisy = SpectrumParams {
        fairing_only_noisy: true,
        ..params(1e-3)
    };
    let clean = icosphere(3); // edges ≈ 0.16 on the unit sphere
    let mut shot = clean.clone();
    // One vertex in eight moved 3 edges in or out along its normal (the radius).
    for (i, v) in (0..642).step_by(8).enumerate() {
        let f = if i % 2 == 0 { 1.5 } else { 0.5 };
        shot.positions[v] = shot.positions[v].map(|x| x * f);
    }
    assert!(heatseek_descriptor::roughness::looks_noisy(&shot));
    let Cow::Owned(fixed) = despiked(&shot) else {
        panic!("no spikes found")
    };
    assert!(!heatseek_descriptor::roughness::looks_noisy(&fixed));
    assert_eq!(only_noisy.for_shape(&shot), params(0.0));
    assert_eq!(
        spectrum(&shot, &only_noisy).unwrap(),
        spectrum(&fixed, &params(0.0)).unwrap()
    );
}
