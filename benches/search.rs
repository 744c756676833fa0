//! Search alone (bag given): synthetic bag matrices of 10k, 100k and 1M bags, k = 10,
//! every exact strategy of `heatseek_query::engine` in one run: the f32 scan (reference),
//! the kiddo tree over a PCA projection (branch and bound) and the u8-quantised
//! filter-and-refine. Every answer is checked against the scan (same hits, same bits).
//!
//! Run: `cargo bench --bench search` (one core: the search is single-threaded).
//! Env: HEATSEEK_BENCH_SIZES=10000,100000 to pick sizes; HEATSEEK_BENCH_QUERIES=200;
//! HEATSEEK_BENCH_DISTANCE=hellinger searches as a Hellinger index does (L2 between the
//! square roots of the bags and queries; default l1).

use std::time::Instant;

use heatseek_query::synthetic::{synthetic_bags, BagKind};
use heatseek_query::{BagMatrix, Engine, Metric, Strategy};

fn queries(bags: &BagMatrix, kind: BagKind, n: usize) -> Vec<Vec<f32>> {
    // Half perturbed copies of stored bags (a query from the library's own families),
    // half fresh bags from the same generator.
    let fresh = synthetic_bags(n, bags.dim(), kind, 0xfeed);
    (0..n)
        .map(|i| {
            if i % 2 == 0 {
                let mut q = bags.row((i * 7919) % bags.rows()).to_vec();
                let j = i % q.len();
                q[j] += 0.01;
                let s: f32 = q.iter().sum();
                q.iter_mut().for_each(|x| *x /= s);
                q
            } else {
                fresh.row(i).to_vec()
            }
        })
        .collect()
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let sizes: Vec<usize> = std::env::var("HEATSEEK_BENCH_SIZES")
        .ok()
        .map(|s| s.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![10_000, 100_000, 1_000_000]);
    let nq: usize = std::env::var("HEATSEEK_BENCH_QUERIES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(200);
    let k = 10;
    let hellinger = std::env::var("HEATSEEK_BENCH_DISTANCE").is_ok_and(|d| d == "hellinger");
    let metric = if hellinger { Metric::L2 } else { Metric::L1 };
    let what = if hellinger {
        "Hellinger (L2 over square roots)"
    } else {
        "L1"
    };
    println!("search alone, V = 48, k = {k}, {what}, {nq} queries per row, one thread");
    println!(
        "{:>9} {:>9} {:>10} {:>10} {:>11} {:>11} {:>10} {:>12}",
        "bags",
        "family",
        "strategy",
        "build ms",
        "median ms",
        "mean ms",
        "queries/s",
        "exact evals"
    );
    println!(
        "(build = structures the strategy needs, from the bag matrix; exact evals = f32 distances per query)"
    );
    for &n in &sizes {
        for kind in [BagKind::Clustered, BagKind::Uniform] {
            let bags = synthetic_bags(n, 48, kind, 42);
            let mut qs = queries(&bags, kind, nq);
            let bags = if hellinger {
                let roots = |v: &[f32]| v.iter().map(|x| x.sqrt()).collect::<Vec<f32>>();
                qs = qs.iter().map(|q| roots(q)).collect();
                let data: Vec<f32> = (0..bags.rows()).flat_map(|i| roots(bags.row(i))).collect();
                let keys = (0..bags.rows()).map(|i| bags.key(i)).collect();
                BagMatrix::new(bags.dim(), data, keys).expect("same shape")
            } else {
                bags
            };
            let mut reference: Vec<Vec<heatseek_query::Neighbour>> = Vec::new();
            for strategy in [Strategy::Scan, Strategy::Tree, Strategy::Quantised] {
                let t = Instant::now();
                let engine = Engine::build(bags.clone(), metric, strategy);
                let build_ms = t.elapsed().as_secs_f64() * 1e3;
                // The tree prunes nothing in 48-d L1 (see the table) and then costs more
                // than a scan: fewer queries for it at 1M keep the run short.
                let this_nq = if strategy == Strategy::Tree && n >= 1_000_000 {
                    nq.min(10)
                } else {
                    nq
                };
                let mut times = Vec::with_capacity(this_nq);
                let mut evals = 0usize;
                let total = Instant::now();
                for (i, q) in qs.iter().take(this_nq).enumerate() {
                    let t = Instant::now();
                    let (hits, stats) = engine.search(q, k, &|_| false).expect("valid query");
                    times.push(t.elapsed().as_secs_f64() * 1e3);
                    evals += stats.exact_evaluations;
                    if strategy == Strategy::Scan {
                        reference.push(hits);
                    } else {
                        assert_eq!(hits, reference[i], "{strategy:?} differs from the scan");
                    }
                }
                let total_s = total.elapsed().as_secs_f64();
                let mean = times.iter().sum::<f64>() / times.len() as f64;
                println!(
                    "{:>9} {:>9} {:>10} {:>10.1} {:>11.3} {:>11.3} {:>10.0} {:>12.0}",
                    n,
                    format!("{kind:?}"),
                    format!("{strategy:?}"),
                    build_ms,
                    median(&mut times),
                    mean,
                    this_nq as f64 / total_s,
                    evals as f64 / this_nq as f64
                );
            }
        }
    }
}
