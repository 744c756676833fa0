//! Geometry helpers shared by the variant kinds: edge lengths, normals, the principal
//! frame; geodesic distances, regions and the clean-up that keeps a cut mesh manifold are
//! `heatseek_mesh::crop`'s (ingest cuts the partial views of library shapes with them).

use heatseek_mesh::{cross, dot, norm, sub, TriMesh};

pub use heatseek_mesh::crop::{
    boundary_loops, compact, geodesic, neighbours, radius_for_area, remove_faces, vertex_areas,
};

/// Mean edge length (over half-edges: interior edges count twice, like boundary edges
/// once, which on a closed mesh is the plain mean).
pub fn mean_edge(mesh: &TriMesh) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for f in &mesh.faces {
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            sum += norm(sub(mesh.positions[a as usize], mesh.positions[b as usize]));
            n += 1;
        }
    }
    if n == 0 {
        0.0
    } else {
        sum / n as f64
    }
}

/// Area-weighted unit vertex normals (zero for a vertex without area).
pub fn vertex_normals(mesh: &TriMesh) -> Vec<[f64; 3]> {
    let mut n = vec![[0.0; 3]; mesh.vertex_count()];
    for fi in 0..mesh.face_count() {
        let [a, b, c] = mesh.corners(fi);
        let fn_ = cross(sub(b, a), sub(c, a));
        for &v in &mesh.faces[fi] {
            for i in 0..3 {
                n[v as usize][i] += fn_[i];
            }
        }
    }
    for x in &mut n {
        let l = norm(*x);
        if l > 0.0 {
            *x = x.map(|c| c / l);
        }
    }
    n
}

/// Area-weighted centroid and principal axes (unit columns, by decreasing variance).
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    /// Centroid.
    pub center: [f64; 3],
    /// Axes, `axes[0]` the principal (longest) one.
    pub axes: [[f64; 3]; 3],
}

impl Frame {
    /// Coordinates of `p` in this frame.
    pub fn local(&self, p: [f64; 3]) -> [f64; 3] {
        let d = sub(p, self.center);
        self.axes.map(|a| dot(a, d))
    }

    /// World position of frame coordinates `q`.
    pub fn world(&self, q: [f64; 3]) -> [f64; 3] {
        let mut p = self.center;
        for (k, a) in self.axes.iter().enumerate() {
            for i in 0..3 {
                p[i] += q[k] * a[i];
            }
        }
        p
    }
}

/// The principal frame of `mesh` (vertex-area weighted).
pub fn principal_frame(mesh: &TriMesh) -> Frame {
    let w = vertex_areas(mesh);
    let total: f64 = w.iter().sum();
    let mut c = [0.0; 3];
    for (p, &wi) in mesh.positions.iter().zip(&w) {
        for i in 0..3 {
            c[i] += wi * p[i];
        }
    }
    if total > 0.0 {
        c = c.map(|x| x / total);
    }
    let mut m = [[0.0; 3]; 3];
    for (p, &wi) in mesh.positions.iter().zip(&w) {
        let d = sub(*p, c);
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] += wi * d[i] * d[j];
            }
        }
    }
    let (_, vecs) = sym_eig3(m);
    let mut axes = vecs;
    // Right-handed, and each axis pointing to positive world coordinates on its largest
    // component, so the frame is a deterministic function of the shape.
    for a in &mut axes {
        let k = (0..3)
            .max_by(|&i, &j| a[i].abs().total_cmp(&a[j].abs()))
            .unwrap();
        if a[k] < 0.0 {
            *a = a.map(|x| -x);
        }
    }
    axes[2] = cross(axes[0], axes[1]);
    Frame { center: c, axes }
}

/// Eigen-decomposition of a symmetric 3×3 matrix by Jacobi rotations: eigenvalues in
/// decreasing order and the matching unit eigenvectors.
pub fn sym_eig3(mut a: [[f64; 3]; 3]) -> ([f64; 3], [[f64; 3]; 3]) {
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..64 {
        let off = a[0][1].abs() + a[0][2].abs() + a[1][2].abs();
        if off < 1e-300 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q].abs() < 1e-300 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for row in a.iter_mut() {
                let (akp, akq) = (row[p], row[q]);
                row[p] = c * akp - s * akq;
                row[q] = s * akp + c * akq;
            }
            let (rp, rq) = (a[p], a[q]);
            for k in 0..3 {
                a[p][k] = c * rp[k] - s * rq[k];
                a[q][k] = s * rp[k] + c * rq[k];
            }
            for row in &mut v {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let vals = [a[0][0], a[1][1], a[2][2]];
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| vals[j].total_cmp(&vals[i]));
    let vecs = order.map(|k| [v[0][k], v[1][k], v[2][k]]);
    (order.map(|k| vals[k]), vecs)
}

/// Standard normal samples (Box–Muller), deterministic in the generator.
pub fn gaussian(rng: &mut impl rand::Rng) -> f64 {
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}
