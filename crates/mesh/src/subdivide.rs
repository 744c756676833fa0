//! Midpoint (1→4) subdivision and icospheres: test and benchmark meshes of known spectrum.

use std::collections::HashMap;

use crate::TriMesh;

/// Midpoint subdivision: every triangle is split into four by its edge midpoints (shared
/// midpoints are created once per edge). Positions are not smoothed, so the surface is
/// unchanged; the vertex count grows to `V + E` (about 4× for closed meshes). Old vertices keep
/// their ids; new ones follow in order of first appearance.
pub fn subdivide_midpoint(mesh: &TriMesh) -> TriMesh {
    let mut positions = mesh.positions.clone();
    let mut faces = Vec::with_capacity(mesh.faces.len() * 4);
    let mut mid: HashMap<(u32, u32), u32> = HashMap::with_capacity(mesh.faces.len() * 2);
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
    for &[a, b, c] in &mesh.faces {
        let ab = midpoint(a, b, &mut positions);
        let bc = midpoint(b, c, &mut positions);
        let ca = midpoint(c, a, &mut positions);
        faces.push([a, ab, ca]);
        faces.push([ab, b, bc]);
        faces.push([ca, bc, c]);
        faces.push([ab, bc, ca]);
    }
    TriMesh { positions, faces }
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
}
