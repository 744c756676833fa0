//! Query by example on the shared poses (31 meshes: cat, horse, lion).
//!
//! * Leave-one-out: every pose queried against the other 30 has a top-1 hit of its own
//!   class for at least 29 of 31 queries — as given, and scaled by 0.5, 2 and 11 (the
//!   scaled copies are made here, in memory, and go through the full query path).
//! * The query path (`Searcher::search_file` → `Index::bag_for_mesh`) and the ingest path
//!   give bit-identical bags for every library mesh.
//!
//! One index build for the whole binary (a `OnceLock`); queries run in parallel (rayon).

use std::collections::BTreeMap;
use std::sync::OnceLock;

use heatseek_ingest::{ingest_dir, IngestOptions};
use heatseek_query::{Exclusion, SearchOptions, Searcher};
use heatseek_suite::{all_poses, shared_data};
use rayon::prelude::*;

fn library() -> &'static Searcher {
    static LIB: OnceLock<Searcher> = OnceLock::new();
    LIB.get_or_init(|| {
        let root = shared_data().join("poses");
        let (index, summary) =
            ingest_dir(&root, &IngestOptions::default()).expect("ingest of the shared poses");
        assert_eq!(index.shapes.len(), 31, "skipped: {:?}", summary.skipped);
        Searcher::with_options(
            index,
            SearchOptions {
                exclude_self: true,
                ..SearchOptions::default()
            },
        )
        .expect("searcher")
    })
}

#[test]
fn query_path_bags_are_bit_identical_to_ingest_and_self_is_excluded() {
    let s = library();
    let files = all_poses();
    let results = s.search_many(&files, 30);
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
        // exclude-self: the other 30, never itself.
        assert_eq!(r.hits.len(), 30, "{rel}");
        assert!(
            r.hits.iter().all(|h| h.path != rel),
            "{rel} returned itself"
        );
    }
}

#[test]
fn leave_one_out_top1_class_at_scales() {
    let s = library();
    let index = s.index();
    let root = shared_data().join("poses");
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
    println!("top-1 own class per scale (of 31): {correct:?}");
    for m in &misses {
        println!("  miss: {m}");
    }
    for (scale, c) in &correct {
        assert!(
            *c >= 29,
            "scale {scale}: only {c}/31 top-1 of own class; misses: {misses:#?}"
        );
    }
    assert_eq!(correct.len(), 4);
}
