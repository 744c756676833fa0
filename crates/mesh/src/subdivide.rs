//! Midpoint (1→4) subdivision and icospheres: test and benchmark meshes of known spectrum.

use std::collections::HashMap;

use crate::TriMesh;

/// Midpoint subdivision: every triangle is split into four by its edge midpoints (shared
/// midpoints are created once per edge). Positions are not smoothed, so the surface is
/// unchanged; the vertex count grows to `V + E` (about 4× for closed meshes). Old vertices keep
/// their ids; new ones follow in order of first appearance.
pub fn subdivide_midpoint(mesh: &TriMesh) -> TriMesh {
    // One component (every vertex labelled 0), one level.
    subdivide_components(mesh, &vec![0; mesh.vertex_count()], &[1])
}

/// Midpoint subdivision per connected component: every face of component `c` is split
/// 1→4 `levels[c]` times (`labels` gives each vertex's component, as
/// [`crate::connected_components`] numbers them; a face belongs to its first corner's).
/// Faces of components with level 0 are kept as they are. Components share no edge, so
/// no T-junction appears. Positions are not smoothed: the surface is unchanged. Old
/// vertices keep their ids and new ones are appended, so per-vertex data of the input is
/// the first `vertex_count()` rows of the output's.
pub fn subdivide_components(mesh: &TriMesh, labels: &[u32], levels: &[u8]) -> TriMesh {
    let level_of = |f: &[u32; 3]| -> u8 {
        labels
            .get(f[0] as usize)
            .and_then(|&c| levels.get(c as usize))
            .copied()
            .unwrap_or(0)
    };
    let mut positions = mesh.positions.clone();
    // (face, remaining levels)
    let mut faces: Vec<([u32; 3], u8)> = mesh.faces.iter().map(|f| (*f, level_of(f))).collect();
    let max = faces.iter().map(|f| f.1).max().unwrap_or(0);
    for _ in 0..max {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
        let mut midpoint = |a: u32, b: u32, positions: &mut Vec<[f64; 3]>| -> u32 {
            let key = (a.min(b), a.max(b));
            *mid.entry(key).or_insert_with(|| {
                let (p, q) = (positions[a as usize], positions[b as usize]);
                positions.push([
                    0.5 * (p[0] + q[0]),
                    0.5 * (p[1] + q[1]),
                    0.5 * (p[2] + q[2]),
                ]);
                (positions.len() - 1) as u32
            })
        };
        let mut next = Vec::with_capacity(faces.len() * 2);
        for &([a, b, c], l) in &faces {
            if l == 0 {
                next.push(([a, b, c], 0));
                continue;
            }
            let ab = midpoint(a, b, &mut positions);
            let bc = midpoint(b, c, &mut positions);
            let ca = midpoint(c, a, &mut positions);
            for f in [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]] {
                next.push((f, l - 1));
            }
        }
        faces = next;
    }
    TriMesh {
        positions,
        faces: faces.into_iter().map(|f| f.0).collect(),
    }
}

/// The unit icosphere: an icosahedron subdivided `level` times (midpoint), every vertex
/// projected onto the unit sphere. Vertex count `10·4^level + 2` (level 4: 2562).
/// Counter-clockwise seen from outside.
pub fn icosphere(level: u32) -> TriMesh {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let raw = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ];
    let faces = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    let mut m = TriMesh::new(raw.iter().map(|&p| unit(p)).collect(), faces);
    for _ in 0..level {
        m = subdivide_midpoint(&m);
        for p in &mut m.positions {
            *p = unit(*p);
        }
    }
    m
}

fn unit(p: [f64; 3]) -> [f64; 3] {
    let n = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    [p[0] / n, p[1] / n, p[2] / n]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_and_area() {
        let s = icosphere(4);
        assert_eq!(s.vertex_count(), 2562);
        assert_eq!(s.face_count(), 20 * 256);
        let area = s.total_area();
        assert!((area - 4.0 * std::f64::consts::PI).abs() < 0.02, "{area}");
        let sub = subdivide_midpoint(&s);
        assert_eq!(sub.vertex_count(), 2562 + 3 * 5120 / 2);
        assert!((sub.total_area() - area).abs() < 1e-9);
    }

    #[test]
    fn per_component_levels() {
        let mut m = icosphere(0); // component 0
        let mut two = icosphere(0);
        crate::transform::translate(&mut two, [5.0, 0.0, 0.0]);
        m.append(&two); // component 1
        let labels = crate::connected_components(&m).labels;
        let r = subdivide_components(&m, &labels, &[2, 0]);
        assert_eq!(r.positions[..24], m.positions[..]);
        assert_eq!(r.face_count(), 20 * 16 + 20);
        assert_eq!(r.vertex_count(), 162 + 12);
        assert!((r.total_area() - m.total_area()).abs() < 1e-12);
        let once = subdivide_components(&m, &labels, &[1, 1]);
        let whole = subdivide_midpoint(&m);
        assert_eq!(once.face_count(), whole.face_count());
        assert_eq!(once.vertex_count(), whole.vertex_count());
    }
}
