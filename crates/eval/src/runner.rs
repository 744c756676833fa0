//! The evaluation runner: here is a labelled collection, give me a retrieval report.
//!
//! Two protocols, each with heatseek's SI-HKS bags and a plain-HKS baseline built from
//! **the same eigenpairs** (every mesh is eigensolved exactly once per run):
//!
//! 1. **Leave-one-out** (`loo`): the collection is indexed once; every shape is a query
//!    against all the others (itself excluded). K = class size − 1.
//! 2. **Variants** (`variants`, SHREC 2010 style): every collection shape is transformed by
//!    every requested variant kind at every strength ([`VariantMaker`]); each variant is a
//!    query; the database is the collection plus all variants, excluding for each query
//!    the shapes with its own source and kind (itself and its siblings at other strengths).
//!    K = the query's class members left after that exclusion.
//!
//! What is built like the product does it: the τ window is chosen from the collection's
//! spectra with the index's promised scale margin (`heatseek index`), the vocabulary is
//! trained on the collection's descriptors, and every mesh's bag comes from
//! [`heatseek_index::describe_spectrum`] and [`Index::bag_for_descriptors`] — the path
//! ingest and query share, including the power-of-two rescale of a shape whose band does
//! not fit the window. Variants are described with that index unchanged, as
//! `heatseek add` / `heatseek query` would.
//!
//! The baseline ("HKS"): h(x, t) at [`EvalOptions::hks_times`] times log-spaced over the
//! collection's informative τ band (where the library's heat diffusion is informative),
//! log-transformed per coordinate (h spans orders of magnitude across t; k-means on raw
//! values would see only the smallest t), vocabulary and bags with the same index code
//! and sizes. It is not scale-invariant: that is the point of the comparison.
//!
//! Ranking is an exact scan with the index's distance (Hellinger by default, for both
//! methods); the databases here are small enough that a scan is faster than building any
//! search structure.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use heatseek_descriptor::{
    band, band_union, hks, spectrum, Descriptors, HksParams, ShapeSpectrum, TauWindow,
};
use heatseek_index::{
    describe_spectrum, distance, expand, median_class_size, shape_distance, Expansion, Index,
    IndexParams, LocalBags, PartBag, ShapeBags, ShapeRecord, Vocabulary,
};
use heatseek_ingest::{ingest_files_with_spectra, FileEntry, IngestOptions, KnownSpectra};
use heatseek_mesh::{Shape, TriMesh};
use rand::seq::index::sample;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::metrics::{query_metrics, rank_by_distance};
use crate::report::{MethodResult, ProtocolReport, QueryRecord, Report, StageTime};
use crate::spectra_cache::SpectraCache;

/// Mesh file extensions a collection scan picks up.
pub const MESH_EXTENSIONS: [&str; 5] = heatseek_mesh::walk::MESH_EXTENSIONS;

/// The methods compared, heatseek's own first.
pub const METHODS: [&str; 2] = ["SI-HKS", "HKS"];

/// One labelled shape of a collection.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct LabelledShape {
    /// Path relative to the collection root, '/' separated (the report's name for it).
    pub path: String,
    /// Class label.
    pub class: String,
    /// The file on disk.
    pub file: PathBuf,
}

/// Makes variants of a mesh. Implemented by the variants module; tests use simple ones.
pub trait VariantMaker: Sync {
    /// Every kind this maker knows, in report order.
    fn kinds(&self) -> Vec<String>;
    /// The variant of `mesh` (collection shape `source`) of `kind` at `strength` (1..=5),
    /// deterministic in `seed` (the runner passes
    /// [`crate::variants::variant_seed`]`(base seed, source path)`, as `heatseek variants`
    /// does, so `heatseek variants --seed S` writes the very meshes `heatseek eval --seed S`
    /// evaluates). `Err` when the kind does not apply to this shape (for
    /// example articulation without a known skeleton) or generation failed.
    fn make(
        &self,
        mesh: &TriMesh,
        source: &LabelledShape,
        kind: &str,
        strength: u8,
        seed: u64,
    ) -> Result<TriMesh, String>;
}

/// Progress callback: (stage, done, total). Called from worker threads.
pub type Progress<'a> = &'a (dyn Fn(&str, usize, usize) + Sync);

/// What to run and how.
#[derive(Clone, Debug, Serialize)]
pub struct EvalOptions {
    /// Descriptor, vocabulary and distance settings for ingest (which chooses the τ window
    /// from the collection); ignored when an index is given.
    pub params: IndexParams,
    /// Ingest's descriptor cache and, under `eval-spectra/`, the eigenpairs of the
    /// collection and of every variant ([`SpectraCache`]); None: in memory.
    pub cache_dir: Option<PathBuf>,
    /// Run protocol 1 (leave-one-out).
    pub leave_one_out: bool,
    /// Variant kinds for protocol 2 (empty: protocol 2 is not run).
    pub kinds: Vec<String>,
    /// Strengths for protocol 2.
    pub strengths: Vec<u8>,
    /// Make variants of only the first N shapes of each class (by path); the database
    /// still holds the whole collection. `None`: every shape.
    pub variant_sources: Option<usize>,
    /// Seed of the variants.
    pub seed: u64,
    /// Number of HKS times of the baseline (0: no baseline).
    pub hks_times: usize,
    /// Hits per query kept in the report.
    pub top: usize,
    /// Query expansion of the SI-HKS rankings, as the searcher does it (the HKS baseline
    /// is ranked plainly).
    pub expansion: Expansion,
    /// Worker threads (0: rayon's default).
    pub jobs: usize,
    /// The command line, for the report.
    pub command: String,
    /// The collection as given, for the report.
    pub collection: String,
}

impl Default for EvalOptions {
    fn default() -> Self {
        Self {
            params: IndexParams::default(),
            cache_dir: None,
            leave_one_out: true,
            kinds: Vec::new(),
            strengths: (1..=5).collect(),
            variant_sources: None,
            seed: 1,
            hks_times: 6,
            top: 5,
            expansion: Expansion::default(),
            jobs: 0,
            command: String::new(),
            collection: String::new(),
        }
    }
}

/// The most HKS times the baseline takes (its descriptor dimension). `--hks-times
/// 100000000000` once sized a vertices × times matrix by it and aborted on the allocation.
pub const MAX_HKS_TIMES: usize = 1024;

/// Why an evaluation could not run.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// Reading the collection folder failed.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The folder or file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// Too few usable shapes to evaluate anything.
    #[error("{0}")]
    NotEnough(String),
    /// The vocabulary could not be trained.
    #[error("vocabulary ({method}): {source}")]
    Vocabulary {
        /// SI-HKS or HKS.
        method: String,
        /// The index crate's error.
        source: heatseek_index::VocabError,
    },
    /// The options make no sense.
    #[error("{0}")]
    Options(String),
    /// Ingest failed as a whole (not a single file: those are skipped and reported).
    #[error("indexing the collection: {0}")]
    Ingest(#[from] heatseek_ingest::IngestError),
    /// The thread pool could not be built.
    #[error("thread pool: {0}")]
    Pool(String),
}

/// The labelled shapes under `root`, as ingest scans them ([`heatseek_ingest::scan_dir`]:
/// sorted by path, class = parent folder relative to the root), with classes from a
/// `path,class` CSV when `labels` is given. A file directly in the root (ingest's
/// "unlabelled") is labelled by its name without a trailing number (`horse-03.obj` →
/// `horse`), so a flat folder of numbered files is a benchmark too.
pub fn scan_collection(root: &Path) -> Result<Vec<LabelledShape>, EvalError> {
    scan_collection_with_labels(root, None)
}

/// [`scan_collection`] with an optional `path,class` CSV overriding the folder labels.
pub fn scan_collection_with_labels(
    root: &Path,
    labels: Option<&Path>,
) -> Result<Vec<LabelledShape>, EvalError> {
    let files = heatseek_ingest::scan_dir(root)?;
    let table = match labels {
        Some(l) => heatseek_ingest::read_labels(l)?,
        None => BTreeMap::new(),
    };
    Ok(files
        .into_iter()
        .map(|(file, path, class)| {
            let class = match table.get(&path) {
                Some(c) => c.clone(),
                None if !path.contains('/') => class_from_stem(&file),
                None => class,
            };
            LabelledShape { path, class, file }
        })
        .collect())
}

/// `horse-03` → `horse`, `ball_on_stand_2` → `ball_on_stand`, `cat` → `cat`.
pub fn class_from_stem(p: &Path) -> String {
    let stem = p
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let t = stem.trim_end_matches(|c: char| c.is_ascii_digit());
    let t = t.trim_end_matches(['-', '_', '.', ' ']);
    if t.is_empty() {
        stem
    } else {
        t.to_string()
    }
}

/// One mesh's bags (one per method), and what the report says about it.
#[derive(Clone, Debug)]
struct Bagged {
    bags: Vec<Vec<f32>>,
    /// SI-HKS part bags (per component, as the index stores them); HKS has none.
    parts: Vec<PartBag>,
    /// The index's local-signature bags (queries in several parts), if it has them.
    local: Option<LocalBags>,
    /// Partial views' bags (collection shapes of an index with views).
    views: Vec<Vec<f32>>,
    /// Plane views' bags (collection shapes of an index with plane views).
    plane_views: Vec<Vec<f32>>,
    /// Longest boundary loop over √area (whether, as a query, it meets views).
    open_boundary: f32,
    fits_window: bool,
}

/// Per-mesh stage times, summed over meshes (thread-seconds).
#[derive(Default)]
struct Sums {
    generate: f64,
    spectrum: f64,
    descriptors: f64,
    bags: f64,
}

/// The two "libraries" built from the collection: SI-HKS index and HKS baseline.
struct Libraries {
    index: Index,
    hks: Option<(HksParams, Vocabulary)>,
}

impl Libraries {
    fn methods(&self) -> usize {
        1 + self.hks.is_some() as usize
    }

    /// Bags of one spectrum for every method (the spectrum is used once for all).
    fn bag(&self, s: &ShapeSpectrum, sums: &Mutex<Sums>) -> Result<Bagged, String> {
        let t0 = Instant::now();
        // SI-HKS through the index's path (rescaled into the window if need be); the HKS
        // baseline from the spectrum as given: it is not scale-invariant.
        let described = describe_spectrum(s, &self.index.params.descriptor);
        let hk = self.hks.as_ref().map(|(p, _)| log_hks(hks(s, p)));
        let t1 = Instant::now();
        let mb = self
            .index
            .bag_for_descriptors(&described)
            .map_err(|e| e.to_string())?;
        let mut bags = vec![mb.bag];
        let parts = mb.parts;
        let local = mb.local;
        if let (Some((_, voc)), Some(h)) = (&self.hks, hk) {
            bags.push(
                voc.bag_rows(&h.values, &h.vertex_area)
                    .map_err(|e| e.to_string())?,
            );
        }
        let t2 = Instant::now();
        let mut g = sums.lock().expect("sums");
        g.descriptors += (t1 - t0).as_secs_f64();
        g.bags += (t2 - t1).as_secs_f64();
        Ok(Bagged {
            bags,
            parts,
            local,
            views: Vec::new(),
            plane_views: Vec::new(),
            open_boundary: 0.0,
            fits_window: mb.fits_window,
        })
    }
}

/// ln h per coordinate (h > 0 on valid rows); invalid rows (components too small to have
/// a spectrum) get zero area so they weigh nothing.
fn log_hks(mut d: Descriptors) -> Descriptors {
    let dim = d.dim;
    for v in 0..d.vertex_area.len() {
        let row = &mut d.values[v * dim..(v + 1) * dim];
        let ok = d.valid.get(v).copied().unwrap_or(true) && row.iter().all(|&x| x > 0.0);
        if ok {
            for x in row.iter_mut() {
                *x = x.ln();
            }
        } else {
            row.iter_mut().for_each(|x| *x = 0.0);
            d.vertex_area[v] = 0.0;
        }
    }
    d
}

/// The vocabulary's training sample: every shape weighs the same (its vertex areas
/// normalised to sum 1), rows of invalid or zero-area vertices are left out, and when the
/// collection has more than `cap` rows each shape keeps a seeded random share
/// proportional to its size (weights scaled up to compensate).
pub fn training_sample(descs: &[&Descriptors], cap: usize, seed: u64) -> (Vec<f32>, Vec<f64>) {
    let dim = descs.first().map(|d| d.dim).unwrap_or(0);
    let usable: Vec<Vec<usize>> = descs
        .iter()
        .map(|d| {
            (0..d.vertex_area.len())
                .filter(|&v| d.vertex_area[v] > 0.0 && d.valid.get(v).copied().unwrap_or(true))
                .collect()
        })
        .collect();
    let total: usize = usable.iter().map(Vec::len).sum();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut values = Vec::new();
    let mut weights = Vec::new();
    for (d, rows) in descs.iter().zip(&usable) {
        if rows.is_empty() {
            continue;
        }
        let area: f64 = rows.iter().map(|&v| d.vertex_area[v]).sum();
        let keep = if total > cap {
            ((cap as f64 * rows.len() as f64 / total as f64).ceil() as usize).clamp(1, rows.len())
        } else {
            rows.len()
        };
        let picked: Vec<usize> = if keep == rows.len() {
            rows.clone()
        } else {
            let mut idx = sample(&mut rng, rows.len(), keep).into_vec();
            idx.sort_unstable();
            idx.into_iter().map(|i| rows[i]).collect()
        };
        let boost = rows.len() as f64 / picked.len() as f64;
        for v in picked {
            values.extend_from_slice(d.row(v));
            weights.push(d.vertex_area[v] / area * boost);
        }
    }
    debug_assert_eq!(values.len(), weights.len() * dim);
    (values, weights)
}

/// A shape in a protocol database: its bags and what the exclusion rule needs.
struct Entry {
    path: String,
    /// The source file's content hash (variants: their source's), for the spectra cache.
    content_hash: String,
    class: String,
    source: usize,
    kind: Option<String>,
    strength: Option<u8>,
    bagged: Bagged,
}

/// Runs the protocols on `shapes` (indexed by ingest, or given as an existing `index` whose
/// records name them by path) and returns the report (not yet written; see
/// [`crate::report::write`]).
pub fn run(
    shapes: &[LabelledShape],
    index: Option<Index>,
    opts: &EvalOptions,
    variants: Option<&dyn VariantMaker>,
    progress: Option<Progress<'_>>,
) -> Result<Report, EvalError> {
    if opts.jobs > heatseek_ingest::MAX_JOBS {
        return Err(EvalError::Options(format!(
            "{} worker threads asked for, at most {} (0: every core)",
            opts.jobs,
            heatseek_ingest::MAX_JOBS
        )));
    }
    if opts.hks_times > MAX_HKS_TIMES {
        return Err(EvalError::Options(format!(
            "{} HKS times asked for the baseline, at most {MAX_HKS_TIMES}",
            opts.hks_times
        )));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.jobs)
        .build()
        .map_err(|e| EvalError::Pool(e.to_string()))?;
    pool.install(|| run_in_pool(shapes, index, opts, variants, progress))
}

/// A file's bytes' blake3 (hex, as ingest records it) and its mesh, loaded as ingest loads it.
fn load_hashed(file: &Path) -> Result<(String, Shape), String> {
    let data = std::fs::read(file).map_err(|e| format!("{}: cannot read: {e}", file.display()))?;
    let hash = blake3::hash(&data).to_hex().to_string();
    let format = heatseek_mesh::io::detect(file, &data).map_err(|e| e.to_string())?;
    let (shape, _) = heatseek_mesh::load_shape_bytes(&data, format)
        .map_err(|e| e.with_path(file).to_string())?;
    Ok((hash, shape))
}

fn tick(progress: Option<Progress<'_>>, stage: &str, done: &AtomicUsize, total: usize) {
    let d = done.fetch_add(1, Ordering::Relaxed) + 1;
    if let Some(p) = progress {
        p(stage, d, total);
    }
}

fn run_in_pool(
    shapes: &[LabelledShape],
    index: Option<Index>,
    opts: &EvalOptions,
    variants: Option<&dyn VariantMaker>,
    progress: Option<Progress<'_>>,
) -> Result<Report, EvalError> {
    let run_start = Instant::now();
    let mut timings: Vec<StageTime> = Vec::new();
    let mut notes: Vec<String> = Vec::new();
    let mut skipped: Vec<(String, String)> = Vec::new();
    let stage = |timings: &mut Vec<StageTime>, name: &str, t: Instant, items: usize| {
        timings.push(StageTime {
            stage: name.to_string(),
            seconds: t.elapsed().as_secs_f64(),
            items,
        });
    };
    if !opts.kinds.is_empty() && variants.is_none() {
        return Err(EvalError::Options(
            "variant kinds were requested but no variant generator was given".into(),
        ));
    }
    if let Some(vm) = variants {
        let known = vm.kinds();
        for k in &opts.kinds {
            if !known.contains(k) {
                return Err(EvalError::Options(format!(
                    "unknown variant kind {k:?}; known: {}",
                    known.join(", ")
                )));
            }
        }
    }

    // 1. Every shape loaded and eigensolved once, before indexing: ingest describes the
    //    collection from these spectra (`ingest_files_with_spectra`, no second
    //    eigensolve), and the baseline and the variants use them too. Loaded as ingest
    //    loads (the bytes, their blake3, the detected format), so the spectrum is the one
    //    ingest would compute.
    let spectrum_params = index
        .as_ref()
        .map_or(&opts.params, |ix| &ix.params)
        .descriptor
        .spectrum
        .clone();
    let wanted: Vec<&LabelledShape> = match &index {
        Some(ix) => {
            let paths: std::collections::BTreeSet<&str> =
                ix.shapes.iter().map(|r| r.path.as_str()).collect();
            shapes
                .iter()
                .filter(|s| paths.contains(s.path.as_str()))
                .collect()
        }
        None => shapes.iter().collect(),
    };
    let t = Instant::now();
    let done = AtomicUsize::new(0);
    let cache = SpectraCache::new(opts.cache_dir.as_deref());
    type Solved = (String, Shape, ShapeSpectrum);
    let solved: Vec<(&str, Result<Solved, String>)> = wanted
        .par_iter()
        .map(|s| {
            let r = load_hashed(&s.file).and_then(|(hash, m)| {
                let sp = spectrum_params.for_shape(&m);
                let key = SpectraCache::shape_key(&hash, &sp, (&m).into());
                cache
                    .get_or_compute(&key, || spectrum(&m, &sp))
                    .map(|(sp, _)| (hash, m, sp))
                    .map_err(|e| e.to_string())
            });
            tick(progress, "eigenpairs (collection)", &done, wanted.len());
            (s.path.as_str(), r)
        })
        .collect();
    stage(
        &mut timings,
        "load + eigenpairs (collection, once: for ingest, HKS and variants)",
        t,
        wanted.len(),
    );
    let mut solved: BTreeMap<&str, Result<Solved, String>> = solved.into_iter().collect();

    // 2. The SI-HKS index: given, or built by ingest exactly as `heatseek index` builds it
    //    (its τ window, its vocabulary sample, its bags), from the spectra above.
    let t = Instant::now();
    let (index, summary) = match index {
        Some(ix) => (ix, None),
        None => {
            let files: Vec<FileEntry> = shapes
                .iter()
                .map(|s| (s.file.clone(), s.path.clone(), s.class.clone()))
                .collect();
            let io = IngestOptions {
                params: opts.params.clone(),
                jobs: opts.jobs,
                cache_dir: opts.cache_dir.clone(),
                quiet: true,
                progress: false,
                ..Default::default()
            };
            if let Some(p) = progress {
                p("indexing the collection (ingest)", 0, shapes.len());
            }
            let known: KnownSpectra = solved
                .values()
                .filter_map(|r| r.as_ref().ok())
                .map(|(hash, _, sp)| (hash.clone(), sp))
                .collect();
            let (ix, sum) = ingest_files_with_spectra(&files, &io, Some(&known))?;
            (ix, Some(sum))
        }
    };
    stage(
        &mut timings,
        "index the collection (ingest)",
        t,
        index.shapes.len(),
    );
    if let Some(sum) = &summary {
        for (name, secs) in [
            (
                "  of which: ingest descriptors (wall)",
                sum.timings.describe_s,
            ),
            ("  of which: ingest vocabulary", sum.timings.vocabulary_s),
            ("  of which: ingest bags", sum.timings.bags_s),
        ] {
            timings.push(StageTime {
                stage: name.into(),
                seconds: secs,
                items: 0,
            });
        }
        if !sum.out_of_window.is_empty() {
            notes.push(format!(
                "{} collection shapes have a measured τ band outside the index window",
                sum.out_of_window.len()
            ));
        }
    }
    for k in &index.skipped {
        skipped.push((k.path.clone(), k.reason.clone()));
    }
    let params = index.params.clone();
    let by_path: BTreeMap<&str, &LabelledShape> =
        shapes.iter().map(|s| (s.path.as_str(), s)).collect();
    let records: Vec<(ShapeRecord, &LabelledShape)> = index
        .shapes
        .iter()
        .filter_map(|r| by_path.get(r.path.as_str()).map(|s| (r.clone(), *s)))
        .collect();
    if records.len() < 2 {
        return Err(EvalError::NotEnough(format!(
            "{} usable shapes of {}: need at least 2",
            records.len(),
            shapes.len()
        )));
    }
    let mut kept: Vec<(usize, Shape, ShapeSpectrum)> = Vec::new();
    for (i, (rec, s)) in records.iter().enumerate() {
        match solved.remove(s.path.as_str()) {
            Some(Ok((hash, m, sp))) if hash == rec.content_hash => kept.push((i, m, sp)),
            Some(Ok(_)) => skipped.push((
                rec.path.clone(),
                "the file changed while it was being evaluated".into(),
            )),
            Some(Err(e)) => skipped.push((rec.path.clone(), e)),
            None => skipped.push((rec.path.clone(), "not loaded".into())),
        }
    }
    drop(solved);

    // 3. The HKS baseline's times and vocabulary, from the same spectra.
    let t = Instant::now();
    let bands: Vec<(f64, f64)> = kept.iter().map(|(_, _, s)| band(s)).collect();
    let hks_lib = if opts.hks_times > 0 {
        let Some((lo, hi)) = band_union(&bands) else {
            return Err(EvalError::NotEnough("no shape has a finite τ band".into()));
        };
        let span = TauWindow {
            min: lo,
            max: hi,
            step: params.descriptor.sihks.window.step,
        };
        let hp = HksParams::log_spaced(&span, params.descriptor.sihks.alpha, opts.hks_times);
        let hd: Vec<Descriptors> = kept
            .par_iter()
            .map(|(_, _, s)| log_hks(hks(s, &hp)))
            .collect();
        let (samples, weights) = training_sample(
            &hd.iter().collect::<Vec<_>>(),
            params.sample_cap,
            params.seed,
        );
        let voc = Vocabulary::train(
            &samples,
            hp.times.len(),
            &weights,
            params.vocab_size,
            params.seed,
        )
        .map_err(|source| EvalError::Vocabulary {
            method: METHODS[1].into(),
            source,
        })?;
        Some((hp, voc))
    } else {
        None
    };
    let libs = Libraries {
        index,
        hks: hks_lib,
    };
    stage(
        &mut timings,
        "HKS baseline: times + vocabulary",
        t,
        kept.len(),
    );

    // 4. Collection bags: SI-HKS from the index (and recomputed from our spectra as a check
    //    that the two paths agree bit for bit), HKS from the same spectra.
    let t = Instant::now();
    let sums = Mutex::new(Sums::default());
    let coll_bags: Vec<Result<Bagged, String>> = kept
        .par_iter()
        .map(|(_, _, s)| libs.bag(s, &sums))
        .collect();
    let mut collection: Vec<Entry> = Vec::new();
    // Point clouds take part in protocol 1; variants (mesh transformations) are made from
    // meshes only.
    let mut coll_mesh: Vec<Option<TriMesh>> = Vec::new();
    let mut mismatched = 0usize;
    for ((i, m, _), b) in kept.into_iter().zip(coll_bags) {
        let (rec, shape) = &records[i];
        match b {
            Ok(mut b) => {
                if b.bags[0] != rec.bag || b.parts != rec.parts {
                    mismatched += 1;
                }
                b.bags[0] = rec.bag.clone();
                b.parts = rec.parts.clone();
                b.views = rec.views.clone();
                b.plane_views = rec.plane_views.clone();
                b.open_boundary = rec.open_boundary;
                b.fits_window = rec.fits_window;
                collection.push(Entry {
                    path: rec.path.clone(),
                    content_hash: rec.content_hash.clone(),
                    class: rec.class.clone(),
                    source: shapes
                        .iter()
                        .position(|x| x.path == shape.path)
                        .unwrap_or(i),
                    kind: None,
                    strength: None,
                    bagged: b,
                });
                coll_mesh.push(match m {
                    Shape::Mesh(m) => Some(m),
                    Shape::Cloud(_) => None,
                });
            }
            Err(e) => skipped.push((rec.path.clone(), e)),
        }
    }
    if mismatched > 0 {
        notes.push(format!(
            "{mismatched} collection shapes: the bag recomputed here differs from the index's (ingest and query paths disagree)"
        ));
    }
    stage(
        &mut timings,
        "descriptors + bags (collection)",
        t,
        collection.len(),
    );
    if collection.len() < 2 {
        return Err(EvalError::NotEnough(format!(
            "{} usable shapes of {}: need at least 2",
            collection.len(),
            shapes.len()
        )));
    }

    let mut classes: BTreeMap<String, usize> = BTreeMap::new();
    for e in &collection {
        *classes.entry(e.class.clone()).or_default() += 1;
    }
    let out_of_window = collection.iter().filter(|e| !e.bagged.fits_window).count();
    if out_of_window > 0 {
        notes.push(format!(
            "{out_of_window} collection shapes have a τ band too wide for the window, even rescaled (bags unreliable)"
        ));
    }

    let methods = libs.methods();
    let idf: Vec<Vec<f32>> = (0..methods)
        .map(|m| {
            if m == 0 && libs.index.idf.len() == params.vocab_size {
                libs.index.idf.clone()
            } else {
                distance::idf(
                    collection.iter().map(|e| e.bagged.bags[m].as_slice()),
                    params.vocab_size,
                )
            }
        })
        .collect();
    let mut protocols = Vec::new();

    // Protocol 1: leave-one-out.
    if opts.leave_one_out {
        let t = Instant::now();
        let queries: Vec<usize> = (0..collection.len()).collect();
        let p = rank_protocol(
            &collection,
            &collection,
            &queries,
            |q, j| q == j,
            &params,
            &idf,
            opts.top,
            &opts.expansion,
            methods,
        );
        protocols.push(ProtocolReport {
            id: "loo".into(),
            title: "Protocol 1: leave-one-out".into(),
            description: "Every collection shape queries the rest of the collection (itself excluded); K = class size − 1.".into(),
            database: collection.len(),
            methods: p,
        });
        stage(
            &mut timings,
            "rank + metrics (protocol 1)",
            t,
            collection.len(),
        );
    }

    // Protocol 2: variants.
    if let (Some(vm), false) = (variants, opts.kinds.is_empty()) {
        let all_kinds = vm.kinds();
        let kind_ids: Vec<usize> = opts
            .kinds
            .iter()
            .map(|k| all_kinds.iter().position(|x| x == k).expect("checked"))
            .collect();
        let mut jobs: Vec<(usize, usize, u8)> = Vec::new(); // (collection entry, kind id, strength)
        let mut per_class: BTreeMap<&str, usize> = BTreeMap::new();
        let sources: Vec<usize> = (0..collection.len())
            .filter(|&ci| {
                if coll_mesh[ci].is_none() {
                    return false;
                }
                let n = per_class.entry(collection[ci].class.as_str()).or_default();
                *n += 1;
                opts.variant_sources.is_none_or(|cap| *n <= cap)
            })
            .collect();
        for ci in sources {
            for &k in &kind_ids {
                for &s in &opts.strengths {
                    jobs.push((ci, k, s));
                }
            }
        }
        let t = Instant::now();
        let done = AtomicUsize::new(0);
        let failures = AtomicUsize::new(0);
        let fail_msgs = Mutex::new(Vec::<String>::new());
        let results: Vec<Option<Entry>> = jobs
            .par_iter()
            .map(|&(ci, k, s)| {
                let src = &collection[ci];
                let shape = &shapes[src.source];
                let kind = &all_kinds[k];
                let seed = crate::variants::variant_seed(opts.seed, &shape.path);
                let (mut generate, mut eig) = (0.0, 0.0);
                let make_variant = || -> Result<TriMesh, String> {
                    let source = coll_mesh[ci]
                        .as_ref()
                        .ok_or("a point cloud has no variants")?;
                    vm.make(source, shape, kind, s, seed).and_then(|m| {
                        heatseek_mesh::clean(m)
                            .map(|(m, _)| m)
                            .map_err(|e| e.to_string())
                    })
                };
                // Whether the variant is open (it then meets the collection's views):
                // cached too, so a cached rerun makes no variant.
                let t0 = Instant::now();
                let boundary =
                    cache.variant_boundary(&src.content_hash, kind, s, seed, make_variant);
                generate += t0.elapsed().as_secs_f64();
                let (open_boundary, mut made) = match boundary {
                    Ok((b, m)) => (b, m),
                    Err(_) => (0.0, None),
                };
                let make = || {
                    if let Some(m) = made.take() {
                        return Ok(m);
                    }
                    let t0 = Instant::now();
                    let m = make_variant()?;
                    generate += t0.elapsed().as_secs_f64();
                    Ok(m)
                };
                let describe = |m: &TriMesh, p: &heatseek_descriptor::SpectrumParams| {
                    let t1 = Instant::now();
                    let sp = spectrum(m, p).map_err(|e| e.to_string());
                    eig = t1.elapsed().as_secs_f64();
                    sp
                };
                let sp = cache.variant_spectrum(
                    &src.content_hash,
                    kind,
                    s,
                    seed,
                    &params.descriptor.spectrum,
                    make,
                    describe,
                );
                {
                    let mut g = sums.lock().expect("sums");
                    g.generate += generate;
                    g.spectrum += eig;
                }
                let out = sp.and_then(|(sp, _)| libs.bag(&sp, &sums)).map(|mut b| {
                    b.open_boundary = open_boundary;
                    b
                });
                tick(progress, "variants", &done, jobs.len());
                match out {
                    Ok(b) => Some(Entry {
                        path: format!("{}#{kind}-{s}", src.path),
                        content_hash: src.content_hash.clone(),
                        class: src.class.clone(),
                        source: src.source,
                        kind: Some(kind.clone()),
                        strength: Some(s),
                        bagged: b,
                    }),
                    Err(e) => {
                        failures.fetch_add(1, Ordering::Relaxed);
                        let mut g = fail_msgs.lock().expect("msgs");
                        if g.len() < 20 {
                            g.push(format!("{} {kind} {s}: {e}", src.path));
                        }
                        None
                    }
                }
            })
            .collect();
        let variants_made: Vec<Entry> = results.into_iter().flatten().collect();
        stage(
            &mut timings,
            "variants: generate + eigenpairs + bags (wall)",
            t,
            jobs.len(),
        );
        let nfail = failures.load(Ordering::Relaxed);
        if nfail > 0 {
            notes.push(format!(
                "{nfail} of {} variants could not be made or described; first: {}",
                jobs.len(),
                fail_msgs.into_inner().expect("msgs").join("; ")
            ));
        }
        let oow = variants_made
            .iter()
            .filter(|e| !e.bagged.fits_window)
            .count();
        if oow > 0 {
            notes.push(format!(
                "{oow} of {} variants have a τ band too wide for the index window, even rescaled (their SI-HKS bags are unreliable; the query path would warn)",
                variants_made.len()
            ));
        }

        let t = Instant::now();
        let n_coll = collection.len();
        let mut db: Vec<Entry> = collection;
        db.extend(variants_made);
        let queries: Vec<usize> = (n_coll..db.len()).collect();
        let p = rank_protocol(
            &db,
            &db,
            &queries,
            |q, j| q == j || (db[q].source == db[j].source && db[q].kind == db[j].kind),
            &params,
            &idf,
            opts.top,
            &opts.expansion,
            methods,
        );
        protocols.push(ProtocolReport {
            id: "variants".into(),
            title: "Protocol 2: variants".into(),
            description: format!(
                "Queries: {} transformed by each kind ({}) at strengths {:?}. Database: the collection plus all variants, excluding for each query the shapes with its own source and kind; K = same-class shapes left.",
                match opts.variant_sources {
                    Some(n) => format!("the first {n} shapes of each class"),
                    None => "every collection shape".to_string(),
                },
                opts.kinds.join(", "),
                opts.strengths
            ),
            database: db.len(),
            methods: p,
        });
        stage(
            &mut timings,
            "rank + metrics (protocol 2)",
            t,
            queries.len(),
        );
    }

    let g = sums.into_inner().expect("sums");
    timings.push(StageTime {
        stage: "  of which: variant generation (thread-s)".into(),
        seconds: g.generate,
        items: 0,
    });
    timings.push(StageTime {
        stage: "  of which: variant eigenpairs (thread-s)".into(),
        seconds: g.spectrum,
        items: 0,
    });
    timings.push(StageTime {
        stage: "  of which: SI-HKS + HKS descriptors, all meshes (thread-s)".into(),
        seconds: g.descriptors,
        items: 0,
    });
    timings.push(StageTime {
        stage: "  of which: bags, all meshes (thread-s)".into(),
        seconds: g.bags,
        items: 0,
    });
    timings.push(StageTime {
        stage: "total (wall)".into(),
        seconds: run_start.elapsed().as_secs_f64(),
        items: 0,
    });

    let settings = serde_json::json!({
        "index": params,
        "hks_times": libs.hks.as_ref().map(|(p, _)| p.times.clone()),
        "hks_transform": "ln h per coordinate",
        "expansion": opts.expansion,
        "kinds": opts.kinds,
        "strengths": opts.strengths,
        "variant_sources_per_class": opts.variant_sources,
        "seed": opts.seed,
        "jobs": rayon::current_num_threads(),
        "vocabulary_trained_on": "the collection (protocol 2 adds variants to that index, as `heatseek add` would)",
    });
    Ok(Report {
        command: opts.command.clone(),
        collection: opts.collection.clone(),
        classes,
        skipped,
        settings,
        protocols,
        timings,
        notes,
    })
}

/// Ranks every query against the database for every method and computes its metrics.
/// `excluded(q, j)`: whether database entry j is hidden from query q. SI-HKS (method 0)
/// is ranked with the index's shape distance (part matching as the index says, as the
/// searcher does); the HKS baseline with the plain whole-bag distance.
#[allow(clippy::too_many_arguments)]
fn rank_protocol<'a>(
    queries_from: &'a [Entry],
    db: &'a [Entry],
    queries: &[usize],
    excluded: impl Fn(usize, usize) -> bool + Sync,
    params: &IndexParams,
    idf: &[Vec<f32>],
    top: usize,
    expansion: &Expansion,
    methods: usize,
) -> Vec<MethodResult> {
    // As the searcher sizes it for a library of these classes.
    let expansion = &expansion.for_classes(median_class_size(db.iter().map(|e| e.class.as_str())));
    (0..methods)
        .map(|m| {
            let records: Vec<QueryRecord> = queries
                .par_iter()
                .map(|&q| {
                    let qe = &queries_from[q];
                    let cand: Vec<usize> = (0..db.len()).filter(|&j| !excluded(q, j)).collect();
                    // Method m's bags of an entry: SI-HKS with its parts and local bags,
                    // the HKS baseline's whole bag only.
                    let bags = |b: &'a Bagged| ShapeBags {
                        bag: &b.bags[m],
                        parts: if m == 0 { &b.parts } else { &[] },
                        local: b.local.as_ref().filter(|_| m == 0),
                        views: if m == 0 { &b.views } else { &[] },
                        plane_views: if m == 0 { &b.plane_views } else { &[] },
                        open: m == 0 && heatseek_index::is_open(b.open_boundary),
                    };
                    let between = |a: &'a Bagged, b: &'a Bagged| {
                        shape_distance(
                            params.distance,
                            m == 0 && params.part_matching,
                            bags(a),
                            bags(b),
                            &idf[m],
                        )
                    };
                    let mut dist: Vec<f32> = cand
                        .iter()
                        .map(|&j| between(&qe.bagged, &db[j].bagged))
                        .collect();
                    let mut order = rank_by_distance(&dist);
                    if m == 0 && !expansion.is_off() {
                        // The whole list re-ranked, as the searcher does for k = all.
                        let mut ranked: Vec<(usize, f32)> =
                            order.iter().map(|&o| (o, dist[o])).collect();
                        expand(&mut ranked, expansion, |r, l| {
                            between(&db[cand[r]].bagged, &db[cand[l]].bagged)
                        });
                        order = ranked.iter().map(|x| x.0).collect();
                        for &(o, score) in &ranked {
                            dist[o] = score;
                        }
                    }
                    let ranked: Vec<bool> = order
                        .iter()
                        .map(|&o| db[cand[o]].class == qe.class)
                        .collect();
                    let relevant = cand.iter().filter(|&&j| db[j].class == qe.class).count();
                    QueryRecord {
                        path: qe.path.clone(),
                        class: qe.class.clone(),
                        kind: qe.kind.clone(),
                        strength: qe.strength.map(u32::from),
                        metrics: query_metrics(&ranked, relevant).ok(),
                        top: order
                            .iter()
                            .take(top)
                            .map(|&o| {
                                let e = &db[cand[o]];
                                (e.path.clone(), e.class.clone(), dist[o])
                            })
                            .collect(),
                    }
                })
                .collect();
            MethodResult::from_queries(METHODS[m], records)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use heatseek_mesh::io::{write, Format};
    use heatseek_mesh::subdivide::icosphere;

    /// An ellipsoid with semi-axes `axes`, bumped a little per `seed` (a "pose").
    fn ellipsoid(axes: [f64; 3], seed: u64) -> TriMesh {
        let mut m = icosphere(3);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let phase: f64 = rand::Rng::random_range(&mut rng, 0.0..std::f64::consts::TAU);
        for p in &mut m.positions {
            let bump = 1.0 + 0.03 * (3.0 * p[0] + phase).sin();
            for i in 0..3 {
                p[i] *= axes[i] * bump;
            }
        }
        m
    }

    /// Two classes (round, long) × 4 poses, written as OBJ under class folders.
    fn collection(dir: &Path) -> Vec<LabelledShape> {
        for (class, axes) in [("round", [1.0, 1.0, 0.9]), ("long", [3.0, 0.6, 0.5])] {
            std::fs::create_dir_all(dir.join(class)).unwrap();
            for i in 0..4 {
                let m = ellipsoid(axes, i);
                write(
                    &dir.join(class).join(format!("{class}-{i}.obj")),
                    &m,
                    Format::Obj,
                )
                .unwrap();
            }
        }
        scan_collection(dir).unwrap()
    }

    /// Scale by 4^(strength-1)... a kind HKS cannot survive and SI-HKS must.
    struct Scale;
    impl VariantMaker for Scale {
        fn kinds(&self) -> Vec<String> {
            vec!["scale".into(), "broken".into()]
        }
        fn make(
            &self,
            mesh: &TriMesh,
            _source: &LabelledShape,
            kind: &str,
            strength: u8,
            _seed: u64,
        ) -> Result<TriMesh, String> {
            if kind == "broken" {
                return Err("does not apply".into());
            }
            let f = 4f64.powi(strength as i32 - 1) * 0.5;
            let mut m = mesh.clone();
            for p in &mut m.positions {
                for x in p.iter_mut() {
                    *x *= f;
                }
            }
            Ok(m)
        }
    }

    #[test]
    fn scans_classes_from_folders_and_names() {
        let dir = tempfile::tempdir().unwrap();
        let shapes = collection(dir.path());
        assert_eq!(shapes.len(), 8);
        assert_eq!(shapes[0].path, "long/long-0.obj");
        assert_eq!(shapes[0].class, "long");
        assert_eq!(class_from_stem(Path::new("horse-03.obj")), "horse");
        assert_eq!(
            class_from_stem(Path::new("ball_on_stand_2.off")),
            "ball_on_stand"
        );
        assert_eq!(class_from_stem(Path::new("17.obj")), "17");
    }

    #[test]
    fn both_protocols_on_two_classes() {
        let dir = tempfile::tempdir().unwrap();
        let shapes = collection(dir.path());
        let mut opts = EvalOptions {
            kinds: vec!["scale".into(), "broken".into()],
            strengths: vec![1, 3],
            jobs: 2,
            ..Default::default()
        };
        opts.params.vocab_size = 8;
        opts.params.descriptor.spectrum.k = 30;
        let r = run(&shapes, None, &opts, Some(&Scale), None).unwrap();
        assert_eq!(r.protocols.len(), 2);
        assert_eq!(r.classes["round"], 4);

        let loo = &r.protocols[0];
        assert_eq!(loo.database, 8);
        let si = &loo.methods[0];
        assert_eq!(si.method, "SI-HKS");
        assert_eq!(si.queries.len(), 8);
        // Every query has K = 3 and sees the 7 others.
        for q in &si.queries {
            let m = q.metrics.as_ref().unwrap();
            assert_eq!((m.relevant, m.retrieved), (3, 7));
            assert!(
                !q.top.iter().any(|t| t.0 == q.path),
                "query in its own list"
            );
        }
        // Round and long are easy to tell apart.
        assert!(si.overall.as_ref().unwrap().map > 0.9, "{:?}", si.overall);

        let var = &loo.methods.len();
        assert_eq!(*var, 2);
        let p2 = &r.protocols[1];
        // 8 originals + 8 × 2 strengths of "scale"; "broken" makes nothing.
        assert_eq!(p2.database, 8 + 16);
        assert!(r
            .notes
            .iter()
            .any(|n| n.contains("16 of 32 variants could not")));
        let si2 = &p2.methods[0];
        let hk2 = &p2.methods[1];
        assert_eq!(si2.queries.len(), 16);
        // A query sees everything except its own source's scale variants (2, itself included):
        // 24 - 2 = 22; relevant: 4 originals + 3 other sources × 2 = 10... minus none = 3*2+4.
        for q in &si2.queries {
            let m = q.metrics.as_ref().unwrap();
            assert_eq!((m.retrieved, m.relevant), (22, 10));
            assert_eq!(q.kind.as_deref(), Some("scale"));
        }
        assert_eq!(si2.per_kind_strength["scale"].len(), 2);
        let (s_si, s_hk) = (
            si2.per_kind_strength["scale"][&3].map,
            hk2.per_kind_strength["scale"][&3].map,
        );
        // Scaled 8x: SI-HKS still separates the classes; HKS does not.
        assert!(s_si > 0.9, "SI-HKS mAP at 8x: {s_si}");
        assert!(s_si > s_hk + 0.1, "SI-HKS {s_si} vs HKS {s_hk}");
        assert!(r
            .timings
            .iter()
            .any(|t| t.stage == "index the collection (ingest)"));
        // The bags recomputed from our spectra equal ingest's, bit for bit.
        assert!(
            !r.notes.iter().any(|n| n.contains("differs from the index")),
            "{:?}",
            r.notes
        );
    }

    #[test]
    fn refuses_unknown_kinds_and_tiny_collections() {
        let dir = tempfile::tempdir().unwrap();
        let shapes = collection(dir.path());
        let opts = EvalOptions {
            kinds: vec!["nope".into()],
            ..Default::default()
        };
        assert!(matches!(
            run(&shapes, None, &opts, Some(&Scale), None),
            Err(EvalError::Options(_))
        ));
        let opts = EvalOptions::default();
        assert!(matches!(
            run(&shapes[..1], None, &opts, None, None),
            Err(EvalError::NotEnough(_))
        ));
    }

    #[test]
    fn training_sample_caps_and_weighs_shapes_equally() {
        let d = |n: usize, area: f64| Descriptors {
            dim: 1,
            values: (0..n).map(|i| i as f32).collect(),
            vertex_area: vec![area; n],
            component: vec![0; n],
            valid: vec![true; n],
        };
        let (a, b) = (d(100, 1.0), d(300, 5.0));
        let (v, w) = training_sample(&[&a, &b], 1000, 1);
        assert_eq!(v.len(), 400);
        let wa: f64 = w[..100].iter().sum();
        let wb: f64 = w[100..].iter().sum();
        assert!((wa - 1.0).abs() < 1e-9 && (wb - 1.0).abs() < 1e-9);
        let (v, w) = training_sample(&[&a, &b], 40, 1);
        assert_eq!(v.len(), 10 + 30);
        let wb: f64 = w[10..].iter().sum();
        assert!((wb - 1.0).abs() < 1e-9);
    }
}
