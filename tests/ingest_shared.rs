//! Ingest of real pose meshes (cat, horse, lion): counts, labels and parameters read back,
//! byte-identical for 1 and 2 jobs, add/remove round trip, and query/ingest bag identity.
//! On the 9 bundled fixtures, and on the 31 shared poses as an extra. One test per data
//! set, because every full ingest costs one eigensolve per mesh.

use heatseek_index::Index;
use heatseek_ingest::{add_files, ingest_dir, remove_paths, IngestOptions};
use heatseek_suite::{fixtures, shared, Data};

#[test]
fn fixture_poses_index_round_trips_and_is_deterministic() {
    round_trip(&fixtures(), [3, 3, 3]);
}

#[test]
fn extra_shared_poses_index_round_trips_and_is_deterministic() {
    let Some(shared) = shared() else { return };
    round_trip(&shared, [10, 11, 10]);
}

/// `counts`: poses of cat, horse, lion.
fn round_trip(data: &Data, counts: [usize; 3]) {
    let root = data.poses_dir();
    let n: usize = counts.iter().sum();
    assert_eq!(data.poses().len(), n);
    let ext = data.ext;
    let tmp = tempfile::tempdir().unwrap();
    let opts = |jobs: usize, cache: &str| IngestOptions {
        jobs,
        cache_dir: Some(tmp.path().join(cache)),
        ..Default::default()
    };

    let (index, summary) = ingest_dir(&root, &opts(2, "cache2")).unwrap();
    assert_eq!(summary.indexed, n, "{:?}", summary.skipped);
    assert!(summary.skipped.is_empty());
    assert_eq!(summary.computed, n);
    assert!(
        summary.out_of_window.is_empty(),
        "every pose mesh must fit the chosen window over 0.01x..100x: {:?}",
        summary.out_of_window
    );
    let path = tmp.path().join("poses.hsx");
    index.save(&path).unwrap();
    let back = Index::open(&path).unwrap();
    assert_eq!(back, index);
    assert_eq!(
        back.class_counts(),
        vec![
            ("cat".to_string(), counts[0]),
            ("horse".to_string(), counts[1]),
            ("lion".to_string(), counts[2])
        ]
    );
    assert_eq!(back.params.vocab_size, 48);
    assert_eq!(back.params.descriptor.spectrum.k, 100);
    assert_eq!(back.params.descriptor.sihks.window, summary.window.unwrap());
    let cat = back
        .shape_by_path(&format!("cat/cat-reference.{ext}"))
        .unwrap();
    assert_eq!(
        (cat.class.as_str(), cat.vertices, cat.components),
        ("cat", 7207, 1)
    );
    // The measured cat band (DESIGN.md: about [-18.4, -1.4] in absolute time), stored in
    // the index's area-normalised time: shifted by -log2 of the cat's area.
    let (mesh, _) = heatseek_mesh::load(&root.join(&cat.path)).unwrap();
    let shift = mesh.total_area().log2();
    assert!(
        (cat.band.0 + shift + 18.4).abs() < 0.3 && (cat.band.1 + shift + 1.4).abs() < 0.3,
        "{:?} (area 2^{shift:.2})",
        cat.band
    );

    // One job, computed afresh (own cache): byte-identical.
    let (one, s1) = ingest_dir(&root, &opts(1, "cache1")).unwrap();
    assert_eq!(s1.computed, n);
    assert!(
        one.to_bytes().unwrap() == index.to_bytes().unwrap(),
        "jobs 1 vs 2 differ"
    );

    // Query path == ingest path, bit for bit.
    let (mesh, _) = heatseek_mesh::load(&data.pose("horse", "02")).unwrap();
    let b = index.bag_for_mesh(&mesh).unwrap();
    let stored = index
        .shape_by_path(&format!("horse/horse-02.{ext}"))
        .unwrap();
    assert!(b.bag == stored.bag);
    assert!(b.fits_window);

    // add a scaled cat, then remove it: the others' bags and the file come back.
    let (mut big, _) = heatseek_mesh::load(&data.pose("cat", "reference")).unwrap();
    heatseek_mesh::transform::scale(&mut big, 7.0);
    let extra = tmp.path().join("cat-x7.obj");
    heatseek_mesh::io::write(&extra, &big, heatseek_mesh::io::Format::Obj).unwrap();
    let mut grown = index.clone();
    let s = add_files(
        &mut grown,
        &[(extra, "extra/cat-x7.obj".into(), "cat".into())],
        &opts(2, "cache2"),
    )
    .unwrap();
    assert_eq!(s.indexed, 1);
    assert_eq!(grown.shapes.len(), n + 1);
    // Area-normalised time: a scaled shape's band does not move, so the 7x cat fits the
    // window as every pose does (in absolute time 7x plus the promised 100x fell outside).
    assert!(s.out_of_window.is_empty(), "{:?}", s.out_of_window);
    for r in &index.shapes {
        assert_eq!(grown.shape_by_path(&r.path).unwrap().bag, r.bag);
    }
    // Scale invariance through the whole pipeline: the 7x cat lands next to its original.
    let x7 = grown.shape_by_path("extra/cat-x7.obj").unwrap();
    let l1 = |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f32>();
    let to_ref = l1(&x7.bag, &cat.bag);
    let to_horse = l1(
        &x7.bag,
        &index
            .shape_by_path(&format!("horse/horse-reference.{ext}"))
            .unwrap()
            .bag,
    );
    assert!(
        to_ref < 0.05 && to_ref < to_horse / 5.0,
        "x7 cat: {to_ref} to cat, {to_horse} to horse"
    );
    assert!(x7.fits_window);
    assert!(remove_paths(&mut grown, &["extra/cat-x7.obj".into()]).is_empty());
    assert!(grown.to_bytes().unwrap() == index.to_bytes().unwrap());
}
