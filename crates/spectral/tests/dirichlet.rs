//! The Dirichlet pencil: a unit square's cotangent Laplacian with its boundary vertices
//! fixed has the eigenvalues π²(m² + n²) (m, n ≥ 1) to discretisation error, no zero
//! mode, and `eigs_definite` finds them as the dense solve does.

use heatseek_mesh::TriMesh;
use heatseek_spectral::laplacian::dirichlet;
use heatseek_spectral::{eigs_definite, laplacian, EigOptions, MassKind};

/// The unit square as an n × n grid of squares, each cut along a diagonal.
fn square(n: usize) -> TriMesh {
    let mut m = TriMesh::default();
    for j in 0..=n {
        for i in 0..=n {
            m.positions
                .push([i as f64 / n as f64, j as f64 / n as f64, 0.0]);
        }
    }
    let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
    for j in 0..n {
        for i in 0..n {
            m.faces.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            m.faces.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    m
}

#[test]
fn a_square_with_its_boundary_fixed_has_the_dirichlet_spectrum() {
    let n = 40;
    let mesh = square(n);
    let lap = laplacian(&mesh, MassKind::Barycentric);
    let fixed: Vec<bool> = mesh
        .positions
        .iter()
        .map(|p| p[0] == 0.0 || p[1] == 0.0 || p[0] == 1.0 || p[1] == 1.0)
        .collect();
    let (d, kept) = dirichlet(&lap, &fixed);
    assert_eq!(kept.len(), (n - 1) * (n - 1));
    assert!(kept.iter().all(|&v| !fixed[v as usize]));
    let pi2 = std::f64::consts::PI.powi(2);
    let want = [2.0, 5.0, 5.0, 8.0, 10.0, 10.0].map(|x| x * pi2);
    // Above the dense threshold (Lanczos) and below it (dense): the same values.
    for dense_below in [0, 100_000] {
        let opts = EigOptions {
            dense_below,
            ..EigOptions::default()
        };
        let ep = eigs_definite(&d, 6, &opts).unwrap();
        for (got, want) in ep.values.iter().zip(want) {
            assert!(
                (got - want).abs() < 0.01 * want,
                "dense_below {dense_below}: {got} vs {want}"
            );
        }
        assert!(ep.values[0] > 0.0, "no zero mode: {:?}", ep.values);
    }
    // The Neumann pencil of the same square has its zero mode first.
    let neumann = heatseek_spectral::eigs(&lap, 2, &EigOptions::default()).unwrap();
    assert_eq!(neumann.values[0], 0.0);
    assert!((neumann.values[1] - pi2).abs() < 0.01 * pi2);
}
