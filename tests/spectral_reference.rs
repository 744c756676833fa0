//! heatseek-spectral against the Python reference (libigl + scipy eigsh) on the three
//! reference poses: tests/data/reference/{cat,horse,lion}-reference.json.

use heatseek_mesh::TriMesh;
use heatseek_spectral::{eigs_with_stats, laplacian, quality, EigOptions, MassKind};

/// The fixture mesh as the file has it (no repair): vertex ids and the Laplacian are the
/// reference's, which read the OBJ in file order without welding (the fixtures hold that
/// order bit for bit: tests/data/README.md).
fn read_raw(path: &std::path::Path) -> TriMesh {
    let data = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    heatseek_mesh::io::read_bytes(&data, heatseek_mesh::Format::Ply)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn reference(class: &str) -> serde_json::Value {
    let p = heatseek_suite::fixtures().reference(class);
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&text).unwrap()
}

fn check(class: &str) {
    let mesh = read_raw(&heatseek_suite::fixtures().pose(class, "reference"));
    let refj = reference(class);
    assert_eq!(
        refj["checks"]["n_vertices"].as_u64().unwrap() as usize,
        mesh.vertex_count()
    );
    for (backend, kind) in [
        ("igl-bary", MassKind::Barycentric),
        ("igl", MassKind::Voronoi),
    ] {
        let want: Vec<f64> = refj["backends"][backend]["eigenvalues"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert_eq!(want.len(), 100);
        let lap = laplacian(&mesh, kind);
        let (ep, stats) = eigs_with_stats(&lap, 100, &EigOptions::default()).unwrap();
        assert!(!stats.dense);
        assert_eq!(ep.values.len(), 100);
        let floor = 1e-6 * want[99];
        let mut worst = 0.0f64;
        for (i, (&got, &want)) in ep.values.iter().zip(&want).enumerate() {
            if want >= floor {
                let rel = (got - want).abs() / want;
                worst = worst.max(rel);
                assert!(
                    rel <= 1e-8,
                    "{class}/{backend}: λ_{i} = {got} vs reference {want} (rel {rel:e})"
                );
            } else {
                assert!(got < floor, "{class}/{backend}: λ_{i} = {got}");
            }
        }
        let q = quality(&lap, &ep);
        eprintln!(
            "{class}/{backend}: max rel diff {worst:.2e}, {q:?}, restarts {}, applications {}",
            stats.restarts, stats.operator_applications
        );
        assert!(q.residual <= 1e-10, "{class}/{backend}: {q:?}");
        assert!(q.orthogonality <= 1e-10, "{class}/{backend}: {q:?}");
    }
}

#[test]
fn cat_matches_reference() {
    check("cat");
}

#[test]
fn horse_matches_reference() {
    check("horse");
}

#[test]
fn lion_matches_reference() {
    check("lion");
}

/// The robust Laplacian (Sharp & Crane 2020) against `robust_laplacian` 1.1.0's
/// eigenvalues (refpy backend `robust`, mollify 1e-5): relative 1e-6, and every
/// off-diagonal weight ≥ 0 where the cotangent Laplacian has thousands of negative ones.
fn check_robust(class: &str) {
    let mesh = read_raw(&heatseek_suite::fixtures().pose(class, "reference"));
    let refj = reference(class);
    let want: Vec<f64> = refj["backends"]["robust"]["eigenvalues"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(want.len(), 100);
    let (lap, st) = heatseek_spectral::robust_laplacian_with_stats(
        &mesh,
        heatseek_spectral::robust::DEFAULT_MOLLIFY,
    );
    let positive = |l: &heatseek_spectral::Laplacian| {
        l.stiffness
            .iter()
            .filter(|(v, (r, c))| r != c && **v > 0.0)
            .count()
    };
    let cot = laplacian(&mesh, MassKind::Barycentric);
    assert!(
        positive(&cot) > 1000,
        "{class}: the cotan Laplacian has negative weights"
    );
    assert_eq!(positive(&lap), 0, "{class}: robust weights must all be ≥ 0");
    let area: f64 = lap.mass.iter().sum();
    assert!((area - mesh.total_area()).abs() < 1e-9 * area);
    let (ep, _) = eigs_with_stats(&lap, 100, &EigOptions::default()).unwrap();
    let (cot_ep, _) = eigs_with_stats(&cot, 100, &EigOptions::default()).unwrap();
    let floor = 1e-6 * want[99];
    let (mut worst, mut cot_worst) = (0.0f64, 0.0f64);
    for (i, &w) in want.iter().enumerate().take(100) {
        if w < floor {
            assert!(ep.values[i] < floor, "{class}: λ_{i} = {}", ep.values[i]);
            continue;
        }
        let rel = (ep.values[i] - w).abs() / w;
        worst = worst.max(rel);
        cot_worst = cot_worst.max((cot_ep.values[i] - w).abs() / w);
        assert!(
            rel <= 1e-6,
            "{class}/robust: λ_{i} = {} vs reference {} (rel {rel:e})",
            ep.values[i],
            want[i]
        );
    }
    eprintln!(
        "{class}/robust: {} flips, max rel diff to the reference {worst:.2e} (cotan vs the robust \
         reference: {cot_worst:.2e})",
        st.flips
    );
}

#[test]
fn robust_cat_matches_reference() {
    check_robust("cat");
}

#[test]
fn robust_horse_matches_reference() {
    check_robust("horse");
}

#[test]
fn robust_lion_matches_reference() {
    check_robust("lion");
}
