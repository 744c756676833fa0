//! Shift-invert thick-restart block Lanczos on `B = (C − σI)^-1`, C = A^-½ W A^-½.
//!
//! * One sparse Cholesky `C − σI = L Lᵀ` (faer, AMD fill-reducing ordering, supernodal),
//!   solved by our own block kernel ([`crate::factor`]).
//! * Block Lanczos with block size b: each step applies B to b vectors at once and
//!   orthogonalizes the new block against the whole basis with block classical Gram–Schmidt
//!   as matrix-matrix products `H = Vᵀ Z; Z −= V H`: a cheap local pass against the blocks
//!   the recurrence couples it to, then full passes, repeated while a column loses > 30% of
//!   its norm (CGS2 is the worst case). A full pass updates only along the basis columns
//!   where `H` is above [`DROP`] (measured ≈ 59% of them on the shared meshes). Within the block, a small Gram–Schmidt QR (also twice)
//!   gives `Z = Q R`; a column that vanishes (an invariant subspace, e.g. a small connected
//!   component exhausted) is replaced by a fresh random direction with `R = 0`.
//! * Locking: at a restart, converged pairs leave T and the rotations but stay in the basis.
//! * The known null space of C (one A^½·indicator per connected component) sits in front of
//!   the basis as locked columns, so every Krylov vector stays orthogonal to it: the zero
//!   eigenvalues are exact and never have to converge.
//! * Thick restart (Wu & Simon): when the basis holds m vectors, Rayleigh–Ritz on the
//!   projected matrix T = VᵀBV gives Ritz pairs (θ, y); the `l` largest are kept,
//!   `V ← V Y_l`, `T ← diag(θ_l)` bordered by the coupling `R_last · Y_l[last block]` to the
//!   pending residual block, and the expansion continues.
//!
//! **Convergence test.** With `B V = V T + Q_next R_last E_mᵀ`, the residual of Ritz pair
//! (θ_i, ψ_i = V y_i) is `‖Bψ_i − θ_iψ_i‖ = ‖R_last · y_i[m−b..m]‖`. A pair is converged when
//! this is `≤ tol · θ_i`; the solve stops when all wanted pairs (the largest θ) are. Since
//! `(C − λI)ψ = −(C − σI) r / θ`, the backward error of the eigenpair of C is then
//! `≲ tol · ‖C − σI‖`. Final eigenvalues are `σ + 1/θ` (relative error ≈ ε·λ/λ₁, measured
//! ≤ 1.4e-13 against the reference on the shared poses) when the Ritz vectors are
//! orthonormal to 1e-12, which is checked; otherwise a Rayleigh–Ritz with C refines them.
//! The test runs when the basis is full and also mid-fill, at the block where the decay of
//! the worst residual over the last fill predicts it passes `tol`: stopping there saves up
//! to a fill of operator applications.
//!
//! **Determinism.** The factorization runs with `Par::Seq`; in the triangular solves each
//! column's arithmetic does not depend on how columns are grouped; the dense kernels split
//! rows into fixed chunks of [`ROW_CHUNK`] rows (each a sequential faer matmul) and reduce the per-chunk partial Gram
//! matrices in chunk order. Rayon only decides *who* computes a chunk, never how, so results
//! are bit-identical for any number of threads.

use std::time::Instant;

use faer::linalg::matmul::matmul;
use faer::reborrow::{Reborrow, ReborrowMut};
use faer::{Accum, Mat, MatMut, MatRef, Par, Side};
use rayon::prelude::*;

use crate::factor::CholeskyFactor;
use crate::{dense, EigOptions, EigStats, Laplacian, SpectralError};

/// Rows per chunk of the dense orthogonalization kernels (fixed: part of the arithmetic).
pub(crate) const ROW_CHUNK: usize = 4096;
/// In a full Gram–Schmidt pass, basis columns along which every column of the block has a
/// component below this (relative to that column's norm) are left out of the update: such
/// components are at the level of the Gram product's own rounding.
const DROP: f64 = 1e-14;

/// The mean of C's diagonal `W_ii / A_i` (C = A^-½ W A^-½) may be at most this many times its
/// median before [`operator_scale`] takes the median's multiple instead. The shared poses
/// measure 3.6–5.5 (the cat 5.5), so every mesh the defaults were measured on keeps its
/// shift to the bit.
const MAX_MEAN_OVER_MEDIAN: f64 = 16.0;

/// The operator's scale `s` the shift is relative to (σ = `shift`·s): the mean of C's
/// diagonal `tr(C)/n`, which scales as 1/length² like the eigenvalues, but at most
/// [`MAX_MEAN_OVER_MEDIAN`] × its median.
///
/// A vertex whose triangles are all slivers has a mass many orders below the others, and a
/// handful of them made the mean, and so σ, a million times the smallest eigenvalues.
/// Shift-invert then sees every wanted eigenvalue as 1/(λ − σ) ≈ −1/σ and Lanczos cannot
/// separate them: a faired noisy cat under the robust Laplacian (masses down to 2.5e-15
/// against a median of 5e-5) failed with 0 of 100 pairs after 300 restarts (a second
/// generator's `noised1`; README, any geometry). The median alone would do for those, but
/// it moves every other mesh's σ, and the two-sphere test's multiplicity-13 cluster
/// (exact symmetry, block size 4) then lost a copy: the mean stays where it is sane.
fn operator_scale(lap: &Laplacian) -> f64 {
    let mut diag: Vec<f64> = lap
        .stiffness
        .outer_iterator()
        .enumerate()
        .filter_map(|(j, colv)| colv.get(j).map(|&v| v / lap.mass[j]))
        .collect();
    if diag.is_empty() {
        return f64::MIN_POSITIVE;
    }
    let mean = diag.iter().sum::<f64>() / lap.len() as f64;
    let mid = diag.len() / 2;
    let (_, &mut median, _) = diag.select_nth_unstable_by(mid, f64::total_cmp);
    mean.min(MAX_MEAN_OVER_MEDIAN * median)
        .max(f64::MIN_POSITIVE)
}

/// The factored shifted operator.
struct ShiftInvert {
    factor: CholeskyFactor,
}

impl ShiftInvert {
    fn new(lap: &Laplacian, sqrt_a: &[f64], sigma: f64) -> Result<Self, SpectralError> {
        let n = lap.len();
        // Lower triangle of C − σI, CSC.
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::with_capacity(lap.stiffness.nnz() / 2 + n);
        let mut vals = Vec::with_capacity(lap.stiffness.nnz() / 2 + n);
        col_ptr.push(0usize);
        for (j, col) in lap.stiffness.outer_iterator().enumerate() {
            let mut has_diag = false;
            for (i, &v) in col.iter() {
                if i < j {
                    continue;
                }
                let mut c = v / (sqrt_a[i] * sqrt_a[j]);
                if i == j {
                    c -= sigma;
                    has_diag = true;
                }
                row_idx.push(i);
                vals.push(c);
            }
            if !has_diag {
                // An isolated vertex with no stored diagonal: insert it (sorted position 0).
                let start = col_ptr[j];
                row_idx.insert(start, j);
                vals.insert(start, -sigma);
            }
            col_ptr.push(row_idx.len());
        }
        let factor = CholeskyFactor::new(n, &col_ptr, &row_idx, &vals)?;
        Ok(Self { factor })
    }

    /// `X ← (C − σI)^-1 X`, X's rows in the factor's order.
    fn solve_in_place(&self, x: MatMut<'_, f64>) {
        self.factor.solve_in_place(x);
    }
}

/// `Vᵀ Z` with rows in fixed chunks, partial products summed in chunk order.
fn gram(v: MatRef<'_, f64>, z: MatRef<'_, f64>) -> Mat<f64> {
    let n = v.nrows();
    let chunks = n.div_ceil(ROW_CHUNK);
    let parts: Vec<Mat<f64>> = (0..chunks)
        .into_par_iter()
        .map(|ci| {
            let r0 = ci * ROW_CHUNK;
            let rn = ROW_CHUNK.min(n - r0);
            // Computed as (Zᵀ V)ᵀ: the small block is the packed operand, V is streamed once.
            let mut ht = Mat::<f64>::zeros(z.ncols(), v.ncols());
            matmul(
                ht.as_mut(),
                Accum::Replace,
                z.subrows(r0, rn).transpose(),
                v.subrows(r0, rn),
                1.0,
                Par::Seq,
            );
            ht
        })
        .collect();
    let mut ht = Mat::<f64>::zeros(z.ncols(), v.ncols());
    for p in &parts {
        ht += p;
    }
    ht.transpose().to_owned()
}

/// `Z ← Z − V H`, rows in fixed chunks.
///
/// Hand-written rather than a faer matmul: with a few columns in Z, faer packs V (a copy of
/// the whole basis per call, measured ≈ 1.7× the time of the Gram product that reads V once).
/// Here each row chunk of Z stays in L2 while V streams through once; every entry of Z
/// sees the same operations in the same order whatever the chunking or thread count.
fn sub_mul(z: MatMut<'_, f64>, v: MatRef<'_, f64>, cols: &[usize], h: MatRef<'_, f64>) {
    const RC: usize = 4096;
    debug_assert_eq!(h.nrows(), v.ncols());
    z.par_row_chunks_mut(RC).enumerate().for_each(|(ci, zc)| {
        let vc = v.subrows(ci * RC, zc.nrows());
        crate::simd::dispatch(
            #[inline(always)]
            || sub_mul_chunk(zc, vc, cols, h),
        )
    });
}

#[inline(always)]
fn sub_mul_chunk(mut zc: MatMut<'_, f64>, vc: MatRef<'_, f64>, cols: &[usize], h: MatRef<'_, f64>) {
    if zc.ncols() == 4 {
        // The Lanczos block: each row of V's selected columns is loaded once for all four
        // columns of Z (same operations per entry as the general loop below).
        let (z01, z23) = zc.rb_mut().split_at_col_mut(2);
        let (z0, z1) = z01.split_at_col_mut(1);
        let (z2, z3) = z23.split_at_col_mut(1);
        let (z0, z1, z2, z3) = (
            col_mut(z0, 0),
            col_mut(z1, 0),
            col_mut(z2, 0),
            col_mut(z3, 0),
        );
        let mut quads = cols.chunks_exact(4);
        for q in quads.by_ref() {
            let (v0, v1, v2, v3) = (col(vc, q[0]), col(vc, q[1]), col(vc, q[2]), col(vc, q[3]));
            let hh = |l: usize| [h[(q[0], l)], h[(q[1], l)], h[(q[2], l)], h[(q[3], l)]];
            let (h0, h1, h2, h3) = (hh(0), hh(1), hh(2), hh(3));
            let rn = v0.len();
            let (z0, z1, z2, z3) = (&mut z0[..rn], &mut z1[..rn], &mut z2[..rn], &mut z3[..rn]);
            let (v1, v2, v3) = (&v1[..rn], &v2[..rn], &v3[..rn]);
            for i in 0..rn {
                let (a, b, c, d) = (v0[i], v1[i], v2[i], v3[i]);
                z0[i] -= (a * h0[0] + b * h0[1]) + (c * h0[2] + d * h0[3]);
                z1[i] -= (a * h1[0] + b * h1[1]) + (c * h1[2] + d * h1[3]);
                z2[i] -= (a * h2[0] + b * h2[1]) + (c * h2[2] + d * h2[3]);
                z3[i] -= (a * h3[0] + b * h3[1]) + (c * h3[2] + d * h3[3]);
            }
        }
        for &j in quads.remainder() {
            let v0 = col(vc, j);
            let hj = [h[(j, 0)], h[(j, 1)], h[(j, 2)], h[(j, 3)]];
            for (i, &a) in v0.iter().enumerate() {
                z0[i] -= a * hj[0];
                z1[i] -= a * hj[1];
                z2[i] -= a * hj[2];
                z3[i] -= a * hj[3];
            }
        }
        return;
    }
    let mut quads = cols.chunks_exact(4);
    for q in quads.by_ref() {
        let (v0, v1, v2, v3) = (col(vc, q[0]), col(vc, q[1]), col(vc, q[2]), col(vc, q[3]));
        for l in 0..zc.ncols() {
            let (h0, h1, h2, h3) = (h[(q[0], l)], h[(q[1], l)], h[(q[2], l)], h[(q[3], l)]);
            let zl = col_mut(zc.rb_mut(), l);
            for ((((x, a), b), c), d) in zl.iter_mut().zip(v0).zip(v1).zip(v2).zip(v3) {
                *x -= (a * h0 + b * h1) + (c * h2 + d * h3);
            }
        }
    }
    for &j in quads.remainder() {
        let v0 = col(vc, j);
        for l in 0..zc.ncols() {
            let h0 = h[(j, l)];
            for (x, a) in col_mut(zc.rb_mut(), l).iter_mut().zip(v0) {
                *x -= a * h0;
            }
        }
    }
}

/// `Z ← Z − V H` over all columns of V.
fn sub_mul_all(z: MatMut<'_, f64>, v: MatRef<'_, f64>, h: MatRef<'_, f64>) {
    let cols: Vec<usize> = (0..v.ncols()).collect();
    sub_mul(z, v, &cols, h);
}

/// `V[:, 0..l] ← V[:, 0..m] Y` in place (Y is m × l, l ≤ m), in row chunks of
/// [`ROTATE_CHUNK`] rows with one reused temporary per worker.
fn rotate_in_place(v: MatMut<'_, f64>, y: MatRef<'_, f64>) {
    let (m, l) = (y.nrows(), y.ncols());
    v.par_row_chunks_mut(ROTATE_CHUNK).for_each_init(
        || Mat::<f64>::zeros(ROTATE_CHUNK, l),
        |tmp, vc| {
            let rn = vc.nrows();
            let mut t = tmp.as_mut().subrows_mut(0, rn);
            matmul(
                t.rb_mut(),
                Accum::Replace,
                vc.rb().subcols(0, m),
                y,
                1.0,
                Par::Seq,
            );
            vc.subcols_mut(0, l).copy_from(t.rb());
        },
    );
}

/// Rows per chunk of the restart rotation: the temporary stays in L2.
const ROTATE_CHUNK: usize = 512;

/// Deterministic pseudo-random numbers in [-1, 1) (splitmix64).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

fn col_dot(a: &[f64], b: &[f64]) -> f64 {
    // Fixed order (sequential): deterministic.
    let mut s = [0.0f64; 4];
    let chunks = a.len() / 4;
    for c in 0..chunks {
        for t in 0..4 {
            s[t] += a[4 * c + t] * b[4 * c + t];
        }
    }
    let mut tail = 0.0;
    for i in 4 * chunks..a.len() {
        tail += a[i] * b[i];
    }
    (s[0] + s[1]) + (s[2] + s[3]) + tail
}

fn col(m: MatRef<'_, f64>, j: usize) -> &[f64] {
    m.col(j)
        .try_as_col_major()
        .expect("contiguous column")
        .as_slice()
}

fn col_mut(m: MatMut<'_, f64>, j: usize) -> &mut [f64] {
    m.col_mut(j)
        .try_as_col_major_mut()
        .expect("contiguous column")
        .as_slice_mut()
}

/// QR of block `z` (n × b), already orthogonalized against `basis` by the caller: `Z = Q R`,
/// Q written over Z. Returns R (b × b, upper triangular; a zero column marks a replaced,
/// breakdown column).
///
/// Cholesky QR twice (two b × b Gram products and two small triangular rotations, all
/// vectorized) when the block is well conditioned — its Gram matrix's Cholesky diagonal
/// spans less than [`CHOLQR_RANGE`] —, else Gram–Schmidt twice column by column, which
/// also handles breakdown.
fn block_qr(basis: MatRef<'_, f64>, mut z: MatMut<'_, f64>, rng: &mut Rng) -> Mat<f64> {
    let Some(r1) = cholesky_r(z.rb()) else {
        return block_qr_gs(basis, z, rng);
    };
    apply_r_inv(z.rb_mut(), r1.as_ref());
    let r2 = match cholesky_r(z.rb()) {
        Some(r2) => {
            apply_r_inv(z.rb_mut(), r2.as_ref());
            r2
        }
        // Not reached for a block that passed the first test; recover anyway.
        None => block_qr_gs(basis, z.rb_mut(), rng),
    };
    let mut r = Mat::<f64>::zeros(r1.nrows(), r1.ncols());
    matmul(
        r.as_mut(),
        Accum::Replace,
        r2.as_ref(),
        r1.as_ref(),
        1.0,
        Par::Seq,
    );
    r
}

/// Smallest over largest diagonal of the Cholesky factor of ZᵀZ (= the spread of Z's
/// column scales after orthogonalization) below which Cholesky QR is not used: with
/// cond(Z) ≲ 1e5 two passes give orthonormality to rounding.
const CHOLQR_RANGE: f64 = 1e-5;

/// Upper triangular R with ZᵀZ = RᵀR, or None when Z is too ill-conditioned.
fn cholesky_r(z: MatRef<'_, f64>) -> Option<Mat<f64>> {
    let g = symmetric(gram(z, z));
    let llt = g.as_ref().llt(Side::Lower).ok()?;
    let l = llt.L();
    let d: Vec<f64> = (0..l.nrows()).map(|i| l[(i, i)]).collect();
    let (lo, hi) = d
        .iter()
        .fold((f64::MAX, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
    if !(lo > CHOLQR_RANGE * hi && lo.is_finite() && hi.is_finite()) {
        return None;
    }
    Some(l.transpose().to_owned())
}

/// `Z ← Z R⁻¹` for upper triangular R, in place: column j of the result mixes columns
/// `..=j` only, so going from the last column down each is overwritten after its last use.
fn apply_r_inv(mut z: MatMut<'_, f64>, r: MatRef<'_, f64>) {
    let b = r.nrows();
    let mut rinv = Mat::<f64>::identity(b, b);
    faer::linalg::triangular_solve::solve_upper_triangular_in_place(r, rinv.as_mut(), Par::Seq);
    for j in (0..b).rev() {
        let (left, right) = z.rb_mut().split_at_col_mut(j);
        let zj = col_mut(right, 0);
        let d = rinv[(j, j)];
        zj.iter_mut().for_each(|x| *x *= d);
        for k in 0..j {
            let a = rinv[(k, j)];
            for (x, &y) in zj.iter_mut().zip(col(left.rb(), k)) {
                *x += a * y;
            }
        }
    }
}

/// Gram–Schmidt twice inside the block, column by column, with breakdown handling.
fn block_qr_gs(basis: MatRef<'_, f64>, mut z: MatMut<'_, f64>, rng: &mut Rng) -> Mat<f64> {
    let b = z.ncols();
    let n = z.nrows();
    let mut r = Mat::<f64>::zeros(b, b);
    for j in 0..b {
        let norm0 = col_dot(col(z.rb(), j), col(z.rb(), j)).sqrt();
        for _pass in 0..2 {
            for i in 0..j {
                let d = col_dot(col(z.rb(), i), col(z.rb(), j));
                r[(i, j)] += d;
                let (qi, zj) = {
                    let (left, right) = z.rb_mut().split_at_col_mut(j);
                    (col(left.rb(), i).to_vec(), right)
                };
                let zj = col_mut(zj, 0);
                for (x, q) in zj.iter_mut().zip(&qi) {
                    *x -= d * q;
                }
            }
        }
        let nrm = col_dot(col(z.rb(), j), col(z.rb(), j)).sqrt();
        if nrm > 1e-10 * norm0 && nrm > 0.0 {
            r[(j, j)] = nrm;
            col_mut(z.rb_mut(), j).iter_mut().for_each(|x| *x /= nrm);
        } else {
            // Breakdown: the block direction is (numerically) in span(basis ∪ previous).
            // Continue with a fresh random direction orthogonal to everything; R column = 0.
            for i in 0..j {
                r[(i, j)] = 0.0;
            }
            let mut fresh = Mat::<f64>::zeros(n, 1);
            for i in 0..n {
                fresh[(i, 0)] = rng.next();
            }
            for _pass in 0..2 {
                let h = gram(basis, fresh.as_ref());
                sub_mul_all(fresh.as_mut(), basis, h.as_ref());
                for i in 0..j {
                    let d = col_dot(col(z.rb(), i), col(fresh.as_ref(), 0));
                    let qi = col(z.rb(), i).to_vec();
                    let f = col_mut(fresh.as_mut(), 0);
                    for (x, q) in f.iter_mut().zip(&qi) {
                        *x -= d * q;
                    }
                }
            }
            let nf = col_dot(col(fresh.as_ref(), 0), col(fresh.as_ref(), 0)).sqrt();
            let zj = col_mut(z.rb_mut(), j);
            for (i, x) in zj.iter_mut().enumerate() {
                *x = fresh[(i, 0)] / nf;
            }
        }
    }
    r
}

/// Orthogonalizes block `z` against all of `basis`; returns the accumulated coefficients
/// `basisᵀ z` (what T needs).
///
/// Block classical Gram–Schmidt with selective reorthogonalization: first a cheap pass
/// against `basis[:, local..]` (the columns the Lanczos recurrence couples `z` to, which
/// carry its large components), then a full pass `H = Vᵀ Z; Z −= V H`, repeated (at most
/// twice more) while some column lost more than 30% of its norm in the last pass
/// ("twice is enough", Kahan–Parlett/DGKS criterion). Every pass is a pair of
/// matrix-matrix products; CGS2 is the worst case.
fn orthogonalize(
    basis: MatRef<'_, f64>,
    local: usize,
    mut z: MatMut<'_, f64>,
    updated: &mut usize,
) -> (Mat<f64>, usize) {
    let nb = basis.ncols();
    let mut h = Mat::<f64>::zeros(nb, z.ncols());
    if local < nb && local > 0 {
        let vl = basis.subcols(local, nb - local);
        let hl = gram(vl, z.rb());
        sub_mul_all(z.rb_mut(), vl, hl.as_ref());
        h.as_mut().subrows_mut(local, nb - local).copy_from(&hl);
    }
    let mut passes = 0;
    for _pass in 0..3 {
        passes += 1;
        let norms: Vec<f64> = (0..z.ncols())
            .map(|j| col_dot(col(z.rb(), j), col(z.rb(), j)).sqrt())
            .collect();
        let mut h1 = gram(basis, z.rb());
        // Only the basis columns along which some column of Z has a component above
        // DROP·‖z‖ take part in the update (measured ≈ 59% of them). What is left stays
        // in the residual block and is not recorded in H, so B V = V T + Z holds as
        // computed.
        let mut cols = Vec::new();
        for i in 0..h1.nrows() {
            if (0..h1.ncols()).any(|j| h1[(i, j)].abs() > DROP * norms[j]) {
                cols.push(i);
            } else {
                for j in 0..h1.ncols() {
                    h1[(i, j)] = 0.0;
                }
            }
        }
        if cols.is_empty() {
            break;
        }
        sub_mul(z.rb_mut(), basis, &cols, h1.as_ref());
        *updated += cols.len();
        h += &h1;
        let lost = (0..z.ncols()).any(|j| {
            let after = col_dot(col(z.rb(), j), col(z.rb(), j)).sqrt();
            after < 0.7 * norms[j]
        });
        if !lost {
            break;
        }
    }
    (h, passes)
}

/// Full CGS2 of block `z` against `basis`; returns the accumulated coefficients `basisᵀ z`.
fn project_out(basis: MatRef<'_, f64>, mut z: MatMut<'_, f64>) -> Mat<f64> {
    let mut h = gram(basis, z.rb());
    sub_mul_all(z.rb_mut(), basis, h.as_ref());
    let h2 = gram(basis, z.rb());
    sub_mul_all(z.rb_mut(), basis, h2.as_ref());
    h += &h2;
    h
}

pub(crate) fn solve(
    lap: &Laplacian,
    sqrt_a: &[f64],
    null: &Mat<f64>,
    wanted: usize,
    opts: &EigOptions,
    stats: &mut EigStats,
) -> Result<(Vec<f64>, Mat<f64>), SpectralError> {
    let n = lap.len();
    let c = null.ncols();
    let b = opts.block_size.clamp(1, 64);
    let mut m = if opts.basis_size == 0 {
        (2 * wanted).max(wanted + 4 * b)
    } else {
        opts.basis_size.max(wanted.div_ceil(b) * b + 2 * b)
    };
    m = m.div_ceil(b) * b;
    if c + m + b > n {
        stats.dense = true;
        return crate::eigs::dense_path(lap, sqrt_a, null, wanted);
    }
    stats.basis_size = m;
    stats.block_size = b;

    let scale = operator_scale(lap);
    let sigma = if opts.shift < 0.0 {
        opts.shift * scale
    } else {
        -1e-6 * scale
    };
    stats.shift = sigma;

    let t0 = Instant::now();
    let op = ShiftInvert::new(lap, sqrt_a, sigma)?;
    stats.factorization_s = t0.elapsed().as_secs_f64();
    stats.factor_nnz = op.factor.nnz();

    let mut rng = Rng(opts.seed);
    // V = [null | Krylov basis (m) | pending block (b)].
    let mut v = Mat::<f64>::zeros(n, c + m + b);
    // The basis lives in the factor's row order (no permutation per solve); Ritz vectors
    // are put back in mesh order once, in finish.
    let perm = op.factor.perm();
    for j in 0..c {
        let src = col(null.as_ref(), j);
        for (x, &pi) in col_mut(v.as_mut(), j).iter_mut().zip(perm) {
            *x = src[pi];
        }
    }
    let mut t = Mat::<f64>::zeros(m, m);
    // Start block: random, orthogonal to the null space.
    {
        let mut z = Mat::<f64>::zeros(n, b);
        for j in 0..b {
            for i in 0..n {
                z[(i, j)] = rng.next();
            }
        }
        let basis = v.as_ref().subcols(0, c);
        project_out(basis, z.as_mut());
        block_qr(basis, z.as_mut(), &mut rng);
        v.subcols_mut(c, b).copy_from(&z);
    }
    // Converged Ritz vectors are locked at restarts: moved to v[c..c + q], out of T and out
    // of later rotations and Rayleigh–Ritz steps (their coupling to the rest is at the
    // convergence tolerance). New Krylov vectors are still orthogonalized against them.
    let mut q = 0usize;
    let mut locked_theta: Vec<f64> = Vec::new();
    let mut p = b; // active Krylov columns, v[c + q..c + q + p]; the last block is expanded next
    let mut kept = 0usize; // active columns kept at the last restart
    let mut z = Mat::<f64>::zeros(n, b);
    let mut restarts = 0usize;
    // Convergence is tested when the basis is full, and also at `next_check` (a multiple of
    // b past the last restart) predicted from how fast the residuals fell in the last fill.
    let mut next_check = usize::MAX;
    let mut prev_worst: Option<f64> = None;
    let timed_finish = |ritz: Ritz<'_>, stats: &mut EigStats| {
        let ts = Instant::now();
        let out = finish(lap, sqrt_a, null.as_ref(), perm, sigma, ritz);
        stats.finish_s = ts.elapsed().as_secs_f64();
        out
    };
    loop {
        let off = c + q; // first active column
        let ma = m - q; // active capacity
        let wa = wanted - q; // wanted pairs not locked yet
                             // Expand to ma active columns (plus the pending block).
        while p <= ma {
            // Apply B to the last block.
            z.copy_from(v.as_ref().subcols(off + p - b, b));
            let ts = Instant::now();
            op.solve_in_place(z.as_mut());
            stats.solve_s += ts.elapsed().as_secs_f64();
            let ts = Instant::now();
            stats.operator_applications += b;
            // Local pass against the columns the recurrence couples the last block to (its
            // predecessor block; after a restart, everything), then full passes.
            let lo = if p - b == kept { 0 } else { off + p - 2 * b };
            let (h, passes) = orthogonalize(
                v.as_ref().subcols(0, off + p),
                lo,
                z.as_mut(),
                &mut stats.update_columns,
            );
            stats.gram_columns += off + p;
            stats.full_passes += passes;
            for jj in 0..b {
                let colj = p - b + jj;
                for i in 0..p {
                    let x = h[(off + i, jj)];
                    t[(i, colj)] = x;
                    t[(colj, i)] = x;
                }
            }
            // Symmetrize the new diagonal block.
            for a in 0..b {
                for bb in 0..a {
                    let (i, j) = (p - b + a, p - b + bb);
                    let avg = 0.5 * (t[(i, j)] + t[(j, i)]);
                    t[(i, j)] = avg;
                    t[(j, i)] = avg;
                }
            }
            let basis = v.as_ref().subcols(0, off + p);
            let r = block_qr(basis, z.as_mut(), &mut rng);
            stats.orthogonalization_s += ts.elapsed().as_secs_f64();
            v.subcols_mut(off + p, b).copy_from(&z);
            if p == ma || p == next_check {
                // Rayleigh–Ritz on T (p × p) with the pending block's coupling r.
                let ts = Instant::now();
                let ritz = ritz_pairs(t.as_ref().submatrix(0, 0, p, p), r.as_ref(), wa, opts.tol)?;
                stats.ritz_s += ts.elapsed().as_secs_f64();
                stats.ritz_checks += 1;
                if ritz.converged == wa {
                    stats.restarts = restarts;
                    stats.locked = q;
                    let ritz_vectors = Ritz {
                        locked: v.as_ref().subcols(c, q),
                        locked_theta: &locked_theta,
                        basis: v.as_ref().subcols(off, p),
                        y: ritz.y.as_ref().subcols(p - wa, wa),
                        theta: &ritz.theta[p - wa..],
                    };
                    return timed_finish(ritz_vectors, stats);
                }
                if p < ma {
                    // Not yet: look again two blocks later (or at the end of the fill).
                    next_check = p + 2 * b;
                    set_coupling(t.as_mut(), p, r.as_ref());
                    p += b;
                    continue;
                }
                if restarts >= opts.max_restarts {
                    return Err(SpectralError::NoConvergence {
                        converged: q + ritz.converged,
                        wanted,
                        restarts,
                    });
                }
                restarts += 1;
                let ts = Instant::now();
                let (l, worst) = restart(
                    &mut v,
                    &mut t,
                    off,
                    ma,
                    wa,
                    &ritz,
                    r.as_ref(),
                    opts.tol,
                    &mut q,
                    &mut locked_theta,
                );
                stats.ritz_s += ts.elapsed().as_secs_f64();
                if q == wanted {
                    // Everything wanted was locked: no active Ritz vectors are left.
                    stats.restarts = restarts;
                    stats.locked = q;
                    let ritz_vectors = Ritz {
                        locked: v.as_ref().subcols(c, q),
                        locked_theta: &locked_theta,
                        basis: v.as_ref().subcols(off, 0),
                        y: t.as_ref().submatrix(0, 0, 0, 0),
                        theta: &[],
                    };
                    return timed_finish(ritz_vectors, stats);
                }
                // The worst wanted residual shrinks by a roughly constant factor per block
                // within a fill (measured: ×0.3–0.4 on the shared meshes in the last fills),
                // so from the last two restarts predict the block at which it passes tol and
                // look there instead of only at the end of the fill.
                next_check = usize::MAX;
                if let Some(prev) = prev_worst {
                    let steps = ((m - q - l) / b) as f64;
                    let rate = (worst / prev).powf(1.0 / steps);
                    if rate < 1.0 && worst > opts.tol {
                        let need = ((worst / opts.tol).ln() / -rate.ln()).ceil() as usize;
                        next_check = l + b * need.max(1);
                    }
                }
                prev_worst = Some(worst);
                p = l + b;
                kept = l;
                break;
            }
            set_coupling(t.as_mut(), p, r.as_ref());
            p += b;
        }
    }
}

/// `T[p..p+b, p−b..p] = R` and its transpose: the coupling of the last block to the next.
fn set_coupling(mut t: MatMut<'_, f64>, p: usize, r: MatRef<'_, f64>) {
    let b = r.nrows();
    for a in 0..b {
        for bb in 0..b {
            t[(p + a, p - b + bb)] = r[(a, bb)];
            t[(p - b + bb, p + a)] = r[(a, bb)];
        }
    }
}

/// Thick restart with locking, on the full active basis `v[off..off + ma]` (pending block at
/// `off + ma`): the converged pairs among the `wa` wanted are locked (rotated into
/// `v[off..off + q_new]`, `q += q_new`), and the `l` largest of the others are kept as the
/// new active basis, `T ← diag(θ)` bordered by the coupling `R · Y[last block]` to the
/// pending block, which moves behind them. `l` is chosen so that the next expansion lands
/// exactly on the new capacity `m − q`. Returns `l` and the worst relative residual.
#[allow(clippy::too_many_arguments)]
fn restart(
    v: &mut Mat<f64>,
    t: &mut Mat<f64>,
    off: usize,
    ma: usize,
    wa: usize,
    ritz: &RitzPairs,
    r: MatRef<'_, f64>,
    tol: f64,
    q: &mut usize,
    locked_theta: &mut Vec<f64>,
) -> (usize, f64) {
    let b = r.nrows();
    let y = ritz.y.as_ref();
    let lock: Vec<usize> = (ma - wa..ma)
        .filter(|&i| ritz.rel[i - (ma - wa)] <= tol)
        .collect();
    let (wa_new, ma_new) = (wa - lock.len(), ma - lock.len());
    let mut l = (wa_new + (ma_new - wa_new).saturating_sub(2 * b) / 2)
        .clamp(wa_new, ma_new.saturating_sub(2 * b).max(wa_new));
    l += (ma_new - l) % b;
    let mut keep: Vec<usize> = (0..ma)
        .rev()
        .filter(|i| !lock.contains(i))
        .take(l)
        .collect();
    keep.reverse();
    let sel: Vec<usize> = lock.iter().chain(&keep).copied().collect();
    let ysel = Mat::<f64>::from_fn(ma, sel.len(), |i, j| y[(i, sel[j])]);
    rotate_in_place(v.as_mut().subcols_mut(off, ma), ysel.as_ref());
    let off_new = off + lock.len();
    let pending = v.as_ref().subcols(off + ma, b).to_owned();
    v.subcols_mut(off_new + l, b).copy_from(&pending);
    t.fill(0.0);
    for (i, &k) in keep.iter().enumerate() {
        t[(i, i)] = ritz.theta[k];
        for a in 0..b {
            let mut s = 0.0;
            for bb in 0..b {
                s += r[(a, bb)] * y[(ma - b + bb, k)];
            }
            t[(l + a, i)] = s;
            t[(i, l + a)] = s;
        }
    }
    *q += lock.len();
    locked_theta.extend(lock.iter().map(|&i| ritz.theta[i]));
    (l, ritz.worst)
}

/// Eigenpairs of the projected matrix T (p × p) and how many of the `wanted` largest are
/// converged: residual `‖R · y[p−b..p]‖ ≤ tol · θ` (see the module doc).
struct RitzPairs {
    theta: Vec<f64>,
    y: Mat<f64>,
    converged: usize,
    /// `residual / θ` of the wanted pairs, for θ indices `p − wanted..p`.
    rel: Vec<f64>,
    /// Largest of `rel`.
    worst: f64,
}

fn ritz_pairs(
    t: MatRef<'_, f64>,
    r: MatRef<'_, f64>,
    wanted: usize,
    tol: f64,
) -> Result<RitzPairs, SpectralError> {
    let p = t.nrows();
    let b = r.nrows();
    let (theta, y) = dense::sym_eig(t)?;
    let mut converged = 0usize;
    let mut worst = 0.0f64;
    let mut rels = Vec::with_capacity(wanted);
    for idx in p - wanted..p {
        let mut rn = 0.0;
        for a in 0..b {
            let mut s = 0.0;
            for bb in 0..b {
                s += r[(a, bb)] * y[(p - b + bb, idx)];
            }
            rn += s * s;
        }
        let rel = rn.sqrt() / theta[idx].abs();
        if rel <= tol {
            converged += 1;
        }
        worst = worst.max(rel);
        rels.push(rel);
    }
    Ok(RitzPairs {
        theta,
        y,
        converged,
        rel: rels,
        worst,
    })
}

/// The converged Ritz pairs: locked ones and the active `V Y`.
struct Ritz<'a> {
    locked: MatRef<'a, f64>,
    locked_theta: &'a [f64],
    basis: MatRef<'a, f64>,
    y: MatRef<'a, f64>,
    theta: &'a [f64],
}

/// The Ritz vectors, ascending in eigenvalue, and the eigenvalues `σ + 1/θ`.
///
/// With the basis orthonormal to ~1e-14 (the DROP level) the Ritz vectors are too, and
/// `σ + 1/θ` is accurate to about ε·λ/λ₁ relative (θ's absolute error is ε·θ_max). That is
/// checked: when ΨᵀΨ is further than [`ORTHONORMAL`] from I, the pairs go through a
/// Rayleigh–Ritz with C instead ([`refine`]).
fn finish(
    lap: &Laplacian,
    sqrt_a: &[f64],
    null: MatRef<'_, f64>,
    perm: &[usize],
    sigma: f64,
    ritz: Ritz<'_>,
) -> Result<(Vec<f64>, Mat<f64>), SpectralError> {
    let n = ritz.locked.nrows();
    let q = ritz.locked.ncols();
    let wanted = q + ritz.y.ncols();
    let theta: Vec<f64> = ritz
        .locked_theta
        .iter()
        .chain(ritz.theta)
        .copied()
        .collect();
    // Largest θ first = smallest λ first.
    let mut order: Vec<usize> = (0..wanted).collect();
    order.sort_by(|&i, &j| theta[j].total_cmp(&theta[i]));
    let active = if ritz.y.ncols() > 0 {
        rotated(ritz.basis, ritz.y)
    } else {
        Mat::<f64>::zeros(n, 0)
    };
    let mut psi = Mat::<f64>::zeros(n, wanted);
    for (k, &src) in order.iter().enumerate() {
        let from = if src < q {
            ritz.locked.col(src)
        } else {
            active.col(src - q)
        };
        let from = from
            .try_as_col_major()
            .expect("contiguous column")
            .as_slice();
        let dst = col_mut(psi.as_mut(), k);
        for (&x, &pi) in from.iter().zip(perm) {
            dst[pi] = x;
        }
    }
    drop(active);
    // What the dropped updates left along the null space goes (it is not in the Krylov
    // relation). One pass: every Krylov vector was orthogonalized against it at each step.
    if null.ncols() > 0 {
        let h = gram(null, psi.as_ref());
        sub_mul_all(psi.as_mut(), null, h.as_ref());
    }
    let g = gram_lower(psi.as_ref(), psi.as_ref());
    let mut err = 0.0f64;
    for i in 0..wanted {
        for j in 0..=i {
            err = err.max((g[(i, j)] - if i == j { 1.0 } else { 0.0 }).abs());
        }
    }
    if err > ORTHONORMAL {
        return refine(lap, sqrt_a, psi, g);
    }
    let vals = order
        .iter()
        .map(|&i| (sigma + 1.0 / theta[i]).max(0.0))
        .collect();
    Ok((vals, psi))
}

/// How far ΨᵀΨ may be from I (max entry) for the Ritz vectors to be returned as they are.
const ORTHONORMAL: f64 = 1e-12;

/// Rayleigh–Ritz with C on span(Ψ) as a generalized problem, for a Ψ that is not
/// orthonormal enough: G = ΨᵀΨ = L Lᵀ, K = ΨᵀCΨ, eig(L⁻¹ K L⁻ᵀ) = X Λ Xᵀ, result Ψ L⁻ᵀ X
/// — orthonormal to rounding, eigenvalues Ritz values of C, one n × k × k product.
fn refine(
    lap: &Laplacian,
    sqrt_a: &[f64],
    psi: Mat<f64>,
    g: Mat<f64>,
) -> Result<(Vec<f64>, Mat<f64>), SpectralError> {
    let wanted = psi.ncols();
    let cpsi = apply_c(lap, sqrt_a, psi.as_ref());
    let k = gram_lower(psi.as_ref(), cpsi.as_ref());
    drop(cpsi);
    let l = g
        .as_ref()
        .llt(Side::Lower)
        .map_err(|e| SpectralError::Dense(format!("Ritz vectors rank-deficient: {e:?}")))?
        .L()
        .to_owned();
    // M = L⁻¹ K L⁻ᵀ.
    let mut linv = Mat::<f64>::identity(wanted, wanted);
    faer::linalg::triangular_solve::solve_lower_triangular_in_place(
        l.as_ref(),
        linv.as_mut(),
        Par::Seq,
    );
    let small = |a: MatRef<'_, f64>, b: MatRef<'_, f64>| {
        let mut out = Mat::<f64>::zeros(a.nrows(), b.ncols());
        matmul(out.as_mut(), Accum::Replace, a, b, 1.0, Par::Seq);
        out
    };
    let lk = small(linv.as_ref(), k.as_ref());
    let mk = small(lk.as_ref(), linv.as_ref().transpose());
    let (lam, x) = dense::sym_eig(symmetric(mk).as_ref())?;
    let rot = small(linv.as_ref().transpose(), x.as_ref());
    let out = rotated(psi.as_ref(), rot.as_ref());
    let vals = lam.iter().map(|&x| x.max(0.0)).collect();
    Ok((vals, out))
}

/// `AᵀB` for a product known to be symmetric: the lower triangle only (half the work),
/// mirrored. Rows in fixed chunks, partial products summed in chunk order.
fn gram_lower(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    use faer::linalg::matmul::triangular::{matmul as tri_matmul, BlockStructure};
    let (n, w) = (a.nrows(), a.ncols());
    let parts: Vec<Mat<f64>> = (0..n.div_ceil(ROW_CHUNK))
        .into_par_iter()
        .map(|ci| {
            let r0 = ci * ROW_CHUNK;
            let rn = ROW_CHUNK.min(n - r0);
            let mut g = Mat::<f64>::zeros(w, w);
            tri_matmul(
                g.as_mut(),
                BlockStructure::TriangularLower,
                Accum::Replace,
                a.subrows(r0, rn).transpose(),
                BlockStructure::Rectangular,
                b.subrows(r0, rn),
                BlockStructure::Rectangular,
                1.0,
                Par::Seq,
            );
            g
        })
        .collect();
    let mut g = Mat::<f64>::zeros(w, w);
    for part in &parts {
        for j in 0..w {
            for i in j..w {
                g[(i, j)] += part[(i, j)];
            }
        }
    }
    for j in 0..w {
        for i in 0..j {
            g[(i, j)] = g[(j, i)];
        }
    }
    g
}

/// `C Ψ` with C = A^-½ W A^-½, eight columns at a time: Ψ's rows are interleaved so that
/// each stored entry of W (symmetric, so column i is row i) is one multiply-add on a
/// vector of eight lanes. Each entry's sum runs in W's stored order whatever the grouping.
fn apply_c(lap: &Laplacian, sqrt_a: &[f64], psi: MatRef<'_, f64>) -> Mat<f64> {
    const L: usize = 8;
    let (n, w) = (psi.nrows(), psi.ncols());
    let mut out = Mat::<f64>::zeros(n, w);
    out.as_mut()
        .par_col_chunks_mut(L)
        .enumerate()
        .for_each(|(gi, mut oc)| {
            let c0 = gi * L;
            let lanes = oc.ncols();
            let mut x = vec![[0.0f64; L]; n];
            for l in 0..lanes {
                for (xi, (&p, &s)) in x.iter_mut().zip(col(psi, c0 + l).iter().zip(sqrt_a)) {
                    xi[l] = p / s;
                }
            }
            let mut y = vec![[0.0f64; L]; n];
            for ((yi, colw), &s) in y.iter_mut().zip(lap.stiffness.outer_iterator()).zip(sqrt_a) {
                let mut acc = [0.0f64; L];
                for (j, &wij) in colw.iter() {
                    let xj = &x[j];
                    for t in 0..L {
                        acc[t] += wij * xj[t];
                    }
                }
                for t in 0..L {
                    yi[t] = acc[t] / s;
                }
            }
            for l in 0..lanes {
                for (o, yi) in col_mut(oc.rb_mut(), l).iter_mut().zip(&y) {
                    *o = yi[l];
                }
            }
        });
    out
}

/// `A` with its two triangles averaged (products of the form XᵀY are symmetric only up to
/// rounding; the dense eigensolver wants one exactly).
fn symmetric(mut a: Mat<f64>) -> Mat<f64> {
    for i in 0..a.nrows() {
        for j in 0..i {
            let avg = 0.5 * (a[(i, j)] + a[(j, i)]);
            a[(i, j)] = avg;
            a[(j, i)] = avg;
        }
    }
    a
}

/// `V Y` (n × l), rows in fixed chunks.
fn rotated(v: MatRef<'_, f64>, y: MatRef<'_, f64>) -> Mat<f64> {
    let mut out = Mat::<f64>::zeros(v.nrows(), y.ncols());
    out.as_mut()
        .par_row_chunks_mut(ROW_CHUNK)
        .enumerate()
        .for_each(|(ci, oc)| {
            let r0 = ci * ROW_CHUNK;
            let rn = oc.nrows();
            matmul(oc, Accum::Replace, v.subrows(r0, rn), y, 1.0, Par::Seq);
        });
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{eigs, laplacian, EigOptions, MassKind};

    /// A rank-deficient block (breakdown: one column is a combination of the others) goes
    /// to the Gram–Schmidt path: Q orthonormal and orthogonal to the basis, Z = Q R on the
    /// independent columns, and a zero R column for the replaced one.
    #[test]
    fn block_qr_handles_a_dependent_column() {
        let n = 500;
        let mut rng = Rng(7);
        let mut basis = Mat::<f64>::from_fn(n, 3, |_, _| rng.next());
        let h = gram(basis.as_ref(), basis.as_ref());
        let l = h.as_ref().llt(Side::Lower).unwrap().L().to_owned();
        apply_r_inv(basis.as_mut(), l.transpose());
        let mut z = Mat::<f64>::from_fn(n, 4, |_, _| rng.next());
        let hz = gram(basis.as_ref(), z.as_ref());
        sub_mul_all(z.as_mut(), basis.as_ref(), hz.as_ref());
        for i in 0..n {
            z[(i, 2)] = 2.0 * z[(i, 0)] - z[(i, 1)];
        }
        let z0 = z.clone();
        assert!(
            cholesky_r(z.as_ref()).is_none(),
            "Cholesky QR must refuse this block"
        );
        let r = block_qr(basis.as_ref(), z.as_mut(), &mut rng);
        assert_eq!(r[(2, 2)], 0.0, "the dependent column is marked");
        let q = z.as_ref();
        let g = gram(q, q);
        let gb = gram(basis.as_ref(), q);
        for i in 0..4 {
            for j in 0..4 {
                let e = g[(i, j)] - if i == j { 1.0 } else { 0.0 };
                assert!(e.abs() < 1e-13, "QᵀQ − I = {e}");
            }
            for j in 0..3 {
                assert!(gb[(j, i)].abs() < 1e-13, "basisᵀQ = {}", gb[(j, i)]);
            }
        }
        let qr = q * &r;
        for j in [0, 1, 3] {
            for i in 0..n {
                assert!(
                    (qr[(i, j)] - z0[(i, j)]).abs() < 1e-12,
                    "Z ≠ QR in column {j}"
                );
            }
        }
    }

    /// The fallback for a Ritz basis that is not orthonormal: mixing the exact eigenvectors
    /// by a non-orthogonal transform must come back orthonormal with the same eigenvalues.
    #[test]
    fn refine_recovers_a_non_orthonormal_basis() {
        let mesh = heatseek_mesh::subdivide::icosphere(3);
        let lap = laplacian(&mesh, MassKind::Barycentric);
        let ep = eigs(&lap, 12, &EigOptions::default()).unwrap();
        let n = lap.len();
        let sqrt_a: Vec<f64> = lap.mass.iter().map(|a| a.sqrt()).collect();
        // ψ = A^½ φ for the 11 non-zero modes, then Ψ M with M = I + 1e-4 · (upper part).
        let k = 11;
        let psi0 = Mat::<f64>::from_fn(n, k, |i, j| ep.vectors[(i, j + 1)] * sqrt_a[i]);
        let mix = Mat::<f64>::from_fn(k, k, |i, j| {
            if i == j {
                1.0
            } else if i < j {
                1e-4 * ((i * 7 + j * 3) % 5) as f64
            } else {
                0.0
            }
        });
        let psi = &psi0 * &mix;
        let g = gram_lower(psi.as_ref(), psi.as_ref());
        let off = (0..k)
            .flat_map(|i| (0..k).map(move |j| (i, j)))
            .map(|(i, j)| (g[(i, j)] - if i == j { 1.0 } else { 0.0 }).abs())
            .fold(0.0f64, f64::max);
        assert!(
            off > ORTHONORMAL,
            "the test basis should need refining ({off})"
        );
        let (vals, out) = refine(&lap, &sqrt_a, psi, g).unwrap();
        for (a, b) in vals.iter().zip(&ep.values[1..]) {
            assert!((a - b).abs() <= 1e-10 * b, "{a} vs {b}");
        }
        let g2 = gram(out.as_ref(), out.as_ref());
        for i in 0..k {
            for j in 0..k {
                let e = g2[(i, j)] - if i == j { 1.0 } else { 0.0 };
                assert!(e.abs() < 1e-13, "orthonormality {e}");
            }
        }
    }
}
