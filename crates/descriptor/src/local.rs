//! The local signature: ln(h(x, t)·A) at a few small times t measured in units of an area A.
//!
//! SI-HKS sees the whole of a part: its curve along τ runs to the times at which heat has
//! crossed the part, so the two halves of a shape cut in two get signatures unlike any of
//! the whole's (DESIGN.md, "parts"). At times just above what K eigenpairs resolve
//! (t ≈ 0.01·A for K = 100, Weyl: λ_K·A ≈ 4πK), h(x, t) depends on the surface within a
//! few percent of its size around x, so a half's signature at a point is the whole's at
//! that point — as long as time is measured in the same unit for both. Hence two units:
//! the whole shape's described area (for the whole bag of a shape in pieces, so its
//! pieces keep the time scale of the object they came from) and each part's own (for
//! part bags, which are matched to whole library shapes). Both scale with the shape, so
//! the signature is scale-invariant: scaling by β multiplies λ by β⁻², A by β², h by β⁻².
//!
//! It is sensitive to what changes the surface at small scale (noise, spikes, remeshing),
//! which SI-HKS shrugs off; the index only uses it for shapes that come in several parts.

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};
use serde::{Deserialize, Serialize};

use crate::signature::{Descriptors, ROW_BLOCK};
use crate::spectrum::ShapeSpectrum;

/// Times of the local signature, in units of the area. The default is off (no times):
/// an index turns it on with [`LocalParams::standard`].
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LocalParams {
    /// t / A per output column; empty turns the local signature off.
    pub times: Vec<f64>,
}

impl LocalParams {
    /// Six times log-spaced over 0.009..0.0135 of the area (ratio 1.085): just above what K = 100
    /// eigenpairs resolve (16 / (λ_K·A) ≈ 0.0135 at the median λ_K·A ≈ 1190 of the
    /// development collections; Weyl: 4πK ≈ 1257), up to 1.5× that. Chosen on the synthetic
    /// development collection (`explore`: split 0.23 → 0.69 at the same overall mAP for
    /// 0.0091..0.0135; a single time 0.01: 0.66; 0.008..0.016: 0.59; 0.012..0.05: 0.47).
    /// The times are written to 4 digits so they survive a decimal round trip (JSON).
    pub fn standard() -> Self {
        Self {
            times: vec![0.009, 0.00976, 0.01058, 0.01148, 0.01245, 0.0135],
        }
    }

    /// Whether the signature is computed.
    pub fn is_on(&self) -> bool {
        !self.times.is_empty()
    }
}

/// Which area the times of [`local`] are measured in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TimeUnit {
    /// The described area of the whole shape (all parts together).
    Whole,
    /// Each part's own area.
    Part,
}

/// ln(h(x, t·A)·A) per vertex at `params.times`, A as `unit` says. Vertices of parts too
/// small to describe, or where h is not positive and finite, are flagged invalid.
pub fn local(s: &ShapeSpectrum, params: &LocalParams, unit: TimeUnit) -> Descriptors {
    let dim = params.times.len();
    let mut out = crate::signature::empty_descriptors(s, dim);
    let whole: f64 = s
        .components
        .iter()
        .filter(|c| !c.too_small && c.k() > 0)
        .map(|c| c.area)
        .sum();
    for c in &s.components {
        if c.too_small || c.k() == 0 || dim == 0 {
            continue;
        }
        let a = match unit {
            TimeUnit::Whole => whole,
            TimeUnit::Part => c.area,
        };
        if !(a > 0.0 && a.is_finite()) {
            for &v in &c.vertices {
                out.valid[v as usize] = false;
            }
            continue;
        }
        let lam = c.clamped_values();
        let e = Mat::from_fn(c.k(), dim, |i, j| (-lam[i] * params.times[j] * a).exp());
        let phi = MatRef::from_column_major_slice(&c.vectors, c.vertices.len(), c.k());
        let nc = c.vertices.len();
        for r0 in (0..nc).step_by(ROW_BLOCK) {
            let r1 = (r0 + ROW_BLOCK).min(nc);
            let p = Mat::from_fn(r1 - r0, c.k(), |i, j| {
                let x = phi[(r0 + i, j)];
                x * x
            });
            let mut h = Mat::<f64>::zeros(r1 - r0, dim);
            matmul(&mut h, Accum::Replace, &p, &e, 1.0, Par::Seq);
            for i in 0..r1 - r0 {
                let v = c.vertices[r0 + i] as usize;
                let row = (0..dim).map(|j| h[(i, j)] * a);
                if row.clone().all(|x| x > 0.0 && x.is_finite()) {
                    for (j, x) in row.enumerate() {
                        out.values[v * dim + j] = x.ln() as f32;
                    }
                } else {
                    out.valid[v] = false;
                    out.values[v * dim..(v + 1) * dim].fill(0.0);
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spectrum::{spectrum, SpectrumParams};
    use heatseek_mesh::subdivide::icosphere;

    fn params() -> SpectrumParams {
        SpectrumParams {
            k: 30,
            ..Default::default()
        }
    }

    #[test]
    fn scale_invariant_and_units_agree_on_one_part() {
        let m = icosphere(3);
        let s = spectrum(&m, &params()).unwrap();
        let mut big = m.clone();
        big.positions
            .iter_mut()
            .for_each(|p| p.iter_mut().for_each(|x| *x *= 7.0));
        let sb = spectrum(&big, &params()).unwrap();
        let p = LocalParams::standard();
        let a = local(&s, &p, TimeUnit::Whole);
        let b = local(&sb, &p, TimeUnit::Whole);
        let c = local(&s, &p, TimeUnit::Part);
        assert_eq!(a.dim, 6);
        assert!(a.valid.iter().all(|&v| v));
        for (x, y) in a.values.iter().zip(&b.values) {
            assert!((x - y).abs() < 1e-4 * x.abs().max(1.0), "{x} vs {y}");
        }
        assert_eq!(a.values, c.values);
        // A sphere's h·A at small t is 1/(4π t/A)(1 + O(t)): ln ≈ ln(1 / (4π · 0.009)) ≈ 2.2.
        let first = a.values[0];
        assert!((first - (1.0 / (4.0 * std::f64::consts::PI * 0.009)).ln() as f32).abs() < 0.3);
    }

    #[test]
    fn whole_unit_keeps_the_time_scale_of_the_pieces() {
        // Two unequal spheres: in whole units both share one time scale (the smaller
        // sphere's h·A_whole is larger: more heat per unit of its smaller area); in part
        // units each is described on its own and the two rows agree.
        let mut m = icosphere(3);
        let n = m.positions.len() as u32;
        let b: Vec<[f64; 3]> = m
            .positions
            .iter()
            .map(|p| [0.5 * p[0] + 5.0, 0.5 * p[1], 0.5 * p[2]])
            .collect();
        let f: Vec<[u32; 3]> = m.faces.iter().map(|t| t.map(|i| i + n)).collect();
        m.positions.extend(b);
        m.faces.extend(f);
        let s = spectrum(&m, &params()).unwrap();
        assert_eq!(s.components.len(), 2);
        let p = LocalParams::standard();
        let w = local(&s, &p, TimeUnit::Whole);
        let q = local(&s, &p, TimeUnit::Part);
        let first = |d: &Descriptors, c: usize| d.row(s.components[c].vertices[0] as usize)[0];
        assert!((first(&q, 0) - first(&q, 1)).abs() < 1e-3);
        assert!(first(&w, 0) != first(&w, 1));
        assert!(!LocalParams::default().is_on());
    }
}

#[cfg(test)]
mod standard_times {
    #[test]
    fn are_log_spaced() {
        let t = super::LocalParams::standard().times;
        for w in t.windows(2) {
            assert!((w[1] / w[0] / 1.5f64.powf(0.2) - 1.0).abs() < 1e-3, "{w:?}");
        }
    }
}
