//! Small dense kernels: the symmetric eigensolver (always sequential, so results do not
//! depend on the rayon pool) and helpers.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::evd::{self_adjoint_evd, self_adjoint_evd_scratch, ComputeEigenvectors};
use faer::{Mat, MatRef, Par};

use crate::SpectralError;

/// Eigen-decomposition of a symmetric matrix (lower triangle read), eigenvalues ascending.
/// Runs with `Par::Seq`: bit-identical whatever the thread pool.
pub(crate) fn sym_eig(a: MatRef<'_, f64>) -> Result<(Vec<f64>, Mat<f64>), SpectralError> {
    let n = a.nrows();
    let mut s = faer::diag::Diag::<f64>::zeros(n);
    let mut u = Mat::<f64>::zeros(n, n);
    let req =
        self_adjoint_evd_scratch::<f64>(n, ComputeEigenvectors::Yes, Par::Seq, Default::default());
    let mut buf = MemBuffer::try_new(req).map_err(|e| SpectralError::Dense(format!("{e:?}")))?;
    self_adjoint_evd(
        a,
        s.as_mut(),
        Some(u.as_mut()),
        Par::Seq,
        MemStack::new(&mut buf),
        Default::default(),
    )
    .map_err(|e| SpectralError::Dense(format!("{e:?}")))?;
    let vals = (0..n).map(|i| s[i]).collect();
    Ok((vals, u))
}
