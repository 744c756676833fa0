//! Vocabulary, bags and distances on synthetic descriptors (no meshes needed).

use heatseek_index::distance::{idf, Distance};
use heatseek_index::vocab::{
    nearest_exact, Assignment, VocabError, Vocabulary, WordSearch, SIGMA_FACTOR,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const DIM: usize = 6;

/// `per` points around each of `centres`, Gaussian-ish noise of width `spread`.
fn clusters(centres: &[[f32; DIM]], per: usize, spread: f32, seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    for _ in 0..per {
        for c in centres {
            for x in c {
                // Sum of uniforms: bell-shaped, bounded.
                let n: f32 = (0..4).map(|_| rng.random::<f32>() - 0.5).sum();
                out.push(x + spread * n);
            }
        }
    }
    out
}

fn centres() -> Vec<[f32; DIM]> {
    vec![
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [5.0, 0.0, 0.0, 1.0, 0.0, 0.0],
        [0.0, 5.0, 0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 5.0, 0.0, 0.0, 1.0],
    ]
}

#[test]
fn kmeans_finds_separated_clusters() {
    let c = centres();
    let s = clusters(&c, 500, 0.2, 1);
    let n = s.len() / DIM;
    let voc = Vocabulary::train(&s, DIM, &vec![1.0; n], 4, 42).unwrap();
    assert_eq!(voc.len(), 4);
    assert!(voc.converged, "Lloyd should converge on separated clusters");
    for centre in &c {
        let (_, d2) = nearest_exact(&voc.words, DIM, centre);
        assert!(
            d2.sqrt() < 0.05,
            "a word should sit on every centre, got {}",
            d2.sqrt()
        );
    }
}

#[test]
fn sigma_is_sigma_factor_times_the_median_nearest_word_distance() {
    let s = clusters(&centres(), 300, 0.5, 2);
    let n = s.len() / DIM;
    let voc = Vocabulary::train(&s, DIM, &vec![1.0; n], 8, 3).unwrap();
    let mut d: Vec<f32> = s
        .chunks_exact(DIM)
        .map(|x| nearest_exact(&voc.words, DIM, x).1.sqrt())
        .collect();
    d.sort_by(|a, b| a.total_cmp(b));
    // Lower median.
    let med = d[(n - 1) / 2];
    assert!(
        (voc.sigma - SIGMA_FACTOR * med).abs() <= 1e-4 * voc.sigma,
        "sigma {} vs {SIGMA_FACTOR} x median {}",
        voc.sigma,
        SIGMA_FACTOR * med
    );
}

#[test]
fn deterministic_for_seed_and_thread_count() {
    let s = clusters(&centres(), 3000, 1.5, 4); // 12k samples: several parallel chunks
    let n = s.len() / DIM;
    let w: Vec<f64> = (0..n).map(|i| 0.5 + (i % 5) as f64).collect();
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| Vocabulary::train(&s, DIM, &w, 16, 99).unwrap())
    };
    let a = run(1);
    let b = run(2);
    let c = run(3);
    assert_eq!(a, b);
    assert_eq!(a, c);
    let other = Vocabulary::train(&s, DIM, &w, 16, 100).unwrap();
    assert_ne!(a.words, other.words, "the seed should matter");
}

#[test]
fn tree_agrees_with_exact_scan() {
    for dim in [2usize, 3, 6, 8, 12, 20] {
        let mut rng = ChaCha8Rng::seed_from_u64(dim as u64);
        let words: Vec<f32> = (0..48 * dim).map(|_| rng.random::<f32>()).collect();
        let tree = WordSearch::with_tree(&words, dim, true);
        assert_eq!(tree.is_tree, [3, 6, 8, 12].contains(&dim), "dim {dim}");
        assert!(
            !WordSearch::new(&words, dim).is_tree,
            "48 words: the scan is faster"
        );
        for _ in 0..2000 {
            let x: Vec<f32> = (0..dim).map(|_| rng.random::<f32>() * 1.2 - 0.1).collect();
            let (i, d) = tree.nearest(&x);
            let (j, e) = nearest_exact(&words, dim, &x);
            assert!((d - e).abs() <= 1e-5 * e.max(1e-6), "dim {dim}: {d} vs {e}");
            if i != j {
                // Only an exact tie may pick another word.
                assert!((d - e).abs() <= 1e-6, "dim {dim}: word {i} vs {j}");
            }
        }
    }
}

#[test]
fn bag_sums_to_one_and_is_area_weighted() {
    let s = clusters(&centres(), 200, 0.3, 5);
    let n = s.len() / DIM;
    let voc = Vocabulary::train(&s, DIM, &vec![1.0; n], 4, 6).unwrap();
    let rows: Vec<f32> = s[..40 * DIM].to_vec();
    let areas: Vec<f64> = (0..40).map(|i| 0.1 + i as f64 * 0.01).collect();
    let bag = voc.bag_rows(&rows, &areas).unwrap();
    assert_eq!(bag.len(), 4);
    assert!((bag.iter().sum::<f32>() - 1.0).abs() < 1e-5);
    assert!(bag.iter().all(|x| *x >= 0.0));

    // "Remeshing": split every vertex into two with half the area each, and scale all
    // areas (a finer mesh of the same surface) — the bag must not change.
    let mut rows2 = Vec::new();
    let mut areas2 = Vec::new();
    for (r, a) in rows.chunks_exact(DIM).zip(&areas) {
        rows2.extend_from_slice(r);
        rows2.extend_from_slice(r);
        areas2.push(a * 0.5 * 7.0);
        areas2.push(a * 0.5 * 7.0);
    }
    let bag2 = voc.bag_rows(&rows2, &areas2).unwrap();
    for (x, y) in bag.iter().zip(&bag2) {
        assert!((x - y).abs() < 1e-6, "{x} vs {y}");
    }

    // A zero-area row does not count.
    let mut rows3 = rows.clone();
    rows3.extend_from_slice(&[100.0; DIM]);
    let mut areas3 = areas.clone();
    areas3.push(0.0);
    assert_eq!(voc.bag_rows(&rows3, &areas3).unwrap(), bag);

    // Area decides the weight: all area on cluster 0's points puts the mass on its word.
    let w0 = nearest_exact(&voc.words, DIM, &centres()[0]).0;
    let mut areas4 = vec![0.0; 40];
    for i in (0..40).step_by(4) {
        areas4[i] = 1.0;
    }
    let bag4 = voc.bag_rows(&rows, &areas4).unwrap();
    assert!(bag4[w0] > 0.95, "{bag4:?}");
}

#[test]
fn bag_rejects_bad_input() {
    let s = clusters(&centres(), 50, 0.3, 7);
    let n = s.len() / DIM;
    let voc = Vocabulary::train(&s, DIM, &vec![1.0; n], 4, 6).unwrap();
    let mut rows = s[..2 * DIM].to_vec();
    assert_eq!(voc.bag_rows(&rows, &[0.0, 0.0]), Err(VocabError::NoArea));
    assert!(matches!(
        voc.bag_rows(&rows, &[1.0]),
        Err(VocabError::Shape(_))
    ));
    rows[3] = f32::NAN;
    assert!(matches!(
        voc.bag_rows(&rows, &[1.0, 1.0]),
        Err(VocabError::NonFinite(_))
    ));
    assert!(matches!(
        voc.bag_rows(&s[..2 * DIM], &[1.0, f64::INFINITY]),
        Err(VocabError::NonFinite(_))
    ));
}

#[test]
fn train_rejects_bad_input() {
    let s = vec![0.0f32; 3 * DIM];
    assert!(matches!(
        Vocabulary::train(&s, DIM, &[1.0; 3], 4, 0),
        Err(VocabError::NotEnoughSamples { needed: 4, got: 3 })
    ));
    assert!(matches!(
        Vocabulary::train(&s, DIM, &[1.0; 2], 2, 0),
        Err(VocabError::Shape(_))
    ));
    let mut bad = s.clone();
    bad[0] = f32::INFINITY;
    assert!(matches!(
        Vocabulary::train(&bad, DIM, &[1.0; 3], 2, 0),
        Err(VocabError::NonFinite(_))
    ));
    // Identical samples: still V words (duplicates), a positive sigma, a valid vocabulary.
    let v = Vocabulary::train(&s, DIM, &[1.0; 3], 3, 0).unwrap();
    assert_eq!(v.len(), 3);
    assert!(v.validate().is_ok());
    let bag = v.bag_rows(&s[..DIM], &[1.0]).unwrap();
    assert!((bag.iter().sum::<f32>() - 1.0).abs() < 1e-6);
}

#[test]
fn weights_move_the_words() {
    // Two clusters; weight one 100x: with 1 word it lands near the heavy cluster.
    let c = [[0.0f32; DIM], [10.0; DIM]];
    let s = clusters(&c, 200, 0.1, 8);
    let n = s.len() / DIM;
    let w: Vec<f64> = (0..n)
        .map(|i| if i % 2 == 0 { 100.0 } else { 1.0 })
        .collect();
    let v = Vocabulary::train(&s, DIM, &w, 1, 0).unwrap();
    let expect = 10.0 * 1.0 / 101.0;
    for x in v.word(0) {
        assert!((x - expect).abs() < 0.05, "{x} vs {expect}");
    }
}

#[test]
fn distances() {
    let a = [0.5f32, 0.5, 0.0];
    let b = [0.0f32, 0.5, 0.5];
    let one = [1.0f32; 3];
    assert!((Distance::L1.eval(&a, &b, &one) - 1.0).abs() < 1e-7);
    assert!((Distance::L2.eval(&a, &b, &one) - 0.5f32.sqrt()).abs() < 1e-7);
    // Uniform idf: tf-idf is plain L1.
    assert!((Distance::TfIdf.eval(&a, &b, &one) - 1.0).abs() < 1e-6);
    // A word present everywhere (weight 0 would remove it): only the others count.
    let w = [1.0f32, 0.0, 1.0];
    assert!((Distance::TfIdf.eval(&a, &b, &w) - 2.0).abs() < 1e-6);
    assert_eq!(Distance::default(), Distance::L1);
    assert_eq!(Distance::parse("TF-IDF"), Some(Distance::TfIdf));
    assert_eq!(Distance::parse("l3"), None);
    for d in [
        Distance::L1,
        Distance::L2,
        Distance::TfIdf,
        Distance::Hellinger,
    ] {
        assert_eq!(Distance::parse(d.name()), Some(d));
    }
    // Hellinger: L2 between square roots, √(½ + ½) here.
    assert!((Distance::Hellinger.eval(&a, &b, &one) - 1.0).abs() < 1e-6);
    // Moving mass between words the query has costs less than putting it on a word it
    // lacks: L1 prefers x, Hellinger y.
    let q = [0.98f32, 0.02, 0.0];
    let x = [0.98f32, 0.0, 0.02];
    let y = [0.94f32, 0.06, 0.0];
    assert!(Distance::L1.eval(&q, &x, &one) < Distance::L1.eval(&q, &y, &one));
    assert!(Distance::Hellinger.eval(&q, &y, &one) < Distance::Hellinger.eval(&q, &x, &one));

    // idf: word 0 in every bag, word 2 in one of three.
    let bags = [
        vec![0.6f32, 0.4, 0.0],
        vec![0.5f32, 0.5, 0.0],
        vec![0.4f32, 0.0, 0.6],
    ];
    let f = idf(bags.iter().map(|b| b.as_slice()), 3);
    assert!((f[0] - 1.0).abs() < 1e-6);
    assert!((f[1] - ((4.0f64 / 3.0).ln() + 1.0) as f32).abs() < 1e-6);
    assert!((f[2] - (2.0f64.ln() + 1.0) as f32).abs() < 1e-6);
    assert!(f[2] > f[1] && f[1] > f[0]);
}

#[test]
fn standardised_words_do_not_depend_on_the_units_of_a_dimension() {
    // Two groups that differ only in the last dimension, whose values are 1000× smaller
    // than the others': plain k-means splits along the large dimensions and mixes them;
    // standardised k-means separates them, and scaling a dimension changes nothing.
    // Dimension 0 is uniform over 0..10, 1..4 are constant (factor 1), the last is
    // 0 or 0.01 (the group) plus a little noise. Standardised, four words split each
    // group in two; in plain units they split dimension 0 only and mix the groups.
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let n = 2000;
    let mut s = Vec::with_capacity(n * DIM);
    for i in 0..n {
        s.push(rng.random::<f32>() * 10.0);
        s.extend([1.0; DIM - 2]);
        s.push(if i % 2 == 0 { 0.0 } else { 0.01 } + rng.random::<f32>() * 1e-4);
    }
    let w = vec![1.0; n];
    let voc = Vocabulary::train_standardised(&s, DIM, &w, 4, 5).unwrap();
    voc.validate().unwrap();
    assert_eq!(voc.scale.len(), DIM);
    assert_eq!(voc.scale[1], 1.0);
    let plain = Vocabulary::train(&s, DIM, &w, 4, 5).unwrap();
    assert!(plain.scale.is_empty());
    // The group of each row, from its bag under each vocabulary: standardised words tell
    // the groups apart (bags of the two groups share little mass), plain ones do not.
    let group_bag = |voc: &Vocabulary, g: usize| {
        let rows: Vec<f32> = s
            .chunks_exact(DIM)
            .enumerate()
            .filter(|(i, _)| i % 2 == g)
            .flat_map(|(_, r)| r.iter().copied())
            .collect();
        voc.bag_rows(&rows, &vec![1.0; n / 2]).unwrap()
    };
    let d_std = Distance::L1.eval(&group_bag(&voc, 0), &group_bag(&voc, 1), &[]);
    let d_plain = Distance::L1.eval(&group_bag(&plain, 0), &group_bag(&plain, 1), &[]);
    assert!(
        d_std > 1.0 && d_plain < 0.3,
        "standardised {d_std}, plain {d_plain}"
    );
    // The same data with the last dimension in other units: the same bags.
    let s2: Vec<f32> = s
        .chunks_exact(DIM)
        .flat_map(|r| {
            let mut r = r.to_vec();
            r[DIM - 1] *= 1e4;
            r
        })
        .collect();
    let voc2 = Vocabulary::train_standardised(&s2, DIM, &w, 4, 5).unwrap();
    let a = voc.bag_rows(&s[..DIM * 10], &[1.0; 10]).unwrap();
    let b = voc2.bag_rows(&s2[..DIM * 10], &[1.0; 10]).unwrap();
    let d = Distance::L1.eval(&a, &b, &[]);
    assert!(d < 1e-3, "{d}");
}

#[test]
fn a_vocabulary_with_bad_scale_factors_is_refused() {
    let s = clusters(&centres(), 50, 0.2, 1);
    let n = s.len() / DIM;
    let mut voc = Vocabulary::train_standardised(&s, DIM, &vec![1.0; n], 4, 1).unwrap();
    voc.scale[2] = f32::NAN;
    assert!(voc.validate().is_err());
    voc.scale.pop();
    assert!(voc.validate().is_err());
}

#[test]
fn standardising_factors_are_one_over_the_weighted_spread() {
    use heatseek_index::vocab::standardising_scale;
    // Dimension 0: 0 and 2 with equal weight (sd 1); dimension 1: 0 and 4 (sd 2);
    // dimension 2 constant (factor 1). A zero-weight row does not count.
    let s = [0.0, 0.0, 3.0, 2.0, 4.0, 3.0, 100.0, 100.0, 100.0];
    let f = standardising_scale(&s, 3, &[1.0, 1.0, 0.0]);
    assert_eq!(f, vec![1.0, 0.5, 1.0]);
    // No dimension: no factor, and no panic.
    assert!(standardising_scale(&s, 0, &[1.0]).is_empty());
}

#[test]
fn one_rows_soft_assignment_is_its_bag() {
    // Standardised, so the scale factors are applied on both paths.
    let s = clusters(&centres(), 50, 0.2, 4);
    let n = s.len() / DIM;
    let voc = Vocabulary::train_standardised(&s, DIM, &vec![1.0; n], 4, 1).unwrap();
    let row = &s[DIM * 7..DIM * 8];
    let soft = voc.soft_assignment(row).unwrap();
    assert_eq!(soft.len(), 4);
    assert!((soft.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    let bag = voc.bag_rows(row, &[2.5]).unwrap();
    for (a, b) in soft.iter().zip(&bag) {
        assert!((*a as f32 - b).abs() < 1e-6, "{soft:?} vs {bag:?}");
    }
    assert!(matches!(
        voc.soft_assignment(&row[1..]),
        Err(VocabError::Shape(_))
    ));
    let mut bad = row.to_vec();
    bad[0] = f32::INFINITY;
    assert!(matches!(
        voc.soft_assignment(&bad),
        Err(VocabError::NonFinite(_))
    ));
}

/// Unstructured samples: uniform noise in `dim` dimensions, where words keep moving for
/// many iterations and samples near the boundary between two words are common.
fn uniform(n: usize, dim: usize, seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n * dim)
        .map(|_| rng.random::<f32>() * 4.0 - 2.0)
        .collect()
}

#[test]
fn bounded_assignments_give_the_scans_vocabulary() {
    // (samples, dim, words): clusters with fewer, equal and more words than clusters;
    // uniform noise in 6, 8 and 12 dimensions (12: over the tree's limit, so bounded at
    // any V); duplicated rows (ties between samples, words made of equal points).
    let mut cases: Vec<(Vec<f32>, usize, usize)> = vec![
        (clusters(&centres(), 400, 0.3, 3), DIM, 3),
        (clusters(&centres(), 400, 0.3, 4), DIM, 4),
        (clusters(&centres(), 400, 0.8, 5), DIM, 48),
        (uniform(6000, 6, 6), 6, 48),
        (uniform(6000, 8, 7), 8, 100),
        (uniform(3000, 12, 8), 12, 200),
    ];
    let mut dup = uniform(500, DIM, 9);
    dup.extend_from_within(..);
    cases.push((dup, DIM, 20));
    let mut most = 0;
    for (case, (s, dim, v)) in cases.iter().enumerate() {
        let n = s.len() / dim;
        // Some zero weights and a spread of positive ones.
        let w: Vec<f64> = (0..n)
            .map(|i| {
                if i % 17 == 0 {
                    0.0
                } else {
                    0.5 + (i % 7) as f64
                }
            })
            .collect();
        for seed in [1, 2] {
            let scan = Vocabulary::train_with(s, *dim, &w, *v, seed, Assignment::Scan).unwrap();
            most = most.max(scan.iterations);
            let bounded =
                Vocabulary::train_with(s, *dim, &w, *v, seed, Assignment::Bounded).unwrap();
            assert_eq!(scan, bounded, "case {case}, seed {seed}");
        }
    }
    // Long runs, where the bounds skip most samples, are among the cases.
    assert!(most >= 20, "longest training {most} iterations");
}

#[test]
fn a_query_in_pieces_under_hellinger_is_ranked_in_l1() {
    use heatseek_index::{shape_distance, LocalBags, PartBag, ShapeBags};
    let part = |b: [f32; 3], w: f32| PartBag {
        area_fraction: w,
        bag: b.to_vec(),
    };
    let q_parts = [part([0.98, 0.02, 0.0], 0.7), part([0.0, 0.5, 0.5], 0.3)];
    let q_local = LocalBags {
        bag: vec![0.2, 0.3, 0.5],
        parts: Vec::new(),
    };
    let l_local = LocalBags {
        bag: vec![0.5, 0.3, 0.2],
        parts: Vec::new(),
    };
    let l_bag = [0.94f32, 0.06, 0.0];
    let q = ShapeBags {
        bag: &[0.6, 0.2, 0.2],
        parts: &q_parts,
        local: Some(&q_local),
        views: &[],
        plane_views: &[],
        open: false,
    };
    let l = ShapeBags {
        bag: &l_bag,
        parts: &[],
        local: Some(&l_local),
        views: &[],
        plane_views: &[],
        open: false,
    };
    let one = [1.0f32; 3];
    let got = shape_distance(Distance::Hellinger, true, q, l, &one);
    // min(L1 of the local bags = 0.6, L1 of the first part against the whole = 0.08).
    let want = Distance::L1
        .eval(&q_local.bag, &l_local.bag, &one)
        .min(Distance::L1.eval(&q_parts[0].bag, &l_bag, &one));
    assert!((got - want).abs() < 1e-6, "{got} vs {want}");
    assert!((want - 0.08).abs() < 1e-6);
    // A one-part query is ranked in Hellinger.
    let one_part = ShapeBags::whole(&q_parts[0].bag);
    let got = shape_distance(Distance::Hellinger, true, one_part, l, &one);
    let want = Distance::Hellinger.eval(&q_parts[0].bag, &l_bag, &one);
    assert!((got - want).abs() < 1e-6, "{got} vs {want}");
}

#[test]
fn plane_views_meet_open_one_part_queries_and_not_pieces() {
    use heatseek_index::{pieces_through_views, shape_distance, PartBag, ShapeBags};
    let one = [1.0f32; 3];
    let whole = [0.1f32, 0.1, 0.8];
    let disc = vec![vec![0.1f32, 0.6, 0.3]];
    let plane = vec![vec![0.7f32, 0.2, 0.1]];
    let l = ShapeBags {
        bag: &whole,
        parts: &[],
        local: None,
        views: &disc,
        plane_views: &plane,
        open: false,
    };
    let d = Distance::L1;
    // An open one-part query next to the plane view finds it.
    let q_bag = [0.68f32, 0.22, 0.1];
    let open = ShapeBags {
        open: true,
        ..ShapeBags::whole(&q_bag)
    };
    let got = shape_distance(d, true, open, l, &one);
    assert!(
        (got - d.eval(&q_bag, &plane[0], &one)).abs() < 1e-6,
        "{got}"
    );
    assert!(got < 0.05);
    // Closed, it does not meet views at all.
    let closed = ShapeBags::whole(&q_bag);
    let got = shape_distance(d, true, closed, l, &one);
    assert!((got - d.eval(&q_bag, &whole, &one)).abs() < 1e-6, "{got}");
    // A query's pieces meet the disc views and the whole, never the plane views.
    let parts = [PartBag {
        area_fraction: 1.0,
        bag: q_bag.to_vec(),
    }];
    let got = pieces_through_views(d, &parts, l, &one);
    let want = d
        .eval(&q_bag, &disc[0], &one)
        .min(d.eval(&q_bag, &whole, &one));
    assert!((got - want).abs() < 1e-6, "{got} vs {want}");
    assert!(got > 0.5);
}
