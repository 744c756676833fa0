//! A small CAD-like library — boxes, cylinders, tables and chairs made of boxes, each a
//! few dozen vertices with long thin triangles, as ModelNet and ShapeNet have them — is
//! indexed (every coarse part refined, nothing refused) and retrieves by class.
//!
//! Before coarse meshes were refined (`heatseek_descriptor::refine`), every one of these
//! files was refused with "the mesh has no vertex area to weight its descriptors".

use heatseek_ingest::{ingest_dir, IngestOptions};
use heatseek_mesh::TriMesh;
use heatseek_query::{SearchOptions, Searcher};

/// The box [0, sx] × [0, sy] × [0, sz] at `at`, 8 vertices and 12 triangles.
fn cuboid(s: [f64; 3], at: [f64; 3]) -> TriMesh {
    let p = (0..8)
        .map(|i| {
            [
                at[0] + s[0] * (i & 1) as f64,
                at[1] + s[1] * ((i >> 1) & 1) as f64,
                at[2] + s[2] * ((i >> 2) & 1) as f64,
            ]
        })
        .collect();
    let f = vec![
        [0, 2, 1],
        [1, 2, 3],
        [4, 5, 6],
        [5, 7, 6],
        [0, 1, 4],
        [1, 5, 4],
        [2, 6, 3],
        [3, 6, 7],
        [0, 4, 2],
        [2, 4, 6],
        [1, 3, 5],
        [3, 7, 5],
    ];
    TriMesh::new(p, f)
}

/// A closed cylinder as CAD exports it: `n` sides of two long triangles each, caps as fans
/// from one rim vertex (2n vertices, needle triangles everywhere).
fn cylinder(n: usize, r: f64, h: f64) -> TriMesh {
    let mut p = Vec::new();
    for z in [0.0, h] {
        for i in 0..n {
            let a = i as f64 * std::f64::consts::TAU / n as f64;
            p.push([r * a.cos(), r * a.sin(), z]);
        }
    }
    let n32 = n as u32;
    let mut f = Vec::new();
    for i in 0..n32 {
        let j = (i + 1) % n32;
        f.push([i, j, n32 + j]);
        f.push([i, n32 + j, n32 + i]);
    }
    for i in 1..n32 - 1 {
        f.push([0, i + 1, i]);
        f.push([n32, n32 + i, n32 + i + 1]);
    }
    TriMesh::new(p, f)
}

/// A table: a top and four legs (5 boxes, 5 components).
fn table(w: f64, d: f64, h: f64, leg: f64) -> TriMesh {
    let mut m = cuboid([w, d, 0.05 * h], [0.0, 0.0, h]);
    for (x, y) in [
        (0.0, 0.0),
        (w - leg, 0.0),
        (0.0, d - leg),
        (w - leg, d - leg),
    ] {
        m.append(&cuboid([leg, leg, h], [x, y, 0.0]));
    }
    m
}

/// A chair: a table-like seat on four legs plus a back (6 boxes).
fn chair(w: f64, h: f64, back: f64, leg: f64) -> TriMesh {
    let mut m = table(w, w, h, leg);
    m.append(&cuboid([w, 0.08 * w, back], [0.0, w - 0.08 * w, 1.05 * h]));
    m
}

fn write(dir: &std::path::Path, class: &str, i: usize, m: &TriMesh) {
    let d = dir.join(class);
    std::fs::create_dir_all(&d).unwrap();
    heatseek_mesh::io::write(
        &d.join(format!("{class}-{i}.obj")),
        m,
        heatseek_mesh::Format::Obj,
    )
    .unwrap();
}

#[test]
fn a_cad_library_indexes_and_retrieves_by_class() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("cad");
    for (i, s) in [0.8, 1.0, 1.3, 2.0].into_iter().enumerate() {
        write(&root, "box", i, &cuboid([1.0, 1.2 * s, 0.9 / s], [0.0; 3]));
        write(
            &root,
            "cylinder",
            i,
            &cylinder(10 + 2 * i, 0.5 * s, 2.0 * s),
        );
        write(
            &root,
            "table",
            i,
            &table(1.6 * s, 0.9 * s, 0.8 * s, 0.06 * s),
        );
        write(
            &root,
            "chair",
            i,
            &chair(0.5 * s, 0.45 * s, (0.5 + 0.05 * i as f64) * s, 0.05 * s),
        );
    }
    let (index, summary) = ingest_dir(&root, &IngestOptions::default()).unwrap();
    assert!(summary.skipped.is_empty(), "{:?}", summary.skipped);
    assert_eq!(index.shapes.len(), 16);
    assert_eq!(
        summary.notes.len(),
        16,
        "every file was refined: {:?}",
        summary.notes
    );
    let searcher = Searcher::with_options(
        index.clone(),
        SearchOptions {
            exclude_self: true,
            ..Default::default()
        },
    )
    .unwrap();
    let (mut nn, mut ft) = (0usize, 0.0f64);
    for s in &index.shapes {
        let r = searcher.search_file(&root.join(&s.path), 3).unwrap();
        assert!(r.hits.iter().all(|h| h.path != s.path), "self excluded");
        let same = r.hits.iter().filter(|h| h.class == s.class).count();
        nn += (r.hits[0].class == s.class) as usize;
        ft += same as f64 / 3.0;
        eprintln!(
            "{:<22} → {}",
            s.path,
            r.hits
                .iter()
                .map(|h| format!("{} ({:.3})", h.path, h.distance))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let (nn, ft) = (nn as f64 / 16.0, ft / 16.0);
    eprintln!("CAD library (4 classes × 4): nearest neighbour {nn:.3}, first tier {ft:.3}");
    assert!(nn >= 0.75, "nearest neighbour {nn}");
    assert!(ft >= 0.6, "first tier {ft}");
}
