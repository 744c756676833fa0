//! Cutting a surface: geodesic (edge-graph) distances and regions, removing faces while
//! keeping the rest manifold, boundary loops, and the partial views of a library shape.
//!
//! A partial query (a scan of one side, a shape with a region cut away) has a different
//! heat diffusion everywhere, not only near the cut, so its SI-HKS matches no whole shape
//! well. [`partial_views`] makes copies of a library shape with a geodesic disc removed
//! around well-spread centres, for the index to describe beside the shape itself; an open
//! query ([`longest_boundary_loop`]) is then also compared with those views. The variant
//! generator of `heatseek eval` cuts its partial shapes with the same [`without_disc`].

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};

use crate::{connected_components, norm, sub, TriMesh};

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

/// Drops the geodesic disc holding `fraction` of the area around vertex `centre` and
/// keeps the largest remaining piece (repaired to stay manifold).
pub fn without_disc(mesh: &TriMesh, centre: u32, fraction: f64) -> TriMesh {
    let nb = neighbours(mesh);
    let areas = vertex_areas(mesh);
    let dist = geodesic(mesh, &nb, centre);
    let r = radius_for_area(&dist, &areas, fraction);
    let drop: Vec<bool> = mesh
        .faces
        .iter()
        .map(|f| f.iter().all(|&u| dist[u as usize] <= r))
        .collect();
    remove_faces(mesh, &drop, true, 1)
}

/// The area-weighted centroid of the vertices (`areas` from [`vertex_areas`]); None
/// when the mesh has no area.
fn centroid(mesh: &TriMesh, areas: &[f64]) -> Option<[f64; 3]> {
    let total: f64 = areas.iter().sum();
    if total.is_nan() || total <= 0.0 {
        return None;
    }
    let mut c = [0.0; 3];
    for (p, a) in mesh.positions.iter().zip(areas) {
        for k in 0..3 {
            c[k] += p[k] * a / total;
        }
    }
    Some(c)
}

/// Drops the `fraction` of the area beyond a plane normal to the direction from the
/// area-weighted centroid to vertex `centre` (the faces whose vertices all lie at or past
/// it) and keeps the largest remaining piece, repaired to stay manifold: a side cut off
/// straight, as a scan of one side or a saw leaves it, where [`without_disc`] takes a
/// region around a point. The mesh as it is when it has no area or `centre` is the
/// centroid.
pub fn without_plane(mesh: &TriMesh, centre: u32, fraction: f64) -> TriMesh {
    let areas = vertex_areas(mesh);
    let total: f64 = areas.iter().sum();
    let (Some(c), Some(&p)) = (centroid(mesh, &areas), mesh.positions.get(centre as usize)) else {
        return mesh.clone();
    };
    let d = sub(p, c);
    let l = norm(d);
    if !(l > 0.0 && l.is_finite()) {
        return mesh.clone();
    }
    let along: Vec<f64> = mesh
        .positions
        .iter()
        .map(|q| {
            let q = sub(*q, c);
            (q[0] * d[0] + q[1] * d[1] + q[2] * d[2]) / l
        })
        .collect();
    // The plane's offset: the vertices furthest along d hold `fraction` of the area.
    let mut order: Vec<usize> = (0..along.len()).collect();
    order.sort_by(|&a, &b| along[b].total_cmp(&along[a]).then(a.cmp(&b)));
    let (mut held, mut cut) = (0.0, f64::INFINITY);
    for &v in &order {
        held += areas[v];
        cut = along[v];
        if held >= fraction * total {
            break;
        }
    }
    let drop: Vec<bool> = mesh
        .faces
        .iter()
        .map(|f| f.iter().all(|&u| along[u as usize] >= cut))
        .collect();
    remove_faces(mesh, &drop, true, 1)
}

/// `count` well-spread vertices: the one farthest (straight line) from the area-weighted
/// centroid, then each next the farthest (geodesically) from those chosen, so a body's
/// extremities come first. A vertex another component holds counts as infinitely far, so
/// every component gets a centre before any gets a second. Deterministic; fewer when the
/// mesh has fewer vertices with area.
pub fn view_centres(mesh: &TriMesh, count: usize) -> Vec<u32> {
    let areas = vertex_areas(mesh);
    let Some(c) = centroid(mesh, &areas).filter(|_| count > 0) else {
        return Vec::new();
    };
    let with_area = |v: usize| areas[v] > 0.0;
    let Some(first) = (0..mesh.vertex_count())
        .filter(|&v| with_area(v))
        .max_by(|&a, &b| {
            let (da, db) = (
                norm(sub(mesh.positions[a], c)),
                norm(sub(mesh.positions[b], c)),
            );
            da.total_cmp(&db).then(b.cmp(&a))
        })
    else {
        return Vec::new();
    };
    let nb = neighbours(mesh);
    let mut centres = vec![first as u32];
    let mut nearest = geodesic(mesh, &nb, first as u32);
    while centres.len() < count {
        let next = (0..mesh.vertex_count())
            .filter(|&v| with_area(v))
            .max_by(|&a, &b| nearest[a].total_cmp(&nearest[b]).then(b.cmp(&a)));
        match next {
            Some(v) if nearest[v] > 0.0 => {
                centres.push(v as u32);
                let d = geodesic(mesh, &nb, v as u32);
                for (n, x) in nearest.iter_mut().zip(d) {
                    *n = n.min(x);
                }
            }
            _ => break,
        }
    }
    centres
}

/// The partial views of a library shape: for each fraction in `fractions`, the mesh
/// without the geodesic disc of that share of the area around each of `count`
/// [`view_centres`]. A view that keeps less than a tenth of the faces is left out.
pub fn partial_views(mesh: &TriMesh, count: usize, fractions: &[f64]) -> Vec<TriMesh> {
    let centres = view_centres(mesh, count);
    let mut out = Vec::new();
    for &f in fractions {
        for &c in &centres {
            let v = without_disc(mesh, c, f);
            if keeps_enough(mesh, &v) {
                out.push(v);
            }
        }
    }
    out
}

/// The plane views of a library shape: the mesh without the `fraction` of its area beyond
/// a plane facing each of `count` [`view_centres`] ([`without_plane`]). A view that keeps
/// less than a tenth of the faces is left out, as in [`partial_views`].
pub fn plane_views(mesh: &TriMesh, count: usize, fraction: f64) -> Vec<TriMesh> {
    view_centres(mesh, count)
        .into_iter()
        .map(|c| without_plane(mesh, c, fraction))
        .filter(|v| keeps_enough(mesh, v))
        .collect()
}

/// Whether a view of `mesh` keeps at least a tenth of its faces (and some).
fn keeps_enough(mesh: &TriMesh, view: &TriMesh) -> bool {
    view.face_count() * 10 >= mesh.face_count() && view.face_count() > 0
}

/// A boundary loop of at most this many edges is a defect, not a region cut away: a
/// missing triangle or three, as coarse decimation and repairs leave them. On a mesh of 60
/// vertices such a loop measures up to 1.1 √area, and 9 of 31 poses decimated to 1% of
/// their faces (a second generator's `qdec99`) looked open with loops of 2–5 edges (README,
/// eighteenth pass); every cut of the variant generators has far more edges.
pub const DEFECT_LOOP_EDGES: usize = 5;

/// Length of the longest loop of boundary edges over √(total area): 0 for a closed
/// surface, small for a few holes, large for a shape with a region cut away (the variant
/// generator's partial shapes measure 0.3–4.5, its holes at most 0.4; README, issue 12).
/// Loops of at most [`DEFECT_LOOP_EDGES`] edges do not count.
pub fn longest_boundary_loop(mesh: &TriMesh) -> f64 {
    let area = mesh.total_area();
    if area.is_nan() || area <= 0.0 {
        return 0.0;
    }
    let longest = boundary_loops(mesh)
        .iter()
        .filter(|l| l.len() > DEFECT_LOOP_EDGES)
        .map(|l| {
            (0..l.len())
                .map(|i| {
                    let (a, b) = (l[i], l[(i + 1) % l.len()]);
                    norm(sub(mesh.positions[a as usize], mesh.positions[b as usize]))
                })
                .sum::<f64>()
        })
        .fold(0.0, f64::max);
    longest / area.sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::subdivide::icosphere;

    #[test]
    fn a_loop_of_a_few_edges_on_a_coarse_mesh_is_a_defect_not_a_cut() {
        // 42 vertices: one triangle missing is a loop of 3 edges, almost √area long, but
        // not a region cut away.
        let s = icosphere(1);
        let one: Vec<bool> = (0..s.face_count()).map(|f| f == 0).collect();
        let holed = remove_faces(&s, &one, false, 1);
        let loops = boundary_loops(&holed);
        assert_eq!(loops.len(), 1);
        assert_eq!(loops[0].len(), 3);
        assert_eq!(longest_boundary_loop(&holed), 0.0);
        // A disc of a fifth of a finer sphere is a cut (a loop of more edges).
        let cut = without_disc(&icosphere(2), 0, 0.2);
        assert!(boundary_loops(&cut)[0].len() > DEFECT_LOOP_EDGES);
        assert!(longest_boundary_loop(&cut) > 0.5);
    }

    #[test]
    fn a_disc_of_a_fifth_leaves_four_fifths_and_one_boundary_loop() {
        let s = icosphere(3);
        assert_eq!(longest_boundary_loop(&s), 0.0);
        let cut = without_disc(&s, 0, 0.2);
        let kept = cut.total_area() / s.total_area();
        assert!((0.75..0.85).contains(&kept), "{kept}");
        assert_eq!(boundary_loops(&cut).len(), 1);
        // The circle around a fifth of a sphere of area 4π is 2π·0.8/√(4π) ≈ 1.42; the
        // loop follows mesh edges, a zigzag up to a third longer.
        let l = longest_boundary_loop(&cut);
        assert!((1.4..1.95).contains(&l), "{l}");
    }

    #[test]
    fn view_centres_are_spread_and_cover_every_component() {
        let s = icosphere(2);
        let c = view_centres(&s, 2);
        assert_eq!(c.len(), 2);
        // The second is (about) antipodal to the first.
        let (a, b) = (s.positions[c[0] as usize], s.positions[c[1] as usize]);
        assert!(norm(sub(a, b)) > 1.9, "{a:?} {b:?}");
        // Two spheres: one centre on each before a second on either.
        let mut two = icosphere(2);
        let mut far = icosphere(1);
        for p in &mut far.positions {
            p[0] += 5.0;
        }
        two.append(&far);
        let c = view_centres(&two, 2);
        let sides: Vec<bool> = c
            .iter()
            .map(|&v| two.positions[v as usize][0] > 2.5)
            .collect();
        assert!(sides[0] != sides[1], "{sides:?}");
        assert_eq!(view_centres(&TriMesh::default(), 3), Vec::<u32>::new());
    }

    #[test]
    fn a_plane_view_cuts_the_side_facing_its_centre_straight() {
        let s = icosphere(3);
        let centres = view_centres(&s, 2);
        for &c in &centres {
            let v = without_plane(&s, c, 0.3);
            let kept = v.total_area() / s.total_area();
            assert!((kept - 0.7).abs() < 0.05, "{kept}");
            // What is left lies behind the plane (at 0.4 of the radius for a 30% cap, a
            // kept face reaching at most an edge past it), and the cut edge is one loop.
            let p = s.positions[c as usize];
            let dir = norm(p);
            let reach = v
                .positions
                .iter()
                .map(|q| (q[0] * p[0] + q[1] * p[1] + q[2] * p[2]) / dir)
                .fold(f64::NEG_INFINITY, f64::max);
            assert!(reach < 0.6 * dir, "{reach} of {dir}");
            assert_eq!(boundary_loops(&v).len(), 1);
        }
        assert_eq!(plane_views(&s, 3, 0.3).len(), 3);
        assert!(plane_views(&s, 0, 0.3).is_empty());
        // No area: nothing to cut.
        assert_eq!(without_plane(&TriMesh::default(), 0, 0.3).face_count(), 0);
    }

    #[test]
    fn partial_views_are_one_per_centre_and_fraction() {
        let s = icosphere(3);
        let v = partial_views(&s, 3, &[0.2, 0.3]);
        assert_eq!(v.len(), 6);
        for (i, m) in v.iter().enumerate() {
            let kept = m.total_area() / s.total_area();
            let want = if i < 3 { 0.8 } else { 0.7 };
            assert!((kept - want).abs() < 0.06, "view {i}: {kept}");
            assert!(longest_boundary_loop(m) > 1.0);
        }
        assert!(partial_views(&s, 0, &[0.2]).is_empty());
    }
}
