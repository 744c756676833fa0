//! End-to-end latency of one query — load, Laplacian + eigensolve, SI-HKS, bag, search —
//! for cat-reference against the index of the shared poses (31 meshes), with the stage
//! breakdown (medians over repeated runs), plus the cost of opening the index.
//!
//! Run: `cargo bench --bench query_latency` (HEATSEEK_BENCH_REPEATS=5 by default).
//! The index is built first with heatseek-ingest (all cores), saved to a temp file, and
//! opened with `Searcher::open` as the CLI does. The query itself runs on one thread.

use std::time::Instant;

use heatseek_ingest::{ingest_dir, IngestOptions};
use heatseek_query::Searcher;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let repeats: usize = std::env::var("HEATSEEK_BENCH_REPEATS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    let shared = heatseek_suite::shared_or_exit();
    let t = Instant::now();
    let (index, _) = ingest_dir(&shared.poses_dir(), &IngestOptions::default()).expect("ingest");
    let ingest_s = t.elapsed().as_secs_f64();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("poses.hsx");
    index.save(&file).unwrap();
    let t = Instant::now();
    let searcher = Searcher::open(&file).expect("open");
    let open_s = t.elapsed().as_secs_f64();
    println!(
        "index: {} shapes (ingest {ingest_s:.1} s, all cores); open + engine build {:.2} ms",
        searcher.index().shapes.len(),
        open_s * 1e3
    );
    let q = shared.pose("cat", "reference");
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let mut stages: Vec<[f64; 6]> = Vec::new();
    for _ in 0..repeats {
        let r = pool
            .install(|| searcher.search_file(&q, 10))
            .expect("query");
        assert_eq!(r.hits[0].class, "cat");
        let t = r.timings;
        stages.push([
            t.load_s,
            t.spectrum_s,
            t.sihks_s,
            t.bag_s,
            t.search_s,
            t.total_s,
        ]);
    }
    println!(
        "one query: {} ({repeats} runs, one thread), median seconds:",
        q.display()
    );
    let names = ["load", "laplacian+eigs", "SI-HKS", "bag", "search", "total"];
    let total = median(stages.iter().map(|s| s[5]).collect());
    println!("{:>16} {:>10} {:>7}", "stage", "median s", "share");
    for (i, name) in names.iter().enumerate() {
        let m = median(stages.iter().map(|s| s[i]).collect());
        println!("{name:>16} {m:>10.6} {:>6.1}%", 100.0 * m / total);
    }
}
