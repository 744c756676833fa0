//! Part matching end to end on meshes, through ingest and the searcher: a shape with a
//! ball added beside it finds its source at distance 0 through the query-part term; a
//! one-component shape has no parts; a library shape given again as a query gets its
//! stored bag and parts bit for bit.

use std::path::Path;

use heatseek_index::Index;
use heatseek_ingest::{ingest_dir, IngestOptions};
use heatseek_mesh::io::{write, Format};
use heatseek_mesh::subdivide::icosphere;
use heatseek_mesh::transform::{scale, translate};
use heatseek_mesh::TriMesh;
use heatseek_query::{Exclusion, Searcher};

fn ellipsoid(a: f64, b: f64, c: f64) -> TriMesh {
    let mut m = icosphere(3);
    for p in m.positions.iter_mut() {
        *p = [p[0] * a, p[1] * b, p[2] * c];
    }
    m
}

/// `m` with an icosphere of radius `r` far beside it (a second component).
fn with_ball(m: &TriMesh, r: f64) -> TriMesh {
    let mut ball = icosphere(2);
    scale(&mut ball, r);
    translate(&mut ball, [20.0, 0.0, 0.0]);
    let mut out = m.clone();
    out.append(&ball);
    out
}

fn library(dir: &Path) {
    let shapes = [
        ("round", "egg", ellipsoid(1.0, 0.8, 0.6)),
        ("round", "ball", ellipsoid(1.0, 1.0, 0.95)),
        ("long", "cigar", ellipsoid(3.0, 0.6, 0.5)),
        ("long", "flat", ellipsoid(2.5, 1.2, 0.3)),
        (
            "pair",
            "cigar-ball",
            with_ball(&ellipsoid(3.0, 0.6, 0.5), 0.8),
        ),
    ];
    for (class, name, m) in shapes {
        std::fs::create_dir_all(dir.join(class)).unwrap();
        write(
            &dir.join(class).join(format!("{name}.obj")),
            &m,
            Format::Obj,
        )
        .unwrap();
    }
}

fn build(dir: &Path) -> Index {
    library(dir);
    let opts = IngestOptions {
        jobs: 2,
        ..Default::default()
    };
    ingest_dir(dir, &opts).unwrap().0
}

#[test]
fn a_shape_with_a_ball_beside_it_finds_its_source_at_zero() {
    let dir = tempfile::tempdir().unwrap();
    let index = build(dir.path());
    assert!(index.params.part_matching);
    let egg = index.shape_by_path("round/egg.obj").unwrap();
    assert!(egg.parts.is_empty(), "one component, no parts");
    let pair = index.shape_by_path("pair/cigar-ball.obj").unwrap();
    assert_eq!(pair.components, 2);
    assert_eq!(pair.parts.len(), 2);
    assert!(pair.parts[0].area_fraction >= pair.parts[1].area_fraction);
    let sum: f32 = pair.parts.iter().map(|p| p.area_fraction).sum();
    assert!((sum - 1.0).abs() < 1e-5);

    let query = with_ball(&ellipsoid(1.0, 0.8, 0.6), 0.7);
    let mb = index.bag_for_mesh(&query).unwrap();
    assert_eq!(mb.parts.len(), 2);
    let searcher = Searcher::new(index.clone()).unwrap();
    let r = searcher.search(&query, 5).unwrap();
    assert_eq!(r.hits[0].path, "round/egg.obj", "{:?}", r.hits);
    assert_eq!(r.hits[0].distance, 0.0, "{:?}", r.hits);
    // The whole bag alone is far from the egg (the ball's words are in it): the part term
    // is what found it.
    let whole = index.params.distance.eval(&mb.bag, &egg.bag, &index.idf);
    assert!(whole > 0.05, "{whole}");

    // With part matching off the same query ranks by whole bags.
    let mut plain = index.clone();
    plain.params.part_matching = false;
    let r = Searcher::new(plain).unwrap().search(&query, 5).unwrap();
    let egg_hit = r.hits.iter().find(|h| h.path == "round/egg.obj").unwrap();
    // (the engine sums in its own order: equal up to f32 rounding)
    assert!(
        (egg_hit.distance - whole).abs() <= 1e-5,
        "{egg_hit:?} {whole}"
    );

    // The cigar alone finds the cigar-with-ball through the library-part term at 0, as
    // well as the plain cigar (excluded here).
    let cigar = ellipsoid(3.0, 0.6, 0.5);
    let excl = Exclusion {
        paths: vec!["long/cigar.obj".into()],
        source: None,
    };
    let r = searcher.search_mesh(&cigar, 3, &excl).unwrap();
    assert_eq!(r.hits[0].path, "pair/cigar-ball.obj", "{:?}", r.hits);
    assert_eq!(r.hits[0].distance, 0.0);
}

#[test]
fn re_queried_library_shapes_get_their_stored_bag_and_parts_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let index = build(dir.path());
    let searcher = Searcher::new(index.clone()).unwrap();
    for rel in ["round/egg.obj", "pair/cigar-ball.obj"] {
        let (mesh, _) = heatseek_mesh::load(&dir.path().join(rel)).unwrap();
        let stored = index.shape_by_path(rel).unwrap();
        let fresh = index.bag_for_mesh(&mesh).unwrap();
        assert!(fresh.bag == stored.bag, "{rel}");
        assert!(fresh.parts == stored.parts, "{rel}");
        // Itself at 0 (the cigar-with-ball ties at 0 with the cigar, via its part).
        let r = searcher.search(&mesh, 2).unwrap();
        assert_eq!(r.hits[0].distance, 0.0);
        assert!(
            r.hits.iter().any(|h| h.path == rel && h.distance == 0.0),
            "{rel}: {:?}",
            r.hits
        );
    }
}
