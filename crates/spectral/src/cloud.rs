//! The point-cloud Laplacian of Sharp & Crane 2020 (§5.7), as `robust_laplacian`'s
//! `point_cloud_laplacian` builds it.
//!
//! 1. **Neighbourhoods**: each point's `k` nearest neighbours (a kiddo k-d tree; `k` =
//!    `heatseek_mesh::cloud::CLOUD_NEIGHBOURS`, 30, the Python package's default).
//! 2. **Tangent plane**: the normal is the direction of least spread of the neighbourhood
//!    (the point and its neighbours) about its centroid: the smallest eigenvector of
//!    Σ (pᵢ − p̄)(pᵢ − p̄)ᵀ, as the reference takes the smallest singular vector of the
//!    centred offsets; the neighbourhood is projected onto the plane through the point.
//!    (robust_laplacian 1.1.0 divides the sum of the k neighbours by k + 1 without adding
//!    the point itself, which makes its normals depend on where the origin is; here the
//!    centroid is that of all k + 1 points, translation-invariant. Measured on a cloud of
//!    8000 points from the cat: eigenvalues 2–12 within 1% of robust_laplacian 1.1.0's;
//!    the uncentred PCA of an earlier version of the reference gives 2–5%.)
//! 3. **Local Delaunay**: a 2D Delaunay triangulation (Bowyer–Watson, fine for 31 points)
//!    of the projected neighbourhood; the triangles incident to the centre point are kept.
//!    A neighbour projected onto the centre is nudged by 1e-6 × the neighbourhood radius,
//!    as the reference does.
//! 4. **Union**: every point's triangles together, each counted as often as it appears
//!    (a triangle is usually found by all three of its corners), form a triangle soup
//!    over the points ([`local_triangles`], [`union_mesh`]).
//! 5. **Laplacian**: the soup goes through [`crate::robust_laplacian`] (tufted cover,
//!    intrinsic Delaunay, mollification) and both the stiffness and the mass are divided
//!    by 3 ([`laplacian_of_union`]), since the soup holds the surface about three times.
//!    Eigenvalues are unchanged by that factor; the mass (each point's share of the area)
//!    is what the bags and the area units of the descriptors need.
//!
//! A point that ends up in no triangle (a neighbourhood too degenerate to triangulate)
//! has no mass; callers decompose per connected component of the union and leave such
//! points out (`heatseek_descriptor::spectrum` does).

use std::num::NonZeroUsize;

use heatseek_mesh::TriMesh;
use kiddo::{ImmutableKdTree, SquaredEuclidean};

use crate::laplacian::Laplacian;
use crate::robust::{cross, dot, sub};

/// The triangles of every point's local Delaunay triangulation that are incident to the
/// point (see the module docs), as indices into `points`, in point order. `k` is the
/// neighbourhood size (capped at `points.len() − 1`). Points must be finite and distinct
/// (`heatseek_mesh::clean_points` makes them so); nothing panics otherwise, but the
/// result is then meaningless.
pub fn local_triangles(points: &[[f64; 3]], k: usize) -> Vec<[u32; 3]> {
    local_triangles_with(points, &CloudOptions::with_neighbours(k))
}

/// How the local triangulations are built (see [`local_triangles_with`]).
#[derive(Clone, Debug, PartialEq)]
pub struct CloudOptions {
    /// Neighbours per point in the local triangulation.
    pub k: usize,
    /// Neighbours (the nearest ones, ≤ `k`) the normal is estimated from.
    pub normal_k: usize,
    /// Neighbours whose offset leaves the tangent plane by more than this angle (radians)
    /// are left out of the local triangulation; `None` keeps all.
    pub max_tilt: Option<f64>,
    /// Neighbours farther from the tangent plane than this many local spacings (the mean
    /// distance of the 6 nearest neighbours) are left out: another sheet of surface
    /// passing closer than the neighbourhood's radius. `None` keeps all.
    pub max_offset: Option<f64>,
}

impl CloudOptions {
    /// `k` neighbours for both the normal and the triangulation, none left out.
    pub fn with_neighbours(k: usize) -> Self {
        CloudOptions {
            k,
            normal_k: k,
            max_tilt: None,
            max_offset: None,
        }
    }
}

/// [`local_triangles`] with every option.
pub fn local_triangles_with(points: &[[f64; 3]], o: &CloudOptions) -> Vec<[u32; 3]> {
    let k = o.k;
    let n = points.len();
    let k = k.min(n.saturating_sub(1));
    if k < 2 || points.iter().any(|p| p.iter().any(|x| !x.is_finite())) {
        return Vec::new();
    }
    let Ok(tree) = ImmutableKdTree::<f64, 3>::new_from_slice(points) else {
        return Vec::new();
    };
    let mut out = Vec::with_capacity(6 * n);
    let mut neigh: Vec<usize> = Vec::with_capacity(k + 1);
    let mut coords: Vec<[f64; 2]> = Vec::with_capacity(k + 1);
    let want = NonZeroUsize::new(k + 1).expect("k + 1 ≥ 1");
    let mut dt = Delaunay::default();
    for (i, &c) in points.iter().enumerate() {
        let found = tree
            .query(&c)
            .nearest_n::<SquaredEuclidean<f64>>(want)
            .execute();
        neigh.clear();
        neigh.push(i);
        neigh.extend(
            found
                .iter()
                .map(|f| f.item as usize)
                .filter(|&j| j != i && j < n)
                .take(k),
        );
        if neigh.len() < 3 {
            continue;
        }
        let offsets: Vec<[f64; 3]> = neigh.iter().map(|&j| sub(points[j], c)).collect();
        // PCA about the neighbourhood's centroid (the centre point included).
        let nk = (o.normal_k + 1).clamp(3, offsets.len());
        let m = nk as f64;
        let mean = [0, 1, 2].map(|a| offsets[..nk].iter().map(|d| d[a]).sum::<f64>() / m);
        let centred: Vec<[f64; 3]> = offsets[..nk].iter().map(|&d| sub(d, mean)).collect();
        let normal = least_spread_direction(&centred);
        let (bx, by) = tangent_basis(normal);
        if o.max_tilt.is_some() || o.max_offset.is_some() {
            let s = o.max_tilt.map_or(f64::INFINITY, f64::sin);
            let near = offsets.len().min(7);
            let spacing = offsets[1..near]
                .iter()
                .map(|d| dot(*d, *d).sqrt())
                .sum::<f64>()
                / (near - 1).max(1) as f64;
            let off = o.max_offset.map_or(f64::INFINITY, |c| c * spacing);
            let mut w = 1;
            for r in 1..neigh.len() {
                let d = offsets[r];
                let len = dot(d, d).sqrt();
                let h = dot(normal, d).abs();
                if h <= s * len && h <= off {
                    neigh[w] = neigh[r];
                    w += 1;
                }
            }
            neigh.truncate(w);
            if neigh.len() < 3 {
                continue;
            }
        }
        let offsets: Vec<[f64; 3]> = neigh.iter().map(|&j| sub(points[j], c)).collect();
        coords.clear();
        coords.extend(offsets.iter().map(|&d| [dot(bx, d), dot(by, d)]));
        let scale = coords
            .iter()
            .map(|q| (q[0] * q[0] + q[1] * q[1]).sqrt())
            .fold(0.0, f64::max);
        if !(scale > 0.0 && scale.is_finite()) {
            continue;
        }
        // Work in units of the neighbourhood radius (the incircle test is then well scaled).
        for q in coords.iter_mut() {
            q[0] /= scale;
            q[1] /= scale;
        }
        for q in coords.iter_mut().skip(1) {
            if (q[0] * q[0] + q[1] * q[1]).sqrt() < 1e-6 {
                q[0] += 1e-6;
            }
        }
        dt.triangulate(&coords);
        for t in dt.incident_to(0) {
            out.push(t.map(|l| neigh[l] as u32));
        }
    }
    out
}

/// The union of the local triangulations as a triangle soup over `points` (the mesh
/// [`laplacian_of_union`] takes; its connected components are the cloud's components).
pub fn union_mesh(points: &[[f64; 3]], k: usize) -> TriMesh {
    TriMesh::new(points.to_vec(), local_triangles(points, k))
}

/// The point-cloud Laplacian of a [`union_mesh`] (or a part of one): the robust Laplacian
/// of the soup with stiffness and mass divided by 3.
pub fn laplacian_of_union(union: &TriMesh) -> Laplacian {
    let mut l = crate::robust_laplacian(union, crate::robust::DEFAULT_MOLLIFY);
    l.stiffness.map_inplace(|x| x / 3.0);
    l.mass.iter_mut().for_each(|m| *m /= 3.0);
    l
}

/// The point-cloud Laplacian of `points` with `k` neighbours per point.
pub fn cloud_laplacian(points: &[[f64; 3]], k: usize) -> Laplacian {
    laplacian_of_union(&union_mesh(points, k))
}

/// [`cloud_laplacian`] with every option.
pub fn cloud_laplacian_with(points: &[[f64; 3]], o: &CloudOptions) -> Laplacian {
    laplacian_of_union(&TriMesh::new(
        points.to_vec(),
        local_triangles_with(points, o),
    ))
}

/// Unit eigenvector of the smallest eigenvalue of Σ dᵢdᵢᵀ (cyclic Jacobi on the 3×3).
fn least_spread_direction(offsets: &[[f64; 3]]) -> [f64; 3] {
    let mut a = [[0.0f64; 3]; 3];
    for d in offsets {
        for r in 0..3 {
            for s in 0..3 {
                a[r][s] += d[r] * d[s];
            }
        }
    }
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _sweep in 0..50 {
        let off = a[0][1].abs() + a[0][2].abs() + a[1][2].abs();
        let diag = a[0][0].abs() + a[1][1].abs() + a[2][2].abs();
        if off <= 1e-15 * diag || off == 0.0 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q] == 0.0 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for row in a.iter_mut() {
                let (x, y) = (row[p], row[q]);
                row[p] = c * x - s * y;
                row[q] = s * x + c * y;
            }
            let (rp, rq) = (a[p], a[q]);
            a[p] = [0, 1, 2].map(|i| c * rp[i] - s * rq[i]);
            a[q] = [0, 1, 2].map(|i| s * rp[i] + c * rq[i]);
            for row in v.iter_mut() {
                let (x, y) = (row[p], row[q]);
                row[p] = c * x - s * y;
                row[q] = s * x + c * y;
            }
        }
    }
    let m = (0..3)
        .min_by(|&x, &y| a[x][x].total_cmp(&a[y][y]))
        .unwrap_or(2);
    let n = [v[0][m], v[1][m], v[2][m]];
    let len = dot(n, n).sqrt();
    if len > 0.0 && len.is_finite() {
        n.map(|x| x / len)
    } else {
        [0.0, 0.0, 1.0]
    }
}

/// Two unit vectors completing the unit `n` to an orthonormal frame.
fn tangent_basis(n: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let helper = if n[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let x = cross(helper, n);
    let lx = dot(x, x).sqrt();
    let x = x.map(|c| c / lx);
    (x, cross(n, x))
}

/// A small Bowyer–Watson Delaunay triangulation, reused across neighbourhoods.
#[derive(Default)]
struct Delaunay {
    /// Points: the input, then the three super-triangle corners.
    pts: Vec<[f64; 2]>,
    /// Counter-clockwise triangles.
    tris: Vec<[usize; 3]>,
    bad: Vec<bool>,
    edges: Vec<(usize, usize)>,
}

impl Delaunay {
    /// Triangulates `p` (coordinates of order 1).
    fn triangulate(&mut self, p: &[[f64; 2]]) {
        let n = p.len();
        self.pts.clear();
        self.pts.extend_from_slice(p);
        // A super-triangle far outside the unit disc the points lie in.
        let r = 1e3;
        self.pts.push([-r, -r]);
        self.pts.push([r, -r]);
        self.pts.push([0.0, r]);
        self.tris.clear();
        self.tris.push([n, n + 1, n + 2]);
        for i in 0..n {
            let q = self.pts[i];
            self.bad.clear();
            let pts = &self.pts;
            self.bad
                .extend(self.tris.iter().map(|t| in_circle(pts, *t, q)));
            if !self.bad.iter().any(|&b| b) {
                continue; // numerically on no circumcircle's inside: a duplicate; skip
            }
            // The cavity's boundary: edges of bad triangles not shared by two bad ones.
            self.edges.clear();
            for (t, &b) in self.tris.iter().zip(&self.bad) {
                if b {
                    for e in 0..3 {
                        self.edges.push((t[e], t[(e + 1) % 3]));
                    }
                }
            }
            let all = std::mem::take(&mut self.edges);
            let boundary: Vec<(usize, usize)> = all
                .iter()
                .copied()
                .filter(|&(a, b)| !all.contains(&(b, a)))
                .collect();
            self.edges = all;
            let mut keep = 0;
            for j in 0..self.tris.len() {
                if !self.bad[j] {
                    self.tris[keep] = self.tris[j];
                    keep += 1;
                }
            }
            self.tris.truncate(keep);
            for (a, b) in boundary {
                self.tris.push([a, b, i]);
            }
        }
    }

    /// The triangles with corner `v` and no super-triangle corner, as (v, a, b)
    /// counter-clockwise.
    fn incident_to(&self, v: usize) -> impl Iterator<Item = [usize; 3]> + '_ {
        let n = self.pts.len() - 3;
        self.tris.iter().filter_map(move |t| {
            if t.iter().any(|&c| c >= n) {
                return None;
            }
            let k = t.iter().position(|&c| c == v)?;
            Some([t[k], t[(k + 1) % 3], t[(k + 2) % 3]])
        })
    }
}

/// Whether `q` is strictly inside the circumcircle of the counter-clockwise triangle `t`.
fn in_circle(p: &[[f64; 2]], t: [usize; 3], q: [f64; 2]) -> bool {
    let [a, b, c] = t.map(|i| p[i]);
    let (adx, ady) = (a[0] - q[0], a[1] - q[1]);
    let (bdx, bdy) = (b[0] - q[0], b[1] - q[1]);
    let (cdx, cdy) = (c[0] - q[0], c[1] - q[1]);
    let det = (adx * adx + ady * ady) * (bdx * cdy - cdx * bdy)
        - (bdx * bdx + bdy * bdy) * (adx * cdy - cdx * ady)
        + (cdx * cdx + cdy * cdy) * (adx * bdy - bdx * ady);
    det > 0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delaunay_of_a_square_grid_with_a_centre() {
        // A jittered 5×5 grid: 32 triangles, every interior point's star closed.
        let mut p = Vec::new();
        for i in 0..5 {
            for j in 0..5 {
                let jit = ((i * 7 + j * 3) % 5) as f64 * 1e-3;
                p.push([i as f64 - 2.0 + jit, j as f64 - 2.0 - jit]);
            }
        }
        // Centre first, as in a neighbourhood.
        p.swap(0, 12);
        let s = 3.0;
        let p: Vec<[f64; 2]> = p.iter().map(|q| [q[0] / s, q[1] / s]).collect();
        let mut dt = Delaunay::default();
        dt.triangulate(&p);
        let real: Vec<_> = dt.incident_to(0).collect();
        let n = p.len();
        // The triangles tile the convex hull (Andrew's monotone chain for its area).
        let area2 = |a: [f64; 2], b: [f64; 2], c: [f64; 2]| {
            (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        };
        let tiled: f64 = dt
            .tris
            .iter()
            .filter(|t| t.iter().all(|&c| c < n))
            .map(|t| area2(p[t[0]], p[t[1]], p[t[2]]) / 2.0)
            .sum();
        let mut sorted = p.clone();
        sorted.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
        let mut hull: Vec<[f64; 2]> = Vec::new();
        for pass in 0..2 {
            let start = hull.len();
            let it: Vec<[f64; 2]> = if pass == 0 {
                sorted.clone()
            } else {
                sorted.iter().rev().copied().collect()
            };
            for q in it {
                while hull.len() >= start + 2
                    && area2(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
                {
                    hull.pop();
                }
                hull.push(q);
            }
            hull.pop();
        }
        let hull_area: f64 = (1..hull.len() - 1)
            .map(|i| area2(hull[0], hull[i], hull[i + 1]) / 2.0)
            .sum();
        assert!((tiled - hull_area).abs() < 1e-12, "{tiled} vs {hull_area}");
        // Around an interior point of a grid: 6 or 8 triangles depending on the diagonals,
        // and their angles at the centre sum to 2π.
        assert!(real.len() >= 4, "{}", real.len());
        let mut angle = 0.0;
        for t in &real {
            let [o, a, b] = t.map(|i| p[i]);
            let (u, v) = ([a[0] - o[0], a[1] - o[1]], [b[0] - o[0], b[1] - o[1]]);
            let cr = u[0] * v[1] - u[1] * v[0];
            assert!(cr > 0.0, "counter-clockwise");
            angle += cr.atan2(u[0] * v[0] + u[1] * v[1]);
        }
        assert!((angle - 2.0 * std::f64::consts::PI).abs() < 1e-9, "{angle}");
        // Every triangle is empty of other points (the Delaunay property).
        for t in dt.tris.iter().filter(|t| t.iter().all(|&c| c < n)) {
            for (i, q) in p.iter().enumerate() {
                if !t.contains(&i) {
                    assert!(!in_circle(&p, *t, *q), "{t:?} holds {i}");
                }
            }
        }
    }

    #[test]
    fn normals_of_a_plane_and_a_tilted_plane() {
        let flat: Vec<[f64; 3]> = (0..20)
            .map(|i| [(i % 5) as f64, (i / 5) as f64, 0.0])
            .collect();
        let n = least_spread_direction(&flat);
        assert!((n[2].abs() - 1.0).abs() < 1e-12, "{n:?}");
        let tilted: Vec<[f64; 3]> = flat.iter().map(|p| [p[0], p[1], p[0] + p[1]]).collect();
        let n = least_spread_direction(&tilted);
        let want = [1.0, 1.0, -1.0].map(|x: f64| x / 3f64.sqrt());
        assert!((dot(n, want).abs() - 1.0).abs() < 1e-12, "{n:?}");
    }

    #[test]
    fn a_sampled_plane_gives_its_area_and_nonnegative_weights() {
        // A jittered 30×30 grid on the unit square: the mass sums to about the area (less
        // along the border, where neighbourhoods are one-sided), every weight ≥ 0.
        let m = 30;
        let mut pts = Vec::new();
        for i in 0..m {
            for j in 0..m {
                let h = ((i * 31 + j * 17) % 13) as f64 / 13.0 - 0.5;
                let g = ((i * 11 + j * 29) % 7) as f64 / 7.0 - 0.5;
                pts.push([
                    (i as f64 + 0.3 * h) / (m - 1) as f64,
                    (j as f64 + 0.3 * g) / (m - 1) as f64,
                    0.0,
                ]);
            }
        }
        let l = cloud_laplacian(&pts, 30);
        let area: f64 = l.mass.iter().sum();
        assert!((area - 1.0).abs() < 0.05, "area {area}");
        assert!(l.mass.iter().all(|&x| x > 0.0), "every point has mass");
        for (v, (r, c)) in l.stiffness.iter() {
            if r != c {
                assert!(*v <= 1e-12, "positive off-diagonal {v} at ({r}, {c})");
            }
        }
        // Rows sum to zero.
        let mut rows = vec![0.0; pts.len()];
        for (v, (r, _)) in l.stiffness.iter() {
            rows[r] += v;
        }
        assert!(rows.iter().all(|s| s.abs() < 1e-9));
        // Interior points: their mass is close to the grid cell (1/29)² on average.
        let cell = 1.0 / ((m - 1) * (m - 1)) as f64;
        let inner: Vec<f64> = (0..pts.len())
            .filter(|&v| {
                let (i, j) = (v / m, v % m);
                i > 2 && j > 2 && i < m - 3 && j < m - 3
            })
            .map(|v| l.mass[v])
            .collect();
        let mean = inner.iter().sum::<f64>() / inner.len() as f64;
        assert!((mean / cell - 1.0).abs() < 0.02, "{}", mean / cell);
    }

    #[test]
    fn the_sheet_filters_keep_a_plane_whole_and_cut_a_close_second_sheet() {
        // Two jittered 20×20 grids (spacing 1/19) 1.5 spacings apart: 30 neighbours reach
        // across, so the plain construction joins the sheets. Leaving out neighbours more
        // than one spacing off the tangent plane keeps the sheets apart (but at the corners), and on one
        // plane changes nothing. The defaults are the reference construction.
        let m = 20;
        let h = 1.0 / (m - 1) as f64;
        let sheet = |z: f64| {
            let mut pts = Vec::new();
            for i in 0..m {
                for j in 0..m {
                    let a = ((i * 31 + j * 17) % 13) as f64 / 13.0 - 0.5;
                    let b = ((i * 11 + j * 29) % 7) as f64 / 7.0 - 0.5;
                    pts.push([(i as f64 + 0.3 * a) * h, (j as f64 + 0.3 * b) * h, z]);
                }
            }
            pts
        };
        let one = sheet(0.0);
        let mut two = one.clone();
        two.extend(sheet(1.5 * h));
        let plain = CloudOptions::with_neighbours(30);
        assert_eq!(
            local_triangles_with(&one, &plain),
            local_triangles(&one, 30)
        );
        let cut = CloudOptions {
            max_offset: Some(1.0),
            ..plain.clone()
        };
        let n = one.len() as u32;
        let across = |t: &[[u32; 3]]| {
            t.iter()
                .filter(|f| f.iter().any(|&v| v < n) && f.iter().any(|&v| v >= n))
                .count()
        };
        let (joined, kept) = (
            across(&local_triangles_with(&two, &plain)),
            across(&local_triangles_with(&two, &cut)),
        );
        // A few remain at the corners, where the point below is among the 6 nearest.
        assert!(joined > 100 && kept * 20 < joined, "{joined} → {kept}");
        assert_eq!(local_triangles_with(&one, &cut), local_triangles(&one, 30));
    }
}
