//! HKS and SI-HKS from eigenpairs, as dense matrix products.
//!
//! For one component with eigenvalues λ (k), eigenvectors Φ (n × k) and the τ grid
//! t_j = α^τ_j (N samples), everything is two products:
//!
//! ```text
//! P = Φ ∘ Φ                         n × k   (squared eigenvectors)
//! R = [ E | Λ E ],  E_ij = exp(-(λ_i - λ_min) t_j)      k × 2N
//! H = P · R                         n × 2N  (shifted HKS and its λ-weighted sum)
//! s(x, τ_j) = -ln α · t_j · (λ_min + H[x, N+j] / H[x, j])   analytic log-derivative
//! D = s · W,  W = Δτ [cos | -sin](2π b n / N)             N × 2B (kept bins only)
//! SI-HKS = |D|                      n × B
//! ```
//!
//! Factoring e^{-λ_min t} out of both sums (the shift by λ_min) keeps H away from
//! underflow at large t even for a spectrum without an exact zero mode; with the usual
//! zero mode λ_min = 0 and nothing changes. Zero modes are exactly 0 before exp
//! ([`crate::ComponentSpectrum::clamped_values`]). Rows are processed in blocks of
//! [`ROW_BLOCK`] so the temporaries stay small (≈ 0.4 MB per 400 τ samples).
//!
//! **Why the DC bin is skipped (default bins 1..=6).** The DC bin is Σ s Δτ =
//! log h(τ_max) − log h(τ_min), the total fall of log h across the window: the ratio of
//! the large-t plateau (1/area) to the small-t plateau Σ_{i<k} φ_i(x)², which is set by
//! the truncation k (local Weyl law: ≈ k / area) and by the local triangulation, not by
//! the geometry between. It is the largest entry (4.6 of [4.6, 3.6, 1.7, 0.7, 0.5, 0.2] at
//! cat vertex 0 in refpy's output), so with it the distances between descriptors would be
//! mostly about k: a component whose k is capped by its size, or a remeshed copy, would
//! sit far from the same shape with full k. Bins ≥ 1 only see how log h falls, which is
//! what the heat diffusion says about the shape. Measured on the cat's nine poses
//! (`tests/descriptor_invariance.rs`): pose difference / random-pair difference is
//! 0.06–0.24 with bins 1..=6 and 0.07–0.27 with bins 0..=5 — skipping DC separates
//! vertices slightly better, besides not encoding k.
//!
//! **Normalisation.** The analytic mode multiplies the DFT by Δτ (a Riemann sum of the
//! continuous Fourier transform), so its values do not depend on the τ step and are close
//! to the finite-difference mode's (refpy's), which sums per-step differences
//! d = Δτ · s + O(Δτ²).

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};
use serde::{Deserialize, Serialize};

use crate::spectrum::{ComponentSpectrum, ShapeSpectrum};
use crate::window::TauWindow;

/// Rows per block: the h, Σλh and s buffers (3 × 128 × ~400 doubles ≈ 1.2 MB) stay in
/// L2 (2 MB per core on the bench machine). Measured (SI-HKS alone, cat, horse, lion): 128
/// rows ~8% faster than 256 or 192, 96 and 144 the same as 128 within noise; 512 was ~30%
/// slower than 256 (memory-bound, not flop-bound).
pub const ROW_BLOCK: usize = 128;

/// How the τ-derivative of log h is taken.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Derivative {
    /// s = −ln α · t · Σ λ e^{−λt} φ² / Σ e^{−λt} φ², exact at every τ sample (default);
    /// the DFT is scaled by Δτ.
    #[default]
    Analytic,
    /// refpy's d = diff(log h) along τ (N − 1 samples), then |rfft(d)| unscaled: for
    /// comparing against the Python reference number for number.
    FiniteDifference,
}

/// The most τ samples a window may have ([`SiHksParams::check`]): the windows chosen for
/// libraries have 150–500; `--tau-min -100000 --tau-max 100000 --tau-step 0.001` (2·10⁸)
/// once ran for ever.
pub const MAX_WINDOW_SAMPLES: usize = 100_000;

/// SI-HKS settings. Serialised into the index (the window is the library's).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SiHksParams {
    /// Base of the time grid t = α^τ (2, as the paper).
    pub alpha: f64,
    /// The τ grid. The default suits unit-size meshes across the promised 0.01×..100×
    /// ([`TauWindow::default`]); an index stores the one chosen for its library.
    pub window: TauWindow,
    /// First kept DFT bin (1: skip DC, see the module doc).
    pub first_bin: usize,
    /// Number of kept bins (6, as the paper): the descriptor dimension.
    pub bins: usize,
    /// Analytic derivative (default) or refpy's finite difference.
    pub derivative: Derivative,
    /// Measure time in units of each component's area: t = α^τ · A_c. Scaling a part by β
    /// multiplies λ by β⁻² and A_c by β², so its signal no longer moves along τ: the window
    /// can hug the informative band (≈ 28 τ instead of ≈ 56) and holds every shape at every
    /// scale. Off by default here (the paper's absolute time, which the descriptor tests
    /// check); an index turns it on ([`SiHksParams::area_normalised`]).
    #[serde(default)]
    pub area_normalised: bool,
}

impl Default for SiHksParams {
    fn default() -> Self {
        Self {
            alpha: 2.0,
            window: TauWindow::default(),
            first_bin: 1,
            bins: 6,
            derivative: Derivative::Analytic,
            area_normalised: false,
        }
    }
}

impl SiHksParams {
    /// Why these settings cannot describe a shape, if they cannot: the kept DFT bins
    /// `first_bin..first_bin + bins` must lie among the window's samples (a DFT of N
    /// samples has N bins; more would only repeat them, and the matrices behind them are
    /// N × 2·bins: `--bins 100000000000` once asked for a petabyte).
    pub fn check(&self) -> Result<(), String> {
        let n = self.window.len();
        if n < 2 {
            return Err(format!(
                "the τ window {:?} has fewer than two samples",
                self.window
            ));
        }
        if n > MAX_WINDOW_SAMPLES {
            return Err(format!(
                "the τ window {:?}..{:?} step {:?} has {n} samples, at most {MAX_WINDOW_SAMPLES}",
                self.window.min, self.window.max, self.window.step
            ));
        }
        match self.first_bin.checked_add(self.bins) {
            Some(end) if end <= n => Ok(()),
            _ => Err(format!(
                "SI-HKS bins {}..{} (first bin {}, {} bins) do not fit the τ window's {n} \
                 samples: keep first bin + bins at most {n}",
                self.first_bin,
                self.first_bin.saturating_add(self.bins),
                self.first_bin,
                self.bins
            )),
        }
    }

    /// Whether a shape's band has to lie inside the window: in absolute time only. In
    /// area-normalised time nothing moves along τ with scale and the window is a chosen
    /// sub-band ([`crate::area_normalised_window`]) that no rescale could move a band into,
    /// so every band counts as fitting and none is reported out of window.
    pub fn bands_must_fit(&self) -> bool {
        !self.area_normalised
    }

    /// Area-normalised time on [`TauWindow::AREA_NORMALISED`]: what an index uses.
    pub fn area_normalised() -> Self {
        Self {
            window: TauWindow::AREA_NORMALISED,
            area_normalised: true,
            ..Self::default()
        }
    }

    /// The factor from τ's time α^τ to a component's absolute time: its area when
    /// [`SiHksParams::area_normalised`], else 1.
    pub fn time_unit(&self, c: &ComponentSpectrum) -> f64 {
        if self.area_normalised && c.area > 0.0 && c.area.is_finite() {
            c.area
        } else {
            1.0
        }
    }
}

/// Plain HKS settings: the times t at which h(x, t) is evaluated.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HksParams {
    /// Diffusion times (any order; one output column each).
    pub times: Vec<f64>,
}

impl HksParams {
    /// `count` times log-spaced over the window (t = α^τ): the same times SI-HKS samples,
    /// thinned, so the two can be compared.
    pub fn log_spaced(window: &TauWindow, alpha: f64, count: usize) -> Self {
        let count = count.max(1);
        let times = (0..count)
            .map(|i| {
                let f = if count == 1 {
                    0.5
                } else {
                    i as f64 / (count - 1) as f64
                };
                alpha.powf(window.min + f * (window.max - window.min))
            })
            .collect();
        Self { times }
    }
}

/// Per-vertex descriptors of a mesh.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Descriptors {
    /// Numbers per vertex.
    pub dim: usize,
    /// Row-major `n × dim`.
    pub values: Vec<f32>,
    /// Lumped area per vertex (bag weights).
    pub vertex_area: Vec<f64>,
    /// Component index per vertex (into `ShapeSpectrum::components`).
    pub component: Vec<u32>,
    /// False for vertices of components too small to describe (their row is all zero):
    /// leave them out of bags and statistics.
    pub valid: Vec<bool>,
}

impl Descriptors {
    /// Descriptor of vertex `v`.
    pub fn row(&self, v: usize) -> &[f32] {
        &self.values[v * self.dim..(v + 1) * self.dim]
    }

    /// Number of vertices.
    pub fn len(&self) -> usize {
        self.vertex_area.len()
    }

    /// True for a mesh without vertices.
    pub fn is_empty(&self) -> bool {
        self.vertex_area.is_empty()
    }

    /// Mean over vertices of ‖a_v − b_v‖ / ‖a_v‖ (refpy's `rel_diff`): rows of `self`
    /// with norm ≤ `1e-12`, and invalid rows, are left out; NaN when no row is left or the
    /// shapes differ in size.
    pub fn mean_relative_difference(&self, other: &Descriptors) -> f64 {
        if self.len() != other.len() || self.dim != other.dim {
            return f64::NAN;
        }
        let (mut sum, mut count) = (0.0, 0usize);
        for v in 0..self.len() {
            if !self.valid[v] || !other.valid[v] {
                continue;
            }
            let (a, b) = (self.row(v), other.row(v));
            let den: f64 = a.iter().map(|&x| (x as f64).powi(2)).sum::<f64>().sqrt();
            if den <= 1e-12 {
                continue;
            }
            let num: f64 = a
                .iter()
                .zip(b)
                .map(|(&x, &y)| (x as f64 - y as f64).powi(2))
                .sum::<f64>()
                .sqrt();
            sum += num / den;
            count += 1;
        }
        if count == 0 {
            f64::NAN
        } else {
            sum / count as f64
        }
    }
}

pub(crate) fn empty_descriptors(s: &ShapeSpectrum, dim: usize) -> Descriptors {
    let component = s.vertex_component();
    let mut valid = vec![false; s.n_vertices];
    for c in &s.components {
        if !c.too_small && c.k() > 0 {
            for &v in &c.vertices {
                valid[v as usize] = true;
            }
        }
    }
    Descriptors {
        dim,
        values: vec![0.0; s.n_vertices * dim],
        vertex_area: s.vertex_area.clone(),
        component,
        valid,
    }
}

/// Φ of a component as a faer view.
fn phi(c: &ComponentSpectrum) -> MatRef<'_, f64> {
    MatRef::from_column_major_slice(&c.vectors, c.vertices.len(), c.k())
}

/// P = Φ∘Φ for rows `r0..r1`.
fn squared_rows(phi: MatRef<'_, f64>, r0: usize, r1: usize) -> Mat<f64> {
    Mat::from_fn(r1 - r0, phi.ncols(), |i, j| {
        let x = phi[(r0 + i, j)];
        x * x
    })
}

/// Plain HKS h(x, t) = Σ_i e^{−λ_i t} φ_i(x)² at `params.times`, one product (Φ∘Φ)·E per
/// component. Zero modes are exactly 0. Not scale-invariant: scaling the shape by β gives
/// β^{-2} h(x, t/β²) — the comparison that shows what SI-HKS is for.
pub fn hks(s: &ShapeSpectrum, params: &HksParams) -> Descriptors {
    let dim = params.times.len();
    let mut out = empty_descriptors(s, dim);
    for c in &s.components {
        if c.too_small || c.k() == 0 || dim == 0 {
            continue;
        }
        let lam = c.clamped_values();
        let e = Mat::from_fn(c.k(), dim, |i, j| (-lam[i] * params.times[j]).exp());
        let phi = phi(c);
        let nc = c.vertices.len();
        for r0 in (0..nc).step_by(ROW_BLOCK) {
            let r1 = (r0 + ROW_BLOCK).min(nc);
            let p = squared_rows(phi, r0, r1);
            let mut h = Mat::<f64>::zeros(r1 - r0, dim);
            matmul(&mut h, Accum::Replace, &p, &e, 1.0, Par::Seq);
            for i in 0..r1 - r0 {
                let v = c.vertices[r0 + i] as usize;
                for j in 0..dim {
                    let x = h[(i, j)];
                    out.values[v * dim + j] = if x.is_finite() { x as f32 } else { 0.0 };
                }
            }
        }
    }
    out
}

/// Small-t regime: columns with (λ_max − λ_min)·t ≤ `TAYLOR_X` use the Taylor series of
/// e^{−λt} in the spectral moments M_p = Σ_i μ_i^p φ_i² (μ = λ/λ_max ≤ 1) instead of the
/// k-term sum, with as many terms as the column's x = λ_max·t needs for a truncation
/// x^T/T! ≤ `TAYLOR_TOL` (2 terms at x = 1e-7, 26 at x = 2). Cancellation is at most
/// e^{2x}·ε ≈ 5e-15 relative: f64 round-off level, at a few % of the cost of k terms.
const TAYLOR_X: f64 = 2.0;
const TAYLOR_TOL: f64 = 1e-19;
/// Large-t regime: a mode with (λ − λ_min)·t > `DECAYED` adds at most
/// DECAYED·e^{−DECAYED}·φ²/φ_min² ≈ 2e-16 (for φ²/φ_min² up to 100) to s, so each column
/// only multiplies the prefix of modes still alive.
const DECAYED: f64 = 40.0;
/// Columns per block (each block uses its last column's term count / first column's
/// live-mode count); adjacent blocks with the same count are then one product (on the cat
/// 13 products instead of 18 per row block, ~4% faster, same values).
const COL_BLOCK: usize = 16;

/// Series terms needed at x: the smallest T with x^T / T! ≤ `TAYLOR_TOL` (at least 1).
fn taylor_terms(x: f64) -> usize {
    let mut term = 1.0;
    let mut t = 0;
    while term > TAYLOR_TOL && t < 60 {
        t += 1;
        term *= x / t as f64;
    }
    t.max(1)
}

/// One block of columns of the product.
struct Block {
    c0: usize,
    width: usize,
    /// Taylor block: series terms (moments 0..=terms used); else live modes.
    rows: usize,
    taylor: bool,
    /// Weights, rows × width for h, then (analytic mode) rows × width for Σ Δλ e φ²: one
    /// product gives both, as columns `2·c0..` of [`Work::sums`] (h, then the numerator).
    rhs: Mat<f64>,
}

/// Precomputed per-component pieces of the SI-HKS products.
///
/// The one product `H = P · [E | ΛE]` of the module doc is computed in three regimes of
/// τ, because most of E is either ≈ 1 − λt (small t: all modes alive, the Taylor series
/// in a few spectral moments is exact to round-off) or ≈ 0 (large t: only the first few
/// modes are alive). Only the informative band in between needs all k modes. On the cat
/// (k = 100, 399 τ samples) SI-HKS went from 84 ms with the full product to 15–20 ms
/// (`benches/descriptor.rs`), with the same values to ~1e-14 (tests compare against the
/// plain sums). Then, with the same values bit for bit: buffers reused across row blocks
/// ([`Work`]), h and its numerator from one product per column block, the DFT weights
/// from one sine/cosine table, the division loop vectorised, 128-row blocks, `vzeroupper`
/// after faer's products and equal-count column blocks merged took it from 12–16 ms to
/// 7.1–7.2 ms (min of 40, single-threaded); SI-HKS / eigensolve over the 31 shared meshes
/// (`--repeat 3`, single-threaded) went from median 11.3–12.2% (worst 16.8–17.8%) to median
/// 6.6–7.2% (worst 9.2–11.4%, one noisy mesh; 8.7% with `--repeat 5`).
struct Kernel {
    /// t_j = α^τ_j.
    t: Vec<f64>,
    lam_min: f64,
    /// k × (max terms + 1): μ_i^p (empty without Taylor columns).
    powers: Mat<f64>,
    blocks: Vec<Block>,
    /// Block of each computed column.
    block_of: Vec<usize>,
    /// Signal length L × 2B DFT weights (cos | −sin).
    w: Mat<f64>,
    /// Also compute the numerator (analytic mode).
    need_num: bool,
    /// Columns computed: all, or (analytic mode, `skip_tail`) those before the tail where
    /// every non-zero mode has decayed (Δλ₁·t > `DECAYED`): there s = −ln α·t·λ_min for
    /// every vertex, exactly as far as f64 can tell, so its DFT is one shared vector.
    n_cols: usize,
    /// DFT of the tail columns (2B; zero when λ_min = 0, the usual case).
    tail_dft: Vec<f64>,
}

impl Kernel {
    fn new(
        c: &ComponentSpectrum,
        p: &SiHksParams,
        first_bin: usize,
        bins: usize,
        skip_tail: bool,
    ) -> Self {
        let taus = p.window.taus();
        let n_tau = taus.len();
        let unit = p.time_unit(c);
        let t: Vec<f64> = taus.iter().map(|&tau| p.alpha.powf(tau) * unit).collect();
        let lam = c.clamped_values();
        let k = lam.len();
        let lam_min = lam.iter().cloned().fold(f64::INFINITY, f64::min);
        let lam_min = if lam_min.is_finite() { lam_min } else { 0.0 };
        let d: Vec<f64> = lam.iter().map(|&l| l - lam_min).collect();
        let top = d.iter().cloned().fold(0.0, f64::max);
        let analytic = p.derivative == Derivative::Analytic;
        let scale = if top > 0.0 { top } else { 1.0 };
        // (−x)^q / q!
        let coef = |q: usize, x: f64| {
            let mut c = 1.0;
            for r in 1..=q {
                c *= -x / r as f64;
            }
            c
        };

        // t ascends with τ (α > 1), so the small-t columns are a prefix and the decayed
        // tail a suffix.
        let n_taylor = t.iter().take_while(|&&tj| top * tj <= TAYLOR_X).count();
        let d1 = d
            .iter()
            .cloned()
            .filter(|&x| x > 0.0)
            .fold(f64::INFINITY, f64::min);
        let n_cols = if skip_tail && analytic && d1.is_finite() {
            t.iter()
                .take_while(|&&tj| d1 * tj <= DECAYED)
                .count()
                .max(n_taylor)
        } else {
            n_tau
        };
        let rhs_cols = if analytic { 2 } else { 1 };
        let mut blocks: Vec<Block> = Vec::new();
        let mut max_terms = 0;
        let mut c0 = 0;
        while c0 < n_cols {
            let taylor = c0 < n_taylor;
            let end = if taylor { n_taylor } else { n_cols };
            let width = COL_BLOCK.min(end - c0);
            let block = if taylor {
                let terms = taylor_terms(top * t[c0 + width - 1]);
                max_terms = max_terms.max(terms);
                let rhs = Mat::from_fn(terms + 1, rhs_cols * width, |q, jj| {
                    let j = jj % width;
                    if jj < width {
                        if q < terms {
                            coef(q, top * t[c0 + j])
                        } else {
                            0.0
                        }
                    } else if q >= 1 {
                        scale * coef(q - 1, top * t[c0 + j])
                    } else {
                        0.0
                    }
                });
                Block {
                    c0,
                    width,
                    rows: terms + 1,
                    taylor,
                    rhs,
                }
            } else {
                let live = d
                    .iter()
                    .take_while(|&&di| di * t[c0] <= DECAYED)
                    .count()
                    .max(1);
                let den = Mat::from_fn(live, width, |i, j| (-d[i] * t[c0 + j]).exp());
                let rhs = Mat::from_fn(live, rhs_cols * width, |i, jj| {
                    if jj < width {
                        den[(i, jj)]
                    } else {
                        d[i] * den[(i, jj - width)]
                    }
                });
                Block {
                    c0,
                    width,
                    rows: live,
                    taylor,
                    rhs,
                }
            };
            // A block with the same rows as the previous one joins it: fewer, wider products.
            match blocks.last_mut() {
                Some(prev) if prev.taylor == block.taylor && prev.rows == block.rows => {
                    let (wa, wb) = (prev.width, block.width);
                    let rhs = Mat::from_fn(block.rows, rhs_cols * (wa + wb), |i, jj| {
                        let (part, j) = (jj / (wa + wb), jj % (wa + wb));
                        if j < wa {
                            prev.rhs[(i, part * wa + j)]
                        } else {
                            block.rhs[(i, part * wb + j - wa)]
                        }
                    });
                    prev.width += wb;
                    prev.rhs = rhs;
                }
                _ => blocks.push(block),
            }
            c0 += width;
        }
        let powers = Mat::from_fn(k, if max_terms > 0 { max_terms + 1 } else { 0 }, |i, q| {
            (d[i] / scale).powi(q as i32)
        });

        let (len, dft_scale) = if analytic {
            (n_tau, p.window.step)
        } else {
            (n_tau.saturating_sub(1), 1.0)
        };
        // The angle 2π·m/L only takes L values (m = bin·n mod L): one sin and cos each.
        let period = len.max(1);
        let (cos, sin): (Vec<f64>, Vec<f64>) = (0..period)
            .map(|m| {
                let ang = 2.0 * std::f64::consts::PI * m as f64 / period as f64;
                (ang.cos(), ang.sin())
            })
            .unzip();
        let w = Mat::from_fn(len, 2 * bins, |n, b| {
            let (bin, im) = if b < bins {
                (b, false)
            } else {
                (b - bins, true)
            };
            let m = (first_bin + bin) * n % period;
            if im {
                -dft_scale * sin[m]
            } else {
                dft_scale * cos[m]
            }
        });
        let ln_a = p.alpha.ln();
        let tail_dft = (0..2 * bins)
            .map(|b| {
                (n_cols..n_tau)
                    .map(|j| -ln_a * t[j] * lam_min * w[(j, b)])
                    .sum()
            })
            .collect();
        let block_of = blocks
            .iter()
            .enumerate()
            .flat_map(|(i, b)| std::iter::repeat_n(i, b.width))
            .collect();
        Self {
            t,
            lam_min,
            powers,
            blocks,
            block_of,
            w,
            need_num: analytic,
            n_cols,
            tail_dft,
        }
    }

    /// Buffers for [`Kernel::sums`] and [`Kernel::signal`] on up to `rows` rows.
    fn work(&self, k: usize, rows: usize) -> Work {
        let sums_cols = self.blocks.iter().map(|b| b.rhs.ncols()).sum();
        let len = if self.need_num {
            self.n_cols
        } else {
            self.n_cols.saturating_sub(1)
        };
        Work {
            pm: Mat::zeros(rows, k),
            mom: Mat::zeros(rows, self.powers.ncols()),
            sums: Mat::zeros(rows, sums_cols),
            s: Mat::zeros(rows, len),
        }
    }

    /// Column of h(·, t_j) in [`Work::sums`] (the numerator, when computed, is `width`
    /// columns further).
    fn h_col(&self, blk: &Block) -> usize {
        if self.need_num {
            2 * blk.c0
        } else {
            blk.c0
        }
    }

    /// Fills `work.sums` for rows `r0..r1` (its first b = r1 − r0 rows): per block, h = Σ
    /// e^{−Δλ t} φ² and (analytic mode) num = Σ Δλ e^{−Δλ t} φ² (Δλ = λ − λ_min), one
    /// product for both.
    fn sums(&self, phi: MatRef<'_, f64>, r0: usize, r1: usize, work: &mut Work) {
        let b = r1 - r0;
        let k = phi.ncols();
        for j in 0..k {
            let src = &phi
                .col(j)
                .try_as_col_major()
                .expect("column-major Φ")
                .as_slice()[r0..r1];
            for (o, &x) in work.pm.col_as_slice_mut(j)[..b].iter_mut().zip(src) {
                *o = x * x;
            }
        }
        let pm = work.pm.as_ref().subrows(0, b);
        if self.powers.ncols() > 0 {
            matmul(
                work.mom.as_mut().subrows_mut(0, b),
                Accum::Replace,
                pm,
                &self.powers,
                1.0,
                Par::Seq,
            );
        }
        let mom = work.mom.as_ref().subrows(0, b);
        for blk in &self.blocks {
            let lhs = if blk.taylor {
                mom.subcols(0, blk.rows)
            } else {
                pm.subcols(0, blk.rows)
            };
            matmul(
                work.sums
                    .as_mut()
                    .submatrix_mut(0, self.h_col(blk), b, blk.rhs.ncols()),
                Accum::Replace,
                lhs,
                &blk.rhs,
                1.0,
                Par::Seq,
            );
        }
        heatseek_spectral::simd::zero_upper();
    }

    /// The signal whose |DFT| is SI-HKS, for rows `r0..r1` of the component, into the
    /// first b = r1 − r0 rows of `work.s`: the analytic log-derivative s (b × N) or refpy's
    /// diff(log h) (b × N−1). Also returns log h (b × N) when `want_logh`.
    fn signal(
        &self,
        phi: MatRef<'_, f64>,
        r0: usize,
        r1: usize,
        p: &SiHksParams,
        want_logh: bool,
        work: &mut Work,
    ) -> Option<Mat<f64>> {
        let b = r1 - r0;
        let n = self.n_cols;
        self.sums(phi, r0, r1, work);
        let Work { sums, s, .. } = work;
        let h_of = |j: usize| {
            let blk = &self.blocks[self.block_of[j]];
            self.h_col(blk) + (j - blk.c0)
        };
        let logh = |i: usize, j: usize| {
            let x = sums[(i, h_of(j))];
            let x = if x > 0.0 { x } else { f64::MIN_POSITIVE };
            x.ln() - self.lam_min * self.t[j]
        };
        let ln_a = p.alpha.ln();
        match p.derivative {
            Derivative::Analytic => heatseek_spectral::simd::dispatch(
                #[inline(always)]
                || {
                    for blk in &self.blocks {
                        let hc = self.h_col(blk);
                        for jj in 0..blk.width {
                            let j = blk.c0 + jj;
                            analytic_col(
                                &mut s.col_as_slice_mut(j)[..b],
                                &sums.col_as_slice(hc + jj)[..b],
                                &sums.col_as_slice(hc + blk.width + jj)[..b],
                                -ln_a * self.t[j],
                                self.lam_min,
                            );
                        }
                    }
                },
            ),
            Derivative::FiniteDifference => {
                for j in 0..n.saturating_sub(1) {
                    for i in 0..b {
                        let v = logh(i, j + 1) - logh(i, j);
                        s[(i, j)] = if v.is_finite() { v } else { 0.0 };
                    }
                }
            }
        }
        want_logh.then(|| Mat::from_fn(b, n, logh))
    }
}

/// One column of the analytic signal: s = f · (λ_min + num / h), non-finite → 0.
#[inline(always)]
fn analytic_col(s: &mut [f64], h: &[f64], num: &[f64], f: f64, lam_min: f64) {
    let n = s.len();
    let (h, num) = (&h[..n], &num[..n]);
    for i in 0..n {
        let v = f * (lam_min + num[i] / h[i]);
        s[i] = if v.is_finite() { v } else { 0.0 };
    }
}

/// Per-row-block buffers of [`Kernel::signal`], allocated once per component and reused
/// for every row block (only their first b rows are used on a short last block).
struct Work {
    /// b × k: P = Φ∘Φ.
    pm: Mat<f64>,
    /// b × (max terms + 1): the spectral moments.
    mom: Mat<f64>,
    /// b × (N or 2N): per column block, h then (analytic mode) the numerator.
    sums: Mat<f64>,
    /// b × signal length.
    s: Mat<f64>,
}

/// SI-HKS of every vertex: per component, the log-derivative of its HKS along τ, then the
/// modulus of its DFT at bins `first_bin..first_bin + bins`, all as matrix products (see
/// the module doc). Vertices of too-small components get zero rows and `valid = false`.
/// Never NaN: non-finite intermediate values become 0.
pub fn sihks(s: &ShapeSpectrum, params: &SiHksParams) -> Descriptors {
    let dim = params.bins;
    let mut out = empty_descriptors(s, dim);
    if dim == 0 || params.window.taus().len() < 2 {
        return out;
    }
    for c in &s.components {
        if c.too_small || c.k() == 0 {
            continue;
        }
        let kernel = Kernel::new(c, params, params.first_bin, dim, true);
        let len = kernel.w.nrows().min(kernel.n_cols);
        let w = kernel.w.as_ref().subrows(0, len);
        let phi = phi(c);
        let nc = c.vertices.len();
        let mut work = kernel.work(c.k(), ROW_BLOCK.min(nc));
        let mut f = Mat::<f64>::zeros(ROW_BLOCK.min(nc), 2 * dim);
        for r0 in (0..nc).step_by(ROW_BLOCK) {
            let r1 = (r0 + ROW_BLOCK).min(nc);
            let b = r1 - r0;
            kernel.signal(phi, r0, r1, params, false, &mut work);
            for (col, &x) in kernel.tail_dft.iter().enumerate() {
                f.col_as_slice_mut(col)[..b].fill(x);
            }
            matmul(
                f.as_mut().subrows_mut(0, b),
                Accum::Add,
                work.s.as_ref().submatrix(0, 0, b, len),
                w,
                1.0,
                Par::Seq,
            );
            heatseek_spectral::simd::zero_upper();
            for i in 0..b {
                let v = c.vertices[r0 + i] as usize;
                for j in 0..dim {
                    let m = f[(i, j)].hypot(f[(i, dim + j)]);
                    out.values[v * dim + j] = if m.is_finite() { m as f32 } else { 0.0 };
                }
            }
        }
    }
    out
}

/// Everything about one vertex's signature, for plots: log h, the log-derivative and the
/// |DFT| over many bins.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VertexCurves {
    /// The vertex.
    pub vertex: u32,
    /// τ samples of the window.
    pub taus: Vec<f64>,
    /// t = α^τ.
    pub times: Vec<f64>,
    /// h(x, t) (may underflow to 0 at large t only without a zero mode).
    pub hks: Vec<f64>,
    /// The signal transformed: analytic s(τ) (length N) or diff(log h) (N − 1).
    pub log_derivative: Vec<f64>,
    /// |DFT| at bins 0..`spectrum.len()` (same scaling as [`sihks`]).
    pub spectrum: Vec<f64>,
    /// Frequency of each bin in cycles per unit τ.
    pub frequencies: Vec<f64>,
}

/// The curves behind the SI-HKS of a few vertices (bins 0..`n_bins`); empty curves for
/// vertices out of range or in too-small components.
pub fn hks_curves(
    s: &ShapeSpectrum,
    params: &SiHksParams,
    vertices: &[u32],
    n_bins: usize,
) -> Vec<VertexCurves> {
    let comp_of = s.vertex_component();
    let taus = params.window.taus();
    let times: Vec<f64> = taus.iter().map(|&t| params.alpha.powf(t)).collect();
    vertices
        .iter()
        .map(|&v| {
            let mut vc = VertexCurves {
                vertex: v,
                taus: taus.clone(),
                times: times.clone(),
                hks: Vec::new(),
                log_derivative: Vec::new(),
                spectrum: Vec::new(),
                frequencies: Vec::new(),
            };
            let Some(&ci) = comp_of.get(v as usize) else {
                return vc;
            };
            let Some(c) = s.components.get(ci as usize) else {
                return vc;
            };
            if c.too_small || c.k() == 0 || taus.len() < 2 {
                return vc;
            }
            let row = c.vertices.binary_search(&v).unwrap_or(0);
            let kernel = Kernel::new(c, params, 0, n_bins, false);
            let mut work = kernel.work(c.k(), 1);
            let logh = kernel
                .signal(phi(c), row, row + 1, params, true, &mut work)
                .expect("requested");
            let sig = &work.s;
            let mut f = Mat::<f64>::zeros(1, 2 * n_bins);
            matmul(&mut f, Accum::Replace, &sig, &kernel.w, 1.0, Par::Seq);
            let len = sig.ncols();
            let span = len as f64 * params.window.step;
            vc.hks = (0..logh.ncols()).map(|j| logh[(0, j)].exp()).collect();
            vc.log_derivative = (0..len).map(|j| sig[(0, j)]).collect();
            vc.spectrum = (0..n_bins)
                .map(|b| f[(0, b)].hypot(f[(0, n_bins + b)]))
                .collect();
            vc.frequencies = (0..n_bins).map(|b| b as f64 / span).collect();
            vc
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spectrum::spectrum_from_eigenpairs;

    #[test]
    fn kept_bins_must_lie_among_the_window_samples() {
        let mut p = SiHksParams::default();
        let n = p.window.len();
        assert!(p.check().is_ok());
        p.bins = n - p.first_bin;
        assert!(
            p.check().is_ok(),
            "the last bin is the window's last sample"
        );
        p.bins += 1;
        let e = p.check().unwrap_err();
        assert!(e.contains(&format!("{n} samples")), "{e}");
        p.first_bin = usize::MAX;
        assert!(
            p.check().is_err(),
            "first bin + bins overflowing is refused too"
        );
        p = SiHksParams::default();
        p.window.step = 0.0;
        assert!(p.check().unwrap_err().contains("fewer than two samples"));
        p.window = TauWindow {
            min: -100_000.0,
            max: 100_000.0,
            step: 0.001,
        };
        assert!(p.check().unwrap_err().contains("at most 100000"));
    }

    /// A deterministic pseudo-random spectrum: a constant zero mode (λ0 given) and k−1
    /// modes with λ_i ≈ 4πi/area and values in [−1, 1]/√area.
    fn synthetic(n: usize, k: usize, lam0: f64, scale: f64) -> ShapeSpectrum {
        let mut state = 0x9e3779b97f4a7c15u64;
        let mut rnd = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let area = 2.0 * scale * scale;
        let mut values = vec![lam0];
        for i in 1..k {
            values.push((4.0 * std::f64::consts::PI * i as f64 / 2.0) * (1.0 + 0.3 * rnd().abs()));
        }
        values.sort_by(f64::total_cmp);
        for v in values.iter_mut().skip(1) {
            *v /= scale * scale;
        }
        let mut vectors = vec![1.0 / area.sqrt(); n];
        for _ in 1..k {
            for _ in 0..n {
                vectors.push(rnd() / scale);
            }
        }
        spectrum_from_eigenpairs(values, vectors, vec![area / n as f64; n])
    }

    fn naive_logh(s: &ShapeSpectrum, v: usize, t: f64) -> f64 {
        let c = &s.components[0];
        let lam = c.clamped_values();
        let n = c.vertices.len();
        let h: f64 = (0..c.k())
            .map(|i| (-lam[i] * t).exp() * c.vectors[i * n + v].powi(2))
            .sum();
        h.ln()
    }

    #[test]
    fn hks_is_the_sum_over_modes() {
        let s = synthetic(700, 30, 0.0, 1.0);
        let times = vec![1e-4, 1e-2, 0.1, 1.0, 10.0];
        let d = hks(
            &s,
            &HksParams {
                times: times.clone(),
            },
        );
        assert_eq!((d.len(), d.dim), (700, 5));
        for v in [0, 1, 511, 512, 699] {
            for (j, &t) in times.iter().enumerate() {
                let want = naive_logh(&s, v, t).exp();
                let got = d.row(v)[j] as f64;
                assert!(
                    (got - want).abs() <= 1e-6 * want,
                    "v {v} t {t}: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn analytic_log_derivative_is_the_derivative_of_log_h() {
        let s = synthetic(50, 20, 0.0, 1.0);
        let p = SiHksParams {
            window: TauWindow {
                min: -8.0,
                max: 4.0,
                step: 0.25,
            },
            ..Default::default()
        };
        let c = hks_curves(&s, &p, &[3, 40], 8);
        for vc in &c {
            for (j, &tau) in vc.taus.iter().enumerate() {
                let e = 1e-5;
                let num = (naive_logh(&s, vc.vertex as usize, 2f64.powf(tau + e))
                    - naive_logh(&s, vc.vertex as usize, 2f64.powf(tau - e)))
                    / (2.0 * e);
                let got = vc.log_derivative[j];
                assert!(
                    (got - num).abs() < 1e-6 * (1.0 + num.abs()),
                    "τ {tau}: {got} vs {num}"
                );
                let h = naive_logh(&s, vc.vertex as usize, vc.times[j]).exp();
                assert!((vc.hks[j] - h).abs() <= 1e-12 * h);
            }
        }
    }

    /// The finite-difference mode, by the book: log, diff, a plain DFT loop.
    #[test]
    fn finite_difference_mode_is_refpys_formula() {
        let s = synthetic(600, 25, 1e-13, 1.0);
        let w = TauWindow {
            min: -10.0,
            max: 3.0,
            step: 1.0 / 16.0,
        };
        let p = SiHksParams {
            window: w,
            first_bin: 0,
            bins: 6,
            derivative: Derivative::FiniteDifference,
            ..Default::default()
        };
        let d = sihks(&s, &p);
        let taus = w.taus();
        for v in [0usize, 77, 599] {
            let lh: Vec<f64> = taus
                .iter()
                .map(|&t| naive_logh(&s, v, 2f64.powf(t)))
                .collect();
            let dd: Vec<f64> = lh.windows(2).map(|x| x[1] - x[0]).collect();
            let m = dd.len();
            for b in 0..6 {
                let (mut re, mut im) = (0.0, 0.0);
                for (n, x) in dd.iter().enumerate() {
                    let a = 2.0 * std::f64::consts::PI * (b * n) as f64 / m as f64;
                    re += x * a.cos();
                    im -= x * a.sin();
                }
                let want = re.hypot(im);
                let got = d.row(v)[b] as f64;
                assert!(
                    (got - want).abs() <= 1e-5 * want.max(1e-3),
                    "v {v} bin {b}: {got} vs {want}"
                );
            }
        }
    }

    /// All three regimes (Taylor at small t, full product, truncated at large t) against
    /// the plain sums, to round-off.
    #[test]
    fn log_derivative_matches_the_plain_sums_in_every_regime() {
        let s = synthetic(300, 60, 0.0, 1.0);
        let p = SiHksParams {
            window: TauWindow {
                min: -20.0,
                max: 12.0,
                step: 0.125,
            },
            ..Default::default()
        };
        let c = &s.components[0];
        let lam = c.clamped_values();
        let n = c.vertices.len();
        for vc in hks_curves(&s, &p, &[0, 150, 299], 4) {
            let v = vc.vertex as usize;
            for (j, &t) in vc.times.iter().enumerate() {
                let (mut h, mut num) = (0.0, 0.0);
                for (i, &l) in lam.iter().enumerate() {
                    let e = (-l * t).exp() * c.vectors[i * n + v].powi(2);
                    h += e;
                    num += l * e;
                }
                let want = -(2f64.ln()) * t * num / h;
                let got = vc.log_derivative[j];
                assert!(
                    (got - want).abs() <= 1e-11 * (want.abs() + 1e-3),
                    "τ {}: {got} vs {want}",
                    vc.taus[j]
                );
                assert!(
                    (vc.hks[j] - h).abs() <= 1e-13 * h,
                    "τ {}: h {} vs {h}",
                    vc.taus[j],
                    vc.hks[j]
                );
            }
        }
    }

    /// sihks (tail columns skipped, their DFT shared) equals the plain |DFT|·Δτ of the full
    /// log-derivative, with and without an exact zero mode.
    #[test]
    fn analytic_sihks_is_the_dft_of_the_full_log_derivative() {
        for shift in [0.0, 3.0] {
            let mut s = synthetic(120, 30, 0.0, 1.0);
            for l in s.components[0].values.iter_mut() {
                *l += shift;
            }
            let p = SiHksParams {
                window: TauWindow {
                    min: -16.0,
                    max: 14.0,
                    step: 0.125,
                },
                ..Default::default()
            };
            let d = sihks(&s, &p);
            for vc in hks_curves(&s, &p, &[0, 60, 119], 8) {
                let m = vc.log_derivative.len();
                for b in 0..6 {
                    let (mut re, mut im) = (0.0, 0.0);
                    for (n, x) in vc.log_derivative.iter().enumerate() {
                        let a = 2.0 * std::f64::consts::PI * ((b + 1) * n) as f64 / m as f64;
                        re += x * a.cos() * p.window.step;
                        im -= x * a.sin() * p.window.step;
                    }
                    let want = re.hypot(im);
                    let got = d.row(vc.vertex as usize)[b] as f64;
                    assert!(
                        (got - want).abs() <= 1e-6 * want.max(1e-3),
                        "shift {shift} v {} bin {}: {got} vs {want}",
                        vc.vertex,
                        b + 1
                    );
                }
            }
        }
    }

    #[test]
    fn analytic_and_finite_difference_modes_agree_at_fine_steps() {
        let s = synthetic(100, 40, 0.0, 1.0);
        let w = TauWindow {
            min: -14.0,
            max: 6.0,
            step: 1.0 / 64.0,
        };
        let a = sihks(
            &s,
            &SiHksParams {
                window: w,
                ..Default::default()
            },
        );
        let f = sihks(
            &s,
            &SiHksParams {
                window: w,
                derivative: Derivative::FiniteDifference,
                ..Default::default()
            },
        );
        let r = a.mean_relative_difference(&f);
        assert!(r < 0.02, "analytic vs finite difference: {r}");
    }

    #[test]
    fn scaled_spectrum_gives_the_same_sihks_but_not_the_same_hks() {
        let w = TauWindow {
            min: -34.0,
            max: 16.0,
            step: 0.125,
        };
        let p = SiHksParams {
            window: w,
            ..Default::default()
        };
        let a = synthetic(200, 40, 0.0, 1.0);
        for beta in [0.01, 0.5, 11.0] {
            let b = synthetic(200, 40, 0.0, beta);
            let r = sihks(&a, &p).mean_relative_difference(&sihks(&b, &p));
            assert!(r < 1e-4, "β = {beta}: {r}");
            let hp = HksParams::log_spaced(
                &TauWindow {
                    min: -8.0,
                    max: 0.0,
                    step: 1.0,
                },
                2.0,
                8,
            );
            let rh = hks(&a, &hp).mean_relative_difference(&hks(&b, &hp));
            assert!(rh > 0.5, "β = {beta}: HKS changed only {rh}");
        }
    }

    #[test]
    fn zero_modes_are_exactly_zero() {
        let p = SiHksParams {
            window: TauWindow {
                min: -10.0,
                max: 25.0,
                step: 0.125,
            },
            ..Default::default()
        };
        let a = sihks(&synthetic(64, 20, 0.0, 1.0), &p);
        let b = sihks(&synthetic(64, 20, 3e-13, 1.0), &p);
        assert_eq!(a.values, b.values);
    }

    #[test]
    fn no_zero_mode_and_huge_times_stay_finite() {
        // λ_min = 40 at t up to 2^30: exp(−λt) underflows unless it is factored out.
        let mut s = synthetic(64, 20, 0.0, 1.0);
        for l in s.components[0].values.iter_mut() {
            *l += 40.0;
        }
        let p = SiHksParams {
            window: TauWindow {
                min: -6.0,
                max: 30.0,
                step: 0.25,
            },
            ..Default::default()
        };
        let d = sihks(&s, &p);
        assert!(d.values.iter().all(|x| x.is_finite()));
        let c = hks_curves(&s, &p, &[5], 4);
        // At large t the log-derivative is −ln2 · t · λ_min (the slowest mode alone).
        let last = *c[0].log_derivative.last().unwrap();
        let want = -(2f64.ln()) * 2f64.powi(30) * 40.0;
        assert!((last - want).abs() < 1e-9 * want.abs(), "{last} vs {want}");
    }

    #[test]
    fn too_small_components_are_zero_and_invalid() {
        let mut s = synthetic(64, 10, 0.0, 1.0);
        s.components[0].too_small = true;
        s.components[0].values.clear();
        s.components[0].vectors.clear();
        let d = sihks(&s, &SiHksParams::default());
        assert!(d.values.iter().all(|&x| x == 0.0));
        assert!(d.valid.iter().all(|&x| !x));
        assert!(d.mean_relative_difference(&d).is_nan());
    }
}
