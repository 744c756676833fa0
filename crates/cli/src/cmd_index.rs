//! `heatseek index|add|remove|info`: build and maintain a library file. Thin: the work is
//! in heatseek-ingest (pipeline) and heatseek-index (file format).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use heatseek_descriptor::TauWindow;
use heatseek_index::lock::{LibraryWriter, LockError, Wait};
use heatseek_index::{Distance, Index, IndexParams, INDEX_FORMAT};
use heatseek_ingest::{
    add_files, default_cache_dir, file_entries, ingest_dir, remove_paths, IngestError,
    IngestOptions, IngestSummary,
};

/// Exit status when `--strict` is given and something was skipped (the index is written).
const EXIT_STRICT: u8 = 2;

/// Arguments of `heatseek index`.
#[derive(clap::Args)]
#[command(after_help = "\
Scans DIR recursively for .obj .off .ply .stl files (sorted by path). Each shape's class
is its parent folder relative to DIR (or --labels FILE.csv with lines `path,class`).
Meshes are processed in parallel; a broken mesh (unreadable, invalid, eigensolver failure)
is reported with its reason and skipped.

The SI-HKS τ window is chosen once for the library from the shapes' areas (Weyl's law),
with margin for queries scaled 0.01x..100x, and stored in the index; --tau fixes it.
A shape (or a later query) whose band does not fit is described as if scaled by the power
of two that centres its band in the window, so any scale works; only a band wider than the
window is named as unreliable.
Descriptors are cached (--cache, default LIBRARY.cache beside the output) by file content
and parameters, so re-indexing after adding files only computes the new ones.

The same files and parameters give a byte-identical index for any --jobs.

One writer at a time: index, add and remove take a lock (OUTPUT.lock beside the library)
for their whole run; a second writer says who holds it and waits, or with --no-wait exits
with status 1. Readers (query, info) never wait.

Exit status: 0 when something was indexed; 1 when nothing was (or on an error);
2 with --strict when any file was skipped (the index is still written).

Cluster (timely dataflow; --cluster HOSTFILE --process I [--workers W]): run the same
command once per process, each with its own --process. HOSTFILE lists every process's
host:port, one a line, in process order (# comments allowed). Every process must see DIR
and the cache at the same paths (a shared filesystem) and get the same flags; process 0
takes the lock and writes OUTPUT, which is byte-identical to the single-machine index. A
process that dies ends the run on every process with an error; nothing is written. In a
cluster, --jobs is the threads of each worker (default 1). A process from which nothing
arrives for --stall-timeout seconds (default 60; live ones send a heartbeat every second)
is lost as well, e.g. a stopped or hung one whose sockets stay open.

Examples:
  heatseek index ../shared/data/poses -o poses.hsx
  heatseek index scans/ -o scans.hsx --labels labels.csv --jobs 2 --json
  heatseek index /shared/scans -o /shared/scans.hsx --cluster hosts.txt --process 0 --workers 2")]
pub struct IndexArgs {
    /// Folder of meshes (.obj/.off/.ply/.stl, recursively, sorted; hidden files and folders
    /// skipped; symlinked folders are not followed, symlinked files are; each file once).
    #[arg(value_name = "DIR")]
    pub dir: PathBuf,
    /// Output index file.
    #[arg(short, long, value_name = "FILE")]
    pub output: PathBuf,
    /// CSV of `path,class` (paths relative to DIR) overriding folder labels.
    #[arg(long, value_name = "FILE.csv")]
    pub labels: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(short, long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Descriptor cache folder (default: OUTPUT.cache beside the index).
    #[arg(long, value_name = "DIR")]
    pub cache: Option<PathBuf>,
    /// Do not use a descriptor cache (descriptors stay in memory).
    #[arg(long, conflicts_with = "cache")]
    pub no_cache: bool,
    /// Fixed τ window MIN:MAX[:STEP] (τ = log2 t) instead of the chosen one.
    #[arg(long, value_name = "MIN:MAX[:STEP]", allow_hyphen_values = true, value_parser = parse_tau)]
    pub tau: Option<TauWindow>,
    /// SI-HKS in absolute time (the paper's), with a τ window chosen for queries scaled
    /// 0.01×..100× and a power-of-two rescale beyond, instead of time in units of each
    /// part's area (the default: no window to outgrow at any scale).
    #[arg(long)]
    pub absolute_time: bool,
    /// Vocabulary size V (words).
    #[arg(long, value_name = "V")]
    pub vocab: Option<usize>,
    /// Eigenpairs per component K.
    #[arg(long, value_name = "K")]
    pub k: Option<usize>,
    /// Laplacian: cotan (default) or robust (Sharp & Crane 2020: tufted cover and
    /// intrinsic Delaunay; for non-manifold meshes, soups and slivers). Stored in the
    /// index, so queries use the same.
    #[arg(long, value_enum)]
    pub laplacian: Option<crate::cmd_spectrum::Lap>,
    /// Implicit fairing before the eigensolve of a mesh that looks noisy (it bends both
    /// ways about equally): one backward-Euler step of mean-curvature flow of length F ×
    /// each part's area (default 1e-4; 0: off). Removes vertex noise and spikes; clean
    /// meshes are described as given (docs/passes.md, seventh pass). Stored in the index, so
    /// queries use the same.
    #[arg(long, value_name = "F", value_parser = crate::cmd_spectrum::parse_fairing)]
    pub fairing: Option<f64>,
    /// Fair every mesh, not only those that look noisy (costs clean shapes of similar
    /// classes: docs/passes.md, sixth pass).
    #[arg(long)]
    pub fair_every_mesh: bool,
    /// SI-HKS frequency bins kept (descriptor dimension).
    #[arg(long, value_name = "B")]
    pub bins: Option<usize>,
    /// Seed of the vocabulary sample and k-means++.
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// Descriptors sampled (area-weighted) to train the vocabulary.
    #[arg(long, value_name = "N")]
    pub sample_cap: Option<usize>,
    /// Default distance stored in the index: hellinger (the default), l1, l2 or tfidf.
    #[arg(long, value_name = "D", value_parser = parse_distance)]
    pub distance: Option<Distance>,
    /// Partial views per library shape (default 4; 0: none): each shape is also described
    /// with 40% of its area cut away around each of N well-spread points, so a query with
    /// a region missing (a scan of one side) finds it. Each view is one more eigensolve at
    /// ingest; queries cost the same.
    #[arg(long, value_name = "N")]
    pub views: Option<u32>,
    /// Share of the area each plane view cuts away (default 0.3; 0: no plane views): for
    /// each of the views' points the shape is also described without the side beyond a
    /// plane facing that point, as a scan of one side or a saw cuts it. Only open one-part
    /// queries meet plane views. Each is one more eigensolve at ingest.
    #[arg(long, value_name = "F")]
    pub plane_views: Option<f64>,
    /// No progress bar.
    #[arg(short, long)]
    pub quiet: bool,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Exit with status 2 when any file was skipped.
    #[arg(long)]
    pub strict: bool,
    /// If another writer holds the library's lock, exit at once instead of waiting.
    #[arg(long)]
    pub no_wait: bool,
    #[command(flatten)]
    pub cluster: ClusterFlags,
}

/// The cluster flags of `heatseek index` and `heatseek add`.
#[derive(clap::Args)]
pub struct ClusterFlags {
    /// Run as one process of a cluster: the host file (host:port per line, process order).
    #[arg(long, value_name = "HOSTFILE", requires = "process")]
    pub cluster: Option<PathBuf>,
    /// This process's index in the host file (process 0 writes the library).
    #[arg(long, value_name = "I", requires = "cluster")]
    pub process: Option<usize>,
    /// timely workers in this process (the same on every process).
    #[arg(long, value_name = "W", requires = "cluster", default_value_t = 1)]
    pub workers: usize,
    /// Seconds for every process of the cluster to connect.
    #[arg(long, value_name = "SECS", requires = "cluster", default_value_t = 60)]
    pub connect_timeout: u64,
    /// Seconds without a byte from another process (every live one sends a heartbeat
    /// each second) after which it counts as lost and the run ends (at least 2).
    #[arg(long, value_name = "SECS", requires = "cluster",
          default_value_t = heatseek_cluster::DEFAULT_STALL.as_secs())]
    pub stall_timeout: u64,
}

impl ClusterFlags {
    /// This process's place in the cluster; `None` without `--cluster`.
    fn cluster(
        &self,
        jobs: Option<usize>,
        report: bool,
    ) -> anyhow::Result<Option<heatseek_cluster::Cluster>> {
        let Some(hostfile) = &self.cluster else {
            return Ok(None);
        };
        let hosts = heatseek_cluster::read_hostfile(hostfile)?;
        let process = self
            .process
            .ok_or_else(|| anyhow::anyhow!("--cluster needs --process I"))?;
        Ok(Some(heatseek_cluster::Cluster {
            hosts,
            process,
            workers: self.workers,
            threads_per_worker: jobs.unwrap_or(1).max(1),
            connect_timeout: std::time::Duration::from_secs(self.connect_timeout),
            stall_timeout: std::time::Duration::from_secs(self.stall_timeout),
            report,
        }))
    }
}

/// Arguments of `heatseek add`.
#[derive(clap::Args)]
#[command(after_help = "\
Adds mesh files to an existing library with its vocabulary and τ window unchanged. A file
whose relative path is already indexed replaces it. The relative path is taken against
--root (default: the path as given) and the class is --class, or the parent folder of
the relative path.

Waits while another writer (index, add, remove) holds the library's lock, or with
--no-wait exits with status 1 naming the holder.

Exit status: 0 when something was added; 1 when nothing was (or on an error); 2 with
--strict when any file was skipped.

Cluster (--cluster HOSTFILE --process I [--workers W]): as for `heatseek index`: run the
same command once per process; every process must see the files, the library and the
cache at the same paths. Process 0 takes the lock, sends the library's words and window to
the others and writes LIBRARY, byte-identical to a single-machine `heatseek add`. In a
cluster, --jobs is the threads of each worker (default 1).

Examples:
  heatseek add poses.hsx --root ../shared/data/poses ../shared/data/poses/cat/cat-01.obj
  heatseek add scans.hsx --class chair new/chair-17.ply
  heatseek add /shared/scans.hsx --root /shared/new /shared/new/*.ply --cluster hosts.txt --process 0")]
pub struct AddArgs {
    /// The library file.
    #[arg(value_name = "LIBRARY")]
    pub library: PathBuf,
    /// Mesh files to add.
    #[arg(required = true, value_name = "FILE")]
    pub files: Vec<PathBuf>,
    /// Collection root the stored relative paths are taken against.
    #[arg(long, value_name = "DIR")]
    pub root: Option<PathBuf>,
    /// Class label for all added files.
    #[arg(long, value_name = "LABEL")]
    pub class: Option<String>,
    /// Worker threads (default: all cores).
    #[arg(short, long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Descriptor cache folder (default: LIBRARY.cache beside the index).
    #[arg(long, value_name = "DIR")]
    pub cache: Option<PathBuf>,
    /// No progress bar.
    #[arg(short, long)]
    pub quiet: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
    /// Exit with status 2 when any file was skipped.
    #[arg(long)]
    pub strict: bool,
    /// If another writer holds the library's lock, exit at once instead of waiting.
    #[arg(long)]
    pub no_wait: bool,
    #[command(flatten)]
    pub cluster: ClusterFlags,
}

/// Arguments of `heatseek remove`.
#[derive(clap::Args)]
#[command(after_help = "\
Removes shapes (and skipped-file entries) by their stored relative path, as `heatseek info`
lists them. The vocabulary and the other shapes' bags are unchanged.

Waits while another writer holds the library's lock (--no-wait: exit with status 1).

Exit status: 1 when a path matched nothing (the others are still removed).")]
pub struct RemoveArgs {
    /// The library file.
    #[arg(value_name = "LIBRARY")]
    pub library: PathBuf,
    /// Relative paths to remove.
    #[arg(required = true, value_name = "PATH")]
    pub paths: Vec<String>,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
    /// If another writer holds the library's lock, exit at once instead of waiting.
    #[arg(long)]
    pub no_wait: bool,
}

/// Arguments of `heatseek info`.
#[derive(clap::Args)]
#[command(
    after_help = "Prints the parameters, counts per class, shapes outside the τ window \
and skipped files of a library. --shapes also lists every shape."
)]
pub struct InfoArgs {
    /// The library file.
    #[arg(value_name = "LIBRARY")]
    pub library: PathBuf,
    /// Also list every shape (id, class, vertices, path).
    #[arg(long)]
    pub shapes: bool,
    /// Print as JSON.
    #[arg(long)]
    pub json: bool,
}

fn parse_tau(s: &str) -> Result<TauWindow, String> {
    let parts: Vec<&str> = s.split([':', ',']).collect();
    let num = |x: &str| {
        x.trim()
            .parse::<f64>()
            .map_err(|_| format!("{x:?} is not a number"))
    };
    let (min, max, step) = match parts.as_slice() {
        [a, b] => (num(a)?, num(b)?, TauWindow::default().step),
        [a, b, c] => (num(a)?, num(b)?, num(c)?),
        _ => return Err("expected MIN:MAX or MIN:MAX:STEP".into()),
    };
    let w = TauWindow { min, max, step };
    if !(min.is_finite() && max.is_finite() && max > min && step > 0.0) || w.len() < 8 {
        return Err(format!(
            "window {min}..{max} step {step} is empty or too short (need MIN < MAX, STEP > 0, at least 8 samples)"
        ));
    }
    Ok(w)
}

fn parse_distance(s: &str) -> Result<Distance, String> {
    Distance::parse(s).ok_or_else(|| format!("unknown distance {s:?} (hellinger, l1, l2, tfidf)"))
}

fn default_cache(index: &Path) -> PathBuf {
    default_cache_dir(index)
}

/// How a writer meets a held lock: print who holds it once and wait, or fail at once.
fn wait(no_wait: bool) -> Wait<'static> {
    if no_wait {
        Wait::Fail
    } else {
        Wait::printing()
    }
}

/// A lock error for the user: with --no-wait, say that is why it did not wait.
fn lock_error(e: LockError) -> anyhow::Error {
    match e {
        LockError::Held { .. } => anyhow::anyhow!("{e}; not waiting (--no-wait)"),
        e => e.into(),
    }
}

fn jobs(j: Option<usize>) -> usize {
    j.unwrap_or(0)
}

fn window_text(w: &TauWindow) -> String {
    format!("{}..{} step {} ({} samples)", w.min, w.max, w.step, w.len())
}

fn print_summary(
    out: &mut impl Write,
    s: &IngestSummary,
    index: &Index,
    path: &Path,
) -> std::io::Result<()> {
    writeln!(
        out,
        "indexed {} shape(s) this run; library {} now holds {} shape(s) in {} class(es)",
        s.indexed,
        path.display(),
        index.shapes.len(),
        index.class_counts().len()
    )?;
    if let Some(w) = &s.window {
        writeln!(out, "τ window: {} [{}]", window_text(w), s.window_source)?;
    }
    if let Some((lo, hi)) = s.weyl_error {
        writeln!(
            out,
            "Weyl band estimate vs measured: lower edge within {lo:.2}, upper edge {} by up to {:.2} (τ)",
            if hi > 0.0 { "under" } else { "over" },
            hi.abs()
        )?;
    }
    writeln!(
        out,
        "descriptors: {} computed, {} from cache; {} vertices; {:.1} s",
        s.computed, s.cache_hits, s.vertices, s.timings.total_s
    )?;
    if let Some((it, conv, sigma)) = s.vocabulary {
        writeln!(
            out,
            "vocabulary: {} words from {} samples, {} Lloyd iteration(s){}, σ = {sigma:.4}",
            index.vocabulary.len(),
            s.sample_size,
            it,
            if conv { "" } else { " (cap reached)" }
        )?;
    }
    for (p, n) in &s.notes {
        writeln!(out, "note: {p}: {n}")?;
    }
    if !s.rescaled.is_empty() {
        writeln!(
            out,
            "note: {} shape(s) did not fit the τ window as given and were described rescaled by a power of two:",
            s.rescaled.len()
        )?;
        for (p, k) in &s.rescaled {
            writeln!(
                out,
                "  {p} (×{}, ≈ {})",
                heatseek_descriptor::pow2_superscript(*k),
                heatseek_descriptor::readable_factor(2f64.powi(*k))
            )?;
        }
    }
    if !s.out_of_window.is_empty() {
        writeln!(
            out,
            "warning: {} shape(s) have a τ band outside the window over the promised scale range:",
            s.out_of_window.len()
        )?;
        for o in &s.out_of_window {
            writeln!(
                out,
                "  {} (band {:.1}..{:.1}, room {:.1} below, {:.1} above)",
                o.path, o.band.0, o.band.1, o.room.0, o.room.1
            )?;
        }
    }
    for u in &s.unmatched_labels {
        writeln!(out, "warning: label for {u} matched no file")?;
    }
    if !s.skipped.is_empty() {
        writeln!(out, "skipped {} file(s):", s.skipped.len())?;
        for k in &s.skipped {
            writeln!(out, "  {}: {}", k.path, k.reason)?;
        }
    }
    Ok(())
}

fn summary_json(s: &IngestSummary, index: &Index, path: &Path) -> serde_json::Value {
    serde_json::json!({
        "library": path.display().to_string(),
        "shapes": index.shapes.len(),
        "classes": index.class_counts().into_iter().collect::<std::collections::BTreeMap<_, _>>(),
        "summary": s,
    })
}

fn exit(strict: bool, s: &IngestSummary) -> ExitCode {
    if strict && !s.skipped.is_empty() {
        ExitCode::from(EXIT_STRICT)
    } else {
        ExitCode::SUCCESS
    }
}

/// Runs `heatseek index`.
pub fn run_index(a: IndexArgs) -> anyhow::Result<ExitCode> {
    let mut params = if a.absolute_time {
        IndexParams::absolute_time()
    } else {
        IndexParams::default()
    };
    if let Some(v) = a.vocab {
        anyhow::ensure!(v >= 1, "--vocab must be at least 1");
        params.vocab_size = v;
    }
    if let Some(k) = a.k {
        anyhow::ensure!(k >= 2, "--k must be at least 2");
        params.descriptor.spectrum.k = k;
    }
    if let Some(l) = a.laplacian {
        params.descriptor.spectrum.laplacian = l.into();
    }
    if let Some(f) = a.fairing {
        params.descriptor.spectrum.fairing = f;
    }
    if a.fair_every_mesh {
        params.descriptor.spectrum.fairing_only_noisy = false;
    }
    if let Some(b) = a.bins {
        anyhow::ensure!(b >= 1, "--bins must be at least 1");
        params.descriptor.sihks.bins = b;
    }
    if let Some(s) = a.seed {
        params.seed = s;
    }
    if let Some(c) = a.sample_cap {
        params.sample_cap = c;
    }
    if let Some(d) = a.distance {
        params.distance = d;
    }
    if let Some(n) = a.views {
        anyhow::ensure!(
            n as usize <= heatseek_index::views::MAX_VIEWS,
            "--views must be at most {}",
            heatseek_index::views::MAX_VIEWS
        );
        params.views.count = n;
    }
    if let Some(f) = a.plane_views {
        anyhow::ensure!(
            (0.0..1.0).contains(&f),
            "--plane-views must be a share of the area in [0, 1) (0: none), not {f}"
        );
        params.views.plane_fraction = f;
    }
    anyhow::ensure!(a.dir.is_dir(), "{}: not a folder", a.dir.display());
    let cache = if a.no_cache {
        None
    } else {
        Some(a.cache.clone().unwrap_or_else(|| default_cache(&a.output)))
    };
    let opts = IngestOptions {
        params,
        tau: a.tau,
        jobs: jobs(a.jobs),
        cache_dir: cache,
        labels: a.labels.clone(),
        quiet: a.quiet,
        progress: !a.quiet && !a.json,
        cancel: None,
    };
    if let Some(cluster) = a.cluster.cluster(a.jobs, !a.quiet && !a.json)? {
        return run_index_cluster(a, opts, cluster);
    }
    // Locked before the work: a concurrent add/remove/index waits for this one to finish.
    let writer = LibraryWriter::create(&a.output, wait(a.no_wait)).map_err(lock_error)?;
    let (index, summary) = match ingest_dir(&a.dir, &opts) {
        Ok(x) => x,
        Err(IngestError::NothingIndexed { skipped }) => {
            return Err(nothing_indexed(&a, &skipped));
        }
        Err(e) => return Err(e).context(format!("indexing {}", a.dir.display())),
    };
    writer.commit(&index)?;
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    if a.json {
        writeln!(out, "{}", summary_json(&summary, &index, &a.output))?;
    } else {
        print_summary(&mut out, &summary, &index, &a.output)?;
    }
    Ok(exit(a.strict, &summary))
}

/// The error (and with --json the line on stdout) when every file was skipped.
fn nothing_indexed(a: &IndexArgs, skipped: &[heatseek_index::Skipped]) -> anyhow::Error {
    if a.json {
        println!(
            "{}",
            serde_json::json!({"library": null, "shapes": 0, "skipped": skipped})
        );
    }
    anyhow::anyhow!(
        "nothing indexed in {}: {} file(s) found, all skipped{}",
        a.dir.display(),
        skipped.len(),
        skipped
            .iter()
            .map(|k| format!("\n  {}: {}", k.path, k.reason))
            .collect::<String>()
    )
}

/// `heatseek index --cluster`: this process's part of the run (heatseek-cluster); process
/// 0 holds the lock and writes the index.
fn run_index_cluster(
    a: IndexArgs,
    opts: IngestOptions,
    cluster: heatseek_cluster::Cluster,
) -> anyhow::Result<ExitCode> {
    let process = cluster.process;
    let mut writer = if process == 0 {
        Some(LibraryWriter::create(&a.output, wait(a.no_wait)).map_err(lock_error)?)
    } else {
        None
    };
    // Rendered when the index is written (the index itself is not kept twice).
    let mut text = Vec::new();
    let mut status = ExitCode::SUCCESS;
    let mut commit = |index: &Index, summary: &IngestSummary| -> Result<(), String> {
        let w = writer
            .take()
            .ok_or_else(|| "no lock on the library".to_string())?;
        w.commit(index).map_err(|e| e.to_string())?;
        status = exit(a.strict, summary);
        render(&mut text, a.json, summary, index, &a.output);
        Ok(())
    };
    let report = match heatseek_cluster::index_dir(&a.dir, &opts, &cluster, &mut commit) {
        Ok(r) => r,
        Err(heatseek_cluster::ClusterError::Ingest(IngestError::NothingIndexed { skipped })) => {
            return Err(nothing_indexed(&a, &skipped));
        }
        Err(e) => {
            return Err(e).context(format!(
                "indexing {} (cluster process {process})",
                a.dir.display()
            ))
        }
    };
    cluster_done(&report, &text, a.json, &a.output, status)
}

/// The summary as `heatseek index` / `add` print it (text or one JSON line).
fn render(out: &mut Vec<u8>, json: bool, summary: &IngestSummary, index: &Index, path: &Path) {
    if json {
        let _ = writeln!(out, "{}", summary_json(summary, index, path));
    } else {
        let _ = print_summary(out, summary, index, path);
    }
}

/// The end of a cluster run on this process: process 0 prints the summary rendered when
/// it wrote `library` and the traffic, and exits with `status`; the others say what they
/// did.
fn cluster_done(
    report: &heatseek_cluster::ClusterReport,
    text: &[u8],
    json: bool,
    library: &Path,
    status: ExitCode,
) -> anyhow::Result<ExitCode> {
    let process = report.process;
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let traffic = format!(
        "{} process(es) × {} worker(s); process {process} sent {} B, received {} B; {:.1} s",
        report.processes, report.workers, report.bytes_sent, report.bytes_received, report.seconds
    );
    if process == 0 {
        out.write_all(text)?;
        if !json {
            writeln!(out, "cluster: {traffic}")?;
        }
        if let Some(l) = &report.lost_after_write {
            eprintln!("warning: after the library was written: {l}");
        }
        return Ok(status);
    }
    if json {
        writeln!(out, "{}", serde_json::json!({"cluster": report}))?;
    } else {
        let files: usize = report.local.iter().map(|w| w.files).sum();
        let shapes: usize = report.local.iter().map(|w| w.shapes).sum();
        let hits: usize = report.local.iter().map(|w| w.cache_hits).sum();
        writeln!(
            out,
            "process {process}: read {files} file(s), described {shapes} shape(s) ({hits} from cache); process 0 wrote {}",
            library.display()
        )?;
        writeln!(out, "cluster: {traffic}")?;
    }
    Ok(ExitCode::SUCCESS)
}

/// What `heatseek add` writes and how it exits: the library is written when something
/// was added or skipped; status 1 when nothing was added.
fn add_outcome(strict: bool, summary: &IngestSummary) -> (bool, ExitCode) {
    let write = summary.indexed > 0 || !summary.skipped.is_empty();
    let status = if summary.indexed == 0 {
        ExitCode::FAILURE
    } else {
        exit(strict, summary)
    };
    (write, status)
}

/// Runs `heatseek add`.
pub fn run_add(a: AddArgs) -> anyhow::Result<ExitCode> {
    if let Some(cluster) = a.cluster.cluster(a.jobs, !a.quiet && !a.json)? {
        return run_add_cluster(a, cluster);
    }
    let (writer, mut index) =
        LibraryWriter::open(&a.library, wait(a.no_wait)).map_err(lock_error)?;
    let files = file_entries(&a.files, a.root.as_deref(), a.class.as_deref());
    let opts = IngestOptions {
        params: index.params.clone(),
        tau: None,
        jobs: jobs(a.jobs),
        cache_dir: Some(a.cache.clone().unwrap_or_else(|| default_cache(&a.library))),
        labels: None,
        quiet: a.quiet,
        progress: !a.quiet && !a.json,
        cancel: None,
    };
    let summary = add_files(&mut index, &files, &opts)?;
    let (write, status) = add_outcome(a.strict, &summary);
    if write {
        writer.commit(&index)?;
    } else {
        drop(writer);
    }
    let mut text = Vec::new();
    render(&mut text, a.json, &summary, &index, &a.library);
    std::io::stdout().lock().write_all(&text)?;
    Ok(status)
}

/// `heatseek add --cluster`: this process's part (heatseek-cluster); process 0 holds the
/// lock, sends the library's words and window to the others, and writes the library.
fn run_add_cluster(a: AddArgs, cluster: heatseek_cluster::Cluster) -> anyhow::Result<ExitCode> {
    let process = cluster.process;
    let (mut writer, library) = if process == 0 {
        let (w, l) = LibraryWriter::open(&a.library, wait(a.no_wait)).map_err(lock_error)?;
        (Some(w), Some(l))
    } else {
        (None, None)
    };
    let files = file_entries(&a.files, a.root.as_deref(), a.class.as_deref());
    let opts = IngestOptions {
        // Process 0's are the library's; the others get them from it.
        params: library
            .as_ref()
            .map(|l| l.params.clone())
            .unwrap_or_default(),
        tau: None,
        jobs: 1,
        cache_dir: Some(a.cache.clone().unwrap_or_else(|| default_cache(&a.library))),
        labels: None,
        quiet: a.quiet,
        progress: false,
        cancel: None,
    };
    let mut text = Vec::new();
    let mut status = ExitCode::SUCCESS;
    let mut commit = |index: &Index, summary: &IngestSummary| -> Result<(), String> {
        let w = writer
            .take()
            .ok_or_else(|| "no lock on the library".to_string())?;
        let (write, st) = add_outcome(a.strict, summary);
        if write {
            w.commit(index).map_err(|e| e.to_string())?;
        }
        status = st;
        render(&mut text, a.json, summary, index, &a.library);
        Ok(())
    };
    let report = heatseek_cluster::add_files(library, files, &opts, &cluster, &mut commit)
        .with_context(|| {
            format!(
                "adding to {} (cluster process {process})",
                a.library.display()
            )
        })?;
    cluster_done(&report, &text, a.json, &a.library, status)
}

/// Runs `heatseek remove`.
pub fn run_remove(a: RemoveArgs) -> anyhow::Result<ExitCode> {
    let (writer, mut index) =
        LibraryWriter::open(&a.library, wait(a.no_wait)).map_err(lock_error)?;
    let before = index.shapes.len();
    let missing = remove_paths(&mut index, &a.paths);
    let removed = before - index.shapes.len();
    writer.commit(&index)?;
    if a.json {
        println!(
            "{}",
            serde_json::json!({"removed": removed, "not_found": missing, "shapes": index.shapes.len()})
        );
    } else {
        println!(
            "removed {removed} shape(s); {} remain in {}",
            index.shapes.len(),
            a.library.display()
        );
        for m in &missing {
            eprintln!("warning: {m} is not in the library");
        }
    }
    Ok(if missing.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// Runs `heatseek info`.
pub fn run_info(a: InfoArgs) -> anyhow::Result<ExitCode> {
    let index = Index::open(&a.library)?;
    let p = &index.params;
    let d = &p.descriptor;
    let out_of_window: Vec<&str> = index
        .shapes
        .iter()
        .filter(|s| !s.fits_window)
        .map(|s| s.path.as_str())
        .collect();
    // The file's own version (an older file is read as it was written; `index` writes
    // the current one).
    let mut header = [0u8; 12];
    let found = std::fs::File::open(&a.library)
        .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut header))
        .ok()
        .and_then(|_| heatseek_index::format::version_of(&INDEX_FORMAT, &header))
        .unwrap_or(INDEX_FORMAT.version);
    if a.json {
        let mut v = heatseek_query::report::library_json(
            &a.library.display().to_string(),
            &index,
            a.shapes,
        );
        v["format_version"] = found.into();
        println!("{v}");
        return Ok(ExitCode::SUCCESS);
    }
    let stdout = std::io::stdout();
    let mut o = stdout.lock();
    let version = if found == INDEX_FORMAT.version {
        format!("format version {found}")
    } else {
        format!(
            "format version {found}; rebuilding writes {}",
            INDEX_FORMAT.version
        )
    };
    writeln!(o, "library      {} ({version})", a.library.display())?;
    writeln!(
        o,
        "shapes       {} in {} class(es)",
        index.shapes.len(),
        index.class_counts().len()
    )?;
    writeln!(
        o,
        "spectrum     k = {}, {} Laplacian, mass {:?}, per component {}, coarse parts refined to {} faces × area share, \
         noise = under {} vertices and {}% of the area, fairing {}",
        d.spectrum.k,
        d.spectrum.laplacian.name(),
        d.spectrum.mass,
        d.spectrum.per_component,
        d.spectrum.refine_faces,
        d.spectrum.min_component_vertices,
        100.0 * d.spectrum.noise_area_fraction,
        if d.spectrum.fairing > 0.0 {
            let which = if d.spectrum.fairing_only_noisy {
                "meshes that look noisy"
            } else {
                "every mesh"
            };
            format!("{} × area, {which}", d.spectrum.fairing)
        } else {
            "off".to_string()
        }
    )?;
    writeln!(
        o,
        "SI-HKS       α = {}, τ window {}, bins {}..={}, {:?} derivative",
        d.sihks.alpha,
        window_text(&d.sihks.window),
        d.sihks.first_bin,
        (d.sihks.first_bin + d.sihks.bins).saturating_sub(1),
        d.sihks.derivative
    )?;
    writeln!(
        o,
        "views        {}",
        if p.views.count == 0 {
            "none".to_string()
        } else {
            format!(
                "{} per shape, {}% of the area cut away each (open queries meet them){}",
                p.views.count,
                100.0 * p.views.fraction,
                if p.views.has_planes() {
                    format!(
                        "; and {} plane views, {}% cut away by a plane (open one-part queries meet them)",
                        p.views.count,
                        100.0 * p.views.plane_fraction
                    )
                } else {
                    String::new()
                }
            )
        }
    )?;
    writeln!(
        o,
        "vocabulary   {} words in {} dimensions{}, σ = {:.4}, {} Lloyd iteration(s){}, sample cap {}, seed {}",
        index.vocabulary.len(),
        index.vocabulary.dim,
        if index.vocabulary.scale.is_empty() {
            ""
        } else {
            " (each standardised)"
        },
        index.vocabulary.sigma,
        index.vocabulary.iterations,
        if index.vocabulary.converged { "" } else { " (cap reached)" },
        p.sample_cap,
        p.seed
    )?;
    writeln!(o, "distance     {:?}", p.distance)?;
    writeln!(o, "scale range  {}x..{}x", p.scale_range.0, p.scale_range.1)?;
    writeln!(o, "classes")?;
    for (c, n) in index.class_counts() {
        writeln!(o, "  {n:6}  {c}")?;
    }
    if !out_of_window.is_empty() {
        writeln!(
            o,
            "outside the τ window even rescaled (band too wide; bags unreliable) ({}):",
            out_of_window.len()
        )?;
        for s in &out_of_window {
            writeln!(o, "  {s}")?;
        }
    }
    if !index.skipped.is_empty() {
        writeln!(o, "skipped ({}):", index.skipped.len())?;
        for k in &index.skipped {
            writeln!(o, "  {}: {}", k.path, k.reason)?;
        }
    }
    if a.shapes {
        writeln!(o, "shapes")?;
        for s in &index.shapes {
            writeln!(
                o,
                "  {:5}  {:12} {:7}  {}",
                s.id, s.class, s.vertices, s.path
            )?;
        }
    }
    Ok(ExitCode::SUCCESS)
}
