//! Searcher over an in-memory index (a test double built from synthetic bags: no meshes):
//! every distance ranks exactly as a brute force over `Distance::eval`, exclusions work,
//! and `same_source` matches the paths it documents.

use std::path::Path;

use heatseek_index::{Distance, Expansion, Index, IndexParams, ShapeRecord};
use heatseek_query::synthetic::{synthetic_bags, synthetic_index, synthetic_record, BagKind};
use heatseek_query::{same_source, Exclusion, SearchOptions, Searcher, Strategy};

fn fake_index(n: usize) -> Index {
    let params = IndexParams::default();
    let v = params.vocab_size;
    let bags = synthetic_bags(n, v, BagKind::Clustered, 5);
    let shapes: Vec<ShapeRecord> = (0..n)
        .map(|i| {
            let id = (i as u32 * 37) % 1009 + 3 * i as u32; // unique, not the row order
            synthetic_record(i, 3, id, bags.row(i).to_vec())
        })
        .collect();
    synthetic_index(params, shapes)
}

/// Brute force with the index's own distance function, ties by shape id.
fn brute(
    index: &Index,
    d: Distance,
    q: &[f32],
    k: usize,
    skip: &dyn Fn(&ShapeRecord) -> bool,
) -> Vec<(u32, f32)> {
    let mut all: Vec<(u32, f32)> = index
        .shapes
        .iter()
        .filter(|s| !skip(s))
        .map(|s| (s.id, d.eval(q, &s.bag, &index.idf)))
        .collect();
    all.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    all.truncate(k);
    all
}

#[test]
fn every_distance_and_strategy_ranks_like_brute_force() {
    let index = fake_index(3000);
    let queries = synthetic_bags(12, index.params.vocab_size, BagKind::Clustered, 77);
    for d in Distance::ALL {
        for strategy in [Strategy::Scan, Strategy::Tree, Strategy::Quantised] {
            let s = Searcher::with_options(
                index.clone(),
                SearchOptions {
                    distance: Some(d),
                    exclude_self: false,
                    strategy,
                    expansion: Expansion::OFF,
                },
            )
            .unwrap();
            assert_eq!(s.distance(), d);
            for i in 0..queries.rows() {
                let q = queries.row(i);
                let hits = s.search_bag(q, 10);
                let want = brute(&index, d, q, 10, &|_| false);
                assert_eq!(hits.len(), 10);
                for (rank, (h, w)) in hits.iter().zip(&want).enumerate() {
                    assert_eq!(h.rank, rank + 1);
                    // Same distance up to f32 summation order; the same shape unless two
                    // shapes are closer than that rounding.
                    assert!(
                        (h.distance - w.1).abs() <= 1e-5 * w.1.max(1e-3),
                        "{d:?} {h:?} {w:?}"
                    );
                    if h.shape_id != w.0 {
                        let gap =
                            (want[rank].1 - want.get(rank + 1).map_or(f32::MAX, |x| x.1)).abs();
                        assert!(gap <= 1e-5, "{d:?} {strategy:?}: {h:?} vs {w:?}");
                    }
                    let rec = index.shapes.iter().find(|r| r.id == h.shape_id).unwrap();
                    assert_eq!(
                        (rec.path.as_str(), rec.class.as_str()),
                        (h.path.as_str(), h.class.as_str())
                    );
                }
            }
        }
    }
}

#[test]
fn a_stored_bag_finds_itself_first_and_exclusions_drop_it() {
    let index = fake_index(500);
    // The plain shape distance (expansion moves the scores off 0 and re-ranks the rest
    // when the first hit is excluded), then the default, expanded one.
    let plain = SearchOptions {
        expansion: Expansion::OFF,
        ..SearchOptions::default()
    };
    let s = Searcher::with_options(index.clone(), plain).unwrap();
    let expanded = Searcher::new(index.clone()).unwrap();
    assert!(!expanded.expansion().is_off());
    for i in [0usize, 17, 499] {
        let rec = &index.shapes[i];
        assert_eq!(expanded.search_bag(&rec.bag, 3)[0].shape_id, rec.id);
        let hits = s.search_bag(&rec.bag, 3);
        assert_eq!(hits[0].shape_id, rec.id);
        assert_eq!(hits[0].distance, 0.0);
        let ex = Exclusion {
            paths: vec![rec.path.clone()],
            source: None,
        };
        let hits2 = s.search_bag_excluding(&rec.bag, 3, &ex).unwrap();
        assert!(hits2.iter().all(|h| h.shape_id != rec.id));
        assert_eq!(hits2[0], hits[1].clone().with_rank(1));
        let ex = Exclusion {
            paths: vec![],
            source: Some(Path::new("/somewhere/else").join(&rec.path)),
        };
        let hits3 = s.search_bag_excluding(&rec.bag, 3, &ex).unwrap();
        assert_eq!(hits3, hits2);
    }
    // Wrong length: no hits, and an error from the explicit form.
    assert!(s.search_bag(&[0.5, 0.5], 3).is_empty());
    assert!(s
        .search_bag_excluding(&[0.5, 0.5], 3, &Exclusion::default())
        .is_err());
}

trait WithRank {
    fn with_rank(self, r: usize) -> Self;
}
impl WithRank for heatseek_query::Hit {
    fn with_rank(mut self, r: usize) -> Self {
        self.rank = r;
        self
    }
}

#[test]
fn same_source_matches_trailing_components() {
    assert!(same_source(
        Path::new("/data/poses/cat/cat-01.obj"),
        "cat/cat-01.obj"
    ));
    assert!(same_source(
        Path::new("poses/./cat/cat-01.obj"),
        "cat/cat-01.obj"
    ));
    assert!(same_source(Path::new("cat-01.obj"), "cat-01.obj"));
    assert!(!same_source(
        Path::new("/data/poses/cat/cat-01.obj"),
        "lion/cat-01.obj"
    ));
    assert!(!same_source(
        Path::new("/data/poses/cat/xcat-01.obj"),
        "cat-01.obj"
    ));
    assert!(!same_source(
        Path::new("/data/cat-01.obj"),
        "poses/cat/cat-01.obj"
    ));
    assert!(!same_source(Path::new("/data/cat-01.obj"), ""));
    // Through a symlink: canonicalised.
    let dir = tempfile::tempdir().unwrap();
    let real = dir.path().join("lib/cat");
    std::fs::create_dir_all(&real).unwrap();
    std::fs::write(real.join("cat-01.obj"), "v 0 0 0\n").unwrap();
    let link = dir.path().join("alias.obj");
    std::os::unix::fs::symlink(real.join("cat-01.obj"), &link).unwrap();
    assert!(same_source(&link, "cat/cat-01.obj"));
}

#[test]
fn a_huge_k_returns_every_shape_once() {
    // k beyond the library (`heatseek query -k 10000000000000`) must not size any list
    // by k: every strategy returns each shape once, with and without expansion.
    let index = fake_index(200);
    let q = synthetic_bags(1, index.params.vocab_size, BagKind::Clustered, 5);
    for strategy in [Strategy::Scan, Strategy::Tree, Strategy::Quantised] {
        for expansion in [Expansion::OFF, Expansion::default()] {
            let options = SearchOptions {
                strategy,
                expansion,
                ..SearchOptions::default()
            };
            let s = Searcher::with_options(index.clone(), options).unwrap();
            for k in [usize::MAX, 10_000_000_000_000] {
                let hits = s.search_bag(q.row(0), k);
                let mut ids: Vec<u32> = hits.iter().map(|h| h.shape_id).collect();
                ids.sort_unstable();
                ids.dedup();
                assert_eq!((hits.len(), ids.len()), (200, 200), "{strategy:?}");
            }
        }
    }
}
