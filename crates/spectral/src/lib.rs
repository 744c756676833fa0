//! heatseek-spectral: here is a mesh, give me its vibration modes.
//!
//! [`laplacian`] builds the cotangent stiffness W and a lumped mass A (libigl conventions);
//! [`robust_laplacian`] Sharp & Crane's robust Laplacian (tufted cover, intrinsic Delaunay)
//! for non-manifold meshes, soups and slivers ([`LaplacianKind`] chooses); [`cloud`] the
//! point-cloud Laplacian built on it (local tangent-plane Delaunay triangulations);
//! [`eigs`] returns the k smallest eigenpairs of `W φ = λ A φ`, ascending, A-orthonormal,
//! with every connected component's zero mode exactly separated; [`quality`] measures the
//! result (residual and A-orthogonality); [`implicit_fairing`] one backward-Euler step of
//! mean-curvature flow under an operator (the descriptor's denoising step).
//!
//! ```
//! use heatseek_spectral::{eigs, laplacian, quality, EigOptions, MassKind};
//! let sphere = heatseek_mesh::subdivide::icosphere(2);
//! let lap = laplacian(&sphere, MassKind::Barycentric);
//! let ep = eigs(&lap, 4, &EigOptions::default()).unwrap();
//! assert_eq!(ep.values[0], 0.0);
//! assert!((ep.values[1] - 2.0).abs() < 0.05); // l(l+1) for l = 1 on the unit sphere
//! let q = quality(&lap, &ep);
//! assert!(q.residual < 1e-10 && q.orthogonality < 1e-10);
//! ```

pub mod cloud;
mod dense;
mod eigs;
mod factor;
pub mod fairing;
mod lanczos;
pub mod laplacian;
pub mod robust;
pub mod simd;

pub use eigs::{
    eigs, eigs_definite, eigs_with_stats, quality, EigOptions, EigStats, Eigenpairs, Quality,
};
pub use fairing::implicit_fairing;
pub use laplacian::{laplacian, Laplacian, MassKind};
pub use robust::{robust_laplacian, robust_laplacian_with_stats, RobustStats};

/// Which discrete Laplace–Beltrami operator to build.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum LaplacianKind {
    /// The cotangent Laplacian of the mesh as given ([`laplacian`], libigl's), with the
    /// chosen lumped mass. Weights go negative across obtuse pairs of triangles.
    #[default]
    Cotan,
    /// Sharp & Crane's robust Laplacian ([`robust_laplacian`]: tufted cover, intrinsic
    /// Delaunay, cotangent weights all ≥ 0, barycentric mass of the intrinsic triangles);
    /// the mass choice does not apply.
    Robust,
}

impl LaplacianKind {
    /// The operator of `mesh` of this kind (`mass` applies to [`LaplacianKind::Cotan`]).
    pub fn build(self, mesh: &heatseek_mesh::TriMesh, mass: MassKind) -> Laplacian {
        match self {
            LaplacianKind::Cotan => laplacian(mesh, mass),
            LaplacianKind::Robust => robust_laplacian(mesh, robust::DEFAULT_MOLLIFY),
        }
    }

    /// "cotan" or "robust".
    pub fn name(self) -> &'static str {
        match self {
            LaplacianKind::Cotan => "cotan",
            LaplacianKind::Robust => "robust",
        }
    }
}

/// What can go wrong computing a spectrum.
#[derive(Debug, thiserror::Error)]
pub enum SpectralError {
    /// A vertex has zero (or non-finite) lumped mass: unreferenced, or only in degenerate
    /// faces. The mesh should have been cleaned by `heatseek_mesh::load`.
    #[error("vertex {vertex} has mass {mass} (unreferenced or only in degenerate faces)")]
    BadMass {
        /// The vertex.
        vertex: usize,
        /// Its mass.
        mass: f64,
    },
    /// The stiffness matrix is not n×n for n masses, or holds NaN/infinity.
    #[error("invalid Laplacian: {0}")]
    Invalid(String),
    /// The sparse Cholesky factorization of the shifted operator failed.
    #[error("sparse Cholesky factorization failed: {0}")]
    Factorization(String),
    /// The dense eigensolver failed.
    #[error("dense eigensolver failed: {0}")]
    Dense(String),
    /// Lanczos did not converge within `max_restarts`.
    #[error(
        "Lanczos did not converge: {converged} of {wanted} eigenpairs after {restarts} restarts"
    )]
    NoConvergence {
        /// Converged pairs.
        converged: usize,
        /// Wanted pairs.
        wanted: usize,
        /// Restarts done.
        restarts: usize,
    },
}
