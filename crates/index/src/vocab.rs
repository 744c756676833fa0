//! The visual vocabulary: k-means words in descriptor space and the soft-quantised,
//! area-weighted bag of features built from them (Shape Google).
//!
//! Everything here is deterministic for a given seed, whatever the number of threads:
//! parallel work is split into fixed-size chunks whose partial sums are combined in chunk
//! order, never in the order threads finish.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::assign::Assigner;
pub use crate::assign::Assignment;

/// Samples per parallel chunk. Fixed (not derived from the thread count) so that sums are
/// combined in the same order on any machine.
const CHUNK: usize = 4096;

/// Lloyd iterations stop at this cap when assignments keep changing.
pub const MAX_LLOYD_ITERATIONS: usize = 100;

/// Lloyd stops (converged) once at most this fraction of the samples changed word in an
/// iteration (the words are then updated one last time).
pub const CONVERGED_FRACTION: f64 = 1e-4;

/// ... or once the weighted inertia Σ w‖x − word‖² fell by less than this fraction in an
/// iteration (a few samples flipping between two words forever).
pub const INERTIA_TOLERANCE: f64 = 1e-6;

/// Why a vocabulary could not be trained or a bag not built.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum VocabError {
    /// No usable samples, or fewer samples than words.
    #[error("need at least {needed} descriptor samples to train {needed} words, got {got}")]
    NotEnoughSamples {
        /// Words asked for.
        needed: usize,
        /// Samples given.
        got: usize,
    },
    /// Sample, weight or vocabulary sizes that do not agree.
    #[error("shape mismatch: {0}")]
    Shape(String),
    /// A NaN or infinite descriptor value or weight.
    #[error("non-finite value in {0}")]
    NonFinite(String),
    /// A bag needs some positive vertex area.
    #[error("the mesh has no vertex area to weight its descriptors")]
    NoArea,
}

/// The soft-assignment width σ as a multiple of the median distance from a training
/// descriptor to its nearest word. Shape Google uses 2; at that width every vertex spreads
/// over many words and every bag drifts toward the average bag. Measured on the development
/// data (explore, poses cat + horse, strengths 1 and 5, part-aware L1, 48 words), factor
/// 2 → 1 → 0.5 gives mAP 0.888 → 0.916 → 0.920 (noise 0.75 → 0.80); with factor 1 and the
/// two-hypothesis rule for queries in pieces ([`crate::shape_distance`]) the development
/// sets reach 0.912 (poses) and 0.910 (synth), against 0.882 and 0.890 with factor 2
/// (README, ablation). 1 rather than 0.5: the gain from 1 to 0.5 is within the noise of
/// these sets, and a narrower kernel leaves more descriptors far from every word.
pub const SIGMA_FACTOR: f32 = 1.0;

/// V words in a `dim`-dimensional descriptor space, with the soft-assignment width σ.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Vocabulary {
    /// Descriptor dimension.
    pub dim: usize,
    /// Words, row-major `V x dim`.
    pub words: Vec<f32>,
    /// Soft-assignment width: [`SIGMA_FACTOR`] × the (weighted) median distance from the
    /// training samples to their nearest word.
    pub sigma: f32,
    /// Lloyd iterations run when training (informative).
    pub iterations: u32,
    /// Whether Lloyd converged (no assignment changed) before the cap.
    pub converged: bool,
    /// Per-dimension factor applied to a descriptor row before it is compared with the
    /// words (which live in the scaled space); empty: none. See
    /// [`Vocabulary::train_standardised`].
    #[serde(default)]
    pub scale: Vec<f32>,
}

/// Exact nearest word by a linear scan (the reference the tree must agree with).
pub fn nearest_exact(words: &[f32], dim: usize, x: &[f32]) -> (usize, f32) {
    let mut best = (0usize, f32::INFINITY);
    for (i, w) in words.chunks_exact(dim).enumerate() {
        let d = sq32(w, x);
        if d < best.1 {
            best = (i, d);
        }
    }
    best
}

trait Nearest: Send + Sync {
    fn nearest(&self, x: &[f32]) -> (usize, f32);
}

struct Tree<const K: usize>(kiddo::ImmutableKdTree<f32, K>);

impl<const K: usize> Nearest for Tree<K> {
    fn nearest(&self, x: &[f32]) -> (usize, f32) {
        let mut p = [0f32; K];
        p.copy_from_slice(&x[..K]);
        let r = self
            .0
            .query(&p)
            .nearest_one::<kiddo::SquaredEuclidean<f32>>()
            .execute();
        (r.item as usize, r.distance)
    }
}

struct Scan {
    words: Vec<f32>,
    dim: usize,
}

impl Nearest for Scan {
    fn nearest(&self, x: &[f32]) -> (usize, f32) {
        nearest_exact(&self.words, self.dim, x)
    }
}

fn tree<const K: usize>(words: &[f32]) -> Option<Box<dyn Nearest>> {
    let pts: Vec<[f32; K]> = words
        .chunks_exact(K)
        .map(|c| {
            let mut a = [0f32; K];
            a.copy_from_slice(c);
            a
        })
        .collect();
    kiddo::ImmutableKdTree::<f32, K>::new_from_slice(&pts)
        .ok()
        .map(|t| Box::new(Tree::<K>(t)) as Box<dyn Nearest>)
}

/// [`WordSearch::new`] uses the tree from this many words (measured crossover in 6-D).
pub const TREE_MIN_WORDS: usize = 128;
/// ... and up to this dimension (above it the scan won at every V measured).
pub const TREE_MAX_DIM: usize = 8;

/// Nearest-word search over a fixed set of words: a kiddo k-d tree for the low dimensions
/// it supports here (3, 6 — the default SI-HKS bins —, 8 and 12: kiddo's dimension is a
/// const generic, so the runtime dimension is matched over these sizes, and each size
/// costs compile time), an exact scan otherwise.
pub struct WordSearch {
    inner: Box<dyn Nearest>,
    /// True when a k-d tree answers (false: exact scan).
    pub is_tree: bool,
}

impl WordSearch {
    /// Builds the search structure for `words` (row-major, `dim` columns): the k-d tree
    /// where it wins, the exact scan elsewhere. Measured (`examples/word_search.rs`,
    /// 100k queries): in 6-D the tree is 0.8x the scan's speed at V = 48, 1.1x at 128 and
    /// 2.4x at 512; in 12-D it loses even at 512. So: tree for dim ≤ 8 and V ≥ 128.
    pub fn new(words: &[f32], dim: usize) -> Self {
        let v = words.len().checked_div(dim).unwrap_or(0);
        Self::with_tree(words, dim, Self::uses_tree(dim, v))
    }

    /// Whether [`WordSearch::new`] picks the k-d tree for `v` words of dimension `dim`.
    pub fn uses_tree(dim: usize, v: usize) -> bool {
        dim <= TREE_MAX_DIM && v >= TREE_MIN_WORDS
    }

    /// As [`WordSearch::new`], choosing the exact scan when `use_tree` is false
    /// (benchmarks and tests compare the two).
    pub fn with_tree(words: &[f32], dim: usize, use_tree: bool) -> Self {
        let t = if use_tree && !words.is_empty() {
            match dim {
                3 => tree::<3>(words),
                6 => tree::<6>(words),
                8 => tree::<8>(words),
                12 => tree::<12>(words),
                _ => None,
            }
        } else {
            None
        };
        match t {
            Some(inner) => Self {
                inner,
                is_tree: true,
            },
            None => Self {
                inner: Box::new(Scan {
                    words: words.to_vec(),
                    dim,
                }),
                is_tree: false,
            },
        }
    }

    /// Index of the nearest word and its squared distance.
    pub fn nearest(&self, x: &[f32]) -> (usize, f32) {
        self.inner.nearest(x)
    }
}

fn check_samples(samples: &[f32], dim: usize, weights: &[f64]) -> Result<usize, VocabError> {
    if dim == 0 {
        return Err(VocabError::Shape("descriptor dimension is 0".into()));
    }
    if !samples.len().is_multiple_of(dim) {
        return Err(VocabError::Shape(format!(
            "{} sample values are not a multiple of dimension {dim}",
            samples.len()
        )));
    }
    let n = samples.len() / dim;
    if weights.len() != n {
        return Err(VocabError::Shape(format!(
            "{} weights for {n} samples",
            weights.len()
        )));
    }
    if samples.iter().any(|x| !x.is_finite()) {
        return Err(VocabError::NonFinite("training descriptors".into()));
    }
    if weights.iter().any(|w| !w.is_finite() || *w < 0.0) {
        return Err(VocabError::NonFinite(
            "training weights (or a negative weight)".into(),
        ));
    }
    Ok(n)
}

/// Squared distance from word `w` to row `x` in f32, as the nearest-word scan compares it
/// (`assign` relies on this being the one expression both paths use).
pub(crate) fn sq32(w: &[f32], x: &[f32]) -> f32 {
    w.iter().zip(x).map(|(a, b)| (a - b) * (a - b)).sum()
}

/// Words per block of [`WordsByDim::nearest_two`]: its running distances live on the stack.
const DIM_BLOCK: usize = 64;

/// The words dimension by dimension (`t[d * v + k]`), so that one row's squared distances
/// to many words are computed at once, the words in vector lanes. Word k's distance is
/// built in [`sq32`]'s order (d = 0, 1, …; one subtract, one multiply, one add each; no
/// fused multiply-add), so every distance, and so the nearest word, is the per-word
/// scan's to the bit. Lloyd's assignment spends most of its time in this scan.
pub(crate) struct WordsByDim {
    v: usize,
    dim: usize,
    t: Vec<f32>,
}

impl WordsByDim {
    /// `words` row-major, `dim` columns.
    pub(crate) fn new(words: &[f32], dim: usize) -> Self {
        let v = words.len().checked_div(dim).unwrap_or(0);
        let mut t = vec![0f32; v * dim];
        for (k, w) in words.chunks_exact(dim.max(1)).enumerate() {
            for (d, x) in w.iter().enumerate() {
                t[d * v + k] = *x;
            }
        }
        Self { v, dim, t }
    }

    /// The nearest word to `x` and its squared distance, as [`nearest_exact`] finds them
    /// (the first of equal distances), and the second smallest squared distance (infinite
    /// for one word). Inline so that a caller's [`heatseek_spectral::simd::dispatch`]
    /// compiles it for the CPU's vectors.
    #[inline(always)]
    pub(crate) fn nearest_two(&self, x: &[f32]) -> (usize, f32, f32) {
        let (mut best, mut d1, mut d2) = (0usize, f32::INFINITY, f32::INFINITY);
        let mut acc = [0f32; DIM_BLOCK];
        let mut b0 = 0;
        while b0 < self.v {
            let bw = DIM_BLOCK.min(self.v - b0);
            let acc = &mut acc[..bw];
            acc.fill(0.0);
            for (d, xd) in x.iter().enumerate().take(self.dim) {
                let row = &self.t[d * self.v + b0..d * self.v + b0 + bw];
                for (a, w) in acc.iter_mut().zip(row) {
                    let e = w - xd;
                    *a += e * e;
                }
            }
            for (j, &d) in acc.iter().enumerate() {
                if d < d1 {
                    (d2, d1, best) = (d1, d, b0 + j);
                } else if d < d2 {
                    d2 = d;
                }
            }
            b0 += bw;
        }
        (best, d1, d2)
    }
}

/// Squared distance in f64 (k-means seeding, soft assignment, the bounds of `assign`).
pub(crate) fn sq(a: &[f32], b: &[f32]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| {
            let d = (*x as f64) - (*y as f64);
            d * d
        })
        .sum()
}

/// Picks an index with probability proportional to `mass` (cumulative scan; deterministic
/// for a given RNG state). `None` when all mass is zero.
fn pick(mass: &[f64], rng: &mut ChaCha8Rng) -> Option<usize> {
    let total: f64 = mass.iter().sum();
    if (total.is_nan() || total <= 0.0) || !total.is_finite() {
        return None;
    }
    let target = rng.random::<f64>() * total;
    let mut acc = 0.0;
    let mut last = None;
    for (i, m) in mass.iter().enumerate() {
        if *m > 0.0 {
            acc += m;
            last = Some(i);
            if acc > target {
                return Some(i);
            }
        }
    }
    last
}

impl Vocabulary {
    /// Trains `v` words on `samples` (row-major `n x dim`) with per-sample `weights`
    /// (area weights; all ones when the sample was already drawn area-weighted):
    /// weighted k-means++ seeding from `seed` (ChaCha8), then weighted Lloyd iterations until
    /// no assignment changes or [`MAX_LLOYD_ITERATIONS`]. σ = [`SIGMA_FACTOR`] × the weighted median
    /// distance from the samples to their nearest word.
    pub fn train(
        samples: &[f32],
        dim: usize,
        weights: &[f64],
        v: usize,
        seed: u64,
    ) -> Result<Vocabulary, VocabError> {
        Self::train_with(samples, dim, weights, v, seed, Assignment::Bounded)
    }

    /// [`Vocabulary::train`] with the assignment step chosen: both give the same
    /// vocabulary; [`Assignment::Scan`] is the reference that tests and
    /// `benches/vocab.rs` compare against.
    pub fn train_with(
        samples: &[f32],
        dim: usize,
        weights: &[f64],
        v: usize,
        seed: u64,
        assignment: Assignment,
    ) -> Result<Vocabulary, VocabError> {
        let n = check_samples(samples, dim, weights)?;
        let usable = weights.iter().filter(|w| **w > 0.0).count();
        if v == 0 || usable < v {
            return Err(VocabError::NotEnoughSamples {
                needed: v.max(1),
                got: usable,
            });
        }
        let row = |i: usize| &samples[i * dim..(i + 1) * dim];
        let mut rng = ChaCha8Rng::seed_from_u64(seed);

        // k-means++ seeding (weighted D^2 sampling).
        let mut centers: Vec<f32> = Vec::with_capacity(v * dim);
        let first = pick(weights, &mut rng).expect("usable >= 1");
        centers.extend_from_slice(row(first));
        let mut d2: Vec<f64> = vec![0.0; n];
        d2.par_chunks_mut(CHUNK).enumerate().for_each(|(c, out)| {
            for (j, o) in out.iter_mut().enumerate() {
                *o = sq(row(c * CHUNK + j), &centers[..dim]);
            }
        });
        let mut chosen = vec![first];
        while chosen.len() < v {
            let mass: Vec<f64> = d2.iter().zip(weights).map(|(d, w)| d * w).collect();
            let next = match pick(&mass, &mut rng) {
                Some(i) => i,
                // Fewer distinct points than words: take unused samples in order.
                None => (0..n)
                    .find(|i| weights[*i] > 0.0 && !chosen.contains(i))
                    .unwrap_or(first),
            };
            chosen.push(next);
            let k = centers.len() / dim;
            centers.extend_from_slice(row(next));
            let cnew = &centers[k * dim..(k + 1) * dim];
            d2.par_chunks_mut(CHUNK).enumerate().for_each(|(c, out)| {
                for (j, o) in out.iter_mut().enumerate() {
                    let d = sq(row(c * CHUNK + j), cnew);
                    if d < *o {
                        *o = d;
                    }
                }
            });
        }

        // Lloyd.
        let mut assign: Vec<u32> = vec![u32::MAX; n];
        let mut iterations = 0u32;
        let mut converged = false;
        let mut prev_inertia = f64::INFINITY;
        let mut assigner = Assigner::new(assignment, n, dim, v);
        for _ in 0..MAX_LLOYD_ITERATIONS {
            iterations += 1;
            let partial = assigner.step(samples, weights, &centers, &mut assign, CHUNK);
            let mut changed = 0;
            let mut inertia = 0.0;
            let mut sums = vec![0.0f64; v * dim];
            let mut wsum = vec![0.0f64; v];
            for (ch, s, w, e) in &partial {
                changed += ch;
                inertia += e;
                for (a, b) in sums.iter_mut().zip(s) {
                    *a += b;
                }
                for (a, b) in wsum.iter_mut().zip(w) {
                    *a += b;
                }
            }
            // Converged: no assignment changed, or so few that the words cannot move
            // measurably (Lloyd's long tail on 100k samples).
            let stalled = prev_inertia - inertia <= INERTIA_TOLERANCE * inertia;
            prev_inertia = inertia;
            if changed as f64 <= CONVERGED_FRACTION * n as f64 || stalled {
                converged = true;
                if changed == 0 {
                    break;
                }
            }
            // New centres; an empty cluster takes the sample farthest from its centre.
            let mut taken: Vec<usize> = Vec::new();
            for k in 0..v {
                if wsum[k] > 0.0 {
                    for d in 0..dim {
                        centers[k * dim + d] = (sums[k * dim + d] / wsum[k]) as f32;
                    }
                } else {
                    let mut far = (usize::MAX, -1.0f64);
                    for i in 0..n {
                        if weights[i] <= 0.0 || taken.contains(&i) {
                            continue;
                        }
                        let a = assign[i] as usize;
                        let d = weights[i] * sq(row(i), &centers[a * dim..(a + 1) * dim]);
                        if d > far.1 {
                            far = (i, d);
                        }
                    }
                    if far.0 != usize::MAX {
                        taken.push(far.0);
                        let src = row(far.0).to_vec();
                        centers[k * dim..(k + 1) * dim].copy_from_slice(&src);
                    }
                }
            }
            if converged {
                break;
            }
        }

        // σ from the final words.
        let search = WordSearch::new(&centers, dim);
        let mut dist: Vec<(f32, f64)> = Vec::with_capacity(n);
        let parts: Vec<Vec<(f32, f64)>> = (0..n.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                (c * CHUNK..((c + 1) * CHUNK).min(n))
                    .filter(|i| weights[*i] > 0.0)
                    .map(|i| (search.nearest(row(i)).1.max(0.0).sqrt(), weights[i]))
                    .collect()
            })
            .collect();
        for p in parts {
            dist.extend(p);
        }
        let sigma = SIGMA_FACTOR * weighted_median(&mut dist);
        let sigma = if sigma > 0.0 && sigma.is_finite() {
            sigma
        } else {
            // Every sample sits on a word: any small width gives hard assignment.
            1e-6
        };
        Ok(Vocabulary {
            dim,
            words: centers,
            sigma,
            iterations,
            converged,
            scale: Vec::new(),
        })
    }

    /// [`Vocabulary::train`] after scaling every dimension to unit (weighted) standard
    /// deviation over the samples; the factors are kept in [`Vocabulary::scale`] and
    /// applied to every row bagged later. SI-HKS's DFT magnitudes fall off with the
    /// frequency, so without it the first bins decide every distance and the higher
    /// ones, which tell local detail apart, hardly count (docs/passes.md, eighth pass).
    /// A dimension that does not vary keeps factor 1.
    pub fn train_standardised(
        samples: &[f32],
        dim: usize,
        weights: &[f64],
        v: usize,
        seed: u64,
    ) -> Result<Vocabulary, VocabError> {
        check_samples(samples, dim, weights)?;
        let scale = standardising_scale(samples, dim, weights);
        let scaled: Vec<f32> = samples
            .chunks_exact(dim)
            .flat_map(|r| r.iter().zip(&scale).map(|(x, c)| x * c))
            .collect();
        let mut voc = Vocabulary::train(&scaled, dim, weights, v, seed)?;
        voc.scale = scale;
        Ok(voc)
    }

    /// Number of words V.
    pub fn len(&self) -> usize {
        self.words.len().checked_div(self.dim).unwrap_or(0)
    }

    /// True when there are no words.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Word `i` as a slice of `dim` values.
    pub fn word(&self, i: usize) -> &[f32] {
        &self.words[i * self.dim..(i + 1) * self.dim]
    }

    /// Nearest-word search structure (k-d tree where supported), over the words as
    /// stored: a row must be multiplied by [`Vocabulary::scale`] (when not empty) first.
    pub fn search(&self) -> WordSearch {
        WordSearch::new(&self.words, self.dim)
    }

    /// Checks that the vocabulary is usable (sizes agree, values finite, σ positive);
    /// used when opening an index.
    pub fn validate(&self) -> Result<(), VocabError> {
        if self.dim == 0 || self.words.is_empty() || !self.words.len().is_multiple_of(self.dim) {
            return Err(VocabError::Shape(format!(
                "{} word values for dimension {}",
                self.words.len(),
                self.dim
            )));
        }
        if self.words.iter().any(|x| !x.is_finite()) {
            return Err(VocabError::NonFinite("vocabulary words".into()));
        }
        if !(self.sigma > 0.0 && self.sigma.is_finite()) {
            return Err(VocabError::NonFinite(format!("sigma = {}", self.sigma)));
        }
        if !self.scale.is_empty()
            && (self.scale.len() != self.dim
                || self.scale.iter().any(|c| !(c.is_finite() && *c > 0.0)))
        {
            return Err(VocabError::Shape(format!(
                "{} scale factors for dimension {} (each finite and positive)",
                self.scale.len(),
                self.dim
            )));
        }
        Ok(())
    }

    /// The soft-quantised, area-weighted bag of `values` (row-major `n x dim` descriptors)
    /// with per-vertex `areas`: w_i(x) = exp(−‖d(x) − p_i‖²/2σ²) normalised per vertex,
    /// summed with area weights, normalised to sum 1. All V words take part (exact; far
    /// words underflow to 0). Rows with zero area are ignored; a non-finite row is an error.
    pub fn bag_rows(&self, values: &[f32], areas: &[f64]) -> Result<Vec<f32>, VocabError> {
        self.bag_rows_masked(values, areas, None)
    }

    /// The soft assignment of one descriptor row to the words (V weights summing to 1):
    /// one row's share of [`Vocabulary::bag_rows`]. A row of the wrong length or with a
    /// non-finite value is an error.
    pub fn soft_assignment(&self, x: &[f32]) -> Result<Vec<f64>, VocabError> {
        if x.len() != self.dim || self.dim == 0 {
            return Err(VocabError::Shape(format!(
                "a row of {} values for dimension {}",
                x.len(),
                self.dim
            )));
        }
        if x.iter().any(|t| !t.is_finite()) {
            return Err(VocabError::NonFinite("descriptors".into()));
        }
        let mut scratch = vec![0.0f32; self.dim];
        let mut out = vec![0.0f64; self.len()];
        let s = self.soft_weights(x, &mut scratch, &mut out);
        out.iter_mut().for_each(|w| *w /= s);
        Ok(out)
    }

    /// The soft assignment of one finite row `x` (of length `dim`) to the words,
    /// unnormalised: `out[i]` (V of them) = exp(−(d_i² − min d²) / 2σ²) for the distance
    /// d_i from the row, times [`Vocabulary::scale`] (written to `scratch`, length `dim`),
    /// to word i. Returns their sum (≥ 1: the nearest word weighs 1).
    fn soft_weights(&self, x: &[f32], scratch: &mut [f32], out: &mut [f64]) -> f64 {
        let inv = 1.0 / (2.0 * (self.sigma as f64) * (self.sigma as f64));
        let x = if self.scale.is_empty() {
            x
        } else {
            for ((o, v), c) in scratch.iter_mut().zip(x).zip(&self.scale) {
                *o = v * c;
            }
            &scratch[..]
        };
        let mut min = f64::INFINITY;
        for (i, d) in out.iter_mut().enumerate() {
            *d = sq(x, self.word(i));
            min = min.min(*d);
        }
        // Subtracting the minimum cancels in the per-vertex normalisation and keeps the
        // nearest word's weight at exp(0) = 1 (no underflow to 0/0).
        let mut s = 0.0;
        for d in out.iter_mut() {
            *d = (-(*d - min) * inv).exp();
            s += *d;
        }
        s
    }

    /// [`Vocabulary::bag_rows`] leaving out rows whose `valid` flag is false (vertices of
    /// components too small to describe).
    pub fn bag_rows_masked(
        &self,
        values: &[f32],
        areas: &[f64],
        valid: Option<&[bool]>,
    ) -> Result<Vec<f32>, VocabError> {
        let dim = self.dim;
        if let Some(m) = valid {
            if m.len() != areas.len() {
                return Err(VocabError::Shape(format!(
                    "{} validity flags for {} vertices",
                    m.len(),
                    areas.len()
                )));
            }
        }
        let v = self.len();
        if dim == 0 || values.len() != areas.len() * dim {
            return Err(VocabError::Shape(format!(
                "{} descriptor values for {} vertices of dimension {dim}",
                values.len(),
                areas.len()
            )));
        }
        let mut acc = vec![0.0f64; v];
        let mut total = 0.0f64;
        let mut d2 = vec![0.0f64; v];
        let mut scaled = vec![0.0f32; dim];
        for (r, (x, &a)) in values.chunks_exact(dim).zip(areas).enumerate() {
            if valid.is_some_and(|m| !m[r]) {
                continue;
            }
            if !a.is_finite() || a < 0.0 {
                return Err(VocabError::NonFinite("vertex areas".into()));
            }
            if a == 0.0 {
                continue;
            }
            if x.iter().any(|t| !t.is_finite()) {
                return Err(VocabError::NonFinite("descriptors".into()));
            }
            let s = self.soft_weights(x, &mut scaled, &mut d2);
            let scale = a / s;
            for (o, d) in acc.iter_mut().zip(&d2) {
                *o += d * scale;
            }
            total += a;
        }
        if total.is_nan() || total <= 0.0 {
            return Err(VocabError::NoArea);
        }
        Ok(acc.iter().map(|x| (x / total) as f32).collect())
    }
}

/// 1 / the weighted standard deviation of each dimension of `samples` (1 where it is 0
/// or not finite): the factors [`Vocabulary::train_standardised`] keeps.
pub fn standardising_scale(samples: &[f32], dim: usize, weights: &[f64]) -> Vec<f32> {
    if dim == 0 {
        return Vec::new(); // no dimension, no factor (and no rows to chunk)
    }
    let (mut m1, mut m2, mut w) = (vec![0.0f64; dim], vec![0.0f64; dim], 0.0f64);
    for (r, &a) in samples.chunks_exact(dim).zip(weights) {
        if a > 0.0 {
            w += a;
            for (k, &x) in r.iter().enumerate() {
                m1[k] += a * x as f64;
                m2[k] += a * (x as f64) * (x as f64);
            }
        }
    }
    m1.iter()
        .zip(&m2)
        .map(|(s1, s2)| {
            let mean = s1 / w;
            let sd = (s2 / w - mean * mean).max(0.0).sqrt();
            let c = (1.0 / sd) as f32;
            if sd > 0.0 && c.is_finite() {
                c
            } else {
                1.0
            }
        })
        .collect()
}

/// Weighted median of `(value, weight)` pairs (lower median on ties); 0 for no input.
fn weighted_median(items: &mut [(f32, f64)]) -> f32 {
    if items.is_empty() {
        return 0.0;
    }
    items.sort_by(|a, b| a.0.total_cmp(&b.0));
    let total: f64 = items.iter().map(|x| x.1).sum();
    let mut acc = 0.0;
    for (x, w) in items.iter() {
        acc += w;
        if acc >= 0.5 * total {
            return *x;
        }
    }
    items[items.len() - 1].0
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The reference: every word through `sq32`, in order (strictly smaller wins).
    fn nearest_two_per_word(words: &[f32], dim: usize, x: &[f32]) -> (usize, f32, f32) {
        let (mut best, mut d1, mut d2) = (0usize, f32::INFINITY, f32::INFINITY);
        for (i, w) in words.chunks_exact(dim).enumerate() {
            let d = sq32(w, x);
            if d < d1 {
                (d2, d1, best) = (d1, d, i);
            } else if d < d2 {
                d2 = d;
            }
        }
        (best, d1, d2)
    }

    #[test]
    fn the_transposed_scan_is_the_per_word_scan_to_the_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for &dim in &[1usize, 3, 6, 8, 12] {
            for &v in &[1usize, 2, 47, 48, 64, 65, 130] {
                let mut words: Vec<f32> = (0..v * dim)
                    .map(|_| rng.random::<f32>() * 4.0 - 2.0)
                    .collect();
                // Ties: a repeated word, and one straddling a block edge.
                if v > 3 {
                    let w0 = words[..dim].to_vec();
                    words[2 * dim..3 * dim].copy_from_slice(&w0);
                }
                if v > DIM_BLOCK {
                    let w = words[(DIM_BLOCK - 1) * dim..DIM_BLOCK * dim].to_vec();
                    words[DIM_BLOCK * dim..(DIM_BLOCK + 1) * dim].copy_from_slice(&w);
                }
                let by_dim = WordsByDim::new(&words, dim);
                for q in 0..200 {
                    let x: Vec<f32> = if q % 10 == 0 {
                        // On a word: distance 0, ties with its copies.
                        words[(q / 10 % v) * dim..(q / 10 % v + 1) * dim].to_vec()
                    } else {
                        (0..dim).map(|_| rng.random::<f32>() * 5.0 - 2.5).collect()
                    };
                    let want = nearest_two_per_word(&words, dim, &x);
                    let got = heatseek_spectral::simd::dispatch(|| by_dim.nearest_two(&x));
                    assert_eq!(got.0, want.0, "dim {dim}, {v} words");
                    assert_eq!(got.1.to_bits(), want.1.to_bits(), "dim {dim}, {v} words");
                    assert_eq!(got.2.to_bits(), want.2.to_bits(), "dim {dim}, {v} words");
                    assert_eq!(got.0, nearest_exact(&words, dim, &x).0);
                }
            }
        }
    }
}
