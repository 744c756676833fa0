//! Cotangent stiffness and lumped mass (libigl's `cotmatrix` negated, and `massmatrix`).

use heatseek_mesh::TriMesh;
use serde::{Deserialize, Serialize};

/// Which lumped (diagonal) mass matrix to build. Both match libigl to rounding.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MassKind {
    /// One third of every incident triangle's area (libigl `MASSMATRIX_TYPE_BARYCENTRIC`,
    /// refpy backend `igl-bary`). The default: simple, always positive, remeshing-stable.
    #[default]
    Barycentric,
    /// Meyer et al. 2003 mixed Voronoi areas (libigl `MASSMATRIX_TYPE_VORONOI`, refpy backend
    /// `igl`): circumcentric areas in non-obtuse triangles; in an obtuse triangle the obtuse
    /// corner gets half the area and the other two a quarter each.
    Voronoi,
}

/// The discrete Laplace–Beltrami operator of a triangle mesh as the pencil (W, A):
/// `W φ = λ A φ`.
#[derive(Clone, Debug)]
pub struct Laplacian {
    /// Cotangent stiffness W, symmetric positive semi-definite, CSC, both triangles stored:
    /// `W_ij = −(cot α_ij + cot β_ij)/2` for an interior edge, `−cot α_ij / 2` for a boundary
    /// edge (natural Neumann condition), `W_ii = −Σ_j W_ij` (rows sum to zero). Every mesh
    /// edge is a stored entry, even where the cotangents cancel to 0, so the sparsity pattern
    /// is the mesh graph (the eigensolver reads components from it).
    pub stiffness: sprs::CsMat<f64>,
    /// Lumped diagonal mass A (vertex areas), one entry per vertex.
    pub mass: Vec<f64>,
}

impl Laplacian {
    /// Number of unknowns (vertices).
    pub fn len(&self) -> usize {
        self.mass.len()
    }

    /// True for a Laplacian of a mesh without vertices.
    pub fn is_empty(&self) -> bool {
        self.mass.is_empty()
    }
}

/// A face is treated as degenerate — and contributes nothing to W or A — when its double area
/// is at most this fraction of its longest squared edge (or not finite). Its cotangents would
/// otherwise be ±∞ or NaN.
pub const DEGENERATE_FACE_RATIO: f64 = 1e-14;

/// Builds the cotangent stiffness W and the lumped mass A of `mesh`.
///
/// Conventions are libigl's: corner cotangents from squared edge lengths,
/// `cot α = (b² + c² − a²) / (2·dblA)` with `dblA` twice the triangle area (from Heron's
/// formula on sorted lengths, as libigl's `doublearea`), so `W_ij` gets `−cot/2` per incident
/// triangle.
///
/// Clamp: a face whose double area is `≤ DEGENERATE_FACE_RATIO · (longest edge)²`, or whose
/// lengths are not finite, is skipped (no stiffness, no mass). The area is Heron's from the
/// lengths (libigl's), or the cross product's for slivers too thin for Heron. Meshes that passed
/// `heatseek_mesh` validation have none; this only guarantees that W and A never hold NaN or
/// infinity. A vertex whose every face was skipped gets mass 0, which [`crate::eigs`] reports
/// as an error instead of dividing by it. Large but finite cotangents of needle triangles are
/// kept (as libigl does), so results stay comparable with the reference.
pub fn laplacian(mesh: &TriMesh, kind: MassKind) -> Laplacian {
    let n = mesh.vertex_count();
    let mut mass = vec![0.0f64; n];
    // Assemble directly into CSC: count per column, then fill, then sum duplicates per column.
    // (Deterministic and sequential: the order of additions is the face order.)
    let mut trip: Vec<(u32, u32, f64)> = Vec::with_capacity(mesh.faces.len() * 6);
    let mut diag = vec![0.0f64; n];
    for f in &mesh.faces {
        let idx = [f[0] as usize, f[1] as usize, f[2] as usize];
        if idx.iter().any(|&v| v >= n) || idx[0] == idx[1] || idx[1] == idx[2] || idx[0] == idx[2] {
            continue;
        }
        let p = idx.map(|v| mesh.positions[v]);
        // Squared length of the edge opposite corner i.
        let l2 = [
            sq_dist(p[1], p[2]),
            sq_dist(p[2], p[0]),
            sq_dist(p[0], p[1]),
        ];
        let l = l2.map(f64::sqrt);
        let lmax2 = l2[0].max(l2[1]).max(l2[2]);
        let mut dbla = double_area_from_lengths(l);
        if dbla <= DEGENERATE_FACE_RATIO * lmax2 {
            // Heron's formula cannot resolve a sliver from rounded lengths (height below
            // ~1e-8 of the longest edge gives 0); the cross product can, and it is what
            // `heatseek_mesh::validate::clean` keeps a face by. Without this, a clean mesh
            // of such slivers got mass 0 at every vertex (a `pipeline_small` fuzz finding).
            dbla = cross_double_area(p);
        }
        if !(dbla.is_finite() && lmax2.is_finite()) || dbla <= DEGENERATE_FACE_RATIO * lmax2 {
            continue;
        }
        // cot of the angle at corner i, halved: (l_j² + l_k² − l_i²) / (4 dblA).
        for i in 0..3 {
            let (j, k) = ((i + 1) % 3, (i + 2) % 3);
            let half_cot = (l2[j] + l2[k] - l2[i]) / (4.0 * dbla);
            let (a, b) = (idx[j], idx[k]);
            trip.push((a as u32, b as u32, -half_cot));
            trip.push((b as u32, a as u32, -half_cot));
            diag[a] += half_cot;
            diag[b] += half_cot;
        }
        match kind {
            MassKind::Barycentric => {
                let third = dbla / 6.0;
                for &v in &idx {
                    mass[v] += third;
                }
            }
            MassKind::Voronoi => {
                let q = voronoi_quads(l, l2, dbla);
                for c in 0..3 {
                    mass[idx[c]] += q[c];
                }
            }
        }
    }
    for (i, d) in diag.iter().enumerate() {
        trip.push((i as u32, i as u32, *d));
    }
    Laplacian {
        stiffness: assemble_csc(n, trip),
        mass,
    }
}

/// The pencil with the Dirichlet condition on the vertices where `fixed` is true (a
/// surface's boundary): their rows and columns removed. Returns it and, for each kept
/// unknown, its vertex. Eigenvectors of the result are zero on the fixed vertices.
pub fn dirichlet(lap: &Laplacian, fixed: &[bool]) -> (Laplacian, Vec<u32>) {
    let n = lap.len();
    let kept: Vec<u32> = (0..n as u32).filter(|&v| !fixed[v as usize]).collect();
    let mut new_id = vec![u32::MAX; n];
    for (i, &v) in kept.iter().enumerate() {
        new_id[v as usize] = i as u32;
    }
    let mut tri = sprs::TriMat::new((kept.len(), kept.len()));
    for (j, col) in lap.stiffness.outer_iterator().enumerate() {
        if new_id[j] == u32::MAX {
            continue;
        }
        for (i, &w) in col.iter() {
            if new_id[i] != u32::MAX {
                tri.add_triplet(new_id[i] as usize, new_id[j] as usize, w);
            }
        }
    }
    let mass = kept.iter().map(|&v| lap.mass[v as usize]).collect();
    (
        Laplacian {
            stiffness: tri.to_csc(),
            mass,
        },
        kept,
    )
}

fn sq_dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
}

/// Twice the area as |(p1 − p0) × (p2 − p0)|, with the helpers
/// `heatseek_mesh::validate::clean` computes it with.
fn cross_double_area(p: [[f64; 3]; 3]) -> f64 {
    use heatseek_mesh::{cross, norm, sub};
    norm(cross(sub(p[1], p[0]), sub(p[2], p[0])))
}

/// Twice the area from the three edge lengths, Kahan's stable Heron formula on sorted lengths
/// (libigl `doublearea` from lengths). Returns 0 for (numerically) impossible triangles.
fn double_area_from_lengths(l: [f64; 3]) -> f64 {
    let mut s = l;
    s.sort_by(|x, y| y.total_cmp(x)); // a ≥ b ≥ c
    let (a, b, c) = (s[0], s[1], s[2]);
    let arg = (a + (b + c)) * (c - (a - b)) * (c + (a - b)) * (a + (b - c));
    if arg > 0.0 {
        0.5 * arg.sqrt()
    } else {
        0.0
    }
}

/// libigl's mixed Voronoi corner areas of one triangle (`massmatrix` VORONOI branch).
fn voronoi_quads(l: [f64; 3], l2: [f64; 3], dbla: f64) -> [f64; 3] {
    let cos = [
        (l2[2] + l2[1] - l2[0]) / (l[1] * l[2] * 2.0),
        (l2[0] + l2[2] - l2[1]) / (l[2] * l[0] * 2.0),
        (l2[1] + l2[0] - l2[2]) / (l[0] * l[1] * 2.0),
    ];
    let mut bary = [cos[0] * l[0], cos[1] * l[1], cos[2] * l[2]];
    let s = bary[0] + bary[1] + bary[2];
    for b in &mut bary {
        *b /= s;
    }
    let partial = bary.map(|b| b * dbla * 0.5);
    let mut q = [
        (partial[1] + partial[2]) * 0.5,
        (partial[2] + partial[0]) * 0.5,
        (partial[0] + partial[1]) * 0.5,
    ];
    for (c, &cc) in cos.iter().enumerate() {
        if cc < 0.0 {
            q = [0.125 * dbla; 3];
            q[c] = 0.25 * dbla;
        }
    }
    q
}

/// CSC from (row, col, value) triplets, duplicates summed in input order, rows sorted.
pub(crate) fn assemble_csc(n: usize, mut trip: Vec<(u32, u32, f64)>) -> sprs::CsMat<f64> {
    // Stable sort keeps the summation order of duplicates = face order: deterministic.
    trip.sort_by_key(|&(r, c, _)| (c, r));
    let mut indptr = vec![0usize; n + 1];
    let mut indices = Vec::with_capacity(trip.len() / 2 + n);
    let mut data: Vec<f64> = Vec::with_capacity(trip.len() / 2 + n);
    let mut last: Option<(u32, u32)> = None;
    for (r, c, v) in trip {
        if last == Some((r, c)) {
            *data.last_mut().expect("entry exists") += v;
        } else {
            indices.push(r as usize);
            data.push(v);
            indptr[c as usize + 1] += 1;
            last = Some((r, c));
        }
    }
    for c in 0..n {
        indptr[c + 1] += indptr[c];
    }
    sprs::CsMat::new_csc((n, n), indptr, indices, data)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tetra() -> TriMesh {
        TriMesh::new(
            vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 0.0, 1.0],
            ],
            vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        )
    }

    #[test]
    fn a_sliver_that_clean_keeps_gets_mass_and_finite_weights() {
        // Height 1e-10 of the longest edge: above clean's zero-area cut (1e-12), far below
        // what Heron's formula resolves from rounded lengths (it gives 0 here).
        let m = TriMesh::new(
            vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.3, 1e-10, 0.0]],
            vec![[0, 1, 2]],
        );
        let (m, _) = heatseek_mesh::validate::clean(m).expect("clean keeps the sliver");
        assert_eq!(m.faces.len(), 1);
        let l2 = [0.49 + 1e-20, 0.09 + 1e-20, 1.0];
        assert!(double_area_from_lengths(l2.map(f64::sqrt)) <= DEGENERATE_FACE_RATIO);
        for kind in [MassKind::Barycentric, MassKind::Voronoi] {
            let l = laplacian(&m, kind);
            assert!(
                l.mass.iter().all(|&a| a > 0.0 && a.is_finite()),
                "{kind:?} {:?}",
                l.mass
            );
            let total: f64 = l.mass.iter().sum();
            assert!((total - 0.5e-10).abs() < 1e-20, "{kind:?} {total}");
            assert!(l.stiffness.data().iter().all(|w| w.is_finite()));
        }
    }

    #[test]
    fn rows_sum_to_zero_symmetric_and_mass_is_area() {
        let m = tetra();
        for kind in [MassKind::Barycentric, MassKind::Voronoi] {
            let l = laplacian(&m, kind);
            let w = l.stiffness.to_dense();
            for i in 0..4 {
                let s: f64 = (0..4).map(|j| w[[i, j]]).sum();
                assert!(s.abs() < 1e-14, "row {i} sums to {s}");
                for j in 0..4 {
                    assert_eq!(w[[i, j]], w[[j, i]]);
                }
            }
            let total: f64 = l.mass.iter().sum();
            assert!((total - m.total_area()).abs() < 1e-14, "{kind:?} {total}");
        }
    }

    #[test]
    fn right_triangle_cotangents() {
        // Corner 0 has the right angle: cot = 0, the other two corners 45°: cot = 1.
        let m = TriMesh::new(
            vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            vec![[0, 1, 2]],
        );
        let l = laplacian(&m, MassKind::Voronoi);
        let w = l.stiffness.to_dense();
        assert!((w[[1, 2]] - 0.0).abs() < 1e-15); // opposite the right angle
        assert!((w[[0, 1]] + 0.5).abs() < 1e-15); // boundary edge: its single cot/2
        assert!((w[[0, 2]] + 0.5).abs() < 1e-15);
        // Right triangle: circumcentre at the hypotenuse midpoint: corner 0 gets 1/4,
        // corners 1 and 2 get 1/8 each (area 1/2).
        assert!((l.mass[0] - 0.25).abs() < 1e-15, "{:?}", l.mass);
        assert!((l.mass[1] - 0.125).abs() < 1e-15);
    }

    #[test]
    fn obtuse_triangle_mixed_area() {
        let m = TriMesh::new(
            vec![[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [1.0, 0.2, 0.0]],
            vec![[0, 1, 2]],
        );
        let l = laplacian(&m, MassKind::Voronoi);
        let area = 0.2;
        assert!((l.mass[2] - area / 2.0).abs() < 1e-15);
        assert!((l.mass[0] - area / 4.0).abs() < 1e-15);
    }

    #[test]
    fn degenerate_faces_give_no_nan() {
        let m = TriMesh::new(
            vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [2.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
            ],
            vec![[0, 1, 2], [0, 1, 3], [1, 1, 3]],
        );
        for kind in [MassKind::Barycentric, MassKind::Voronoi] {
            let l = laplacian(&m, kind);
            assert!(l.stiffness.data().iter().all(|x| x.is_finite()));
            assert!(l.mass.iter().all(|x| x.is_finite()));
            assert_eq!(l.mass[2], 0.0);
        }
    }
}
