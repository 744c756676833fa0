//! The robust Laplacian of Sharp & Crane 2020 ("A Laplacian for Nonmanifold Triangle
//! Meshes"), as the `robust_laplacian` Python package builds it (geometry-central's
//! `buildTuftedLaplacian`).
//!
//! 1. **Mollify**: every edge length grows by the smallest ε ≥ 0 that makes each triangle
//!    satisfy the triangle inequality with margin δ = `mollify` × (mean edge length), so
//!    zero-area and needle faces still have well-defined angles.
//! 2. **Tufted cover**: every face is taken twice (front, and back with the opposite
//!    orientation); around each edge the incident faces are sorted by angle about the edge
//!    and glued front-to-back in that order. The result is a closed, edge-manifold,
//!    oriented surface over the same vertices, whatever the input was (non-manifold edges
//!    and vertices, boundaries, inconsistent orientation). A manifold mesh's cover is two
//!    copies of it; a boundary edge becomes a fold.
//! 3. **Intrinsic Delaunay**: edges of the cover whose cotangent weight is negative
//!    (`< −1e-6`) are flipped *intrinsically* — the new edge's length comes from laying
//!    the two triangles out in the plane, nothing moves in space — until none is left.
//! 4. **Cotangent weights and lumped mass** from the flipped triangles' edge lengths
//!    (barycentric: a third of each intrinsic triangle per corner), both halved because
//!    the cover has every face twice. Every off-diagonal weight is ≥ 0 (to −1e-6 in the
//!    cotangent sum), so W is an M-matrix and heat never flows backwards.
//!
//! The stiffness keeps the layout of [`crate::laplacian`] (CSC, rows sum to zero, both
//! triangles of each entry), with every original mesh edge stored even when its weight is
//! zero, so the sparsity pattern still holds the mesh's connected components.

use heatseek_mesh::TriMesh;

use crate::laplacian::{assemble_csc, Laplacian};

/// `robust_laplacian`'s default relative mollification (its `mollify_factor`).
pub const DEFAULT_MOLLIFY: f64 = 1e-5;

/// An edge whose cotangent weight sum is below `−FLIP_EPS` is flipped (geometry-central's
/// `delaunayEPS`).
pub const FLIP_EPS: f64 = 1e-6;

/// What [`robust_laplacian_with_stats`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RobustStats {
    /// The ε added to every edge length by the mollification (0 for a mesh whose
    /// triangles already satisfy the margin).
    pub mollify_epsilon: f64,
    /// Intrinsic edge flips made (counted on the double cover).
    pub flips: usize,
    /// Faces left out: repeated or out-of-range corners, or non-finite lengths.
    pub skipped_faces: usize,
    /// Original edges with more than two incident faces (glued by angle).
    pub nonmanifold_edges: usize,
}

/// The robust Laplacian of `mesh` with relative mollification `mollify` (see the module
/// docs; [`DEFAULT_MOLLIFY`] is the Python package's default).
pub fn robust_laplacian(mesh: &TriMesh, mollify: f64) -> Laplacian {
    robust_laplacian_with_stats(mesh, mollify).0
}

/// [`robust_laplacian`] and what it did.
pub fn robust_laplacian_with_stats(mesh: &TriMesh, mollify: f64) -> (Laplacian, RobustStats) {
    let n = mesh.vertex_count();
    let mut stats = RobustStats::default();
    let faces: Vec<[u32; 3]> = mesh
        .faces
        .iter()
        .copied()
        .filter(|f| {
            let ok =
                f.iter().all(|&v| (v as usize) < n) && f[0] != f[1] && f[1] != f[2] && f[0] != f[2];
            ok && f
                .iter()
                .all(|&v| mesh.positions[v as usize].iter().all(|x| x.is_finite()))
        })
        .collect();
    stats.skipped_faces = mesh.faces.len() - faces.len();
    let mut cover = Cover::build(mesh, &faces, &mut stats);
    cover.mollify(mollify, &mut stats);
    stats.flips = cover.flip_to_delaunay();
    (cover.assemble(n, &faces), stats)
}

/// The tufted cover as a halfedge structure: face `f` has halfedges `3f..3f+3` in
/// cyclic order (`next` tracks them through flips); faces `0..F` are the fronts, `F..2F`
/// the backs.
struct Cover {
    /// Tail vertex of each halfedge.
    tail: Vec<u32>,
    /// Next halfedge in its face.
    next: Vec<u32>,
    /// The glued opposite halfedge.
    twin: Vec<u32>,
    /// Edge of each halfedge.
    edge: Vec<u32>,
    /// One halfedge of each edge.
    edge_he: Vec<u32>,
    /// Intrinsic length of each edge.
    len: Vec<f64>,
}

const NONE: u32 = u32::MAX;

impl Cover {
    fn build(mesh: &TriMesh, faces: &[[u32; 3]], stats: &mut RobustStats) -> Cover {
        let nf = faces.len();
        let nh = 6 * nf;
        let mut tail = vec![0u32; nh];
        let mut next = vec![0u32; nh];
        for (f, &[a, b, c]) in faces.iter().enumerate() {
            // Front a→b, b→c, c→a; back (reversed) a→c, c→b, b→a.
            let (hf, hb) = (3 * f, 3 * (nf + f));
            tail[hf..hf + 3].copy_from_slice(&[a, b, c]);
            tail[hb..hb + 3].copy_from_slice(&[a, c, b]);
            for base in [hf, hb] {
                for i in 0..3 {
                    next[base + i] = (base + (i + 1) % 3) as u32;
                }
            }
        }
        // The back copy of front halfedge 3f+i (same edge, opposite direction).
        let other = |h: usize| -> usize {
            if h < 3 * nf {
                let (f, i) = (h / 3, h % 3);
                3 * (nf + f) + [2, 1, 0][i]
            } else {
                let (f, i) = (h / 3 - nf, h % 3);
                3 * f + [2, 1, 0][i]
            }
        };
        // Front halfedges by undirected edge, in face order.
        let mut by_edge: std::collections::HashMap<(u32, u32), Vec<usize>> =
            std::collections::HashMap::with_capacity(nf * 2);
        let mut order: Vec<(u32, u32)> = Vec::with_capacity(nf * 2);
        for h in 0..3 * nf {
            let (a, b) = (tail[h], tail[next[h] as usize]);
            let key = (a.min(b), a.max(b));
            let list = by_edge.entry(key).or_default();
            if list.is_empty() {
                order.push(key);
            }
            list.push(h);
        }
        let mut twin = vec![NONE; nh];
        let mut edge = vec![NONE; nh];
        // Edges: the last glued pair of each original edge keeps the original's place in
        // the order, the others follow (as geometry-central numbers them).
        let mut first_pairs: Vec<(usize, usize, f64)> = Vec::new();
        let mut rest_pairs: Vec<(usize, usize, f64)> = Vec::new();
        for key in &order {
            let list = &by_edge[key];
            let h0 = list[0];
            let (pa, pb) = (tail[h0], tail[next[h0] as usize]); // canonical direction
            let l = dist(mesh.positions[pa as usize], mesh.positions[pb as usize]);
            let mut sorted = list.clone();
            if sorted.len() > 2 {
                stats.nonmanifold_edges += 1;
                let p0 = mesh.positions[pa as usize];
                let p1 = mesh.positions[pb as usize];
                let (bx, by) = tangent_basis(sub(p1, p0));
                let angle = |h: usize| -> f64 {
                    let opp = tail[next[next[h] as usize] as usize];
                    let o = unit(sub(mesh.positions[opp as usize], p0));
                    dot(by, o).atan2(dot(bx, o))
                };
                sorted.sort_by(|&x, &y| angle(y).total_cmp(&angle(x)));
            }
            let canonical = |h: usize| tail[h] == pa;
            let m = sorted.len();
            let mut curr = sorted[0];
            if !canonical(curr) {
                curr = other(curr);
            }
            for i in 0..m {
                let mut nxt = sorted[(i + 1) % m];
                if canonical(curr) == canonical(nxt) {
                    nxt = other(nxt);
                }
                twin[curr] = nxt as u32;
                twin[nxt] = curr as u32;
                if i + 1 == m {
                    first_pairs.push((curr, nxt, l));
                } else {
                    rest_pairs.push((curr, nxt, l));
                }
                curr = other(nxt);
            }
        }
        let mut edge_he = Vec::with_capacity(first_pairs.len() + rest_pairs.len());
        let mut len = Vec::with_capacity(edge_he.capacity());
        for (a, b, l) in first_pairs.into_iter().chain(rest_pairs) {
            let e = edge_he.len() as u32;
            edge[a] = e;
            edge[b] = e;
            edge_he.push(a as u32);
            len.push(l);
        }
        Cover {
            tail,
            next,
            twin,
            edge,
            edge_he,
            len,
        }
    }

    fn mollify(&mut self, factor: f64, stats: &mut RobustStats) {
        if factor.is_nan() || factor <= 0.0 || self.len.is_empty() {
            return;
        }
        let mean = self.len.iter().sum::<f64>() / self.len.len() as f64;
        let delta = factor * mean;
        let mut eps = 0.0f64;
        for h in 0..self.tail.len() {
            let h1 = self.next[h] as usize;
            let h2 = self.next[h1] as usize;
            let (la, lb, lc) = (
                self.len[self.edge[h] as usize],
                self.len[self.edge[h1] as usize],
                self.len[self.edge[h2] as usize],
            );
            eps = eps.max(lc - la - lb + delta);
        }
        if eps > 0.0 && eps.is_finite() {
            self.len.iter_mut().for_each(|l| *l += eps);
            stats.mollify_epsilon = eps;
        }
    }

    /// Lengths of the three edges of the face of `h`, starting with `h`'s.
    fn face_lengths(&self, h: usize) -> [f64; 3] {
        let h1 = self.next[h] as usize;
        let h2 = self.next[h1] as usize;
        [
            self.len[self.edge[h] as usize],
            self.len[self.edge[h1] as usize],
            self.len[self.edge[h2] as usize],
        ]
    }

    /// Half the cotangent of the angle opposite `h` in its face.
    fn half_cot(&self, h: usize) -> f64 {
        let [lij, ljk, lki] = self.face_lengths(h);
        let area = heron(lij, ljk, lki);
        (-lij * lij + ljk * ljk + lki * lki) / (4.0 * area) / 2.0
    }

    fn flip_to_delaunay(&mut self) -> usize {
        let ne = self.len.len();
        let mut queue: std::collections::VecDeque<u32> = (0..ne as u32).collect();
        let mut queued = vec![true; ne];
        let mut flips = 0;
        // A flip can only lower the sum of cotangent weights' negativity; the cap is a
        // guard against a cycle from rounding (never reached in the tests).
        let cap = 100 * ne + 1000;
        while let Some(e) = queue.pop_front() {
            queued[e as usize] = false;
            if flips >= cap {
                break;
            }
            let ha1 = self.edge_he[e as usize] as usize;
            let hb1 = self.twin[ha1] as usize;
            let w = self.half_cot(ha1) + self.half_cot(hb1);
            if w.is_nan() || w >= -FLIP_EPS {
                continue;
            }
            let (ha2, hb2) = (self.next[ha1] as usize, self.next[hb1] as usize);
            let (ha3, hb3) = (self.next[ha2] as usize, self.next[hb2] as usize);
            if ha2 == hb1 || hb2 == ha1 || ha3 == hb1 || hb3 == ha1 {
                continue; // degree-1 vertex, or both sides in one face
            }
            let new_len = self.flipped_length(ha1);
            if !new_len.is_finite() {
                continue;
            }
            let (vc, vd) = (self.tail[ha3], self.tail[hb3]);
            // fa = ha1 (vc→vd), hb3, ha2; fb = hb1 (vd→vc), ha3, hb2.
            self.next[ha1] = hb3 as u32;
            self.next[hb3] = ha2 as u32;
            self.next[ha2] = ha1 as u32;
            self.next[hb1] = ha3 as u32;
            self.next[ha3] = hb2 as u32;
            self.next[hb2] = hb1 as u32;
            self.tail[ha1] = vc;
            self.tail[hb1] = vd;
            self.len[e as usize] = new_len;
            flips += 1;
            for h in [hb3, ha2, ha3, hb2] {
                let ne = self.edge[h] as usize;
                if !queued[ne] {
                    queued[ne] = true;
                    queue.push_back(ne as u32);
                }
            }
        }
        flips
    }

    /// Length of the other diagonal of the quad made by the two faces of `ha1`'s edge,
    /// laid out flat.
    fn flipped_length(&self, ha1: usize) -> f64 {
        let hb1 = self.twin[ha1] as usize;
        let [lab, lbc, lca] = self.face_lengths(ha1);
        let [_, lad, ldb] = self.face_lengths(hb1);
        // va = (0, 0), vb = (lab, 0); vc above, vd below the diagonal.
        let xc = (lab * lab + lca * lca - lbc * lbc) / (2.0 * lab);
        let yc = (lca * lca - xc * xc).max(0.0).sqrt();
        let xd = (lab * lab + lad * lad - ldb * ldb) / (2.0 * lab);
        let yd = -(lad * lad - xd * xd).max(0.0).sqrt();
        ((xc - xd) * (xc - xd) + (yc - yd) * (yc - yd)).sqrt()
    }

    fn assemble(&self, n: usize, faces: &[[u32; 3]]) -> Laplacian {
        let mut trip: Vec<(u32, u32, f64)> = Vec::with_capacity(self.tail.len() * 2 + n);
        let mut diag = vec![0.0f64; n];
        let mut mass = vec![0.0f64; n];
        // Every original edge is a stored entry (weight 0 if flipped away), so the pattern
        // keeps the mesh's components.
        for &[a, b, c] in faces {
            for (i, j) in [(a, b), (b, c), (c, a)] {
                trip.push((i, j, 0.0));
                trip.push((j, i, 0.0));
            }
        }
        let mut seen = vec![false; self.tail.len()];
        for h0 in 0..self.tail.len() {
            if seen[h0] {
                continue;
            }
            let h1 = self.next[h0] as usize;
            let h2 = self.next[h1] as usize;
            for h in [h0, h1, h2] {
                seen[h] = true;
            }
            let [la, lb, lc] = self.face_lengths(h0);
            let area = heron(la, lb, lc);
            for h in [h0, h1, h2] {
                // Both matrices halved: the cover holds every face twice.
                let w = 0.5 * self.half_cot(h);
                let (i, j) = (self.tail[h], self.tail[self.next[h] as usize]);
                if i != j && w.is_finite() {
                    trip.push((i, j, -w));
                    trip.push((j, i, -w));
                    diag[i as usize] += w;
                    diag[j as usize] += w;
                }
                if area.is_finite() {
                    mass[self.tail[h] as usize] += 0.5 * area / 3.0;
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
}

/// Heron's formula on edge lengths (clamped at 0, as geometry-central's `triangleArea`).
fn heron(a: f64, b: f64, c: f64) -> f64 {
    let s = (a + b + c) / 2.0;
    (s * (s - a) * (s - b) * (s - c)).max(0.0).sqrt()
}

pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
pub(crate) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn unit(a: [f64; 3]) -> [f64; 3] {
    let n = dot(a, a).sqrt();
    [a[0] / n, a[1] / n, a[2] / n]
}
fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    let d = sub(a, b);
    dot(d, d).sqrt()
}

/// An orthonormal basis of the plane orthogonal to `v` (geometry-central's
/// `Vector3::buildTangentBasis`).
fn tangent_basis(v: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let u = unit(v);
    let mut test = [1.0, 0.0, 0.0];
    if dot(test, u).abs() > 0.9 {
        test = [0.0, 1.0, 0.0];
    }
    let bx = unit(cross(test, u));
    let by = unit(cross(u, bx));
    (bx, by)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::laplacian::{laplacian, MassKind};

    fn offdiag_max(l: &Laplacian) -> f64 {
        let mut m = f64::NEG_INFINITY;
        for (v, (r, c)) in l.stiffness.iter() {
            if r != c {
                m = m.max(*v);
            }
        }
        m
    }

    #[test]
    fn a_delaunay_mesh_gives_the_cotangent_laplacian() {
        let s = heatseek_mesh::subdivide::icosphere(2); // acute triangles: nothing to flip
        let (r, st) = robust_laplacian_with_stats(&s, DEFAULT_MOLLIFY);
        let c = laplacian(&s, MassKind::Barycentric);
        assert_eq!(st.flips, 0);
        assert_eq!(st.mollify_epsilon, 0.0);
        for (v, (i, j)) in c.stiffness.iter() {
            let w = r.stiffness.get(i, j).copied().unwrap_or(0.0);
            assert!(
                (v - w).abs() < 1e-12 * v.abs().max(1.0),
                "{i},{j}: {v} vs {w}"
            );
        }
        for (a, b) in c.mass.iter().zip(&r.mass) {
            assert!((a - b).abs() < 1e-14, "{a} {b}");
        }
    }

    #[test]
    fn obtuse_pairs_are_flipped_and_every_weight_is_nonnegative() {
        // A flat quad split along its long diagonal: cotan weight of that edge < 0.
        let m = TriMesh::new(
            vec![
                [0.0, 0.0, 0.0],
                [4.0, 0.0, 0.0],
                [2.0, 0.3, 0.0],
                [2.0, -0.3, 0.0],
            ],
            vec![[0, 2, 1], [0, 1, 3]],
        );
        let c = laplacian(&m, MassKind::Barycentric);
        assert!(offdiag_max(&c) > 0.0, "cotan has a negative weight here");
        let (r, st) = robust_laplacian_with_stats(&m, DEFAULT_MOLLIFY);
        assert!(st.flips > 0);
        assert!(offdiag_max(&r) <= 1e-12, "{}", offdiag_max(&r));
        let total: f64 = r.mass.iter().sum();
        assert!((total - m.total_area()).abs() < 1e-12, "{total}");
        for col in r.stiffness.outer_iterator() {
            let s: f64 = col.iter().map(|(_, v)| v).sum();
            assert!(s.abs() < 1e-12, "rows sum to zero: {s}");
        }
    }

    #[test]
    fn a_nonmanifold_fan_and_a_degenerate_face_are_handled() {
        // Three triangles on one edge (0,1), plus a zero-area sliver glued to one of them.
        let m = TriMesh::new(
            vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.5, 1.0, 0.0],
                [0.5, -1.0, 0.2],
                [0.5, 0.0, 1.0],
                [2.0, 0.0, 0.0],
            ],
            vec![[0, 1, 2], [1, 0, 3], [0, 1, 4], [1, 5, 2]],
        );
        let (r, st) = robust_laplacian_with_stats(&m, DEFAULT_MOLLIFY);
        assert_eq!(st.nonmanifold_edges, 1);
        assert!(r.mass.iter().all(|&x| x > 0.0 && x.is_finite()));
        assert!(offdiag_max(&r) <= 1e-12);
        let degenerate = TriMesh::new(
            vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [2.0, 0.0, 0.0],
                [1.0, 1.0, 0.0],
            ],
            vec![[0, 1, 3], [1, 2, 3], [0, 2, 1]], // the last has zero area
        );
        let (r, st) = robust_laplacian_with_stats(&degenerate, DEFAULT_MOLLIFY);
        assert!(st.mollify_epsilon > 0.0);
        assert!(r.stiffness.iter().all(|(v, _)| v.is_finite()));
        assert!(r.mass.iter().all(|&x| x > 0.0 && x.is_finite()));
    }
}
