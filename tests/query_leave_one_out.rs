//! Query by example on real poses (cat, horse, lion): the 9 bundled fixtures, and the 31
//! shared poses as an extra.
//!
//! * Leave-one-out: every pose queried against the others has a top-1 hit of its own
//!   class — for all 9 fixtures, for at least 29 of the 31 shared poses — as given, and
//!   scaled by 0.5, 2 and 11 (the scaled copies are made here, in memory, and go through
//!   the full query path).
//! * The query path (`Searcher::search_file` → `Index::bag_for_mesh`) and the ingest path
//!   give bit-identical bags for every library mesh.
//!
//! One index build per data set for the whole binary (a `OnceLock`); queries run in
//! parallel (rayon).

use std::collections::BTreeMap;
use std::sync::OnceLock;

use heatseek_ingest::{ingest_dir, IngestOptions};
use heatseek_query::{Exclusion, SearchOptions, Searcher};
use heatseek_suite::{fixtures, shared, Data};
use rayon::prelude::*;

fn fixture_library() -> &'static Searcher {
    static LIB: OnceLock<Searcher> = OnceLock::new();
    LIB.get_or_init(|| library(&fixtures(), 9))
}

fn shared_library(shared: &Data) -> &'static Searcher {
    static LIB: OnceLock<Searcher> = OnceLock::new();
    LIB.get_or_init(|| library(shared, 31))
}

fn library(data: &Data, n: usize) -> Searcher {
    let root = data.poses_dir();
    let (index, summary) = ingest_dir(&root, &IngestOptions::default())
        .unwrap_or_else(|e| panic!("ingest of {}: {e}", root.display()));
    assert_eq!(index.shapes.len(), n, "skipped: {:?}", summary.skipped);
    Searcher::with_options(
        index,
        SearchOptions {
            exclude_self: true,
            ..SearchOptions::default()
        },
    )
    .expect("searcher")
}

#[test]
fn fixture_query_path_bags_are_bit_identical_to_ingest_and_self_is_excluded() {
    bags_are_bit_identical(fixture_library(), &fixtures());
}

#[test]
fn extra_query_path_bags_are_bit_identical_to_ingest_and_self_is_excluded() {
    let Some(shared) = shared() else { return };
    bags_are_bit_identical(shared_library(&shared), &shared);
}

fn bags_are_bit_identical(s: &Searcher, data: &Data) {
    let files = data.poses();
    let others = files.len() - 1;
    let results = s.search_many(&files, others);
    for (f, r) in files.iter().zip(results) {
        let r = r.unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        let rel = format!(
            "{}/{}",
            f.parent().unwrap().file_name().unwrap().to_string_lossy(),
            f.file_name().unwrap().to_string_lossy()
        );
        let rec = s
            .index()
            .shape_by_path(&rel)
            .unwrap_or_else(|| panic!("{rel} not indexed"));
        let same_bits = rec.bag.len() == r.bag.len()
            && rec
                .bag
                .iter()
                .zip(&r.bag)
                .all(|(a, b)| a.to_bits() == b.to_bits());
        assert!(same_bits, "{rel}: query bag differs from the ingest bag");
        assert!(r.warnings.is_empty(), "{rel}: {:?}", r.warnings);
        // exclude-self: all the others, never itself.
        assert_eq!(r.hits.len(), others, "{rel}");
        assert!(
            r.hits.iter().all(|h| h.path != rel),
            "{rel} returned itself"
        );
    }
}

#[test]
fn fixture_leave_one_out_top1_class_at_scales() {
    leave_one_out(fixture_library(), &fixtures(), 9);
}

#[test]
fn extra_leave_one_out_top1_class_at_scales() {
    let Some(shared) = shared() else { return };
    leave_one_out(shared_library(&shared), &shared, 29);
}

/// At least `min_correct` queries per scale have a top-1 hit of their own class.
fn leave_one_out(s: &Searcher, data: &Data, min_correct: usize) {
    let index = s.index();
    let n = index.shapes.len();
    let root = data.poses_dir();
    let mut jobs = Vec::new();
    for scale in [1.0f64, 0.5, 2.0, 11.0] {
        for rec in &index.shapes {
            jobs.push((scale, rec));
        }
    }
    let outcomes: Vec<(f64, String, String, String, f32)> = jobs
        .par_iter()
        .map(|&(scale, rec)| {
            let exclusion = Exclusion {
                paths: vec![rec.path.clone()],
                source: None,
            };
            let top = if scale == 1.0 {
                // The stored bag is the query bag (bit-identical: the test above).
                s.search_bag_excluding(&rec.bag, 1, &exclusion)
                    .expect("search")
            } else {
                let (mut mesh, _) = heatseek_mesh::load(&root.join(&rec.path)).expect("load");
                heatseek_mesh::transform::scale(&mut mesh, scale);
                let r = s.search_mesh(&mesh, 1, &exclusion).expect("query");
                assert!(
                    r.warnings.is_empty(),
                    "{} ×{scale}: {:?}",
                    rec.path,
                    r.warnings
                );
                r.hits
            };
            let h = &top[0];
            (
                scale,
                rec.path.clone(),
                rec.class.clone(),
                h.class.clone(),
                h.distance,
            )
        })
        .collect();
    let mut correct: BTreeMap<String, usize> = BTreeMap::new();
    let mut misses = Vec::new();
    for (scale, path, want, got, d) in &outcomes {
        let key = format!("{scale}");
        let c = correct.entry(key).or_default();
        if want == got {
            *c += 1;
        } else {
            misses.push(format!("×{scale} {path}: top-1 is {got} (d = {d:.4})"));
        }
    }
    println!("top-1 own class per scale (of {n}): {correct:?}");
    for m in &misses {
        println!("  miss: {m}");
    }
    for (scale, c) in &correct {
        assert!(
            *c >= min_correct,
            "scale {scale}: only {c}/{n} top-1 of own class; misses: {misses:#?}"
        );
    }
    assert_eq!(correct.len(), 4);
}
