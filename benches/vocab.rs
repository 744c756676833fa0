//! Vocabulary training (k-means, V = 48) on the descriptors ingest trains on: SI-HKS of
//! the 31 shared poses (standardised, as the index trains it) and their local signature,
//! every third valid row (71.6k rows each; ingest's area-weighted sample takes 100k). The plain scan of every word in every
//! Lloyd iteration (`Assignment::Scan`, the reference) against Hamerly's bounds
//! (`Assignment::Bounded`, the default), interleaved, same data, same thread pool; the
//! two vocabularies are checked to be equal.
//!
//! Run: `cargo bench --bench vocab` (`RAYON_NUM_THREADS` sets the threads; `--repeat N`,
//! default 5).

use std::time::Instant;

use heatseek_index::vocab::standardising_scale;
use heatseek_index::{describe_mesh, Assignment, IndexParams, Vocabulary};
use rayon::prelude::*;

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Every `step`-th valid row of `all`, the smallest step giving at most `cap` rows.
fn rows(all: &[heatseek_descriptor::Descriptors], cap: usize) -> (Vec<f32>, usize) {
    let dim = all[0].dim;
    let total: usize = all
        .iter()
        .map(|d| d.valid.iter().filter(|v| **v).count())
        .sum();
    let step = total.div_ceil(cap).max(1);
    let mut out = Vec::new();
    let mut i = 0usize;
    for d in all {
        for v in (0..d.len()).filter(|&v| d.valid[v]) {
            if i.is_multiple_of(step) {
                out.extend_from_slice(d.row(v));
            }
            i += 1;
        }
    }
    (out, dim)
}

fn main() {
    let mut repeat = 5usize;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        if a == "--repeat" {
            repeat = args.next().and_then(|s| s.parse().ok()).unwrap_or(5);
        }
    }
    let params = IndexParams::default();
    let data = heatseek_suite::shared_or_exit();
    let poses = data.poses();
    eprintln!("describing {} shared poses ...", poses.len());
    let described: Vec<_> = poses
        .par_iter()
        .map(|p| {
            let (m, _) = heatseek_mesh::load(p).unwrap_or_else(|e| panic!("{e}"));
            describe_mesh(&m, &params.descriptor).unwrap_or_else(|e| panic!("{e}"))
        })
        .collect();
    let sihks: Vec<_> = described.iter().map(|d| d.descriptors.clone()).collect();
    let local: Vec<_> = described
        .iter()
        .filter_map(|d| d.local.as_ref().map(|l| l.whole.clone()))
        .collect();
    let mut sets = Vec::new();
    {
        let (r, dim) = rows(&sihks, params.sample_cap);
        let n = r.len() / dim;
        let scale = standardising_scale(&r, dim, &vec![1.0; n]);
        let scaled: Vec<f32> = r
            .chunks_exact(dim)
            .flat_map(|x| x.iter().zip(&scale).map(|(a, c)| a * c))
            .collect();
        sets.push(("SI-HKS (standardised)", scaled, dim));
    }
    if !local.is_empty() {
        let (r, dim) = rows(&local, params.sample_cap);
        sets.push(("local signature", r, dim));
    }
    println!(
        "vocabulary training, V = {}, rayon threads {}, median of {repeat}",
        params.vocab_size,
        rayon::current_num_threads()
    );
    println!("| samples | rows | dim | iterations | scan s | bounded s | speed-up | same words |");
    println!("|---|---:|---:|---:|---:|---:|---:|---|");
    for (name, r, dim) in &sets {
        let n = r.len() / dim;
        let w = vec![1.0; n];
        let (mut ts, mut tb) = (Vec::new(), Vec::new());
        let mut same = true;
        let mut iterations = 0;
        // One timed training with the given assignment step.
        let timed = |a: Assignment, times: &mut Vec<f64>| {
            let t = Instant::now();
            let voc = Vocabulary::train_with(r, *dim, &w, params.vocab_size, params.seed, a)
                .expect("train");
            times.push(t.elapsed().as_secs_f64());
            voc
        };
        for _ in 0..repeat.max(1) {
            let a = timed(Assignment::Scan, &mut ts);
            let b = timed(Assignment::Bounded, &mut tb);
            same &= a == b;
            iterations = a.iterations;
        }
        let (s, b) = (median(&mut ts), median(&mut tb));
        println!(
            "| {name} | {n} | {dim} | {iterations} | {s:.3} | {b:.3} | {:.1}x | {} |",
            s / b,
            if same { "yes" } else { "NO" }
        );
        assert!(
            same,
            "{name}: the bounded training gave other words than the scan"
        );
    }
}
