//! Load benchmark of `heatseek serve`: 32 concurrent clients on loopback send a fixed
//! number of requests mixing queries (the bundled queries/) and browsing (library, shape
//! pages, metadata, meshes, thumbnails) to a server on the bundled library (index/, 36
//! shapes). Prints p50/p99 latency per kind, throughput, the status counts (anything but
//! 200 and the queue's 503 is an error and fails the run) and the process's peak memory;
//! compares the query latency through HTTP with the direct library call in the same run.
//!
//!     cargo bench -p heatseek-serve --bench serve_load [-- --requests N --clients C --workers W]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use heatseek_ingest::{ingest_dir, IngestOptions};
use heatseek_serve::client::{get, multipart, request};
use heatseek_serve::{start, Config};

/// (request kind, status, seconds).
type Sample = (&'static str, u16, f64);

fn arg(name: &str, default: usize) -> usize {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn peak_rss_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<f64>().ok())
        })
        .map(|kb| kb / 1024.0)
        .unwrap_or(f64::NAN)
}

fn pct(v: &mut [f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let i = ((v.len() as f64 - 1.0) * p).round() as usize;
    v[i]
}

fn main() {
    let requests = arg("--requests", 960);
    let clients = arg("--clients", 32);
    let workers = arg("--workers", 2);
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let work = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/serve-bench");
    let _ = std::fs::remove_dir_all(&work);
    std::fs::create_dir_all(&work).unwrap();
    let t0 = Instant::now();
    let (index, _) = ingest_dir(
        &repo.join("index"),
        &IngestOptions {
            jobs: workers,
            ..Default::default()
        },
    )
    .unwrap();
    let lib = work.join("library.hsx");
    index.save(&lib).unwrap();
    eprintln!(
        "indexed index/ ({} shapes) in {:.1} s",
        index.shapes.len(),
        t0.elapsed().as_secs_f64()
    );
    let ids: Vec<u32> = index.shapes.iter().map(|s| s.id).collect();
    let classes: Vec<String> = index.class_counts().into_iter().map(|(c, _)| c).collect();

    let mut queries: Vec<PathBuf> = Vec::new();
    for e in std::fs::read_dir(repo.join("queries")).unwrap() {
        let d = e.unwrap().path();
        if d.is_dir() {
            for f in std::fs::read_dir(&d).unwrap() {
                queries.push(f.unwrap().path());
            }
        }
    }
    queries.sort();
    let bodies: Vec<(String, Vec<u8>)> = queries
        .iter()
        .map(|q| {
            let name = q.file_name().unwrap().to_str().unwrap();
            multipart("mesh", name, &std::fs::read(q).unwrap())
        })
        .collect();

    // Baseline in the same run: the library call the service makes, one at a time.
    let searcher = heatseek_query::Searcher::open(&lib).unwrap();
    let mut direct: Vec<f64> = queries
        .iter()
        .map(|q| {
            let t = Instant::now();
            searcher.search_file(q, 10).unwrap();
            t.elapsed().as_secs_f64()
        })
        .collect();
    drop(searcher);

    // Two runs: a queue with room for every client (no 503 expected), then the default
    // (4 per worker), where the excess queries get the intended 503.
    let mut errors = 0;
    for queue in [clients, 4 * workers] {
        errors += load(
            &lib,
            &repo,
            &work,
            requests,
            clients,
            workers,
            queue,
            bodies.clone(),
            ids.clone(),
            classes.clone(),
        );
        println!();
    }
    println!(
        "query baseline in the same run: direct library call (one at a time) p50 {:.1} ms",
        pct(&mut direct, 0.5) * 1e3
    );
    println!(
        "peak RSS {:.0} MiB over both runs (server + clients + the index build, one process)",
        peak_rss_mib()
    );
    if errors > 0 {
        eprintln!("error: {errors} requests failed with a status other than 200 or 503");
        std::process::exit(1);
    }
}

#[allow(clippy::too_many_arguments)]
fn load(
    lib: &Path,
    repo: &Path,
    work: &Path,
    requests: usize,
    clients: usize,
    workers: usize,
    queue: usize,
    bodies: Vec<(String, Vec<u8>)>,
    ids: Vec<u32>,
    classes: Vec<String>,
) -> usize {
    let mut c = Config::new(lib);
    c.addr = "127.0.0.1:0".parse().unwrap();
    c.meshes = Some(repo.join("index"));
    c.thumbnails = Some(work.join(format!("thumbs-{queue}")));
    c.workers = workers;
    c.queue = queue;
    c.reload_every = Duration::ZERO;
    let server = start(c).unwrap();
    let addr = server.addr;
    // Warm-up: one request of each browsing kind.
    assert_eq!(get(addr, "/api/library").unwrap().status, 200);

    let next = Arc::new(AtomicUsize::new(0));
    let samples: Arc<Mutex<Vec<Sample>>> = Arc::new(Mutex::new(Vec::new()));
    let bodies = Arc::new(bodies);
    let (ids, classes) = (Arc::new(ids), Arc::new(classes));
    let t_load = Instant::now();
    let threads: Vec<_> = (0..clients)
        .map(|_| {
            let (next, samples, bodies, ids, classes) = (
                next.clone(),
                samples.clone(),
                bodies.clone(),
                ids.clone(),
                classes.clone(),
            );
            std::thread::spawn(move || loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                if i >= requests {
                    break;
                }
                let id = ids[(i * 7) % ids.len()];
                let t = Instant::now();
                // 1 in 8 requests is a query; the rest browse, as a person on the page would.
                let (kind, r) = match i % 8 {
                    0 => {
                        let (ct, b) = &bodies[(i / 8) % bodies.len()];
                        (
                            "query",
                            request(addr, "POST", "/api/query?k=10", &[("Content-Type", ct)], b),
                        )
                    }
                    1 => ("library", get(addr, "/api/library")),
                    2 => (
                        "shapes page",
                        get(
                            addr,
                            &format!("/api/shapes?class={}", classes[i % classes.len()]),
                        ),
                    ),
                    3 | 4 => (
                        "thumbnail",
                        get(addr, &format!("/api/shapes/{id}/thumbnail.png")),
                    ),
                    5 => ("shape mesh", get(addr, &format!("/api/shapes/{id}/mesh"))),
                    6 => ("shape", get(addr, &format!("/api/shapes/{id}"))),
                    _ => ("healthz", get(addr, "/healthz")),
                };
                let status = r.map(|r| r.status).unwrap_or(0);
                samples
                    .lock()
                    .unwrap()
                    .push((kind, status, t.elapsed().as_secs_f64()));
            })
        })
        .collect();
    for t in threads {
        t.join().unwrap();
    }
    let wall = t_load.elapsed().as_secs_f64();
    let metrics = get(addr, "/metrics").unwrap().text();
    server.stop().unwrap();

    let samples = samples.lock().unwrap();
    let mut by_kind: BTreeMap<&str, (Vec<f64>, BTreeMap<u16, usize>)> = BTreeMap::new();
    for &(k, st, s) in samples.iter() {
        let e = by_kind.entry(k).or_default();
        *e.1.entry(st).or_default() += 1;
        if st == 200 {
            e.0.push(s);
        }
    }
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!(
        "serve_load: {requests} requests, {clients} clients, {workers} workers, queue {}; load average {}",
        queue,
        load.split_whitespace().take(3).collect::<Vec<_>>().join(" ")
    );
    println!();
    println!("| request | n | 200 | 503 | errors | p50 ms | p99 ms |");
    println!("|---|---:|---:|---:|---:|---:|---:|");
    let mut errors = 0;
    let mut refused = 0;
    for (k, (lat, st)) in by_kind.iter_mut() {
        let n: usize = st.values().sum();
        let ok = st.get(&200).copied().unwrap_or(0);
        let busy = st.get(&503).copied().unwrap_or(0);
        let err = n - ok - busy;
        errors += err;
        refused += busy;
        println!(
            "| {k} | {n} | {ok} | {busy} | {err} | {:.1} | {:.1} |",
            pct(lat, 0.5) * 1e3,
            pct(lat, 0.99) * 1e3
        );
    }
    println!();
    println!(
        "throughput {:.0} requests/s ({:.2} s wall); {refused} refused with 503 (queue full), {errors} errors; peak RSS {:.0} MiB (server + clients, one process)",
        requests as f64 / wall,
        wall,
        peak_rss_mib()
    );
    let refused_metric = metrics
        .lines()
        .find(|l| l.starts_with("heatseek_refused_total{reason=\"busy\"}"))
        .unwrap_or("");
    println!("server's own count: {refused_metric}");
    errors
}
