//! Variants that move vertices and keep the connectivity: global and local scale, bend,
//! twist, Gaussian noise, shot noise.

use heatseek_mesh::{norm, sub, TriMesh};
use rand::Rng;

use super::geom::{self, Frame};

/// Scales about the bounding-box centre by `factor`.
pub fn scale(mesh: &TriMesh, factor: f64) -> TriMesh {
    let (lo, hi) = mesh.bounding_box().unwrap_or(([0.0; 3], [0.0; 3]));
    let c = [0, 1, 2].map(|i| 0.5 * (lo[i] + hi[i]));
    let mut out = mesh.clone();
    for p in &mut out.positions {
        for i in 0..3 {
            p[i] = c[i] + factor * (p[i] - c[i]);
        }
    }
    out
}

/// Scales a geodesic disc around `center` by `factor` about the centre vertex: weight 1
/// within half of `radius`, falling smoothly (cosine) to 0 at `radius`.
pub fn local_scale(mesh: &TriMesh, center: u32, radius: f64, factor: f64) -> TriMesh {
    let nb = geom::neighbours(mesh);
    let dist = geom::geodesic(mesh, &nb, center);
    let c = mesh.positions[center as usize];
    let mut out = mesh.clone();
    for (p, &d) in out.positions.iter_mut().zip(&dist) {
        let w = if d <= 0.5 * radius {
            1.0
        } else if d >= radius {
            0.0
        } else {
            0.5 * (1.0 + (std::f64::consts::PI * (d - 0.5 * radius) / (0.5 * radius)).cos())
        };
        let s = 1.0 + (factor - 1.0) * w;
        for i in 0..3 {
            p[i] = c[i] + s * (p[i] - c[i]);
        }
    }
    out
}

/// Bends along the principal axis by `angle` radians in total: the centre line (axis 0)
/// becomes a circular arc of the same length, curving towards `side` (±1) of axis 1.
pub fn bend(mesh: &TriMesh, frame: &Frame, angle: f64, side: f64) -> TriMesh {
    let (t0, len) = extent(mesh, frame);
    let mut out = mesh.clone();
    if len <= 0.0 || angle == 0.0 {
        return out;
    }
    let r = len / angle;
    for p in &mut out.positions {
        let q = frame.local(*p);
        let s = q[0] - t0;
        let y = side * q[1];
        let (sn, cs) = (s / r).sin_cos();
        let nx = (r - y) * sn;
        let ny = r - (r - y) * cs;
        *p = frame.world([t0 + nx, side * ny, q[2]]);
    }
    out
}

/// Twists about the principal axis: rotation by `angle · s / length` at position `s`
/// along it (measured from the middle).
pub fn twist(mesh: &TriMesh, frame: &Frame, angle: f64) -> TriMesh {
    let (t0, len) = extent(mesh, frame);
    let mut out = mesh.clone();
    if len <= 0.0 {
        return out;
    }
    for p in &mut out.positions {
        let q = frame.local(*p);
        let phi = angle * (q[0] - t0) / len;
        let (sn, cs) = phi.sin_cos();
        *p = frame.world([q[0], cs * q[1] - sn * q[2], sn * q[1] + cs * q[2]]);
    }
    out
}

/// Middle and length of the mesh along the frame's principal axis.
fn extent(mesh: &TriMesh, frame: &Frame) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for p in &mesh.positions {
        let t = frame.local(*p)[0];
        lo = lo.min(t);
        hi = hi.max(t);
    }
    if lo > hi {
        return (0.0, 0.0);
    }
    (0.5 * (lo + hi), hi - lo)
}

/// Adds independent Gaussian noise of standard deviation `sigma` to every coordinate.
pub fn gaussian_noise(mesh: &TriMesh, sigma: f64, rng: &mut impl Rng) -> TriMesh {
    let mut out = mesh.clone();
    for p in &mut out.positions {
        for x in p.iter_mut() {
            *x += sigma * geom::gaussian(rng);
        }
    }
    out
}

/// Moves `count` distinct random vertices along their normals by `±amplitude` (random sign).
pub fn shot_noise(mesh: &TriMesh, count: usize, amplitude: f64, rng: &mut impl Rng) -> TriMesh {
    let normals = geom::vertex_normals(mesh);
    let n = mesh.vertex_count();
    let mut out = mesh.clone();
    let mut order: Vec<usize> = (0..n).collect();
    // Partial Fisher–Yates: the first `count` entries become a uniform random subset.
    for i in 0..count.min(n) {
        let j = i + rng.random_range(0..n - i);
        order.swap(i, j);
        let v = order[i];
        let s = if rng.random::<bool>() { 1.0 } else { -1.0 };
        for (x, n) in out.positions[v].iter_mut().zip(normals[v]) {
            *x += s * amplitude * n;
        }
    }
    out
}

/// Largest distance any vertex moved between `a` and `b` (same vertex count).
pub fn max_displacement(a: &TriMesh, b: &TriMesh) -> f64 {
    a.positions
        .iter()
        .zip(&b.positions)
        .map(|(p, q)| norm(sub(*p, *q)))
        .fold(0.0, f64::max)
}
