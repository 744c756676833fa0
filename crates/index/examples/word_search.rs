//! Nearest-word search: kiddo tree vs exact scan, V words in D dimensions, 100k queries
//! (the k-means assignment and σ workload). Prints a table; run with
//! `cargo run --release -p heatseek-index --example word_search`.
use heatseek_index::vocab::WordSearch;
use rand::{Rng, SeedableRng};
use std::time::Instant;

fn main() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    println!("| V | dim | tree ms | scan ms | scan/tree |");
    println!("|---|---|---|---|---|");
    for (v, dim) in [(48usize, 6usize), (128, 6), (512, 6), (48, 12), (512, 12)] {
        let words: Vec<f32> = (0..v * dim).map(|_| rng.random::<f32>()).collect();
        let q: Vec<f32> = (0..100_000 * dim).map(|_| rng.random::<f32>()).collect();
        let mut times = Vec::new();
        for tree in [true, false] {
            let s = WordSearch::with_tree(&words, dim, tree);
            assert_eq!(s.is_tree, tree);
            let mut best = f64::INFINITY;
            let mut check = 0usize;
            for _ in 0..3 {
                let t = Instant::now();
                for x in q.chunks_exact(dim) {
                    check = check.wrapping_add(s.nearest(x).0);
                }
                best = best.min(t.elapsed().as_secs_f64() * 1e3);
            }
            std::hint::black_box(check);
            times.push(best);
        }
        println!(
            "| {v} | {dim} | {:.1} | {:.1} | {:.2} |",
            times[0],
            times[1],
            times[1] / times[0]
        );
    }
}
