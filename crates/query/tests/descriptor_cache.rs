//! `Searcher::with_descriptor_cache`: a query file whose content ingest described is bagged
//! from the cache (no eigensolve, its stored bag exactly); any other file is computed.

use std::path::Path;

use heatseek_ingest::{ingest_dir, IngestOptions};
use heatseek_mesh::io::{write, Format};
use heatseek_mesh::subdivide::icosphere;
use heatseek_query::Searcher;

fn library(dir: &Path) {
    for (class, name, axes) in [
        ("round", "egg", [1.0, 0.8, 0.6]),
        ("round", "ball", [1.0, 1.0, 0.95]),
        ("long", "cigar", [3.0, 0.6, 0.5]),
        ("long", "flat", [2.5, 1.2, 0.3]),
    ] {
        let mut m = icosphere(3);
        for p in m.positions.iter_mut() {
            *p = [p[0] * axes[0], p[1] * axes[1], p[2] * axes[2]];
        }
        std::fs::create_dir_all(dir.join(class)).unwrap();
        write(
            &dir.join(class).join(format!("{name}.obj")),
            &m,
            Format::Obj,
        )
        .unwrap();
    }
}

#[test]
fn library_files_are_bagged_from_the_cache_and_others_are_computed() {
    let tmp = tempfile::tempdir().unwrap();
    let (lib, cache) = (tmp.path().join("lib"), tmp.path().join("cache"));
    library(&lib);
    let opts = IngestOptions {
        jobs: 2,
        cache_dir: Some(cache.clone()),
        ..Default::default()
    };
    let index = ingest_dir(&lib, &opts).unwrap().0;
    let plain = Searcher::new(index.clone()).unwrap();
    let cached = Searcher::new(index.clone())
        .unwrap()
        .with_descriptor_cache(Some(cache.clone()));

    // A library file, and a copy of it elsewhere (same content, another name).
    let egg = lib.join("round/egg.obj");
    let copy = tmp.path().join("copy-of-egg.obj");
    std::fs::copy(&egg, &copy).unwrap();
    let stored = &index.shape_by_path("round/egg.obj").unwrap().bag;
    for q in [&egg, &copy] {
        let hit = cached.search_file(q, 4).unwrap();
        assert_eq!(hit.timings.spectrum_s, 0.0, "no eigensolve on a cache hit");
        assert_eq!(&hit.bag, stored, "the stored bag, bit for bit");
        let fresh = plain.search_file(q, 4).unwrap();
        assert!(fresh.timings.spectrum_s > 0.0);
        assert_eq!(hit.hits, fresh.hits);
        assert_eq!(hit.band, fresh.band);
        assert_eq!(hit.query.as_deref(), Some(q.display().to_string().as_str()));
    }

    // Another content (one vertex moved): a miss, computed.
    let (mut m, _) = heatseek_mesh::load(&egg).unwrap();
    m.positions[0][0] += 1e-3;
    let other = tmp.path().join("moved-egg.obj");
    write(&other, &m, Format::Obj).unwrap();
    let miss = cached.search_file(&other, 4).unwrap();
    assert!(miss.timings.spectrum_s > 0.0, "a miss is computed");
    assert_eq!(miss.hits[0].path, "round/egg.obj");

    // A damaged cache entry is a miss too, never an error.
    for e in std::fs::read_dir(&cache).unwrap() {
        std::fs::write(e.unwrap().path(), b"damaged").unwrap();
    }
    let r = cached.search_file(&egg, 4).unwrap();
    assert!(r.timings.spectrum_s > 0.0);
    assert_eq!(r.hits[0].path, "round/egg.obj");
    // A missing file is the usual load error, naming it.
    let err = cached
        .search_file(&tmp.path().join("absent.obj"), 4)
        .unwrap_err();
    assert!(err.to_string().contains("absent.obj"), "{err}");
}
