//! Search time of the part-aware searcher (bag given), with query expansion (the default) and
//! without: a synthetic library of N shapes
//! (V = 48, k = 10, the index's default distance, quantised engine) without parts, with parts (a share of the
//! shapes has 2 part bags), and with 4 disc and 4 plane views per shape, as a default index
//! (HEATSEEK_PARTS_VIEWS=4,4+4,8: other counts, disc or disc+plane, each its own library);
//! queries without and with 2 parts, and open one-part queries (which also search the
//! views, disc and plane). One thread.
//! With HEATSEEK_PARTS_LOCAL=1 every shape and query also has local bags, as in a default
//! index: a query in pieces is then ranked by the rule for pieces, which also meets the
//! disc views part by part (`heatseek_index::pieces_through_views`).
//!
//! Run: `cargo run --release -p heatseek-query --example part_search`
//! Env: HEATSEEK_PARTS_N=1000000, HEATSEEK_PARTS_SHARE=0.2, HEATSEEK_PARTS_QUERIES=100;
//! HEATSEEK_PARTS_KIND=open (or pieces, or closed) measures that kind of query alone,
//! expanded, on the libraries with views: for profiling one path.

use std::time::Instant;

use heatseek_index::{Expansion, Index, IndexParams, LocalBags, PartBag, ShapeBags, ShapeRecord};
use heatseek_query::synthetic::{synthetic_bags, synthetic_index, BagKind};
use heatseek_query::{Exclusion, SearchOptions, Searcher};

fn env<T: std::str::FromStr>(k: &str, d: T) -> T {
    std::env::var(k)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(d)
}

fn library(n: usize, share: f64, (views, planes): (usize, usize), local: bool) -> Index {
    let params = IndexParams::default();
    let v = params.vocab_size;
    let bags = synthetic_bags(n, v, BagKind::Clustered, 5);
    let every = if share > 0.0 {
        (1.0 / share).round() as usize
    } else {
        usize::MAX
    };
    let shapes: Vec<ShapeRecord> = (0..n)
        .map(|i| ShapeRecord {
            id: i as u32,
            path: format!("c/{i}"),
            class: String::new(),
            vertices: 0,
            faces: 0,
            components: 1,
            bag: bags.row(i).to_vec(),
            parts: if i % every == 0 {
                [(i * 7 + 1) % n, (i * 13 + 2) % n]
                    .iter()
                    .map(|&j| PartBag {
                        area_fraction: 0.5,
                        bag: bags.row(j).to_vec(),
                    })
                    .collect()
            } else {
                Vec::new()
            },
            local: local.then(|| LocalBags {
                bag: bags.row((i * 11 + 3) % n).to_vec(),
                parts: Vec::new(),
            }),
            band: (0.0, 1.0),
            fits_window: true,
            content_hash: String::new(),
            views: (0..views)
                .map(|j| bags.row((i * 31 + 17 * j + 5) % n).to_vec())
                .collect(),
            plane_views: (0..planes)
                .map(|j| bags.row((i * 37 + 19 * j + 7) % n).to_vec())
                .collect(),
            open_boundary: 0.0,
        })
        .collect();
    let mut index = synthetic_index(params, shapes);
    if local {
        index.local_vocabulary = Some(index.vocabulary.clone());
    }
    index
}

fn main() {
    let n: usize = env("HEATSEEK_PARTS_N", 1_000_000);
    let share: f64 = env("HEATSEEK_PARTS_SHARE", 0.2);
    let nq: usize = env("HEATSEEK_PARTS_QUERIES", 100);
    let local = env("HEATSEEK_PARTS_LOCAL", 0u8) == 1;
    let only: String = env("HEATSEEK_PARTS_KIND", String::new());
    let qs = synthetic_bags(3 * nq, 48, BagKind::Clustered, 0xfeed);
    let d = IndexParams::default().distance.name();
    println!(
        "{n} shapes, V = 48, k = 10, {d}, quantised, {nq} queries, one thread, local bags {local}"
    );
    // View counts to measure, comma-separated: D disc views, or D+P disc and plane views
    // (the index's default is 4+4).
    let view_counts: Vec<(usize, usize)> = std::env::var("HEATSEEK_PARTS_VIEWS")
        .unwrap_or_else(|_| "4+4".into())
        .split(',')
        .filter_map(|v| {
            let mut it = v.trim().splitn(2, '+');
            let d = it.next()?.parse().ok()?;
            let p = it.next().map_or(Some(0), |p| p.parse().ok())?;
            Some((d, p))
        })
        .collect();
    let mut configs = vec![
        ("no parts".to_string(), 0.0, (0, 0)),
        ("with parts".into(), share, (0, 0)),
    ];
    if !only.is_empty() {
        configs.clear();
    }
    for &(v, p) in &view_counts {
        configs.push((format!("{v} disc + {p} plane views"), 0.0, (v, p)));
    }
    for (label, sh, views) in configs {
        let t = Instant::now();
        let lib = library(n, sh, views, local);
        let s = Searcher::new(lib.clone()).expect("searcher");
        let build = t.elapsed().as_secs_f64();
        // The same library ranked by the plain shape distance (no query expansion).
        let plain = SearchOptions {
            expansion: Expansion::OFF,
            ..SearchOptions::default()
        };
        let p = Searcher::with_options(lib, plain).expect("searcher");
        for (how, s) in [("expanded", &s), ("plain", &p)] {
            for (qparts, open) in [(0usize, false), (2, false), (0, true)] {
                let kind = match (qparts, open) {
                    (0, true) => "open",
                    (0, false) => "closed",
                    _ => "pieces",
                };
                let skipped = !only.is_empty() && (only != kind || how == "plain");
                if open && views.0 + views.1 == 0 || skipped {
                    continue;
                }
                let mut times = Vec::with_capacity(nq);
                for i in 0..nq {
                    let query_local = LocalBags {
                        bag: qs.row((i + 1) % nq).to_vec(),
                        parts: Vec::new(),
                    };
                    let parts: Vec<PartBag> = (0..qparts)
                        .map(|p| PartBag {
                            area_fraction: 0.5,
                            bag: qs.row(nq + 2 * i + p).to_vec(),
                        })
                        .collect();
                    let q = ShapeBags {
                        bag: qs.row(i),
                        parts: &parts,
                        local: local.then_some(&query_local),
                        views: &[],
                        plane_views: &[],
                        open,
                    };
                    let t = Instant::now();
                    let hits = s.search_bags(q, 10, &Exclusion::default()).expect("search");
                    times.push(t.elapsed().as_secs_f64() * 1e3);
                    assert_eq!(hits.len(), 10);
                }
                times.sort_by(f64::total_cmp);
                println!(
                "library {label:>10} (share {sh}): build+open {build:6.2} s; {how:>8}, query with {qparts} parts{}: median {:7.2} ms, p90 {:7.2} ms",
                if open { ", open" } else { "" },
                times[nq / 2],
                times[nq * 9 / 10]
            );
            }
        }
    }
}
