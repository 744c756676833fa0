//! The descriptor recipes (`Method`, `Desc`) that `explore` measures against the
//! product, and the signatures they make.

use heatseek_descriptor::{
    band, band_union, hks, sihks, Descriptors, HksParams, ShapeSpectrum, TauWindow,
};
use heatseek_index::{IndexParams, Vocabulary};

use crate::distances::*;

/// Times of the spatially-sensitive bags, in units of each component's area.
pub(crate) const SS_TIMES: [f64; 3] = [0.005, 0.02, 0.08];

/// Soft assignment of one descriptor row to the words (sums to 1), as `bag_rows_masked`.
pub(crate) fn soft(voc: &Vocabulary, x: &[f32]) -> Vec<f64> {
    voc.soft_assignment(x)
        .expect("a finite row of the vocabulary's dimension")
}

/// SS-BoF of the whole shape: Σ over components of G diag(e^(−λ t)) Gᵀ with
/// G = Fᵀ A Φ (words × eigenpairs), t = c · area of the component, for each c of SS_TIMES.
pub(crate) fn ssbof(voc: &Vocabulary, d: &Descriptors, s: &ShapeSpectrum) -> Vec<Vec<f32>> {
    let w = voc.len();
    let mut acc = vec![vec![0.0f64; w * w]; SS_TIMES.len()];
    for (ci, c) in s.components.iter().enumerate() {
        if c.too_small || c.k() == 0 {
            continue;
        }
        let n = c.vertices.len();
        let k = c.k();
        let mut g = vec![0.0f64; w * k];
        for (i, &v) in c.vertices.iter().enumerate() {
            let v = v as usize;
            if !d.valid[v] || d.component[v] != ci as u32 {
                continue;
            }
            let f = soft(voc, d.row(v));
            let a = d.vertex_area[v];
            for (wi, fw) in f.iter().enumerate() {
                let fa = fw * a;
                if fa < 1e-12 {
                    continue;
                }
                let row = &mut g[wi * k..(wi + 1) * k];
                for (kk, r) in row.iter_mut().enumerate() {
                    *r += fa * c.vectors[kk * n + i];
                }
            }
        }
        let lam = c.clamped_values();
        for (ti, &tc) in SS_TIMES.iter().enumerate() {
            let t = tc * c.area;
            let e: Vec<f64> = lam.iter().map(|l| (-l * t).exp()).collect();
            for a in 0..w {
                for b in a..w {
                    let mut x = 0.0;
                    for kk in 0..k {
                        x += g[a * k + kk] * e[kk] * g[b * k + kk];
                    }
                    acc[ti][a * w + b] += x;
                }
            }
        }
    }
    acc.into_iter()
        .map(|m| {
            let mut out = Vec::with_capacity(w * (w + 1) / 2);
            for a in 0..w {
                for b in a..w {
                    out.push(m[a * w + b].max(0.0));
                }
            }
            let tot: f64 = out.iter().sum();
            out.iter()
                .map(|x| if tot > 0.0 { (x / tot) as f32 } else { 0.0 })
                .collect()
        })
        .collect()
}

/// A descriptor recipe.
#[derive(Clone)]
pub(crate) enum Desc {
    /// The product: SI-HKS on the library window.
    Product,
    /// The product's SI-HKS on the window min..max (area-normalised τ) instead of the
    /// library's: which times carry the class and which the damage.
    Window { min: f64, max: f64, bins: usize },
    /// The product's descriptors with a vocabulary of its own: `size` words, soft
    /// assignment width `sigma` × the trained one.
    ProductVocab { size: usize, sigma: f32 },
    /// The product's descriptors with each vertex's bag weight capped at this multiple of
    /// the median vertex area of its component (a spike's long triangles must not
    /// dominate a bag).
    Capped(f64),
    /// The product's SI-HKS with DFT bins first..first+bins; `unit`: each vertex's row
    /// scaled to unit length (its shape across frequencies, not its amplitude).
    /// `std`: each frequency scaled by 1 / its area-weighted standard deviation over
    /// the collection (so the higher bins, small in amplitude, count as much as the first).
    Bins {
        first: usize,
        bins: usize,
        unit: bool,
        std: bool,
    },
    /// The product's descriptors with each vertex's bag weight times
    /// 1 − exp(−(d / (r·√A))²), d its distance along edges to the nearest boundary
    /// vertex, A its component's area: an open boundary's Neumann ring must not count.
    Boundary(f64),
    /// SI-HKS with time in units of each part's 1/λ₁ (a unit that noise barely moves),
    /// window = normalised collection band ± margin.
    Lambda1Sihks { margin: f64 },
    /// SI-HKS in absolute time (the paper's, and heatseek's before issue 12) on the
    /// window ingest chooses for it; `abs_sihks` holds those parameters.
    Absolute,
    /// SI-HKS on the area-normalised spectrum, window = normalised collection band ± margin.
    NormSihks {
        per_part: bool,
        margin: f64,
        bins: usize,
        first: usize,
    },
    /// ln of area-normalised HKS at `times` log-spaced over the normalised collection band.
    NormHks {
        per_part: bool,
        times: usize,
        lo_frac: f64,
        hi_frac: f64,
    },
    /// ln(h·A) at `times` log-spaced times lo..hi in units of the area (the whole
    /// shape's for the whole bag, each part's own for part bags).
    Fixed { lo: f64, hi: f64, times: usize },
    /// ln(h·A) of the area-normalised spectrum at `times` normalised times log-spaced from
    /// c_lo / (λ_K A) (truncation converged) to c_hi / (λ_1 A) (collection medians). The
    /// whole bag from the whole-area normalisation, part bags from each part's own.
    Conv {
        times: usize,
        c_lo: f64,
        c_hi: f64,
        sihks: bool,
    },
}

pub(crate) struct Method {
    pub(crate) name: String,
    pub(crate) desc: Desc,
    /// Filled from the collection.
    pub(crate) window: Option<TauWindow>,
    pub(crate) hks: Option<HksParams>,
    pub(crate) vocab: Option<Vocabulary>,
    pub(crate) abs_sihks: Option<heatseek_descriptor::SiHksParams>,
    /// Per-dimension descriptor scale (`Bins { std: true }`), from the collection.
    pub(crate) scale: Option<Vec<f32>>,
}

pub(crate) fn normalised(s: &ShapeSpectrum, per_part: bool) -> ShapeSpectrum {
    let total: f64 = s
        .components
        .iter()
        .filter(|c| !c.too_small)
        .map(|c| c.area)
        .sum();
    let mut out = s.clone();
    for c in &mut out.components {
        let a = if per_part { c.area } else { total };
        if a > 0.0 {
            c.values.iter_mut().for_each(|l| *l *= a);
            let r = a.sqrt();
            c.vectors.iter_mut().for_each(|v| *v *= r);
        }
    }
    out
}

/// Eigenvalues in units of each part's first non-zero eigenvalue.
pub(crate) fn by_lambda1(s: &ShapeSpectrum) -> ShapeSpectrum {
    let mut out = s.clone();
    for c in &mut out.components {
        if let Some(l1) = c.first_nonzero() {
            c.values.iter_mut().for_each(|l| *l /= l1);
        }
    }
    out
}

pub(crate) fn cap_areas(mut d: Descriptors, f: f64) -> Descriptors {
    let ncomp = d
        .component
        .iter()
        .cloned()
        .max()
        .map_or(0, |m| m as usize + 1);
    for c in 0..ncomp {
        let mut a: Vec<f64> = (0..d.vertex_area.len())
            .filter(|&v| d.valid[v] && d.component[v] == c as u32)
            .map(|v| d.vertex_area[v])
            .collect();
        if a.is_empty() {
            continue;
        }
        a.sort_by(|x, y| x.total_cmp(y));
        let cap = f * a[a.len() / 2];
        for v in 0..d.vertex_area.len() {
            if d.component[v] == c as u32 {
                d.vertex_area[v] = d.vertex_area[v].min(cap);
            }
        }
    }
    d
}

pub(crate) fn log_rows(mut d: Descriptors) -> Descriptors {
    let dim = d.dim;
    for v in 0..d.vertex_area.len() {
        let row = &mut d.values[v * dim..(v + 1) * dim];
        if d.valid[v] && row.iter().all(|&x| x > 0.0) {
            row.iter_mut().for_each(|x| *x = x.ln());
        } else {
            row.iter_mut().for_each(|x| *x = 0.0);
            d.vertex_area[v] = 0.0;
        }
    }
    d
}

impl Method {
    pub(crate) fn describe(&self, s: &ShapeSpectrum, lib: &IndexParams) -> Descriptors {
        match &self.desc {
            Desc::Product | Desc::ProductVocab { .. } => sihks(s, &lib.descriptor.sihks),
            Desc::Window { min, max, bins } => {
                let mut p = lib.descriptor.sihks.clone();
                p.window.min = *min;
                p.window.max = *max;
                p.bins = *bins;
                sihks(s, &p)
            }
            Desc::Capped(f) => cap_areas(sihks(s, &lib.descriptor.sihks), *f),
            Desc::Bins {
                first,
                bins,
                unit,
                std,
            } => {
                let mut p = lib.descriptor.sihks.clone();
                p.first_bin = *first;
                p.bins = *bins;
                let mut d = sihks(s, &p);
                if *std {
                    let sc = self.scale.as_ref().expect("scale from prepare");
                    for r in d.values.chunks_exact_mut(d.dim) {
                        r.iter_mut().zip(sc).for_each(|(x, c)| *x *= c);
                    }
                }
                if *unit {
                    for r in d.values.chunks_exact_mut(d.dim) {
                        let n = r.iter().map(|x| x * x).sum::<f32>().sqrt();
                        if n > 0.0 {
                            r.iter_mut().for_each(|x| *x /= n);
                        }
                    }
                }
                d
            }
            // Weighted in the entries loop, where the mesh is at hand.
            Desc::Boundary(_) => sihks(s, &lib.descriptor.sihks),
            Desc::Absolute => sihks(s, self.abs_sihks.as_ref().expect("absolute params")),
            Desc::Lambda1Sihks { .. } => {
                let p = heatseek_descriptor::SiHksParams {
                    window: self.window.expect("window"),
                    ..Default::default()
                };
                sihks(&by_lambda1(s), &p)
            }
            Desc::NormSihks {
                per_part,
                bins,
                first,
                ..
            } => {
                let mut p = lib.descriptor.sihks.clone();
                p.window = self.window.expect("window");
                p.bins = *bins;
                p.first_bin = *first;
                // normalised() already put time in area units.
                p.area_normalised = false;
                sihks(&normalised(s, *per_part), &p)
            }
            Desc::NormHks { per_part, .. } => log_rows(hks(
                &normalised(s, *per_part),
                self.hks.as_ref().expect("hks"),
            )),
            Desc::Conv { .. } | Desc::Fixed { .. } => self.describe_conv(s, false),
        }
    }

    pub(crate) fn describe_conv(&self, s: &ShapeSpectrum, per_part: bool) -> Descriptors {
        let n = normalised(s, per_part);
        if let Some(w) = self.window {
            let p = heatseek_descriptor::SiHksParams {
                window: w,
                ..Default::default()
            };
            return sihks(&n, &p);
        }
        log_rows(hks(&n, self.hks.as_ref().expect("hks")))
    }

    /// Descriptors for the part bags.
    pub(crate) fn describe_parts(
        &self,
        s: &ShapeSpectrum,
        lib: &IndexParams,
    ) -> Option<Descriptors> {
        match &self.desc {
            Desc::Conv { .. } | Desc::Fixed { .. }
                if s.components.iter().filter(|c| !c.too_small).count() > 1 =>
            {
                Some(self.describe_conv(s, true))
            }
            // Whole bag in units of the whole shape's area, part bags in each part's own.
            Desc::NormSihks {
                per_part: false,
                bins,
                first,
                ..
            } if s.components.iter().filter(|c| !c.too_small).count() > 1 => {
                let mut p = lib.descriptor.sihks.clone();
                p.window = self.window.expect("window");
                p.bins = *bins;
                p.first_bin = *first;
                // normalised() already put time in area units.
                p.area_normalised = false;
                Some(sihks(&normalised(s, true), &p))
            }
            _ => {
                let _ = lib;
                None
            }
        }
    }

    /// Window / times from the collection's normalised bands.
    pub(crate) fn prepare(&mut self, coll: &[ShapeSpectrum], lib: &IndexParams) {
        if let Desc::Bins {
            first, bins, std, ..
        } = &self.desc
        {
            if *std {
                let mut p = lib.descriptor.sihks.clone();
                p.first_bin = *first;
                p.bins = *bins;
                // The factors train_standardised would keep, over every described vertex.
                let (mut rows, mut w) = (Vec::new(), Vec::new());
                for s in coll {
                    let d = sihks(s, &p);
                    for v in (0..d.len()).filter(|&v| d.valid[v]) {
                        rows.extend_from_slice(d.row(v));
                        w.push(d.vertex_area[v]);
                    }
                }
                self.scale = Some(heatseek_index::vocab::standardising_scale(&rows, *bins, &w));
            }
            return;
        }
        if let Desc::Fixed { lo, hi, times } = &self.desc {
            let w = TauWindow {
                min: lo.log2(),
                max: hi.log2(),
                step: 0.125,
            };
            self.hks = Some(HksParams::log_spaced(&w, 2.0, *times));
            return;
        }
        if let Desc::Conv {
            times,
            c_lo,
            c_hi,
            sihks,
        } = &self.desc
        {
            let mut top = Vec::new();
            let mut first = Vec::new();
            for s in coll {
                for c in &s.components {
                    if c.too_small || c.k() < 2 {
                        continue;
                    }
                    let lam = c.clamped_values();
                    top.push(lam[lam.len() - 1] * c.area);
                    first.push(c.first_nonzero().unwrap_or(f64::NAN) * c.area);
                }
            }
            let med = |v: &mut Vec<f64>| {
                v.sort_by(|a, b| a.total_cmp(b));
                v[v.len() / 2]
            };
            let (tk, t1) = (med(&mut top), med(&mut first));
            let w = TauWindow {
                min: (c_lo / tk).log2(),
                max: (c_hi / t1).log2(),
                step: 0.125,
            };
            if *sihks {
                self.window = Some(TauWindow {
                    min: (w.min * 8.0).floor() / 8.0,
                    max: (w.max * 8.0).ceil() / 8.0,
                    step: 0.125,
                });
            } else {
                self.hks = Some(HksParams::log_spaced(&w, 2.0, *times));
            }
            eprintln!(
                "{}: times {:?} (median λ_K·A {tk}, λ₁·A {t1})",
                self.name,
                self.hks.as_ref().map(|h| h.times.clone())
            );
            return;
        }
        let per = match &self.desc {
            Desc::Lambda1Sihks { margin } => {
                let bands: Vec<(f64, f64)> = coll.iter().map(|s| band(&by_lambda1(s))).collect();
                let (lo, hi) = band_union(&bands).expect("finite bands");
                self.window = Some(TauWindow {
                    min: ((lo - margin) * 8.0).floor() / 8.0,
                    max: ((hi + margin) * 8.0).ceil() / 8.0,
                    step: 0.125,
                });
                return;
            }
            Desc::Product
            | Desc::Window { .. }
            | Desc::ProductVocab { .. }
            | Desc::Capped(_)
            | Desc::Boundary(_)
            | Desc::Bins { .. }
            | Desc::Absolute
            | Desc::Conv { .. }
            | Desc::Fixed { .. } => return,
            Desc::NormSihks { per_part, .. } | Desc::NormHks { per_part, .. } => *per_part,
        };
        let bands: Vec<(f64, f64)> = coll.iter().map(|s| band(&normalised(s, per))).collect();
        let (lo, hi) = band_union(&bands).expect("finite bands");
        match &self.desc {
            Desc::NormSihks { margin, .. } => {
                self.window = Some(TauWindow {
                    min: ((lo - margin) * 8.0).floor() / 8.0,
                    max: ((hi + margin) * 8.0).ceil() / 8.0,
                    step: 0.125,
                })
            }
            Desc::NormHks {
                times,
                lo_frac,
                hi_frac,
                ..
            } => {
                let w = TauWindow {
                    min: lo + lo_frac * (hi - lo),
                    max: lo + hi_frac * (hi - lo),
                    step: 0.125,
                };
                self.hks = Some(HksParams::log_spaced(&w, 2.0, *times));
            }
            Desc::Product
            | Desc::Window { .. }
            | Desc::ProductVocab { .. }
            | Desc::Capped(_)
            | Desc::Boundary(_)
            | Desc::Bins { .. }
            | Desc::Absolute
            | Desc::Lambda1Sihks { .. }
            | Desc::Conv { .. }
            | Desc::Fixed { .. } => {}
        }
    }

    pub(crate) fn sig(
        &self,
        d: &Descriptors,
        dp: Option<&Descriptors>,
        s: &ShapeSpectrum,
    ) -> Option<Sig> {
        let voc = self.vocab.as_ref().expect("vocab");
        let valid = Some(d.valid.as_slice());
        let bag = voc.bag_rows_masked(&d.values, &d.vertex_area, valid).ok()?;
        let pts = {
            let total: f64 = (0..d.len())
                .filter(|&v| d.valid[v])
                .map(|v| d.vertex_area[v])
                .sum();
            let mut out = Vec::with_capacity(NN_DENSE * d.dim);
            let (mut acc, mut next) = (0.0f64, 0usize);
            for v in (0..d.len()).filter(|&v| d.valid[v]) {
                acc += d.vertex_area[v];
                while next < NN_DENSE && acc >= (next as f64 + 0.5) / NN_DENSE as f64 * total {
                    let r = d.row(v);
                    if voc.scale.is_empty() {
                        out.extend_from_slice(r);
                    } else {
                        out.extend(r.iter().zip(&voc.scale).map(|(x, c)| x * c));
                    }
                    next += 1;
                }
            }
            out
        };
        let dim = d.dim;
        let d = dp.unwrap_or(d);
        let total: f64 = d
            .vertex_area
            .iter()
            .zip(&d.valid)
            .filter(|x| *x.1)
            .map(|x| *x.0)
            .sum();
        let mut parts = Vec::new();
        for (ci, c) in s.components.iter().enumerate() {
            if c.too_small {
                continue;
            }
            let mask: Vec<bool> = d
                .valid
                .iter()
                .zip(&d.component)
                .map(|(&ok, &k)| ok && k == ci as u32)
                .collect();
            let a: f64 = d
                .vertex_area
                .iter()
                .zip(&mask)
                .filter(|x| *x.1)
                .map(|x| *x.0)
                .sum();
            if let Ok(b) = voc.bag_rows_masked(&d.values, &d.vertex_area, Some(&mask)) {
                parts.push(((a / total) as f32, b));
            }
        }
        let big = s
            .components
            .iter()
            .filter(|c| !c.too_small)
            .max_by(|a, b| a.area.total_cmp(&b.area))?;
        let lam = big.clamped_values();
        let dna: Vec<f32> = lam
            .iter()
            .filter(|&&l| l > 0.0)
            .take(30)
            .map(|&l| ((l * big.area) as f32).ln())
            .collect();
        let ss = if matches!(self.desc, Desc::Product) {
            ssbof(voc, d, s)
        } else {
            Vec::new()
        };
        Some(Sig {
            bag,
            parts,
            dna,
            ss,
            pts,
            dim,
        })
    }
}

/// Distance along edges from every vertex to the nearest boundary vertex (on an edge of
/// one face); infinite without a boundary in its component.
pub(crate) fn boundary_distance(m: &heatseek_mesh::TriMesh) -> Vec<f64> {
    use std::collections::{BinaryHeap, HashMap};
    let n = m.positions.len();
    let mut uses: HashMap<(u32, u32), u32> = HashMap::new();
    let mut adj: Vec<Vec<(u32, f64)>> = vec![Vec::new(); n];
    for f in &m.faces {
        for e in 0..3 {
            let (a, b) = (f[e], f[(e + 1) % 3]);
            *uses.entry((a.min(b), a.max(b))).or_default() += 1;
            let (pa, pb) = (m.positions[a as usize], m.positions[b as usize]);
            let l = ((pa[0] - pb[0]).powi(2) + (pa[1] - pb[1]).powi(2) + (pa[2] - pb[2]).powi(2))
                .sqrt();
            adj[a as usize].push((b, l));
            adj[b as usize].push((a, l));
        }
    }
    let mut dist = vec![f64::INFINITY; n];
    // Max-heap on the negated distance's bits (distances are ≥ 0).
    let mut heap = BinaryHeap::new();
    for (&(a, b), &c) in &uses {
        if c == 1 {
            for v in [a, b] {
                dist[v as usize] = 0.0;
                heap.push((std::cmp::Reverse(0u64), v));
            }
        }
    }
    while let Some((std::cmp::Reverse(db), v)) = heap.pop() {
        let d = f64::from_bits(db);
        if d > dist[v as usize] {
            continue;
        }
        for &(w, l) in &adj[v as usize] {
            let nd = d + l;
            if nd < dist[w as usize] {
                dist[w as usize] = nd;
                heap.push((std::cmp::Reverse(nd.to_bits()), w));
            }
        }
    }
    dist
}

/// Multiplies each vertex's bag weight by 1 − exp(−(d / (r·√A))²) (A: its component's area).
pub(crate) fn weigh_by_boundary(d: &mut Descriptors, s: &ShapeSpectrum, db: &[f64], r: f64) {
    for c in &s.components {
        let scale = r * c.area.sqrt();
        let w: Vec<f64> = c
            .vertices
            .iter()
            .map(|&v| match db.get(v as usize) {
                Some(&x) if x.is_finite() && scale > 0.0 => 1.0 - (-(x / scale).powi(2)).exp(),
                _ => 1.0,
            })
            .collect();
        let before: f64 = c.vertices.iter().map(|&v| d.vertex_area[v as usize]).sum();
        let after: f64 = c
            .vertices
            .iter()
            .zip(&w)
            .map(|(&v, w)| d.vertex_area[v as usize] * w)
            .sum();
        // A part that is all boundary ring keeps its weights (no empty bag).
        if after < 0.05 * before {
            continue;
        }
        for (&v, w) in c.vertices.iter().zip(&w) {
            d.vertex_area[v as usize] *= w;
        }
    }
}
