//! The dataflow: one timely input of `(destination worker, Msg)` records, exchanged by
//! destination and collected per round (the timestamp) into each worker's inbox. Every
//! worker walks the same rounds; a round ends when the input frontier of every worker has
//! passed it, so its inbox then holds every message of the round, whatever the order they
//! arrived in. Worker 0 sorts what it gathers by file or shape id, which is what makes
//! the result independent of the partition.
//!
//! | round | sent by | to | what |
//! |---|---|---|---|
//! | 0 | every worker | 0 | pass 0 of its files (file i goes to worker i mod peers) |
//! | 1 | 0 | all | the τ window; to each worker, its files that pass 0 kept and their shape ids (rank among all kept files) |
//! | 2 | every worker | 0 | pass 1 of its shapes (without descriptors) and its sample rows |
//! | 3 | 0 | all | the vocabularies (or why the run ends) |
//! | 4 | every worker | 0 | pass 2: the bags of its shapes |
//! | 5 | 0 | all | whether the index was written |

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::rc::Rc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::sync::Arc;
use std::time::{Duration, Instant};

use heatseek_descriptor::TauWindow;
use heatseek_index::{Index, Skipped};
use heatseek_ingest::{
    bag_shapes, describe_shapes, finish_index, library_window, scan_files, split_described,
    train_vocabularies, Bags, Done, FileEntry, IngestError, IngestOptions, IngestSummary, Sample,
    SampleRows, Scanned,
};
use serde::{Deserialize, Serialize};
use timely::dataflow::channels::pact::Pipeline;
use timely::dataflow::operators::generic::operator::Operator;
use timely::dataflow::operators::{Exchange, Input, Probe};
use timely::dataflow::{InputHandleVec, ProbeHandle};
use timely::worker::Worker;

use crate::watch::Watch;
use crate::{ClusterError, PassReport, WorkerReport};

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
    /// Round 1: the window and its source, and the receiver's files that pass 0 kept with
    /// their shape ids (position among all kept files), ascending.
    Plan(TauWindow, String, Vec<(u32, u32)>),
    /// Round 2: pass 1 of shape `.0` (descriptors left out).
    Described(u32, Result<Done, String>),
    /// Round 2: a worker's sample.
    Sample(SampleRows),
    /// Round 3: the index so far (parameters and words), or why the run ends.
    Words(Result<Index, Abort>),
    /// Round 4: pass 2 of shape `.0`.
    Bag(u32, Bags),
    /// Round 5: whether the index was written.
    Outcome(Result<(), Abort>),
    /// During pass 1, about once a second: worker `.0` has described `.1` of its `.2`
    /// shapes (to worker 0, for the progress lines).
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
}

type Inbox = Rc<RefCell<BTreeMap<u32, Vec<Msg>>>>;

struct Rounds<'w> {
    worker: &'w mut Worker,
    input: InputHandleVec<u64, (u32, Msg)>,
    probe: ProbeHandle<u64>,
    inbox: Inbox,
    round: u32,
    /// Progress messages sent in this round (each advances the time within the round).
    tick: u32,
    watch: Arc<Watch>,
}

/// The first timestamp of a round: rounds are the high 32 bits, so that progress messages
/// can move the time within a round (which is what delivers them at once).
fn round_start(round: u32) -> u64 {
    u64::from(round) << 32
}

impl Rounds<'_> {
    /// Sends `out` in the current round, waits for the round to end everywhere, and
    /// returns what this worker received in it.
    fn exchange(&mut self, out: Vec<(u32, Msg)>) -> Result<Vec<Msg>, ClusterError> {
        for m in out {
            self.input.send(m);
        }
        self.round += 1;
        self.tick = 0;
        self.input.advance_to(round_start(self.round));
        while self.probe.less_than(self.input.time()) {
            if self.watch.is_lost() {
                return Err(ClusterError::Lost(self.watch.lost().map(|l| l.0)));
            }
            self.worker.step_or_park(Some(Duration::from_millis(50)));
        }
        Ok(self
            .inbox
            .borrow_mut()
            .remove(&(self.round - 1))
            .unwrap_or_default())
    }

    /// Runs `work` (which counts what it has done in its argument) on a helper thread
    /// while this thread keeps the dataflow going and tells worker 0 how far it is, about
    /// once a second; worker 0 prints the cluster's progress every few seconds when
    /// `report` is set.
    fn with_progress<R: Send>(
        &mut self,
        total: usize,
        report: bool,
        workers: usize,
        work: impl FnOnce(&AtomicUsize) -> R + Send,
    ) -> Result<R, ClusterError> {
        let me = self.worker.index() as u32;
        let done = AtomicUsize::new(0);
        let started = Instant::now();
        std::thread::scope(|sc| {
            let h = sc.spawn(|| work(&done));
            let mut sent = Instant::now();
            let mut printed = Instant::now();
            while !h.is_finished() {
                self.worker.step_or_park(Some(Duration::from_millis(50)));
                if sent.elapsed() >= Duration::from_secs(1) {
                    let d = done.load(Ordering::Relaxed) as u32;
                    self.input.send((0, Msg::Progress(me, d, total as u32)));
                    // A later time in the same round: sends the message now.
                    self.tick += 1;
                    self.input
                        .advance_to(round_start(self.round) | u64::from(self.tick));
                    sent = Instant::now();
                }
                if me == 0 && report && printed.elapsed() >= Duration::from_secs(5) {
                    printed = Instant::now();
                    let line = self.progress_line(workers, started);
                    eprintln!("cluster: pass 1: {line}");
                }
            }
            h.join()
                .map_err(|_| ClusterError::Failed("a pass thread panicked".into()))
        })
    }

    /// "37/120 shapes after 12 s (process 0: 12/40, …)" from each worker's latest report.
    fn progress_line(&self, workers: usize, started: Instant) -> String {
        let inbox = self.inbox.borrow();
        let mut latest: BTreeMap<u32, (u32, u32)> = BTreeMap::new();
        for m in inbox.get(&self.round).into_iter().flatten() {
            if let Msg::Progress(w, d, t) = m {
                let e = latest.entry(*w).or_insert((0, *t));
                e.0 = e.0.max(*d);
            }
        }
        let mut per: BTreeMap<usize, (u32, u32)> = BTreeMap::new();
        for (w, (d, t)) in latest {
            let e = per.entry(w as usize / workers.max(1)).or_default();
            e.0 += d;
            e.1 += t;
        }
        let (d, t) = per.values().fold((0, 0), |a, x| (a.0 + x.0, a.1 + x.1));
        let parts: Vec<String> = per
            .iter()
            .map(|(p, (d, t))| format!("process {p}: {d}/{t}"))
            .collect();
        format!(
            "{d}/{t} shapes after {:.0} s ({})",
            started.elapsed().as_secs_f64(),
            parts.join(", ")
        )
    }

    fn peers(&self) -> u32 {
        self.worker.peers() as u32
    }

    fn to_all(&self, m: Msg) -> Vec<(u32, Msg)> {
        (0..self.peers()).map(|w| (w, m.clone())).collect()
    }
}

fn cancelled(watch: &Watch) -> ClusterError {
    ClusterError::Lost(watch.lost().map(|l| l.0))
}

/// Runs one worker's part of the index. Worker 0 gathers, trains, asks the caller to
/// write, and returns the summary; every worker returns what it did.
pub fn run(worker: &mut Worker, job: &Job) -> Result<WorkerReport, ClusterError> {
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
        watch: job.watch.clone(),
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

    // Round 0: pass 0 of my files.
    let mine: Vec<u32> = (0..job.files.len() as u32)
        .filter(|i| i % peers == me)
        .collect();
    let my_files: Vec<FileEntry> = mine
        .iter()
        .map(|&i| job.files[i as usize].clone())
        .collect();
    let scanned = pool.install(|| scan_files(&my_files, &params, &opts));
    if opts.cancelled() {
        return Err(cancelled(&job.watch));
    }
    let mut my_scanned: Vec<(u32, Scanned)> = Vec::new();
    let mut out = Vec::new();
    for (&i, s) in mine.iter().zip(scanned) {
        if let Ok(s) = &s {
            my_scanned.push((i, s.clone()));
        }
        out.push((0, Msg::Scanned(i, s)));
    }
    report.files = mine.len();
    let got = r.exchange(out)?;

    // Worker 0: the library's shapes in file order, and the window.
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
        let mut kept = Vec::new();
        for (i, s) in rows {
            match s {
                Ok(s) => {
                    kept.push(i);
                    all_scanned.push(s);
                }
                Err(k) => skipped.push(k),
            }
        }
        summary.timings.scan_s = t0.elapsed().as_secs_f64();
        let (window, source) = library_window(&all_scanned, &params, opts.tau);
        say(&format!(
            "pass 0: {} file(s) read on {peers} worker(s) in {:.1} s, {} kept; τ window {}..{}",
            job.files.len(),
            summary.timings.scan_s,
            kept.len(),
            window.min,
            window.max
        ));
        let mut per: Vec<Vec<(u32, u32)>> = vec![Vec::new(); peers as usize];
        for (id, &file) in kept.iter().enumerate() {
            per[(file % peers) as usize].push((file, id as u32));
        }
        out = per
            .into_iter()
            .enumerate()
            .map(|(w, ids)| (w as u32, Msg::Plan(window, source.into(), ids)))
            .collect();
    }
    let got = r.exchange(out)?;

    // Round 2: pass 1 of my shapes, with their library-wide ids.
    let Some(Msg::Plan(window, source, kept)) = got.into_iter().next() else {
        return Err(ClusterError::Failed(
            "round 1: no plan from worker 0".into(),
        ));
    };
    params.descriptor.sihks.window = window;
    summary.window = Some(window);
    summary.window_source = source;
    let ids: Vec<u32> = my_scanned
        .iter()
        .map(|(i, _)| kept.binary_search_by_key(i, |x| x.0).map(|p| kept[p].1))
        .collect::<Result<_, _>>()
        .map_err(|_| ClusterError::Failed("round 1: a kept file is missing".into()))?;
    if kept.len() != ids.len() {
        return Err(ClusterError::Failed(format!(
            "round 1: worker 0 lists {} kept file(s) for worker {me}, which kept {}",
            kept.len(),
            ids.len()
        )));
    }
    drop(kept);
    let local: Vec<Scanned> = my_scanned.into_iter().map(|x| x.1).collect();
    let t1 = Instant::now();
    let sample = Sample::new(params.sample_cap);
    // In steps of one shape per thread, so that the progress counts shapes; the result
    // does not depend on the steps (each shape's descriptors depend on the shape only, and
    // the sample on the set of shapes offered).
    let step = job.threads_per_worker.max(1);
    let done = r.with_progress(local.len(), job.report, job.workers, |count| {
        let mut out = Vec::with_capacity(local.len());
        for (chunk, chunk_ids) in local.chunks(step).zip(ids.chunks(step)) {
            out.extend(pool.install(|| {
                describe_shapes(chunk, Some(chunk_ids), &params, &opts, Some(&sample), None)
            }));
            count.fetch_add(chunk.len(), Ordering::Relaxed);
        }
        out
    })?;
    if opts.cancelled() {
        return Err(cancelled(&job.watch));
    }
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
    out.push((0, Msg::Sample(sample.into_rows())));
    report.passes.push(PassReport {
        pass: 1,
        seconds: t1.elapsed().as_secs_f64(),
    });
    let got = r.exchange(out)?;

    // Worker 0: the sample of the whole library, the words.
    let mut all_good: Vec<(usize, Done)> = Vec::new();
    let mut out = Vec::new();
    if me == 0 {
        summary.timings.describe_s = t1.elapsed().as_secs_f64();
        let all = Sample::new(params.sample_cap);
        let mut described: Vec<(u32, Result<Done, String>)> = Vec::new();
        for m in got {
            match m {
                Msg::Described(id, d) => described.push((id, d)),
                Msg::Sample(rows) => all.add(rows),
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
        let t2 = Instant::now();
        let words = split_described(&all_scanned, done, std::mem::take(&mut skipped))
            .and_then(|(good, sk)| {
                all_good = good;
                skipped = sk;
                train_vocabularies(params.clone(), all, &mut summary)
            })
            .map_err(Abort::from_ingest);
        summary.timings.vocabulary_s = t2.elapsed().as_secs_f64();
        out = r.to_all(Msg::Words(words));
    }
    let got = r.exchange(out)?;

    // Round 4: pass 2 of my shapes.
    let index = match got.into_iter().next() {
        Some(Msg::Words(Ok(index))) => index,
        Some(Msg::Words(Err(a))) => return Err(a.into_error()),
        _ => {
            return Err(ClusterError::Failed(
                "round 3: no words from worker 0".into(),
            ))
        }
    };
    let t3 = Instant::now();
    let bags = pool.install(|| bag_shapes(&index, &local, &mut my_good, &opts, None));
    if opts.cancelled() {
        return Err(cancelled(&job.watch));
    }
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
        let outcome = finish_index(index, &all_scanned, all_good, bags, skipped, &mut summary)
            .map_err(Abort::from_ingest)
            .and_then(|index| {
                summary.timings.bags_s = t3.elapsed().as_secs_f64();
                summary.timings.total_s = t0.elapsed().as_secs_f64();
                say(&format!(
                    "pass 2: {} bag(s) in {:.1} s; writing the index",
                    index.shapes.len(),
                    summary.timings.bags_s
                ));
                let (tx, rx) = mpsc::channel();
                job.commit
                    .send(CommitRequest {
                        index,
                        summary: summary.clone(),
                        reply: tx,
                    })
                    .map_err(|_| Abort::Failed("the caller is gone".into()))?;
                rx.recv()
                    .map_err(|_| Abort::Failed("the caller did not answer".into()))?
                    .map_err(Abort::Failed)
            });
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
