//! Queries in pieces (issue 12), in the bundled 9-pose library: a pose with a ball added
//! beside it, or cut in two, finds the three poses of its class ahead of every other
//! shape; under L1, poses cut in two are ranked better (mean average precision) by their
//! local signature than by SI-HKS alone (the index without local bags): 1.000 against
//! 0.835, L1 SI-HKS alone misranking the cat's and the lion's halves. Under Hellinger, the
//! default, SI-HKS alone already ranks these nine right, so the comparison is made in L1;
//! at scale the local signature still carries split (README, ablation). With fairing
//! (`--fairing 1e-4`) both kinds still find their class first.
use std::sync::OnceLock;

use heatseek_eval::variants::{make, Kind};
use heatseek_index::{Distance, Index};
use heatseek_ingest::{ingest_dir, IngestOptions};
use heatseek_query::{Exclusion, Searcher};
use heatseek_suite::fixtures;

fn library() -> &'static Index {
    static LIB: OnceLock<Index> = OnceLock::new();
    LIB.get_or_init(|| {
        let root = fixtures().poses_dir();
        let (index, _) = ingest_dir(&root, &IngestOptions::default()).expect("ingest");
        assert_eq!(index.shapes.len(), 9);
        index
    })
}

/// Classes of the hits for the query mesh under `searcher`, best first.
fn classes(searcher: &Searcher, q: &heatseek_mesh::TriMesh) -> Vec<String> {
    let r = searcher
        .search_mesh(q, 9, &Exclusion::default())
        .expect("query");
    r.hits.iter().map(|h| h.class.clone()).collect()
}

/// How many of the first three hits are of `class`.
fn own_in_top3(c: &[String], class: &str) -> usize {
    c.iter().take(3).filter(|x| *x == class).count()
}

/// Average precision of a ranking for `class`.
fn ap(c: &[String], class: &str) -> f64 {
    let (mut hits, mut sum) = (0.0, 0.0);
    for (i, x) in c.iter().enumerate() {
        if x == class {
            hits += 1.0;
            sum += hits / (i + 1) as f64;
        }
    }
    sum / hits.max(1.0)
}

fn without_local(index: &Index) -> Index {
    let mut i = index.clone();
    i.local_vocabulary = None;
    i.shapes.iter_mut().for_each(|s| s.local = None);
    i
}

/// Pose 02 of each class cut in two and with a ball beside it (strength 3), cleaned:
/// (class, kind, query).
fn queries_in_pieces() -> Vec<(&'static str, Kind, heatseek_mesh::TriMesh)> {
    let mut out = Vec::new();
    for class in ["cat", "horse", "lion"] {
        let (mesh, _) = heatseek_mesh::load(&fixtures().pose(class, "02")).unwrap();
        for kind in [Kind::Split, Kind::AddPart] {
            let v = make(&mesh, kind, 3, 7).unwrap();
            out.push((class, kind, heatseek_mesh::clean(v).unwrap().0));
        }
    }
    out
}

#[test]
fn shapes_in_pieces_rank_their_own_object_better_with_the_local_signature() {
    let index = library();
    assert!(
        index.local_vocabulary.is_some(),
        "the default index has local words"
    );
    assert!(index.shapes.iter().all(|s| s.local.is_some()));
    assert_eq!(index.params.distance, Distance::Hellinger);
    // The same bags ranked in L1, with and without the local signature.
    let mut l1 = index.clone();
    l1.params.distance = Distance::L1;
    let default = Searcher::new(index.clone()).unwrap();
    let with = Searcher::new(l1.clone()).unwrap();
    let without = Searcher::new(without_local(&l1)).unwrap();
    let mut split_ap = (0.0, 0.0);
    for (class, kind, v) in queries_in_pieces() {
        let mb = index.bag_for_mesh(&v).unwrap();
        assert!(
            mb.parts.len() >= 2,
            "{kind:?} of {class}: {} parts",
            mb.parts.len()
        );
        assert!(mb.local.is_some());
        let (a, b) = (classes(&with, &v), classes(&without, &v));
        eprintln!("{class} {kind:?}: L1 {a:?} (SI-HKS only: {b:?})");
        let d = classes(&default, &v);
        assert_eq!(
            own_in_top3(&d, class),
            3,
            "{class} {kind:?} (default): {d:?}"
        );
        if kind == Kind::Split {
            split_ap.0 += ap(&a, class) / 3.0;
            split_ap.1 += ap(&b, class) / 3.0;
        } else {
            assert_eq!(own_in_top3(&a, class), 3, "{class} {kind:?}: {a:?}");
        }
    }
    eprintln!(
        "split mAP: local {:.3}, SI-HKS only {:.3}",
        split_ap.0, split_ap.1
    );
    assert!(split_ap.0 > split_ap.1 + 0.05, "{split_ap:?}");
}

#[test]
fn with_fairing_split_and_add_part_queries_still_find_their_class_first() {
    let root = fixtures().poses_dir();
    let mut opts = IngestOptions::default();
    opts.params.descriptor.spectrum.fairing = 1e-4;
    let (index, _) = ingest_dir(&root, &opts).expect("ingest");
    let searcher = Searcher::new(index).unwrap();
    for (class, kind, v) in queries_in_pieces() {
        let c = classes(&searcher, &v);
        assert_eq!(own_in_top3(&c, class), 3, "{class} {kind:?}: {c:?}");
    }
}

#[test]
fn one_part_queries_ignore_the_local_signature() {
    // A query of one part is ranked by SI-HKS exactly as an index without local bags.
    let index = library();
    let with = Searcher::new(index.clone()).unwrap();
    let without = Searcher::new(without_local(index)).unwrap();
    let (mesh, _) = heatseek_mesh::load(&fixtures().pose("horse", "01")).unwrap();
    let a = with.search_mesh(&mesh, 9, &Exclusion::default()).unwrap();
    let b = without
        .search_mesh(&mesh, 9, &Exclusion::default())
        .unwrap();
    let key = |r: &heatseek_query::QueryResult| {
        r.hits
            .iter()
            .map(|h| (h.path.clone(), h.distance))
            .collect::<Vec<_>>()
    };
    assert_eq!(key(&a), key(&b));
    // ... and the shape distance agrees with the searcher for a query in pieces.
    let v = make(&mesh, Kind::Split, 2, 3).unwrap();
    let (v, _) = heatseek_mesh::clean(v).unwrap();
    let mb = index.bag_for_mesh(&v).unwrap();
    let q = mb.as_bags();
    let hits = with.search_mesh(&v, 9, &Exclusion::default()).unwrap().hits;
    for h in &hits {
        let s = index.shapes.iter().find(|s| s.path == h.path).unwrap();
        let d = index.shape_distance(q, s.as_bags());
        assert!(
            (d - h.distance).abs() < 1e-5,
            "{}: {d} vs {}",
            h.path,
            h.distance
        );
    }
}
