//! The generalized eigenproblem `W φ = λ A φ`: options, results, quality, and the driver
//! that picks the dense or the shift-invert Lanczos path.

use std::time::Instant;

use faer::Mat;

use crate::{dense, lanczos, Laplacian, SpectralError};

/// Eigensolver options. `Default` converges every shared mesh to the accuracy.
#[derive(Clone, Debug, PartialEq)]
pub struct EigOptions {
    /// Shift σ of shift-invert, *relative* to the operator's scale `s = tr(C)/n`
    /// (C = A^-½ W A^-½; s scales as 1/length², like the eigenvalues), capped at 16× the
    /// median of C's diagonal so that a few vertices of almost no mass cannot set it:
    /// σ = `shift`·s. Must be negative so that `C − σI` is positive definite. Default −1e-6
    /// (for the cat reference pose, σ ≈ −1.3 against λ₁ ≈ 18).
    pub shift: f64,
    /// Convergence tolerance: a Ritz pair (θ, y) of `(C − σI)^-1` is accepted when its
    /// residual norm `‖(C − σI)^-1 ψ − θ ψ‖ ≤ tol · θ`. This bounds the backward error of
    /// the eigenpair of C by about `tol · ‖C − σI‖ / λ`-relative terms; 1e-12 gives
    /// residuals (the measure, [`Quality::residual`]) of 6e-12–2e-11 on the shared
    /// meshes, against a limit of 1e-10 (3e-11 gave 5e-10 on the horse). Default 1e-12.
    pub tol: f64,
    /// Restarts before giving up with [`SpectralError::NoConvergence`]. Default 300.
    pub max_restarts: usize,
    /// Meshes (connected pieces of the problem) with fewer unknowns than this take the dense
    /// path (faer's dense self-adjoint eigensolver on C). Default 800.
    pub dense_below: usize,
    /// Block size of the block Lanczos: the number of right-hand sides solved at once, and the
    /// largest eigenvalue multiplicity found without relying on rounding. Default 4
    /// (measured: fewer operator applications and less time than 8 or 16 on the shared
    /// meshes; icosphere multiplicities are at most 5 and are still found in full).
    pub block_size: usize,
    /// Maximum Krylov basis size; 0 picks `max(2k, k + 4·block)` rounded up to the block size.
    pub basis_size: usize,
    /// Seed of the deterministic random start block.
    pub seed: u64,
}

impl Default for EigOptions {
    fn default() -> Self {
        Self {
            shift: -1e-6,
            tol: 1e-12,
            max_restarts: 300,
            dense_below: 800,
            block_size: 4,
            basis_size: 0,
            seed: 0x5eed_4ea7_5eec,
        }
    }
}

/// The k smallest eigenpairs of `W φ = λ A φ`.
#[derive(Clone, Debug)]
pub struct Eigenpairs {
    /// Eigenvalues, ascending. Zero modes (one per connected component) are exactly 0.0.
    pub values: Vec<f64>,
    /// Eigenvectors as columns, n × k, A-orthonormal (ΦᵀAΦ = I).
    pub vectors: Mat<f64>,
}

impl Eigenpairs {
    /// Number of eigenpairs.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// True when no eigenpair was asked for.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }
}

/// What the solver did: for timings tables and the CLI.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct EigStats {
    /// True when the dense path was taken.
    pub dense: bool,
    /// Connected components found in W's pattern (= exact zero eigenvalues).
    pub components: usize,
    /// Absolute shift σ used (0 on the dense path).
    pub shift: f64,
    /// Seconds in the symbolic + numeric sparse Cholesky factorization.
    pub factorization_s: f64,
    /// Seconds in Lanczos (solves, orthogonalization, Ritz extraction) or the dense solve.
    pub lanczos_s: f64,
    /// Seconds of `lanczos_s` in the triangular solves.
    pub solve_s: f64,
    /// Seconds of `lanczos_s` in orthogonalization (Gram–Schmidt passes and block QR).
    pub orthogonalization_s: f64,
    /// Seconds of `lanczos_s` in Rayleigh–Ritz (dense eigensolves of T, basis rotations).
    pub ritz_s: f64,
    /// Seconds of `lanczos_s` in the last step: Ritz vectors in mesh order, their
    /// orthonormality check (and the Rayleigh–Ritz with C when it fails).
    pub finish_s: f64,
    /// Full Gram–Schmidt passes over the basis (one per block when the local pass suffices).
    pub full_passes: usize,
    /// Basis columns read by the first full Gram product of each block, summed.
    pub gram_columns: usize,
    /// Basis columns the full passes' updates used (those with a component above DROP).
    pub update_columns: usize,
    /// Thick restarts done.
    pub restarts: usize,
    /// Ritz pairs locked (converged at a restart, then kept out of T).
    pub locked: usize,
    /// Rayleigh–Ritz convergence tests (at full basis, and at predicted points mid-fill).
    pub ritz_checks: usize,
    /// Columns to which `(C − σI)^-1` was applied.
    pub operator_applications: usize,
    /// Stored entries of the Cholesky factor.
    pub factor_nnz: usize,
    /// Krylov basis size and block size used.
    pub basis_size: usize,
    /// Block size used.
    pub block_size: usize,
}

/// How good a set of eigenpairs is.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Quality {
    /// `max_i ‖Wφ_i − λ_i Aφ_i‖₂ / (‖W‖₁ · ‖φ_i‖_A)` — the definition (‖W‖₁ the max
    /// column sum). Not scale-invariant (φ carries 1/length), so compare it on unit-size meshes.
    pub residual: f64,
    /// `max_i ‖Wφ_i − λ_i Aφ_i‖₂ / ((‖W‖₁ + |λ_i|·max A) ‖φ_i‖₂)`: the normwise backward
    /// error of the pencil; scale-invariant.
    pub backward_error: f64,
    /// `max |ΦᵀAΦ − I|`.
    pub orthogonality: f64,
}

/// The k smallest eigenpairs of `W φ = λ A φ` (k capped at n), ascending, A-orthonormal.
///
/// A problem whose stiffness pattern has c connected components returns c eigenvalues that
/// are exactly 0.0, with the exact null vectors (the A-normalized indicator of each
/// component, in component order of lowest vertex). They are known in closed form, so they
/// are deflated from the start and never need to converge.
pub fn eigs(lap: &Laplacian, k: usize, opts: &EigOptions) -> Result<Eigenpairs, SpectralError> {
    eigs_with_stats(lap, k, opts).map(|(e, _)| e)
}

/// [`eigs`], also returning what the solver did (timings per stage, restarts).
pub fn eigs_with_stats(
    lap: &Laplacian,
    k: usize,
    opts: &EigOptions,
) -> Result<(Eigenpairs, EigStats), SpectralError> {
    solve_pencil(lap, k, opts, true)
}

/// The k smallest eigenpairs of a positive definite pencil `W φ = λ A φ`, such as a
/// Laplacian with the Dirichlet condition (the boundary vertices' rows and columns
/// removed, [`crate::laplacian::dirichlet`]): no zero modes are assumed or deflated.
pub fn eigs_definite(
    lap: &Laplacian,
    k: usize,
    opts: &EigOptions,
) -> Result<Eigenpairs, SpectralError> {
    solve_pencil(lap, k, opts, false).map(|(e, _)| e)
}

fn solve_pencil(
    lap: &Laplacian,
    k: usize,
    opts: &EigOptions,
    zero_modes: bool,
) -> Result<(Eigenpairs, EigStats), SpectralError> {
    let n = lap.len();
    validate(lap)?;
    let k = k.min(n);
    let (labels, count) = if zero_modes {
        components(lap)
    } else {
        (vec![0; n], 0)
    };
    let mut stats = EigStats {
        components: count,
        ..Default::default()
    };
    let sqrt_a: Vec<f64> = lap.mass.iter().map(|a| a.sqrt()).collect();
    // Null vectors of C: ψ_c = A^½ 1_c / sqrt(area_c).
    let mut comp_area = vec![0.0f64; count];
    let mut null = Mat::<f64>::zeros(n, count);
    if count > 0 {
        for (i, &l) in labels.iter().enumerate() {
            comp_area[l as usize] += lap.mass[i];
        }
        for (i, &l) in labels.iter().enumerate() {
            null[(i, l as usize)] = sqrt_a[i] / comp_area[l as usize].sqrt();
        }
    }
    let wanted = k.saturating_sub(count);
    let nc = count.min(k);

    let t0 = Instant::now();
    let (vals, psi) = if wanted == 0 {
        (Vec::new(), Mat::<f64>::zeros(n, 0))
    } else if n < opts
        .dense_below
        .max(2 * wanted + 2 * opts.block_size + count)
    {
        stats.dense = true;
        dense_path(lap, &sqrt_a, &null, wanted)?
    } else {
        // Run inside the pool: called from a thread outside it, every parallel kernel of the
        // solve would otherwise be injected from outside and waited for (a futex round trip
        // per call, measured ≈ 6% of the solve with one thread).
        let stats = &mut stats;
        rayon::scope(|_| lanczos::solve(lap, &sqrt_a, &null, wanted, opts, stats))?
    };
    stats.lanczos_s = t0.elapsed().as_secs_f64() - stats.factorization_s;

    // Assemble: zero modes first, then the rest ascending; φ = A^-½ ψ.
    let mut values = Vec::with_capacity(k);
    values.extend(std::iter::repeat_n(0.0, nc));
    values.extend_from_slice(&vals);
    let mut vectors = Mat::<f64>::zeros(n, k);
    for (j, out) in vectors.col_iter_mut().enumerate() {
        let src = if j < nc { null.col(j) } else { psi.col(j - nc) };
        for ((o, &x), &s) in out.iter_mut().zip(src.iter()).zip(&sqrt_a) {
            *o = x / s;
        }
    }
    Ok((Eigenpairs { values, vectors }, stats))
}

fn validate(lap: &Laplacian) -> Result<(), SpectralError> {
    let n = lap.len();
    let w = &lap.stiffness;
    if w.rows() != n || w.cols() != n || !w.is_csc() {
        return Err(SpectralError::Invalid(format!(
            "stiffness is {}x{} ({}), mass has {n} entries",
            w.rows(),
            w.cols(),
            if w.is_csc() { "CSC" } else { "CSR" }
        )));
    }
    if w.data().iter().any(|x| !x.is_finite()) {
        return Err(SpectralError::Invalid(
            "stiffness holds NaN or infinity".into(),
        ));
    }
    for (vertex, &mass) in lap.mass.iter().enumerate() {
        if !(mass.is_finite() && mass > 0.0) {
            return Err(SpectralError::BadMass { vertex, mass });
        }
    }
    Ok(())
}

/// Connected components of W's sparsity pattern: labels in order of each component's lowest
/// vertex.
pub(crate) fn components(lap: &Laplacian) -> (Vec<u32>, usize) {
    let n = lap.len();
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    for (j, col) in lap.stiffness.outer_iterator().enumerate() {
        for (i, _) in col.iter() {
            let (a, b) = (find(&mut parent, i), find(&mut parent, j));
            if a != b {
                parent[a.max(b)] = a.min(b);
            }
        }
    }
    let mut labels = vec![u32::MAX; n];
    let mut count = 0usize;
    for i in 0..n {
        let r = find(&mut parent, i);
        if labels[r] == u32::MAX {
            labels[r] = count as u32;
            count += 1;
        }
        labels[i] = labels[r];
    }
    (labels, count)
}

/// Dense C = A^-½ W A^-½; its eigenvectors are projected off the exact null space.
pub(crate) fn dense_path(
    lap: &Laplacian,
    sqrt_a: &[f64],
    null: &Mat<f64>,
    wanted: usize,
) -> Result<(Vec<f64>, Mat<f64>), SpectralError> {
    let n = lap.len();
    let c = null.ncols();
    let mut cm = Mat::<f64>::zeros(n, n);
    for (j, col) in lap.stiffness.outer_iterator().enumerate() {
        for (i, &v) in col.iter() {
            cm[(i, j)] = v / (sqrt_a[i] * sqrt_a[j]);
        }
    }
    let (vals, u) = dense::sym_eig(cm.as_ref())?;
    // The c smallest are the (numerically ~0) null space; skip them.
    let mut psi = Mat::<f64>::zeros(n, wanted);
    let mut out = Vec::with_capacity(wanted);
    for j in 0..wanted {
        let src = c + j;
        let mut v: Vec<f64> = (0..n).map(|i| u[(i, src)]).collect();
        for q in 0..c {
            let d: f64 = (0..n).map(|i| null[(i, q)] * v[i]).sum();
            for (i, x) in v.iter_mut().enumerate() {
                *x -= d * null[(i, q)];
            }
        }
        let nrm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        for (i, x) in v.iter().enumerate() {
            psi[(i, j)] = x / nrm;
        }
        out.push(vals[src].max(0.0));
    }
    Ok((out, psi))
}

/// Residual and A-orthogonality of `ep` (see [`Quality`] for the definitions).
pub fn quality(lap: &Laplacian, ep: &Eigenpairs) -> Quality {
    let n = lap.len();
    let k = ep.values.len();
    let w = &lap.stiffness;
    let w1 = w
        .outer_iterator()
        .map(|c| c.iter().map(|(_, v)| v.abs()).sum::<f64>())
        .fold(0.0f64, f64::max);
    let amax = lap.mass.iter().copied().fold(0.0f64, f64::max);
    let mut q = Quality::default();
    let mut wphi = vec![0.0f64; n];
    for j in 0..k {
        let lam = ep.values[j];
        wphi.iter_mut().for_each(|x| *x = 0.0);
        for (c, col) in w.outer_iterator().enumerate() {
            let pc = ep.vectors[(c, j)];
            for (i, &v) in col.iter() {
                wphi[i] += v * pc;
            }
        }
        let mut r2 = 0.0;
        let mut pa = 0.0;
        let mut p2 = 0.0;
        for (i, &wp) in wphi.iter().enumerate() {
            let p = ep.vectors[(i, j)];
            let r = wp - lam * lap.mass[i] * p;
            r2 += r * r;
            pa += p * p * lap.mass[i];
            p2 += p * p;
        }
        let r = r2.sqrt();
        q.residual = q.residual.max(r / (w1 * pa.sqrt()));
        q.backward_error = q
            .backward_error
            .max(r / ((w1 + lam.abs() * amax) * p2.sqrt()));
    }
    // ΦᵀAΦ − I
    let mut aphi = Mat::<f64>::zeros(n, k);
    for j in 0..k {
        for i in 0..n {
            aphi[(i, j)] = lap.mass[i] * ep.vectors[(i, j)];
        }
    }
    let g = ep.vectors.transpose() * &aphi;
    for i in 0..k {
        for j in 0..k {
            let e = g[(i, j)] - if i == j { 1.0 } else { 0.0 };
            q.orthogonality = q.orthogonality.max(e.abs());
        }
    }
    q
}
