//! Coarse meshes (`heatseek_descriptor::refine`): a cube of 8 vertices, an icosahedron
//! of 12, a flat pentagon, two cones sharing an apex and a file of tiny tetrahedra —
//! what CAD libraries are full of. Refined before the spectrum, their eigenvalues must be
//! those of the same surface meshed finely; only real noise is left out, and a mesh that
//! is all noise is refused with that reason.

use heatseek_descriptor::refine::prepare;
use heatseek_descriptor::{spectrum, ShapeSpectrum, SpectrumParams};
use heatseek_mesh::subdivide::{icosphere, subdivide_midpoint};
use heatseek_mesh::{transform, TriMesh};

/// The cube [0, 1]³ as CAD exports it: 8 vertices, 12 triangles.
pub fn cube() -> TriMesh {
    let p = (0..8)
        .map(|i| [(i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64])
        .collect();
    let f = vec![
        [0, 2, 1],
        [1, 2, 3],
        [4, 5, 6],
        [5, 7, 6],
        [0, 1, 4],
        [1, 5, 4],
        [2, 6, 3],
        [3, 6, 7],
        [0, 4, 2],
        [2, 4, 6],
        [1, 3, 5],
        [3, 7, 5],
    ];
    TriMesh::new(p, f)
}

/// The flat-faced icosahedron (12 vertices; not projected to the sphere).
fn icosahedron() -> TriMesh {
    icosphere(0)
}

fn fine(m: &TriMesh, levels: usize) -> TriMesh {
    let mut m = m.clone();
    for _ in 0..levels {
        m = subdivide_midpoint(&m);
    }
    m
}

fn values(s: &ShapeSpectrum) -> Vec<f64> {
    assert_eq!(s.components.len(), 1);
    s.components[0].values.clone()
}

/// Largest relative error of λ_1..λ_m (λ_0 = 0 skipped) against the reference.
fn rel_err(a: &[f64], b: &[f64], m: usize) -> f64 {
    (1..=m)
        .map(|i| ((a[i] - b[i]) / b[i]).abs())
        .fold(0.0, f64::max)
}

#[test]
fn refined_cube_and_icosahedron_have_the_fine_mesh_eigenvalues() {
    let sp = SpectrumParams::default();
    let off = SpectrumParams {
        refine_faces: 0,
        ..SpectrumParams::default()
    };
    // References: 24578 and 10242 vertices (the cube's is the slow part of this test).
    for (name, coarse, levels, tol10, tol30) in [
        ("cube", cube(), 6, 0.01, 0.025),
        ("icosahedron", icosahedron(), 5, 0.02, 0.05),
    ] {
        let s = spectrum(&coarse, &sp).unwrap();
        assert_eq!(s.refinement.refined_components, 1, "{name}");
        assert!(s.n_vertices >= 600, "{name}: {}", s.n_vertices);
        assert!((s.components[0].area - coarse.total_area()).abs() < 1e-12);
        let reference = spectrum(&fine(&coarse, levels), &off).unwrap();
        let (a, b) = (values(&s), values(&reference));
        let (e10, e30, e100) = (
            rel_err(&a, &b, 10),
            rel_err(&a, &b, 30),
            rel_err(&a, &b, a.len().min(b.len()) - 1),
        );
        println!(
            "{name}: refined to {} vertices; max relative error vs {} vertices: λ1..10 {e10:.2e}, λ1..30 {e30:.2e}, λ1..{} {e100:.2e}",
            s.n_vertices,
            reference.n_vertices,
            a.len() - 1
        );
        assert!(e10 < tol10, "{name}: λ1..10 off by {e10}");
        assert!(e30 < tol30, "{name}: λ1..30 off by {e30}");
        // Unrefined, the coarse mesh is refused (under 50 vertices) with that reason.
        let e = spectrum(&coarse, &off).unwrap_err().to_string();
        assert!(e.contains("under 50 vertices"), "{e}");
    }
}

#[test]
fn refining_is_idempotent_and_keeps_fine_meshes_as_they_are() {
    let sp = SpectrumParams::default();
    let c = cube();
    let (once, r, _) = prepare(&c, &sp).unwrap();
    assert_eq!(r.refined_components, 1);
    assert_eq!(once.positions[..8], cube().positions[..]);
    let (again, r2, _) = prepare(&once, &sp).unwrap();
    assert_eq!(r2.refined_components, 0);
    assert!(matches!(again, std::borrow::Cow::Borrowed(_)));
    let ball = icosphere(5); // 10242 vertices: untouched
    let (m, r, _) = prepare(&ball, &sp).unwrap();
    assert_eq!(r.note(), None);
    assert_eq!(m.vertex_count(), ball.vertex_count());
}

#[test]
fn a_pentagon_and_two_cones_sharing_an_apex_are_described() {
    let sp = SpectrumParams::default();
    let pentagon = TriMesh::new(
        (0..5)
            .map(|i| {
                let a = i as f64 * std::f64::consts::TAU / 5.0;
                [a.cos(), a.sin(), 0.0]
            })
            .collect(),
        vec![[0, 1, 2], [0, 2, 3], [0, 3, 4]],
    );
    let s = spectrum(&pentagon, &sp).unwrap();
    assert!(s.components[0].k() > 50, "{}", s.components[0].k());
    // Two cones, apex to apex (one component, a non-manifold vertex), 6 sides each.
    let mut p = vec![[0.0, 0.0, 0.0]];
    let mut f = Vec::new();
    for (z, base) in [(1.0, 1u32), (-1.0, 7)] {
        for i in 0..6 {
            let a = i as f64 * std::f64::consts::TAU / 6.0;
            p.push([a.cos(), a.sin(), z]);
        }
        for i in 0..6 {
            f.push([0, base + i, base + (i + 1) % 6]);
        }
    }
    let cones = TriMesh::new(p, f);
    let s = spectrum(&cones, &sp).unwrap();
    assert_eq!(s.components.len(), 1);
    assert!(!s.components[0].too_small);
    assert!(s.refinement.note().unwrap().contains("refined 1 of 1"));
}

fn tetra(at: [f64; 3], size: f64) -> TriMesh {
    let mut t = TriMesh::new(
        vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ],
        vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    );
    transform::scale(&mut t, size);
    transform::translate(&mut t, at);
    t
}

#[test]
fn only_noise_is_left_out_and_all_noise_is_refused_with_its_cause() {
    let sp = SpectrumParams::default();
    // 3000 tiny tetrahedra: every one is noise.
    let mut dust = TriMesh::default();
    for i in 0..3000 {
        dust.append(&tetra([(i % 50) as f64, (i / 50) as f64, 0.0], 0.01));
    }
    let e = spectrum(&dust, &sp).unwrap_err().to_string();
    assert!(
        e.contains("all 3000 connected component(s) are noise") && e.contains("under 50 vertices"),
        "{e}"
    );
    // A cube with 3 crumbs: the cube is refined, the crumbs are left out and counted.
    let mut m = cube();
    for i in 0..3 {
        m.append(&tetra([3.0 + i as f64, 0.0, 0.0], 0.01));
    }
    let s = spectrum(&m, &sp).unwrap();
    let r = &s.refinement;
    assert_eq!(
        (r.refined_components, r.noise_components, r.noise_vertices),
        (1, 3, 12)
    );
    let note = r.note().unwrap();
    assert!(
        note.contains("left out 3 noise component(s) (12 vertices"),
        "{note}"
    );
    // A chair-like shape of boxes: nothing is noise, every part is refined.
    let mut chair = TriMesh::default();
    for (size, at) in [
        ([1.0, 1.0, 0.1], [0.0, 0.0, 1.0]),
        ([1.0, 0.1, 1.0], [0.0, 0.9, 1.1]),
        ([0.1, 0.1, 1.0], [0.0, 0.0, 0.0]),
        ([0.1, 0.1, 1.0], [0.9, 0.0, 0.0]),
        ([0.1, 0.1, 1.0], [0.0, 0.9, 0.0]),
        ([0.1, 0.1, 1.0], [0.9, 0.9, 0.0]),
    ] {
        let mut b = cube();
        for p in &mut b.positions {
            for i in 0..3 {
                p[i] = p[i] * size[i] + at[i];
            }
        }
        chair.append(&b);
    }
    let s = spectrum(&chair, &sp).unwrap();
    assert_eq!(s.refinement.refined_components, 6);
    assert_eq!(s.refinement.noise_components, 0);
    assert!(s.components.iter().all(|c| !c.too_small && c.k() > 20));
}
