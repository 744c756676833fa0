//! heatseek-index: here are a library's descriptors, give me words, bags and one file.
//!
//! * [`Vocabulary`]: k-means words in descriptor space (k-means++ seeding from a fixed
//!   seed, Lloyd to convergence or a cap; deterministic whatever the thread count) and the
//!   soft-quantised, area-weighted bag of features (Shape Google). Nearest words through a
//!   kiddo k-d tree ([`vocab::WordSearch`]).
//! * [`Distance`]: L1 (default), L2, tf-idf between bags; [`distance::idf`].
//! * [`Index`]: parameters, vocabulary, one [`ShapeRecord`] per shape, skipped files, idf;
//!   [`Index::save`] writes it atomically, [`Index::open`] refuses wrong magic, newer
//!   versions, checksum mismatches and truncation, each with its own message ([`format`]).
//! * [`lock::LibraryWriter`]: one writer at a time per library file (an advisory lock
//!   beside it) and a check before the rename that the file is still the one read.
//! * [`Index::bag_for_mesh`]: THE function that turns a mesh into a bag. Ingest and query
//!   both call it (through [`describe_mesh`] + [`Index::bag_for_descriptors`]), so a library
//!   shape given as a query gets a bit-identical bag. A mesh whose τ band does not fit the
//!   library's window is described as if scaled by the power of two that centres it there
//!   ([`describe_spectrum`]): the same bag as at the library's scale, at any scale.
//!
//! The k-d tree over the bags is not stored: the query crate builds its search structure
//! from the bags on open (cheap next to reading them) so the file stays a plain list.
//!
//! ```
//! use heatseek_index::{Vocabulary, Distance};
//! // 200 two-dimensional samples around two centres.
//! let mut s = Vec::new();
//! for i in 0..200 { let c = if i % 2 == 0 { 0.0 } else { 10.0 }; s.extend([c + (i % 7) as f32 * 0.01, c]); }
//! let voc = Vocabulary::train(&s, 2, &vec![1.0; 200], 2, 7).unwrap();
//! let bag = voc.bag_rows(&[0.0, 0.0], &[1.0]).unwrap();
//! assert!((bag.iter().sum::<f32>() - 1.0).abs() < 1e-6);
//! assert_eq!(Distance::L1.eval(&bag, &bag, &[1.0, 1.0]), 0.0);
//! ```

mod assign;
pub mod distance;
pub mod expansion;
pub mod format;
pub mod legacy;
pub mod lock;
pub mod views;
pub mod vocab;

use std::path::{Path, PathBuf};
use std::time::Instant;

use heatseek_descriptor::refine::Refinement;
use heatseek_descriptor::{DescriptorError, Descriptors, Params, ShapeSpectrum, TauWindow};
use heatseek_mesh::ShapeRef;
use serde::{Deserialize, Serialize};

pub use distance::{
    local_distance, nearest_view, part_alone, pieces_distance, pieces_of_one_object, pieces_rule,
    pieces_through_views, shape_distance, Distance, ShapeBags, LOCAL_SCALE,
};
pub use expansion::{expand, median_class_size, Expansion};
pub use format::FormatError;
pub use views::{describe_plane_views, describe_views, is_open, ViewParams};
pub use vocab::{Assignment, VocabError, Vocabulary, SIGMA_FACTOR};

/// The index file's container kind: magic `HSXINDEX`, format version 10 (version 2 added
/// per-component part bags and `IndexParams::part_matching`; version 3 the refinement of
/// coarse meshes, the choice of Laplacian in `SpectrumParams`, and the local signature
/// (`Params::local`, `Index::local_vocabulary`, `ShapeRecord::local`); version 4 the fairing
/// step `SpectrumParams::fairing`; version 5 `SpectrumParams::fairing_only_noisy`, and
/// fairing of noisy meshes by default; version 6 `IndexParams::standardise`,
/// `Vocabulary::scale` and 8 SI-HKS bins; version 7 [`Distance::Hellinger`], the default
/// of new indexes; version 8 the partial views ([`IndexParams::views`],
/// [`ShapeRecord::views`]); version 9 the plane views ([`ViewParams::plane_fraction`],
/// [`ShapeRecord::plane_views`]); version 10 the local bags' weight cap
/// (`LocalParams::weight_cap`). Version 6 to 9 files are read as they were written (6 and
/// 7 without views, keeping the distance they were built with; 8 without plane views; 9
/// with uncapped local weights); older files are refused with a message that says how to
/// rebuild them, see [`IndexError::Outdated`]. A build that reads only version 9 refuses a
/// version 10 file as newer, rather than misreading it).
pub const INDEX_FORMAT: format::Kind = format::Kind {
    magic: *b"HSXINDEX",
    version: 10,
    oldest: 6,
    what: "heatseek index",
};

/// The largest idf weight an index may hold (see [`Index::validate`]).
const IDF_MAX: f32 = 64.0;

/// Whether `b` can be a stored bag: non-negative finite numbers summing to at most 1 (up to
/// f32 rounding). Anything else, in a damaged or forged file, could make distances
/// overflow to infinity (an index_file fuzz finding: entries near 1e38 under Hellinger).
fn is_bag(b: &[f32]) -> bool {
    b.iter().all(|x| x.is_finite() && *x >= 0.0) && b.iter().sum::<f32>() <= 1.0 + 1e-3
}

/// The index's fairing step (`SpectrumParams::fairing`, in units of each part's area),
/// applied by default only to meshes that look noisy (`fairing_only_noisy`). Fixed before
/// measuring (about a third of a squared edge on the shared poses; docs/passes.md, sixth
/// and seventh passes): on the development poses noise 0.79 → 0.98 and shot noise 0.87 → 0.98 with the
/// clean shapes described as given.
pub const DEFAULT_FAIRING: f64 = 1e-4;

/// At most this many part bags per shape (its largest components by area). A shape broken
/// into more pieces than that is mostly described by its largest ones, and every part is one
/// more row to search, so the cap bounds search cost at (1 + MAX_PARTS) rows per shape.
pub const MAX_PARTS: usize = 8;

/// A component holding less than this fraction of a shape's valid area gets no part bag:
/// a crumb's bag is a few vertices' words, which would match anything, and matching a
/// crumb must not be able to make two unrelated shapes look identical.
pub const MIN_PART_FRACTION: f64 = 0.02;

/// The scale range heatseek promises queries may have relative to the library (DESIGN.md:
/// 0.01× to 100×); the τ window keeps margin for it.
pub const DEFAULT_SCALE_RANGE: (f64, f64) = (0.01, 100.0);

/// Every parameter that changes a bag. Stored in the index so a query is always computed
/// exactly as the library was.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IndexParams {
    /// Spectrum and SI-HKS settings, including the τ window chosen for the library.
    pub descriptor: Params,
    /// Number of words V.
    pub vocab_size: usize,
    /// How many descriptors (area-weighted sample across the library) train the words.
    pub sample_cap: usize,
    /// Seed of the sample and of k-means++.
    pub seed: u64,
    /// Default distance between bags ([`Distance::Hellinger`] for new indexes, L1 in the
    /// absolute-time preset and in indexes of format 6).
    pub distance: Distance,
    /// The scale range (relative to the library) the τ window keeps margin for.
    pub scale_range: (f64, f64),
    /// Part-aware matching: the distance between two shapes is the smallest of whole vs
    /// whole, each query part vs the library whole, and the query whole vs each library
    /// part ([`shape_distance`]), so a shape with a piece added or missing still matches
    /// its source. False = the plain whole-bag distance.
    pub part_matching: bool,
    /// Whether the SI-HKS words are trained, and rows bagged, with every frequency bin
    /// scaled to unit standard deviation over the training sample
    /// ([`Vocabulary::train_standardised`]). The local vocabulary is not.
    pub standardise: bool,
    /// The partial views each library shape is also described by ([`views`]).
    pub views: ViewParams,
}

/// SI-HKS frequency bins of an index (1..=8). With [`IndexParams::standardise`], bins 7
/// and 8 add to the first six what the first six alone did not show: on the development
/// sets 0.963 → 0.967 (poses, cat + horse) and 0.919 → 0.931 (synth); 8 bins without the
/// scaling, or 12 with it, did not gain (docs/passes.md, eighth pass).
pub const INDEX_SIHKS_BINS: usize = 8;

impl Default for IndexParams {
    fn default() -> Self {
        Self {
            descriptor: Params {
                sihks: heatseek_descriptor::SiHksParams {
                    bins: INDEX_SIHKS_BINS,
                    ..heatseek_descriptor::SiHksParams::area_normalised()
                },
                local: heatseek_descriptor::LocalParams::standard(),
                spectrum: heatseek_descriptor::SpectrumParams {
                    fairing: DEFAULT_FAIRING,
                    fairing_only_noisy: true,
                    ..Default::default()
                },
            },
            vocab_size: 48,
            sample_cap: 100_000,
            seed: 0x4845_4154_5345_454b, // "HEATSEEK"
            distance: Distance::Hellinger,
            scale_range: DEFAULT_SCALE_RANGE,
            part_matching: true,
            standardise: true,
            views: ViewParams::default(),
        }
    }
}

impl IndexParams {
    /// The defaults in absolute time (SI-HKS as the paper defines it, heatseek's index
    /// before area-normalised time): the τ window is chosen with margin for
    /// [`IndexParams::scale_range`], and a shape beyond it is rescaled by a power of two
    /// ([`describe_spectrum`]).
    pub fn absolute_time() -> Self {
        Self {
            descriptor: Params::default(),
            standardise: false,
            distance: Distance::L1,
            ..Self::default()
        }
    }

    /// The scale range the τ window must hold a shape's band over: none with
    /// area-normalised SI-HKS (a part's band does not move when it is scaled), else
    /// [`IndexParams::scale_range`].
    pub fn window_scale_range(&self) -> (f64, f64) {
        if self.descriptor.sihks.area_normalised {
            (1.0, 1.0)
        } else {
            self.scale_range
        }
    }
}

/// The bag of one connected component of a shape (a "part").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PartBag {
    /// The component's share of the shape's valid (described) area, in (0, 1].
    pub area_fraction: f32,
    /// Its bag: soft, area-weighted over the component's valid vertices, sums to 1.
    pub bag: Vec<f32>,
}

/// The local-signature bags of a shape ([`heatseek_descriptor::local`]): its whole bag in
/// units of the whole shape's area and its part bags in each part's own, over the index's
/// local vocabulary. Only compared when a query comes in several parts
/// ([`shape_distance`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LocalBags {
    /// The whole shape's bag.
    pub bag: Vec<f32>,
    /// Its components' bags, as [`ShapeRecord::parts`] (same components, same order).
    pub parts: Vec<PartBag>,
}

impl ShapeRecord {
    /// Its bags as a [`ShapeBags`]: the library side of [`shape_distance`], or the query
    /// side when a stored shape is ranked as a query (query expansion).
    pub fn as_bags(&self) -> ShapeBags<'_> {
        ShapeBags {
            bag: &self.bag,
            parts: &self.parts,
            local: self.local.as_ref(),
            views: &self.views,
            plane_views: &self.plane_views,
            open: is_open(self.open_boundary),
        }
    }
}

impl MeshBag {
    /// Its bags as a [`ShapeBags`], the query side of [`shape_distance`].
    pub fn as_bags(&self) -> ShapeBags<'_> {
        ShapeBags {
            bag: &self.bag,
            parts: &self.parts,
            local: self.local.as_ref(),
            views: &self.views,
            plane_views: &self.plane_views,
            open: is_open(self.open_boundary),
        }
    }
}

impl LocalBags {
    /// These bags as a [`ShapeBags`] (with no local bags of their own).
    pub fn as_bags(&self) -> ShapeBags<'_> {
        ShapeBags {
            bag: &self.bag,
            parts: &self.parts,
            local: None,
            views: &[],
            plane_views: &[],
            open: false,
        }
    }
}

/// One indexed shape.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShapeRecord {
    /// Stable id (never reused after a removal).
    pub id: u32,
    /// Source path relative to the collection root, '/' separated.
    pub path: String,
    /// Class label.
    pub class: String,
    /// Vertex count after loading/repair.
    pub vertices: u32,
    /// Face count after loading/repair.
    pub faces: u32,
    /// Connected components.
    pub components: u32,
    /// The bag of features (V numbers summing to 1).
    pub bag: Vec<f32>,
    /// Bags of its components, largest first (see [`Index::parts_for_descriptors`]);
    /// empty for a shape with one described component.
    pub parts: Vec<PartBag>,
    /// Its local-signature bags (indexes with a local vocabulary).
    pub local: Option<LocalBags>,
    /// The shape's informative τ band (from its spectrum), at the scale of its file.
    pub band: (f64, f64),
    /// Whether its bag is reliable: the band fits the index's τ window (with the margin)
    /// as given, or after the power-of-two rescale [`describe_spectrum`] applied
    /// (`heatseek_descriptor::placement(band, window)` says which). Shapes that fit but
    /// not over the whole promised scale range are named in the ingest summary instead.
    pub fits_window: bool,
    /// blake3 of the source file's bytes (hex), for incremental re-indexing.
    pub content_hash: String,
    /// Bags of its partial views ([`IndexParams::views`]); empty without views.
    pub views: Vec<Vec<f32>>,
    /// Bags of its plane views ([`ViewParams::plane_fraction`]); empty without them.
    pub plane_views: Vec<Vec<f32>>,
    /// Its longest boundary loop over √area ([`views::OPEN_FROM`]); 0 when closed.
    pub open_boundary: f32,
}

/// A file that could not be indexed, and why.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Skipped {
    /// Path relative to the collection root (or as given).
    pub path: String,
    /// What went wrong (the loader's or solver's message).
    pub reason: String,
}

/// A searchable library of shapes: everything a query needs, in one file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Index {
    /// The parameters that produced every bag.
    pub params: IndexParams,
    /// The words.
    pub vocabulary: Vocabulary,
    /// The words of the local signature (when `params.descriptor.local` is on).
    pub local_vocabulary: Option<Vocabulary>,
    /// One record per indexed shape, sorted by path.
    pub shapes: Vec<ShapeRecord>,
    /// Files that were skipped, with reasons.
    pub skipped: Vec<Skipped>,
    /// Inverse document frequencies (one per word) for [`Distance::TfIdf`].
    pub idf: Vec<f32>,
}

/// Time spent turning one mesh into a bag (seconds).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BagTimings {
    /// Laplacian + eigensolve.
    pub spectrum_s: f64,
    /// SI-HKS from the eigenpairs.
    pub sihks_s: f64,
    /// Soft quantisation into the bag.
    pub bag_s: f64,
}

/// Descriptors of one mesh plus what the index needs to know about its spectrum.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Described {
    /// Per-vertex SI-HKS (with vertex areas).
    pub descriptors: Descriptors,
    /// Informative τ band of the spectrum, at the mesh's own scale.
    pub band: (f64, f64),
    /// k: the descriptors are those of the mesh scaled by 2^k, whose band (`band` + 2k)
    /// sits in the window; 0 when the band fits as given.
    pub rescaled_by: i32,
    /// Connected components the spectrum saw.
    pub components: u32,
    /// The local signature, when the parameters ask for it.
    pub local: Option<LocalDescribed>,
    /// SI-HKS of its partial views (library shapes only, [`describe_views`]; empty for a
    /// query and without views).
    pub views: Vec<Descriptors>,
    /// SI-HKS of its plane views (library shapes only, [`describe_plane_views`]).
    pub plane_views: Vec<Descriptors>,
    /// The mesh's longest boundary loop over √area (0 for a closed mesh, a point cloud,
    /// or descriptors made from a spectrum alone).
    pub open_boundary: f32,
    /// What was refined or left out as noise before the spectrum
    /// (`heatseek_descriptor::refine`); its `note()` is the per-file line.
    pub refinement: Refinement,
    /// Spectrum and SI-HKS time.
    pub timings: BagTimings,
}

/// Per-vertex local signatures of a mesh ([`heatseek_descriptor::local`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LocalDescribed {
    /// In units of the whole shape's area (for the whole bag).
    pub whole: Descriptors,
    /// In units of each part's own area (for part bags); `None` for one component,
    /// where the two are the same.
    pub parts: Option<Descriptors>,
}

/// The bag of one mesh, as [`Index::bag_for_mesh`] returns it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MeshBag {
    /// V numbers summing to 1.
    pub bag: Vec<f32>,
    /// Bags of its components, largest first; empty for one described component.
    pub parts: Vec<PartBag>,
    /// Its local-signature bags (indexes with a local vocabulary).
    pub local: Option<LocalBags>,
    /// Bags of its partial views (from [`Described::views`]; empty for a query).
    pub views: Vec<Vec<f32>>,
    /// Bags of its plane views (from [`Described::plane_views`]; empty for a query).
    pub plane_views: Vec<Vec<f32>>,
    /// Its longest boundary loop over √area ([`Described::open_boundary`]).
    pub open_boundary: f32,
    /// The mesh's informative τ band, at its own scale.
    pub band: (f64, f64),
    /// k: the bag is that of the mesh scaled by 2^k (0 when its band fits as given).
    pub rescaled_by: i32,
    /// Whether the band, moved by the rescale, lies inside the index's τ window with
    /// margin. False only for a band wider than the window: then the bag is unreliable.
    pub fits_window: bool,
    /// Connected components.
    pub components: u32,
    /// What was refined or left out as noise before the spectrum.
    pub refinement: Refinement,
    /// Where the time went.
    pub timings: BagTimings,
}

/// Why an index could not be opened, saved, or a bag made.
#[derive(Debug, thiserror::Error)]
pub enum IndexError {
    /// Reading or writing the file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not a valid index (wrong magic, newer version, truncated, corrupted).
    #[error("{path}: {source}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        #[source]
        source: FormatError,
    },
    /// Written by an older heatseek whose index this build no longer reads.
    #[error(
        "{path}: index format version {found} is older than this heatseek reads (version {supported}); \
         rebuild it from its collection with `heatseek index DIR -o LIB.hsx`"
    )]
    Outdated {
        /// The file.
        path: PathBuf,
        /// Version in the file.
        found: u32,
        /// Version this build reads.
        supported: u32,
    },
    /// The file decodes but its contents disagree with each other.
    #[error("{path}: inconsistent index: {reason}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What disagrees.
        reason: String,
    },
    /// Serialising failed (should not happen).
    #[error("cannot encode the index: {0}")]
    Encode(String),
    /// The mesh could not be described (empty, non-finite, eigensolver failure).
    #[error("{0}")]
    Descriptor(#[from] DescriptorError),
    /// The descriptors could not be turned into a bag.
    #[error("{0}")]
    Vocab(#[from] VocabError),
}

/// The one path from a mesh or a point cloud (`&TriMesh`, `&PointCloud` or `&Shape`) to
/// descriptors: spectrum (per component; a cloud gets the point-cloud Laplacian), then
/// [`describe_spectrum`]. Equal to `heatseek_descriptor::describe` (which is
/// `sihks(spectrum(..))`) for a shape that fits the window. Ingest caches its output; query
/// calls it through [`Index::bag_for_mesh`].
pub fn describe_mesh<'a>(
    shape: impl Into<ShapeRef<'a>>,
    params: &Params,
) -> Result<Described, DescriptorError> {
    let shape = shape.into();
    let t0 = Instant::now();
    let s = heatseek_descriptor::spectrum(shape, &params.spectrum)?;
    let spectrum_s = t0.elapsed().as_secs_f64();
    let mut d = describe_spectrum(&s, params);
    d.timings.spectrum_s = spectrum_s;
    if let ShapeRef::Mesh(m) = shape {
        d.open_boundary = heatseek_mesh::crop::longest_boundary_loop(m) as f32;
    }
    Ok(d)
}

/// SI-HKS of a spectrum in the window of `params`, with its band. A spectrum whose band
/// does not fit is first rescaled by the power of two that centres the band
/// (`heatseek_descriptor::placement`; exact, no second eigensolve): SI-HKS does not
/// depend on scale, so this is the shape at the library's scale, to rounding, and a
/// library in metres answers a query in millimetres. A band that fits is never moved.
pub fn describe_spectrum(s: &ShapeSpectrum, params: &Params) -> Described {
    let t = Instant::now();
    // Rounded to 1e-6 τ: the eigensolver's last bits vary between processes (~1e-14
    // relative, measured), and the band is stored in the index, which must be
    // byte-identical on a rerun. A micro-τ is far below anything the band is used for.
    // The placement is made from the rounded band, so the stored band and the window
    // say which rescale a stored bag had. In area-normalised time a scaled part's band
    // does not move, so there is nothing to rescale.
    let (lo, hi) = heatseek_descriptor::sihks_band(s, &params.sihks);
    let band = (round_band(lo), round_band(hi));
    let k = if params.sihks.area_normalised {
        0
    } else {
        heatseek_descriptor::placement(band, &params.sihks.window).exponent
    };
    let descriptors = if k == 0 {
        heatseek_descriptor::sihks(s, &params.sihks)
    } else {
        let mut moved = s.clone();
        moved.scale_pow2(k);
        heatseek_descriptor::sihks(&moved, &params.sihks)
    };
    let local = params.local.is_on().then(|| {
        use heatseek_descriptor::{local, TimeUnit};
        let several = s.components.iter().filter(|c| !c.too_small).count() > 1;
        LocalDescribed {
            whole: local(s, &params.local, TimeUnit::Whole),
            parts: several.then(|| local(s, &params.local, TimeUnit::Part)),
        }
    });
    Described {
        descriptors,
        band,
        rescaled_by: k,
        components: s.components.len() as u32,
        local,
        views: Vec::new(),
        plane_views: Vec::new(),
        open_boundary: 0.0,
        refinement: s.refinement.clone(),
        timings: BagTimings {
            spectrum_s: 0.0,
            sihks_s: t.elapsed().as_secs_f64(),
            bag_s: 0.0,
        },
    }
}

/// [`Index::parts_for_descriptors`] over any vocabulary (SI-HKS or local words).
fn part_bags(vocabulary: &Vocabulary, d: &Descriptors) -> Result<Vec<PartBag>, IndexError> {
    let n = d.len();
    if d.component.len() != n || (!d.valid.is_empty() && d.valid.len() != n) {
        return Ok(Vec::new());
    }
    let valid = |v: usize| d.valid.is_empty() || d.valid[v];
    let mut area: std::collections::BTreeMap<u32, f64> = Default::default();
    for v in 0..n {
        if valid(v) {
            *area.entry(d.component[v]).or_default() += d.vertex_area[v];
        }
    }
    area.retain(|_, a| *a > 0.0 && a.is_finite());
    if area.len() < 2 {
        return Ok(Vec::new());
    }
    let total: f64 = area.values().sum();
    let mut comps: Vec<(u32, f64)> = area
        .into_iter()
        .filter(|(_, a)| a / total >= MIN_PART_FRACTION)
        .collect();
    comps.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    comps.truncate(MAX_PARTS);
    let mut parts = Vec::with_capacity(comps.len());
    for (c, a) in comps {
        let mask: Vec<bool> = (0..n).map(|v| valid(v) && d.component[v] == c).collect();
        let bag = vocabulary.bag_rows_masked(&d.values, &d.vertex_area, Some(&mask))?;
        parts.push(PartBag {
            area_fraction: (a / total) as f32,
            bag,
        });
    }
    Ok(parts)
}

fn round_band(x: f64) -> f64 {
    if x.is_finite() {
        (x * 1e6).round() / 1e6
    } else {
        x
    }
}

/// Whether `band`, moved by the rescale 2^`rescaled_by`, fits `window` over
/// `scale_range` (the descriptor crate's rule).
pub fn fit(
    band: (f64, f64),
    rescaled_by: i32,
    window: &TauWindow,
    scale_range: (f64, f64),
) -> bool {
    let moved = heatseek_descriptor::shift_band(band, rescaled_by);
    heatseek_descriptor::window_fit(moved, window, scale_range).fits
}

impl Vocabulary {
    /// The bag of a mesh's descriptors: soft, area-weighted, sums to 1; vertices flagged
    /// invalid (too-small components) are left out. See [`Vocabulary::bag_rows`].
    pub fn bag(&self, d: &Descriptors) -> Result<Vec<f32>, VocabError> {
        if d.dim != self.dim {
            return Err(VocabError::Shape(format!(
                "descriptors of dimension {} for a vocabulary of dimension {}",
                d.dim, self.dim
            )));
        }
        let valid = (!d.valid.is_empty()).then_some(d.valid.as_slice());
        self.bag_rows_masked(&d.values, &d.vertex_area, valid)
    }
}

impl Index {
    /// Turns a mesh or a point cloud into a bag with this index's parameters and
    /// vocabulary: the one function ingest and query share (bit-identical results for the
    /// same shape).
    pub fn bag_for_mesh<'a>(&self, shape: impl Into<ShapeRef<'a>>) -> Result<MeshBag, IndexError> {
        let d = describe_mesh(shape, &self.params.descriptor)?;
        self.bag_for_descriptors(&d)
    }

    /// The second half of [`Index::bag_for_mesh`]: descriptors (fresh or from the ingest
    /// cache) to a bag.
    pub fn bag_for_descriptors(&self, d: &Described) -> Result<MeshBag, IndexError> {
        let t = Instant::now();
        let bag = self.vocabulary.bag(&d.descriptors)?;
        let parts = self.parts_for_descriptors(&d.descriptors)?;
        let local = match (&self.local_vocabulary, &d.local) {
            (Some(voc), Some(l)) => Some(LocalBags {
                bag: voc.bag(&l.whole)?,
                parts: part_bags(voc, l.parts.as_ref().unwrap_or(&l.whole))?,
            }),
            _ => None,
        };
        let bags = |views: &[Descriptors]| {
            views
                .iter()
                .map(|v| self.vocabulary.bag(v))
                .collect::<Result<Vec<_>, _>>()
        };
        let views = bags(&d.views)?;
        let plane_views = bags(&d.plane_views)?;
        let sihks = &self.params.descriptor.sihks;
        let fits_window =
            !sihks.bands_must_fit() || fit(d.band, d.rescaled_by, &sihks.window, (1.0, 1.0));
        let mut timings = d.timings;
        timings.bag_s = t.elapsed().as_secs_f64();
        Ok(MeshBag {
            bag,
            parts,
            local,
            views,
            plane_views,
            open_boundary: d.open_boundary,
            band: d.band,
            rescaled_by: d.rescaled_by,
            fits_window,
            components: d.components,
            refinement: d.refinement.clone(),
            timings,
        })
    }

    /// The part bags of a shape: one per described component holding at least
    /// [`MIN_PART_FRACTION`] of the valid area, the [`MAX_PARTS`] largest, largest first
    /// (ties by component index). Each is the whole bag's computation masked to the
    /// component. Empty when the shape has fewer than two described components.
    pub fn parts_for_descriptors(&self, d: &Descriptors) -> Result<Vec<PartBag>, IndexError> {
        part_bags(&self.vocabulary, d)
    }

    /// The distance between two shapes under this index's distance and part matching.
    pub fn shape_distance(&self, q: ShapeBags, l: ShapeBags) -> f32 {
        shape_distance(
            self.params.distance,
            self.params.part_matching,
            q,
            l,
            &self.idf,
        )
    }

    /// Serialises to header + body bytes (what [`Index::save`] writes).
    pub fn to_bytes(&self) -> Result<Vec<u8>, IndexError> {
        format::encode(&INDEX_FORMAT, self).map_err(IndexError::Encode)
    }

    /// Decodes and validates an index from bytes; `path` only names the file in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Index, IndexError> {
        let decoded = legacy::decode(bytes);
        let (index, _version): (Index, u32) = decoded.map_err(|source| match source {
            FormatError::OlderVersion {
                found, supported, ..
            } => IndexError::Outdated {
                path: path.to_path_buf(),
                found,
                supported,
            },
            source => IndexError::Format {
                path: path.to_path_buf(),
                source,
            },
        })?;
        index.validate().map_err(|reason| IndexError::Invalid {
            path: path.to_path_buf(),
            reason,
        })?;
        Ok(index)
    }

    /// Opens an index file, refusing wrong magic, newer versions, truncation and checksum
    /// mismatches with a message that says which.
    pub fn open(path: &Path) -> Result<Index, IndexError> {
        let bytes = std::fs::read(path).map_err(|source| IndexError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_bytes(&bytes, path)
    }

    /// Saves atomically: temporary file beside `path`, flush, fsync, rename. A failure at
    /// any point leaves a previous file at `path` unchanged.
    pub fn save(&self, path: &Path) -> Result<(), IndexError> {
        self.save_with_fault(path, format::Fault::default())
    }

    /// [`Index::save`] with an injected write failure (crash-safety tests).
    #[doc(hidden)]
    pub fn save_with_fault(&self, path: &Path, fault: format::Fault) -> Result<(), IndexError> {
        let bytes = self.to_bytes()?;
        format::write_atomic(path, &bytes, fault).map_err(|source| IndexError::Io {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Recomputes the idf weights from the current bags (after adding or removing shapes).
    pub fn refresh_idf(&mut self) {
        self.idf = distance::idf(
            self.shapes.iter().map(|s| s.bag.as_slice()),
            self.vocabulary.len(),
        );
    }

    /// Shapes per class label, sorted by label.
    pub fn class_counts(&self) -> Vec<(String, usize)> {
        let mut m: std::collections::BTreeMap<&str, usize> = Default::default();
        for s in &self.shapes {
            *m.entry(s.class.as_str()).or_default() += 1;
        }
        m.into_iter().map(|(k, v)| (k.to_string(), v)).collect()
    }

    /// The shape with this source path, if indexed.
    pub fn shape_by_path(&self, path: &str) -> Option<&ShapeRecord> {
        self.shapes.iter().find(|s| s.path == path)
    }

    /// Checks that the parts agree (bag lengths, finite values, unique ids and paths).
    pub fn validate(&self) -> Result<(), String> {
        self.vocabulary.validate().map_err(|e| e.to_string())?;
        if let Some(v) = &self.local_vocabulary {
            v.validate().map_err(|e| format!("local vocabulary: {e}"))?;
        }
        let v = self.vocabulary.len();
        if v != self.params.vocab_size {
            return Err(format!(
                "vocabulary has {v} words, parameters say {}",
                self.params.vocab_size
            ));
        }
        // idf = ln((n + 1) / (df + 1)) + 1 lies in [1, 45] for any n < 2⁶⁴.
        if self.idf.len() != v || self.idf.iter().any(|x| !(0.0..=IDF_MAX).contains(x)) {
            return Err(format!(
                "{} idf weights for {v} words (or one outside 0..={IDF_MAX})",
                self.idf.len()
            ));
        }
        let mut ids = std::collections::BTreeSet::new();
        let mut paths = std::collections::BTreeSet::new();
        for s in &self.shapes {
            if s.bag.len() != v {
                return Err(format!(
                    "shape {} has a bag of {} for {v} words",
                    s.path,
                    s.bag.len()
                ));
            }
            if !is_bag(&s.bag) {
                return Err(format!(
                    "shape {} has a bag that is not a distribution (negative, non-finite, or summing to more than 1)",
                    s.path
                ));
            }
            if s.parts.len() > MAX_PARTS {
                return Err(format!(
                    "shape {} has {} part bags (at most {MAX_PARTS})",
                    s.path,
                    s.parts.len()
                ));
            }
            for (i, p) in s.parts.iter().enumerate() {
                if p.bag.len() != v {
                    return Err(format!(
                        "shape {} part {i} has a bag of {} for {v} words",
                        s.path,
                        p.bag.len()
                    ));
                }
                if !(is_bag(&p.bag) && p.area_fraction > 0.0 && p.area_fraction <= 1.0) {
                    return Err(format!(
                        "shape {} part {i} has a bag that is not a distribution, or an area fraction outside (0, 1]",
                        s.path
                    ));
                }
            }
            for (what, bags) in [("view", &s.views), ("plane view", &s.plane_views)] {
                if bags.len() > views::MAX_VIEWS {
                    return Err(format!(
                        "shape {} has {} {what} bags (at most {})",
                        s.path,
                        bags.len(),
                        views::MAX_VIEWS
                    ));
                }
                for (i, b) in bags.iter().enumerate() {
                    if b.len() != v || !is_bag(b) {
                        return Err(format!(
                            "shape {} {what} {i} has a bag of {} numbers (or one that is not a distribution) for {v} words",
                            s.path,
                            b.len()
                        ));
                    }
                }
            }
            match (&s.local, &self.local_vocabulary) {
                (None, _) => {}
                (Some(_), None) => {
                    return Err(format!(
                        "shape {} has local bags but the index has no local vocabulary",
                        s.path
                    ))
                }
                (Some(l), Some(voc)) => {
                    let w = voc.len();
                    let bags = std::iter::once(&l.bag).chain(l.parts.iter().map(|p| &p.bag));
                    for b in bags {
                        if b.len() != w || !is_bag(b) {
                            return Err(format!(
                                "shape {} has a local bag of {} numbers (or one that is not a distribution) for {w} local words",
                                s.path,
                                b.len()
                            ));
                        }
                    }
                    if l.parts.len() > MAX_PARTS {
                        return Err(format!("shape {} has too many local part bags", s.path));
                    }
                }
            }
            if !ids.insert(s.id) {
                return Err(format!("duplicate shape id {}", s.id));
            }
            if !paths.insert(s.path.as_str()) {
                return Err(format!("duplicate shape path {}", s.path));
            }
        }
        Ok(())
    }

    /// The id the next added shape gets (one past the largest present).
    pub fn next_id(&self) -> u32 {
        self.shapes.iter().map(|s| s.id + 1).max().unwrap_or(0)
    }
}
