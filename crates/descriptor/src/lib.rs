//! heatseek-descriptor: here is a mesh, give me one scale-invariant descriptor per vertex.
//!
//! The pipeline is `mesh → spectrum → SI-HKS`:
//!
//! * [`spectrum`] decomposes the mesh **per connected component** (each part its own K
//!   eigenpairs, capped by its size, and its own zero mode), so no part's descriptor
//!   depends on another part's size — the fix for the "disjoint parts" failure in DESIGN.md.
//! * [`refine`] subdivides components too coarse for a meaningful spectrum (CAD meshes of
//!   a few dozen vertices) and leaves out only what is noise, before [`spectrum`].
//! * [`sihks`] turns a [`ShapeSpectrum`] into the scale-invariant heat kernel signature
//!   (Bronstein & Kokkinos 2010): the analytic log-derivative of the HKS along τ = log_α t,
//!   then |DFT| along τ, keeping bins `first_bin..first_bin + bins` (default 1..=6).
//!   [`hks`] gives the plain heat kernel signature for comparison.
//! * [`describe`] = `sihks(spectrum(mesh))`: the one function ingest and query share.
//! * [`window`] chooses the τ window for a library ([`choose_window`]) from the
//!   spectra's informative bands ([`band`], or the cheap [`weyl_band`] estimate), says
//!   whether a query fits it ([`window_fit`]), and which power of two brings one that
//!   does not inside ([`placement`], applied by [`ShapeSpectrum::scale_pow2`]).
//! * [`pictures`] turns descriptors into things a person can check: per-vertex colours and
//!   the SVG signature plot (`heatseek describe`).
//!
//! ```no_run
//! use heatseek_descriptor::{describe, Params};
//! # let mesh = heatseek_mesh::TriMesh::default();
//! let d = describe(&mesh, &Params::default()).unwrap();
//! println!("{} vertices × {} numbers; vertex 0: {:?}", d.len(), d.dim, d.row(0));
//! ```
//!
//! Everything here is deterministic and single-threaded inside one mesh (faer `Par::Seq`):
//! ingest parallelises across meshes, and the same mesh must give bit-identical descriptors
//! at ingest and at query time.

pub mod local;
pub mod pictures;
pub mod refine;
pub mod roughness;
pub mod signature;
pub mod spectrum;
pub mod window;

pub use local::{local, LocalParams, TimeUnit};
pub use signature::{
    hks, hks_curves, sihks, Derivative, Descriptors, HksParams, SiHksParams, VertexCurves,
};
pub use spectrum::{
    spectrum, spectrum_from_eigenpairs, surface, whole_eigenspaces, ComponentSpectrum,
    ShapeSpectrum, SpectrumParams, Surface, DEFAULT_MIN_COMPONENT_VERTICES,
    DEFAULT_NOISE_AREA_FRACTION, DEFAULT_REFINE_FACES, DEGENERATE_GAP_REL,
};
pub use window::{
    area_normalised_window, band, band_alpha, band_union, choose_window, placement,
    pow2_superscript, readable_factor, shift_band, sihks_band, weyl_band, window_fit, Placement,
    TauWindow, WindowFit, BAND_HI_DECAY, BAND_LO_FLAT, MAX_RESCALE_EXPONENT, WINDOW_MARGIN,
};

use serde::{Deserialize, Serialize};

/// Everything that decides a mesh's descriptors: the spectrum and the SI-HKS settings.
/// It goes into the index file, so a query is always described exactly as the library was.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Params {
    /// How the eigenpairs are computed (K, mass matrix, per-component decomposition).
    pub spectrum: SpectrumParams,
    /// How the eigenpairs become SI-HKS (α, τ window, kept frequency bins).
    pub sihks: SiHksParams,
    /// The local signature for shapes in several parts (off unless an index turns it on).
    #[serde(default)]
    pub local: LocalParams,
}

/// Why a mesh could not be described.
#[derive(Debug, thiserror::Error)]
pub enum DescriptorError {
    /// The mesh has no vertices or no faces: there is no surface to diffuse heat on.
    #[error("mesh has no surface ({vertices} vertices, {faces} faces)")]
    Empty {
        /// Vertex count.
        vertices: usize,
        /// Face count.
        faces: usize,
    },
    /// A vertex position is NaN or infinite.
    #[error("vertex {0} has a non-finite position")]
    NonFinite(usize),
    /// A face refers to a vertex that does not exist.
    #[error("face {face} refers to vertex {vertex}, but the mesh has {n} vertices")]
    BadIndex {
        /// Face id.
        face: usize,
        /// The offending vertex id.
        vertex: u32,
        /// Vertex count.
        n: usize,
    },
    /// The eigensolver failed on one component.
    #[error("eigensolver failed on component {component} ({vertices} vertices): {source}")]
    Spectral {
        /// Component id (numbered as `heatseek_mesh::connected_components` does).
        component: usize,
        /// Its vertex count.
        vertices: usize,
        /// The solver's error.
        #[source]
        source: heatseek_spectral::SpectralError,
    },
    /// Nothing in the mesh can be described; the message says why (no area, every
    /// component noise, ...).
    #[error("{0}")]
    NoSurface(String),
}

/// SI-HKS descriptors of a mesh or a point cloud: `sihks(&spectrum(shape, &p.spectrum)?, &p.sihks)`.
///
/// This is the one path from a mesh to descriptors; ingest and query both call it (through
/// the index crate), so a library shape and the same shape given as a query get
/// bit-identical descriptors.
pub fn describe<'a>(
    shape: impl Into<heatseek_mesh::ShapeRef<'a>>,
    params: &Params,
) -> Result<Descriptors, DescriptorError> {
    let s = spectrum(shape, &params.spectrum)?;
    Ok(sihks(&s, &params.sihks))
}
