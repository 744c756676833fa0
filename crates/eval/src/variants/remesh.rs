//! Resampling variants: midpoint refinement of a region (conforming), Loop subdivision,
//! and decimation by quadric-error edge collapse that keeps the mesh manifold.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};

use heatseek_mesh::{cross, dot, norm, sub, TriMesh};

/// Splits the edges flagged by `split_edge(a, b)` at their midpoints and re-triangulates
/// every face by how many of its edges were split (1 → 2, 2 → 3, 3 → 4 triangles), so
/// the result is conforming (no hanging vertices). Returns the new mesh and, for each new
/// vertex, the edge it splits.
fn refine(mesh: &TriMesh, split_edge: impl Fn(u32, u32) -> bool) -> (TriMesh, Vec<(u32, u32)>) {
    let mut positions = mesh.positions.clone();
    let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
    let mut parents = Vec::new();
    let mut faces = Vec::with_capacity(mesh.face_count() * 4);
    for f in &mesh.faces {
        let m: [Option<u32>; 3] = [0, 1, 2].map(|k| {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            let key = (a.min(b), a.max(b));
            if !split_edge(key.0, key.1) {
                return None;
            }
            Some(*mid.entry(key).or_insert_with(|| {
                let (p, q) = (positions[a as usize], positions[b as usize]);
                positions.push([0, 1, 2].map(|i| 0.5 * (p[i] + q[i])));
                parents.push(key);
                (positions.len() - 1) as u32
            }))
        });
        let count = m.iter().filter(|x| x.is_some()).count();
        match count {
            0 => faces.push(*f),
            3 => {
                let [ab, bc, ca] = m.map(|x| x.unwrap());
                let [a, b, c] = *f;
                faces.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
            }
            1 => {
                let k = (0..3).find(|&k| m[k].is_some()).unwrap();
                let (a, b, c) = (f[k], f[(k + 1) % 3], f[(k + 2) % 3]);
                let x = m[k].unwrap();
                faces.extend([[a, x, c], [x, b, c]]);
            }
            _ => {
                // The unsplit edge is (c, a) with k the index after it.
                let k = (0..3).find(|&k| m[k].is_none()).unwrap();
                let (c, a, b) = (f[k], f[(k + 1) % 3], f[(k + 2) % 3]);
                let xab = m[(k + 1) % 3].unwrap();
                let xbc = m[(k + 2) % 3].unwrap();
                faces.extend([[xab, b, xbc], [a, xab, xbc], [a, xbc, c]]);
            }
        }
    }
    (TriMesh::new(positions, faces), parents)
}

/// Midpoint (1→4) refinement of the faces flagged in `region`, closed conformingly
/// around it. Positions are not moved: the surface is unchanged, only sampled more
/// densely there.
pub fn refine_region(mesh: &TriMesh, region: &[bool]) -> TriMesh {
    let mut marked: HashMap<(u32, u32), ()> = HashMap::new();
    for (f, &r) in mesh.faces.iter().zip(region) {
        if r {
            for k in 0..3 {
                let (a, b) = (f[k], f[(k + 1) % 3]);
                marked.insert((a.min(b), a.max(b)), ());
            }
        }
    }
    refine(mesh, |a, b| marked.contains_key(&(a, b))).0
}

/// One level of Loop subdivision; each vertex's position is blended between the Loop
/// position (`weight` 1) and the plain midpoint one (0), `weight` given per old vertex
/// (new vertices take the mean of their edge's two). Boundary edges and vertices use the
/// boundary rules (1/2–1/2 and 3/4–1/8–1/8).
pub fn loop_subdivide(mesh: &TriMesh, weight: &[f64]) -> TriMesh {
    let n = mesh.vertex_count();
    let mut opposite: HashMap<(u32, u32), Vec<u32>> = HashMap::new();
    for f in &mesh.faces {
        for k in 0..3 {
            let (a, b, c) = (f[k], f[(k + 1) % 3], f[(k + 2) % 3]);
            opposite.entry((a.min(b), a.max(b))).or_default().push(c);
        }
    }
    let mut nb: Vec<Vec<u32>> = vec![Vec::new(); n];
    let mut bnb: Vec<Vec<u32>> = vec![Vec::new(); n];
    let mut keys: Vec<&(u32, u32)> = opposite.keys().collect();
    keys.sort_unstable();
    for &&(a, b) in &keys {
        nb[a as usize].push(b);
        nb[b as usize].push(a);
        if opposite[&(a, b)].len() == 1 {
            bnb[a as usize].push(b);
            bnb[b as usize].push(a);
        }
    }
    let (mut out, parents) = refine(mesh, |_, _| true);
    let p = &mesh.positions;
    for v in 0..n {
        let loop_pos = if !bnb[v].is_empty() {
            if bnb[v].len() == 2 {
                let (a, b) = (p[bnb[v][0] as usize], p[bnb[v][1] as usize]);
                [0, 1, 2].map(|i| 0.75 * p[v][i] + 0.125 * (a[i] + b[i]))
            } else {
                p[v]
            }
        } else if nb[v].is_empty() {
            p[v]
        } else {
            let k = nb[v].len() as f64;
            let t = 0.375 + 0.25 * (2.0 * std::f64::consts::PI / k).cos();
            let beta = (0.625 - t * t) / k;
            let mut s = [0.0; 3];
            for &w in &nb[v] {
                for i in 0..3 {
                    s[i] += p[w as usize][i];
                }
            }
            [0, 1, 2].map(|i| (1.0 - k * beta) * p[v][i] + beta * s[i])
        };
        let w = weight[v];
        out.positions[v] = [0, 1, 2].map(|i| w * loop_pos[i] + (1.0 - w) * p[v][i]);
    }
    for (j, &(a, b)) in parents.iter().enumerate() {
        let opp = &opposite[&(a, b)];
        let (pa, pb) = (p[a as usize], p[b as usize]);
        let mid = [0, 1, 2].map(|i| 0.5 * (pa[i] + pb[i]));
        let loop_pos = if opp.len() == 2 {
            let (c, d) = (p[opp[0] as usize], p[opp[1] as usize]);
            [0, 1, 2].map(|i| 0.375 * (pa[i] + pb[i]) + 0.125 * (c[i] + d[i]))
        } else {
            mid
        };
        let w = 0.5 * (weight[a as usize] + weight[b as usize]);
        out.positions[n + j] = [0, 1, 2].map(|i| w * loop_pos[i] + (1.0 - w) * mid[i]);
    }
    out
}

type Quadric = [f64; 10]; // a2 ab ac ad b2 bc bd c2 cd d2

/// A collapse candidate: (cost bits, a, b, version of a, version of b).
type Candidate = (u64, u32, u32, u32, u32);

fn plane_quadric(n: [f64; 3], d: f64, w: f64) -> Quadric {
    let [a, b, c] = n;
    [
        a * a,
        a * b,
        a * c,
        a * d,
        b * b,
        b * c,
        b * d,
        c * c,
        c * d,
        d * d,
    ]
    .map(|x| x * w)
}

fn q_add(a: &Quadric, b: &Quadric) -> Quadric {
    let mut r = *a;
    for i in 0..10 {
        r[i] += b[i];
    }
    r
}

fn q_eval(q: &Quadric, p: [f64; 3]) -> f64 {
    let [x, y, z] = p;
    q[0] * x * x
        + 2.0 * q[1] * x * y
        + 2.0 * q[2] * x * z
        + 2.0 * q[3] * x
        + q[4] * y * y
        + 2.0 * q[5] * y * z
        + 2.0 * q[6] * y
        + q[7] * z * z
        + 2.0 * q[8] * z
        + q[9]
}

/// The minimiser of `q`, when its 3×3 part is well conditioned.
fn q_optimum(q: &Quadric) -> Option<[f64; 3]> {
    let m = [[q[0], q[1], q[2]], [q[1], q[4], q[5]], [q[2], q[5], q[7]]];
    let rhs = [-q[3], -q[6], -q[8]];
    let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    let scale = (q[0] + q[4] + q[7]).powi(3);
    if det.is_nan() || det.abs() <= 1e-9 * scale {
        return None;
    }
    let solve = |col: usize| {
        let mut mm = m;
        for r in 0..3 {
            mm[r][col] = rhs[r];
        }
        (mm[0][0] * (mm[1][1] * mm[2][2] - mm[1][2] * mm[2][1])
            - mm[0][1] * (mm[1][0] * mm[2][2] - mm[1][2] * mm[2][0])
            + mm[0][2] * (mm[1][0] * mm[2][1] - mm[1][1] * mm[2][0]))
            / det
    };
    Some([solve(0), solve(1), solve(2)])
}

/// Decimates to at most `target_faces` faces by quadric-error (Garland–Heckbert) edge
/// collapse. A collapse is done only when it keeps the mesh manifold and of the same
/// topology (link condition; every vertex keeps valence ≥ 3), flips no face (normals turn
/// less than about 78°) and touches no boundary vertex. Stops early when no collapse is
/// allowed. The new vertex goes to the quadric's optimum when it lies near the edge,
/// else to the best of the two ends and the midpoint.
pub fn decimate(mesh: &TriMesh, target_faces: usize) -> TriMesh {
    let n = mesh.vertex_count();
    let mut pos = mesh.positions.clone();
    let mut faces = mesh.faces.clone();
    let mut alive_f = vec![true; faces.len()];
    let mut inc: Vec<Vec<u32>> = vec![Vec::new(); n];
    for (fi, f) in faces.iter().enumerate() {
        for &v in f {
            inc[v as usize].push(fi as u32);
        }
    }
    // Boundary vertices stay put.
    let mut edge_count: HashMap<(u32, u32), u32> = HashMap::new();
    for f in &faces {
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            *edge_count.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    let mut boundary = vec![false; n];
    for (&(a, b), &c) in &edge_count {
        if c != 2 {
            boundary[a as usize] = true;
            boundary[b as usize] = true;
        }
    }
    let mut quad: Vec<Quadric> = vec![[0.0; 10]; n];
    for f in &faces {
        let [a, b, c] = f.map(|v| pos[v as usize]);
        let nn = cross(sub(b, a), sub(c, a));
        let l = norm(nn);
        if l == 0.0 {
            continue;
        }
        let u = nn.map(|x| x / l);
        let q = plane_quadric(u, -dot(u, a), 0.5 * l);
        for &v in f {
            quad[v as usize] = q_add(&quad[v as usize], &q);
        }
    }
    let mut version = vec![0u32; n];
    let mut heap: BinaryHeap<Reverse<Candidate>> = BinaryHeap::new();
    let placement = |quad: &[Quadric], pos: &[[f64; 3]], a: u32, b: u32| -> ([f64; 3], f64) {
        let q = q_add(&quad[a as usize], &quad[b as usize]);
        let (pa, pb) = (pos[a as usize], pos[b as usize]);
        let mid = [0, 1, 2].map(|i| 0.5 * (pa[i] + pb[i]));
        let mut cands = vec![pa, pb, mid];
        if let Some(o) = q_optimum(&q) {
            if norm(sub(o, mid)) <= norm(sub(pa, pb)) {
                cands.push(o);
            }
        }
        let mut best = (mid, f64::INFINITY);
        for c in cands {
            let e = q_eval(&q, c).max(0.0);
            if e < best.1 {
                best = (c, e);
            }
        }
        best
    };
    let push = |heap: &mut BinaryHeap<_>,
                quad: &[Quadric],
                pos: &[[f64; 3]],
                version: &[u32],
                a: u32,
                b: u32| {
        let (_, e) = placement(quad, pos, a, b);
        let len = norm(sub(pos[a as usize], pos[b as usize]));
        // Ties (flat regions) are broken by length so that short edges go first.
        let cost = e + 1e-9 * len * len;
        heap.push(Reverse((
            cost.to_bits(),
            a,
            b,
            version[a as usize],
            version[b as usize],
        )));
    };
    for &(a, b) in edge_count.keys().collect::<std::collections::BTreeSet<_>>() {
        if !boundary[a as usize] && !boundary[b as usize] {
            push(&mut heap, &quad, &pos, &version, a, b);
        }
    }
    let neighbours = |inc: &[Vec<u32>], faces: &[[u32; 3]], v: u32| -> Vec<u32> {
        let mut s: Vec<u32> = inc[v as usize]
            .iter()
            .flat_map(|&f| faces[f as usize])
            .filter(|&w| w != v)
            .collect();
        s.sort_unstable();
        s.dedup();
        s
    };
    let mut live = faces.len();
    while live > target_faces {
        let Some(Reverse((_, a, b, va, vb))) = heap.pop() else {
            break;
        };
        if version[a as usize] != va || version[b as usize] != vb {
            continue;
        }
        let na = neighbours(&inc, &faces, a);
        if !na.contains(&b) {
            continue;
        }
        let nbb = neighbours(&inc, &faces, b);
        let common: Vec<u32> = na.iter().filter(|x| nbb.contains(x)).copied().collect();
        let shared: Vec<u32> = inc[a as usize]
            .iter()
            .filter(|&&f| faces[f as usize].contains(&b))
            .copied()
            .collect();
        if common.len() != 2 || shared.len() != 2 {
            continue;
        }
        let union = na.len() + nbb.len() - common.len() - 2;
        if union < 3
            || common
                .iter()
                .any(|&c| neighbours(&inc, &faces, c).len() <= 3)
        {
            continue;
        }
        let (p, _) = placement(&quad, &pos, a, b);
        // No flips: faces that move (around a or b, except the two removed).
        let mut ok = true;
        for &v in &[a, b] {
            for &fi in &inc[v as usize] {
                if shared.contains(&fi) {
                    continue;
                }
                let f = faces[fi as usize];
                let old = f.map(|u| pos[u as usize]);
                let new = f.map(|u| if u == a || u == b { p } else { pos[u as usize] });
                let n0 = cross(sub(old[1], old[0]), sub(old[2], old[0]));
                let n1 = cross(sub(new[1], new[0]), sub(new[2], new[0]));
                let (l0, l1) = (norm(n0), norm(n1));
                if l1 <= 1e-12 * l0 || dot(n0, n1) < 0.2 * l0 * l1 {
                    ok = false;
                    break;
                }
            }
            if !ok {
                break;
            }
        }
        if !ok {
            continue;
        }
        // Collapse b into a.
        for &fi in &shared {
            alive_f[fi as usize] = false;
            for &u in &faces[fi as usize] {
                inc[u as usize].retain(|&g| g != fi);
            }
            live -= 1;
        }
        let moved: Vec<u32> = inc[b as usize].clone();
        for &fi in &moved {
            for u in faces[fi as usize].iter_mut() {
                if *u == b {
                    *u = a;
                }
            }
            inc[a as usize].push(fi);
        }
        inc[b as usize].clear();
        pos[a as usize] = p;
        quad[a as usize] = q_add(&quad[a as usize], &quad[b as usize]);
        version[a as usize] += 1;
        version[b as usize] += 1;
        for w in neighbours(&inc, &faces, a) {
            if !boundary[w as usize] {
                let (x, y) = (a.min(w), a.max(w));
                push(&mut heap, &quad, &pos, &version, x, y);
            }
        }
    }
    let kept: Vec<[u32; 3]> = faces
        .iter()
        .zip(&alive_f)
        .filter(|(_, a)| **a)
        .map(|(f, _)| *f)
        .collect();
    super::geom::compact(&TriMesh::new(pos, kept))
}
