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
