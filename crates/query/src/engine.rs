//! The search engine over a set of bags: "here is a bag, give me the k nearest shapes".
//!
//! Bags are V-dimensional histograms (V = 48 by default). In that many dimensions a k-d
//! tree over the bags themselves is no faster than a scan (DESIGN.md, kiddo trap), so the
//! engine offers three exact strategies and picks by measurement (benches/search.rs):
//!
//! * [`Strategy::Scan`]: the reference. A chunked f32 scan (8-lane accumulators that
//!   LLVM vectorises; AVX2 chosen at run time) with a bounded top-k.
//! * [`Strategy::Tree`]: a kiddo k-d tree over a low-dimensional linear projection `P`
//!   of the bags (PCA, [`REDUCED_DIM`] dimensions). The projection is built so that the
//!   reduced distance is a lower bound of the exact one: for L2, `P` has orthonormal rows
//!   (`‖P(x−y)‖₂ ≤ ‖x−y‖₂`); for L1 the same bound is used (`‖x−y‖₂ ≤ ‖x−y‖₁`).
//!   Branch and bound: take the `m` nearest candidates in the reduced space, rank them
//!   exactly; if the `m`-th reduced distance exceeds the current k-th exact distance, no
//!   other bag can enter the top-k and we stop, else `m` grows ×4. Exact by construction.
//! * [`Strategy::Quantised`]: filter and refine over u8-quantised bags (a VA-file). Every
//!   stored row keeps its exact quantisation error `e_x = ‖x − x̃‖`, so
//!   `|‖x̃ − q‖ − ‖x − q‖| ≤ e_x` (triangle inequality, both for L1 and L2): a bag whose
//!   lower bound exceeds the running k-th upper bound is dropped without reading its f32
//!   row; the survivors are ranked exactly. Exact by construction; reads 48 bytes per bag
//!   instead of 192.
//!
//! All strategies return the same top-k, in the same order: ascending exact distance
//! (computed by one function, [`exact_distance`], so the bits agree), ties broken by the
//! bag's key (the shape id), ascending.

use crate::huge_pages;
use std::num::NonZeroUsize;

use kiddo::{ImmutableKdTree, SquaredEuclidean};

/// How many dimensions the tree's reduced space has (PCA of the bags).
pub const REDUCED_DIM: usize = 8;

/// The exact distance between two bags (after any transform the caller applied).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Metric {
    /// Σ |xᵢ − yᵢ| — the index default (Shape Google).
    L1,
    /// √Σ (xᵢ − yᵢ)².
    L2,
}

/// Which exact search path answers a query.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Strategy {
    /// Full f32 scan (the reference).
    Scan,
    /// kiddo tree over a PCA projection, branch and bound, exact re-rank.
    Tree,
    /// u8-quantised scan with exact error bounds, exact re-rank of survivors.
    Quantised,
}

/// One result of the engine: which row, its key (shape id) and its exact distance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Neighbour {
    /// Row in the bag matrix the engine was built from.
    pub row: u32,
    /// The row's key (shape id): the tie-breaker.
    pub key: u32,
    /// Exact distance (see [`exact_distance`]).
    pub distance: f32,
}

/// Errors building an engine.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum EngineError {
    /// The matrix length is not rows × dim, or dim is 0.
    #[error("bag matrix of {len} values is not a whole number of rows of dimension {dim}")]
    Shape {
        /// Values given.
        len: usize,
        /// Dimension given.
        dim: usize,
    },
    /// Keys and rows disagree.
    #[error("{keys} keys for {rows} bags")]
    Keys {
        /// Keys given.
        keys: usize,
        /// Rows given.
        rows: usize,
    },
    /// A bag holds NaN or infinity.
    #[error("bag {row} holds a value that is not finite")]
    NotFinite {
        /// Offending row.
        row: usize,
    },
    /// A query bag has the wrong length or is not finite.
    #[error("query bag has {got} values, expected {want}, or a value that is not finite")]
    Query {
        /// Values given.
        got: usize,
        /// Engine dimension.
        want: usize,
    },
}

/// A query bag every search accepts: `dim` values, all finite.
pub(crate) fn check_query_bag(q: &[f32], dim: usize) -> Result<(), EngineError> {
    if q.len() != dim || q.iter().any(|v| !v.is_finite()) {
        return Err(EngineError::Query {
            got: q.len(),
            want: dim,
        });
    }
    Ok(())
}

/// A bag matrix (row-major `rows × dim` f32) with one key per row.
///
/// Why a plain matrix: the engine is built from an index's shape records *or* from
/// synthetic bags in benchmarks, without any index.
#[derive(Clone, Debug)]
pub struct BagMatrix {
    dim: usize,
    data: Vec<f32>,
    keys: Vec<u32>,
}

impl BagMatrix {
    /// Wraps a row-major matrix; `keys[i]` is the tie-breaking key (shape id) of row i.
    pub fn new(dim: usize, data: Vec<f32>, keys: Vec<u32>) -> Result<Self, EngineError> {
        if dim == 0 || !data.len().is_multiple_of(dim) {
            return Err(EngineError::Shape {
                len: data.len(),
                dim,
            });
        }
        let rows = data.len() / dim;
        if keys.len() != rows {
            return Err(EngineError::Keys {
                keys: keys.len(),
                rows,
            });
        }
        if let Some(i) = data.iter().position(|v| !v.is_finite()) {
            return Err(EngineError::NotFinite { row: i / dim });
        }
        Ok(BagMatrix { dim, data, keys })
    }

    /// Rows keyed by their position (key = row index).
    pub fn with_row_keys(dim: usize, data: Vec<f32>) -> Result<Self, EngineError> {
        let rows = data.len().checked_div(dim).unwrap_or(0);
        Self::new(dim, data, (0..rows as u32).collect())
    }

    /// Bag dimension.
    pub fn dim(&self) -> usize {
        self.dim
    }
    /// Number of bags.
    pub fn rows(&self) -> usize {
        self.keys.len()
    }
    /// Bag of row i.
    pub fn row(&self, i: usize) -> &[f32] {
        &self.data[i * self.dim..(i + 1) * self.dim]
    }
    /// Key of row i.
    pub fn key(&self, i: usize) -> u32 {
        self.keys[i]
    }
    /// The raw row-major values.
    pub fn data(&self) -> &[f32] {
        &self.data
    }
}

// ---------------------------------------------------------------------------------------
// Exact distance kernels. One generic body; an AVX2 copy selected at run time. The
// summation order is fixed (8 lanes, then a fixed reduction tree, then the tail), so the
// same inputs give the same bits on every path.

#[inline(always)]
fn l1_body(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0f32; 8];
    let ca = a.chunks_exact(8);
    let cb = b.chunks_exact(8);
    let (ta, tb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..8 {
            acc[l] += (x[l] - y[l]).abs();
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (x, y) in ta.iter().zip(tb) {
        s += (x - y).abs();
    }
    s
}

#[inline(always)]
fn l2sq_body(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0f32; 8];
    let ca = a.chunks_exact(8);
    let cb = b.chunks_exact(8);
    let (ta, tb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..8 {
            let d = x[l] - y[l];
            acc[l] += d * d;
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (x, y) in ta.iter().zip(tb) {
        let d = x - y;
        s += d * d;
    }
    s
}

/// Scan kernel: distances from `q` to every row of `rows` (row-major, `dim` wide) into `out`.
#[inline(always)]
fn scan_body(metric: Metric, q: &[f32], rows: &[f32], dim: usize, out: &mut [f32]) {
    match metric {
        Metric::L1 => {
            for (o, r) in out.iter_mut().zip(rows.chunks_exact(dim)) {
                *o = l1_body(q, r);
            }
        }
        Metric::L2 => {
            for (o, r) in out.iter_mut().zip(rows.chunks_exact(dim)) {
                *o = l2sq_body(q, r).sqrt();
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn scan_avx2(metric: Metric, q: &[f32], rows: &[f32], dim: usize, out: &mut [f32]) {
    scan_body(metric, q, rows, dim, out)
}

fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Distances from `q` to each `dim`-wide row of `rows`, written to `out` (one per row).
fn scan_distances(metric: Metric, q: &[f32], rows: &[f32], dim: usize, out: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if has_avx2() {
        // SAFETY: the CPU supports AVX2 (checked above); the body is safe code.
        unsafe { scan_avx2(metric, q, rows, dim, out) };
        return;
    }
    scan_body(metric, q, rows, dim, out)
}

/// The exact distance between two bags under `metric` — the one function every path uses,
/// so tree, quantised and scan paths agree to the bit.
pub fn exact_distance(metric: Metric, a: &[f32], b: &[f32]) -> f32 {
    let mut out = [0f32; 1];
    scan_distances(metric, a, b, a.len(), &mut out);
    out[0]
}

// ---------------------------------------------------------------------------------------
// Top-k with deterministic ties.

/// A bounded, sorted top-k list ordered by (distance, key).
#[derive(Clone, Debug)]
struct TopK {
    k: usize,
    items: Vec<Neighbour>,
}

#[inline]
fn less(a_d: f32, a_key: u32, b: &Neighbour) -> bool {
    match a_d.total_cmp(&b.distance) {
        std::cmp::Ordering::Less => true,
        std::cmp::Ordering::Equal => a_key < b.key,
        std::cmp::Ordering::Greater => false,
    }
}

impl TopK {
    fn new(k: usize) -> Self {
        TopK {
            k,
            items: Vec::with_capacity(k + 1),
        }
    }
    fn full(&self) -> bool {
        self.items.len() >= self.k
    }
    /// Distance of the current k-th item (infinity while not full).
    fn worst(&self) -> f32 {
        if self.k == 0 {
            f32::NEG_INFINITY
        } else if self.full() {
            self.items[self.k - 1].distance
        } else {
            f32::INFINITY
        }
    }
    #[inline]
    fn offer(&mut self, n: Neighbour) {
        if self.k == 0 {
            return;
        }
        if self.full() && !less(n.distance, n.key, &self.items[self.k - 1]) {
            return;
        }
        let pos = self.items.partition_point(|x| less(x.distance, x.key, &n));
        self.items.insert(pos, n);
        self.items.truncate(self.k);
    }
}

/// The k smallest upper bounds seen so far, for a filter-and-refine scan: once k are in,
/// the k-th is the threshold a lower bound must not exceed.
pub(crate) struct UpperBounds {
    k: usize,
    top: Vec<f32>,
}

impl UpperBounds {
    pub(crate) fn new(k: usize) -> Self {
        UpperBounds {
            k,
            top: Vec::with_capacity(k + 1),
        }
    }

    /// Offers an upper bound; returns the new threshold when it changed and k are in.
    #[inline]
    pub(crate) fn offer(&mut self, upper: f32) -> Option<f32> {
        let k = self.k;
        if k == 0 || (self.top.len() == k && upper >= self.top[k - 1]) {
            return None;
        }
        let pos = self.top.partition_point(|&x| x < upper);
        self.top.insert(pos, upper);
        self.top.truncate(k);
        (self.top.len() == k).then(|| self.top[k - 1])
    }
}

// ---------------------------------------------------------------------------------------
// PCA (cyclic Jacobi on the covariance; V ≤ a few hundred).

/// Eigen-decomposition of a symmetric `n × n` matrix (row-major) by cyclic Jacobi.
/// Returns (eigenvalues, eigenvectors as rows), sorted by descending eigenvalue.
fn symmetric_eigen(mut a: Vec<f64>, n: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
    let mut v = vec![0f64; n * n];
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    for _sweep in 0..64 {
        let mut off = 0.0;
        let mut diag = 0.0;
        for i in 0..n {
            diag += a[i * n + i] * a[i * n + i];
            for j in i + 1..n {
                off += a[i * n + j] * a[i * n + j];
            }
        }
        if off <= 1e-30 * diag.max(1e-300) {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[p * n + q];
                if apq == 0.0 {
                    continue;
                }
                let app = a[p * n + p];
                let aqq = a[q * n + q];
                let theta = (aqq - app) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let akp = a[k * n + p];
                    let akq = a[k * n + q];
                    a[k * n + p] = c * akp - s * akq;
                    a[k * n + q] = s * akp + c * akq;
                }
                for k in 0..n {
                    let apk = a[p * n + k];
                    let aqk = a[q * n + k];
                    a[p * n + k] = c * apk - s * aqk;
                    a[q * n + k] = s * apk + c * aqk;
                }
                for k in 0..n {
                    let vkp = v[k * n + p];
                    let vkq = v[k * n + q];
                    v[k * n + p] = c * vkp - s * vkq;
                    v[k * n + q] = s * vkp + c * vkq;
                }
            }
        }
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| a[j * n + j].total_cmp(&a[i * n + i]).then(i.cmp(&j)));
    let values = order.iter().map(|&i| a[i * n + i]).collect();
    let vectors = order
        .iter()
        .map(|&i| (0..n).map(|k| v[k * n + i]).collect())
        .collect();
    (values, vectors)
}

/// Top-`m` principal directions of the rows (orthonormal, m × dim row-major, f64).
/// Deterministic: the covariance is estimated on at most 100 000 evenly strided rows.
fn principal_directions(bags: &BagMatrix, m: usize) -> Vec<f64> {
    let (n, dim) = (bags.rows(), bags.dim());
    let step = n.div_ceil(100_000).max(1);
    let mut mean = vec![0f64; dim];
    let mut count = 0usize;
    for i in (0..n).step_by(step) {
        for (mu, &x) in mean.iter_mut().zip(bags.row(i)) {
            *mu += x as f64;
        }
        count += 1;
    }
    for mu in &mut mean {
        *mu /= count.max(1) as f64;
    }
    let mut cov = vec![0f64; dim * dim];
    let mut centred = vec![0f64; dim];
    for i in (0..n).step_by(step) {
        for ((c, &x), mu) in centred.iter_mut().zip(bags.row(i)).zip(&mean) {
            *c = x as f64 - mu;
        }
        for a in 0..dim {
            let ca = centred[a];
            for b in a..dim {
                cov[a * dim + b] += ca * centred[b];
            }
        }
    }
    for a in 0..dim {
        for b in 0..a {
            cov[a * dim + b] = cov[b * dim + a];
        }
    }
    let (_, vectors) = symmetric_eigen(cov, dim);
    let mut p = vec![0f64; m * dim];
    for (j, vec) in vectors.iter().take(m).enumerate() {
        p[j * dim..(j + 1) * dim].copy_from_slice(vec);
    }
    p
}

// ---------------------------------------------------------------------------------------
// The reduced-space tree.

/// Relative slack on the reduced lower bound, covering f32 rounding of the projection and
/// of kiddo's distance (both ~1e-6 relative); plus an absolute slack for tiny distances.
pub(crate) const BOUND_REL_SLACK: f32 = 1e-4;
pub(crate) const BOUND_ABS_SLACK: f32 = 1e-6;

/// kiddo tree over `P·x` (PCA, orthonormal rows), a lower bound for L2 and L1.
struct ReducedTree {
    proj: Vec<f32>, // REDUCED_DIM × dim
    tree: ImmutableKdTree<f32, REDUCED_DIM>,
}

impl ReducedTree {
    fn build(bags: &BagMatrix) -> Self {
        let dim = bags.dim();
        let p64 = principal_directions(bags, REDUCED_DIM.min(dim));
        let mut proj = vec![0f32; REDUCED_DIM * dim];
        for (d, s) in proj.iter_mut().zip(&p64) {
            *d = *s as f32;
        }
        let points: Vec<[f32; REDUCED_DIM]> = (0..bags.rows())
            .map(|i| project(&proj, dim, bags.row(i)))
            .collect();
        let tree = ImmutableKdTree::new_from_slice(&points)
            .expect("kiddo construction of finite points cannot fail");
        ReducedTree { proj, tree }
    }
}

fn project(proj: &[f32], dim: usize, x: &[f32]) -> [f32; REDUCED_DIM] {
    let mut out = [0f32; REDUCED_DIM];
    for (j, o) in out.iter_mut().enumerate() {
        let row = &proj[j * dim..(j + 1) * dim];
        // f64 accumulation keeps the projection's rounding far below the slack.
        *o = row
            .iter()
            .zip(x)
            .map(|(&p, &v)| p as f64 * v as f64)
            .sum::<f64>() as f32;
    }
    out
}

// ---------------------------------------------------------------------------------------
// The quantised scan.

/// u8 codes of every bag (global scale), plus each row's exact quantisation error.
pub(crate) struct Quantised {
    scale: f32, // value = code * scale
    pub(crate) codes: Vec<u8>,
    pub(crate) err: Vec<f32>, // ‖x − x̃‖ under the engine metric, rounded up
    err_max: f32,
}

impl Quantised {
    fn build(bags: &BagMatrix, metric: Metric) -> Self {
        let rows = (0..bags.rows()).map(|i| bags.row(i));
        Self::from_rows(bags.dim(), metric, largest(bags.data()), bags.rows(), rows)
    }

    /// The codes of `rows` (each `dim` long) on the step `max / 255`, `max` being the
    /// largest |value| of them all (the caller's first pass, [`largest`]); `count` rows
    /// are expected (the codes' buffer is made for them, on huge pages).
    pub(crate) fn from_rows<R: AsRef<[f32]>>(
        dim: usize,
        metric: Metric,
        max: f32,
        count: usize,
        rows: impl Iterator<Item = R>,
    ) -> Self {
        // Step from the largest value (a high quantile instead was measured: more clamped
        // rows with loose bounds, 5x the exact evaluations on clustered bags).
        // Bags are non-negative histograms. A negative value would be clamped to code 0:
        // the exact per-row error term keeps the bound valid whatever the clamp did.
        let scale = if max > 0.0 { max / 255.0 } else { 1.0 };
        let mut codes = huge_pages::buffer(count.saturating_mul(dim));
        let mut err = Vec::with_capacity(count);
        let mut deq = vec![0f32; dim];
        for row in rows {
            let row = row.as_ref();
            for (j, &v) in row.iter().enumerate() {
                let c = (v / scale).round().clamp(0.0, 255.0) as u8;
                codes.push(c);
                deq[j] = c as f32 * scale;
            }
            err.push(rounding_error(metric, row, &deq[..row.len()]));
        }
        let err_max = err.iter().fold(0f32, |m, &e| m.max(e));
        Quantised {
            scale,
            codes,
            err,
            err_max,
        }
    }

    /// A query's codes on this step, and its own quantisation error.
    pub(crate) fn query(&self, metric: Metric, q: &[f32]) -> (Vec<u8>, f32) {
        let qc: Vec<u8> = q
            .iter()
            .map(|&v| (v / self.scale).round().clamp(0.0, 255.0) as u8)
            .collect();
        let qdeq: Vec<f32> = qc.iter().map(|&c| c as f32 * self.scale).collect();
        let qerr = rounding_error(metric, q, &qdeq);
        (qc, qerr)
    }

    /// [`Quantised::to_real`] of every code distance of `codes`, into `out` (same length).
    pub(crate) fn to_reals(&self, metric: Metric, codes: &[u32], out: &mut [f32]) {
        let s = self.scale;
        match metric {
            Metric::L1 => out
                .iter_mut()
                .zip(codes)
                .for_each(|(o, &c)| *o = c as f32 * s),
            Metric::L2 => out
                .iter_mut()
                .zip(codes)
                .for_each(|(o, &c)| *o = (c as f32).sqrt() * s),
        }
    }

    /// An integer pre-filter: a row can pass `lower <= thresh` only if its code distance
    /// to a query of error `qerr` is at most this (computed with the largest row error;
    /// +1 absorbs rounding), so a larger one is skipped without its real distance.
    pub(crate) fn code_cut(&self, metric: Metric, thresh: f32, qerr: f32) -> u32 {
        let real = (thresh + BOUND_ABS_SLACK) / (1.0 - BOUND_REL_SLACK) + self.err_max + qerr;
        let c = match metric {
            Metric::L1 => real as f64 / self.scale as f64,
            Metric::L2 => (real as f64 / self.scale as f64).powi(2),
        };
        if c.is_finite() && c < u32::MAX as f64 - 2.0 {
            c as u32 + 1
        } else {
            u32::MAX
        }
    }

    /// A code distance in real units: L1 = s·Σ|Δc|, L2 = s·√ΣΔc². The exact distance of
    /// row x to query q lies within `err[x] + qerr` of it.
    #[inline]
    pub(crate) fn to_real(&self, metric: Metric, c: u32) -> f32 {
        match metric {
            Metric::L1 => c as f32 * self.scale,
            Metric::L2 => (c as f32).sqrt() * self.scale,
        }
    }
}

/// The largest |value| of `data` (0 for none): the quantisation step's reference.
pub(crate) fn largest(data: &[f32]) -> f32 {
    data.iter().fold(0f32, |m, &v| m.max(v.abs()))
}

/// Integer distance between a code row and the query's codes: Σ|a−b| (L1) or Σ(a−b)² (L2).
#[inline(always)]
fn code_dist_body(metric: Metric, q: &[u8], rows: &[u8], dim: usize, out: &mut [u32]) {
    match metric {
        Metric::L1 if dim < 4096 => {
            // 16 u16 lanes (no overflow below 4096 dims: 255 × 4096/16 < 65536).
            for (o, r) in out.iter_mut().zip(rows.chunks_exact(dim)) {
                let mut acc = [0u16; 16];
                let cq = q.chunks_exact(16);
                let cr = r.chunks_exact(16);
                let (tq, tr) = (cq.remainder(), cr.remainder());
                for (a, b) in cq.zip(cr) {
                    for l in 0..16 {
                        acc[l] += a[l].abs_diff(b[l]) as u16;
                    }
                }
                let mut s: u32 = acc.iter().map(|&x| x as u32).sum();
                for (a, b) in tq.iter().zip(tr) {
                    s += a.abs_diff(*b) as u32;
                }
                *o = s;
            }
        }
        Metric::L1 => {
            for (o, r) in out.iter_mut().zip(rows.chunks_exact(dim)) {
                let mut s = 0u32;
                for (a, b) in q.iter().zip(r) {
                    s += a.abs_diff(*b) as u32;
                }
                *o = s;
            }
        }
        Metric::L2 => {
            for (o, r) in out.iter_mut().zip(rows.chunks_exact(dim)) {
                let mut s = 0u32;
                for (a, b) in q.iter().zip(r) {
                    let d = a.abs_diff(*b) as u32;
                    s += d * d;
                }
                *o = s;
            }
        }
    }
}

/// [`code_dist_body`] with AVX2 instructions LLVM does not find on its own: |a − b| of 32
/// codes at once by two saturating subtractions, then `psadbw` sums them (L1) or `pmaddwd`
/// squares and pairs them into 32-bit lanes (L2). Integer arithmetic, so the sums are the
/// body's exactly (`avx2_code_distances_are_the_scalar_ones`); the open-query search scans
/// 9M codes per million shapes with it (README, search times).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn code_dist_avx2(metric: Metric, q: &[u8], rows: &[u8], dim: usize, out: &mut [u32]) {
    // 32-bit lanes hold at most 2·255²·dim/16: no overflow below 2^16 dimensions.
    if q.len() != dim || dim == 0 || dim >= 1 << 16 {
        return code_dist_body(metric, q, rows, dim, out);
    }
    match metric {
        // 32 codes per `vpsadbw`: the many-query kernel with one query.
        Metric::L1 => {
            l1_many_avx2::<1>([q], rows, dim, out.len(), out);
        }
        Metric::L2 => l2_avx2(q, rows, dim, out),
    }
}

/// How far ahead of the row being summed the code kernels prefetch: the scan of a million
/// shapes' views went from 38 to 28 ms with it (1024 of 512–4096 bytes, measured on the
/// 2-core machine: the hardware prefetcher alone left the loads waiting).
const PREFETCH_AHEAD: usize = 1024;

/// Prefetches the `bytes` bytes `PREFETCH_AHEAD` past `at`, a line at a time (a pointer
/// past the end of the codes is only a hint, never read). A macro: the AVX2 kernels that
/// use it cannot inline a function.
#[cfg(target_arch = "x86_64")]
macro_rules! prefetch_ahead {
    ($at:expr, $bytes:expr) => {{
        let ahead = ($at).wrapping_add(PREFETCH_AHEAD);
        let mut o = 0;
        while o < $bytes {
            _mm_prefetch::<_MM_HINT_T0>(ahead.wrapping_add(o) as *const i8);
            o += 64;
        }
    }};
}

/// Σ(a − b)² of `q` against each row of `rows`, into `out` (one per row), for
/// 0 < dim = q.len() < 2^16. The index's default 48 dimensions (one 32-code and one
/// 16-code load per row) get their own copy with the loop counts known: 44 → 38 ms over
/// 9M random rows against the generic loops, before the prefetch (a scratch timing).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn l2_avx2(q: &[u8], rows: &[u8], dim: usize, out: &mut [u32]) {
    match dim {
        48 => l2_avx2_dims::<1, 1>(q, rows, dim, out),
        _ => l2_avx2_dims::<0, 0>(q, rows, dim, out),
    }
}

/// [`l2_avx2`] with `W` 32-code and `H` (0 or 1) 16-code loads per row, or both from `dim`
/// when they are 0. Eight rows at a time, so that one `vphaddd` tree sums their eight
/// accumulators together: summing each row's lanes alone cost as much as its squares.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn l2_avx2_dims<const W: usize, const H: usize>(
    q: &[u8],
    rows: &[u8],
    dim: usize,
    out: &mut [u32],
) {
    use std::arch::x86_64::*;
    let (wide, half) = if W + H > 0 {
        (W, H)
    } else {
        (dim / 32, (dim % 32) / 16)
    };
    let tail = 32 * wide + 16 * half;
    let zero = _mm256_setzero_si256();
    // The squared differences of one row's codes, summed in 8 lanes of 32 bits (a macro:
    // a closure is not inlined into this AVX2 function and returned its vector by memory).
    // SAFETY (all loads): offsets + width ≤ dim = q.len() = row.len(); unaligned.
    macro_rules! squares {
        ($row:expr) => {{
            let row: &[u8] = $row;
            let mut acc = zero;
            for w in 0..wide {
                let a = _mm256_loadu_si256(q.as_ptr().add(32 * w) as *const __m256i);
                let b = _mm256_loadu_si256(row.as_ptr().add(32 * w) as *const __m256i);
                let d = _mm256_or_si256(_mm256_subs_epu8(a, b), _mm256_subs_epu8(b, a));
                let (lo, hi) = (_mm256_unpacklo_epi8(d, zero), _mm256_unpackhi_epi8(d, zero));
                let s = _mm256_add_epi32(_mm256_madd_epi16(lo, lo), _mm256_madd_epi16(hi, hi));
                acc = _mm256_add_epi32(acc, s);
            }
            if half == 1 {
                let a = _mm_loadu_si128(q.as_ptr().add(32 * wide) as *const __m128i);
                let b = _mm_loadu_si128(row.as_ptr().add(32 * wide) as *const __m128i);
                let d = _mm_or_si128(_mm_subs_epu8(a, b), _mm_subs_epu8(b, a));
                let w = _mm256_cvtepu8_epi16(d);
                acc = _mm256_add_epi32(acc, _mm256_madd_epi16(w, w));
            }
            acc
        }};
    }
    let tail_of = |row: &[u8]| {
        (tail..dim)
            .map(|j| {
                let d = q[j].abs_diff(row[j]) as u32;
                d * d
            })
            .sum::<u32>()
    };
    let n = out.len().min(rows.len() / dim);
    let mut r = 0;
    while r + 8 <= n {
        let row = |i: usize| &rows[(r + i) * dim..(r + i + 1) * dim];
        prefetch_ahead!(rows.as_ptr().wrapping_add(r * dim), 8 * dim);
        let acc = [
            squares!(row(0)),
            squares!(row(1)),
            squares!(row(2)),
            squares!(row(3)),
            squares!(row(4)),
            squares!(row(5)),
            squares!(row(6)),
            squares!(row(7)),
        ];
        // Lane i of the result is the sum of acc[i]'s eight lanes.
        let h01 = _mm256_hadd_epi32(acc[0], acc[1]);
        let h23 = _mm256_hadd_epi32(acc[2], acc[3]);
        let h45 = _mm256_hadd_epi32(acc[4], acc[5]);
        let h67 = _mm256_hadd_epi32(acc[6], acc[7]);
        let (h03, h47) = (_mm256_hadd_epi32(h01, h23), _mm256_hadd_epi32(h45, h67));
        let sums = _mm256_add_epi32(
            _mm256_permute2x128_si256::<0x20>(h03, h47),
            _mm256_permute2x128_si256::<0x31>(h03, h47),
        );
        let mut s = [0u32; 8];
        _mm256_storeu_si256(s.as_mut_ptr() as *mut __m256i, sums);
        for (i, o) in out[r..r + 8].iter_mut().enumerate() {
            *o = s[i] + tail_of(row(i));
        }
        r += 8;
    }
    for (i, o) in out.iter_mut().enumerate().take(n).skip(r) {
        let row = &rows[i * dim..(i + 1) * dim];
        let acc = squares!(row);
        let s = _mm_add_epi32(
            _mm256_castsi256_si128(acc),
            _mm256_extracti128_si256::<1>(acc),
        );
        let s = _mm_add_epi32(s, _mm_shuffle_epi32::<0b01_00_11_10>(s));
        let s = _mm_add_epi32(s, _mm_shuffle_epi32::<0b10_11_00_01>(s));
        *o = _mm_cvtsi128_si32(s) as u32 + tail_of(row);
    }
}

/// L1 code distances of several queries to the same rows, by query: `out[c * n + r]` for
/// query c and row r of the `n` rows. With AVX2 each row is loaded once for up to four
/// queries (a query in pieces scans every shape's whole bag and views, [`crate::groups`]);
/// else [`code_distances`] per query. Integer sums, so equal to [`code_dist_body`]'s.
pub(crate) fn l1_code_distances_many(qs: &[&[u8]], rows: &[u8], dim: usize, out: &mut [u32]) {
    let n = rows.len() / dim.max(1);
    assert!(out.len() >= qs.len() * n, "one output row per query");
    #[cfg(target_arch = "x86_64")]
    if has_avx2() && dim > 0 && dim < 1 << 16 && qs.iter().all(|q| q.len() == dim) {
        let mut c = 0;
        while c < qs.len() {
            let out = &mut out[c * n..];
            // SAFETY: the CPU supports AVX2 (checked above); every query is `dim` long.
            c += unsafe {
                match qs.len() - c {
                    1 => l1_many_avx2::<1>([qs[c]], rows, dim, n, out),
                    2 => l1_many_avx2::<2>([qs[c], qs[c + 1]], rows, dim, n, out),
                    3 => l1_many_avx2::<3>([qs[c], qs[c + 1], qs[c + 2]], rows, dim, n, out),
                    _ => l1_many_avx2::<4>(
                        [qs[c], qs[c + 1], qs[c + 2], qs[c + 3]],
                        rows,
                        dim,
                        n,
                        out,
                    ),
                }
            };
        }
        return;
    }
    for (c, q) in qs.iter().enumerate() {
        code_distances(Metric::L1, q, rows, dim, &mut out[c * n..(c + 1) * n]);
    }
}

/// [`l1_code_distances_many`] for `N` queries of length `dim` (0 < dim < 2^16): `out[c * n
/// + r]`. Returns `N`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn l1_many_avx2<const N: usize>(
    qs: [&[u8]; N],
    rows: &[u8],
    dim: usize,
    n: usize,
    out: &mut [u32],
) -> usize {
    use std::arch::x86_64::*;
    let wide = dim / 32;
    let half = (dim % 32) / 16;
    let tail = 32 * wide + 16 * half;
    // SAFETY (all loads below): offsets + width ≤ dim = q.len() = row.len(); unaligned.
    for (r, row) in rows.chunks_exact(dim).enumerate().take(n) {
        prefetch_ahead!(row.as_ptr(), dim);
        let mut acc = [_mm256_setzero_si256(); N];
        for w in 0..wide {
            let b = _mm256_loadu_si256(row.as_ptr().add(32 * w) as *const __m256i);
            for c in 0..N {
                let a = _mm256_loadu_si256(qs[c].as_ptr().add(32 * w) as *const __m256i);
                acc[c] = _mm256_add_epi64(acc[c], _mm256_sad_epu8(a, b));
            }
        }
        let b = if half == 1 {
            _mm_loadu_si128(row.as_ptr().add(32 * wide) as *const __m128i)
        } else {
            _mm_setzero_si128()
        };
        for c in 0..N {
            let mut s = _mm_add_epi64(
                _mm256_castsi256_si128(acc[c]),
                _mm256_extracti128_si256::<1>(acc[c]),
            );
            if half == 1 {
                let a = _mm_loadu_si128(qs[c].as_ptr().add(32 * wide) as *const __m128i);
                s = _mm_add_epi64(s, _mm_sad_epu8(a, b));
            }
            let mut total = (_mm_cvtsi128_si64(s) + _mm_extract_epi64::<1>(s)) as u32;
            for j in tail..dim {
                total += qs[c][j].abs_diff(row[j]) as u32;
            }
            *out.get_unchecked_mut(c * n + r) = total;
        }
    }
    N
}

/// [`code_dist_body`], by the AVX2 kernel when the CPU has it.
pub(crate) fn code_distances(metric: Metric, q: &[u8], rows: &[u8], dim: usize, out: &mut [u32]) {
    #[cfg(target_arch = "x86_64")]
    if has_avx2() {
        // SAFETY: the CPU supports AVX2 (checked above); the body is safe code.
        unsafe { code_dist_avx2(metric, q, rows, dim, out) };
        return;
    }
    code_dist_body(metric, q, rows, dim, out)
}

// ---------------------------------------------------------------------------------------
// The engine.

/// Counters of one query: how much work the bound saved.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct SearchStats {
    /// Bags whose exact distance was computed.
    pub exact_evaluations: usize,
    /// Tree rounds (Tree strategy) — 0 otherwise.
    pub rounds: usize,
}

/// An exact k-nearest-bag search structure: the bags, plus the tree and the quantised
/// codes when built. Immutable once built; `Send + Sync`, shareable across threads.
pub struct Engine {
    bags: BagMatrix,
    metric: Metric,
    strategy: Strategy,
    tree: Option<ReducedTree>,
    quant: Option<Quantised>,
}

impl std::fmt::Debug for Engine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Engine")
            .field("rows", &self.bags.rows())
            .field("dim", &self.bags.dim())
            .field("metric", &self.metric)
            .field("strategy", &self.strategy)
            .finish()
    }
}

/// Rows per scan block: distances are computed into a stack buffer, then selected.
const BLOCK: usize = 256;

impl Engine {
    /// Builds the structures `strategy` needs (the scan needs none; the tree costs a PCA and
    /// a kiddo build; the quantised scan one pass over the bags).
    pub fn build(bags: BagMatrix, metric: Metric, strategy: Strategy) -> Self {
        let tree =
            (strategy == Strategy::Tree && bags.rows() > 0).then(|| ReducedTree::build(&bags));
        let quant = (strategy == Strategy::Quantised).then(|| Quantised::build(&bags, metric));
        Engine {
            bags,
            metric,
            strategy,
            tree,
            quant,
        }
    }

    /// The bags searched.
    pub fn bags(&self) -> &BagMatrix {
        &self.bags
    }
    /// The exact metric.
    pub fn metric(&self) -> Metric {
        self.metric
    }
    /// The strategy used by [`Engine::search`].
    pub fn strategy(&self) -> Strategy {
        self.strategy
    }

    fn check_query(&self, q: &[f32]) -> Result<(), EngineError> {
        check_query_bag(q, self.bags.dim())
    }

    /// The k nearest bags to `q` by the engine's strategy, skipping rows for which
    /// `exclude(row)` is true. Sorted by (distance, key).
    pub fn search(
        &self,
        q: &[f32],
        k: usize,
        exclude: &dyn Fn(u32) -> bool,
    ) -> Result<(Vec<Neighbour>, SearchStats), EngineError> {
        self.check_query(q)?;
        // No more hits than rows: a huge k must not size the top-k lists.
        let k = k.min(self.bags.rows());
        Ok(match self.strategy {
            Strategy::Scan => self.scan(q, k, exclude),
            Strategy::Tree => self.tree_search(q, k, exclude),
            Strategy::Quantised => self.quantised(q, k, exclude),
        })
    }

    /// The reference: exact scan over every bag.
    pub fn search_scan(
        &self,
        q: &[f32],
        k: usize,
        exclude: &dyn Fn(u32) -> bool,
    ) -> Result<Vec<Neighbour>, EngineError> {
        self.check_query(q)?;
        Ok(self.scan(q, k.min(self.bags.rows()), exclude).0)
    }

    fn scan(
        &self,
        q: &[f32],
        k: usize,
        exclude: &dyn Fn(u32) -> bool,
    ) -> (Vec<Neighbour>, SearchStats) {
        let dim = self.bags.dim();
        let mut top = TopK::new(k);
        let mut buf = [0f32; BLOCK];
        let data = self.bags.data();
        for (b, block) in data.chunks(BLOCK * dim).enumerate() {
            let rows = block.len() / dim;
            scan_distances(self.metric, q, block, dim, &mut buf[..rows]);
            let base = b * BLOCK;
            let mut worst = top.worst();
            for (i, &d) in buf[..rows].iter().enumerate() {
                if d <= worst {
                    let row = (base + i) as u32;
                    if exclude(row) {
                        continue;
                    }
                    top.offer(Neighbour {
                        row,
                        key: self.bags.key(row as usize),
                        distance: d,
                    });
                    worst = top.worst();
                }
            }
        }
        let stats = SearchStats {
            exact_evaluations: self.bags.rows(),
            rounds: 0,
        };
        (top.items, stats)
    }

    fn exact_row(&self, q: &[f32], row: usize) -> f32 {
        exact_distance(self.metric, q, self.bags.row(row))
    }

    fn tree_search(
        &self,
        q: &[f32],
        k: usize,
        exclude: &dyn Fn(u32) -> bool,
    ) -> (Vec<Neighbour>, SearchStats) {
        let n = self.bags.rows();
        let Some(tree) = &self.tree else {
            return self.scan(q, k, exclude);
        };
        if k == 0 || n == 0 {
            return (Vec::new(), SearchStats::default());
        }
        let pq = project(&tree.proj, self.bags.dim(), q);
        let mut m = (8 * k).max(64).min(n);
        let mut stats = SearchStats::default();
        loop {
            stats.rounds += 1;
            let cands = tree
                .tree
                .query(&pq)
                .nearest_n::<SquaredEuclidean<f32>>(NonZeroUsize::new(m).expect("m ≥ 1"))
                .execute();
            let mut top = TopK::new(k);
            let mut max_lb_sq = 0f32;
            for c in &cands {
                max_lb_sq = max_lb_sq.max(c.distance);
                if exclude(c.item) {
                    continue;
                }
                stats.exact_evaluations += 1;
                let d = self.exact_row(q, c.item as usize);
                top.offer(Neighbour {
                    row: c.item,
                    key: self.bags.key(c.item as usize),
                    distance: d,
                });
            }
            if m >= n {
                return (top.items, stats);
            }
            // Every bag not returned has reduced distance ≥ lb ≥ (its exact distance's bound).
            let lb = max_lb_sq.max(0.0).sqrt();
            let safe_lb = lb * (1.0 - BOUND_REL_SLACK) - BOUND_ABS_SLACK;
            if top.full() && top.worst() < safe_lb {
                return (top.items, stats);
            }
            m = (m * 4).min(n);
        }
    }

    fn quantised(
        &self,
        q: &[f32],
        k: usize,
        exclude: &dyn Fn(u32) -> bool,
    ) -> (Vec<Neighbour>, SearchStats) {
        let Some(qz) = &self.quant else {
            return self.scan(q, k, exclude);
        };
        let dim = self.bags.dim();
        let n = self.bags.rows();
        let mut stats = SearchStats::default();
        if k == 0 || n == 0 {
            return (Vec::new(), stats);
        }
        // Query codes and the query's own quantisation error.
        let (qc, qerr) = qz.query(self.metric, q);
        // Approximate distance in real units. The bounds: exact ∈ [approx − e_x − e_q,
        // approx + e_x + e_q]; a small relative slack covers the f32 rounding of these few
        // operations.
        let to_real = |c: u32| qz.to_real(self.metric, c);
        // Pass 1: running k-th smallest upper bound; keep candidates whose lower bound ≤ it.
        // A k-sized max-structure of upper bounds (sorted small vec).
        let mut ub_top = UpperBounds::new(k);
        let mut cands: Vec<(f32, u32)> = Vec::new(); // (lower bound, row)
        let mut buf = [0u32; BLOCK];
        let mut thresh = f32::INFINITY;
        let metric = self.metric;
        let code_cut = |thresh: f32| qz.code_cut(metric, thresh, qerr);
        let mut ccut = u32::MAX;
        for (b, block) in qz.codes.chunks(BLOCK * dim).enumerate() {
            let rows = block.len() / dim;
            code_distances(self.metric, &qc, block, dim, &mut buf[..rows]);
            let base = b * BLOCK;
            for (i, &c) in buf[..rows].iter().enumerate() {
                if c > ccut {
                    continue;
                }
                let row = base + i;
                let approx = to_real(c);
                let e = qz.err[row] + qerr;
                let lower = (approx - e) * (1.0 - BOUND_REL_SLACK) - BOUND_ABS_SLACK;
                if lower > thresh {
                    continue;
                }
                if exclude(row as u32) {
                    continue;
                }
                let upper = (approx + e) * (1.0 + BOUND_REL_SLACK) + BOUND_ABS_SLACK;
                cands.push((lower, row as u32));
                if let Some(t) = ub_top.offer(upper) {
                    thresh = t;
                    ccut = code_cut(thresh);
                }
            }
        }
        // Pass 2: exact re-rank of survivors in increasing lower bound; stop once the lower
        // bound exceeds the exact k-th distance.
        cands.retain(|c| c.0 <= thresh);
        cands.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut top = TopK::new(k);
        for &(lower, row) in &cands {
            if top.full() && lower > top.worst() {
                break;
            }
            stats.exact_evaluations += 1;
            let d = self.exact_row(q, row as usize);
            top.offer(Neighbour {
                row,
                key: self.bags.key(row as usize),
                distance: d,
            });
        }
        (top.items, stats)
    }
}

/// Distance between a bag and its dequantised codes, in f64, inflated to absorb the f32
/// arithmetic of the bound: the same bound for stored rows and for the query.
fn rounding_error(metric: Metric, row: &[f32], deq: &[f32]) -> f32 {
    let diffs = row.iter().zip(deq).map(|(&a, &b)| a as f64 - b as f64);
    let e = match metric {
        Metric::L1 => diffs.map(f64::abs).sum::<f64>(),
        Metric::L2 => diffs.map(|d| d * d).sum::<f64>().sqrt(),
    };
    (e * (1.0 + 1e-4) + 1e-6) as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobi_recovers_a_diagonalisable_matrix() {
        // A = Q diag(5,2,1) Qᵀ with a rotation Q.
        let (c, s) = (0.6f64, 0.8f64);
        let q = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
        let d = [5.0, 2.0, 1.0];
        let mut a = vec![0f64; 9];
        for i in 0..3 {
            for j in 0..3 {
                a[i * 3 + j] = (0..3).map(|k| q[i][k] * d[k] * q[j][k]).sum();
            }
        }
        let (vals, vecs) = symmetric_eigen(a, 3);
        for (v, e) in vals.iter().zip(d) {
            assert!((v - e).abs() < 1e-12, "{vals:?}");
        }
        // First eigenvector ∥ first column of Q.
        let dotp: f64 = (0..3).map(|k| vecs[0][k] * q[k][0]).sum();
        assert!((dotp.abs() - 1.0).abs() < 1e-12);
    }

    /// Pseudo-random codes (xorshift), with the extremes 0 and 255 as well as the middle:
    /// they test the saturation and the squares.
    fn code_bytes(mut x: u64) -> impl FnMut() -> u8 {
        move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            match x % 8 {
                0 => 0,
                1 => 255,
                _ => (x >> 24) as u8,
            }
        }
    }

    #[test]
    fn many_queries_l1_code_distances_are_the_scalar_ones() {
        let mut byte = code_bytes(0x9e37_79b9_7f4a_7c15);
        for dim in [1, 15, 16, 17, 31, 32, 48, 63, 100] {
            for nq in [1, 2, 3, 4, 5, 9] {
                let qs: Vec<Vec<u8>> = (0..nq)
                    .map(|_| (0..dim).map(|_| byte()).collect())
                    .collect();
                let rows: Vec<u8> = (0..dim * 23).map(|_| byte()).collect();
                let refs: Vec<&[u8]> = qs.iter().map(|q| q.as_slice()).collect();
                let mut got = vec![0u32; nq * 23];
                l1_code_distances_many(&refs, &rows, dim, &mut got);
                for (c, q) in qs.iter().enumerate() {
                    let mut want = vec![0u32; 23];
                    code_dist_body(Metric::L1, q, &rows, dim, &mut want);
                    assert_eq!(
                        &got[c * 23..(c + 1) * 23],
                        &want[..],
                        "dim {dim}, {nq} queries"
                    );
                }
            }
        }
    }

    #[test]
    fn avx2_code_distances_are_the_scalar_ones() {
        if !has_avx2() {
            return;
        }
        let mut byte = code_bytes(0x2545_f491_4f6c_dd1d);
        for dim in [1, 15, 16, 17, 31, 32, 33, 48, 63, 64, 100, 257] {
            let q: Vec<u8> = (0..dim).map(|_| byte()).collect();
            let rows: Vec<u8> = (0..dim * 37).map(|_| byte()).collect();
            for metric in [Metric::L1, Metric::L2] {
                let mut want = vec![0u32; 37];
                let mut got = vec![0u32; 37];
                code_dist_body(metric, &q, &rows, dim, &mut want);
                // SAFETY: AVX2 is present (checked above).
                unsafe { code_dist_avx2(metric, &q, &rows, dim, &mut got) };
                assert_eq!(got, want, "{metric:?} dim {dim}");
            }
        }
    }

    #[test]
    fn topk_orders_by_distance_then_key() {
        let mut t = TopK::new(3);
        for (d, key) in [(0.5, 9), (0.1, 4), (0.5, 2), (0.3, 7), (0.5, 1), (0.9, 0)] {
            t.offer(Neighbour {
                row: key,
                key,
                distance: d,
            });
        }
        let got: Vec<(f32, u32)> = t.items.iter().map(|n| (n.distance, n.key)).collect();
        assert_eq!(got, vec![(0.1, 4), (0.3, 7), (0.5, 1)]);
    }

    #[test]
    fn bad_shapes_are_refused() {
        assert!(BagMatrix::new(0, vec![], vec![]).is_err());
        assert!(BagMatrix::new(3, vec![0.0; 4], vec![0]).is_err());
        assert!(BagMatrix::new(2, vec![0.0; 4], vec![0]).is_err());
        assert!(BagMatrix::new(2, vec![0.0, f32::NAN], vec![0]).is_err());
        let e = Engine::build(
            BagMatrix::with_row_keys(2, vec![0.5, 0.5]).unwrap(),
            Metric::L1,
            Strategy::Scan,
        );
        assert!(e.search(&[0.5], 1, &|_| false).is_err());
        assert!(e.search(&[0.5, f32::NAN], 1, &|_| false).is_err());
    }
}
