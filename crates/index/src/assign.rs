//! The assignment step of Lloyd's iterations: every training sample's nearest word, and
//! the per-word sums the next words are made from.
//!
//! Late iterations move the words little and change almost no assignment, yet a plain
//! scan measures every sample against every word each time (71% of a cached `heatseek
//! index` of the 31 shared poses). Hamerly's bounds ("Making k-means even faster", SDM
//! 2010) keep, per sample, an upper bound on the distance to its word and a lower bound on
//! the distance to any other word; while the first stays below the second (or below half
//! the distance from its word to the nearest other word), the word cannot have changed and
//! the sample is not scanned. The skip needs a margin ([`MARGIN`]) larger than the
//! rounding of the f32 distances the scan compares, so that it only skips samples the scan
//! would give the same word: the words, iterations and σ are those of the plain scan
//! (tested in `tests/vocab.rs`, measured in `benches/vocab.rs`). A sample the bounds cannot
//! skip is scanned against the words transposed ([`WordsByDim`]: every word's distance
//! in the lanes of one vector pass per dimension, to the bit the per-word scan's; 2.4–2.9×
//! faster training on the shared poses' rows, part of it because code compiled for AVX no
//! longer runs after faer's AVX-512 products with their dirty upper halves, as baseline
//! code does: see `heatseek_spectral::simd::zero_upper`). Elkan's bounds (one
//! lower bound per sample and word) were tried too: in 6–8 dimensions with 48 words their
//! bookkeeping costs as much as the distances they save (1.0–1.2× the scan's speed,
//! against 2.0–3.1× for these).

use rayon::prelude::*;

use crate::vocab::{sq, sq32, WordSearch, WordsByDim};

/// How Lloyd's iterations find each sample's nearest word. Both give the same vocabulary.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Assignment {
    /// Hamerly's bounds: a sample is scanned only when its bounds cannot prove its word
    /// unchanged. Where [`WordSearch`] would use the k-d tree (many words, low dimension),
    /// the tree's search is used instead, as with `Scan`.
    #[default]
    Bounded,
    /// Every sample searched (scan or k-d tree, [`WordSearch::new`]) in every iteration:
    /// the reference.
    Scan,
}

/// A skip needs upper bound × (1 + MARGIN) < lower bound. The bounds start from the f32
/// squared distances the scan compares (relative error ≤ ~1e-6 in 12 dimensions) and move
/// by f64 word shifts (~1e-16 each), so a sample whose word is closer by this margin is one
/// the scan gives that word too.
const MARGIN: f64 = 1e-4;

/// One chunk's share of an iteration: samples that changed word, per-word weighted sums
/// (V × dim), per-word weights, weighted inertia Σ w‖x − word‖².
pub(crate) type ChunkSums = (usize, Vec<f64>, Vec<f64>, f64);

/// The assignment state carried across iterations.
pub(crate) struct Assigner {
    bounded: bool,
    dim: usize,
    /// Per sample: an upper bound on the distance to its word.
    upper: Vec<f64>,
    /// Per sample: a lower bound on the distance to every other word.
    lower: Vec<f64>,
    /// The words of the previous step (for how far each moved).
    previous: Vec<f32>,
}

fn dist64(a: &[f32], b: &[f32]) -> f64 {
    sq(a, b).sqrt()
}

impl Assigner {
    /// State for `n` samples of dimension `dim` and `v` words.
    pub(crate) fn new(mode: Assignment, n: usize, dim: usize, v: usize) -> Self {
        let tree = WordSearch::uses_tree(dim, v);
        let bounded = mode == Assignment::Bounded && !tree;
        Assigner {
            bounded,
            dim,
            upper: if bounded { vec![0.0; n] } else { Vec::new() },
            lower: if bounded { vec![0.0; n] } else { Vec::new() },
            previous: Vec::new(),
        }
    }

    /// Assigns every sample (row-major `samples`, weights `weights`) to its nearest of
    /// `centers`, updating `assign` (`u32::MAX`: not yet assigned); returns the chunks'
    /// sums in chunk order (`chunk` samples each).
    pub(crate) fn step(
        &mut self,
        samples: &[f32],
        weights: &[f64],
        centers: &[f32],
        assign: &mut [u32],
        chunk: usize,
    ) -> Vec<ChunkSums> {
        let dim = self.dim;
        let v = centers.len() / dim;
        let row = |i: usize| &samples[i * dim..(i + 1) * dim];
        let word = |k: usize| &centers[k * dim..(k + 1) * dim];
        let add = |k: usize, i: usize, d2: f32, acc: &mut ChunkSums| {
            let w = weights[i];
            if w > 0.0 {
                acc.3 += w * d2 as f64;
                acc.2[k] += w;
                for (s, xv) in acc.1[k * dim..(k + 1) * dim].iter_mut().zip(row(i)) {
                    *s += w * (*xv as f64);
                }
            }
        };
        if !self.bounded {
            let search = WordSearch::new(centers, dim);
            return assign
                .par_chunks_mut(chunk)
                .enumerate()
                .map(|(c, out)| {
                    let mut acc: ChunkSums = (0, vec![0.0; v * dim], vec![0.0; v], 0.0);
                    for (j, a) in out.iter_mut().enumerate() {
                        let i = c * chunk + j;
                        let (k, d2) = search.nearest(row(i));
                        if *a != k as u32 {
                            acc.0 += 1;
                            *a = k as u32;
                        }
                        add(k, i, d2, &mut acc);
                    }
                    acc
                })
                .collect();
        }
        // How far each word moved since the last step; the largest two (a sample's other
        // words moved at most the largest that is not its own).
        let moved: Vec<f64> = if self.previous.len() == centers.len() {
            (0..v)
                .map(|k| dist64(&self.previous[k * dim..(k + 1) * dim], word(k)))
                .collect()
        } else {
            Vec::new()
        };
        let (mut top, mut second, mut top_k) = (0.0f64, 0.0f64, usize::MAX);
        for (k, &m) in moved.iter().enumerate() {
            if m > top {
                (second, top, top_k) = (top, m, k);
            } else if m > second {
                second = m;
            }
        }
        // Half the distance from each word to its nearest other word.
        let half: Vec<f64> = (0..v)
            .map(|k| {
                (0..v)
                    .filter(|&j| j != k)
                    .map(|j| dist64(word(k), word(j)))
                    .fold(f64::INFINITY, f64::min)
                    / 2.0
            })
            .collect();
        let by_dim = WordsByDim::new(centers, dim);
        let out: Vec<ChunkSums> = assign
            .par_chunks_mut(chunk)
            .zip(self.upper.par_chunks_mut(chunk))
            .zip(self.lower.par_chunks_mut(chunk))
            .enumerate()
            .map(|(c, ((out, up), lo))| {
                let mut acc: ChunkSums = (0, vec![0.0; v * dim], vec![0.0; v], 0.0);
                // The scan below, compiled for the CPU's vectors (same bits on every CPU).
                heatseek_spectral::simd::dispatch(
                    #[inline(always)]
                    || {
                        for (j, a) in out.iter_mut().enumerate() {
                            let i = c * chunk + j;
                            let x = row(i);
                            if *a != u32::MAX && !moved.is_empty() {
                                let k = *a as usize;
                                up[j] += moved[k];
                                lo[j] -= if k == top_k { second } else { top };
                                let bound = half[k].max(lo[j]);
                                let safe = |u: f64| u * (1.0 + MARGIN) < bound;
                                if safe(up[j]) {
                                    add(k, i, sq32(word(k), x), &mut acc);
                                    continue;
                                }
                                // Tighten the upper bound to the distance itself, then try again.
                                let d2 = sq32(word(k), x);
                                up[j] = (d2 as f64).sqrt();
                                if safe(up[j]) {
                                    add(k, i, d2, &mut acc);
                                    continue;
                                }
                            }
                            // Scan: the word as the plain scan picks it, then fresh bounds.
                            let (k, d2, next) = by_dim.nearest_two(x);
                            up[j] = (d2 as f64).sqrt();
                            lo[j] = (next as f64).sqrt();
                            if *a != k as u32 {
                                acc.0 += 1;
                                *a = k as u32;
                            }
                            add(k, i, d2, &mut acc);
                        }
                    },
                );
                acc
            })
            .collect();
        self.previous = centers.to_vec();
        out
    }
}
