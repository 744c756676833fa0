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

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

pub mod cache;
mod files;
mod progress;
mod sample;
mod update;
mod window;

pub use files::{
    collection_files, default_cache_dir, file_entries, read_labels, relative, scan_dir, FileEntry,
};
pub use sample::{Sample, SampleItem, SampleRows};
pub use update::{add_files, add_records, remove_paths, words_only};
pub use window::{library_window, window_from_weyl};

use progress::Progress;
use sample::{sample_rows, train_words};
use window::weyl_estimate;

use cache::{cache_path, read_cache, write_cache, CacheEntry};
use heatseek_descriptor::{shift_band, window_fit, ShapeSpectrum, TauWindow};
use heatseek_index::{
    describe_mesh, describe_plane_views, describe_spectrum, describe_views, distance, Described,
    Index, IndexError, IndexParams, LocalBags, PartBag, ShapeRecord, Skipped,
};
use heatseek_mesh::Shape;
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

/// The idf of `bags` for `v` words (re-exported for callers building indexes by hand).
pub fn idf_of(bags: &[Vec<f32>], v: usize) -> Vec<f32> {
    distance::idf(bags.iter().map(|b| b.as_slice()), v)
}
