//! heatseek-cluster: here is a folder of meshes and a few machines, give me the index that
//! one machine would build, byte for byte.
//!
//! A thin driver over heatseek-ingest's passes on timely dataflow: every process runs
//! [`index_dir`] with the same folder (a shared filesystem), the same parameters, a host
//! file (one `host:port` a line, in process order) and its own process index; each runs
//! `workers` timely workers. File `i` of the sorted collection is read (pass 0) by worker
//! `i mod (processes × workers)`; each kept shape is described and bagged (passes 1, 2)
//! by the worker its content hash names ([`rounds::owner`]); each pass's results are
//! gathered to worker 0 (process 0) in file / shape order, which trains the vocabulary
//! exactly as ingest does, broadcasts it, gathers the bags and has the caller write the
//! index ([`rounds`] has the table). So the file is the one `heatseek index` writes on one
//! machine, for any number of processes and workers. [`add_files`] does the same for
//! `heatseek add` with the library's words and window (process 0 sends them to every
//! worker first): the file `heatseek add` writes on one machine.
//!
//! Faults: the processes connect before a deadline and check that they run the same job
//! ([`net`]); a process that dies ends the run on every process with
//! [`ClusterError::Lost`] within a few seconds (ingest's cancel flag stops a pass between
//! shapes), one that stops answering with its sockets open (stopped, hung, cut off)
//! within the stall deadline ([`Cluster::stall_timeout`]) plus at most [`GRACE`], before
//! anything is written. Descriptors already computed are in the shared cache, so a rerun
//! skips them.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};

use heatseek_index::Index;
use heatseek_ingest::{FileEntry, IngestError, IngestOptions, IngestSummary};
use serde::{Deserialize, Serialize};

pub mod net;
pub mod rounds;
pub mod watch;

pub use watch::Lost;

/// How long the survivors of a lost process wait for their workers to stop cleanly
/// before they report the loss anyway (a pass stops between shapes; one eigensolve of a
/// large mesh can take this long).
pub const GRACE: Duration = Duration::from_secs(10);

/// The CLI's default stall deadline (`--stall-timeout`): far above the heartbeat's second,
/// so that a loaded machine is not taken for a dead one.
pub const DEFAULT_STALL: Duration = Duration::from_secs(60);

/// Where this process stands in the cluster.
#[derive(Clone, Debug)]
pub struct Cluster {
    /// Every process's `host:port`, in process order (the host file).
    pub hosts: Vec<String>,
    /// This process's index into `hosts`.
    pub process: usize,
    /// timely workers in this process (the same on every process).
    pub workers: usize,
    /// rayon threads each worker's passes use (1: one core per worker).
    pub threads_per_worker: usize,
    /// All processes must have connected within this time.
    pub connect_timeout: Duration,
    /// Nothing received from another process for this long (every live process sends a
    /// heartbeat about once a second, [`rounds::HEARTBEAT`]): it is lost, and the run
    /// ends. Default in the CLI: [`DEFAULT_STALL`].
    pub stall_timeout: Duration,
    /// Process 0 prints one line per pass on stderr.
    pub report: bool,
}

/// Why a cluster run failed.
#[derive(Debug, thiserror::Error)]
pub enum ClusterError {
    /// The host file cannot be read or is malformed.
    #[error("host file {path}: {reason}")]
    Hostfile {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// Inconsistent arguments (process index, workers).
    #[error("{0}")]
    Config(String),
    /// This process cannot listen on its own address.
    #[error("cannot listen on {address} (this process's line of the host file): {reason}")]
    Bind {
        /// The address.
        address: String,
        /// The OS error.
        reason: String,
    },
    /// Another process could not be reached before the deadline.
    #[error("cannot connect to process {process} at {address}: {reason}; no index written")]
    Connect {
        /// The other process.
        process: usize,
        /// Its address.
        address: String,
        /// What happened.
        reason: String,
    },
    /// Another process runs a different job.
    #[error("process {process} cannot join this run: {why}; no index written")]
    Mismatch {
        /// The other process.
        process: usize,
        /// The difference.
        why: String,
    },
    /// A process died or stopped answering during the run.
    #[error("{}", lost_text(.0))]
    Lost(Option<Lost>),
    /// Ingest failed as it would on one machine (nothing indexed, cache folder, …).
    #[error("{0}")]
    Ingest(#[from] IngestError),
    /// Anything else, with its reason.
    #[error("cluster run failed: {0}; no index written")]
    Failed(String),
}

fn lost_text(l: &Option<Lost>) -> String {
    let who = match l.as_ref().and_then(|l| l.process) {
        Some(p) => format!("process {p}"),
        None => "another process".into(),
    };
    let cause = l
        .as_ref()
        .map(|l| format!(" ({})", l.cause))
        .unwrap_or_default();
    format!(
        "lost the connection to {who}{cause}: it died or its host is unreachable; the run is \
         abandoned on every process and no index is written (a rerun reuses the descriptors \
         already in the cache)"
    )
}

/// One pass's wall clock on one worker.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PassReport {
    /// 0 (read files), 1 (descriptors) or 2 (bags).
    pub pass: u32,
    /// Seconds.
    pub seconds: f64,
}

/// What one worker did.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WorkerReport {
    /// Files it read in pass 0.
    pub files: usize,
    /// Shapes it described in pass 1.
    pub shapes: usize,
    /// Of those, from the descriptor cache.
    pub cache_hits: usize,
    /// Its passes' times.
    pub passes: Vec<PassReport>,
    /// The library's summary (worker 0 only).
    pub summary: Option<IngestSummary>,
}

/// What this process did in the run.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ClusterReport {
    /// This process.
    pub process: usize,
    /// Processes in the run.
    pub processes: usize,
    /// Workers per process.
    pub workers: usize,
    /// Each local worker's part, in worker order.
    pub local: Vec<WorkerReport>,
    /// Bytes this process sent to / received from the others (timely's traffic, framing
    /// included; the handshake not).
    pub bytes_sent: u64,
    /// See `bytes_sent`.
    pub bytes_received: u64,
    /// Wall clock of the whole run, connecting included.
    pub seconds: f64,
    /// Process 0: the library's summary (as `heatseek index` reports it).
    pub summary: Option<IngestSummary>,
    /// Process 0: a process lost after the index was written (the index stands).
    pub lost_after_write: Option<String>,
}

/// Reads a host file: one `host:port` a line in process order; blank lines and `#`
/// comments are ignored (timely's format, with comments).
pub fn read_hostfile(path: &Path) -> Result<Vec<String>, ClusterError> {
    let err = |reason: String| ClusterError::Hostfile {
        path: path.to_path_buf(),
        reason,
    };
    let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
    let mut hosts = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let l = line.split('#').next().unwrap_or("").trim();
        if l.is_empty() {
            continue;
        }
        let ok = l
            .rsplit_once(':')
            .is_some_and(|(h, p)| !h.is_empty() && p.parse::<u16>().is_ok());
        if !ok || l.contains(char::is_whitespace) {
            return Err(err(format!(
                "line {}: expected host:port, got {l:?}",
                n + 1
            )));
        }
        hosts.push(l.to_string());
    }
    if hosts.is_empty() {
        return Err(err("no host:port line".into()));
    }
    Ok(hosts)
}

/// What identifies a job: every process must compute the same one. (An add's parameters
/// are the library's, which process 0 sends to the others.)
fn fingerprint(files: &[FileEntry], opts: &IngestOptions, adding: bool) -> [u8; 32] {
    let mut h = blake3::Hasher::new();
    h.update(b"heatseek cluster job v2\0");
    h.update(env!("CARGO_PKG_VERSION").as_bytes());
    if adding {
        h.update(b"add\0");
    } else {
        h.update(b"index\0");
        h.update(&enc(&opts.params));
        h.update(&enc(&opts.tau));
    }
    h.update(&[u8::from(opts.cache_dir.is_some())]);
    for (_, rel, class) in files {
        for s in [rel, class] {
            h.update(&(s.len() as u64).to_le_bytes());
            h.update(s.as_bytes());
        }
    }
    *h.finalize().as_bytes()
}

/// bincode of a serialisable value (empty when it cannot be encoded).
fn enc<T: Serialize>(v: &T) -> Vec<u8> {
    bincode::serde::encode_to_vec(v, bincode::config::standard()).unwrap_or_default()
}

/// [`index_files`] over the collection `heatseek index DIR` would see
/// ([`heatseek_ingest::collection_files`]: the folder walk and `opts.labels`).
pub fn index_dir(
    root: &Path,
    opts: &IngestOptions,
    cluster: &Cluster,
    commit: &mut dyn FnMut(&Index, &IngestSummary) -> Result<(), String>,
) -> Result<ClusterReport, ClusterError> {
    let (files, unmatched) = heatseek_ingest::collection_files(root, opts)?;
    let um = unmatched.clone();
    let mut report = index_files(files, opts, cluster, &mut |index, summary| {
        let mut s = summary.clone();
        s.unmatched_labels = um.clone();
        commit(index, &s)
    })?;
    if let Some(s) = &mut report.summary {
        s.unmatched_labels = unmatched;
    }
    Ok(report)
}

/// Indexes `files` across the cluster. On process 0, once every bag is gathered,
/// `commit` gets the index (the one [`heatseek_ingest::ingest_files`] builds from the same
/// files and options) and the summary, and writes it; every process returns only after
/// that, with an error if it failed. `opts.jobs` is ignored (see
/// [`Cluster::threads_per_worker`]).
pub fn index_files(
    files: Vec<FileEntry>,
    opts: &IngestOptions,
    cluster: &Cluster,
    commit: &mut dyn FnMut(&Index, &IngestSummary) -> Result<(), String>,
) -> Result<ClusterReport, ClusterError> {
    run_job(files, opts, cluster, None, commit)
}

/// Adds `files` to a library across the cluster, with its words and τ window. Process 0
/// passes the library (as opened under its lock; `None` elsewhere: process 0 sends the
/// parameters and words to every worker, so `opts.params` is ignored); once every bag is
/// gathered, `commit` gets the library with the files added (the one
/// [`heatseek_ingest::add_files`] makes from the same files and options) and the summary.
/// Every process returns only after that, with an error if it failed.
pub fn add_files(
    library: Option<Index>,
    files: Vec<FileEntry>,
    opts: &IngestOptions,
    cluster: &Cluster,
    commit: &mut dyn FnMut(&Index, &IngestSummary) -> Result<(), String>,
) -> Result<ClusterReport, ClusterError> {
    let library = match (cluster.process, library) {
        (0, None) => {
            return Err(ClusterError::Config(
                "process 0 of an add needs the library".into(),
            ))
        }
        (0, l) => l,
        _ => None,
    };
    run_job(files, opts, cluster, Some(library), commit)
}

/// Index (`add` = `None`) or add (`Some(the library on process 0)`).
fn run_job(
    files: Vec<FileEntry>,
    opts: &IngestOptions,
    cluster: &Cluster,
    add: Option<Option<Index>>,
    commit: &mut dyn FnMut(&Index, &IngestSummary) -> Result<(), String>,
) -> Result<ClusterReport, ClusterError> {
    let t0 = Instant::now();
    let n = cluster.hosts.len();
    if cluster.process >= n {
        return Err(ClusterError::Config(format!(
            "--process {} is not in the host file, which lists {n} process(es) (0..{})",
            cluster.process,
            n - 1
        )));
    }
    if cluster.workers == 0 {
        return Err(ClusterError::Config("--workers must be at least 1".into()));
    }
    if cluster.stall_timeout < 2 * rounds::heartbeat_every() {
        return Err(ClusterError::Config(format!(
            "--stall-timeout must be at least {} s (twice the heartbeat)",
            (2 * rounds::heartbeat_every()).as_secs()
        )));
    }
    heatseek_ingest::create_cache_dir(opts)?;
    let watch = watch::Watch::new();
    let _active = watch::activate(&watch);
    let hello = net::Hello {
        process: cluster.process as u32,
        processes: n as u32,
        workers: cluster.workers as u32,
        files: files.len() as u64,
        fingerprint: fingerprint(&files, opts, add.is_some()),
    };
    let (commit_tx, commit_rx) = mpsc::channel::<rounds::CommitRequest>();
    let (done_tx, done_rx) = mpsc::channel();
    let job = rounds::Job {
        files: Arc::new(files),
        opts: opts.clone(),
        threads_per_worker: cluster.threads_per_worker.max(1),
        watch: watch.clone(),
        commit: commit_tx,
        report: cluster.report,
        workers: cluster.workers,
        add: add.map(Mutex::new),
        traffic: Arc::new(net::Traffic::new(&[])),
        stall: cluster.stall_timeout,
        ended: Arc::new(AtomicUsize::new(0)),
    };
    let ended = job.ended.clone();
    let c = cluster.clone();
    let deadline = t0 + cluster.connect_timeout;
    let w = watch.clone();
    std::thread::Builder::new()
        .name("heatseek-cluster".into())
        .spawn(move || {
            let r = run_timely(&c, hello, deadline, job, &w);
            let _ = done_tx.send(r);
        })
        .map_err(|e| ClusterError::Failed(format!("cannot start the cluster thread: {e}")))?;

    let mut committed = false;
    loop {
        while let Ok(req) = commit_rx.try_recv() {
            let r = commit(&req.index, &req.summary);
            committed = r.is_ok();
            let _ = req.reply.send(r);
        }
        match done_rx.recv_timeout(Duration::from_millis(50)) {
            Ok(Ok((local, traffic))) => {
                let summary = local.first().and_then(|w| w.summary.clone());
                return Ok(ClusterReport {
                    process: cluster.process,
                    processes: n,
                    workers: cluster.workers,
                    local,
                    bytes_sent: traffic.sent.load(Ordering::Relaxed),
                    bytes_received: traffic.received.load(Ordering::Relaxed),
                    seconds: t0.elapsed().as_secs_f64(),
                    summary,
                    lost_after_write: None,
                });
            }
            Ok(Err(e)) => return Err(e),
            Err(mpsc::RecvTimeoutError::Timeout) => {
                // The cluster thread's join may wait for a network thread stuck on a
                // lost peer: once the local workers have stopped on it (or after the
                // grace period), the loss is the answer.
                let all_failed =
                    ended.load(Ordering::SeqCst) >= cluster.workers && watch.failed().is_some();
                if let Some((lost, since)) = watch.lost() {
                    if all_failed || since.elapsed() > GRACE {
                        if committed {
                            return Ok(ClusterReport {
                                process: cluster.process,
                                processes: n,
                                workers: cluster.workers,
                                seconds: t0.elapsed().as_secs_f64(),
                                lost_after_write: Some(lost_text(&Some(lost))),
                                ..Default::default()
                            });
                        }
                        return Err(ClusterError::Lost(Some(lost)));
                    }
                } else if let Some((error, since)) = watch.failed() {
                    // A worker failed on its own; the others may wait for it forever.
                    if since.elapsed() > GRACE {
                        return Err(ClusterError::Failed(error));
                    }
                }
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                return Err(ClusterError::Failed(
                    "the cluster thread ended without a result".into(),
                ))
            }
        }
    }
}

type Finished = (Vec<WorkerReport>, Arc<net::Traffic>);

/// Connects, runs the workers, joins them.
fn run_timely(
    cluster: &Cluster,
    hello: net::Hello,
    deadline: Instant,
    mut job: rounds::Job,
    watch: &Arc<watch::Watch>,
) -> Result<Finished, ClusterError> {
    use timely::communication::allocator::zero_copy::initialize::initialize_networking_from_sockets;
    use timely::communication::allocator::{AllocatorBuilder, ProcessBuilder};

    let workers = cluster.workers;
    let (builders, others, traffic): (Vec<AllocatorBuilder>, Box<dyn std::any::Any + Send>, _) =
        if cluster.hosts.len() == 1 {
            let (b, o) = timely::CommunicationConfig::Process(workers)
                .try_build()
                .map_err(ClusterError::Failed)?;
            (b, o, Arc::new(net::Traffic::new(&[])))
        } else {
            let (sockets, traffic) = net::connect_all(&cluster.hosts, hello, deadline)?;
            if cluster.report && cluster.process == 0 {
                eprintln!(
                    "cluster: {} processes × {workers} worker(s) connected",
                    cluster.hosts.len()
                );
            }
            let hooks = timely::communication::Hooks::default();
            let local = ProcessBuilder::new_typed_vector(
                workers,
                hooks.refill.clone(),
                hooks.spill.clone(),
            );
            let (b, guard) =
                initialize_networking_from_sockets(local, sockets, cluster.process, workers, hooks)
                    .map_err(|e| {
                        ClusterError::Failed(format!("starting the network threads: {e}"))
                    })?;
            (
                b.into_iter().map(AllocatorBuilder::Tcp).collect(),
                Box::new(guard),
                traffic,
            )
        };
    job.traffic = traffic.clone();
    let guards = timely::execute::execute_from(
        builders,
        others,
        timely::WorkerConfig::default(),
        move |worker| rounds::run(worker, &job),
    )
    .map_err(ClusterError::Failed)?;
    // Joining also joins the network threads, which panic when a process was lost.
    let joined = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| guards.join()));
    if let Some((lost, _)) = watch.lost() {
        return Err(ClusterError::Lost(Some(lost)));
    }
    let joined = joined.map_err(|_| ClusterError::Failed("a network thread panicked".into()))?;
    let mut out = Vec::new();
    for (i, r) in joined.into_iter().enumerate() {
        match r {
            Ok(Ok(w)) => out.push(w),
            Ok(Err(e)) => return Err(e),
            Err(p) => return Err(ClusterError::Failed(format!("worker {i} panicked: {p}"))),
        }
    }
    Ok((out, traffic))
}
