//! The index file: round trip, corruption (truncation, byte flips), wrong magic, future
//! versions, and crash safety of the writer — on a hand-built index (no meshes needed).

use heatseek_index::format::{Fault, HEADER_LEN};
use heatseek_index::{
    Distance, FormatError, Index, IndexError, IndexParams, PartBag, ShapeRecord, Skipped,
    Vocabulary, INDEX_FORMAT,
};
use proptest::prelude::*;

fn index(n: usize, seed: u64) -> Index {
    let dim = 6;
    let samples: Vec<f32> = (0..600 * dim)
        .map(|i| ((i as u64 * 2654435761 + seed) % 1000) as f32 / 1000.0)
        .collect();
    let params = IndexParams {
        vocab_size: 8,
        distance: Distance::TfIdf,
        ..Default::default()
    };
    let vocabulary = Vocabulary::train(&samples, dim, &vec![1.0; 600], 8, seed).unwrap();
    let shapes: Vec<ShapeRecord> = (0..n)
        .map(|i| {
            let rows = &samples[i * 10 * dim..(i + 1) * 10 * dim];
            ShapeRecord {
                id: i as u32,
                path: format!("class{}/shape-{i:03}.obj", i % 3),
                class: format!("class{}", i % 3),
                vertices: 10,
                faces: 16,
                components: 1,
                bag: vocabulary.bag_rows(rows, &[1.0; 10]).unwrap(),
                // Every third shape has two parts (its first 4 and last 6 rows).
                parts: if i % 3 == 0 {
                    vec![
                        PartBag {
                            area_fraction: 0.6,
                            bag: vocabulary.bag_rows(&rows[4 * dim..], &[1.0; 6]).unwrap(),
                        },
                        PartBag {
                            area_fraction: 0.4,
                            bag: vocabulary.bag_rows(&rows[..4 * dim], &[1.0; 4]).unwrap(),
                        },
                    ]
                } else {
                    Vec::new()
                },
                local: None,
                band: (-18.0, -1.5),
                fits_window: true,
                content_hash: format!("{i:064x}"),
                // Every other shape has two partial views (rows 2.. and ..8), and is open.
                views: if i % 2 == 0 {
                    vec![
                        vocabulary.bag_rows(&rows[2 * dim..], &[1.0; 8]).unwrap(),
                        vocabulary.bag_rows(&rows[..8 * dim], &[1.0; 8]).unwrap(),
                    ]
                } else {
                    Vec::new()
                },
                // And one plane view (rows 1..9).
                plane_views: if i % 2 == 0 {
                    vec![vocabulary.bag_rows(&rows[dim..9 * dim], &[1.0; 8]).unwrap()]
                } else {
                    Vec::new()
                },
                open_boundary: if i % 2 == 0 { 1.5 } else { 0.0 },
            }
        })
        .collect();
    let mut idx = Index {
        params,
        vocabulary,
        local_vocabulary: None,
        shapes,
        skipped: vec![Skipped {
            path: "bad.obj".into(),
            reason: "line 3: vertex has 2 coordinates".into(),
        }],
        idf: Vec::new(),
    };
    idx.refresh_idf();
    idx
}

#[test]
fn save_open_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("lib.hsx");
    let idx = index(20, 1);
    idx.save(&p).unwrap();
    let back = Index::open(&p).unwrap();
    assert_eq!(back, idx);
    assert_eq!(back.params.distance, Distance::TfIdf);
    assert_eq!(
        back.class_counts(),
        vec![
            ("class0".to_string(), 7),
            ("class1".to_string(), 7),
            ("class2".to_string(), 6)
        ]
    );
    // Saving twice gives identical bytes (no timestamps).
    assert_eq!(std::fs::read(&p).unwrap(), idx.to_bytes().unwrap());
}

fn format_err(r: Result<Index, IndexError>) -> FormatError {
    match r {
        Err(IndexError::Format { source, .. }) => source,
        other => panic!("expected a format error, got {other:?}"),
    }
}

#[test]
fn truncation_anywhere_is_refused() {
    let bytes = index(5, 2).to_bytes().unwrap();
    let p = std::path::Path::new("lib.hsx");
    // Every offset in the header, then a spread through the body.
    let mut cuts: Vec<usize> = (0..=HEADER_LEN + 8).collect();
    cuts.extend((HEADER_LEN..bytes.len()).step_by(7));
    cuts.push(bytes.len() - 1);
    for cut in cuts {
        let e = format_err(Index::from_bytes(&bytes[..cut], p));
        assert!(matches!(e, FormatError::Truncated { .. }), "cut {cut}: {e}");
        assert!(e.to_string().contains("truncated"));
    }
}

#[test]
fn wrong_magic_and_future_version_have_their_own_messages() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("lib.hsx");
    let bytes = index(3, 3).to_bytes().unwrap();

    std::fs::write(&p, b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n").unwrap();
    let e = Index::open(&p).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("not a heatseek index"), "{msg}");
    assert!(msg.contains("lib.hsx"), "the message names the file: {msg}");

    let mut future = bytes.clone();
    let next = INDEX_FORMAT.version + 1;
    future[8..12].copy_from_slice(&next.to_le_bytes());
    std::fs::write(&p, &future).unwrap();
    let e = Index::open(&p).unwrap_err();
    assert!(
        e.to_string()
            .contains(&format!("newer heatseek: format version {next}")),
        "{e}"
    );

    let mut flipped = bytes.clone();
    flipped[HEADER_LEN + 10] ^= 1;
    std::fs::write(&p, &flipped).unwrap();
    let e = Index::open(&p).unwrap_err();
    assert!(e.to_string().contains("checksum mismatch"), "{e}");

    std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
    assert!(Index::open(&p)
        .unwrap_err()
        .to_string()
        .contains("truncated"));

    let e = Index::open(&dir.path().join("missing.hsx")).unwrap_err();
    assert!(matches!(e, IndexError::Io { .. }));
}

#[test]
fn an_index_older_than_version_6_is_refused_with_how_to_rebuild_it() {
    // Version 6 added `IndexParams::standardise` and `Vocabulary::scale` (and 8 SI-HKS
    // bins by default), version 7 `Distance::Hellinger` (same layout, so 6 is still read),
    // version 8 the partial views (6 and 7 are read without them), version 9 the plane
    // views (8 is read without them), version 10 the local weight cap (9 is read without
    // it); 5 and older are refused.
    assert_eq!((INDEX_FORMAT.version, INDEX_FORMAT.oldest), (10, 6));
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("old.hsx");
    for found in [1u32, 2, 3, 4, 5] {
        let mut old = index(3, 3).to_bytes().unwrap();
        old[8..12].copy_from_slice(&found.to_le_bytes());
        std::fs::write(&p, &old).unwrap();
        let e = Index::open(&p).unwrap_err();
        assert!(
            matches!(e, IndexError::Outdated { found: f, supported: 10, .. } if f == found),
            "{e:?}"
        );
        let msg = e.to_string();
        assert!(msg.contains("old.hsx"), "{msg}");
        assert!(msg.contains(&format!("version {found}")), "{msg}");
        assert!(msg.contains("heatseek index DIR -o LIB.hsx"), "{msg}");
    }
}

/// The current layout under an older version number is refused, not misread.
fn assert_current_layout_refused_as(version: u32) {
    let relabelled = heatseek_index::format::encode(
        &heatseek_index::format::Kind {
            version,
            ..INDEX_FORMAT
        },
        &index(4, 5),
    )
    .unwrap();
    assert!(
        Index::from_bytes(&relabelled, std::path::Path::new("x.hsx")).is_err(),
        "version {version}"
    );
}

#[test]
fn version_6_to_9_indexes_are_read_as_they_are_without_what_came_later() {
    // What a version 6 build wrote: the layout before views, distance L1 (its default);
    // version 7 the same layout with Hellinger.
    for (version, distance) in [(6, Distance::L1), (7, Distance::Hellinger)] {
        let mut old = index(4, 5);
        old.params.descriptor.local.weight_cap = 0.0;
        old.params.distance = distance;
        old.params.views = heatseek_index::ViewParams::NONE;
        for s in &mut old.shapes {
            s.views.clear();
            s.plane_views.clear();
            s.open_boundary = 0.0;
        }
        let bytes = heatseek_index::legacy::encode_before_views(&old, version).unwrap();
        let back = Index::from_bytes(&bytes, std::path::Path::new("old.hsx")).unwrap();
        assert_eq!(back, old, "version {version}");
        assert_eq!(back.params.distance, distance);
        assert_current_layout_refused_as(version);
    }
    // What a version 8 build wrote: disc views and boundaries, no plane views.
    let mut v8 = index(4, 5);
    v8.params.descriptor.local.weight_cap = 0.0;
    v8.params.views.plane_fraction = 0.0;
    for s in &mut v8.shapes {
        s.plane_views.clear();
    }
    assert!(!v8.shapes[0].views.is_empty());
    let bytes = heatseek_index::legacy::encode_before_planes(&v8).unwrap();
    let back = Index::from_bytes(&bytes, std::path::Path::new("v8.hsx")).unwrap();
    assert_eq!(back, v8);
    assert_current_layout_refused_as(8);
    // What a version 9 build wrote: plane views, local weights uncapped.
    let mut v9 = index(4, 5);
    assert!(!v9.shapes[0].plane_views.is_empty());
    let bytes = heatseek_index::legacy::encode_before_weight_cap(&v9).unwrap();
    let back = Index::from_bytes(&bytes, std::path::Path::new("v9.hsx")).unwrap();
    assert_eq!(back.params.descriptor.local.weight_cap, 0.0);
    v9.params.descriptor.local.weight_cap = 0.0;
    assert_eq!(back, v9);
    assert_current_layout_refused_as(9);
    // Version 10 keeps the weight cap.
    let v10 = index(4, 5);
    assert!(v10.params.descriptor.local.weight_cap > 0.0);
    let back =
        Index::from_bytes(&v10.to_bytes().unwrap(), std::path::Path::new("v10.hsx")).unwrap();
    assert_eq!(back, v10);
    // New indexes rank with Hellinger; the absolute-time preset keeps L1.
    assert_eq!(IndexParams::default().distance, Distance::Hellinger);
    assert_eq!(IndexParams::absolute_time().distance, Distance::L1);
}

#[test]
fn bad_part_bags_are_refused() {
    let path = std::path::Path::new("x.hsx");
    let ok = index(6, 5);
    assert!(!ok.shapes[0].parts.is_empty());
    Index::from_bytes(&ok.to_bytes().unwrap(), path).unwrap();
    let mut idx = ok.clone();
    idx.shapes[0].parts[1].bag.pop();
    let e = Index::from_bytes(&idx.to_bytes().unwrap(), path).unwrap_err();
    assert!(e.to_string().contains("part 1 has a bag of 7"), "{e}");
    let mut idx = ok.clone();
    idx.shapes[3].parts[0].bag[2] = -0.5;
    let e = Index::from_bytes(&idx.to_bytes().unwrap(), path).unwrap_err();
    assert!(e.to_string().contains("not a distribution"), "{e}");
    let mut idx = ok.clone();
    idx.shapes[3].parts[0].bag[2] = f32::NAN;
    assert!(Index::from_bytes(&idx.to_bytes().unwrap(), path).is_err());
    let mut idx = ok.clone();
    idx.shapes[0].parts[0].area_fraction = f32::INFINITY;
    assert!(Index::from_bytes(&idx.to_bytes().unwrap(), path).is_err());
    let mut idx = ok;
    let p = idx.shapes[0].parts[0].clone();
    idx.shapes[0].parts = vec![p; 9];
    let e = Index::from_bytes(&idx.to_bytes().unwrap(), path).unwrap_err();
    assert!(e.to_string().contains("at most 8"), "{e}");
}

#[test]
fn bags_that_are_not_distributions_are_refused() {
    // Finite but huge entries made distances overflow to infinity (an index_file fuzz
    // finding, fuzz/regressions/index_file/infinite_distance): a stored bag is a
    // distribution, and so are its part and local bags; idf weights are bounded.
    let path = std::path::Path::new("x.hsx");
    let ok = index(6, 5);
    let refused = |idx: Index, what: &str| {
        let e = Index::from_bytes(&idx.to_bytes().unwrap(), path).unwrap_err();
        assert!(matches!(e, IndexError::Invalid { .. }), "{what}: {e}");
        assert!(e.to_string().contains(what), "{what}: {e}");
    };
    let mut idx = ok.clone();
    idx.shapes[1].bag[0] = 1e30;
    refused(idx, "not a distribution");
    let mut idx = ok.clone();
    idx.shapes[1].bag.iter_mut().for_each(|x| *x *= 1.5);
    refused(idx, "not a distribution");
    let mut idx = ok.clone();
    idx.shapes[0].parts[1].bag[3] = 2.0;
    refused(idx, "part 1 has a bag that is not a distribution");
    let mut idx = ok.clone();
    idx.idf[0] = 1e30;
    refused(idx, "idf");
    // Rounding is not refused: a bag summing to 1 + 1e-5 is read.
    let mut idx = ok;
    let b = &mut idx.shapes[2].bag;
    let i = (0..b.len()).find(|&i| b[i] > 0.0).unwrap();
    b[i] += 1e-5;
    Index::from_bytes(&idx.to_bytes().unwrap(), path).unwrap();
}

#[test]
fn consistent_checksum_but_inconsistent_contents_is_refused() {
    let mut idx = index(4, 4);
    idx.shapes[2].bag.pop();
    let bytes = idx.to_bytes().unwrap();
    let e = Index::from_bytes(&bytes, std::path::Path::new("x.hsx")).unwrap_err();
    assert!(matches!(e, IndexError::Invalid { .. }), "{e}");
    let mut idx = index(4, 4);
    idx.shapes[3].id = 0;
    let e = Index::from_bytes(&idx.to_bytes().unwrap(), std::path::Path::new("x.hsx"));
    assert!(e.unwrap_err().to_string().contains("duplicate shape id"));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]
    #[test]
    fn random_corruption_is_an_error_never_a_panic(
        flips in prop::collection::vec((any::<prop::sample::Index>(), 1u8..=255), 1..6),
        cut in prop::option::of(any::<prop::sample::Index>()),
    ) {
        let bytes = index(6, 5).to_bytes().unwrap();
        let mut b = bytes.clone();
        for (i, x) in &flips {
            let at = i.index(b.len());
            b[at] ^= x;
        }
        if let Some(c) = cut {
            b.truncate(c.index(b.len()));
        }
        prop_assert!(b != bytes);
        prop_assert!(Index::from_bytes(&b, std::path::Path::new("x.hsx")).is_err());
    }
}

#[test]
fn interrupted_save_leaves_the_previous_index_loadable_and_unchanged() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("lib.hsx");
    let old = index(10, 6);
    old.save(&p).unwrap();
    let old_bytes = std::fs::read(&p).unwrap();
    let new = index(30, 7);
    let len = new.to_bytes().unwrap().len();
    for after in [0, 5, HEADER_LEN, len / 3, len - 1] {
        let r = new.save_with_fault(
            &p,
            Fault {
                after_bytes: Some(after),
            },
        );
        assert!(r.is_err(), "fault after {after}");
        assert_eq!(std::fs::read(&p).unwrap(), old_bytes);
        assert_eq!(Index::open(&p).unwrap(), old);
    }
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(left.len(), 1, "temporary files removed");
    new.save(&p).unwrap();
    assert_eq!(Index::open(&p).unwrap(), new);
}

#[test]
fn bad_view_bags_are_refused() {
    let path = std::path::Path::new("x.hsx");
    let ok = index(4, 5);
    let mut idx = ok.clone();
    idx.shapes[0].views[1].pop();
    let e = Index::from_bytes(&idx.to_bytes().unwrap(), path).unwrap_err();
    assert!(e.to_string().contains("view 1 has a bag of 7"), "{e}");
    let mut idx = ok.clone();
    idx.shapes[2].views[0][3] = f32::INFINITY;
    let e = Index::from_bytes(&idx.to_bytes().unwrap(), path).unwrap_err();
    assert!(e.to_string().contains("not a distribution"), "{e}");
    let mut idx = ok;
    let v = idx.shapes[0].views[0].clone();
    idx.shapes[0].views = vec![v; heatseek_index::views::MAX_VIEWS + 1];
    let e = Index::from_bytes(&idx.to_bytes().unwrap(), path).unwrap_err();
    assert!(e.to_string().contains("view bags (at most"), "{e}");
}
