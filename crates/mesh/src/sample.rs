//! Area-uniform point sampling of a mesh's surface: the point clouds a scanner would give.
//!
//! [`sample_surface`] draws `n` points: a face with probability proportional to its area
//! (binary search in the cumulative areas), then a uniform point in it
//! (`(1 − √u) a + √u (1 − v) b + √u v c`). The generator is SplitMix64 seeded by `seed`,
//! so the same mesh, `n` and seed give the same points on every machine.

use crate::cloud::PointCloud;
use crate::TriMesh;

/// SplitMix64 (Steele, Lea & Flood 2014): tiny, fast, and fully determined by its seed.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1) with 53 random bits.
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// The most points one call draws: 100 million (2.4 GB of positions). `-n 100000000000000`
/// once asked for 2.4 PB and aborted on the allocation.
pub const MAX_POINTS: usize = 100_000_000;

/// Why a mesh cannot be sampled.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SampleError {
    /// More points than [`MAX_POINTS`] asked for.
    #[error("{asked} points asked for, at most {MAX_POINTS} are drawn at once")]
    TooMany {
        /// Points asked for.
        asked: usize,
    },
    /// No face has a positive, finite area.
    #[error("the mesh has no area to sample ({faces} faces)")]
    NoArea {
        /// Face count.
        faces: usize,
    },
}

/// `n` points drawn uniformly by area from `mesh`'s surface with generator seed `seed`
/// (see the module docs). Faces with a non-finite area are never drawn. At most
/// [`MAX_POINTS`].
pub fn sample_surface(mesh: &TriMesh, n: usize, seed: u64) -> Result<PointCloud, SampleError> {
    if n > MAX_POINTS {
        return Err(SampleError::TooMany { asked: n });
    }
    let mut cum = Vec::with_capacity(mesh.face_count());
    let mut total = 0.0f64;
    for f in 0..mesh.face_count() {
        let a = mesh.face_area(f);
        if a.is_finite() && a > 0.0 {
            total += a;
        }
        cum.push(total);
    }
    if !(total > 0.0 && total.is_finite()) {
        return Err(SampleError::NoArea {
            faces: mesh.face_count(),
        });
    }
    let mut rng = SplitMix64(seed);
    let mut positions = Vec::with_capacity(n);
    for _ in 0..n {
        let target = rng.unit() * total;
        // First face whose cumulative area exceeds the target (never a zero-area face).
        let f = cum.partition_point(|&c| c <= target).min(cum.len() - 1);
        let [a, b, c] = mesh.corners(f);
        let (r1, r2) = (rng.unit().sqrt(), rng.unit());
        let (wa, wb, wc) = (1.0 - r1, r1 * (1.0 - r2), r1 * r2);
        positions.push([0, 1, 2].map(|k| wa * a[k] + wb * b[k] + wc * c[k]));
    }
    Ok(PointCloud { positions })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deterministic_on_the_surface_and_uniform_by_area() {
        // Two triangles in the z = 0 plane: x in [0, 1] (area 0.5) and x in [1, 4] (area 1.5).
        let m = TriMesh::new(
            vec![
                [0., 0., 0.],
                [1., 0., 0.],
                [0., 1., 0.],
                [1., 0., 0.],
                [4., 0., 0.],
                [1., 1., 0.],
            ],
            vec![[0, 1, 2], [3, 4, 5]],
        );
        let a = sample_surface(&m, 4000, 7).unwrap();
        assert_eq!(a, sample_surface(&m, 4000, 7).unwrap());
        assert_ne!(a, sample_surface(&m, 4000, 8).unwrap());
        let in_second = a.positions.iter().filter(|p| p[0] > 1.0).count() as f64 / 4000.0;
        assert!((in_second - 0.75).abs() < 0.03, "{in_second}");
        for p in &a.positions {
            assert_eq!(p[2], 0.0);
            let inside = if p[0] <= 1.0 {
                p[0] + p[1] <= 1.0 + 1e-12
            } else {
                p[1] <= 1.0 - (p[0] - 1.0) / 3.0 + 1e-12
            };
            assert!(inside && p[1] >= 0.0, "{p:?} is off the surface");
        }
        let flat = TriMesh::new(vec![[0.; 3], [1., 0., 0.], [2., 0., 0.]], vec![[0, 1, 2]]);
        assert_eq!(
            sample_surface(&flat, 3, 1).unwrap_err().to_string(),
            "the mesh has no area to sample (1 faces)"
        );
    }
}
