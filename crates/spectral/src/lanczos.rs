//! Shift-invert block Lanczos (being built; dense fallback for now).

use faer::Mat;

use crate::{EigOptions, EigStats, Laplacian, SpectralError};

pub(crate) fn solve(
    lap: &Laplacian,
    sqrt_a: &[f64],
    null: &Mat<f64>,
    wanted: usize,
    _opts: &EigOptions,
    stats: &mut EigStats,
) -> Result<(Vec<f64>, Mat<f64>), SpectralError> {
    stats.dense = true;
    crate::eigs::dense_path(lap, sqrt_a, null, wanted)
}
