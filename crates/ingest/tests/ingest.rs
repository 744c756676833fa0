//! The ingest pipeline on small synthetic libraries (icospheres and ellipsoids, 162
//! vertices each): determinism, cache, labels, add/remove, broken files.

use std::path::{Path, PathBuf};

use heatseek_index::Index;
use heatseek_ingest::{add_files, ingest_dir, remove_paths, scan_dir, IngestError, IngestOptions};
use heatseek_mesh::io::{write, Format};
use heatseek_mesh::subdivide::icosphere;
use heatseek_mesh::transform::{rotate, translate};
use heatseek_mesh::TriMesh;

/// An ellipsoid with semi-axes (a, b, c) from the level-2 icosphere, slightly bent by
/// `bend` so that shapes of one class differ.
fn ellipsoid(a: f64, b: f64, c: f64, bend: f64) -> TriMesh {
    let mut m = icosphere(2);
    for p in m.positions.iter_mut() {
        let x = p[0] * a;
        *p = [x, p[1] * b + bend * x * x, p[2] * c];
    }
    m
}

/// Two classes of four shapes each: "round/" (near-spheres) and "long/" (cigars).
fn make_library(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for (class, axes) in [("round", (1.0, 1.0, 0.9)), ("long", (3.0, 0.6, 0.5))] {
        std::fs::create_dir_all(dir.join(class)).unwrap();
        for i in 0..4 {
            let mut m = ellipsoid(axes.0, axes.1, axes.2, 0.05 * i as f64);
            rotate(&mut m, [0.0, 0.0, 1.0], 0.3 * i as f64);
            translate(&mut m, [i as f64, 0.0, 0.0]);
            let fmt = [Format::Obj, Format::Off, Format::Ply, Format::Stl][i];
            let p = dir
                .join(class)
                .join(format!("{class}-{i}.{}", fmt.extension()));
            write(&p, &m, fmt).unwrap();
            out.push(p);
        }
    }
    out
}

fn opts(jobs: usize, cache: Option<PathBuf>) -> IngestOptions {
    IngestOptions {
        jobs,
        cache_dir: cache,
        ..Default::default()
    }
}

#[test]
fn scan_is_sorted_recursive_and_labels_by_folder() {
    let dir = tempfile::tempdir().unwrap();
    make_library(dir.path());
    std::fs::create_dir_all(dir.path().join("long/deeper")).unwrap();
    std::fs::write(dir.path().join("long/deeper/x.OBJ"), "v 0 0 0\n").unwrap();
    std::fs::write(dir.path().join("notes.txt"), "not a mesh").unwrap();
    std::fs::write(dir.path().join("top.off"), "OFF\n0 0 0\n").unwrap();
    let files = scan_dir(dir.path()).unwrap();
    let rels: Vec<&str> = files.iter().map(|f| f.1.as_str()).collect();
    let mut sorted = rels.clone();
    sorted.sort();
    assert_eq!(rels, sorted);
    assert_eq!(files.len(), 10);
    let deeper = files.iter().find(|f| f.1 == "long/deeper/x.OBJ").unwrap();
    assert_eq!(deeper.2, "long/deeper");
    let top = files.iter().find(|f| f.1 == "top.off").unwrap();
    assert_eq!(top.2, "unlabelled");
}

#[test]
fn deterministic_across_jobs_and_cache_and_reruns() {
    let dir = tempfile::tempdir().unwrap();
    let lib = dir.path().join("lib");
    make_library(&lib);
    let cache = dir.path().join("cache");

    let (a, sa) = ingest_dir(&lib, &opts(1, None)).unwrap();
    let (b, sb) = ingest_dir(&lib, &opts(2, Some(cache.clone()))).unwrap();
    let (c, sc) = ingest_dir(&lib, &opts(2, Some(cache.clone()))).unwrap();
    assert_eq!(sa.indexed, 8, "{:?}", sa.skipped);
    assert!(sa.skipped.is_empty());
    assert_eq!((sb.computed, sb.cache_hits), (8, 0));
    assert_eq!(
        (sc.computed, sc.cache_hits),
        (0, 8),
        "rerun must hit the cache"
    );
    let (ab, bb, cb) = (
        a.to_bytes().unwrap(),
        b.to_bytes().unwrap(),
        c.to_bytes().unwrap(),
    );
    assert!(ab == bb, "jobs 1 vs 2 differ");
    assert!(bb == cb, "cache hit vs computed differ");

    // Counts, labels and parameters read back from the file.
    let path = dir.path().join("lib.hsx");
    a.save(&path).unwrap();
    let back = Index::open(&path).unwrap();
    assert_eq!(back, a);
    assert_eq!(
        back.class_counts(),
        vec![("long".to_string(), 4), ("round".to_string(), 4)]
    );
    assert_eq!(back.params.vocab_size, 48);
    assert_eq!(back.vocabulary.len(), 48);
    assert_eq!(back.params.descriptor.sihks.window, sa.window.unwrap());
    assert_eq!(sa.window_source, "area-normalised");
    let ids: Vec<u32> = back.shapes.iter().map(|s| s.id).collect();
    assert_eq!(ids, (0..8).collect::<Vec<_>>());
    for s in &back.shapes {
        assert_eq!(s.vertices, 162);
        assert_eq!(s.components, 1);
        assert!((s.bag.iter().sum::<f32>() - 1.0).abs() < 1e-5);
        assert!(s.fits_window, "{}: band {:?}", s.path, s.band);
    }
    assert!(sa.out_of_window.is_empty());
}

#[test]
fn bag_for_mesh_reproduces_the_stored_bag_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let files = make_library(dir.path());
    let (index, _) = ingest_dir(dir.path(), &opts(2, None)).unwrap();
    for f in [&files[0], &files[5]] {
        let (mesh, _) = heatseek_mesh::load(f).unwrap();
        let rel = heatseek_ingest::relative(dir.path(), f);
        let stored = index.shape_by_path(&rel).unwrap();
        let fresh = index.bag_for_mesh(&mesh).unwrap();
        assert!(fresh.bag == stored.bag, "{rel}");
        assert_eq!(fresh.band, stored.band);
        assert!(fresh.fits_window);
    }
}

#[test]
fn incremental_reindex_computes_only_new_files() {
    let dir = tempfile::tempdir().unwrap();
    let lib = dir.path().join("lib");
    make_library(&lib);
    let cache = dir.path().join("cache");
    let (_, s1) = ingest_dir(&lib, &opts(2, Some(cache.clone()))).unwrap();
    assert_eq!(s1.computed, 8);
    for i in 0..2 {
        let m = ellipsoid(1.0, 1.1, 0.95, 0.02 * i as f64);
        write(&lib.join(format!("round/new-{i}.obj")), &m, Format::Obj).unwrap();
    }
    let (idx, s2) = ingest_dir(&lib, &opts(2, Some(cache))).unwrap();
    assert_eq!(s2.window, s1.window, "similar shapes must keep the window");
    assert_eq!((s2.computed, s2.cache_hits), (2, 8));
    assert_eq!(idx.shapes.len(), 10);
}

#[test]
fn add_then_remove_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let lib = dir.path().join("lib");
    make_library(&lib);
    let (orig, _) = ingest_dir(&lib, &opts(2, None)).unwrap();
    let mut idx = orig.clone();

    let extra = dir.path().join("extra.ply");
    write(&extra, &ellipsoid(2.0, 1.0, 1.0, 0.1), Format::Ply).unwrap();
    let s = add_files(
        &mut idx,
        &[(extra.clone(), "more/extra.ply".into(), "more".into())],
        &opts(1, None),
    )
    .unwrap();
    assert_eq!(s.indexed, 1);
    assert_eq!(s.window_source, "index");
    assert_eq!(idx.shapes.len(), 9);
    let rec = idx.shape_by_path("more/extra.ply").unwrap();
    assert_eq!(rec.id, 8);
    assert_eq!(rec.class, "more");
    assert_eq!(idx.vocabulary, orig.vocabulary);
    assert_eq!(idx.params, orig.params);
    for s in &orig.shapes {
        assert_eq!(idx.shape_by_path(&s.path).unwrap(), s);
    }
    // The added shape's bag is what bag_for_mesh gives for it.
    let (m, _) = heatseek_mesh::load(&extra).unwrap();
    assert!(idx.bag_for_mesh(&m).unwrap().bag == rec.bag);

    let missing = remove_paths(&mut idx, &["more/extra.ply".into(), "nope.obj".into()]);
    assert_eq!(missing, vec!["nope.obj".to_string()]);
    assert_eq!(
        idx, orig,
        "add then remove must give the original index back"
    );
    assert!(idx.to_bytes().unwrap() == orig.to_bytes().unwrap());
}

#[test]
fn broken_files_are_skipped_and_listed() {
    let dir = tempfile::tempdir().unwrap();
    make_library(dir.path());
    let bad_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../mesh/tests/bad");
    let mut bad = Vec::new();
    std::fs::create_dir_all(dir.path().join("broken")).unwrap();
    for e in std::fs::read_dir(&bad_dir).unwrap() {
        let p = e.unwrap().path();
        let ext = p.extension().and_then(|x| x.to_str()).unwrap_or("");
        if ["obj", "off", "ply", "stl"].contains(&ext) {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            std::fs::copy(&p, dir.path().join("broken").join(&name)).unwrap();
            bad.push(format!("broken/{name}"));
        }
    }
    assert!(
        bad.len() >= 20,
        "bad-input corpus missing at {}",
        bad_dir.display()
    );
    // Plus a dangling symlink named like a mesh (not a file: the walk leaves it out).

    #[cfg(unix)]
    {
        std::os::unix::fs::symlink("/nonexistent/x.obj", dir.path().join("broken/dangling.obj"))
            .unwrap();
    }
    let (idx, s) = ingest_dir(dir.path(), &opts(2, None)).unwrap();
    // A file the loader repairs (a tetrahedron with a duplicate face, a quad, a welded
    // STL) is a coarse but good mesh: refined and indexed. What the loader refuses is
    // skipped. Either way, once.
    let listed: Vec<&str> = s.skipped.iter().map(|k| k.path.as_str()).collect();
    let indexed: Vec<&str> = idx.shapes.iter().map(|r| r.path.as_str()).collect();
    let mut repaired = 0;
    for b in &bad {
        let loads = heatseek_mesh::load(&dir.path().join(b)).is_ok();
        repaired += loads as usize;
        let (i, k) = (
            indexed.iter().filter(|p| **p == b).count(),
            listed.iter().filter(|p| **p == b).count(),
        );
        assert_eq!((i, k), (loads as usize, !loads as usize), "{b}");
    }
    assert!(
        repaired > 0 && repaired < bad.len(),
        "{repaired} of {}",
        bad.len()
    );
    assert_eq!(idx.shapes.len(), 8 + repaired);
    // A dangling symlink is not a file: the walk leaves it out.
    assert!(!listed.contains(&"broken/dangling.obj"));
    for k in &s.skipped {
        assert!(!k.reason.is_empty(), "{}: empty reason", k.path);
    }
    assert_eq!(idx.skipped, s.skipped);
}

#[test]
fn nothing_indexable_is_an_error_with_reasons() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("a.obj"), "v 0 0 nan\nf 1 2 3\n").unwrap();
    std::fs::write(dir.path().join("b.off"), "garbage").unwrap();
    match ingest_dir(dir.path(), &opts(1, None)) {
        Err(IngestError::NothingIndexed { skipped }) => {
            assert_eq!(skipped.len(), 2);
            assert_eq!(skipped[0].path, "a.obj");
        }
        other => panic!("expected NothingIndexed, got {other:?}"),
    }
}

#[test]
fn labels_csv_overrides_folders() {
    let dir = tempfile::tempdir().unwrap();
    let lib = dir.path().join("lib");
    make_library(&lib);
    let csv = dir.path().join("labels.csv");
    std::fs::write(
        &csv,
        "path,class\nround/round-0.obj,ball\n\"long/long-1.off\",stick\nmissing.obj,x\n",
    )
    .unwrap();
    let o = IngestOptions {
        labels: Some(csv.clone()),
        ..opts(2, None)
    };
    let (idx, s) = ingest_dir(&lib, &o).unwrap();
    assert_eq!(
        idx.shape_by_path("round/round-0.obj").unwrap().class,
        "ball"
    );
    assert_eq!(idx.shape_by_path("long/long-1.off").unwrap().class, "stick");
    assert_eq!(idx.shape_by_path("long/long-2.ply").unwrap().class, "long");
    assert_eq!(s.unmatched_labels, vec!["missing.obj".to_string()]);
    std::fs::write(&csv, "just-one-field\n").unwrap();
    assert!(matches!(
        ingest_dir(&lib, &o),
        Err(IngestError::Labels { line: 1, .. })
    ));
}

#[test]
fn given_window_is_used_and_misfits_are_named() {
    let dir = tempfile::tempdir().unwrap();
    make_library(dir.path());
    let w = heatseek_descriptor::TauWindow {
        min: -10.0,
        max: 6.0,
        step: 0.125,
    };
    let o = IngestOptions {
        tau: Some(w),
        ..opts(2, None)
    };
    // Area-normalised time (the default): the window is a choice of times that no
    // rescale could move a band into, so nothing is named.
    let (idx, s) = ingest_dir(dir.path(), &o).unwrap();
    assert_eq!(idx.params.descriptor.sihks.window, w);
    assert_eq!(s.window_source, "given");
    assert!(s.out_of_window.is_empty(), "{:?}", s.out_of_window);
    assert!(idx.shapes.iter().all(|r| r.fits_window));
    // Absolute time: -10..6 cannot hold these bands over 0.01x..100x (±13.3): every
    // shape is named.
    let mut o = o;
    o.params.descriptor.sihks = heatseek_descriptor::SiHksParams::default();
    let (idx, s) = ingest_dir(dir.path(), &o).unwrap();
    assert_eq!(idx.params.descriptor.sihks.window, w);
    assert_eq!(s.out_of_window.len(), 8);
    assert!(idx.shapes.iter().all(|r| !r.fits_window));
}

/// The library scaled by `s` (every shape), written as OBJ under the same class folders.
fn make_scaled_library(dir: &Path, s: f64) {
    for p in make_library(dir) {
        let (mut m, _) = heatseek_mesh::load(&p).unwrap();
        heatseek_mesh::transform::scale(&mut m, s);
        write(&p, &m, Format::from_extension(&p).unwrap()).unwrap();
    }
}

#[test]
fn area_normalised_window_is_what_ingest_chooses_at_any_scale() {
    // In units of each part's area every Weyl estimate is the same, so ingest picks
    // TauWindow::AREA_NORMALISED for any library, and a library in millimetres gets the
    // bags of the same library in metres.
    let mut bags: Vec<Vec<Vec<f32>>> = Vec::new();
    for s in [1.0, 1e3, 1e-6] {
        let dir = tempfile::tempdir().unwrap();
        make_scaled_library(dir.path(), s);
        let (idx, sum) = ingest_dir(dir.path(), &opts(2, None)).unwrap();
        assert_eq!(
            idx.params.descriptor.sihks.window,
            heatseek_descriptor::TauWindow::AREA_NORMALISED,
            "scale {s}"
        );
        assert!(
            sum.out_of_window.is_empty(),
            "scale {s}: {:?}",
            sum.out_of_window
        );
        assert!(idx.shapes.iter().all(|r| r.fits_window));
        bags.push(idx.shapes.iter().map(|r| r.bag.clone()).collect());
    }
    for other in &bags[1..] {
        for (a, b) in bags[0].iter().zip(other) {
            let d: f32 = a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum();
            assert!(d < 1e-4, "bag moved by {d} under scaling");
        }
    }
}

#[test]
fn a_set_cancel_flag_stops_index_and_add() {
    use std::sync::atomic::AtomicBool;
    use std::sync::Arc;
    let dir = tempfile::tempdir().unwrap();
    let files = make_library(dir.path());
    let flag = Arc::new(AtomicBool::new(true));
    let o = IngestOptions {
        cancel: Some(flag.clone()),
        ..opts(2, None)
    };
    assert!(matches!(
        ingest_dir(dir.path(), &o),
        Err(IngestError::Cancelled)
    ));
    // Not set: the same options index, and a later add with the flag set is refused
    // without touching the index.
    flag.store(false, std::sync::atomic::Ordering::Relaxed);
    let (mut index, _) = ingest_dir(dir.path(), &o).unwrap();
    let before = index.shapes.len();
    index.shapes.retain(|s| !s.path.ends_with("round-0.obj"));
    flag.store(true, std::sync::atomic::Ordering::Relaxed);
    let entry = (
        files[0].clone(),
        "round/round-0.obj".to_string(),
        "round".to_string(),
    );
    assert!(matches!(
        add_files(&mut index, &[entry], &o),
        Err(IngestError::Cancelled)
    ));
    assert_eq!(index.shapes.len(), before - 1);
}
