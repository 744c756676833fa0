//! Scale invariance at any scale, on small generated meshes (no shared data): a shape
//! whose τ band does not fit the library's window is described as if scaled by the power
//! of two that centres it (`heatseek_index::describe_spectrum`), so queries at ×10⁻⁶ ..
//! ×10³⁰ rank the library as the unscaled query does, and a mesh in millimetres added to a
//! library in metres gets the bag of its metre copy. The same on the shared cat:
//! `tests/scale_any.rs` at the workspace root.

use std::collections::BTreeMap;
use std::path::Path;

use heatseek_index::{Distance, Index};
use heatseek_ingest::{add_files, ingest_dir, IngestOptions};
use heatseek_mesh::io::{write, Format};
use heatseek_mesh::subdivide::icosphere;
use heatseek_mesh::transform::{rotate, scale, translate};
use heatseek_mesh::TriMesh;

/// An ellipsoid with semi-axes (a, b, c) from the level-2 icosphere (162 vertices), bent
/// by `bend`.
fn ellipsoid(a: f64, b: f64, c: f64, bend: f64) -> TriMesh {
    let mut m = icosphere(2);
    for p in m.positions.iter_mut() {
        let x = p[0] * a;
        *p = [x, p[1] * b + bend * x * x, p[2] * c];
    }
    m
}

/// Three classes of three shapes, about a metre across.
fn make_library(dir: &Path) {
    let classes = [
        ("round", (1.0, 1.0, 0.9)),
        ("long", (3.0, 0.6, 0.5)),
        ("flat", (1.5, 1.2, 0.3)),
    ];
    for (class, axes) in classes {
        std::fs::create_dir_all(dir.join(class)).unwrap();
        for i in 0..3 {
            let mut m = ellipsoid(axes.0, axes.1, axes.2, 0.08 * i as f64);
            rotate(&mut m, [0.0, 0.0, 1.0], 0.3 * i as f64);
            translate(&mut m, [i as f64, 0.0, 0.0]);
            let p = dir.join(class).join(format!("{class}-{i}.obj"));
            write(&p, &m, Format::Obj).unwrap();
        }
    }
}

/// An index in absolute time, where the window has an edge to fall off (the default,
/// area-normalised time never needs a rescale: `ingest.rs`).
fn absolute() -> IngestOptions {
    IngestOptions {
        params: heatseek_index::IndexParams::absolute_time(),
        ..Default::default()
    }
}

fn library(dir: &Path) -> Index {
    make_library(dir);
    let (index, s) = ingest_dir(dir, &absolute()).unwrap();
    assert_eq!(index.shapes.len(), 9, "{:?}", s.skipped);
    // A collection at one scale fits its own window: nothing is rescaled.
    assert!(s.rescaled.is_empty() && s.out_of_window.is_empty(), "{s:?}");
    index
}

/// Distance from a bag to every library shape, by path.
fn distances(index: &Index, bag: &[f32]) -> BTreeMap<String, f32> {
    let ones = vec![1.0; bag.len()];
    index
        .shapes
        .iter()
        .map(|s| (s.path.clone(), Distance::L1.eval(bag, &s.bag, &ones)))
        .collect()
}

fn ranking(d: &BTreeMap<String, f32>) -> Vec<String> {
    let mut v: Vec<(&String, &f32)> = d.iter().collect();
    v.sort_by(|a, b| a.1.total_cmp(b.1).then(a.0.cmp(b.0)));
    v.into_iter().map(|(p, _)| p.clone()).collect()
}

#[test]
fn queries_at_any_scale_rank_as_the_unscaled_query() {
    let dir = tempfile::tempdir().unwrap();
    let lib = dir.path().join("lib");
    let index = library(&lib);
    // A new shape, not in the library: a "long" ellipsoid bent in between.
    let query = ellipsoid(3.0, 0.6, 0.5, 0.12);
    let base = index.bag_for_mesh(&query).unwrap();
    assert_eq!(base.rescaled_by, 0);
    assert!(base.fits_window);
    let want = distances(&index, &base.bag);
    assert!(ranking(&want)[0].starts_with("long/"), "{want:?}");
    for s in [1e-6, 1e-3, 1e3, 1e6, 1e30] {
        // Through a file: the reader and the validator see the scaled coordinates.
        let mut m = query.clone();
        scale(&mut m, s);
        let f = dir.path().join(format!("q-{s:e}.obj"));
        write(&f, &m, Format::Obj).unwrap();
        let (loaded, report) = heatseek_mesh::load(&f).unwrap();
        assert_eq!(
            loaded.face_count(),
            query.face_count(),
            "×{s:e}: {report:?}"
        );
        let mb = index.bag_for_mesh(&loaded).unwrap();
        assert!(mb.fits_window, "×{s:e}: band {:?}", mb.band);
        assert_ne!(mb.rescaled_by, 0, "×{s:e} fits the window as given?");
        // 2^k undoes s to within a factor of 2 or so (the band is centred to ±1 τ).
        let residual = (s * 2f64.powi(mb.rescaled_by)).log2();
        assert!(residual.abs() < 2.0, "×{s:e}: 2^{}", mb.rescaled_by);
        let got = distances(&index, &mb.bag);
        let worst = want
            .iter()
            .map(|(p, d)| (d - got[p]).abs())
            .fold(0.0f32, f32::max);
        eprintln!(
            "×{s:e}: rescaled by 2^{}, worst distance change {worst:.1e}",
            mb.rescaled_by
        );
        assert!(worst < 1e-6, "×{s:e}: distances moved by {worst}");
        assert_eq!(ranking(&got), ranking(&want), "×{s:e}");
    }
}

#[test]
fn a_mesh_in_millimetres_added_to_a_library_in_metres_gets_its_metre_bag() {
    let dir = tempfile::tempdir().unwrap();
    let lib = dir.path().join("lib");
    let mut index = library(&lib);
    let (metre, _) = heatseek_mesh::load(&lib.join("flat/flat-1.obj")).unwrap();
    let mut mm = metre.clone();
    scale(&mut mm, 1000.0);
    let f = dir.path().join("flat-1-mm.obj");
    write(&f, &mm, Format::Obj).unwrap();
    let s = add_files(
        &mut index,
        &[(f, "mm/flat-1-mm.obj".into(), "flat".into())],
        &absolute(),
    )
    .unwrap();
    assert_eq!(s.indexed, 1, "{:?}", s.skipped);
    // 1000 ≈ 2^9.97 moved the band by ≈ +19.9 τ, out of this library's window; the
    // rescale that centres it is about 2^-10 (exactly which depends on where in the window
    // the metre copy sits).
    assert_eq!(s.rescaled.len(), 1);
    let (p, k) = &s.rescaled[0];
    assert_eq!(p, "mm/flat-1-mm.obj");
    assert!((1000.0 * 2f64.powi(*k)).log2().abs() < 2.0, "2^{k}");
    assert!(s.out_of_window.is_empty(), "{:?}", s.out_of_window);
    let added = index.shape_by_path("mm/flat-1-mm.obj").unwrap();
    let orig = index.shape_by_path("flat/flat-1.obj").unwrap();
    assert!(added.fits_window);
    let l1: f32 = added
        .bag
        .iter()
        .zip(&orig.bag)
        .map(|(a, b)| (a - b).abs())
        .sum();
    let worst = added
        .bag
        .iter()
        .zip(&orig.bag)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    eprintln!("mm (×2^{k}) vs m bag: L1 {l1:.1e}, worst entry {worst:.1e}");
    assert!(l1 < 1e-6, "L1 {l1}");
    // Re-querying the library shape at its own scale still gives its stored bag exactly.
    let again = index.bag_for_mesh(&metre).unwrap();
    assert_eq!(again.rescaled_by, 0);
    assert!(again.bag == orig.bag);
}
