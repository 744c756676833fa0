//! Disjoint parts (DESIGN.md): a sphere above a separate box, one mesh, two components.
//! Exact SI-HKS is invariant to scaling either part; a shared set of K eigenpairs is not.
//! Small meshes (≈ 550 vertices) so the dense eigensolver path keeps this fast.

use heatseek_descriptor::{
    band, choose_window, sihks, spectrum, Descriptors, SiHksParams, SpectrumParams,
};
use heatseek_mesh::subdivide::icosphere;
use heatseek_mesh::{transform, TriMesh};

/// The surface of the cube [-1, 1]^3 with an m × m grid on every face (6m² + 2 vertices).
fn grid_box(m: usize) -> TriMesh {
    let mut id = std::collections::HashMap::new();
    let mut positions = Vec::new();
    let mut faces = Vec::new();
    let mut vid = |p: [i64; 3], positions: &mut Vec<[f64; 3]>| -> u32 {
        *id.entry(p).or_insert_with(|| {
            positions.push(p.map(|x| 2.0 * x as f64 / m as f64 - 1.0));
            (positions.len() - 1) as u32
        })
    };
    let m = m as i64;
    for axis in 0..3 {
        for side in [0, m] {
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            for i in 0..m {
                for j in 0..m {
                    let mut q = [[0i64; 3]; 4];
                    for (c, (di, dj)) in [(0, 0), (1, 0), (1, 1), (0, 1)].into_iter().enumerate() {
                        q[c][axis] = side;
                        q[c][u] = i + di;
                        q[c][v] = j + dj;
                    }
                    let q = q.map(|p| vid(p, &mut positions));
                    faces.push([q[0], q[1], q[2]]);
                    faces.push([q[0], q[2], q[3]]);
                }
            }
        }
    }
    TriMesh::new(positions, faces)
}

/// Sphere (icosphere level 2, 162 vertices) centred at (0, 0, 4) with radius `r`, then the
/// box (8 × 8 grid per face, 386 vertices). Returns the mesh and the sphere's vertex count.
fn sphere_above_box(r: f64) -> (TriMesh, usize) {
    let mut s = icosphere(2);
    transform::scale(&mut s, r);
    transform::translate(&mut s, [0.0, 0.0, 4.0]);
    let ns = s.vertex_count();
    s.append(&grid_box(8));
    (s, ns)
}

fn rel(a: &Descriptors, b: &Descriptors, vs: std::ops::Range<usize>) -> f64 {
    let mut sum = 0.0;
    let mut n = 0;
    for v in vs {
        let (x, y) = (a.row(v), b.row(v));
        let den = x.iter().map(|&u| (u as f64).powi(2)).sum::<f64>().sqrt();
        assert!(den > 1e-12, "vertex {v} has an all-zero descriptor");
        let num = x
            .iter()
            .zip(y)
            .map(|(&u, &w)| (u as f64 - w as f64).powi(2))
            .sum::<f64>()
            .sqrt();
        sum += num / den;
        n += 1;
    }
    sum / n as f64
}

/// Descriptors of the original and of a changed copy, with the window a library of the
/// original would choose (its band, 0.01×..100×, step 1/8).
fn pair(changed: &TriMesh, per_component: bool) -> (Descriptors, Descriptors) {
    let (orig, _) = sphere_above_box(1.0);
    let sp = SpectrumParams {
        per_component,
        ..Default::default()
    };
    let s0 = spectrum(&orig, &sp).unwrap();
    let s1 = spectrum(changed, &sp).unwrap();
    let window = choose_window(&[band(&s0)], (0.01, 100.0), 0.125);
    let p = SiHksParams {
        window,
        ..Default::default()
    };
    (sihks(&s0, &p), sihks(&s1, &p))
}

#[test]
fn whole_mesh_scaled_by_two_keeps_every_descriptor() {
    let (mut m, _) = sphere_above_box(1.0);
    transform::scale(&mut m, 2.0);
    let (a, b) = pair(&m, true);
    let r = rel(&a, &b, 0..a.len());
    println!("whole mesh x2, per component: mean relative change {r:.2e}");
    assert!(r < 1e-3, "{r}");
}

/// Only the sphere scaled by 2 (about its centre): (box change, sphere change).
fn sphere_only(per_component: bool) -> (f64, f64) {
    let (m, ns) = sphere_above_box(2.0);
    let (a, b) = pair(&m, per_component);
    (rel(&a, &b, ns..a.len()), rel(&a, &b, 0..ns))
}

#[test]
fn only_the_sphere_scaled_keeps_both_parts_with_per_component_spectra() {
    let (boxr, sphr) = sphere_only(true);
    println!("sphere x2, per component: box {boxr:.2e}, sphere {sphr:.2e}");
    assert!(boxr < 1e-3, "box changed by {boxr}");
    assert!(sphr < 1e-3, "sphere changed by {sphr}");
}

/// The published failure, reproduced: with one shared set of K = 100 eigenpairs the
/// untouched box's descriptors move when the sphere grows (its share of the 100 changes).
#[test]
fn only_the_sphere_scaled_fails_with_shared_eigenpairs() {
    let (boxr, sphr) = sphere_only(false);
    println!("sphere x2, shared K: box {boxr:.2e}, sphere {sphr:.2e}");
    assert!(
        boxr >= 1e-3 || sphr >= 1e-3,
        "shared eigenpairs passed the disjoint-parts test (box {boxr}, sphere {sphr}): \
         the test no longer shows why spectra are per component"
    );
}

#[test]
fn tiny_and_faceless_components_are_zero_and_flagged_never_nan() {
    let (mut m, ns) = sphere_above_box(1.0);
    let n_main = m.vertex_count();
    // 12 vertices and a tiny share of the area: noise (left out, not refined).
    let mut tiny = icosphere(0);
    transform::scale(&mut tiny, 0.01);
    transform::translate(&mut tiny, [5.0, 0.0, 0.0]);
    m.append(&tiny);
    m.positions.push([9.0, 9.0, 9.0]); // a vertex in no face
    let s = spectrum(&m, &SpectrumParams::default()).unwrap();
    assert_eq!(s.components.len(), 4);
    assert_eq!(s.refinement.noise_components, 2, "{:?}", s.refinement);
    let p = SiHksParams {
        window: choose_window(&[band(&s)], (0.01, 100.0), 0.125),
        ..Default::default()
    };
    let d = sihks(&s, &p);
    assert!(d.values.iter().all(|x| x.is_finite()));
    for v in n_main..m.vertex_count() {
        assert!(!d.valid[v], "vertex {v} should be flagged");
        assert!(d.row(v).iter().all(|&x| x == 0.0));
    }
    assert!(d.valid[..n_main].iter().all(|&x| x));
    // The big parts are unaffected by the debris: bit-identical rows (same window).
    let clean = spectrum(&sphere_above_box(1.0).0, &SpectrumParams::default()).unwrap();
    let d0 = sihks(&clean, &p);
    // (The sphere is refined in both: its added vertices follow all of the file's own.)
    assert_eq!(s.refinement.added_vertices, clean.refinement.added_vertices);
    let own = m.vertex_count() * d.dim;
    assert_eq!(&d.values[..n_main * d.dim], &d0.values[..n_main * d.dim]);
    assert_eq!(&d.values[own..], &d0.values[n_main * d.dim..]);
    assert!(d.vertex_area[ns] > 0.0);
}

/// Measures what the 50-vertex threshold rests on: the SI-HKS of coarse icospheres
/// against the 642-vertex one (a sphere's vertices all look alike, so compare the mean).
#[test]
fn small_sphere_resolution() {
    let desc = |level: u32| {
        let m = icosphere(level);
        let s = spectrum(
            &m,
            &SpectrumParams {
                min_component_vertices: 0,
                refine_faces: 0,
                ..Default::default()
            },
        )
        .unwrap();
        let p = SiHksParams::default();
        let d = sihks(&s, &p);
        let mut mean = vec![0.0f64; d.dim];
        let mut spread = 0.0;
        for v in 0..d.len() {
            for (j, x) in d.row(v).iter().enumerate() {
                mean[j] += *x as f64 / d.len() as f64;
            }
        }
        for v in 0..d.len() {
            let r: f64 = d
                .row(v)
                .iter()
                .zip(&mean)
                .map(|(&x, m)| (x as f64 - m).powi(2))
                .sum();
            spread += r.sqrt() / d.len() as f64;
        }
        (m.vertex_count(), mean, spread)
    };
    let (_, fine, _) = desc(3);
    let norm = fine.iter().map(|x| x * x).sum::<f64>().sqrt();
    let mut diffs = Vec::new();
    for level in 0..3 {
        let (n, mean, spread) = desc(level);
        let d = mean
            .iter()
            .zip(&fine)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt()
            / norm;
        println!("icosphere level {level} ({n:4} vertices): relative difference to 642-vertex {d:.3}, spread over vertices {:.3}", spread / norm);
        diffs.push(d);
    }
    // Coarser is worse: the measurement the threshold rests on is monotone.
    assert!(diffs[0] > diffs[1] && diffs[1] > diffs[2], "{diffs:?}");
}
