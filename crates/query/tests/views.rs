//! Search over partial views is exact: an open one-part query's k nearest shapes equal a
//! brute-force scan of min(whole, parts, views, plane views), a closed query (or one in
//! parts) never meets a view and a query in pieces never a plane view, for every distance
//! and strategy.

mod common;

use common::assert_same_hits;
use heatseek_index::{
    shape_distance, Distance, Expansion, Index, IndexParams, PartBag, ShapeBags, ShapeRecord,
};
use heatseek_query::engine::exact_distance;
use heatseek_query::synthetic::{synthetic_bags, synthetic_index, synthetic_record, BagKind};
use heatseek_query::{Exclusion, Metric, SearchOptions, Searcher, Strategy};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `n` shapes, about two thirds with 1..=4 views (some equal to another shape's whole bag,
/// so views decide rankings), about half with 1..=2 plane views (some without disc views),
/// a fifth with two parts.
fn index_with_views(n: usize) -> Index {
    let params = IndexParams::default();
    let v = params.vocab_size;
    let bags = synthetic_bags(n, v, BagKind::Clustered, 15);
    let extra = synthetic_bags(n * 8, v, BagKind::Clustered, 16);
    let mut rng = ChaCha8Rng::seed_from_u64(19);
    let e = std::cell::Cell::new(0);
    let next = || {
        e.set(e.get() + 1);
        extra.row(e.get() - 1).to_vec()
    };
    // With probability `share`, 1..=most view bags, a fifth of them copies of a whole bag.
    let views_of = |rng: &mut ChaCha8Rng, share: f64, most: usize| -> Vec<Vec<f32>> {
        let count = if rng.random_bool(share) {
            rng.random_range(1..=most)
        } else {
            0
        };
        (0..count)
            .map(|_| {
                if rng.random_bool(0.2) {
                    bags.row(rng.random_range(0..n)).to_vec()
                } else {
                    next()
                }
            })
            .collect()
    };
    let shapes: Vec<ShapeRecord> = (0..n)
        .map(|i| {
            let views = views_of(&mut rng, 0.66, 4);
            let plane_views = views_of(&mut rng, 0.5, 2);
            let parts = if rng.random_bool(0.2) {
                vec![
                    PartBag {
                        area_fraction: 0.7,
                        bag: next(),
                    },
                    PartBag {
                        area_fraction: 0.3,
                        bag: next(),
                    },
                ]
            } else {
                Vec::new()
            };
            ShapeRecord {
                components: 1 + parts.len() as u32,
                parts,
                views,
                plane_views,
                ..synthetic_record(i, 4, 5 * i as u32 + 1, bags.row(i).to_vec())
            }
        })
        .collect();
    let index = synthetic_index(params, shapes);
    index.validate().unwrap();
    index
}

/// A searcher over `index` for every distance and strategy: plain distance (no expansion),
/// nothing excluded.
fn searchers(index: &Index) -> Vec<(Distance, Strategy, Searcher)> {
    let mut out = Vec::new();
    for d in [
        Distance::Hellinger,
        Distance::L1,
        Distance::L2,
        Distance::TfIdf,
    ] {
        for strategy in [Strategy::Scan, Strategy::Tree, Strategy::Quantised] {
            let options = SearchOptions {
                distance: Some(d),
                exclude_self: false,
                strategy,
                expansion: Expansion::OFF,
            };
            out.push((
                d,
                strategy,
                Searcher::with_options(index.clone(), options).unwrap(),
            ));
        }
    }
    out
}

/// The searcher's first 10 hits for `q`, as (shape id, distance).
fn top10(s: &Searcher, q: ShapeBags) -> Vec<(u32, f32)> {
    s.search_bags(q, 10, &Exclusion::default())
        .unwrap()
        .iter()
        .map(|h| (h.shape_id, h.distance))
        .collect()
}

fn pair(d: Distance, idf: &[f32], a: &[f32], b: &[f32]) -> f32 {
    let roots = |x: &[f32]| x.iter().map(|v| v.max(0.0).sqrt()).collect::<Vec<_>>();
    let tfidf = |x: &[f32]| {
        let n: f32 = x.iter().zip(idf).map(|(a, w)| a * w).sum();
        let n = if n > 0.0 { 1.0 / n } else { 0.0 };
        x.iter()
            .zip(idf)
            .map(|(a, w)| a * w * n)
            .collect::<Vec<_>>()
    };
    match d {
        Distance::L1 => exact_distance(Metric::L1, a, b),
        Distance::L2 => exact_distance(Metric::L2, a, b),
        Distance::TfIdf => exact_distance(Metric::L1, &tfidf(a), &tfidf(b)),
        Distance::Hellinger => exact_distance(Metric::L2, &roots(a), &roots(b)),
    }
}

#[test]
fn open_queries_meet_views_exactly_and_closed_ones_never() {
    let index = index_with_views(240);
    let queries = synthetic_bags(12, index.params.vocab_size, BagKind::Clustered, 17);
    let q_parts = [
        PartBag {
            area_fraction: 0.5,
            bag: queries.row(10).to_vec(),
        },
        PartBag {
            area_fraction: 0.5,
            bag: queries.row(11).to_vec(),
        },
    ];
    let (mut view_decided, mut plane_decided) = (0, 0);
    for (d, strategy, s) in searchers(&index) {
        for qi in 0..12 {
            // Queries 0..6 are shapes' own views (found at distance 0 when open).
            let bag: Vec<f32> = if qi < 6 {
                let owner = index
                    .shapes
                    .iter()
                    .filter(|r| !r.views.is_empty())
                    .nth(qi * 7);
                owner.unwrap().views[0].clone()
            } else {
                queries.row(qi).to_vec()
            };
            for (open, parts) in [(true, &[][..]), (false, &[][..]), (true, &q_parts[..])] {
                let q = ShapeBags {
                    bag: &bag,
                    parts,
                    local: None,
                    views: &[],
                    plane_views: &[],
                    open,
                };
                let meets_views = open && parts.is_empty();
                let mut want: Vec<(u32, f32)> = index
                    .shapes
                    .iter()
                    .map(|l| {
                        let mut best = pair(d, &index.idf, &bag, &l.bag);
                        for c in parts {
                            best = best.min(pair(d, &index.idf, &c.bag, &l.bag));
                        }
                        for e in &l.parts {
                            best = best.min(pair(d, &index.idf, &bag, &e.bag));
                        }
                        let whole_and_parts = best;
                        if meets_views {
                            for v in &l.views {
                                best = best.min(pair(d, &index.idf, &bag, v));
                            }
                            let discs = best;
                            for v in &l.plane_views {
                                best = best.min(pair(d, &index.idf, &bag, v));
                            }
                            if best < discs {
                                plane_decided += 1;
                            }
                        }
                        if best < whole_and_parts {
                            view_decided += 1;
                        }
                        let reference = shape_distance(d, true, q, l.as_bags(), &index.idf);
                        assert!((best - reference).abs() <= 1e-5, "{best} vs {reference}");
                        (l.id, best)
                    })
                    .collect();
                want.sort_by(|x, y| x.1.total_cmp(&y.1).then(x.0.cmp(&y.0)));
                want.truncate(10);
                let got = top10(&s, q);
                let context = format!("{d:?} {strategy:?} query {qi} open {open}");
                assert_same_hits(&got, &want, &context);
                if qi < 6 && meets_views {
                    assert_eq!(got[0].1, 0.0, "an open query equal to a view finds it");
                }
                if qi < 6 && !open {
                    // The same bag, closed: the view's owner is found only by its
                    // whole bag, so not at distance 0 (unless another shape's whole
                    // bag is equal to it).
                    let owner = index
                        .shapes
                        .iter()
                        .filter(|r| !r.views.is_empty())
                        .nth(qi * 7);
                    let owner = owner.unwrap();
                    if owner.bag != bag {
                        assert!(got.iter().all(|h| h.0 != owner.id || h.1 > 0.0));
                    }
                }
            }
        }
    }
    assert!(
        view_decided > 100,
        "views decided only {view_decided} distances"
    );
    assert!(
        plane_decided > 50,
        "plane views decided only {plane_decided} distances"
    );
}

#[test]
fn a_query_in_pieces_meets_views_part_by_part_exactly() {
    // With local bags (the default index), a query in pieces is also scored by
    // pieces_through_views: the searcher's top k equals the brute force of shape_distance,
    // for every distance and strategy, and the views decide some of those distances.
    let mut index = index_with_views(240);
    let v = index.params.vocab_size;
    let local = synthetic_bags(index.shapes.len() * 3, v, BagKind::Clustered, 23);
    for (i, s) in index.shapes.iter_mut().enumerate() {
        s.local = Some(heatseek_index::LocalBags {
            bag: local.row(3 * i).to_vec(),
            parts: s
                .parts
                .iter()
                .enumerate()
                .map(|(j, p)| PartBag {
                    area_fraction: p.area_fraction,
                    bag: local.row(3 * i + 1 + j).to_vec(),
                })
                .collect(),
        });
    }
    index.local_vocabulary = Some(index.vocabulary.clone());
    index.validate().unwrap();
    let fresh = synthetic_bags(12, v, BagKind::Clustered, 29);
    let mut decided = 0;
    for (d, strategy, s) in searchers(&index) {
        // A part that is not a bag (not finite, or of the wrong length) is an error, as a
        // one-part query's bag is, not a ranking.
        let ql = heatseek_index::LocalBags {
            bag: fresh.row(0).to_vec(),
            parts: Vec::new(),
        };
        let mut nan = fresh.row(1).to_vec();
        nan[3] = f32::NAN;
        for bad in [nan, vec![0.1; v - 1]] {
            let parts = [
                PartBag {
                    area_fraction: 0.5,
                    bag: fresh.row(2).to_vec(),
                },
                PartBag {
                    area_fraction: 0.5,
                    bag: bad,
                },
            ];
            let q = ShapeBags {
                bag: fresh.row(3),
                parts: &parts,
                local: Some(&ql),
                views: &[],
                plane_views: &[],
                open: false,
            };
            let r = s.search_bags(q, 10, &Exclusion::default());
            assert!(r.is_err(), "{d:?} {strategy:?}: {r:?}");
        }
        for qi in 0..6 {
            // Part 0 is one shape's view, part 1 another's: that shape pays only for
            // part 1's distance to it.
            let owners: Vec<&ShapeRecord> = index
                .shapes
                .iter()
                .filter(|r| !r.views.is_empty())
                .collect();
            let a = owners[(qi * 11) % owners.len()];
            let parts = vec![
                PartBag {
                    area_fraction: 0.6,
                    bag: a.views[0].clone(),
                },
                PartBag {
                    area_fraction: 0.4,
                    bag: fresh.row(qi).to_vec(),
                },
            ];
            let ql = heatseek_index::LocalBags {
                bag: fresh.row(6 + qi).to_vec(),
                parts: Vec::new(),
            };
            let q = ShapeBags {
                bag: fresh.row((qi + 3) % 6),
                parts: &parts,
                local: Some(&ql),
                views: &[],
                plane_views: &[],
                open: false,
            };
            let mut want: Vec<(u32, f32)> = index
                .shapes
                .iter()
                .map(|l| {
                    let full = shape_distance(d, true, q, l.as_bags(), &index.idf);
                    let without = shape_distance(
                        d,
                        true,
                        q,
                        ShapeBags {
                            views: &[],
                            plane_views: &[],
                            ..l.as_bags()
                        },
                        &index.idf,
                    );
                    if full < without {
                        decided += 1;
                    }
                    (l.id, full)
                })
                .collect();
            want.sort_by(|x, y| x.1.total_cmp(&y.1).then(x.0.cmp(&y.0)));
            want.truncate(10);
            let got = top10(&s, q);
            assert_same_hits(&got, &want, &format!("{d:?} {strategy:?} query {qi}"));
            assert!(got.iter().any(|h| h.0 == a.id), "the view's owner is found");
        }
    }
    assert!(decided > 50, "views decided only {decided} distances");
}
