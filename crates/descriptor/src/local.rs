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
    /// No vertex weighs more in a local bag than this many times the shape's median vertex
    /// weight (0: weights as the mass matrix gives them). See [`local`].
    pub weight_cap: f64,
}

impl LocalParams {
    /// Six times log-spaced over 0.009..0.0135 of the area (ratio 1.085): just above what K = 100
    /// eigenpairs resolve (16 / (λ_K·A) ≈ 0.0135 at the median λ_K·A ≈ 1190 of the
    /// development collections; Weyl: 4πK ≈ 1257), up to 1.5× that. Chosen on the synthetic
    /// development collection (`explore`: split 0.23 → 0.69 at the same overall mAP for
    /// 0.0091..0.0135; a single time 0.01: 0.66; 0.008..0.016: 0.59; 0.012..0.05: 0.47).
    /// The times are written to 4 digits so they survive a decimal round trip (JSON).
    ///
    /// Weights capped at [`Self::STANDARD_WEIGHT_CAP`] × the median.
    pub fn standard() -> Self {
        Self {
            times: vec![0.009, 0.00976, 0.01058, 0.01148, 0.01245, 0.0135],
            weight_cap: Self::STANDARD_WEIGHT_CAP,
        }
    }

    /// The weight cap of [`Self::standard`], chosen on the development part (protocol 2,
    /// synth with 2 sources per class and the cat and horse poses; caps 1, 1.5, 2, 3, 4, 8
    /// and none: docs/passes.md, twentieth pass).
    pub const STANDARD_WEIGHT_CAP: f64 = 1.5;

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
///
/// With `params.weight_cap` > 0, each vertex's weight (its area) is at most that many times
/// the median weight of the valid vertices. A cut adds surface the source does not have:
/// a capped half's cap is a few large triangles whose area goes to its rim and its centre,
/// vertices on a crease or a flat disc that no whole shape has, and a tenth of a
/// quadruped's area can sit on a hundred such vertices. Their words then made every shape
/// in pieces nearer to every other one than to its own class's whole shapes (protocol 2:
/// split queries ranked other classes' split shapes first). SI-HKS bags keep the mass
/// matrix's weights: capped there, decimated shapes lost (README, first passes).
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
            // faer's product can leave the vector registers' upper halves dirty; the
            // baseline code after it (the logarithms here, the bags after the last block)
            // would pay a state transition per instruction (`simd::zero_upper`).
            heatseek_spectral::simd::zero_upper();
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
    cap_weights(&mut out, params.weight_cap);
    out
}

/// Caps every vertex weight at `cap` × the median weight of the valid vertices with
/// positive weight (nothing for `cap` ≤ 0 or no such vertex).
fn cap_weights(d: &mut Descriptors, cap: f64) {
    if cap.is_nan() || cap <= 0.0 {
        return;
    }
    let mut w: Vec<f64> = (0..d.vertex_area.len())
        .filter(|&v| d.valid[v])
        .map(|v| d.vertex_area[v])
        .filter(|x| *x > 0.0)
        .collect();
    if w.is_empty() {
        return;
    }
    let mid = w.len() / 2;
    let (_, median, _) = w.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    let most = cap * *median;
    d.vertex_area.iter_mut().for_each(|x| *x = x.min(most));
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

    #[test]
    fn no_vertex_weighs_more_than_the_cap() {
        // Weights 1, 1, 1, 1, 10 and an invalid vertex of weight 5: the median of the
        // valid ones is 1, so 10 (and the invalid 5, which no bag counts) become 1.5.
        let mut d = Descriptors {
            dim: 1,
            values: vec![0.0; 6],
            vertex_area: vec![1.0, 1.0, 10.0, 1.0, 1.0, 5.0],
            component: vec![0; 6],
            valid: vec![true, true, true, true, true, false],
        };
        let before = d.clone();
        cap_weights(&mut d, 0.0);
        assert_eq!(d, before, "no cap, no change");
        cap_weights(&mut d, 1.5);
        assert_eq!(d.vertex_area, [1.0, 1.0, 1.5, 1.0, 1.0, 1.5]);
        // Through `local`: only the weights differ from the uncapped signature.
        let m = icosphere(3);
        let s = spectrum(&m, &params()).unwrap();
        let mut p = LocalParams::standard();
        assert_eq!(p.weight_cap, 1.5);
        let capped = local(&s, &p, TimeUnit::Whole);
        p.weight_cap = 0.0;
        let plain = local(&s, &p, TimeUnit::Whole);
        assert_eq!(plain.vertex_area, s.vertex_area);
        let mut expected = plain;
        cap_weights(&mut expected, 1.5);
        assert_eq!(capped, expected);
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
