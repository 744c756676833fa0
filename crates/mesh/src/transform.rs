//! Rigid and similarity transforms, used to make scaled and posed variants.

use crate::TriMesh;

/// What [`normalise`] makes equal to one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Normalisation {
    /// Total surface area 1.
    UnitArea,
    /// Bounding-box diagonal 1.
    UnitDiagonal,
}

/// Multiplies every coordinate by `s` (about the origin).
pub fn scale(mesh: &mut TriMesh, s: f64) {
    for p in &mut mesh.positions {
        for x in p.iter_mut() {
            *x *= s;
        }
    }
}

/// Adds `t` to every position.
pub fn translate(mesh: &mut TriMesh, t: [f64; 3]) {
    for p in &mut mesh.positions {
        for i in 0..3 {
            p[i] += t[i];
        }
    }
}

/// Rotates by `angle` radians about the unit-normalised `axis` through the origin
/// (Rodrigues' formula).
pub fn rotate(mesh: &mut TriMesh, axis: [f64; 3], angle: f64) {
    let n = crate::norm(axis);
    if n == 0.0 {
        return;
    }
    let k = axis.map(|x| x / n);
    let (s, c) = angle.sin_cos();
    for p in &mut mesh.positions {
        let v = *p;
        let kxv = crate::cross(k, v);
        let kv = crate::dot(k, v);
        for i in 0..3 {
            p[i] = v[i] * c + kxv[i] * s + k[i] * kv * (1.0 - c);
        }
    }
}

/// Centres the bounding box on the origin and scales so that the chosen size is 1.
/// Returns the scale factor applied (1 for an empty or zero-size mesh, left unchanged).
pub fn normalise(mesh: &mut TriMesh, how: Normalisation) -> f64 {
    let Some((lo, hi)) = mesh.bounding_box() else {
        return 1.0;
    };
    let size = match how {
        Normalisation::UnitArea => mesh.total_area().sqrt(),
        Normalisation::UnitDiagonal => crate::norm(crate::sub(hi, lo)),
    };
    if !(size > 0.0 && size.is_finite()) {
        return 1.0;
    }
    translate(mesh, [0, 1, 2].map(|i| -(lo[i] + hi[i]) / 2.0));
    scale(mesh, 1.0 / size);
    1.0 / size
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tri() -> TriMesh {
        TriMesh::new(
            vec![[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 2.0, 0.0]],
            vec![[0, 1, 2]],
        )
    }

    #[test]
    fn normalise_unit_area() {
        let mut m = tri();
        normalise(&mut m, Normalisation::UnitArea);
        assert!((m.total_area() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn rotation_keeps_area_and_moves_points() {
        let mut m = tri();
        rotate(&mut m, [0.0, 0.0, 1.0], std::f64::consts::FRAC_PI_2);
        assert!((m.total_area() - 2.0).abs() < 1e-12);
        assert!((m.positions[1][1] - 2.0).abs() < 1e-12);
    }
}
