//! Geometry helpers shared by the variant kinds: edge lengths, normals, the principal
//! frame, geodesic (edge-graph) distances, regions, and the clean-up that keeps a cut mesh
//! manifold.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};

use heatseek_mesh::{connected_components, cross, dot, norm, sub, TriMesh};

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

/// Lumped vertex areas (one third of each incident face).
pub fn vertex_areas(mesh: &TriMesh) -> Vec<f64> {
    let mut a = vec![0.0; mesh.vertex_count()];
    for (fi, f) in mesh.faces.iter().enumerate() {
        let w = mesh.face_area(fi) / 3.0;
        for &v in f {
            a[v as usize] += w;
        }
    }
    a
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

/// Vertex neighbours (through face edges), sorted and deduplicated.
pub fn neighbours(mesh: &TriMesh) -> Vec<Vec<u32>> {
    let mut nb = vec![Vec::new(); mesh.vertex_count()];
    for f in &mesh.faces {
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            nb[a as usize].push(b);
            nb[b as usize].push(a);
        }
    }
    for l in &mut nb {
        l.sort_unstable();
        l.dedup();
    }
    nb
}

/// Edge-graph (Dijkstra) distances from `source`; unreachable vertices get infinity.
pub fn geodesic(mesh: &TriMesh, nb: &[Vec<u32>], source: u32) -> Vec<f64> {
    let mut dist = vec![f64::INFINITY; mesh.vertex_count()];
    let mut heap = BinaryHeap::new();
    dist[source as usize] = 0.0;
    heap.push(Reverse((0u64, source)));
    while let Some(Reverse((bits, v))) = heap.pop() {
        let d = f64::from_bits(bits);
        if d > dist[v as usize] {
            continue;
        }
        for &w in &nb[v as usize] {
            let nd = d + norm(sub(mesh.positions[v as usize], mesh.positions[w as usize]));
            if nd < dist[w as usize] {
                dist[w as usize] = nd;
                heap.push(Reverse((nd.to_bits(), w)));
            }
        }
    }
    dist
}

/// The geodesic radius around which `fraction` of the total vertex area lies.
pub fn radius_for_area(dist: &[f64], areas: &[f64], fraction: f64) -> f64 {
    let total: f64 = areas.iter().sum();
    let mut order: Vec<usize> = (0..dist.len()).filter(|&v| dist[v].is_finite()).collect();
    order.sort_by(|&a, &b| dist[a].total_cmp(&dist[b]).then(a.cmp(&b)));
    let mut acc = 0.0;
    for &v in &order {
        acc += areas[v];
        if acc >= fraction * total {
            return dist[v];
        }
    }
    order.last().map(|&v| dist[v]).unwrap_or(0.0)
}

/// Removes the faces flagged in `drop`, then repairs: faces are removed around any vertex
/// where the rest would meet in more than one fan (all but the largest fan), components
/// with fewer than `min_faces` faces (or all but the largest when `keep_largest`) are
/// dropped, and unused vertices are removed.
pub fn remove_faces(
    mesh: &TriMesh,
    drop: &[bool],
    keep_largest: bool,
    min_faces: usize,
) -> TriMesh {
    let mut faces: Vec<[u32; 3]> = mesh
        .faces
        .iter()
        .zip(drop)
        .filter(|(_, d)| !**d)
        .map(|(f, _)| *f)
        .collect();
    loop {
        let removed = split_fans(mesh.vertex_count(), &mut faces);
        if removed == 0 {
            break;
        }
    }
    let m = TriMesh::new(mesh.positions.clone(), faces);
    let comps = connected_components(&m);
    let mut size = vec![0usize; comps.count];
    for f in &m.faces {
        size[comps.labels[f[0] as usize] as usize] += 1;
    }
    let largest = (0..comps.count).max_by_key(|&c| (size[c], Reverse(c)));
    let faces: Vec<[u32; 3]> = m
        .faces
        .iter()
        .filter(|f| {
            let c = comps.labels[f[0] as usize] as usize;
            if keep_largest {
                Some(c) == largest
            } else {
                size[c] >= min_faces
            }
        })
        .copied()
        .collect();
    compact(&TriMesh::new(m.positions, faces))
}

/// Where the faces around a vertex form several fans (joined only at the vertex), drops
/// the faces of all but the largest fan. Returns the number of faces dropped.
fn split_fans(n: usize, faces: &mut Vec<[u32; 3]>) -> usize {
    let mut incident: Vec<Vec<u32>> = vec![Vec::new(); n];
    for (fi, f) in faces.iter().enumerate() {
        for &v in f {
            incident[v as usize].push(fi as u32);
        }
    }
    let mut kill = vec![false; faces.len()];
    for (v, inc) in incident.iter().enumerate() {
        if inc.len() < 2 {
            continue;
        }
        // Union incident faces sharing an edge at v (i.e. another common vertex).
        let mut parent: Vec<usize> = (0..inc.len()).collect();
        fn find(p: &mut [usize], mut x: usize) -> usize {
            while p[x] != x {
                p[x] = p[p[x]];
                x = p[x];
            }
            x
        }
        let mut by_other: HashMap<u32, usize> = HashMap::new();
        for (i, &fi) in inc.iter().enumerate() {
            for &w in &faces[fi as usize] {
                if w as usize == v {
                    continue;
                }
                if let Some(&j) = by_other.get(&w) {
                    let (a, b) = (find(&mut parent, i), find(&mut parent, j));
                    parent[a] = b;
                } else {
                    by_other.insert(w, i);
                }
            }
        }
        let roots: Vec<usize> = (0..inc.len()).map(|i| find(&mut parent, i)).collect();
        let mut count: HashMap<usize, usize> = HashMap::new();
        for &r in &roots {
            *count.entry(r).or_default() += 1;
        }
        if count.len() > 1 {
            let best = *count
                .iter()
                .max_by_key(|(r, c)| (**c, Reverse(**r)))
                .map(|(r, _)| r)
                .unwrap();
            for (i, &r) in roots.iter().enumerate() {
                if r != best {
                    kill[inc[i] as usize] = true;
                }
            }
        }
    }
    let before = faces.len();
    let mut i = 0;
    faces.retain(|_| {
        let keep = !kill[i];
        i += 1;
        keep
    });
    before - faces.len()
}

/// Drops vertices used by no face, renumbering in order.
pub fn compact(mesh: &TriMesh) -> TriMesh {
    let mut new_id = vec![u32::MAX; mesh.vertex_count()];
    let mut positions = Vec::new();
    let mut faces = Vec::with_capacity(mesh.face_count());
    for f in &mesh.faces {
        let g = f.map(|v| {
            let slot = &mut new_id[v as usize];
            if *slot == u32::MAX {
                *slot = positions.len() as u32;
                positions.push(mesh.positions[v as usize]);
            }
            *slot
        });
        faces.push(g);
    }
    TriMesh::new(positions, faces)
}

/// Boundary loops: each a cycle of vertices along directed boundary edges (the direction
/// in which the one incident face traverses them).
pub fn boundary_loops(mesh: &TriMesh) -> Vec<Vec<u32>> {
    let mut count: HashMap<(u32, u32), i32> = HashMap::new();
    for f in &mesh.faces {
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            *count.entry((a, b)).or_default() += 1;
        }
    }
    let mut next: HashMap<u32, u32> = HashMap::new();
    let mut starts: Vec<u32> = Vec::new();
    for (&(a, b), _) in count.iter() {
        if !count.contains_key(&(b, a)) {
            next.insert(a, b);
            starts.push(a);
        }
    }
    starts.sort_unstable();
    let mut seen: HashMap<u32, bool> = HashMap::new();
    let mut loops = Vec::new();
    for s in starts {
        if seen.contains_key(&s) {
            continue;
        }
        let mut l = vec![s];
        seen.insert(s, true);
        let mut v = s;
        while let Some(&w) = next.get(&v) {
            if w == s || seen.contains_key(&w) {
                break;
            }
            seen.insert(w, true);
            l.push(w);
            v = w;
        }
        loops.push(l);
    }
    loops
}

/// Standard normal samples (Box–Muller), deterministic in the generator.
pub fn gaussian(rng: &mut impl rand::Rng) -> f64 {
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}
