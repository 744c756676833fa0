//! Scale invariance at any scale on the 31 shared poses (issue 20): the cat at ×10⁻⁶,
//! ×10⁻³, ×10³, ×10⁶ and ×10³⁰ — far outside the library's τ window — is rescaled by a
//! power of two into it and gets the same hits and distances as the unscaled cat (to
//! 1e-6); a mesh in millimetres added to the library in metres gets the bag of its metre
//! copy. The same on generated meshes, without shared data:
//! `crates/ingest/tests/rescale.rs`.
//!
//! The meshes come from [`poses`] only, so the test can be re-pointed at other fixtures.

use std::path::PathBuf;
use std::sync::OnceLock;

use heatseek_index::Index;
use heatseek_ingest::{add_files, ingest_files, FileEntry, IngestOptions};
use heatseek_mesh::io::{write, Format};
use heatseek_query::Searcher;

/// The library: the 31 shared poses as (file, class/name, class).
fn poses() -> Vec<FileEntry> {
    heatseek_suite::all_poses()
        .into_iter()
        .map(|p| {
            let class = p
                .parent()
                .and_then(|d| d.file_name())
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (p.clone(), format!("{class}/{name}"), class)
        })
        .collect()
}

/// The cat of issue 20 (cat-05): its path in the library and its file.
fn the_cat() -> (String, PathBuf) {
    let (file, rel, _) = poses()
        .into_iter()
        .find(|(_, rel, _)| rel.ends_with("cat-05.obj"))
        .expect("cat-05 among the poses");
    (rel, file)
}

fn library() -> &'static Searcher {
    static LIB: OnceLock<Searcher> = OnceLock::new();
    LIB.get_or_init(|| {
        let (index, s) = ingest_files(&poses(), &IngestOptions::default()).expect("ingest");
        assert_eq!(index.shapes.len(), 31, "skipped: {:?}", s.skipped);
        assert!(s.rescaled.is_empty(), "{:?}", s.rescaled);
        Searcher::new(index).expect("searcher")
    })
}

#[test]
fn the_cat_at_any_scale_gets_the_hits_and_distances_of_the_unscaled_cat() {
    let s = library();
    let (rel, file) = the_cat();
    let want = s.search_file(&file, 31).unwrap();
    assert_eq!(want.rescaled_by, 0);
    assert!(want.notes.is_empty() && want.warnings.is_empty());
    assert_eq!(want.hits[0].path, rel);
    assert_eq!(want.hits[0].distance, 0.0);
    let (mesh, _) = heatseek_mesh::load(&file).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    for scale in [1e-6, 1e-3, 1e3, 1e6, 1e30] {
        let mut m = mesh.clone();
        heatseek_mesh::transform::scale(&mut m, scale);
        let f = tmp.path().join(format!("cat-05-x{scale:e}.obj"));
        write(&f, &m, Format::Obj).unwrap();
        let got = s.search_file(&f, 31).unwrap();
        assert!(got.warnings.is_empty(), "×{scale:e}: {:?}", got.warnings);
        assert_ne!(got.rescaled_by, 0, "×{scale:e}");
        assert_eq!(got.notes.len(), 1, "×{scale:e}: {:?}", got.notes);
        let mut worst = 0.0f32;
        for (a, b) in want.hits.iter().zip(&got.hits) {
            assert_eq!(a.path, b.path, "×{scale:e}: ranking differs");
            worst = worst.max((a.distance - b.distance).abs());
        }
        println!(
            "×{scale:e}: rescaled by 2^{}, worst distance change {worst:.1e}; {}",
            got.rescaled_by, got.notes[0]
        );
        assert!(worst < 1e-6, "×{scale:e}: distances moved by {worst}");
    }
}

#[test]
fn a_cat_in_millimetres_added_to_the_library_in_metres_gets_its_metre_bag() {
    let mut index: Index = library().index().clone();
    let (rel, file) = the_cat();
    let (mut mm, _) = heatseek_mesh::load(&file).unwrap();
    heatseek_mesh::transform::scale(&mut mm, 1000.0);
    let tmp = tempfile::tempdir().unwrap();
    let f = tmp.path().join("cat-05-mm.obj");
    write(&f, &mm, Format::Obj).unwrap();
    let s = add_files(
        &mut index,
        &[(f, "mm/cat-05-mm.obj".into(), "cat".into())],
        &IngestOptions::default(),
    )
    .unwrap();
    assert_eq!(s.indexed, 1, "{:?}", s.skipped);
    assert_eq!(s.rescaled.len(), 1, "{:?}", s.rescaled);
    assert!(s.out_of_window.is_empty(), "{:?}", s.out_of_window);
    let added = index.shape_by_path("mm/cat-05-mm.obj").unwrap();
    let metre = index.shape_by_path(&rel).unwrap();
    assert!(added.fits_window);
    let l1: f32 = added
        .bag
        .iter()
        .zip(&metre.bag)
        .map(|(a, b)| (a - b).abs())
        .sum();
    println!(
        "cat-05 in mm, rescaled by 2^{}: L1 to the metre bag {l1:.1e}",
        s.rescaled[0].1
    );
    assert!(l1 < 1e-6, "L1 {l1}");
}
