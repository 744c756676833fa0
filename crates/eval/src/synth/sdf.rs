//! Signed distance primitives and the smooth union that blends a skeleton into one solid.
//!
//! Convention: negative inside, positive outside, world units. The capsules are exact
//! distances; the tapered capsule and the smooth union are close to exact near the surface,
//! which is all the mesher needs (it reads signs and linear crossings).

use heatseek_mesh::{dot, norm, sub};

/// One solid piece of a skeleton.
#[derive(Clone, Debug, PartialEq)]
pub enum Prim {
    /// Segment `a`–`b` swept by a ball whose radius goes linearly from `ra` to `rb`
    /// (a ball when `a == b`).
    Capsule {
        /// Start point.
        a: [f64; 3],
        /// End point.
        b: [f64; 3],
        /// Radius at `a`.
        ra: f64,
        /// Radius at `b`.
        rb: f64,
    },
    /// Axis-aligned box with rounded edges: `half` extents of the inner box, plus `round`.
    RoundBox {
        /// Centre.
        center: [f64; 3],
        /// Half extents of the box before rounding.
        half: [f64; 3],
        /// Rounding radius added all round.
        round: f64,
    },
}

impl Prim {
    /// A capsule of constant radius.
    pub fn capsule(a: [f64; 3], b: [f64; 3], r: f64) -> Prim {
        Prim::Capsule { a, b, ra: r, rb: r }
    }

    /// A tapered capsule.
    pub fn cone(a: [f64; 3], b: [f64; 3], ra: f64, rb: f64) -> Prim {
        Prim::Capsule { a, b, ra, rb }
    }

    /// A ball.
    pub fn ball(c: [f64; 3], r: f64) -> Prim {
        Prim::Capsule {
            a: c,
            b: c,
            ra: r,
            rb: r,
        }
    }

    /// Signed distance at `p`.
    pub fn eval(&self, p: [f64; 3]) -> f64 {
        match *self {
            Prim::Capsule { a, b, ra, rb } => {
                let ab = sub(b, a);
                let ap = sub(p, a);
                let l2 = dot(ab, ab);
                let h = if l2 > 0.0 {
                    (dot(ap, ab) / l2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let q = [ap[0] - h * ab[0], ap[1] - h * ab[1], ap[2] - h * ab[2]];
                norm(q) - (ra + h * (rb - ra))
            }
            Prim::RoundBox {
                center,
                half,
                round,
            } => {
                let d = sub(p, center);
                let q = [0, 1, 2].map(|i| d[i].abs() - half[i]);
                let outside = norm(q.map(|x| x.max(0.0)));
                let inside = q[0].max(q[1]).max(q[2]).min(0.0);
                outside + inside - round
            }
        }
    }

    /// Axis-aligned bounds `(lo, hi)` of the solid.
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        match *self {
            Prim::Capsule { a, b, ra, rb } => {
                let r = ra.max(rb);
                (
                    [0, 1, 2].map(|i| a[i].min(b[i]) - r),
                    [0, 1, 2].map(|i| a[i].max(b[i]) + r),
                )
            }
            Prim::RoundBox {
                center,
                half,
                round,
            } => (
                [0, 1, 2].map(|i| center[i] - half[i] - round),
                [0, 1, 2].map(|i| center[i] + half[i] + round),
            ),
        }
    }
}

/// Polynomial smooth minimum (Quilez): equals `min(a, b)` when `|a - b| >= k`, and rounds
/// the crease between them within `k`. Never larger than `min(a, b)`.
pub fn smin(a: f64, b: f64, k: f64) -> f64 {
    if k <= 0.0 {
        return a.min(b);
    }
    let h = (k - (a - b).abs()).max(0.0) / k;
    a.min(b) - h * h * k * 0.25
}

/// A solid made of parts; each part is a smooth union of primitives, and parts are joined
/// by a hard union (they are meant to stay apart: one connected component each).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Solid {
    /// The parts: primitives blended with `blend`.
    pub parts: Vec<Vec<Prim>>,
    /// Smooth-union width (world units).
    pub blend: f64,
}

impl Solid {
    /// Signed distance at `p` (hard min over parts of the smooth union within each part).
    pub fn eval(&self, p: [f64; 3]) -> f64 {
        let mut best = f64::INFINITY;
        for part in &self.parts {
            let mut d = f64::INFINITY;
            for prim in part {
                let e = prim.eval(p);
                d = if d.is_infinite() {
                    e
                } else {
                    smin(d, e, self.blend)
                };
            }
            best = best.min(d);
        }
        best
    }

    /// Bounds of all primitives.
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for prim in self.parts.iter().flatten() {
            let (a, b) = prim.bounds();
            for i in 0..3 {
                lo[i] = lo[i].min(a[i]);
                hi[i] = hi[i].max(b[i]);
            }
        }
        (lo, hi)
    }

    /// Number of parts (the intended number of connected components).
    pub fn part_count(&self) -> usize {
        self.parts.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn primitives_are_distances() {
        let c = Prim::capsule([0.0; 3], [1.0, 0.0, 0.0], 0.5);
        assert!((c.eval([0.5, 2.0, 0.0]) - 1.5).abs() < 1e-12);
        assert!((c.eval([-1.0, 0.0, 0.0]) - 0.5).abs() < 1e-12);
        assert!((c.eval([0.5, 0.0, 0.0]) + 0.5).abs() < 1e-12);
        let b = Prim::RoundBox {
            center: [0.0; 3],
            half: [1.0, 1.0, 1.0],
            round: 0.1,
        };
        assert!((b.eval([2.0, 0.0, 0.0]) - 0.9).abs() < 1e-12);
        assert!((b.eval([0.0; 3]) + 1.1).abs() < 1e-12);
    }

    #[test]
    fn smooth_min_bounds() {
        assert_eq!(smin(1.0, 3.0, 0.5), 1.0);
        assert!(smin(1.0, 1.0, 0.5) < 1.0);
        assert!((smin(1.0, 1.0, 0.5) - (1.0 - 0.125)).abs() < 1e-12);
    }
}
