//! The sparse Cholesky factor `P (C − σI) Pᵀ = L Lᵀ` and fast solves with a block of
//! right-hand sides.
//!
//! faer computes the factor (AMD ordering, supernodal numeric factorization). Its own solve
//! runs a small dense triangular solve and a small matmul per supernode, which for the few
//! right-hand sides of a Lanczos block is dominated by per-call overhead (measured ≈ 3
//! GFlop/s whatever the block size). Here the factor is copied once into a layout made for
//! the block solve: per supernode, its dense diagonal triangle and its off-diagonal rows,
//! both row-major, so that every stored entry of L costs one multiply-add on a short
//! vector holding that row of all right-hand sides (the right-hand sides are interleaved:
//! row i of all B columns is contiguous). Each lane (column) sees exactly the same
//! operations in the same order whatever B is and whatever SIMD width the CPU has (plain
//! multiplies and adds, no fused or horizontal operations), so the result of a column does
//! not depend on how columns are grouped or on the number of threads.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::reborrow::{Reborrow, ReborrowMut};
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{MatMut, Par, Side};
use rayon::prelude::*;

use crate::SpectralError;

/// One supernode: columns `start..start + width` of L, sharing the row pattern
/// `pattern[pat..pat + rows]` below the diagonal block.
#[derive(Clone, Copy, Debug)]
struct Supernode {
    start: usize,
    width: usize,
    /// Offset of the packed lower triangle (row i holds columns 0..=i) in `diag`.
    diag: usize,
    /// Offset of the first pattern index in `pattern`, and of the off-diagonal rows in `off`.
    pat: usize,
    rows: usize,
    off: usize,
}

/// `L` of `P M Pᵀ = L Lᵀ` for a symmetric positive definite M, laid out for block solves.
pub(crate) struct CholeskyFactor {
    n: usize,
    /// `perm[i]` = the original index of permuted row i.
    perm: Vec<usize>,
    supernodes: Vec<Supernode>,
    /// Most rows below any supernode's diagonal block.
    max_rows: usize,
    pattern: Vec<u32>,
    diag: Vec<f64>,
    off: Vec<f64>,
}

/// Right-hand sides per lane group of the solve kernel.
const WIDTHS: [usize; 4] = [8, 4, 2, 1];

impl CholeskyFactor {
    /// Factors the symmetric matrix whose lower triangle is given in CSC form.
    pub(crate) fn new(
        n: usize,
        col_ptr: &[usize],
        row_idx: &[usize],
        values: &[f64],
    ) -> Result<Self, SpectralError> {
        let fail = |e: &dyn std::fmt::Debug| SpectralError::Factorization(format!("{e:?}"));
        let sym = SymbolicSparseColMatRef::new_checked(n, n, col_ptr, None, row_idx);
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
            ..Default::default()
        };
        let symbolic =
            factorize_symbolic_cholesky(sym, Side::Lower, SymmetricOrdering::Amd, params)
                .map_err(|e| fail(&e))?;
        let mut lval = vec![0.0f64; symbolic.len_val()];
        let req = symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default());
        let mut buf = MemBuffer::try_new(req).map_err(|e| fail(&e))?;
        symbolic
            .factorize_numeric_llt(
                &mut lval,
                SparseColMatRef::new(sym, values),
                Side::Lower,
                Default::default(),
                Par::Seq,
                MemStack::new(&mut buf),
                Default::default(),
            )
            .map_err(|e| fail(&e))?;
        let perm: Vec<usize> = match symbolic.perm() {
            Some(p) => p.arrays().0.to_vec(),
            None => (0..n).collect(),
        };
        let SymbolicCholeskyRaw::Supernodal(sn) = symbolic.raw() else {
            return Err(SpectralError::Factorization(
                "expected a supernodal factor".into(),
            ));
        };
        let ns = sn.n_supernodes();
        let (begin, end) = (sn.supernode_begin(), sn.supernode_end());
        let (rptr, vptr, ridx) = (sn.col_ptr_for_row_idx(), sn.col_ptr_for_val(), sn.row_idx());
        let mut supernodes = Vec::with_capacity(ns);
        let mut pattern = Vec::with_capacity(ridx.len());
        let (mut diag, mut off) = (Vec::new(), Vec::with_capacity(lval.len()));
        for s in 0..ns {
            let (start, width) = (begin[s], end[s] - begin[s]);
            let pat = &ridx[rptr[s]..rptr[s + 1]];
            let rows = pat.len();
            let nrows = width + rows;
            let v = &lval[vptr[s]..vptr[s + 1]];
            debug_assert_eq!(v.len(), nrows * width);
            supernodes.push(Supernode {
                start,
                width,
                diag: diag.len(),
                pat: pattern.len(),
                rows,
                off: off.len(),
            });
            pattern.extend(pat.iter().map(|&i| i as u32));
            // Column-major nrows × width in faer; row-major here.
            for i in 0..width {
                diag.extend((0..=i).map(|j| v[j * nrows + i]));
            }
            for r in 0..rows {
                off.extend((0..width).map(|j| v[j * nrows + width + r]));
            }
        }
        let max_rows = supernodes.iter().map(|s| s.rows).max().unwrap_or(0);
        Ok(Self {
            n,
            perm,
            supernodes,
            max_rows,
            pattern,
            diag,
            off,
        })
    }

    /// Stored entries of L.
    pub(crate) fn nnz(&self) -> usize {
        self.diag.len() + self.off.len()
    }

    /// The factor's row order: row i of L is row `perm()[i]` of M.
    pub(crate) fn perm(&self) -> &[usize] {
        &self.perm
    }

    /// `X ← (P M Pᵀ)^-1 X`: X's rows are in the factor's order ([`Self::perm`]), so that a
    /// caller working in that order (the Lanczos basis) pays no permutation per solve.
    /// Columns are solved in lane groups of 8, 4, 2 or 1, split into two halves on two or
    /// more threads; each column's arithmetic is the same either way.
    pub(crate) fn solve_in_place(&self, mut x: MatMut<'_, f64>) {
        let b = x.ncols();
        if b == 0 {
            return;
        }
        let parts = if rayon::current_num_threads() > 1 && b > 1 {
            2
        } else {
            1
        };
        // Column ranges: halves (when parallel), each cut greedily into lane groups.
        let half = b.div_ceil(parts);
        let mut groups = Vec::new();
        let mut c0 = 0;
        while c0 < b {
            let c1 = (c0 + half).min(b);
            let mut c = c0;
            while c < c1 {
                let w = WIDTHS.into_iter().find(|&w| w <= c1 - c).unwrap_or(1);
                groups.push((c, w));
                c += w;
            }
            c0 = c1;
        }
        let mut tasks: Vec<(usize, MatMut<'_, f64>)> = Vec::with_capacity(groups.len());
        let mut rest = x.rb_mut();
        for &(_, w) in &groups {
            let (group, tail) = rest.split_at_col_mut(w);
            tasks.push((w, group));
            rest = tail;
        }
        if parts > 1 {
            tasks
                .into_par_iter()
                .for_each(|(w, group)| self.solve_group(w, group));
        } else {
            for (w, group) in tasks {
                self.solve_group(w, group);
            }
        }
    }

    fn solve_group(&self, w: usize, x: MatMut<'_, f64>) {
        match w {
            8 => self.solve_lanes::<8>(x),
            4 => self.solve_lanes::<4>(x),
            2 => self.solve_lanes::<2>(x),
            _ => self.solve_lanes::<1>(x),
        }
    }

    /// Packs B columns (interleaved), solves, unpacks.
    fn solve_lanes<const B: usize>(&self, mut x: MatMut<'_, f64>) {
        debug_assert_eq!(x.ncols(), B);
        // One buffer per thread, reused: an n·B allocation per solve is above malloc's mmap
        // threshold on large meshes and cost a page fault per 4 KiB every time.
        thread_local! {
            static BUF: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) };
        }
        BUF.with_borrow_mut(|flat| {
            if flat.len() < self.n * B {
                flat.resize(self.n * B, 0.0);
            }
            let (buf, _) = flat[..self.n * B].as_chunks_mut::<B>();
            self.solve_packed(buf, x.rb_mut());
        });
    }

    fn solve_packed<const B: usize>(&self, buf: &mut [[f64; B]], mut x: MatMut<'_, f64>) {
        // Every entry of buf is written here: the reused buffer needs no clearing.
        {
            let x = x.rb();
            let cols: [&[f64]; B] = std::array::from_fn(|l| {
                let c = x.col(l).try_as_col_major().expect("contiguous column");
                &c.as_slice()[..self.n]
            });
            for (i, row) in buf.iter_mut().enumerate() {
                for l in 0..B {
                    row[l] = cols[l][i];
                }
            }
        }
        crate::simd::dispatch(
            #[inline(always)]
            || self.kernel::<B>(buf),
        );
        for l in 0..B {
            let xl = x
                .rb_mut()
                .col_mut(l)
                .try_as_col_major_mut()
                .expect("contiguous column")
                .as_slice_mut();
            for (row, v) in buf.iter().zip(xl.iter_mut()) {
                *v = row[l];
            }
        }
    }

    /// `x ← L^-T L^-1 x` on permuted, interleaved right-hand sides.
    #[inline(always)]
    fn kernel<const B: usize>(&self, x: &mut [[f64; B]]) {
        self.forward::<B>(x);
        self.backward::<B>(x);
    }

    /// `x ← L^-1 x`.
    #[inline(always)]
    fn forward<const B: usize>(&self, x: &mut [[f64; B]]) {
        for s in &self.supernodes {
            let (top, below) = x.split_at_mut(s.start + s.width);
            let top = &mut top[s.start..];
            let diag = &self.diag[s.diag..];
            let mut d = 0;
            for i in 0..s.width {
                let row = &diag[d..d + i + 1];
                let mut acc = top[i];
                for (&lij, tj) in row[..i].iter().zip(top.iter()) {
                    sub_scaled(&mut acc, lij, tj);
                }
                let inv = row[i];
                for a in acc.iter_mut() {
                    *a /= inv;
                }
                top[i] = acc;
                d += i + 1;
            }
            let top: &[[f64; B]] = top;
            let pat = &self.pattern[s.pat..s.pat + s.rows];
            let off = &self.off[s.off..s.off + s.rows * s.width];
            // Four rows at a time: four independent sums (each still in column order, so
            // the same bits as one row at a time) hide the latency of the additions.
            let w = s.width;
            let base = s.start + s.width;
            let mut quads = pat.chunks_exact(4);
            let mut r = 0;
            for quad in quads.by_ref() {
                let rows = &off[r * w..(r + 4) * w];
                let (r0, rest) = rows.split_at(w);
                let (r1, rest) = rest.split_at(w);
                let (r2, r3) = rest.split_at(w);
                let mut acc = [[0.0f64; B]; 4];
                for j in 0..w {
                    let tj = &top[j];
                    add_scaled(&mut acc[0], r0[j], tj);
                    add_scaled(&mut acc[1], r1[j], tj);
                    add_scaled(&mut acc[2], r2[j], tj);
                    add_scaled(&mut acc[3], r3[j], tj);
                }
                for (a, &p) in acc.iter().zip(quad) {
                    let target = &mut below[p as usize - base];
                    for l in 0..B {
                        target[l] -= a[l];
                    }
                }
                r += 4;
            }
            for &p in quads.remainder() {
                let row = &off[r * w..(r + 1) * w];
                let mut acc = [0.0f64; B];
                for (&lij, tj) in row.iter().zip(top.iter()) {
                    add_scaled(&mut acc, lij, tj);
                }
                let target = &mut below[p as usize - base];
                for l in 0..B {
                    target[l] -= acc[l];
                }
                r += 1;
            }
        }
    }

    /// `x ← L^-T x`.
    #[inline(always)]
    fn backward<const B: usize>(&self, x: &mut [[f64; B]]) {
        let mut gathered = vec![[0.0f64; B]; self.max_rows];
        for s in self.supernodes.iter().rev() {
            let (top, below) = x.split_at_mut(s.start + s.width);
            let top = &mut top[s.start..];
            let pat = &self.pattern[s.pat..s.pat + s.rows];
            let off = &self.off[s.off..s.off + s.rows * s.width];
            // Gather the rows below once, then four columns at a time with their sums in
            // registers across all rows: each entry of top sees the same subtractions in
            // the same (row) order as a row-by-row sweep, without a store and reload per row.
            let w = s.width;
            let base = s.start + s.width;
            let g = &mut gathered[..s.rows];
            for (gr, &p) in g.iter_mut().zip(pat) {
                *gr = below[p as usize - base];
            }
            let g: &[[f64; B]] = g;
            let mut j = 0;
            while j + 4 <= w {
                let mut acc = [top[j], top[j + 1], top[j + 2], top[j + 3]];
                for (r, gr) in g.iter().enumerate() {
                    let l = &off[r * w + j..r * w + j + 4];
                    sub_scaled(&mut acc[0], l[0], gr);
                    sub_scaled(&mut acc[1], l[1], gr);
                    sub_scaled(&mut acc[2], l[2], gr);
                    sub_scaled(&mut acc[3], l[3], gr);
                }
                top[j..j + 4].copy_from_slice(&acc);
                j += 4;
            }
            while j < w {
                let mut acc = top[j];
                for (r, gr) in g.iter().enumerate() {
                    sub_scaled(&mut acc, off[r * w + j], gr);
                }
                top[j] = acc;
                j += 1;
            }
            let diag = &self.diag[s.diag..];
            for j in (0..s.width).rev() {
                let d = j * (j + 1) / 2;
                let row = &diag[d..d + j + 1];
                let mut v = top[j];
                for a in v.iter_mut() {
                    *a /= row[j];
                }
                top[j] = v;
                for (&lji, ti) in row[..j].iter().zip(top.iter_mut()) {
                    sub_scaled(ti, lji, &v);
                }
            }
        }
    }
}

#[inline(always)]
fn sub_scaled<const B: usize>(acc: &mut [f64; B], a: f64, x: &[f64; B]) {
    for l in 0..B {
        acc[l] -= a * x[l];
    }
}

#[inline(always)]
fn add_scaled<const B: usize>(acc: &mut [f64; B], a: f64, x: &[f64; B]) {
    for l in 0..B {
        acc[l] += a * x[l];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::Mat;

    /// A 2-D grid Laplacian plus a shift: SPD, with real supernodes after AMD.
    fn grid(nx: usize) -> (usize, Vec<usize>, Vec<usize>, Vec<f64>) {
        let n = nx * nx;
        let (mut cp, mut ri, mut v) = (vec![0], vec![], vec![]);
        for j in 0..n {
            let (x, y) = (j % nx, j / nx);
            ri.push(j);
            v.push(4.1 + (j % 7) as f64 * 0.01);
            if x + 1 < nx {
                ri.push(j + 1);
                v.push(-1.0);
            }
            if y + 1 < nx {
                ri.push(j + nx);
                v.push(-1.0);
            }
            cp.push(ri.len());
        }
        (n, cp, ri, v)
    }

    fn apply(n: usize, cp: &[usize], ri: &[usize], v: &[f64], x: &Mat<f64>) -> Mat<f64> {
        let mut y = Mat::<f64>::zeros(n, x.ncols());
        for c in 0..x.ncols() {
            for j in 0..n {
                for p in cp[j]..cp[j + 1] {
                    let i = ri[p];
                    y[(i, c)] += v[p] * x[(j, c)];
                    if i != j {
                        y[(j, c)] += v[p] * x[(i, c)];
                    }
                }
            }
        }
        y
    }

    #[test]
    fn solves_match_the_matrix_and_do_not_depend_on_grouping() {
        let (n, cp, ri, v) = grid(40);
        let f = CholeskyFactor::new(n, &cp, &ri, &v).unwrap();
        assert!(
            f.supernodes.iter().any(|s| s.width > 4),
            "no real supernode"
        );
        let b = 15; // 8 + 4 + 2 + 1 lane groups
        let x0 = Mat::<f64>::from_fn(n, b, |i, j| ((i * 31 + j * 17) % 23) as f64 - 11.0);
        // Solve in the factor's order, then bring the result back.
        let perm = f.perm().to_vec();
        let xp0 = Mat::<f64>::from_fn(n, b, |i, j| x0[(perm[i], j)]);
        let mut xp = xp0.clone();
        f.solve_in_place(xp.as_mut());
        let mut x = Mat::<f64>::zeros(n, b);
        for i in 0..n {
            for j in 0..b {
                x[(perm[i], j)] = xp[(i, j)];
            }
        }
        let back = apply(n, &cp, &ri, &v, &x);
        let err = (&back - &x0).norm_max() / x0.norm_max();
        assert!(err < 1e-13, "relative residual {err}");
        // One column alone gives the same bits as the same column inside the block.
        for c in [0, 7, 8, 14] {
            let mut one = xp0.subcols(c, 1).to_owned();
            f.solve_in_place(one.as_mut());
            for i in 0..n {
                assert_eq!(one[(i, 0)].to_bits(), xp[(i, c)].to_bits());
            }
        }
    }
}

#[cfg(test)]
mod speed {
    use super::*;
    use faer::Mat;
    #[test]
    #[ignore]
    fn lanes_speed() {
        let nx: usize = std::env::var("HS_NX")
            .ok()
            .and_then(|x| x.parse().ok())
            .unwrap_or(190);
        let n = nx * nx;
        let (mut cp, mut ri, mut v) = (vec![0], vec![], vec![]);
        for j in 0..n {
            let (x, y) = (j % nx, j / nx);
            ri.push(j);
            v.push(8.1);
            for (dx, dy) in [(1, 0), (0, 1), (1, 1)] {
                if x + dx < nx && y + dy < nx {
                    ri.push(j + dx + dy * nx);
                    v.push(-1.0);
                }
            }
            cp.push(ri.len());
        }
        let f = CholeskyFactor::new(n, &cp, &ri, &v).unwrap();
        eprintln!("n {n} nnz {}", f.nnz());
        for b in [1usize, 2, 4, 8] {
            let mut x = Mat::<f64>::from_fn(n, b, |i, j| (i + j) as f64);
            let mut best = f64::MAX;
            for _ in 0..15 {
                let t = std::time::Instant::now();
                f.solve_group(b, x.as_mut());
                best = best.min(t.elapsed().as_secs_f64());
            }
            if b == 4 {
                let mut buf = vec![[1.0f64; 4]; n];
                let (mut tf, mut tb) = (f64::MAX, f64::MAX);
                for _ in 0..15 {
                    let t = std::time::Instant::now();
                    crate::simd::dispatch(
                        #[inline(always)]
                        || f.forward::<4>(&mut buf),
                    );
                    tf = tf.min(t.elapsed().as_secs_f64());
                    let t = std::time::Instant::now();
                    crate::simd::dispatch(
                        #[inline(always)]
                        || f.backward::<4>(&mut buf),
                    );
                    tb = tb.min(t.elapsed().as_secs_f64());
                }
                eprintln!(
                    "b 4: forward {:.3} ms, backward {:.3} ms",
                    tf * 1e3,
                    tb * 1e3
                );
            }
            eprintln!(
                "b {b}: {:.3} ms per solve, {:.3} ms per rhs, {:.2} ns per entry-rhs",
                best * 1e3,
                best * 1e3 / b as f64,
                best * 1e9 / (b * 2 * f.nnz()) as f64
            );
        }
    }
}
