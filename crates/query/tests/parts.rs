//! Part-aware search is exact: the searcher's k nearest shapes equal a brute-force scan of
//! the shape distance, over synthetic bags with random parts, for every distance and
//! strategy, with exclusions; and with part matching off it is the whole-bag ranking.

mod common;

use common::assert_same_hits;
use heatseek_index::{
    expand, pieces_distance, shape_distance, Distance, Expansion, Index, IndexParams, LocalBags,
    PartBag, ShapeBags, ShapeRecord, LOCAL_SCALE, MAX_PARTS,
};
use heatseek_query::engine::exact_distance;
use heatseek_query::synthetic::{synthetic_bags, synthetic_index, synthetic_record, BagKind};
use heatseek_query::{Exclusion, Metric, SearchOptions, Searcher, Strategy};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `n` shapes; about half have 2..=MAX_PARTS parts (bags drawn like the wholes, some equal
/// to another shape's whole bag so the part terms decide rankings).
fn index_with_parts(n: usize, part_matching: bool) -> Index {
    let params = IndexParams {
        part_matching,
        ..Default::default()
    };
    let v = params.vocab_size;
    let bags = synthetic_bags(n, v, BagKind::Clustered, 5);
    let extra = synthetic_bags(n * MAX_PARTS, v, BagKind::Clustered, 6);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut e = 0;
    let shapes: Vec<ShapeRecord> = (0..n)
        .map(|i| {
            let np = if rng.random_bool(0.5) {
                rng.random_range(2..=MAX_PARTS)
            } else {
                0
            };
            let parts = (0..np)
                .map(|_| {
                    let bag = if rng.random_bool(0.2) {
                        bags.row(rng.random_range(0..n)).to_vec()
                    } else {
                        e += 1;
                        extra.row(e - 1).to_vec()
                    };
                    PartBag {
                        area_fraction: 1.0 / np as f32,
                        bag,
                    }
                })
                .collect();
            let id = (i as u32 * 37) % 1009 + 3 * i as u32;
            ShapeRecord {
                components: 1 + np as u32,
                parts,
                ..synthetic_record(i, 3, id, bags.row(i).to_vec())
            }
        })
        .collect();
    let index = synthetic_index(params, shapes);
    index.validate().unwrap();
    index
}

fn tfidf(b: &[f32], idf: &[f32]) -> Vec<f32> {
    let n: f32 = b.iter().zip(idf).map(|(x, w)| x * w).sum();
    let n = if n > 0.0 { 1.0 / n } else { 0.0 };
    b.iter().zip(idf).map(|(x, w)| x * w * n).collect()
}

/// The shape distance with the engine's own pair distance (bit-exact reference).
fn engine_pair(d: Distance, idf: &[f32], a: &[f32], b: &[f32]) -> f32 {
    match d {
        Distance::L1 => exact_distance(Metric::L1, a, b),
        Distance::L2 => exact_distance(Metric::L2, a, b),
        Distance::TfIdf => exact_distance(Metric::L1, &tfidf(a, idf), &tfidf(b, idf)),
        Distance::Hellinger => exact_distance(Metric::L2, &roots(a), &roots(b)),
    }
}

fn roots(b: &[f32]) -> Vec<f32> {
    b.iter().map(|x| x.max(0.0).sqrt()).collect()
}

fn brute(
    index: &Index,
    d: Distance,
    q: &[f32],
    qp: &[PartBag],
    k: usize,
    skip: &dyn Fn(&ShapeRecord) -> bool,
) -> Vec<(u32, f32)> {
    let pm = index.params.part_matching;
    let mut all: Vec<(u32, f32)> = index
        .shapes
        .iter()
        .filter(|s| !skip(s))
        .map(|s| {
            let mut best = engine_pair(d, &index.idf, q, &s.bag);
            if pm {
                for c in qp {
                    best = best.min(engine_pair(d, &index.idf, &c.bag, &s.bag));
                }
                for e in &s.parts {
                    best = best.min(engine_pair(d, &index.idf, q, &e.bag));
                }
            }
            // The index's shape distance agrees up to f32 summation order.
            let reference = shape_distance(
                d,
                pm,
                ShapeBags {
                    bag: q,
                    parts: qp,
                    local: None,
                    views: &[],
                    plane_views: &[],
                    open: false,
                },
                ShapeBags {
                    bag: &s.bag,
                    parts: &s.parts,
                    local: None,
                    views: &[],
                    plane_views: &[],
                    open: false,
                },
                &index.idf,
            );
            assert!((best - reference).abs() <= 1e-5, "{best} vs {reference}");
            (s.id, best)
        })
        .collect();
    all.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    all.truncate(k);
    all
}

/// Queries: some library shapes themselves (whole + parts), some fresh bags with parts
/// that are library wholes or library parts.
fn queries(index: &Index) -> Vec<(Vec<f32>, Vec<PartBag>)> {
    let v = index.params.vocab_size;
    let fresh = synthetic_bags(8, v, BagKind::Clustered, 77);
    let mut out: Vec<(Vec<f32>, Vec<PartBag>)> = (0..4)
        .map(|i| {
            let s = &index.shapes[i * 97 % index.shapes.len()];
            (s.bag.clone(), s.parts.clone())
        })
        .collect();
    for i in 0..fresh.rows() {
        let mut parts = Vec::new();
        if i % 2 == 0 {
            let lib = &index.shapes[(i * 31) % index.shapes.len()];
            parts.push(PartBag {
                area_fraction: 0.7,
                bag: lib.bag.clone(),
            });
            parts.push(PartBag {
                area_fraction: 0.3,
                bag: fresh.row((i + 1) % fresh.rows()).to_vec(),
            });
        }
        out.push((fresh.row(i).to_vec(), parts));
    }
    out
}

/// A searcher over `index` with distance `d` and `strategy`, ranking by the plain shape
/// distance (no query expansion).
fn searcher(index: &Index, d: Distance, strategy: Strategy) -> Searcher {
    let options = SearchOptions {
        distance: Some(d),
        exclude_self: false,
        strategy,
        expansion: Expansion::OFF,
    };
    Searcher::with_options(index.clone(), options).unwrap()
}

#[test]
fn part_search_equals_brute_force_for_every_distance_and_strategy() {
    let index = index_with_parts(1500, true);
    let qs = queries(&index);
    for d in Distance::ALL {
        for strategy in [Strategy::Scan, Strategy::Tree, Strategy::Quantised] {
            let s = searcher(&index, d, strategy);
            for (qi, (q, qp)) in qs.iter().enumerate() {
                for k in [1, 10] {
                    let excl = Exclusion {
                        paths: vec![index.shapes[qi * 13].path.clone()],
                        source: None,
                    };
                    let hits = s.search_shape(q, qp, k, &excl).unwrap();
                    let want = brute(&index, d, q, qp, k, &|r| r.path == excl.paths[0]);
                    let got: Vec<(u32, f32)> =
                        hits.iter().map(|h| (h.shape_id, h.distance)).collect();
                    assert_eq!(got, want, "{d:?} {strategy:?} query {qi} k {k}");
                    assert!(hits.iter().enumerate().all(|(r, h)| h.rank == r + 1));
                }
            }
        }
    }
}

#[test]
fn expanded_search_equals_expanding_the_brute_force_ranking() {
    // The searcher's expanded top k: the plain ranking's first max(k, shortlist), each
    // re-scored by its mean shape distance from the first hits (ranked as queries), with
    // exclusions; equal to doing exactly that to a brute-force ranking.
    let index = with_local(index_with_parts(600, true));
    let qs = queries(&index);
    for d in [Distance::L1, Distance::Hellinger] {
        let e = Expansion {
            neighbours: 5,
            weight: 1.0,
            shortlist: 40,
        };
        let options = SearchOptions {
            distance: Some(d),
            expansion: e,
            ..SearchOptions::default()
        };
        let s = Searcher::with_options(index.clone(), options).unwrap();
        let plain = searcher(&index, d, Strategy::Quantised);
        let bags = |id: u32| index.shapes.iter().find(|s| s.id == id).unwrap().as_bags();
        let mut moved = 0;
        for (qi, (q, qp)) in qs.iter().enumerate() {
            let excl = Exclusion {
                paths: vec![index.shapes[qi * 13].path.clone()],
                source: None,
            };
            for k in [3, 60] {
                let got: Vec<(u32, f32)> = s
                    .search_shape(q, qp, k, &excl)
                    .unwrap()
                    .iter()
                    .map(|h| (h.shape_id, h.distance))
                    .collect();
                let mut want = brute(&index, d, q, qp, k.max(40), &|r| r.path == excl.paths[0]);
                expand(&mut want, &e, |r, l| {
                    shape_distance(d, true, bags(r), bags(l), &index.idf)
                });
                want.truncate(k);
                assert_same_hits(&got, &want, &format!("{d:?} query {qi} k {k}"));
                let before = plain.search_shape(q, qp, k, &excl).unwrap();
                moved += usize::from(
                    before
                        .iter()
                        .map(|h| h.shape_id)
                        .ne(got.iter().map(|g| g.0)),
                );
            }
        }
        // Expansion changes rankings (else this test would not check anything).
        assert!(moved > 0, "{d:?}: no ranking moved");
    }
}

#[test]
fn a_library_part_given_as_the_query_finds_its_shape_at_zero() {
    let index = index_with_parts(400, true);
    let (i, s) = index
        .shapes
        .iter()
        .enumerate()
        .find(|(_, s)| !s.parts.is_empty())
        .unwrap();
    let no_expansion = SearchOptions {
        expansion: Expansion::OFF,
        ..SearchOptions::default()
    };
    let searcher = Searcher::with_options(index.clone(), no_expansion.clone()).unwrap();
    let hits = searcher.search_bag(&s.parts[1].bag, 5);
    assert!(
        hits.iter().any(|h| h.shape_id == s.id && h.distance == 0.0),
        "shape {i}: {hits:?}"
    );
    // Without part matching the same query ranks by whole bags only.
    let plain = Searcher::with_options(index_with_parts(400, false), no_expansion).unwrap();
    let hits = plain.search_bag(&s.parts[1].bag, 400);
    let me = hits.iter().find(|h| h.shape_id == s.id).unwrap();
    assert!(me.distance > 0.0);
    let want = brute(
        &plain.index().clone(),
        plain.index().params.distance,
        &s.parts[1].bag,
        &[],
        400,
        &|_| false,
    );
    let got: Vec<(u32, f32)> = hits.iter().map(|h| (h.shape_id, h.distance)).collect();
    assert_eq!(got, want);
}

/// `index` with local bags on every shape (drawn like the SI-HKS bags, their parts too).
fn with_local(mut index: Index) -> Index {
    let v = index.params.vocab_size;
    let n = index.shapes.len();
    let local = synthetic_bags(n, v, BagKind::Clustered, 41);
    let local_parts = synthetic_bags(n * MAX_PARTS, v, BagKind::Clustered, 42);
    for (i, s) in index.shapes.iter_mut().enumerate() {
        let parts = (0..s.parts.len())
            .map(|j| PartBag {
                area_fraction: s.parts[j].area_fraction,
                bag: local_parts.row(i * MAX_PARTS + j).to_vec(),
            })
            .collect();
        s.local = Some(LocalBags {
            bag: local.row(i).to_vec(),
            parts,
        });
    }
    index.local_vocabulary = Some(index.vocabulary.clone());
    index.validate().unwrap();
    index
}

#[test]
fn a_query_in_pieces_is_ranked_by_the_better_of_local_whole_and_sihks_part() {
    // Pieces of one object (local bags, whole vs whole) or an object with pieces added (a
    // query part vs the library's SI-HKS whole): the searcher's top k equals a brute force
    // of that rule, for every distance and strategy; local and library parts play no part.
    let index = with_local(index_with_parts(800, true));
    let v = index.params.vocab_size;
    let fresh = synthetic_bags(6, v, BagKind::Clustered, 91);
    for d in Distance::ALL {
        for strategy in [Strategy::Scan, Strategy::Quantised] {
            let s = searcher(&index, d, strategy);
            for qi in 0..6 {
                // Query: part 0 is some library shape's SI-HKS whole bag (add-part), its
                // local whole bag another library shape's (split).
                let a = &index.shapes[(qi * 53) % index.shapes.len()];
                let b = &index.shapes[(qi * 29 + 7) % index.shapes.len()];
                let parts = vec![
                    PartBag {
                        area_fraction: 0.8,
                        bag: a.bag.clone(),
                    },
                    PartBag {
                        area_fraction: 0.2,
                        bag: fresh.row(qi).to_vec(),
                    },
                ];
                let local = LocalBags {
                    bag: b.local.as_ref().unwrap().bag.clone(),
                    parts: Vec::new(),
                };
                let q = ShapeBags {
                    bag: fresh.row((qi + 1) % 6),
                    parts: &parts,
                    local: Some(&local),
                    views: &[],
                    plane_views: &[],
                    open: false,
                };
                let local_d = if d == Distance::L2 {
                    Metric::L2
                } else {
                    Metric::L1
                };
                let mut want: Vec<(u32, f32)> = index
                    .shapes
                    .iter()
                    .map(|l| {
                        let lb = l.local.as_ref().unwrap();
                        // The local term counts LOCAL_SCALE of its distance.
                        let mut best = LOCAL_SCALE * exact_distance(local_d, &local.bag, &lb.bag);
                        // Hellinger's part term is L1 here (pieces_distance).
                        let part_d = pieces_distance(d);
                        for c in &parts {
                            best = best.min(engine_pair(part_d, &index.idf, &c.bag, &l.bag));
                        }
                        let reference = shape_distance(
                            d,
                            true,
                            q,
                            ShapeBags {
                                bag: &l.bag,
                                parts: &l.parts,
                                local: Some(lb),
                                views: &[],
                                plane_views: &[],
                                open: false,
                            },
                            &index.idf,
                        );
                        assert!((best - reference).abs() <= 1e-5, "{best} vs {reference}");
                        (l.id, best)
                    })
                    .collect();
                want.sort_by(|x, y| x.1.total_cmp(&y.1).then(x.0.cmp(&y.0)));
                want.truncate(10);
                let got: Vec<(u32, f32)> = s
                    .search_bags(q, 10, &Exclusion::default())
                    .unwrap()
                    .iter()
                    .map(|h| (h.shape_id, h.distance))
                    .collect();
                assert_eq!(got, want, "{d:?} {strategy:?} query {qi}");
                // Both sources are found at distance 0.
                assert!(got.iter().any(|&(id, x)| id == a.id && x == 0.0));
                assert!(got.iter().any(|&(id, x)| id == b.id && x == 0.0));
            }
        }
    }
}

#[test]
fn a_one_part_query_meets_library_shapes_in_pieces_by_their_rule_for_pieces() {
    // A whole object finds a broken copy of itself: its local whole bag is a library shape
    // in pieces' local bag. The searcher's top k (closed and open one-part queries with
    // local bags) equals
    // a brute force of the shape distance, for every distance and strategy, exclusions too.
    let index = with_local(index_with_parts(800, true));
    let v = index.params.vocab_size;
    let fresh = synthetic_bags(6, v, BagKind::Clustered, 93);
    let broken: Vec<&ShapeRecord> = index
        .shapes
        .iter()
        .filter(|s| !s.parts.is_empty())
        .collect();
    for d in Distance::ALL {
        for strategy in [Strategy::Scan, Strategy::Tree, Strategy::Quantised] {
            let s = searcher(&index, d, strategy);
            for qi in 0..6 {
                let source = broken[(qi * 37) % broken.len()];
                let local = LocalBags {
                    bag: source.local.as_ref().unwrap().bag.clone(),
                    parts: Vec::new(),
                };
                // Query 4 carries views, as a library shape taken as the query does: its
                // views term joins the rule (the searcher then scores shape by shape).
                let views: Vec<Vec<f32>> = if qi == 4 {
                    vec![fresh.row(5).to_vec(), broken[3].parts[0].bag.clone()]
                } else {
                    Vec::new()
                };
                let q = ShapeBags {
                    local: Some(&local),
                    open: qi % 2 == 1,
                    views: &views,
                    ..ShapeBags::whole(fresh.row(qi))
                };
                // Some other shape is excluded (not the source).
                let other =
                    &index.shapes[qi * 11 + usize::from(index.shapes[qi * 11].id == source.id)];
                let excl = Exclusion {
                    paths: vec![other.path.clone()],
                    source: None,
                };
                let mut want: Vec<(u32, f32)> = index
                    .shapes
                    .iter()
                    .filter(|l| l.path != excl.paths[0])
                    .map(|l| (l.id, shape_distance(d, true, q, l.as_bags(), &index.idf)))
                    .collect();
                want.sort_by(|x, y| x.1.total_cmp(&y.1).then(x.0.cmp(&y.0)));
                want.truncate(10);
                let got: Vec<(u32, f32)> = s
                    .search_bags(q, 10, &excl)
                    .unwrap()
                    .iter()
                    .map(|h| (h.shape_id, h.distance))
                    .collect();
                assert_same_hits(&got, &want, &format!("{d:?} {strategy:?} query {qi}"));
                // A closed query finds the broken source at 0, by the rule for pieces from
                // its side; an open one does not meet that rule.
                let at_zero = got.first() == Some(&(source.id, 0.0));
                assert_eq!(at_zero, !q.open, "{d:?} {strategy:?} query {qi}: {got:?}");
            }
        }
    }
}
