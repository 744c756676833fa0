//! Spheres have a known spectrum: l(l+1)/r², multiplicity 2l+1.

use heatseek_mesh::subdivide::icosphere;
use heatseek_mesh::TriMesh;
use heatseek_spectral::{eigs, eigs_with_stats, laplacian, quality, EigOptions, MassKind};

fn scaled(m: &TriMesh, s: f64, shift: [f64; 3]) -> TriMesh {
    let mut out = m.clone();
    for p in &mut out.positions {
        for i in 0..3 {
            p[i] = p[i] * s + shift[i];
        }
    }
    out
}

/// `values[i]` is the unit sphere's l(l + 1) for l = ⌊√i⌋ (multiplicity 2l + 1), within
/// `rel` of it; `label` names the case.
fn assert_unit_sphere_spectrum(values: &[f64], rel: f64, label: &str) {
    for (i, &lam) in values.iter().enumerate() {
        let l = (i as f64).sqrt().floor();
        let exact = l * (l + 1.0);
        assert!(
            (lam - exact).abs() <= rel * exact,
            "{label}: λ_{i} = {lam}, expected {exact} (l = {l})"
        );
    }
}

/// Expected sorted spectrum of spheres of the given radii (first `k` values).
fn expected(radii: &[f64], k: usize) -> Vec<f64> {
    let mut v = Vec::new();
    for &r in radii {
        for l in 0..20u32 {
            for _ in 0..(2 * l + 1) {
                v.push((l * (l + 1)) as f64 / (r * r));
            }
        }
    }
    v.sort_by(f64::total_cmp);
    v.truncate(k);
    v
}

#[test]
fn unit_icosphere_spectrum_in_clusters() {
    // Level 4 (2562 vertices) is 1.2% off at l = 5 (discretization, O(h²)); level 5 is 0.3%.
    let s = icosphere(5);
    assert!(s.vertex_count() >= 2562);
    for kind in [MassKind::Barycentric, MassKind::Voronoi] {
        let lap = laplacian(&s, kind);
        let (ep, stats) = eigs_with_stats(&lap, 40, &EigOptions::default()).unwrap();
        assert!(!stats.dense, "the Lanczos path must be tested here");
        assert_eq!(ep.values[0], 0.0);
        assert_unit_sphere_spectrum(&ep.values[..36], 0.01, &format!("{kind:?}"));
        // Cluster l = 5 ends exactly at index 35: λ_36 belongs to l = 6 (42).
        assert!(ep.values[36] > 30.0 * 1.2, "λ_36 = {}", ep.values[36]);
        let q = quality(&lap, &ep);
        assert!(q.residual < 1e-10 && q.orthogonality < 1e-10, "{q:?}");
    }
}

#[test]
fn two_spheres_two_exact_zeros_and_the_union() {
    let s = icosphere(5);
    let mut m = scaled(&s, 1.0, [0.0; 3]);
    m.append(&scaled(&s, 2.0, [10.0, 0.0, 0.0]));
    let lap = laplacian(&m, MassKind::Barycentric);
    let k = 60;
    let (ep, stats) = eigs_with_stats(&lap, k, &EigOptions::default()).unwrap();
    assert!(!stats.dense);
    assert_eq!(stats.components, 2);
    let zeros = ep.values.iter().filter(|&&x| x < 1e-9).count();
    assert_eq!(zeros, 2, "{:?}", &ep.values[..4]);
    let want = expected(&[1.0, 2.0], k);
    for (i, (&got, &w)) in ep.values.iter().zip(&want).enumerate().skip(2) {
        assert!((got - w).abs() <= 0.01 * w, "λ_{i} = {got} expected {w}");
    }
    let q = quality(&lap, &ep);
    assert!(q.residual < 1e-10 && q.orthogonality < 1e-10, "{q:?}");
}

#[test]
fn lanczos_matches_dense() {
    let s = icosphere(3); // 642 vertices
    let mut m = scaled(&s, 1.0, [0.0; 3]);
    // A tiny extra component (a tetrahedron): 3 nonzero modes, an invariant subspace the
    // block Lanczos exhausts quickly.
    m.append(&TriMesh::new(
        vec![
            [5.0, 0.0, 0.0],
            [5.1, 0.0, 0.0],
            [5.0, 0.1, 0.0],
            [5.0, 0.0, 0.1],
        ],
        vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    ));
    let lap = laplacian(&m, MassKind::Voronoi);
    let k = 50;
    let dense = EigOptions {
        dense_below: 100_000,
        ..Default::default()
    };
    let sparse = EigOptions {
        dense_below: 0,
        ..Default::default()
    };
    let (a, sa) = eigs_with_stats(&lap, k, &dense).unwrap();
    let (b, sb) = eigs_with_stats(&lap, k, &sparse).unwrap();
    assert!(sa.dense && !sb.dense);
    assert_eq!(a.values[..2], [0.0, 0.0]);
    assert_eq!(b.values[..2], [0.0, 0.0]);
    for i in 0..k {
        let rel = (a.values[i] - b.values[i]).abs() / a.values[i].max(1e-300);
        assert!(
            rel < 1e-10 || a.values[i] == b.values[i],
            "λ_{i}: {} vs {}",
            a.values[i],
            b.values[i]
        );
    }
    for ep in [&a, &b] {
        let q = quality(&lap, ep);
        assert!(q.residual < 1e-10 && q.orthogonality < 1e-10, "{q:?}");
    }
}

#[test]
fn same_bits_with_one_and_two_threads() {
    let s = icosphere(4);
    let lap = laplacian(&s, MassKind::Barycentric);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| eigs(&lap, 30, &EigOptions::default()).unwrap())
    };
    let a = run(1);
    let b = run(2);
    assert_eq!(a.values, b.values);
    for j in 0..a.vectors.ncols() {
        for i in 0..a.vectors.nrows() {
            assert_eq!(a.vectors[(i, j)].to_bits(), b.vectors[(i, j)].to_bits());
        }
    }
}

#[test]
fn k_is_capped_and_tiny_meshes_work() {
    let m = TriMesh::new(
        vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        vec![[0, 1, 2]],
    );
    let lap = laplacian(&m, MassKind::Barycentric);
    let ep = eigs(&lap, 100, &EigOptions::default()).unwrap();
    assert_eq!(ep.values.len(), 3);
    assert_eq!(ep.values[0], 0.0);
    assert!(ep.values[1] > 0.0);
}

#[test]
fn a_few_vertices_of_almost_no_mass_do_not_move_the_shift_off_the_spectrum() {
    // A faired noisy mesh under the robust Laplacian had vertices whose mass was ten
    // orders below the median; with the shift relative to the mean of W_ii / A_i those few
    // set σ a million times past the wanted eigenvalues and Lanczos found none of them.
    let s = icosphere(4);
    let mut lap = laplacian(&s, MassKind::Barycentric);
    for v in [7, 100, 333, 600, 1500, 2400] {
        lap.mass[v] *= 1e-10;
    }
    let (ep, stats) = eigs_with_stats(&lap, 36, &EigOptions::default()).unwrap();
    assert!(!stats.dense, "the Lanczos path must be tested here");
    // σ stays below the first nonzero eigenvalue (2), not ~1e6 past it.
    assert!(
        stats.shift < 0.0 && -stats.shift < 0.1,
        "σ = {}",
        stats.shift
    );
    // Six vertices of no mass barely touch the smooth low modes: still l(l + 1).
    assert_eq!(ep.values[0], 0.0);
    assert_unit_sphere_spectrum(&ep.values, 0.02, "six massless vertices");
    // C = A^-½ W A^-½ is 1e10 larger at those six vertices, and so is the residual the
    // tolerance allows (measured: backward error 1.6e-8); orthogonality is unaffected.
    let q = quality(&lap, &ep);
    assert!(q.backward_error < 1e-6 && q.orthogonality < 1e-10, "{q:?}");
}
