//! The tree and quantised paths give the same top-k as the exact scan (bit-identical
//! distances, same order, ties by key) on synthetic bags.

use heatseek_query::synthetic::{synthetic_bags, BagKind};
use heatseek_query::{BagMatrix, Engine, Metric, Strategy};

fn check(bags: &BagMatrix, metric: Metric, queries: &[Vec<f32>], k: usize, exclude_every: u32) {
    let scan = Engine::build(bags.clone(), metric, Strategy::Scan);
    for strategy in [Strategy::Tree, Strategy::Quantised] {
        let e = Engine::build(bags.clone(), metric, strategy);
        for (qi, q) in queries.iter().enumerate() {
            let excl = move |row: u32| {
                exclude_every > 0 && row % exclude_every == qi as u32 % exclude_every
            };
            let want = scan.search_scan(q, k, &excl).unwrap();
            let (got, _) = e.search(q, k, &excl).unwrap();
            assert_eq!(want.len(), k.min(bags.rows()));
            assert_eq!(got, want, "{strategy:?} {metric:?} query {qi}");
        }
    }
}

fn queries_from(bags: &BagMatrix, other: &BagMatrix, n: usize) -> Vec<Vec<f32>> {
    // Half: perturbed stored bags (near neighbours exist); half: fresh bags.
    let mut out = Vec::new();
    for i in 0..n / 2 {
        let mut q = bags.row(i * 7 % bags.rows()).to_vec();
        let j = i % q.len();
        q[j] += 0.01;
        let s: f32 = q.iter().sum();
        q.iter_mut().for_each(|x| *x /= s);
        out.push(q);
    }
    for i in 0..n - n / 2 {
        out.push(other.row(i).to_vec());
    }
    out
}

#[test]
fn tree_and_quantised_equal_scan_on_100k_random_bags() {
    for kind in [BagKind::Uniform, BagKind::Clustered] {
        let bags = synthetic_bags(100_000, 48, kind, 7);
        let fresh = synthetic_bags(20, 48, kind, 99);
        let qs = queries_from(&bags, &fresh, 20);
        check(&bags, Metric::L1, &qs, 10, 0);
        check(&bags, Metric::L2, &qs[..6], 10, 0);
        check(&bags, Metric::L1, &qs[..6], 10, 3);
    }
}

#[test]
fn exact_ties_are_broken_by_key() {
    // Many identical bags with shuffled keys: every path must return the smallest keys.
    let dim = 48;
    let base = synthetic_bags(50, dim, BagKind::Uniform, 1);
    let mut data = Vec::new();
    let mut keys = Vec::new();
    for rep in 0..40u32 {
        for i in 0..50 {
            data.extend_from_slice(base.row(i));
            keys.push((rep * 7919 + i as u32 * 104_729) % 1_000_003);
        }
    }
    let bags = BagMatrix::new(dim, data, keys).unwrap();
    let qs: Vec<Vec<f32>> = (0..5).map(|i| base.row(i).to_vec()).collect();
    check(&bags, Metric::L1, &qs, 10, 0);
    check(&bags, Metric::L2, &qs, 25, 0);
}

#[test]
fn small_and_degenerate_inputs() {
    for n in [1usize, 2, 5, 63, 64, 65, 300] {
        let bags = synthetic_bags(n, 48, BagKind::Clustered, n as u64);
        let qs: Vec<Vec<f32>> = (0..3).map(|i| bags.row(i % n).to_vec()).collect();
        for k in [0usize, 1, 10, n, n + 5] {
            check(&bags, Metric::L1, &qs, k.min(n), 0);
            let e = Engine::build(bags.clone(), Metric::L1, Strategy::Tree);
            assert_eq!(e.search(&qs[0], k, &|_| false).unwrap().0.len(), k.min(n));
        }
    }
    // All-equal bags (zero variance: PCA of a constant matrix).
    let bags = BagMatrix::with_row_keys(4, [0.25f32; 4].repeat(100)).unwrap();
    check(
        &bags,
        Metric::L1,
        &[vec![0.25; 4], vec![1.0, 0.0, 0.0, 0.0]],
        7,
        0,
    );
}
