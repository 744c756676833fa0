//! Spikes: single vertices thrown off the surface (scanner outliers, shot noise).
//!
//! A spike's few long triangles can hold more area than hundreds of ordinary vertices
//! (a vertex moved 20 edge lengths away makes its ring's triangles ~20× as large), and a
//! spectrum in units of area then describes the spikes more than the shape; shot noise of
//! a few edges, on a tenth of the vertices, makes the surface a hedgehog whose bags match
//! other hedgehogs. [`find`] flags a vertex whose distance `h` from the centroid `c` of its
//! one-ring is more than [`SPIKE_RATIO`] times the ring's size (the median length of the
//! edges opposite the vertex, or the ring's median distance from `c` where larger: a vertex
//! at a crease or at the corner of a fan of slivers has its ring spread around it) and more
//! than [`MIN_HEIGHT`] median edges of the mesh, *and* whose surface continues around the
//! ring: its second ring lies further from the spike's axis (the line from `c` to the
//! vertex) than the ring. Only interior vertices are judged. That second test keeps the
//! apex of a cone or a needle (its ring bounds the base, whose other vertices lie inside
//! the ring, or are the ring itself, or go on under it). [`remove`] moves each flagged
//! vertex to the centroid of its ring's other (unflagged) vertices, in passes until none
//! is left.

use crate::{dot, norm, sub, TriMesh};

/// `h` over the ring's spacing above which a vertex is a spike (given the second-ring
/// test and [`MIN_HEIGHT`]). 6 until stop 38 caught only vertices thrown far off; our own
/// shot noise (3 mean edges along the normal) stands about 3 ring sizes out, and at 2 the
/// spike rule takes 90% of it (259 of 287 on a synthetic ball at strength 5, against 0):
/// synth 0.947 → 0.954 (shot noise 0.926 → 0.975), the second generator's 2% of vertices
/// thrown 5% of the diagonal 0.920 → 0.989 (docs/passes.md, twenty-second pass). No vertex of the
/// 31 poses, the 120 synthetic shapes, the bundled library or the second generator's
/// noise-free kinds is a spike at 2 (with [`MIN_HEIGHT`]).
pub const SPIKE_RATIO: f64 = 2.0;

/// A spike also stands at least this many median edge lengths (the whole mesh's) off its
/// ring's centroid: a vertex a fraction of an edge out of a tiny fan of slivers (the cat
/// poses have one at the nose) is a meshing detail, not an outlier, and holds no area.
pub const MIN_HEIGHT: f64 = 1.0;

/// A spike's second ring lies around its ring, not under it: its mean distance from the
/// spike's axis is more than this times the ring's (median) (about 2 on a smooth surface;
/// about 1 under a cone's apex or a finger's tip).
const AROUND: f64 = 1.25;

/// At most this many passes of [`remove`].
const PASSES: usize = 4;

/// The vertices of `mesh` that are spikes (ascending).
pub fn find(mesh: &TriMesh) -> Vec<u32> {
    find_with(mesh, &Rings::new(mesh))
}

/// `mesh` with its spikes moved onto the centroids of their rings' other vertices, and how
/// many vertices were moved (0: the mesh is returned unchanged, bit for bit).
pub fn remove(mesh: &TriMesh) -> (TriMesh, usize) {
    let rings = Rings::new(mesh);
    let mut out = mesh.clone();
    let mut moved = vec![false; mesh.positions.len()];
    let mut flagged = vec![false; mesh.positions.len()];
    for _ in 0..PASSES {
        let spikes = find_with(&out, &rings);
        if spikes.is_empty() {
            break;
        }
        for &v in &spikes {
            flagged[v as usize] = true;
        }
        let to: Vec<[f64; 3]> = spikes
            .iter()
            .map(|&v| centroid(&out, &rings.neighbours[v as usize], &flagged))
            .collect();
        for (&v, p) in spikes.iter().zip(to) {
            out.positions[v as usize] = p;
            moved[v as usize] = true;
            flagged[v as usize] = false;
        }
    }
    let count = moved.iter().filter(|m| **m).count();
    (out, count)
}

/// Each vertex's distinct neighbours (sorted) and the edges opposite it in its faces.
struct Rings {
    neighbours: Vec<Vec<u32>>,
    opposite: Vec<Vec<(u32, u32)>>,
}

impl Rings {
    fn new(mesh: &TriMesh) -> Rings {
        // A degenerate face makes a vertex its own neighbour: not part of its ring.
        let mut neighbours = crate::crop::neighbours(mesh);
        for (v, r) in neighbours.iter_mut().enumerate() {
            r.retain(|&u| u as usize != v);
        }
        let mut opposite: Vec<Vec<(u32, u32)>> = vec![Vec::new(); mesh.positions.len()];
        for f in &mesh.faces {
            for k in 0..3 {
                let (a, b, c) = (f[k], f[(k + 1) % 3], f[(k + 2) % 3]);
                if a != b && a != c && b != c {
                    opposite[a as usize].push((b, c));
                }
            }
        }
        Rings {
            neighbours,
            opposite,
        }
    }
}

/// The centroid of `ring`'s vertices, leaving out those in `skip` (all of them when that
/// would leave none).
fn centroid(mesh: &TriMesh, ring: &[u32], skip: &[bool]) -> [f64; 3] {
    let kept: Vec<u32> = ring
        .iter()
        .copied()
        .filter(|&u| !skip[u as usize])
        .collect();
    let use_ = if kept.is_empty() { ring } else { &kept[..] };
    let mut c = [0.0; 3];
    for &u in use_ {
        let p = mesh.positions[u as usize];
        for d in 0..3 {
            c[d] += p[d];
        }
    }
    c.map(|x| x / use_.len() as f64)
}

/// The median length of the edges opposite `v` in its faces: the ring's spacing, which a
/// second spike in the ring lengthens for two of its edges only.
fn spacing(mesh: &TriMesh, opposite: &[(u32, u32)]) -> f64 {
    median(
        opposite
            .iter()
            .map(|&(a, b)| norm(sub(mesh.positions[a as usize], mesh.positions[b as usize])))
            .collect(),
    )
}

/// The median length of the mesh's edges (each face's three, so an interior edge counts
/// twice).
fn median_edge(mesh: &TriMesh) -> f64 {
    let pos = |i: u32| mesh.positions[i as usize];
    median(
        mesh.faces
            .iter()
            .flat_map(|f| (0..3).map(move |k| norm(sub(pos(f[k]), pos(f[(k + 1) % 3])))))
            .collect(),
    )
}

/// The median (0 for none).
fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    }
}

fn find_with(mesh: &TriMesh, rings: &Rings) -> Vec<u32> {
    let pos = |i: u32| mesh.positions[i as usize];
    let none = vec![false; mesh.positions.len()];
    let mut out = Vec::new();
    let mut mark = vec![u32::MAX; mesh.positions.len()];
    // The mesh's median edge length, computed when a first vertex passes the ratio test
    // (a clean mesh has none).
    let mut edge: Option<f64> = None;
    for (v, r) in rings.neighbours.iter().enumerate() {
        // Only interior vertices of a closed fan (as many faces as neighbours): a boundary
        // vertex's ring lies on one side of it by nature.
        if r.len() < 3 || rings.opposite[v].len() != r.len() {
            continue;
        }
        let c = centroid(mesh, r, &none);
        let h = norm(sub(pos(v as u32), c));
        // The ring's size: its spacing, or its spread about c where that is larger (a
        // vertex at a crease or at the corner of a fan of slivers).
        let spread = median(r.iter().map(|&u| norm(sub(pos(u), c))).collect());
        let size = spacing(mesh, &rings.opposite[v]).max(spread);
        if !(size > 0.0 && h > SPIKE_RATIO * size) {
            continue;
        }
        if h <= MIN_HEIGHT * *edge.get_or_insert_with(|| median_edge(mesh)) {
            continue;
        }
        // Distances from the spike's axis (through c, towards v): the ring's median, and
        // the mean of the second ring (neighbours of the ring, neither v nor in the ring).
        let axis = sub(pos(v as u32), c).map(|x| x / h);
        let off_axis = |w: u32| {
            let d = sub(pos(w), c);
            let along = dot(d, axis);
            norm(sub(d, axis.map(|x| x * along)))
        };
        let radius = median(r.iter().map(|&u| off_axis(u)).collect());
        mark[v] = v as u32;
        for &u in r {
            mark[u as usize] = v as u32;
        }
        let (mut sum, mut count) = (0.0, 0usize);
        for &u in r {
            for &w in &rings.neighbours[u as usize] {
                if mark[w as usize] != v as u32 {
                    mark[w as usize] = v as u32;
                    sum += off_axis(w);
                    count += 1;
                }
            }
        }
        if count > 0 && sum / count as f64 > AROUND * radius {
            out.push(v as u32);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::subdivide::icosphere;

    /// A flat grid of (n+1)² vertices, spacing 1, in the z = 0 plane.
    fn grid(n: u32) -> TriMesh {
        let mut positions = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                positions.push([i as f64, j as f64, 0.0]);
            }
        }
        let id = |i: u32, j: u32| j * (n + 1) + i;
        let mut faces = Vec::new();
        for j in 0..n {
            for i in 0..n {
                faces.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                faces.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        TriMesh::new(positions, faces)
    }

    #[test]
    fn a_vertex_thrown_off_a_plane_is_found_and_put_back() {
        let mut m = grid(10);
        let v = 5 * 11 + 5;
        m.positions[v] = [5.3, 4.8, 12.0];
        assert_eq!(find(&m), vec![v as u32]);
        let (fixed, moved) = remove(&m);
        assert_eq!(moved, 1);
        assert!(norm(sub(fixed.positions[v], [5.0, 5.0, 0.0])) < 1e-9);
        assert!(find(&fixed).is_empty());
    }

    #[test]
    fn shot_noise_of_three_edges_is_found_and_a_meshing_detail_is_not() {
        // Shot noise as our generator makes it: a vertex moved 3 edges along the normal.
        let mut m = grid(10);
        let v = 4 * 11 + 6;
        m.positions[v][2] = -3.0;
        assert_eq!(find(&m), vec![v as u32]);
        // A vertex 0.05 edges above a tiny triangle (side 0.02) inserted in a face: 3 ring
        // sizes out, but a meshing detail (the cat poses' nose has one), not an outlier.
        let mut m = grid(10);
        let [a, b, c] = m.faces[57];
        let g = [a, b, c].iter().fold([0.0; 3], |acc, &i| {
            let p = m.positions[i as usize];
            [
                acc[0] + p[0] / 3.0,
                acc[1] + p[1] / 3.0,
                acc[2] + p[2] / 3.0,
            ]
        });
        let base = m.positions.len() as u32;
        for &i in &[a, b, c] {
            let p = m.positions[i as usize];
            m.positions
                .push([0, 1, 2].map(|d| g[d] + 0.01 * (p[d] - g[d]) / norm(sub(p, g))));
        }
        m.positions.push([g[0], g[1], g[2] + 0.05]);
        let (p, q, r, tip) = (base, base + 1, base + 2, base + 3);
        m.faces[57] = [tip, p, q];
        m.faces.extend([
            [tip, q, r],
            [tip, r, p],
            [a, b, q],
            [a, q, p],
            [b, c, r],
            [b, r, q],
            [c, a, p],
            [c, p, r],
        ]);
        assert!(find(&m).is_empty());
        // The same detail at full height (2 edges up) is a spike.
        m.positions[tip as usize][2] = 2.0;
        assert_eq!(find(&m), vec![tip]);
    }

    #[test]
    fn two_spikes_side_by_side_both_go() {
        let mut m = grid(10);
        m.positions[5 * 11 + 5][2] = 15.0;
        m.positions[5 * 11 + 6][2] = -15.0;
        let (fixed, moved) = remove(&m);
        assert_eq!(moved, 2);
        assert!(
            fixed.positions.iter().all(|p| p[2].abs() < 1.0),
            "{:?}",
            fixed.positions
        );
    }

    #[test]
    fn clean_surfaces_and_cone_apexes_are_left_alone() {
        let sphere = icosphere(3);
        assert!(find(&sphere).is_empty());
        let (same, moved) = remove(&sphere);
        assert_eq!((moved, &same), (0, &sphere));
        // A needle-like cone (height 20 × base radius, 12 sides) with a fan base around a
        // centre vertex, and one whose base is the ring itself (no centre vertex).
        for centre in [true, false] {
            let mut positions = vec![[0.0, 0.0, 20.0]];
            let mut faces = Vec::new();
            for i in 0..12u32 {
                let a = std::f64::consts::TAU * i as f64 / 12.0;
                positions.push([a.cos(), a.sin(), 0.0]);
                faces.push([0, 1 + i, 1 + (i + 1) % 12]);
            }
            if centre {
                positions.push([0.0, 0.0, 0.0]);
                for i in 0..12u32 {
                    faces.push([13, 1 + (i + 1) % 12, 1 + i]);
                }
            } else {
                for i in 1..11u32 {
                    faces.push([1, 1 + (i + 1), 1 + i]);
                }
            }
            let cone = TriMesh::new(positions, faces);
            assert!(find(&cone).is_empty(), "centre {centre}");
        }
        // A needle: its tip 20 above a ring of radius 1, a wider ring (1.2) under it.
        let mut positions = vec![[0.0, 0.0, 20.0]];
        let mut faces = Vec::new();
        for i in 0..12u32 {
            let a = std::f64::consts::TAU * i as f64 / 12.0;
            positions.push([a.cos(), a.sin(), 0.0]);
            positions.push([1.2 * a.cos(), 1.2 * a.sin(), -1.0]);
        }
        for i in 0..12u32 {
            let (r1, r1n) = (1 + 2 * i, 1 + 2 * ((i + 1) % 12));
            faces.push([0, r1, r1n]);
            faces.push([r1, r1 + 1, r1n + 1]);
            faces.push([r1, r1n + 1, r1n]);
        }
        assert!(find(&TriMesh::new(positions, faces)).is_empty());
    }
}
