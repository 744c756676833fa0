//! Topology check of a triangle mesh: is it closed, manifold, consistently oriented, how
//! many components and handles does it have. Used to validate every generated shape and
//! every variant.

use std::collections::HashMap;

use heatseek_mesh::{connected_components, TriMesh};

/// What [`check`] found. A clean closed surface has every count of problems at zero.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct Topology {
    /// Vertices.
    pub vertices: usize,
    /// Faces.
    pub faces: usize,
    /// Distinct undirected edges.
    pub edges: usize,
    /// Edges with one incident face (the rim of a hole).
    pub boundary_edges: usize,
    /// Edges with three or more incident faces.
    pub nonmanifold_edges: usize,
    /// Manifold edges whose two faces traverse them in the same direction.
    pub misoriented_edges: usize,
    /// Vertices whose incident faces do not form a single fan or disc.
    pub nonmanifold_vertices: usize,
    /// Vertices used by no face.
    pub unreferenced_vertices: usize,
    /// Faces with a repeated corner, an index out of range, a non-finite corner or zero area.
    pub degenerate_faces: usize,
    /// Connected components of the faces (unreferenced vertices not counted).
    pub components: usize,
    /// Sum of the genera of the closed components (0 when any component has a boundary).
    pub genus: usize,
}

impl Topology {
    /// Closed (no boundary), manifold, consistently oriented, with no degenerate faces or
    /// loose vertices.
    pub fn is_closed_manifold(&self) -> bool {
        self.boundary_edges == 0 && self.is_manifold()
    }

    /// Manifold (possibly with boundary), consistently oriented, no degenerate faces or
    /// loose vertices.
    pub fn is_manifold(&self) -> bool {
        self.nonmanifold_edges == 0
            && self.misoriented_edges == 0
            && self.nonmanifold_vertices == 0
            && self.unreferenced_vertices == 0
            && self.degenerate_faces == 0
            && self.faces > 0
    }
}

/// Checks `mesh` (never panics, whatever the indices).
pub fn check(mesh: &TriMesh) -> Topology {
    let n = mesh.vertex_count();
    let mut t = Topology {
        vertices: n,
        faces: mesh.face_count(),
        ..Default::default()
    };
    let mut valid = Vec::with_capacity(mesh.face_count());
    for (i, f) in mesh.faces.iter().enumerate() {
        let ok = f.iter().all(|&v| (v as usize) < n)
            && f[0] != f[1]
            && f[1] != f[2]
            && f[0] != f[2]
            && f.iter()
                .all(|&v| mesh.positions[v as usize].iter().all(|x| x.is_finite()))
            && mesh.face_area(i) > 0.0;
        if !ok {
            t.degenerate_faces += 1;
        }
        valid.push(ok && f.iter().all(|&v| (v as usize) < n));
    }
    // Directed edge counts per undirected edge: (a<b) -> (count a->b, count b->a).
    let mut edges: HashMap<(u32, u32), (u32, u32)> = HashMap::with_capacity(mesh.face_count() * 2);
    let mut used = vec![false; n];
    for (f, ok) in mesh.faces.iter().zip(&valid) {
        if !ok {
            continue;
        }
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            used[a as usize] = true;
            let e = edges.entry((a.min(b), a.max(b))).or_default();
            if a < b {
                e.0 += 1;
            } else {
                e.1 += 1;
            }
        }
    }
    t.edges = edges.len();
    for &(fw, bw) in edges.values() {
        match fw + bw {
            1 => t.boundary_edges += 1,
            2 => {
                if fw != 1 {
                    t.misoriented_edges += 1
                }
            }
            _ => t.nonmanifold_edges += 1,
        }
    }
    t.unreferenced_vertices = used.iter().filter(|u| !**u).count();

    // Vertex manifoldness: the link of v (edges opposite v in its faces) must be one path
    // or one cycle.
    let mut link: Vec<Vec<(u32, u32)>> = vec![Vec::new(); n];
    for (f, ok) in mesh.faces.iter().zip(&valid) {
        if !ok {
            continue;
        }
        for k in 0..3 {
            link[f[k] as usize].push((f[(k + 1) % 3], f[(k + 2) % 3]));
        }
    }
    for l in &link {
        if !l.is_empty() && !is_single_fan(l) {
            t.nonmanifold_vertices += 1;
        }
    }

    // Components and genus over the valid faces.
    let clean = TriMesh::new(
        mesh.positions.clone(),
        mesh.faces
            .iter()
            .zip(&valid)
            .filter(|(_, ok)| **ok)
            .map(|(f, _)| *f)
            .collect(),
    );
    let comps = connected_components(&clean);
    let mut vcount = vec![0i64; comps.count];
    let mut fcount = vec![0i64; comps.count];
    let mut ecount = vec![0i64; comps.count];
    let mut has_boundary = vec![false; comps.count];
    for (v, &c) in comps.labels.iter().enumerate() {
        if used[v] {
            vcount[c as usize] += 1;
        }
    }
    for f in &clean.faces {
        fcount[comps.labels[f[0] as usize] as usize] += 1;
    }
    for (&(a, _), &(fw, bw)) in &edges {
        let c = comps.labels[a as usize] as usize;
        ecount[c] += 1;
        if fw + bw == 1 {
            has_boundary[c] = true;
        }
    }
    let live: Vec<usize> = (0..comps.count).filter(|&c| fcount[c] > 0).collect();
    t.components = live.len();
    if live.iter().all(|&c| !has_boundary[c]) {
        let mut g = 0i64;
        for &c in &live {
            let chi = vcount[c] - ecount[c] + fcount[c];
            g += (2 - chi).max(0) / 2;
        }
        t.genus = g as usize;
    }
    t
}

/// True when the link edges form one connected path or cycle (every vertex of the link
/// has degree at most two, and the link is connected).
fn is_single_fan(link: &[(u32, u32)]) -> bool {
    let mut verts: Vec<u32> = link.iter().flat_map(|&(a, b)| [a, b]).collect();
    verts.sort_unstable();
    verts.dedup();
    let idx = |v: u32| verts.binary_search(&v).unwrap();
    let mut deg = vec![0u8; verts.len()];
    let mut parent: Vec<usize> = (0..verts.len()).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    for &(a, b) in link {
        let (i, j) = (idx(a), idx(b));
        deg[i] += 1;
        deg[j] += 1;
        if deg[i] > 2 || deg[j] > 2 {
            return false;
        }
        let (ri, rj) = (find(&mut parent, i), find(&mut parent, j));
        parent[ri] = rj;
    }
    let r0 = find(&mut parent, 0);
    (0..verts.len()).all(|i| find(&mut parent, i) == r0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tetra() -> TriMesh {
        TriMesh::new(
            vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]],
        )
    }

    #[test]
    fn tetrahedron_is_closed_genus_zero() {
        let t = check(&tetra());
        assert!(t.is_closed_manifold(), "{t:?}");
        assert_eq!((t.components, t.genus, t.edges), (1, 0, 6));
    }

    #[test]
    fn problems_are_counted() {
        let mut m = tetra();
        m.faces.pop();
        let t = check(&m);
        assert_eq!(t.boundary_edges, 3);
        assert!(!t.is_closed_manifold() && t.is_manifold());
        let mut m = tetra();
        m.faces[0] = [0, 1, 2];
        assert!(check(&m).misoriented_edges > 0);
        // Two tetrahedra sharing one vertex: a non-manifold vertex.
        let mut m = tetra();
        let mut o = tetra();
        heatseek_mesh::transform::translate(&mut o, [-1.0, -1.0, -1.0]);
        m.append(&o);
        let last = m.vertex_count() as u32 - 1;
        for f in &mut m.faces {
            for v in f.iter_mut() {
                if *v == last {
                    *v = 0;
                }
            }
        }
        let t = check(&m);
        assert_eq!(t.nonmanifold_vertices, 1);
        assert_eq!(t.unreferenced_vertices, 1);
        let m = TriMesh::new(vec![[0.0; 3]; 3], vec![[0, 1, 5]]);
        assert_eq!(check(&m).degenerate_faces, 1);
    }
}
