//! Connected components: which vertices heat can flow between.

use crate::TriMesh;

/// Vertex labels by connected component (through shared faces).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Components {
    /// `labels[v]` is the component of vertex `v`, numbered `0..count` in order of each
    /// component's smallest vertex id. A vertex in no face is a component of its own.
    pub labels: Vec<u32>,
    /// Number of components.
    pub count: usize,
}

impl Components {
    /// The vertex ids of each component, ascending.
    pub fn members(&self) -> Vec<Vec<u32>> {
        let mut out = vec![Vec::new(); self.count];
        for (v, &c) in self.labels.iter().enumerate() {
            out[c as usize].push(v as u32);
        }
        out
    }
}

/// Connected components of the vertex graph of `mesh` (union-find over face edges).
pub fn connected_components(mesh: &TriMesh) -> Components {
    let n = mesh.positions.len();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    fn find(parent: &mut [u32], mut x: u32) -> u32 {
        while parent[x as usize] != x {
            let p = parent[x as usize];
            parent[x as usize] = parent[p as usize];
            x = p;
        }
        x
    }
    for f in &mesh.faces {
        for (a, b) in [(f[0], f[1]), (f[1], f[2])] {
            if a as usize >= n || b as usize >= n {
                continue;
            }
            let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
            if ra != rb {
                let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
                parent[hi as usize] = lo;
            }
        }
    }
    let mut labels = vec![u32::MAX; n];
    let mut root_label = vec![u32::MAX; n];
    let mut count = 0u32;
    for (v, label) in labels.iter_mut().enumerate() {
        let r = find(&mut parent, v as u32) as usize;
        if root_label[r] == u32::MAX {
            root_label[r] = count;
            count += 1;
        }
        *label = root_label[r];
    }
    Components {
        labels,
        count: count as usize,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_triangles_and_a_loose_vertex() {
        let m = TriMesh::new(vec![[0.0; 3]; 7], vec![[0, 1, 2], [4, 5, 6]]);
        let c = connected_components(&m);
        assert_eq!(c.count, 3);
        assert_eq!(c.labels, vec![0, 0, 0, 1, 2, 2, 2]);
        assert_eq!(c.members()[2], vec![4, 5, 6]);
    }
}
