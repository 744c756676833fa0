//! Scale invariance at any scale on the 31 shared poses (issue 20; extras, run with
//! `HEATSEEK_SHARED_DATA`): the cat at ×10⁻⁶, ×10⁻³, ×10³, ×10⁶ and ×10³⁰ gets the same
//! hits and distances as the unscaled cat (to 1e-6), and a mesh in millimetres added to
//! the library in metres gets the bag of its metre copy. In area-normalised time (the
//! default) no rescale is needed at all; the absolute-time index's power-of-two rescale is
//! tested on generated meshes in `crates/ingest/tests/rescale.rs` and through the CLI.

use std::path::PathBuf;
use std::sync::OnceLock;

use heatseek_index::{Expansion, Index};
use heatseek_ingest::{add_files, ingest_files, FileEntry, IngestOptions};
use heatseek_mesh::io::{write, Format};
use heatseek_query::{SearchOptions, Searcher};

/// The library: the 31 shared poses as (file, class/name, class); None without the data.
fn poses() -> Option<Vec<FileEntry>> {
    let data = heatseek_suite::shared()?;
    Some(
        data.poses()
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
            .collect(),
    )
}

/// The cat of issue 20 (cat-05): its path in the library and its file.
fn the_cat() -> (String, PathBuf) {
    let (file, rel, _) = poses()
        .expect("shared data")
        .into_iter()
        .find(|(_, rel, _)| rel.ends_with("cat-05.obj"))
        .expect("cat-05 among the poses");
    (rel, file)
}

fn library() -> &'static Searcher {
    static LIB: OnceLock<Searcher> = OnceLock::new();
    LIB.get_or_init(|| {
        let files = poses().expect("shared data");
        let (index, s) = ingest_files(&files, &IngestOptions::default()).expect("ingest");
        assert_eq!(index.shapes.len(), 31, "skipped: {:?}", s.skipped);
        assert!(s.rescaled.is_empty(), "{:?}", s.rescaled);
        Searcher::new(index).expect("searcher")
    })
}

#[test]
fn extra_the_cat_at_any_scale_gets_the_hits_and_distances_of_the_unscaled_cat() {
    if poses().is_none() {
        return;
    }
    let s = library();
    let (rel, file) = the_cat();
    let want = s.search_file(&file, 31).unwrap();
    assert_eq!(want.rescaled_by, 0);
    assert!(want.notes.is_empty() && want.warnings.is_empty());
    assert_eq!(want.hits[0].path, rel);
    // Its plain shape distance to itself is 0 (query expansion adds its neighbours' mean
    // distance to every score, so the ranked score is not).
    let plain = Searcher::with_options(
        s.index().clone(),
        SearchOptions {
            expansion: Expansion::OFF,
            ..SearchOptions::default()
        },
    )
    .unwrap();
    assert_eq!(plain.search_file(&file, 1).unwrap().hits[0].distance, 0.0);
    assert!(
        !s.expansion().is_off(),
        "31 poses, about ten per class: expanded"
    );
    let (mesh, _) = heatseek_mesh::load(&file).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    for scale in [1e-6, 1e-3, 1e3, 1e6, 1e30] {
        let mut m = mesh.clone();
        heatseek_mesh::transform::scale(&mut m, scale);
        let f = tmp.path().join(format!("cat-05-x{scale:e}.obj"));
        write(&f, &m, Format::Obj).unwrap();
        let got = s.search_file(&f, 31).unwrap();
        assert!(got.warnings.is_empty(), "×{scale:e}: {:?}", got.warnings);
        // Area-normalised time: the band does not move, nothing to rescale.
        assert_eq!(got.rescaled_by, 0, "×{scale:e}");
        assert!(got.notes.is_empty(), "×{scale:e}: {:?}", got.notes);
        let mut worst = 0.0f32;
        for (a, b) in want.hits.iter().zip(&got.hits) {
            assert_eq!(a.path, b.path, "×{scale:e}: ranking differs");
            worst = worst.max((a.distance - b.distance).abs());
        }
        println!("×{scale:e}: worst distance change {worst:.1e}");
        assert!(worst < 1e-6, "×{scale:e}: distances moved by {worst}");
    }
}

#[test]
fn extra_a_cat_in_millimetres_added_to_the_library_in_metres_gets_its_metre_bag() {
    if poses().is_none() {
        return;
    }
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
    assert!(s.rescaled.is_empty(), "{:?}", s.rescaled);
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
    println!("cat-05 in mm: L1 to the metre bag {l1:.1e}");
    assert!(l1 < 1e-6, "L1 {l1}");
}
