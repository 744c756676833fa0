//! The dataflow: one timely input of `(destination worker, Msg)` records, exchanged by
//! destination and collected per round (the timestamp) into each worker's inbox. Every
//! worker walks the same rounds; a round ends when the input frontier of every worker has
//! passed it, so its inbox then holds every message of the round, whatever the order they
//! arrived in. Worker 0 sorts what it gathers by file or shape id, which is what makes
//! the result independent of the partition.
//!
//! | round | sent by | to | what |
//! |---|---|---|---|
//! | (add only) | 0 | all | the library's parameters and words ([`heatseek_ingest::words_only`]) |
//! | 0 | every worker | 0 | pass 0 of its files (file i of the list is read by worker i mod peers) |
//! | 1 | 0 | all | the τ window (add: the library's); to each worker, the kept shapes it owns by content hash ([`owner`]), with their shape ids (rank among all kept files) and pass 0's facts |
//! | 2 | every worker | 0 | pass 1 of its shapes (without descriptors) and, for index, its sample rows |
//! | 3 (index only) | 0 | all | the vocabularies (or why the run ends) |
//! | 4 | every worker | 0 | pass 2: the bags of its shapes |
//! | 5 | 0 | all | whether the index was written |
//!
//! Within a round every worker moves its input's time forward about once a second
//! (rounds are the high 32 bits of the u64 timestamp, [`HEARTBEAT`]): that delivers the
//! progress messages of passes 0–2 at once, and it is the heartbeat the stall deadline
//! watches — timely's progress protocol then sends a few bytes from every live process to
//! every other one each second, whether the worker computes or waits. A process from
//! which nothing arrived for the stall deadline is lost ([`crate::Cluster::stall_timeout`]).

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::rc::Rc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::sync::{mpsc, Mutex};
use std::time::{Duration, Instant};

use heatseek_descriptor::TauWindow;
use heatseek_index::{Index, Skipped};
use heatseek_ingest::{
    add_records, bag_shapes, describe_shapes, described_or_skipped, finish_index, library_window,
    scan_files, split_described, train_vocabularies, words_only, Bags, Done, FileEntry,
    IngestError, IngestOptions, IngestSummary, Sample, SampleRows, Scanned,
};
use serde::{Deserialize, Serialize};
use timely::dataflow::channels::pact::Pipeline;
use timely::dataflow::operators::generic::operator::Operator;
use timely::dataflow::operators::{Exchange, Input, Probe};
use timely::dataflow::{InputHandleVec, ProbeHandle};
use timely::worker::Worker;

use crate::net::Traffic;
use crate::watch::{Lost, Watch};
use crate::{ClusterError, PassReport, WorkerReport};

/// How often every worker moves its time forward within a round (the heartbeat) and
/// reports its progress to worker 0, unless `HEATSEEK_CLUSTER_TICK_MS` says otherwise
/// ([`heartbeat_every`]).
pub const HEARTBEAT: Duration = Duration::from_secs(1);

/// Process 0 prints the cluster's progress during a pass every this many heartbeats (5 s).
pub const PROGRESS_EVERY: u32 = 5;

/// The heartbeat: [`HEARTBEAT`], or `HEATSEEK_CLUSTER_TICK_MS` milliseconds (for tests
/// that want the progress lines of a run of a few seconds; it also sets how often
/// progress is printed, every [`PROGRESS_EVERY`] heartbeats).
pub fn heartbeat_every() -> Duration {
    static EVERY: std::sync::OnceLock<Duration> = std::sync::OnceLock::new();
    *EVERY.get_or_init(|| {
        std::env::var("HEATSEEK_CLUSTER_TICK_MS")
            .ok()
            .and_then(|v| v.parse::<u64>().ok())
            .filter(|ms| *ms > 0)
            .map(Duration::from_millis)
            .unwrap_or(HEARTBEAT)
    })
}

/// The worker that describes and bags a kept shape: its content hash (the first 8 bytes of
/// the blake3 of the file, little-endian) mod the number of workers. The same content
/// lands on the same worker whatever else the library holds, so a node-local descriptor
/// cache stays useful when files are added, and duplicates are described once.
pub fn owner(hash: &[u8; 32], peers: u32) -> u32 {
    let mut b = [0u8; 8];
    b.copy_from_slice(&hash[..8]);
    (u64::from_le_bytes(b) % u64::from(peers.max(1))) as u32
}

/// Why the run ends early, as worker 0 tells the others.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub enum Abort {
    /// No shape could be indexed (each file and why).
    NothingIndexed(Vec<Skipped>),
    /// Anything else (message).
    Failed(String),
}

impl Abort {
    fn from_ingest(e: IngestError) -> Self {
        match e {
            IngestError::NothingIndexed { skipped } => Abort::NothingIndexed(skipped),
            e => Abort::Failed(e.to_string()),
        }
    }

    pub fn into_error(self) -> ClusterError {
        match self {
            Abort::NothingIndexed(skipped) => {
                ClusterError::Ingest(IngestError::NothingIndexed { skipped })
            }
            Abort::Failed(m) => ClusterError::Failed(m),
        }
    }
}

/// What crosses the network.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub enum Msg {
    /// Round 0: pass 0 of file `.0`.
    Scanned(u32, Result<Scanned, Skipped>),
    /// Round 1: the window and its source, and the kept shapes the receiver owns (shape
    /// id = position among all kept files, and pass 0's facts), ids ascending.
    Plan(TauWindow, String, Vec<(u32, Scanned)>),
    /// Round 2: pass 1 of shape `.0` (descriptors left out).
    Described(u32, Result<Done, String>),
    /// Round 2: a worker's sample.
    Sample(SampleRows),
    /// Round 3: the index so far (parameters and words), or why the run ends; for add,
    /// before pass 0: the library's parameters and words.
    Words(Result<Index, Abort>),
    /// Round 4: pass 2 of shape `.0`.
    Bag(u32, Bags),
    /// Round 5: whether the index was written.
    Outcome(Result<(), Abort>),
    /// During a pass, about once a second: worker `.0` has done `.1` of its `.2` files
    /// (pass 0) or shapes (passes 1, 2) (to worker 0, for the progress lines).
    Progress(u32, u32, u32),
}

/// Worker 0's request to the caller's thread: write this index (the library's lock is
/// there), answer whether it worked.
pub struct CommitRequest {
    pub index: Index,
    pub summary: IngestSummary,
    pub reply: mpsc::Sender<Result<(), String>>,
}

/// What one worker needs.
pub struct Job {
    pub files: Arc<Vec<FileEntry>>,
    pub opts: IngestOptions,
    pub threads_per_worker: usize,
    pub watch: Arc<Watch>,
    pub commit: mpsc::Sender<CommitRequest>,
    pub report: bool,
    /// Workers per process (worker w runs in process w / workers).
    pub workers: usize,
    /// `heatseek add`: the library to add to (on process 0, taken by worker 0; `None`
    /// elsewhere). `None` here: `heatseek index`.
    pub add: Option<Mutex<Option<Index>>>,
    /// This process's connections (the stall deadline's clock).
    pub traffic: Arc<Traffic>,
    /// Nothing received from a process for this long: it is lost.
    pub stall: Duration,
    /// Local workers that have returned.
    pub ended: Arc<AtomicUsize>,
}

type Inbox = Rc<RefCell<BTreeMap<u32, Vec<Msg>>>>;

struct Rounds<'w> {
    worker: &'w mut Worker,
    input: InputHandleVec<u64, (u32, Msg)>,
    probe: ProbeHandle<u64>,
    inbox: Inbox,
    round: u32,
    /// Heartbeats in this round (each advances the time within the round).
    tick: u32,
    ticked: Instant,
    watch: Arc<Watch>,
    traffic: Arc<Traffic>,
    stall: Duration,
}

/// The first timestamp of a round: rounds are the high 32 bits, so that heartbeats can
/// move the time within a round (which is also what delivers progress messages at once).
fn round_start(round: u32) -> u64 {
    u64::from(round) << 32
}

/// What a pass reports while it runs: its number, what it counts, how many this worker has.
type PassProgress = (u32, &'static str, usize);

impl Rounds<'_> {
    /// Moves this worker's time forward within the round, about once a second.
    fn heartbeat(&mut self) {
        if self.ticked.elapsed() >= heartbeat_every() {
            self.tick += 1;
            self.input
                .advance_to(round_start(self.round) | u64::from(self.tick));
            self.ticked = Instant::now();
        }
    }

    /// An error once another process is lost: its connection broke (the watch), or
    /// nothing arrived from it for the stall deadline (then recorded in the watch, which
    /// cancels the passes).
    fn alive(&self) -> Result<(), ClusterError> {
        if let Some((p, quiet)) = self.traffic.silent(self.stall) {
            self.watch.lose(Lost {
                process: Some(p),
                cause: format!(
                    "nothing received from it for {:.0} s, the stall deadline set by \
                     --stall-timeout {}; it stopped answering",
                    quiet.as_secs_f64(),
                    self.stall.as_secs()
                ),
            });
        }
        if self.watch.is_lost() {
            return Err(cancelled(&self.watch));
        }
        Ok(())
    }

    /// Sends `out` in the current round, waits for the round to end everywhere, and
    /// returns what this worker received in it.
    fn exchange(&mut self, out: Vec<(u32, Msg)>) -> Result<Vec<Msg>, ClusterError> {
        for m in out {
            self.input.send(m);
        }
        self.round += 1;
        self.tick = 0;
        let next = round_start(self.round);
        self.input.advance_to(next);
        self.ticked = Instant::now();
        while self.probe.less_than(&next) {
            self.alive()?;
            self.worker.step_or_park(Some(Duration::from_millis(50)));
            self.heartbeat();
        }
        Ok(self
            .inbox
            .borrow_mut()
            .remove(&(self.round - 1))
            .unwrap_or_default())
    }

    /// Runs `work` (which counts what it has done in its argument) on a helper thread
    /// while this thread keeps the dataflow and the heartbeat going and watches the other
    /// processes. With `progress`, tells worker 0 how far it is once a second, and worker
    /// 0 prints the cluster's progress every [`PROGRESS_EVERY`] when `report` is set.
    /// When another process is lost meanwhile, the passes are cancelled (they stop between
    /// shapes) and this returns the loss.
    fn while_working<R: Send>(
        &mut self,
        progress: Option<PassProgress>,
        report: bool,
        workers: usize,
        work: impl FnOnce(&AtomicUsize) -> R + Send,
    ) -> Result<R, ClusterError> {
        let me = self.worker.index() as u32;
        let done = AtomicUsize::new(0);
        let started = Instant::now();
        let r = std::thread::scope(|sc| {
            let h = sc.spawn(|| work(&done));
            let mut printed = Instant::now();
            while !h.is_finished() {
                // Once lost, the cancelled work ends soon; the driver's grace period
                // bounds a long eigensolve.
                let _ = self.alive();
                self.worker.step_or_park(Some(Duration::from_millis(50)));
                if self.ticked.elapsed() >= heartbeat_every() {
                    if let Some((_, _, total)) = progress {
                        let d = done.load(Ordering::Relaxed) as u32;
                        self.input.send((0, Msg::Progress(me, d, total as u32)));
                    }
                    self.heartbeat();
                }
                if let (Some((pass, unit, _)), true, 0) = (progress, report, me) {
                    if printed.elapsed() >= heartbeat_every() * PROGRESS_EVERY {
                        printed = Instant::now();
                        let secs = started.elapsed().as_secs_f64();
                        if let Some(line) = progress_text(&self.latest(), workers, secs, unit) {
                            eprintln!("cluster: pass {pass}: {line}");
                        }
                    }
                }
            }
            h.join()
                .map_err(|_| ClusterError::Failed("a pass thread panicked".into()))
        })?;
        self.alive()?;
        Ok(r)
    }

    /// Each worker's latest progress report in this round: worker → (done, total).
    fn latest(&self) -> BTreeMap<u32, (u32, u32)> {
        let inbox = self.inbox.borrow();
        let mut latest: BTreeMap<u32, (u32, u32)> = BTreeMap::new();
        for m in inbox.get(&self.round).into_iter().flatten() {
            if let Msg::Progress(w, d, t) = m {
                let e = latest.entry(*w).or_insert((0, *t));
                e.0 = e.0.max(*d);
            }
        }
        latest
    }

    fn peers(&self) -> u32 {
        self.worker.peers() as u32
    }

    fn to_all(&self, m: Msg) -> Vec<(u32, Msg)> {
        (0..self.peers()).map(|w| (w, m.clone())).collect()
    }
}

/// "37/120 shapes after 12 s (process 0: 12/40, process 1: 25/80)" from each worker's
/// latest report (worker → (done, total); worker w runs in process w / `workers`); `None`
/// before any report.
pub fn progress_text(
    latest: &BTreeMap<u32, (u32, u32)>,
    workers: usize,
    secs: f64,
    unit: &str,
) -> Option<String> {
    if latest.is_empty() {
        return None;
    }
    let mut per: BTreeMap<usize, (u32, u32)> = BTreeMap::new();
    for (w, (d, t)) in latest {
        let e = per.entry(*w as usize / workers.max(1)).or_default();
        e.0 += d;
        e.1 += t;
    }
    let (d, t) = per.values().fold((0, 0), |a, x| (a.0 + x.0, a.1 + x.1));
    let parts: Vec<String> = per
        .iter()
        .map(|(p, (d, t))| format!("process {p}: {d}/{t}"))
        .collect();
    Some(format!(
        "{d}/{t} {unit} after {secs:.0} s ({})",
        parts.join(", ")
    ))
}

fn cancelled(watch: &Watch) -> ClusterError {
    ClusterError::Lost(watch.lost().map(|l| l.0))
}

/// Runs one worker's part of the index (or of the add). Worker 0 gathers, trains (index),
/// asks the caller to write, and returns the summary; every worker returns what it did.
/// A worker's error is also noted in the watch, so that the driver does not wait for the
/// other workers (which may be waiting for this one).
pub fn run(worker: &mut Worker, job: &Job) -> Result<WorkerReport, ClusterError> {
    let r = run_worker(worker, job);
    if let Err(e) = &r {
        job.watch.fail(e.to_string());
    }
    job.ended.fetch_add(1, Ordering::SeqCst);
    r
}

fn run_worker(worker: &mut Worker, job: &Job) -> Result<WorkerReport, ClusterError> {
    let me = worker.index() as u32;
    let inbox: Inbox = Rc::new(RefCell::new(BTreeMap::new()));
    let sink = inbox.clone();
    let mut input = InputHandleVec::new();
    let probe = ProbeHandle::new();
    worker.dataflow::<u64, _, _>(|scope| {
        scope
            .input_from(&mut input)
            .exchange(|(to, _): &(u32, Msg)| u64::from(*to))
            .unary::<timely::container::CapacityContainerBuilder<Vec<()>>, _, _, _>(
                Pipeline,
                "inbox",
                move |_cap, _info| {
                    move |input, _output| {
                        input.for_each(|cap, data| {
                            // Every message is sent within its round (a total order).
                            let t = cap.least().map(|t| t.to_owned()).unwrap_or(0);
                            let round = (t >> 32) as u32;
                            let mut b = sink.borrow_mut();
                            let slot = b.entry(round).or_default();
                            slot.extend(data.drain(..).map(|(_, m)| m));
                        });
                    }
                },
            )
            .probe_with(&probe);
    });
    let mut r = Rounds {
        worker,
        input,
        probe,
        inbox,
        round: 0,
        tick: 0,
        ticked: Instant::now(),
        watch: job.watch.clone(),
        traffic: job.traffic.clone(),
        stall: job.stall,
    };
    let peers = r.peers();
    let pool = heatseek_ingest::thread_pool(job.threads_per_worker)
        .map_err(|e| ClusterError::Failed(e.to_string()))?;
    let mut opts = job.opts.clone();
    opts.cancel = Some(job.watch.cancel.clone());
    opts.progress = false;
    let mut params = opts.params.clone();
    let mut report = WorkerReport::default();
    let mut summary = IngestSummary::default();
    let t0 = Instant::now();
    let say = |what: &str| {
        if job.report && me == 0 {
            eprintln!("cluster: {what}");
        }
    };
    let (rep, workers) = (job.report, job.workers);
    // Passes run in steps of one file or shape per thread, so that the progress counts
    // them; the results do not depend on the steps (each file's and shape's result depends
    // on it alone, and the sample on the set of shapes offered).
    let step = job.threads_per_worker.max(1);

    // Add: the library's parameters and words, from worker 0 to every worker.
    let mut library: Option<Index> = None;
    let mut base: Option<Index> = None;
    if let Some(lib) = &job.add {
        let mut out = Vec::new();
        if me == 0 {
            let l =
                lib.lock().ok().and_then(|mut g| g.take()).ok_or_else(|| {
                    ClusterError::Failed("process 0 has no library to add to".into())
                })?;
            out = r.to_all(Msg::Words(Ok(words_only(&l))));
            library = Some(l);
        }
        let got = r.exchange(out)?;
        let Some(Msg::Words(Ok(b))) = got.into_iter().next() else {
            return Err(ClusterError::Failed(
                "no library words from worker 0".into(),
            ));
        };
        params = b.params.clone();
        base = Some(b);
    }
    let adding = base.is_some();

    // Round 0: pass 0 of my files.
    let mine: Vec<u32> = (0..job.files.len() as u32)
        .filter(|i| i % peers == me)
        .collect();
    let my_files: Vec<FileEntry> = mine
        .iter()
        .map(|&i| job.files[i as usize].clone())
        .collect();
    let t = Instant::now();
    let scanned = r.while_working(Some((0, "files", my_files.len())), rep, workers, |count| {
        let mut out = Vec::with_capacity(my_files.len());
        for chunk in my_files.chunks(step) {
            out.extend(pool.install(|| scan_files(chunk, &params, &opts)));
            count.fetch_add(chunk.len(), Ordering::Relaxed);
        }
        out
    })?;
    report.passes.push(PassReport {
        pass: 0,
        seconds: t.elapsed().as_secs_f64(),
    });
    let out: Vec<(u32, Msg)> = mine
        .iter()
        .zip(scanned)
        .map(|(&i, s)| (0, Msg::Scanned(i, s)))
        .collect();
    report.files = mine.len();
    drop(my_files);
    let got = r.exchange(out)?;

    // Worker 0: the library's shapes in file order, the window, who describes what.
    let mut all_scanned: Vec<Scanned> = Vec::new();
    let mut skipped: Vec<Skipped> = Vec::new();
    let mut out = Vec::new();
    if me == 0 {
        let mut rows: Vec<(u32, Result<Scanned, Skipped>)> = got
            .into_iter()
            .filter_map(|m| match m {
                Msg::Scanned(i, s) => Some((i, s)),
                _ => None,
            })
            .collect();
        rows.sort_by_key(|x| x.0);
        check_complete(rows.iter().map(|x| x.0), job.files.len(), "pass 0")?;
        for (_, s) in rows {
            match s {
                Ok(s) => all_scanned.push(s),
                Err(k) => skipped.push(k),
            }
        }
        summary.timings.scan_s = t0.elapsed().as_secs_f64();
        let (window, source) = if adding {
            (params.descriptor.sihks.window, "index")
        } else {
            library_window(&all_scanned, &params, opts.tau)
        };
        say(&format!(
            "pass 0: {} file(s) read on {peers} worker(s) in {:.1} s, {} kept; τ window {}..{}{}",
            job.files.len(),
            summary.timings.scan_s,
            all_scanned.len(),
            window.min,
            window.max,
            if adding { " (the library's)" } else { "" }
        ));
        let mut per: Vec<Vec<(u32, Scanned)>> = vec![Vec::new(); peers as usize];
        for (id, s) in all_scanned.iter().enumerate() {
            per[owner(&s.hash, peers) as usize].push((id as u32, s.clone()));
        }
        out = per
            .into_iter()
            .enumerate()
            .map(|(w, plan)| (w as u32, Msg::Plan(window, source.into(), plan)))
            .collect();
    }
    let got = r.exchange(out)?;

    // Round 2: pass 1 of my shapes, with their library-wide ids.
    let Some(Msg::Plan(window, source, plan)) = got.into_iter().next() else {
        return Err(ClusterError::Failed(
            "round 1: no plan from worker 0".into(),
        ));
    };
    params.descriptor.sihks.window = window;
    summary.window = Some(window);
    summary.window_source = source;
    // Every worker has the same window and parameters, so every one stops here alike.
    params
        .descriptor
        .sihks
        .check()
        .map_err(|e| ClusterError::Ingest(IngestError::Parameters(e)))?;
    let (ids, local): (Vec<u32>, Vec<Scanned>) = plan.into_iter().unzip();
    let t1 = Instant::now();
    // Add trains nothing: no sample.
    let sample = (!adding).then(|| Sample::new(params.sample_cap));
    let done = r.while_working(Some((1, "shapes", local.len())), rep, workers, |count| {
        let mut out = Vec::with_capacity(local.len());
        for (chunk, chunk_ids) in local.chunks(step).zip(ids.chunks(step)) {
            out.extend(pool.install(|| {
                describe_shapes(
                    chunk,
                    Some(chunk_ids),
                    &params,
                    &opts,
                    sample.as_ref(),
                    None,
                )
            }));
            count.fetch_add(chunk.len(), Ordering::Relaxed);
        }
        out
    })?;
    report.shapes = local.len();
    let mut out = Vec::new();
    let mut my_good: Vec<(usize, Done)> = Vec::new();
    let mut good_ids: Vec<u32> = Vec::new();
    for (k, (d, &id)) in done.into_iter().zip(&ids).enumerate() {
        match d {
            Ok(d) => {
                if d.hit() {
                    report.cache_hits += 1;
                }
                out.push((0, Msg::Described(id, Ok(d.without_descriptors()))));
                my_good.push((k, d));
                good_ids.push(id);
            }
            Err(e) => out.push((0, Msg::Described(id, Err(e)))),
        }
    }
    if let Some(sample) = sample {
        out.push((0, Msg::Sample(sample.into_rows())));
    }
    report.passes.push(PassReport {
        pass: 1,
        seconds: t1.elapsed().as_secs_f64(),
    });
    let got = r.exchange(out)?;

    // Worker 0: the shapes described in order; for index, the sample of the whole
    // library and the words.
    let mut all_good: Vec<(usize, Done)> = Vec::new();
    let mut out = Vec::new();
    if me == 0 {
        summary.timings.describe_s = t1.elapsed().as_secs_f64();
        let mut samples: Vec<SampleRows> = Vec::new();
        let mut described: Vec<(u32, Result<Done, String>)> = Vec::new();
        for m in got {
            match m {
                Msg::Described(id, d) => described.push((id, d)),
                Msg::Sample(rows) => samples.push(rows),
                _ => {}
            }
        }
        described.sort_by_key(|x| x.0);
        check_complete(described.iter().map(|x| x.0), all_scanned.len(), "pass 1")?;
        let done: Vec<Result<Done, String>> = described.into_iter().map(|x| x.1).collect();
        say(&format!(
            "pass 1: {} shape(s) described in {:.1} s",
            done.len(),
            summary.timings.describe_s
        ));
        if adding {
            all_good = described_or_skipped(&all_scanned, done, &mut skipped);
        } else {
            let t2 = Instant::now();
            let words = r.while_working(None, rep, workers, |_| {
                // The workers' samples into the library's (order-independent).
                let all = Sample::new(params.sample_cap);
                for rows in samples {
                    all.add(rows);
                }
                split_described(&all_scanned, done, std::mem::take(&mut skipped))
                    .and_then(|(good, sk)| {
                        all_good = good;
                        skipped = sk;
                        train_vocabularies(params.clone(), all, &mut summary)
                    })
                    .map_err(Abort::from_ingest)
            })?;
            summary.timings.vocabulary_s = t2.elapsed().as_secs_f64();
            out = r.to_all(Msg::Words(words));
        }
    }

    // Round 3 (index): the words. Add bags with the library's.
    let index = match base {
        Some(b) => b,
        None => match r.exchange(out)?.into_iter().next() {
            Some(Msg::Words(Ok(index))) => index,
            Some(Msg::Words(Err(a))) => return Err(a.into_error()),
            _ => {
                return Err(ClusterError::Failed(
                    "round 3: no words from worker 0".into(),
                ))
            }
        },
    };

    // Round 4: pass 2 of my shapes.
    let t3 = Instant::now();
    let bags = r.while_working(Some((2, "shapes", my_good.len())), rep, workers, |count| {
        let mut out = Vec::with_capacity(my_good.len());
        for chunk in my_good.chunks_mut(step) {
            out.extend(pool.install(|| bag_shapes(&index, &local, chunk, &opts, None)));
            count.fetch_add(chunk.len(), Ordering::Relaxed);
        }
        out
    })?;
    drop(my_good);
    let out: Vec<(u32, Msg)> = good_ids
        .into_iter()
        .zip(bags)
        .map(|(id, b)| (0, Msg::Bag(id, b)))
        .collect();
    report.passes.push(PassReport {
        pass: 2,
        seconds: t3.elapsed().as_secs_f64(),
    });
    let got = r.exchange(out)?;

    // Worker 0: the records in file order, the file, the outcome.
    let mut out = Vec::new();
    let mut result = None;
    if me == 0 {
        let mut bags: Vec<(u32, Bags)> = got
            .into_iter()
            .filter_map(|m| match m {
                Msg::Bag(id, b) => Some((id, b)),
                _ => None,
            })
            .collect();
        bags.sort_by_key(|x| x.0);
        let want: Vec<u32> = all_good.iter().map(|(i, _)| *i as u32).collect();
        let have: Vec<u32> = bags.iter().map(|x| x.0).collect();
        if want != have {
            return Err(ClusterError::Failed(format!(
                "pass 2: {} bag(s) gathered for {} described shape(s)",
                have.len(),
                want.len()
            )));
        }
        let bags: Vec<Bags> = bags.into_iter().map(|x| x.1).collect();
        let commit = &job.commit;
        let outcome = r.while_working(None, rep, workers, |_| {
            let built = match library.take() {
                Some(mut lib) => {
                    add_records(
                        &mut lib,
                        &all_scanned,
                        all_good,
                        bags,
                        skipped,
                        &mut summary,
                    );
                    Ok(lib)
                }
                None => finish_index(index, &all_scanned, all_good, bags, skipped, &mut summary)
                    .map_err(Abort::from_ingest),
            };
            built.and_then(|index| {
                summary.timings.bags_s = t3.elapsed().as_secs_f64();
                summary.timings.total_s = t0.elapsed().as_secs_f64();
                say(&format!(
                    "pass 2: {} bag(s) in {:.1} s; writing the index",
                    summary.indexed, summary.timings.bags_s
                ));
                let (tx, rx) = mpsc::channel();
                commit
                    .send(CommitRequest {
                        index,
                        summary: summary.clone(),
                        reply: tx,
                    })
                    .map_err(|_| Abort::Failed("the caller is gone".into()))?;
                rx.recv()
                    .map_err(|_| Abort::Failed("the caller did not answer".into()))?
                    .map_err(Abort::Failed)
            })
        })?;
        result = Some(summary.clone());
        out = r.to_all(Msg::Outcome(outcome));
    }
    let got = r.exchange(out)?;
    match got.into_iter().next() {
        Some(Msg::Outcome(Ok(()))) => {}
        Some(Msg::Outcome(Err(a))) => return Err(a.into_error()),
        _ => {
            return Err(ClusterError::Failed(
                "round 5: no outcome from worker 0".into(),
            ))
        }
    }
    report.summary = result;
    Ok(report)
}

/// Every id in `0..n` exactly once (ids ascending).
fn check_complete(
    ids: impl Iterator<Item = u32>,
    n: usize,
    what: &str,
) -> Result<(), ClusterError> {
    let mut count = 0usize;
    for (k, id) in ids.enumerate() {
        if id as usize != k {
            return Err(ClusterError::Failed(format!(
                "{what}: result {id} arrived where {k} was expected"
            )));
        }
        count += 1;
    }
    if count != n {
        return Err(ClusterError::Failed(format!(
            "{what}: {count} result(s) gathered for {n}"
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn progress_lines_sum_the_workers_of_each_process() {
        let mut latest = BTreeMap::new();
        assert_eq!(progress_text(&latest, 2, 3.0, "files"), None);
        // Workers 0, 1 on process 0; 2, 3 on process 1 (worker 3 not heard from yet).
        latest.insert(0, (3, 8));
        latest.insert(1, (2, 8));
        latest.insert(2, (7, 7));
        assert_eq!(
            progress_text(&latest, 2, 12.4, "shapes").unwrap(),
            "12/23 shapes after 12 s (process 0: 5/16, process 1: 7/7)"
        );
    }

    #[test]
    fn owners_follow_the_content_hash_and_cover_every_worker() {
        let mut seen = [0usize; 3];
        for i in 0..300u32 {
            let h = *blake3::hash(&i.to_le_bytes()).as_bytes();
            let w = owner(&h, 3);
            assert_eq!(w, owner(&h, 3));
            seen[w as usize] += 1;
        }
        assert!(seen.iter().all(|n| *n > 60), "{seen:?}");
        assert_eq!(owner(&[7; 32], 1), 0);
    }
}
