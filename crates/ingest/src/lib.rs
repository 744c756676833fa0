//! heatseek-ingest: here is a folder of meshes, give me an index.
//!
//! The pipeline ([`ingest_dir`] / [`ingest_files`]):
//!
//! 1. **Scan** ([`scan_dir`]): every OBJ/OFF/PLY/STL under the root, sorted by relative
//!    path; the class is the parent folder's path relative to the root, or a `path,class`
//!    CSV ([`read_labels`]).
//! 2. **Pass 0** (parallel): read each file once, hash it (blake3), load and repair it,
//!    and estimate its informative τ band from its components' areas by Weyl's law — so
//!    the library's τ window is known before any eigensolve
//!    ([`heatseek_descriptor::choose_window`] with margin for the promised scale range,
//!    snapped outward to [`WINDOW_SNAP`] so that adding a few similar shapes later keeps
//!    the same window and therefore the same cache keys).
//! 3. **Pass 1** (parallel): descriptors per shape through
//!    [`heatseek_index::describe_mesh`] (the one path query uses too), written to the
//!    on-disk cache keyed by blake3(file bytes) + the descriptor parameters; a cache hit
//!    skips the load and the eigensolve. A shape whose band does not fit the window (in
//!    other units than the library) is described rescaled by a power of two, like a
//!    query, and named in [`IngestSummary::rescaled`]. Only an area-weighted sample of at most
//!    `sample_cap` descriptor rows is kept in memory (weighted reservoir, deterministic).
//! 4. **Vocabulary**: k-means on the sample.
//! 5. **Pass 2** (parallel): bags from the cached descriptors, one shape at a time.
//!
//! Memory is bounded by the sample, the per-thread working set of one mesh, and one
//! record (V floats) per shape — not by the library's total vertex count. Without a cache
//! directory, descriptors are kept in memory between passes (fine for small libraries and
//! tests; the CLI always has a cache).
//!
//! Failures (unreadable, invalid, eigensolver) are recorded with path and reason and
//! skipped. The result is deterministic: the same files and parameters give a
//! byte-identical index for any `jobs`, with or without cache hits.
//!
//! **The passes as pieces** (for a driver that runs them on several machines, such as
//! `heatseek-cluster`): [`ingest_files`] is exactly this sequence, and a driver that runs
//! the same functions on any partition of the files and gathers their results in file
//! order builds the same index byte for byte:
//! [`scan_files`] (pass 0, per file) → [`library_window`] → [`describe_shapes`] (pass 1,
//! with global shape ids, into a [`Sample`]; samples of disjoint shape sets merge with
//! [`Sample::add`] into the sample of their union) → [`split_described`] →
//! [`train_vocabularies`] → [`bag_shapes`] (pass 2) → [`finish_index`] (records in file
//! order, ids, skipped files, idf). [`add_files`] likewise: [`scan_files`] →
//! [`describe_shapes`] (no sample) → [`described_or_skipped`] → [`bag_shapes`] with the
//! library's words ([`words_only`]) → [`add_records`]. Every piece's input and output is
//! serde-serialisable so that it can cross a network.

use std::collections::{BTreeMap, BinaryHeap};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

pub mod cache;

use cache::{cache_path, read_cache, write_cache, CacheEntry};
use heatseek_descriptor::{
    choose_window, shift_band, weyl_band, window_fit, Descriptors, ShapeSpectrum, TauWindow,
};
use heatseek_index::{
    describe_mesh, describe_plane_views, describe_spectrum, describe_views, distance, Described,
    Index, IndexError, IndexParams, LocalBags, PartBag, ShapeRecord, Skipped, Vocabulary,
};
use heatseek_mesh::{Shape, TriMesh};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The chosen window's ends are snapped outward to multiples of this (τ units), so that a
/// library that grows by a few shapes of similar size keeps its window (and its cache).
pub const WINDOW_SNAP: f64 = 2.0;

/// Extra τ added on both sides of each Weyl band estimate before choosing the window:
/// the estimate's lower edge is good to about ±1 τ on the shared meshes (see the
/// descriptor crate's `weyl_band`); the measured bands are checked after pass 1.
pub const WEYL_SLACK: f64 = 1.0;

/// File extensions ingest picks up (case-insensitive).
pub const MESH_EXTENSIONS: [&str; 5] = heatseek_mesh::walk::MESH_EXTENSIONS;

/// How to ingest.
#[derive(Clone, Debug)]
pub struct IngestOptions {
    /// Bag-changing parameters. `params.descriptor.sihks.window` is replaced by the
    /// window chosen for the library unless `tau` is given.
    pub params: IndexParams,
    /// A fixed τ window (`--tau`); `None` chooses one from the library.
    pub tau: Option<TauWindow>,
    /// Worker threads (0 = all cores).
    pub jobs: usize,
    /// Descriptor cache directory (created if missing); `None` = keep in memory.
    pub cache_dir: Option<PathBuf>,
    /// `path,class` CSV overriding folder-based labels.
    pub labels: Option<PathBuf>,
    /// No progress output at all.
    pub quiet: bool,
    /// Show a progress bar (only when stderr is a terminal and not `quiet`).
    pub progress: bool,
    /// Set to true (from any thread) to stop the run between shapes: it then returns
    /// [`IngestError::Cancelled`] and nothing is indexed. For front ends that must stay
    /// interruptible (Ctrl-C in the Python package); `None` = never cancelled.
    pub cancel: Option<Arc<AtomicBool>>,
}

impl IngestOptions {
    /// True once [`IngestOptions::cancel`] was set.
    pub fn cancelled(&self) -> bool {
        self.cancel
            .as_ref()
            .is_some_and(|c| c.load(Ordering::Relaxed))
    }

    fn check_cancel(&self) -> Result<(), IngestError> {
        if self.cancelled() {
            Err(IngestError::Cancelled)
        } else {
            Ok(())
        }
    }
}

impl Default for IngestOptions {
    fn default() -> Self {
        Self {
            params: IndexParams::default(),
            tau: None,
            jobs: 0,
            cache_dir: None,
            labels: None,
            quiet: true,
            progress: false,
            cancel: None,
        }
    }
}

/// A shape whose measured τ band (moved by its power-of-two rescale, if any) does not fit
/// the library's window over the promised scale range: its bag may be less reliable, and
/// queries scaled like it are rescaled rather than described as given.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OutOfWindow {
    /// Relative path.
    pub path: String,
    /// Its measured band (as described, i.e. after the rescale).
    pub band: (f64, f64),
    /// Room below / above the band scaled over the range (negative: sticks out).
    pub room: (f64, f64),
}

/// Where the time went (seconds, wall clock for stages; summed over shapes for the
/// per-shape parts).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct IngestTimings {
    /// Pass 0: read, hash, load, Weyl band.
    pub scan_s: f64,
    /// Pass 1: descriptors (eigensolves), wall clock.
    pub describe_s: f64,
    /// Vocabulary training.
    pub vocabulary_s: f64,
    /// Pass 2: bags.
    pub bags_s: f64,
    /// Everything.
    pub total_s: f64,
    /// Sum over computed shapes of Laplacian + eigensolve time.
    pub spectrum_sum_s: f64,
    /// Sum over computed shapes of SI-HKS time.
    pub sihks_sum_s: f64,
}

/// What an ingest did: the numbers a user and a benchmark want.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct IngestSummary {
    /// Shapes indexed by this run.
    pub indexed: usize,
    /// Files skipped, with reasons.
    pub skipped: Vec<Skipped>,
    /// The τ window used.
    pub window: Option<TauWindow>,
    /// "given" (`--tau`), "area-normalised" (the fixed window of area-normalised time),
    /// "weyl" (absolute time: chosen from areas), or "index" (add: the index's).
    pub window_source: String,
    /// Shapes whose measured band (after any power-of-two rescale) does not fit the window
    /// over the scale range.
    pub out_of_window: Vec<OutOfWindow>,
    /// Shapes whose band did not fit the window as given, described as if scaled by 2^k
    /// (path, k): e.g. a mesh in millimetres added to a library in metres.
    pub rescaled: Vec<(String, i32)>,
    /// Per-file notes (path, note): coarse components refined, noise components left out
    /// (`heatseek_descriptor::refine`).
    pub notes: Vec<(String, String)>,
    /// Shapes whose descriptors came from the cache.
    pub cache_hits: usize,
    /// Shapes whose descriptors were computed.
    pub computed: usize,
    /// Vertices of the indexed shapes.
    pub vertices: u64,
    /// Descriptor rows the vocabulary was trained on (0 for add).
    pub sample_size: usize,
    /// Lloyd iterations and whether they converged (None for add).
    pub vocabulary: Option<(u32, bool, f32)>,
    /// Label CSV entries that matched no file.
    pub unmatched_labels: Vec<String>,
    /// How far the Weyl band estimates (made before any eigensolve, from areas) were from
    /// the measured bands: (max |Δ lower edge|, max (measured − estimated) upper edge), τ
    /// units. Positive upper excess means the estimate was too low there.
    pub weyl_error: Option<(f64, f64)>,
    /// Timings.
    pub timings: IngestTimings,
}

/// Why ingest could not produce an index at all (single files never cause this: they are
/// skipped and listed).
#[derive(Debug, thiserror::Error)]
pub enum IngestError {
    /// The root folder or a needed file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The labels CSV is malformed.
    #[error("{path}:{line}: {reason}")]
    Labels {
        /// The CSV.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// No mesh could be indexed.
    #[error("nothing indexed: {} file(s) found, all skipped{}", skipped.len(), list(skipped))]
    NothingIndexed {
        /// Every file and why it failed.
        skipped: Vec<Skipped>,
    },
    /// Too few descriptors to train the vocabulary, or similar.
    #[error("cannot train the vocabulary: {0}")]
    Vocabulary(#[from] heatseek_index::VocabError),
    /// The thread pool could not be built.
    #[error("cannot start {jobs} worker threads: {reason}")]
    Threads {
        /// Threads asked for.
        jobs: usize,
        /// The error.
        reason: String,
    },
    /// An index-level error (bag of an added shape, etc.).
    #[error("{0}")]
    Index(#[from] IndexError),
    /// The parameters cannot describe a shape (for example more SI-HKS bins than the
    /// τ window has samples: [`heatseek_descriptor::SiHksParams::check`]).
    #[error("{0}")]
    Parameters(String),
    /// [`IngestOptions::cancel`] was set: the run stopped between shapes.
    #[error("cancelled")]
    Cancelled,
}

fn list(s: &[Skipped]) -> String {
    s.iter()
        .map(|k| format!("\n  {}: {}", k.path, k.reason))
        .collect()
}

/// One file to ingest: where it is, its path relative to the collection root, its class.
pub type FileEntry = (PathBuf, String, String);

/// Lists the meshes under `root` with the one folder walk ([`heatseek_mesh::walk::mesh_files`]:
/// recursive, sorted by relative path ('/'-separated), hidden entries skipped, symlinked
/// folders not followed, each file once); class = the parent folder relative to `root`
/// ("unlabelled" for files directly in `root`).
pub fn scan_dir(root: &Path) -> Result<Vec<FileEntry>, IngestError> {
    let files = heatseek_mesh::walk::mesh_files(root).map_err(|e| IngestError::Io {
        path: e.path,
        source: e.source,
    })?;
    Ok(files
        .into_iter()
        .map(|f| {
            let class = match f.rel.rfind('/') {
                Some(i) => f.rel[..i].to_string(),
                None => "unlabelled".to_string(),
            };
            (f.path, f.rel, class)
        })
        .collect())
}

/// `p` relative to `root`, '/'-separated (the whole path if it is not under `root`).
pub fn relative(root: &Path, p: &Path) -> String {
    heatseek_mesh::walk::relative(root, p)
}

/// Entries for mesh files given one by one (`heatseek add`, the Python package): the stored
/// path is the file relative to `root` (the path as given without one, less a leading
/// `./`), the class is `class`, else the parent folder of that relative path
/// ("unlabelled" for none).
pub fn file_entries(files: &[PathBuf], root: Option<&Path>, class: Option<&str>) -> Vec<FileEntry> {
    files
        .iter()
        .map(|f| {
            let rel = relative(root.unwrap_or(Path::new("")), f);
            let rel = rel.trim_start_matches("./").to_string();
            let class = class
                .map(str::to_string)
                .unwrap_or_else(|| match rel.rfind('/') {
                    Some(i) => rel[..i].to_string(),
                    None => "unlabelled".into(),
                });
            (f.clone(), rel, class)
        })
        .collect()
}

/// The descriptor cache a library uses unless told otherwise: `LIB.hsx.cache` beside it.
pub fn default_cache_dir(library: &Path) -> PathBuf {
    let name = library
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "library".into());
    library.with_file_name(format!("{name}.cache"))
}

fn normalise_rel(s: &str) -> String {
    let s = s.trim().replace('\\', "/");
    let s = s.trim_start_matches("./");
    s.to_string()
}

/// Reads a `path,class` CSV (an optional `path,class` header; paths relative to the
/// collection root; quotes around a field are removed; blank lines and `#` comments are
/// ignored).
pub fn read_labels(path: &Path) -> Result<BTreeMap<String, String>, IngestError> {
    let text = std::fs::read_to_string(path).map_err(|source| IngestError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut out = BTreeMap::new();
    for (i, line) in text.lines().enumerate() {
        let l = line.trim();
        if l.is_empty() || l.starts_with('#') {
            continue;
        }
        let Some((p, c)) = l.rsplit_once(',') else {
            return Err(IngestError::Labels {
                path: path.to_path_buf(),
                line: i + 1,
                reason: format!("expected `path,class`, got {l:?}"),
            });
        };
        let unq = |s: &str| s.trim().trim_matches('"').to_string();
        let (p, c) = (normalise_rel(&unq(p)), unq(c));
        if i == 0 && p.eq_ignore_ascii_case("path") && c.eq_ignore_ascii_case("class") {
            continue;
        }
        if p.is_empty() || c.is_empty() {
            return Err(IngestError::Labels {
                path: path.to_path_buf(),
                line: i + 1,
                reason: "empty path or class".into(),
            });
        }
        out.insert(p, c);
    }
    Ok(out)
}

/// The files [`ingest_dir`] indexes: `root` scanned ([`scan_dir`]) with `opts.labels`
/// applied, and the label entries that matched no file.
pub fn collection_files(
    root: &Path,
    opts: &IngestOptions,
) -> Result<(Vec<FileEntry>, Vec<String>), IngestError> {
    let mut files = scan_dir(root)?;
    let mut unmatched = Vec::new();
    if let Some(lp) = &opts.labels {
        let mut labels = read_labels(lp)?;
        for f in files.iter_mut() {
            if let Some(c) = labels.remove(&f.1) {
                f.2 = c;
            }
        }
        unmatched = labels.into_keys().collect();
    }
    Ok((files, unmatched))
}

/// Scans `root` ([`scan_dir`]), applies `opts.labels`, and ingests the files.
pub fn ingest_dir(
    root: &Path,
    opts: &IngestOptions,
) -> Result<(Index, IngestSummary), IngestError> {
    let (files, unmatched) = collection_files(root, opts)?;
    let (index, mut summary) = ingest_files(&files, opts)?;
    summary.unmatched_labels = unmatched;
    Ok((index, summary))
}

/// What pass 0 learns about a file ([`scan_files`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scanned {
    /// Where the file is (any bytes: serialised as the OS string's bytes on Unix).
    #[serde(with = "path_bytes")]
    pub file: PathBuf,
    /// Its path relative to the collection root (what the index stores).
    pub rel: String,
    /// Its class.
    pub class: String,
    /// blake3 of its bytes.
    pub hash: [u8; 32],
    /// Vertices as loaded.
    pub vertices: u32,
    /// Weyl estimate of its informative τ band (NaN when it has no describable part).
    pub weyl: (f64, f64),
}

/// A path as its OS string's bytes (Unix; elsewhere as UTF-8, lossy), so that any file
/// name survives a round trip through serde.
mod path_bytes {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};
    use std::path::PathBuf;

    pub fn serialize<S: Serializer>(p: &std::path::Path, s: S) -> Result<S::Ok, S::Error> {
        #[cfg(unix)]
        let b: Vec<u8> = std::os::unix::ffi::OsStrExt::as_bytes(p.as_os_str()).to_vec();
        #[cfg(not(unix))]
        let b: Vec<u8> = p.to_string_lossy().into_owned().into_bytes();
        b.serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<PathBuf, D::Error> {
        let b = Vec::<u8>::deserialize(d)?;
        #[cfg(unix)]
        let p = PathBuf::from(<std::ffi::OsString as std::os::unix::ffi::OsStringExt>::from_vec(b));
        #[cfg(not(unix))]
        let p = PathBuf::from(String::from_utf8_lossy(&b).into_owned());
        Ok(p)
    }
}

/// The most worker threads a run starts (`--jobs`; 0 is every core). `-j 100000` spent
/// minutes starting threads before any work.
pub const MAX_JOBS: usize = 256;

fn pool(jobs: usize) -> Result<rayon::ThreadPool, IngestError> {
    if jobs > MAX_JOBS {
        return Err(IngestError::Threads {
            jobs,
            reason: format!("at most {MAX_JOBS} are started (0: every core)"),
        });
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| IngestError::Threads {
            jobs,
            reason: e.to_string(),
        })
}

/// Reads, hashes and loads one file (a mesh or a point cloud), with the mesh's component
/// labels from the load when it has them.
fn load_file(file: &Path) -> Result<([u8; 32], Shape, Vec<u32>), String> {
    let data = std::fs::read(file).map_err(|e| format!("cannot read: {e}"))?;
    let hash = *blake3::hash(&data).as_bytes();
    let format = heatseek_mesh::io::detect(file, &data).map_err(|e| e.to_string())?;
    let (shape, report) = heatseek_mesh::load_shape_bytes(&data, format)
        .map_err(|e| e.with_path(file).to_string())?;
    Ok((hash, shape, report.component_labels))
}

/// Weyl band estimate of a shape: union over the components the spectrum would describe
/// (after the refinement of coarse components, without their noise; a point cloud's
/// parts and areas from its local triangulations, [`heatseek_descriptor::surface`]).
/// Without the fairing step: it moves no vertex between parts and barely changes an area
/// (in area-normalised time areas do not enter at all), and pass 1 fairs the shape anyway.
fn weyl_estimate(shape: &Shape, labels: &[u32], params: &IndexParams) -> (f64, f64) {
    let sp = &heatseek_descriptor::SpectrumParams {
        fairing: 0.0,
        ..params.descriptor.spectrum.clone()
    };
    let normalised = params.descriptor.sihks.area_normalised;
    let Ok(surf) = heatseek_descriptor::surface(shape, sp) else {
        return (f64::NAN, f64::NAN); // pass 1 reports why
    };
    let noise = &surf.noise;
    // `noise` is numbered as `connected_components` numbers the refined mesh (the same
    // as `labels` for an unrefined one).
    let relabelled;
    let (mesh, labels): (&TriMesh, &[u32]) = match &surf.mesh {
        std::borrow::Cow::Borrowed(m) if labels.len() == m.vertex_count() => (m, labels),
        m => {
            relabelled = heatseek_mesh::connected_components(m).labels;
            (m, &relabelled)
        }
    };
    let ncomp = labels.iter().map(|l| *l as usize + 1).max().unwrap_or(0);
    let (mut count, mut area) = (vec![0usize; ncomp], vec![0.0f64; ncomp]);
    for l in labels {
        count[*l as usize] += 1;
    }
    for f in 0..mesh.face_count() {
        let c = labels[mesh.faces[f][0] as usize] as usize;
        area[c] += surf.face_area(f);
    }
    for (c, n) in noise.iter().zip(count.iter_mut()) {
        if *c {
            *n = 0;
        }
    }
    let parts: Vec<(usize, f64)> = if sp.per_component {
        count.into_iter().zip(area).collect()
    } else {
        vec![(
            mesh.vertex_count(),
            (0..mesh.face_count()).map(|f| surf.face_area(f)).sum(),
        )]
    };
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (n, a) in parts {
        if n < sp.min_component_vertices.max(3) || (a.is_nan() || a <= 0.0) {
            continue;
        }
        // Area-normalised SI-HKS measures time in units of the part's area.
        let a = if normalised { 1.0 } else { a };
        let (l, h) = weyl_band(a, sp.k.min(n));
        if l.is_finite() && h.is_finite() {
            lo = lo.min(l);
            hi = hi.max(h);
        }
    }
    if lo.is_finite() {
        (lo, hi)
    } else {
        (f64::NAN, f64::NAN)
    }
}

/// The library's τ window for `scanned` (pass 0's shapes, in file order): `tau` when
/// given (source "given"); in area-normalised time the parameters' own window
/// ("area-normalised"); else [`window_from_weyl`] of their Weyl bands ("weyl").
pub fn library_window(
    scanned: &[Scanned],
    params: &IndexParams,
    tau: Option<TauWindow>,
) -> (TauWindow, &'static str) {
    match tau {
        Some(w) => (w, "given"),
        // In units of each part's area nothing moves along τ with scale, so the window
        // is a fixed choice of times, not one fitted to the library.
        None if params.descriptor.sihks.area_normalised => (
            heatseek_descriptor::area_normalised_window(
                params.descriptor.spectrum.k,
                params.descriptor.sihks.window.step,
            ),
            "area-normalised",
        ),
        None => {
            let bands: Vec<(f64, f64)> = scanned.iter().map(|s| s.weyl).collect();
            (window_from_weyl(&bands, params), "weyl")
        }
    }
}

/// The window for a library from its Weyl band estimates (see the crate docs).
pub fn window_from_weyl(bands: &[(f64, f64)], params: &IndexParams) -> TauWindow {
    let step = params.descriptor.sihks.window.step;
    let widened: Vec<(f64, f64)> = bands
        .iter()
        .map(|(a, b)| (a - WEYL_SLACK, b + WEYL_SLACK))
        .collect();
    let w = choose_window(&widened, params.window_scale_range(), step);
    TauWindow {
        min: (w.min / WINDOW_SNAP).floor() * WINDOW_SNAP,
        max: (w.max / WINDOW_SNAP).ceil() * WINDOW_SNAP,
        step: w.step,
    }
}

/// Deterministic area-weighted reservoir (Efraimidis–Spirakis, key = ln(u)/w, largest
/// keys kept) over all shapes; ties broken by (shape, vertex). Its content does not
/// depend on the order shapes arrive in.
struct Reservoir {
    cap: usize,
    // Min-heap on key: the smallest kept key is at the top.
    heap: BinaryHeap<std::cmp::Reverse<SampleItem>>,
}

/// One candidate row of the vocabulary sample: its key, (shape id, vertex) and the row.
/// Opaque; it only travels between [`Sample`]s.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SampleItem {
    key: f64,
    shape: u32,
    vertex: u32,
    row: Vec<f32>,
}

impl PartialEq for SampleItem {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == std::cmp::Ordering::Equal
    }
}
impl Eq for SampleItem {}
impl PartialOrd for SampleItem {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for SampleItem {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        // Larger key is better; on ties, the earlier (shape, vertex) is better.
        self.key
            .total_cmp(&o.key)
            .then_with(|| o.shape.cmp(&self.shape))
            .then_with(|| o.vertex.cmp(&self.vertex))
    }
}

/// The samples of pass 1: SI-HKS rows, and local-signature rows for the local words
/// (each a deterministic weighted reservoir of at most `sample_cap` rows). Its content
/// does not depend on the order shapes are offered in, so the sample of a set of shapes
/// is the [`Sample::add`] of the samples of any partition of it.
pub struct Sample {
    sihks: Mutex<Reservoir>,
    local: Mutex<Reservoir>,
}

/// A [`Sample`]'s rows as plain data (to send it to another process).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct SampleRows {
    sihks: Vec<SampleItem>,
    local: Vec<SampleItem>,
}

impl SampleRows {
    /// Rows held (SI-HKS, local).
    pub fn len(&self) -> (usize, usize) {
        (self.sihks.len(), self.local.len())
    }

    /// True when there is no row at all.
    pub fn is_empty(&self) -> bool {
        self.sihks.is_empty() && self.local.is_empty()
    }
}

impl Sample {
    /// An empty sample keeping at most `cap` rows of each kind.
    pub fn new(cap: usize) -> Self {
        Self {
            sihks: Mutex::new(Reservoir::new(cap)),
            local: Mutex::new(Reservoir::new(cap)),
        }
    }

    /// Its rows.
    pub fn into_rows(self) -> SampleRows {
        let take = |r: Mutex<Reservoir>| -> Vec<SampleItem> {
            r.into_inner()
                .map(|r| r.heap.into_iter().map(|x| x.0).collect())
                .unwrap_or_default()
        };
        SampleRows {
            sihks: take(self.sihks),
            local: take(self.local),
        }
    }

    /// Offers another sample's rows: afterwards this is the sample of both shape sets
    /// (for disjoint sets of shape ids).
    pub fn add(&self, rows: SampleRows) {
        if let Ok(mut g) = self.sihks.lock() {
            g.offer(rows.sihks);
        }
        if let Ok(mut g) = self.local.lock() {
            g.offer(rows.local);
        }
    }
}

/// k-means words from one reservoir's sample (rows in (shape, vertex) order, whatever
/// order the threads offered them in), and the sample size.
fn train_words(
    reservoir: Mutex<Reservoir>,
    params: &IndexParams,
    standardise: bool,
) -> Result<(Vocabulary, usize), IngestError> {
    let mut sample: Vec<SampleItem> = reservoir
        .into_inner()
        .map(|r| r.heap.into_iter().map(|x| x.0).collect())
        .unwrap_or_default();
    sample.sort_by_key(|s| (s.shape, s.vertex));
    let dim = sample.first().map(|s| s.row.len()).unwrap_or(0);
    let rows: Vec<f32> = sample.iter().flat_map(|s| s.row.iter().copied()).collect();
    let taken = sample.len();
    drop(sample);
    let n = rows.len().checked_div(dim).unwrap_or(0);
    let train = if standardise {
        Vocabulary::train_standardised
    } else {
        Vocabulary::train
    };
    let words = train(
        &rows,
        dim.max(1),
        &vec![1.0; n],
        params.vocab_size,
        params.seed,
    )?;
    Ok((words, taken))
}

impl Reservoir {
    fn new(cap: usize) -> Self {
        Self {
            cap,
            heap: BinaryHeap::new(),
        }
    }

    fn offer(&mut self, items: Vec<SampleItem>) {
        for it in items {
            if self.heap.len() < self.cap {
                self.heap.push(std::cmp::Reverse(it));
            } else if let Some(top) = self.heap.peek() {
                if it > top.0 {
                    self.heap.pop();
                    self.heap.push(std::cmp::Reverse(it));
                }
            }
        }
    }
}

/// A shape's candidate sample rows: keys from a ChaCha8 stream seeded by the index seed
/// and the file's content hash, weights = vertex area / shape area.
fn sample_rows(
    desc: &Descriptors,
    shape: u32,
    hash: &[u8; 32],
    seed: u64,
    cap: usize,
) -> Vec<SampleItem> {
    let valid = |v: usize| desc.valid.get(v).copied().unwrap_or(true);
    let total: f64 = (0..desc.len())
        .filter(|v| valid(*v))
        .map(|v| desc.vertex_area[v])
        .filter(|a| a.is_finite() && *a > 0.0)
        .sum();
    if (total.is_nan() || total <= 0.0) || cap == 0 {
        return Vec::new();
    }
    let mut s = [0u8; 8];
    s.copy_from_slice(&hash[..8]);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ u64::from_le_bytes(s));
    let mut items: Vec<SampleItem> = Vec::new();
    for v in 0..desc.len() {
        let u: f64 = rng.random::<f64>();
        let a = desc.vertex_area[v];
        if !(valid(v) && a.is_finite() && a > 0.0) {
            continue;
        }
        let row = desc.row(v);
        if row.iter().any(|x| !x.is_finite()) {
            continue;
        }
        let key = u.max(f64::MIN_POSITIVE).ln() / (a / total);
        items.push(SampleItem {
            key,
            shape,
            vertex: v as u32,
            row: row.to_vec(),
        });
    }
    // Only this shape's best `cap` can enter the global reservoir.
    if items.len() > cap {
        items.sort_by(|a, b| b.cmp(a));
        items.truncate(cap);
    }
    items
}

struct Progress {
    bar: Option<indicatif::ProgressBar>,
    start: Instant,
    vertices: AtomicU64,
}

impl Progress {
    fn new(opts: &IngestOptions, len: usize, what: &str) -> Self {
        let show = opts.progress && !opts.quiet && std::io::stderr().is_terminal();
        let bar = show.then(|| {
            let b = indicatif::ProgressBar::new(len as u64);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{prefix} [{bar:30}] {pos}/{len} shapes  {msg}  ETA {eta}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            b.set_prefix(what.to_string());
            b
        });
        Self {
            bar,
            start: Instant::now(),
            vertices: AtomicU64::new(0),
        }
    }
    fn tick(&self, vertices: u64) {
        let total = self.vertices.fetch_add(vertices, Ordering::Relaxed) + vertices;
        if let Some(b) = &self.bar {
            let rate = total as f64 / self.start.elapsed().as_secs_f64().max(1e-9);
            b.set_message(format!("{rate:.0} vertices/s"));
            b.inc(1);
        }
    }
    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// Pass 1's result for one shape: its descriptors (unless left in the cache) and what its
/// record needs (band, rescale, counts, cache hit, note, timings). Serialisable; send it
/// [`Done::without_descriptors`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Done {
    described: Option<Described>,
    band: (f64, f64),
    rescaled_by: i32,
    components: u32,
    vertices: u32,
    faces: u32,
    hit: bool,
    note: Option<String>,
    timings: heatseek_index::BagTimings,
}

impl Done {
    /// The same result without the descriptors (what the record needs; small).
    pub fn without_descriptors(&self) -> Done {
        Done {
            described: None,
            note: self.note.clone(),
            ..*self
        }
    }

    /// Whether the descriptors are held here (no cache), not only in the cache.
    pub fn has_descriptors(&self) -> bool {
        self.described.is_some()
    }

    /// Whether the descriptors came from the cache.
    pub fn hit(&self) -> bool {
        self.hit
    }
}

/// Spectra a caller already has, by the file's content hash (blake3 of its bytes, hex, as
/// in [`ShapeRecord::content_hash`]): see [`ingest_files_with_spectra`].
pub type KnownSpectra<'a> = std::collections::HashMap<String, &'a ShapeSpectrum>;

/// Descriptors of one scanned file, from the cache or computed (and cached); from the
/// caller's spectrum when `known` has one for the file's content.
fn describe_one(
    s: &Scanned,
    params: &IndexParams,
    cache: Option<&Path>,
    known: Option<&KnownSpectra<'_>>,
) -> Result<Done, String> {
    let cp = cache.map(|d| cache_path(d, &s.hash, params));
    if let Some(e) = cp.as_deref().and_then(read_cache) {
        return Ok(Done {
            band: e.described.band,
            rescaled_by: e.described.rescaled_by,
            components: e.described.components,
            vertices: e.vertices,
            faces: e.faces,
            timings: e.described.timings,
            note: e.described.refinement.note(),
            described: Some(e.described),
            hit: true,
        });
    }
    let (hash, mesh, _) = load_file(&s.file)?;
    if hash != s.hash {
        return Err("file changed while it was being indexed".into());
    }
    let hex = blake3::Hash::from_bytes(s.hash).to_hex();
    let mut d = match known.and_then(|k| k.get(hex.as_str())) {
        // No eigensolve: the same spectrum `describe_mesh` would compute (the caller's
        // promise), so the same descriptors.
        Some(sp) => {
            let mut d = describe_spectrum(sp, &params.descriptor);
            // What describe_mesh measures from the mesh, which a spectrum does not hold.
            if let Shape::Mesh(m) = &mesh {
                d.open_boundary = heatseek_mesh::crop::longest_boundary_loop(m) as f32;
            }
            d
        }
        None => describe_mesh(&mesh, &params.descriptor).map_err(|e| e.to_string())?,
    };
    // The library side only: a query is never described with views.
    if let Shape::Mesh(m) = &mesh {
        let t = std::time::Instant::now();
        d.views = describe_views(m, &params.views, &params.descriptor);
        d.plane_views = describe_plane_views(m, &params.views, &params.descriptor);
        d.timings.spectrum_s += t.elapsed().as_secs_f64();
    }
    let (vertices, faces) = (mesh.vertex_count() as u32, mesh.face_count() as u32);
    drop(mesh);
    let entry = CacheEntry {
        described: d,
        vertices,
        faces,
    };
    if let Some(p) = &cp {
        write_cache(p, &entry);
    }
    Ok(Done {
        band: entry.described.band,
        rescaled_by: entry.described.rescaled_by,
        components: entry.described.components,
        vertices,
        faces,
        timings: entry.described.timings,
        note: entry.described.refinement.note(),
        described: Some(entry.described),
        hit: false,
    })
}

/// Pass 0 over `files`: scanned shapes and skipped files, in input order.
fn pass0(
    files: &[FileEntry],
    params: &IndexParams,
    opts: &IngestOptions,
) -> (Vec<Scanned>, Vec<Skipped>) {
    let mut ok = Vec::new();
    let mut bad = Vec::new();
    for r in scan_files(files, params, opts) {
        match r {
            Ok(s) => ok.push(s),
            Err(k) => bad.push(k),
        }
    }
    (ok, bad)
}

/// Pass 0 over `files` (in the current rayon pool): per file, in input order, what it is
/// (hash, vertices, Weyl band) or why it is skipped.
pub fn scan_files(
    files: &[FileEntry],
    params: &IndexParams,
    opts: &IngestOptions,
) -> Vec<Result<Scanned, Skipped>> {
    let prog = Progress::new(opts, files.len(), "reading");
    let res: Vec<Result<Scanned, Skipped>> = files
        .par_iter()
        .map(|(file, rel, class)| {
            if opts.cancelled() {
                return Err(Skipped {
                    path: rel.clone(),
                    reason: "cancelled".into(),
                });
            }
            let r = load_file(file).map(|(hash, mesh, labels)| Scanned {
                file: file.clone(),
                rel: rel.clone(),
                class: class.clone(),
                hash,
                vertices: mesh.vertex_count() as u32,
                weyl: weyl_estimate(&mesh, &labels, params),
            });
            prog.tick(r.as_ref().map(|s| s.vertices as u64).unwrap_or(0));
            r.map_err(|reason| Skipped {
                path: rel.clone(),
                reason,
            })
        })
        .collect();
    prog.finish();
    res
}

/// Pass 1 (in the current rayon pool): descriptors for every scanned shape, from the
/// cache or computed (and cached), feeding `sample` when given. `ids` are the shapes' ids
/// in the whole library, which key the sample (`None`: `scanned` is the whole library,
/// ids 0, 1, …). Per-shape results in input order; with a cache the descriptors are not
/// kept ([`bag_shapes`] reads them back).
pub fn describe_shapes(
    scanned: &[Scanned],
    ids: Option<&[u32]>,
    params: &IndexParams,
    opts: &IngestOptions,
    sample: Option<&Sample>,
    known: Option<&KnownSpectra<'_>>,
) -> Vec<Result<Done, String>> {
    let reservoir = sample;
    let prog = Progress::new(opts, scanned.len(), "describing");
    let cache = opts.cache_dir.as_deref();
    let res = scanned
        .par_iter()
        .enumerate()
        .map(|(i, s)| {
            if opts.cancelled() {
                return Err("cancelled".to_string());
            }
            let id = ids.and_then(|x| x.get(i).copied()).unwrap_or(i as u32);
            let r = describe_one(s, params, cache, known).map(|mut d| {
                if let (Some(res), Some(desc)) = (reservoir, &d.described) {
                    let (seed, cap) = (params.seed, params.sample_cap);
                    let items = sample_rows(&desc.descriptors, id, &s.hash, seed, cap);
                    if let Ok(mut g) = res.sihks.lock() {
                        g.offer(items);
                    }
                    if let Some(l) = &desc.local {
                        // The same keys pick the same vertices for both vocabularies.
                        let items = sample_rows(&l.whole, id, &s.hash, seed, cap);
                        if let Ok(mut g) = res.local.lock() {
                            g.offer(items);
                        }
                    }
                }
                if cache.is_some() {
                    // Bounded memory: pass 2 reads it back from the cache.
                    d.described = None;
                }
                d
            });
            prog.tick(s.vertices as u64);
            r
        })
        .collect();
    prog.finish();
    res
}

/// Ingests `files` (file, relative path, class) into a new index (see the crate docs).
pub fn ingest_files(
    files: &[FileEntry],
    opts: &IngestOptions,
) -> Result<(Index, IngestSummary), IngestError> {
    ingest_files_with_spectra(files, opts, None)
}

/// [`ingest_files`], describing a file whose content hash is in `known` from that spectrum
/// instead of eigensolving its mesh again. Each spectrum must be what
/// `heatseek_descriptor::spectrum` gives for the file's mesh (as loaded here: the bytes,
/// the detected format, `heatseek_mesh::load_bytes`) with `opts.params.descriptor.spectrum`;
/// then the index is the one [`ingest_files`] builds. For a caller that needs every
/// spectrum itself (evaluation: the baseline and the variants), so that each mesh is
/// eigensolved once per run. A descriptor-cache hit still skips both.
pub fn ingest_files_with_spectra(
    files: &[FileEntry],
    opts: &IngestOptions,
    known: Option<&KnownSpectra<'_>>,
) -> Result<(Index, IngestSummary), IngestError> {
    let t0 = Instant::now();
    create_cache_dir(opts)?;
    let pool = pool(opts.jobs)?;
    pool.install(|| ingest_in_pool(files, opts, t0, known))
}

/// Creates `opts.cache_dir` (and its parents) if it is set and missing.
pub fn create_cache_dir(opts: &IngestOptions) -> Result<(), IngestError> {
    if let Some(d) = &opts.cache_dir {
        std::fs::create_dir_all(d).map_err(|source| IngestError::Io {
            path: d.clone(),
            source,
        })?;
    }
    Ok(())
}

/// A rayon pool of `jobs` threads (0 = all cores) for the passes.
pub fn thread_pool(jobs: usize) -> Result<rayon::ThreadPool, IngestError> {
    pool(jobs)
}

fn ingest_in_pool(
    files: &[FileEntry],
    opts: &IngestOptions,
    t0: Instant,
    known: Option<&KnownSpectra<'_>>,
) -> Result<(Index, IngestSummary), IngestError> {
    let mut params = opts.params.clone();
    let mut summary = IngestSummary::default();

    // Pass 0.
    let (scanned, skipped) = pass0(files, &params, opts);
    opts.check_cancel()?;
    summary.timings.scan_s = t0.elapsed().as_secs_f64();
    let (window, source) = library_window(&scanned, &params, opts.tau);
    summary.window_source = source.into();
    params.descriptor.sihks.window = window;
    summary.window = Some(window);
    params
        .descriptor
        .sihks
        .check()
        .map_err(IngestError::Parameters)?;

    // Pass 1.
    let t1 = Instant::now();
    let sample = Sample::new(params.sample_cap);
    let done = describe_shapes(&scanned, None, &params, opts, Some(&sample), known);
    opts.check_cancel()?;
    summary.timings.describe_s = t1.elapsed().as_secs_f64();
    let (mut good, skipped) = split_described(&scanned, done, skipped)?;

    // Vocabularies.
    let t2 = Instant::now();
    let index = train_vocabularies(params, sample, &mut summary)?;
    summary.timings.vocabulary_s = t2.elapsed().as_secs_f64();

    // Pass 2.
    let t3 = Instant::now();
    let bags = bag_shapes(&index, &scanned, &mut good, opts, known);
    opts.check_cancel()?;
    let index = finish_index(index, &scanned, good, bags, skipped, &mut summary)?;
    summary.timings.bags_s = t3.elapsed().as_secs_f64();
    summary.timings.total_s = t0.elapsed().as_secs_f64();
    Ok((index, summary))
}

/// Pass 1's described shapes: (index into `scanned`, result), in order.
pub type Described1 = Vec<(usize, Done)>;

/// After pass 1: the shapes described (index into `scanned`, result), in order, and every
/// skipped file so far (pass 0's `skipped` plus pass 1's failures, sorted by path);
/// [`IngestError::NothingIndexed`] when no shape was described.
pub fn split_described(
    scanned: &[Scanned],
    done: Vec<Result<Done, String>>,
    mut skipped: Vec<Skipped>,
) -> Result<(Described1, Vec<Skipped>), IngestError> {
    let good = described_or_skipped(scanned, done, &mut skipped);
    skipped.sort_by(|a, b| a.path.cmp(&b.path));
    if good.is_empty() {
        return Err(IngestError::NothingIndexed { skipped });
    }
    Ok((good, skipped))
}

/// Pass 1's results (one per `scanned` entry, in order): the shapes described (index into
/// `scanned`, result), in order; each failure is appended to `skipped` (its path, why).
pub fn described_or_skipped(
    scanned: &[Scanned],
    done: Vec<Result<Done, String>>,
    skipped: &mut Vec<Skipped>,
) -> Described1 {
    let mut good: Vec<(usize, Done)> = Vec::new();
    for (i, r) in done.into_iter().enumerate() {
        match r {
            Ok(d) => good.push((i, d)),
            Err(reason) => skipped.push(Skipped {
                path: scanned[i].rel.clone(),
                reason,
            }),
        }
    }
    good
}

/// The vocabularies (k-means on the library's whole `sample`) and the index they start:
/// `params` (with the window), the words, no shapes yet. Records the sample size and the
/// Lloyd outcome in `summary`.
pub fn train_vocabularies(
    params: IndexParams,
    sample: Sample,
    summary: &mut IngestSummary,
) -> Result<Index, IngestError> {
    let (vocabulary, n) = train_words(sample.sihks, &params, params.standardise)?;
    summary.sample_size = n;
    let local_vocabulary = if params.descriptor.local.is_on() {
        Some(train_words(sample.local, &params, false)?.0)
    } else {
        None
    };
    summary.vocabulary = Some((
        vocabulary.iterations,
        vocabulary.converged,
        vocabulary.sigma,
    ));
    Ok(Index {
        params,
        vocabulary,
        local_vocabulary,
        shapes: Vec::new(),
        skipped: Vec::new(),
        idf: Vec::new(),
    })
}

/// The last step: `index` (from [`train_vocabularies`]) with one record per shape of
/// `good` (in order, ids from 0) whose bag in `bags` (one per `good` entry) was made,
/// the skipped files (`skipped` and failed bags, sorted by path) and idf; `summary` gets
/// the per-shape counts. [`IngestError::NothingIndexed`] when no bag was made.
pub fn finish_index(
    mut index: Index,
    scanned: &[Scanned],
    good: Vec<(usize, Done)>,
    bags: Vec<Bags>,
    mut skipped: Vec<Skipped>,
    summary: &mut IngestSummary,
) -> Result<Index, IngestError> {
    let (records, more_skipped) = records_from(&index, scanned, good, bags, 0, summary);
    skipped.extend(more_skipped);
    skipped.sort_by(|a, b| a.path.cmp(&b.path));
    if records.is_empty() {
        return Err(IngestError::NothingIndexed { skipped });
    }
    index.shapes = records;
    index.skipped = skipped.clone();
    index.refresh_idf();
    summary.skipped = skipped;
    Ok(index)
}

/// A shape's whole bag, part bags and local bags, or why they could not be made.
pub type Bags = Result<Bagged, String>;

/// What pass 2 makes of one shape: the bags of its record ([`ShapeRecord`]'s fields).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Bagged {
    /// The whole bag.
    pub bag: Vec<f32>,
    /// The part bags.
    pub parts: Vec<PartBag>,
    /// The local-signature bags.
    pub local: Option<LocalBags>,
    /// The partial views' bags.
    pub views: Vec<Vec<f32>>,
    /// The plane views' bags.
    pub plane_views: Vec<Vec<f32>>,
    /// The longest boundary loop over √area.
    pub open_boundary: f32,
}

/// Pass 2 (in the current rayon pool): bags of the described shapes `good` (index into
/// `scanned`, pass 1's result), one per entry in order; descriptors from the result when
/// it kept them, else from the cache (recomputed if the entry vanished).
pub fn bag_shapes(
    index: &Index,
    scanned: &[Scanned],
    good: &mut [(usize, Done)],
    opts: &IngestOptions,
    known: Option<&KnownSpectra<'_>>,
) -> Vec<Bags> {
    let prog = Progress::new(opts, good.len(), "bagging");
    let cache = opts.cache_dir.as_deref();
    let res = good
        .par_iter_mut()
        .map(|(i, d)| {
            let s = &scanned[*i];
            if opts.cancelled() {
                return Err("cancelled".to_string());
            }
            let described = match d.described.take() {
                Some(x) => Some(x),
                None => cache
                    .map(|c| cache_path(c, &s.hash, &index.params))
                    .and_then(|p| read_cache(&p))
                    .map(|e| e.described),
            };
            let r = match described {
                // The cache entry vanished between the passes: compute it again.
                None => describe_one(s, &index.params, None, known)
                    .and_then(|x| x.described.ok_or_else(|| "no descriptors".into()))
                    .and_then(|x| index.bag_for_descriptors(&x).map_err(|e| e.to_string())),
                Some(x) => index.bag_for_descriptors(&x).map_err(|e| e.to_string()),
            };
            prog.tick(s.vertices as u64);
            r.map(|b| Bagged {
                bag: b.bag,
                parts: b.parts,
                local: b.local,
                views: b.views,
                plane_views: b.plane_views,
                open_boundary: b.open_boundary,
            })
        })
        .collect();
    prog.finish();
    res
}

/// Shape records (ids from `first_id`, in input order) and the shapes whose bag failed.
fn records_from(
    index: &Index,
    scanned: &[Scanned],
    good: Vec<(usize, Done)>,
    bags: Vec<Bags>,
    first_id: u32,
    summary: &mut IngestSummary,
) -> (Vec<ShapeRecord>, Vec<Skipped>) {
    let window = index.params.descriptor.sihks.window;
    let range = index.params.window_scale_range();
    let mut records = Vec::new();
    let mut skipped = Vec::new();
    let mut id = first_id;
    for ((i, d), bag) in good.into_iter().zip(bags) {
        let s = &scanned[i];
        match bag {
            Err(reason) => skipped.push(Skipped {
                path: s.rel.clone(),
                reason,
            }),
            Ok(Bagged {
                bag,
                parts,
                local,
                views,
                plane_views,
                open_boundary,
            }) => {
                let moved = shift_band(d.band, d.rescaled_by);
                let fit = window_fit(moved, &window, range);
                let fit_matters = index.params.descriptor.sihks.bands_must_fit();
                if d.rescaled_by != 0 {
                    summary.rescaled.push((s.rel.clone(), d.rescaled_by));
                }
                if let Some(n) = &d.note {
                    summary.notes.push((s.rel.clone(), n.clone()));
                }
                if s.weyl.0.is_finite() && d.band.0.is_finite() {
                    let (lo, hi) = summary.weyl_error.unwrap_or((0.0, f64::NEG_INFINITY));
                    summary.weyl_error = Some((
                        lo.max((d.band.0 - s.weyl.0).abs()),
                        hi.max(d.band.1 - s.weyl.1),
                    ));
                }
                if fit_matters && !fit.fits {
                    summary.out_of_window.push(OutOfWindow {
                        path: s.rel.clone(),
                        band: moved,
                        room: (fit.room_below, fit.room_above),
                    });
                }
                if d.hit {
                    summary.cache_hits += 1;
                } else {
                    summary.computed += 1;
                    summary.timings.spectrum_sum_s += d.timings.spectrum_s;
                    summary.timings.sihks_sum_s += d.timings.sihks_s;
                }
                summary.vertices += d.vertices as u64;
                summary.indexed += 1;
                records.push(ShapeRecord {
                    id,
                    path: s.rel.clone(),
                    class: s.class.clone(),
                    vertices: d.vertices,
                    faces: d.faces,
                    components: d.components,
                    bag,
                    parts,
                    local,
                    band: d.band,
                    // The bag is reliable when the band fits as described (at the shape's
                    // own scale, or rescaled); the summary names shapes that miss the
                    // promised range.
                    fits_window: !fit_matters || window_fit(moved, &window, (1.0, 1.0)).fits,
                    content_hash: blake3::Hash::from_bytes(s.hash).to_hex().to_string(),
                    views,
                    plane_views,
                    open_boundary,
                });
                id += 1;
            }
        }
    }
    (records, skipped)
}

/// Adds (or replaces, by relative path) shapes in `index` with its existing vocabulary
/// and τ window. Failures are listed in the summary and in `index.skipped`.
///
/// As pieces (for a driver that runs them on several machines): [`scan_files`] (pass 0
/// with `index.params`) → [`describe_shapes`] (pass 1, no sample) →
/// [`described_or_skipped`] → [`bag_shapes`] with `index` (pass 2; only its params and
/// words are used, see [`words_only`]) → [`add_records`].
pub fn add_files(
    index: &mut Index,
    files: &[FileEntry],
    opts: &IngestOptions,
) -> Result<IngestSummary, IngestError> {
    let t0 = Instant::now();
    create_cache_dir(opts)?;
    let pool = pool(opts.jobs)?;
    pool.install(|| {
        let mut summary = IngestSummary::default();
        let params = index.params.clone();
        let (scanned, mut skipped) = pass0(files, &params, opts);
        opts.check_cancel()?;
        summary.timings.scan_s = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let done = describe_shapes(&scanned, None, &params, opts, None, None);
        opts.check_cancel()?;
        summary.timings.describe_s = t1.elapsed().as_secs_f64();
        let mut good = described_or_skipped(&scanned, done, &mut skipped);
        let t3 = Instant::now();
        let bags = bag_shapes(index, &scanned, &mut good, opts, None);
        opts.check_cancel()?;
        add_records(index, &scanned, good, bags, skipped, &mut summary);
        summary.timings.bags_s = t3.elapsed().as_secs_f64();
        summary.timings.total_s = t0.elapsed().as_secs_f64();
        Ok(summary)
    })
}

/// `index`'s parameters and words without its shapes, skipped files or idf: all that pass
/// 2 ([`bag_shapes`]) needs, small enough to send to every worker of a cluster.
pub fn words_only(index: &Index) -> Index {
    Index {
        params: index.params.clone(),
        vocabulary: index.vocabulary.clone(),
        local_vocabulary: index.local_vocabulary.clone(),
        shapes: Vec::new(),
        skipped: Vec::new(),
        idf: Vec::new(),
    }
}

/// The last step of [`add_files`]: one record per shape of `good` (index into `scanned`,
/// in order; ids from `index.next_id()`) whose bag in `bags` was made, replacing any
/// record or skipped entry of the same path; `skipped` (pass 0's and pass 1's failures, in
/// that order) and the failed bags recorded in `index.skipped`; idf recomputed. `summary`
/// gets the window (the index's), the per-shape counts and the skipped files (by path).
pub fn add_records(
    index: &mut Index,
    scanned: &[Scanned],
    good: Described1,
    bags: Vec<Bags>,
    mut skipped: Vec<Skipped>,
    summary: &mut IngestSummary,
) {
    summary.window = Some(index.params.descriptor.sihks.window);
    summary.window_source = "index".into();
    let first = index.next_id();
    let (records, more) = records_from(index, scanned, good, bags, first, summary);
    skipped.extend(more);
    for r in records {
        index.skipped.retain(|k| k.path != r.path);
        index.shapes.retain(|s| s.path != r.path);
        index.shapes.push(r);
    }
    for k in &skipped {
        index.skipped.retain(|x| x.path != k.path);
        index.skipped.push(k.clone());
    }
    index.shapes.sort_by(|a, b| a.path.cmp(&b.path));
    index.skipped.sort_by(|a, b| a.path.cmp(&b.path));
    index.refresh_idf();
    skipped.sort_by(|a, b| a.path.cmp(&b.path));
    summary.skipped = skipped;
}

/// Removes shapes (and skipped entries) by relative path; returns the paths that matched
/// nothing. idf is recomputed; the vocabulary and other bags are unchanged.
pub fn remove_paths(index: &mut Index, paths: &[String]) -> Vec<String> {
    let mut missing = Vec::new();
    for p in paths {
        let p = normalise_rel(p);
        let before = index.shapes.len() + index.skipped.len();
        index.shapes.retain(|s| s.path != p);
        index.skipped.retain(|s| s.path != p);
        if index.shapes.len() + index.skipped.len() == before {
            missing.push(p);
        }
    }
    index.refresh_idf();
    missing
}

/// The idf of `bags` for `v` words (re-exported for callers building indexes by hand).
pub fn idf_of(bags: &[Vec<f32>], v: usize) -> Vec<f32> {
    distance::idf(bags.iter().map(|b| b.as_slice()), v)
}
