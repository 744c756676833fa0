//! Variants that change the surface's extent or topology: holes, micro-holes, partial
//! shapes, splitting into two closed parts by a plane, and adding a separate small part.

use std::collections::HashMap;

use heatseek_mesh::{cross, dot, norm, sub, TriMesh};
use rand::Rng;

use super::geom::{self, Frame};
use crate::synth::check;

/// Edge-graph distances from `source` up to `max` (vertices further away: infinity).
fn geodesic_within(mesh: &TriMesh, nb: &[Vec<u32>], source: u32, max: f64) -> HashMap<u32, f64> {
    use std::cmp::Reverse;
    let mut dist: HashMap<u32, f64> = HashMap::new();
    let mut heap = std::collections::BinaryHeap::new();
    dist.insert(source, 0.0);
    heap.push(Reverse((0u64, source)));
    while let Some(Reverse((bits, v))) = heap.pop() {
        let d = f64::from_bits(bits);
        if d > dist[&v] {
            continue;
        }
        for &w in &nb[v as usize] {
            let nd = d + norm(sub(mesh.positions[v as usize], mesh.positions[w as usize]));
            if nd <= max && dist.get(&w).is_none_or(|&o| nd < o) {
                dist.insert(w, nd);
                heap.push(Reverse((nd.to_bits(), w)));
            }
        }
    }
    dist
}

/// Cuts `count` separate holes, each the faces within geodesic `radius` of a random
/// vertex (at least the vertex's one-ring). A hole is kept only when the result stays
/// manifold, keeps its number of components and gains exactly one boundary loop — a
/// hole never cuts a thin limb off — and holes never touch each other. Returns the mesh
/// and the number of holes made (fewer than `count` only when no place was left).
pub fn holes(mesh: &TriMesh, count: usize, radius: f64, rng: &mut impl Rng) -> (TriMesh, usize) {
    let nb = geom::neighbours(mesh);
    let mut incident: Vec<Vec<u32>> = vec![Vec::new(); mesh.vertex_count()];
    for (fi, f) in mesh.faces.iter().enumerate() {
        for &v in f {
            incident[v as usize].push(fi as u32);
        }
    }
    let base = check::check(mesh);
    let base_loops = geom::boundary_loops(mesh).len();
    let mut drop = vec![false; mesh.face_count()];
    let mut blocked = vec![false; mesh.vertex_count()];
    let mut made = 0;
    let n = mesh.vertex_count();
    if n == 0 {
        return (mesh.clone(), 0);
    }
    let mut attempts = 0;
    while made < count && attempts < 30 * count + 30 {
        attempts += 1;
        let v = rng.random_range(0..n) as u32;
        if blocked[v as usize] {
            continue;
        }
        let dist = geodesic_within(mesh, &nb, v, radius);
        let mut patch: Vec<u32> = incident[v as usize].clone();
        for (&w, _) in dist.iter() {
            for &fi in &incident[w as usize] {
                if mesh.faces[fi as usize].iter().all(|u| dist.contains_key(u)) {
                    patch.push(fi);
                }
            }
        }
        patch.sort_unstable();
        patch.dedup();
        if patch.iter().any(|&fi| {
            drop[fi as usize] || mesh.faces[fi as usize].iter().any(|&u| blocked[u as usize])
        }) {
            continue;
        }
        let mut trial = drop.clone();
        for &fi in &patch {
            trial[fi as usize] = true;
        }
        let kept = TriMesh::new(
            mesh.positions.clone(),
            mesh.faces
                .iter()
                .zip(&trial)
                .filter(|(_, d)| !**d)
                .map(|(f, _)| *f)
                .collect(),
        );
        let kept = geom::compact(&kept);
        let t = check::check(&kept);
        if !t.is_manifold() || t.components != base.components {
            continue;
        }
        if geom::boundary_loops(&kept).len() != base_loops + made + 1 {
            continue;
        }
        drop = trial;
        made += 1;
        for &fi in &patch {
            for &u in &mesh.faces[fi as usize] {
                blocked[u as usize] = true;
                for &w in &nb[u as usize] {
                    blocked[w as usize] = true;
                }
            }
        }
    }
    let out = TriMesh::new(
        mesh.positions.clone(),
        mesh.faces
            .iter()
            .zip(&drop)
            .filter(|(_, d)| !**d)
            .map(|(f, _)| *f)
            .collect(),
    );
    (geom::compact(&out), made)
}

/// Drops the geodesic disc holding `fraction` of the area around vertex `centre` and
/// keeps the largest remaining piece ([`heatseek_mesh::crop::without_disc`]).
pub fn partial(mesh: &TriMesh, centre: u32, fraction: f64) -> TriMesh {
    heatseek_mesh::crop::without_disc(mesh, centre, fraction)
}

/// Splits by the plane through (about) the centroid normal to the principal axis, caps
/// both cuts so each side is closed ([`halves`]), and moves the far side `gap` away along
/// the axis.
pub fn split(mesh: &TriMesh, frame: &Frame, gap: f64) -> TriMesh {
    let [mut out, mut far] = halves(mesh, frame, 0, 0.0);
    heatseek_mesh::transform::translate(&mut far, frame.axes[0].map(|x| x * gap));
    out.append(&far);
    out
}

/// The two halves of `mesh` on either side of the plane normal to `frame.axes[axis]`
/// through `at` × the extent along that axis from the centroid (0: the centroid), each
/// with its cut capped ([negative side, positive side]). The plane is shifted by up to 2%
/// of the extent so that it passes no vertex closely (which would make slivers). The
/// development harness also cuts library shapes with it (`explore`, `EXPLORE_PIECES`).
pub fn halves(mesh: &TriMesh, frame: &Frame, axis: usize, at: f64) -> [TriMesh; 2] {
    let axis = axis.min(2);
    let n = frame.axes[axis];
    let t: Vec<f64> = mesh
        .positions
        .iter()
        .map(|p| frame.local(*p)[axis])
        .collect();
    let (lo, hi) = t
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let len = (hi - lo).max(f64::MIN_POSITIVE);
    // Pick the offset (of 41 candidates) whose crossings stay furthest from edge ends.
    let mut best = (f64::NEG_INFINITY, 0.0);
    for k in -20..=20 {
        let o = (at + 0.001 * k as f64) * len;
        let mut worst = f64::INFINITY;
        for f in &mesh.faces {
            for e in 0..3 {
                let (a, b) = (t[f[e] as usize] - o, t[f[(e + 1) % 3] as usize] - o);
                if (a > 0.0) != (b > 0.0) {
                    let s = a / (a - b);
                    worst = worst.min(s.min(1.0 - s));
                }
            }
        }
        if worst > best.0 {
            best = (worst, o);
        }
    }
    let o = best.1;
    let d: Vec<f64> = t.iter().map(|x| x - o).collect();
    let pos = cap(&clip(mesh, &d), n);
    let neg = cap(
        &clip(mesh, &d.iter().map(|x| -x).collect::<Vec<_>>()),
        [-n[0], -n[1], -n[2]],
    );
    [neg, pos]
}

/// The part of `mesh` where `d > 0`, triangles cut exactly at `d = 0` (one new vertex per
/// cut edge); unused vertices dropped.
fn clip(mesh: &TriMesh, d: &[f64]) -> TriMesh {
    let mut positions = mesh.positions.clone();
    let mut cut: HashMap<(u32, u32), u32> = HashMap::new();
    let mut crossing = |a: u32, b: u32, positions: &mut Vec<[f64; 3]>| -> u32 {
        let key = (a.min(b), a.max(b));
        *cut.entry(key).or_insert_with(|| {
            let (da, db) = (d[key.0 as usize], d[key.1 as usize]);
            let s = da / (da - db);
            let (p, q) = (positions[key.0 as usize], positions[key.1 as usize]);
            positions.push([0, 1, 2].map(|i| p[i] + s * (q[i] - p[i])));
            (positions.len() - 1) as u32
        })
    };
    let mut faces = Vec::new();
    for f in &mesh.faces {
        let inside = f.map(|v| d[v as usize] > 0.0);
        let k = inside.iter().filter(|x| **x).count();
        match k {
            3 => faces.push(*f),
            1 | 2 => {
                // Rotate so that f[r] is the odd one out (the lone inside or lone outside).
                let lone = (0..3).find(|&i| (k == 1) == inside[i]).unwrap();
                let (a, b, c) = (f[lone], f[(lone + 1) % 3], f[(lone + 2) % 3]);
                let xab = crossing(a, b, &mut positions);
                let xca = crossing(c, a, &mut positions);
                if k == 1 {
                    faces.push([a, xab, xca]);
                } else {
                    faces.push([xab, b, c]);
                    faces.push([xab, c, xca]);
                }
            }
            _ => {}
        }
    }
    geom::compact(&TriMesh::new(positions, faces))
}

/// Closes every boundary loop of a planar cut with normal `n` (pointing out of the kept
/// side's cap): a fan around the loop's centroid when the loop is star-shaped from it,
/// else ear clipping.
fn cap(mesh: &TriMesh, n: [f64; 3]) -> TriMesh {
    let mut out = mesh.clone();
    // An orthonormal basis (u, w) of the plane with u × w = -n, so that a cap face wound
    // counter-clockwise in (u, w) has normal -n... we only need consistency, checked below.
    let helper = if n[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let u = unit(cross(n, helper));
    let w = cross(n, u);
    for lp in geom::boundary_loops(mesh) {
        if lp.len() < 3 {
            continue;
        }
        // Cap faces traverse the loop backwards: l[i+1] -> l[i].
        let rev: Vec<u32> = lp.iter().rev().copied().collect();
        let pts: Vec<[f64; 2]> = rev
            .iter()
            .map(|&v| {
                let p = mesh.positions[v as usize];
                [dot(p, u), dot(p, w)]
            })
            .collect();
        let area2: f64 = (0..pts.len())
            .map(|i| {
                let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
                a[0] * b[1] - a[1] * b[0]
            })
            .sum();
        let sign = area2.signum();
        let m = rev.len() as f64;
        let c3 = rev.iter().fold([0.0; 3], |acc, &v| {
            let p = mesh.positions[v as usize];
            [acc[0] + p[0] / m, acc[1] + p[1] / m, acc[2] + p[2] / m]
        });
        let c2 = [dot(c3, u), dot(c3, w)];
        let star = (0..pts.len()).all(|i| {
            let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
            orient(c2, a, b) * sign > 1e-12 * area2.abs()
        });
        if star {
            let ci = out.positions.len() as u32;
            out.positions.push(c3);
            for i in 0..rev.len() {
                out.faces.push([ci, rev[i], rev[(i + 1) % rev.len()]]);
            }
        } else {
            for t in ear_clip(&pts, sign) {
                out.faces.push(t.map(|i| rev[i]));
            }
        }
    }
    out
}

fn unit(a: [f64; 3]) -> [f64; 3] {
    let l = norm(a);
    a.map(|x| x / l)
}

fn orient(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// Triangulates a simple polygon (vertex order kept: triangles are (prev, ear, next)).
/// `sign` is the sign of the polygon's signed area.
fn ear_clip(pts: &[[f64; 2]], sign: f64) -> Vec<[usize; 3]> {
    let mut idx: Vec<usize> = (0..pts.len()).collect();
    let mut out = Vec::new();
    let mut guard = 0;
    while idx.len() > 3 && guard < 10 * pts.len() * pts.len() {
        guard += 1;
        let k = idx.len();
        let mut clipped = false;
        for i in 0..k {
            let (a, b, c) = (idx[(i + k - 1) % k], idx[i], idx[(i + 1) % k]);
            if orient(pts[a], pts[b], pts[c]) * sign <= 0.0 {
                continue;
            }
            let inside = idx.iter().any(|&j| {
                j != a
                    && j != b
                    && j != c
                    && orient(pts[a], pts[b], pts[j]) * sign >= 0.0
                    && orient(pts[b], pts[c], pts[j]) * sign >= 0.0
                    && orient(pts[c], pts[a], pts[j]) * sign >= 0.0
            });
            if !inside {
                out.push([a, b, c]);
                idx.remove(i);
                clipped = true;
                break;
            }
        }
        if !clipped {
            // Numerically stuck (nearly collinear run): clip the first vertex anyway.
            out.push([idx[k - 1], idx[0], idx[1]]);
            idx.remove(0);
        }
    }
    if idx.len() == 3 {
        out.push([idx[0], idx[1], idx[2]]);
    }
    out
}

/// Adds a sphere of `radius` beside the shape: beyond its extent along the second
/// principal axis by `gap`, meshed at about the shape's edge length (an icosphere of
/// level 1 to 4: at most 2562 vertices).
pub fn add_part(mesh: &TriMesh, frame: &Frame, radius: f64, gap: f64) -> TriMesh {
    let edge = geom::mean_edge(mesh).max(f64::MIN_POSITIVE);
    // Icosphere edge length at level L is about 1.1 r / 2^L.
    let level = (0..=4u32)
        .min_by(|&a, &b| {
            let ea = (1.1 * radius / 2f64.powi(a as i32) / edge).ln().abs();
            let eb = (1.1 * radius / 2f64.powi(b as i32) / edge).ln().abs();
            ea.total_cmp(&eb)
        })
        .unwrap_or(2)
        .max(1);
    let ymax = mesh
        .positions
        .iter()
        .map(|p| frame.local(*p)[1])
        .fold(f64::NEG_INFINITY, f64::max);
    let c = frame.world([0.0, ymax + gap + radius, 0.0]);
    let mut ball = heatseek_mesh::subdivide::icosphere(level);
    heatseek_mesh::transform::scale(&mut ball, radius);
    heatseek_mesh::transform::translate(&mut ball, c);
    let mut out = mesh.clone();
    out.append(&ball);
    out
}
