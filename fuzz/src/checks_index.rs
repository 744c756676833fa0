//! The fuzz targets that go through `heatseek-index` (the index file, the descriptor cache,
//! the mesh -> bag pipeline): like `checks.rs` (whose helpers they use, as
//! `crate::checks`), but built only with the fuzz crate's `index` feature (default), since
//! their dependencies (faer) are most of the cost of an ASan build. The stable test
//! `tests/fuzz_regressions.rs` includes both files.

#![allow(dead_code)]

use std::path::Path;
use std::sync::OnceLock;

use heatseek_index::{Index, IndexError, IndexParams, Vocabulary, INDEX_FORMAT};
use heatseek_mesh::validate;

use crate::checks::{edited_small_sphere, edited_sphere, soup, Target};

/// These targets, by name.
pub const TARGETS: &[(&str, Target)] = &[
    ("index_file", index_file),
    ("descriptor_cache", descriptor_cache),
    ("pipeline", pipeline),
    ("pipeline_small", pipeline_small),
];

// ---------------------------------------------------------------------------------------
// Index file and descriptor cache

/// CRC-32 (IEEE, as crc32fast) of the container's version, body length and body.
fn container_crc(version: u32, body: &[u8]) -> u32 {
    let mut crc = !0u32;
    let mut eat = |bytes: &[u8]| {
        for &byte in bytes {
            crc ^= byte as u32;
            for _ in 0..8 {
                crc = if crc & 1 != 0 {
                    (crc >> 1) ^ 0xEDB8_8320
                } else {
                    crc >> 1
                };
            }
        }
    };
    eat(&version.to_le_bytes());
    eat(&(body.len() as u64).to_le_bytes());
    eat(body);
    !crc
}

/// A container (magic, version, length, CRC, body) around `body`.
pub fn container(magic: &[u8; 8], version: u32, body: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(24 + body.len());
    out.extend_from_slice(magic);
    out.extend_from_slice(&version.to_le_bytes());
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(&container_crc(version, body).to_le_bytes());
    out.extend_from_slice(body);
    out
}

/// The input for the container targets: first byte even = the whole file as given (header
/// checks); odd = a body, wrapped in a valid header with a correct checksum (the decoder
/// and validation, which a random checksum would almost never reach).
fn container_input(data: &[u8], magic: &[u8; 8], version: u32) -> Option<Vec<u8>> {
    let (&sel, rest) = data.split_first()?;
    Some(if sel & 1 == 0 {
        rest.to_vec()
    } else {
        container(magic, version, rest)
    })
}

/// `Index::from_bytes`, then what a query does with an opened index (`Searcher::new`, one
/// search per shape's bag): no panic, and a valid index re-encodes to itself.
pub fn index_file(data: &[u8]) {
    let Some(bytes) = container_input(data, &INDEX_FORMAT.magic, INDEX_FORMAT.version) else {
        return;
    };
    let path = Path::new("fuzz.hsx");
    match Index::from_bytes(&bytes, path) {
        Ok(index) => {
            let enc = index.to_bytes().expect("encoding an opened index");
            let back = Index::from_bytes(&enc, path).expect("re-opening an encoded index");
            assert_eq!(
                back.to_bytes().unwrap(),
                enc,
                "index encoding is not stable"
            );
            let first = index
                .shapes
                .first()
                .map(|s| (s.bag.clone(), s.parts.clone()));
            let searcher = heatseek_query::Searcher::new(index).expect("searcher on a valid index");
            if let Some((bag, parts)) = first {
                let hits = searcher
                    .search_shape(&bag, &parts, 3, &Default::default())
                    .expect("search with a stored bag");
                assert!(hits.iter().all(|h| h.distance.is_finite()), "{hits:?}");
            }
        }
        Err(e) => {
            assert!(
                matches!(
                    e,
                    IndexError::Format { .. }
                        | IndexError::Outdated { .. }
                        | IndexError::Invalid { .. }
                ),
                "unexpected error kind: {e}"
            );
            assert!(e.to_string().starts_with("fuzz.hsx: "), "{e}");
        }
    }
}

/// The descriptor cache's magic and version (crates/ingest/src/cache.rs).
pub const CACHE_MAGIC: [u8; 8] = *b"HSXDESC\0";
/// See [`CACHE_MAGIC`]. The reader's own version: a stale number here (it said 2 while the
/// cache was at 3) wraps every body in a refused header, and the target never reaches the
/// decoder.
pub const CACHE_VERSION: u32 = heatseek_ingest::cache::CACHE_VERSION;

/// The descriptor cache entry reader (`heatseek_ingest::cache::described_from_bytes`),
/// then what ingest does with an entry (`Index::bag_for_descriptors`): Ok or a typed
/// error, never a panic, and a bag is finite and sums to 1.
pub fn descriptor_cache(data: &[u8]) {
    let Some(bytes) = container_input(data, &CACHE_MAGIC, CACHE_VERSION) else {
        return;
    };
    match heatseek_ingest::cache::described_from_bytes(&bytes) {
        Ok(d) => match pipeline_indexes()[0].bag_for_descriptors(&d) {
            Ok(b) => check_mesh_bag(&b),
            Err(e) => assert!(matches!(e, IndexError::Vocab(_)), "unexpected error: {e}"),
        },
        Err(e) => assert!(!e.is_empty()),
    }
}

// ---------------------------------------------------------------------------------------
// Pipeline: mesh -> clean -> Laplacian -> eigensolve -> SI-HKS -> bag

/// Three small indexes sharing one vocabulary: the product's parameters (K = 100, parts of
/// at least 50 vertices), small ones (K = 8, parts of 4 vertices and up) so that the
/// soups' little components are solved too, and the small ones refining only below 64
/// faces (for `pipeline_small`: the product refines every mesh to 4000 faces, and a
/// K = 100 solve of that runs at 1-3 executions per second under ASan).
fn pipeline_indexes() -> &'static [Index; 3] {
    static IDX: OnceLock<[Index; 3]> = OnceLock::new();
    IDX.get_or_init(|| {
        let params = IndexParams {
            vocab_size: 8,
            ..IndexParams::default()
        };
        let mut small = params.clone();
        small.descriptor.spectrum.k = 8;
        small.descriptor.spectrum.min_component_vertices = 4;
        // Words from two real shapes: a sphere and a flattened sphere.
        let mut samples = Vec::new();
        let mut weights = Vec::new();
        let mut dim = 0;
        for flat in [1.0, 0.3] {
            let mut m = heatseek_mesh::subdivide::icosphere(2);
            m.positions.iter_mut().for_each(|p| p[2] *= flat);
            let d = heatseek_index::describe_mesh(&m, &params.descriptor)
                .expect("describing an icosphere")
                .descriptors;
            dim = d.dim;
            samples.extend_from_slice(&d.values);
            weights.extend_from_slice(&d.vertex_area);
        }
        let vocabulary = Vocabulary::train(&samples, dim, &weights, params.vocab_size, params.seed)
            .expect("training the pipeline vocabulary");
        let make = |params: IndexParams| Index {
            params,
            vocabulary: vocabulary.clone(),
            local_vocabulary: None,
            shapes: Vec::new(),
            skipped: Vec::new(),
            idf: vec![1.0; 8],
        };
        let mut cheap = small.clone();
        cheap.descriptor.spectrum.refine_faces = 64;
        [make(params), make(small), make(cheap)]
    })
}

/// First byte: bit 0 picks the mesh (edited sphere or soup), bit 1 the index parameters
/// (product or small). The mesh is cleaned as `load` cleans it; then (a) the Laplacian and
/// the Lanczos path of the eigensolver (forced for small meshes, where the product takes
/// the dense path) must give finite values and vectors or a typed error, and (b)
/// `Index::bag_for_mesh` must give a bag of finite non-negative numbers summing to 1 (and
/// such part bags), or a typed descriptor/vocabulary error.
pub fn pipeline(data: &[u8]) {
    if let Some((sel, raw)) = pipeline_mesh(data, edited_sphere) {
        pipeline_with(raw, sel, usize::from(sel & 2 != 0));
    }
}

/// `pipeline` at a rate that reaches a million executions under ASan: the same edits on a
/// level-1 icosphere, the same soups, checks and eigensolver paths, always with the cheap
/// index (K = 8, refining only below 64 faces). 7 executions per second with the level-2
/// sphere and 200 faces.
pub fn pipeline_small(data: &[u8]) {
    if let Some((sel, raw)) = pipeline_mesh(data, edited_small_sphere) {
        pipeline_with(raw, sel, 2);
    }
}

/// The first byte, and the mesh of the rest: bit 0 of the first byte picks `sphere` (an
/// edited icosphere) or a soup.
fn pipeline_mesh(
    data: &[u8],
    sphere: fn(&[u8]) -> heatseek_mesh::TriMesh,
) -> Option<(u8, heatseek_mesh::TriMesh)> {
    let (&sel, rest) = data.split_first()?;
    Some((
        sel,
        if sel & 1 == 0 {
            sphere(rest)
        } else {
            soup(rest, false)
        },
    ))
}

/// The pipeline's checks on `raw` with the eigensolve chosen by `sel` and the parameters
/// of `pipeline_indexes()[index]`.
fn pipeline_with(raw: heatseek_mesh::TriMesh, sel: u8, index: usize) {
    let Ok((mesh, _)) = validate::clean(raw) else {
        return; // clean's own target checks its refusals.
    };
    if sel & 4 != 0 {
        let lap = heatseek_spectral::laplacian(&mesh, heatseek_spectral::MassKind::default());
        assert!(lap.mass.iter().all(|m| m.is_finite() && *m > 0.0), "mass");
        assert!(
            lap.stiffness.data().iter().all(|w| w.is_finite()),
            "stiffness"
        );
        let opts = heatseek_spectral::EigOptions {
            dense_below: 0,
            ..Default::default()
        };
        let k = 1 + (sel as usize >> 3) % 12;
        if let Ok(ep) = heatseek_spectral::eigs(&lap, k, &opts) {
            assert!(ep.values.iter().all(|l| l.is_finite()), "{:?}", ep.values);
            assert!(ep
                .values
                .windows(2)
                .all(|w| w[0] <= w[1] + 1e-9 * w[1].abs().max(1.0)));
            for j in 0..ep.vectors.ncols() {
                for i in 0..ep.vectors.nrows() {
                    assert!(ep.vectors[(i, j)].is_finite(), "vector {j} entry {i}");
                }
            }
        }
    }
    match pipeline_indexes()[index].bag_for_mesh(&mesh) {
        Ok(b) => check_mesh_bag(&b),
        Err(e) => assert!(
            matches!(e, IndexError::Descriptor(_) | IndexError::Vocab(_)),
            "unexpected error: {e}"
        ),
    }
}

fn check_mesh_bag(b: &heatseek_index::MeshBag) {
    check_bag(&b.bag, "bag");
    for (i, p) in b.parts.iter().enumerate() {
        check_bag(&p.bag, &format!("part {i}"));
        assert!(p.area_fraction > 0.0 && p.area_fraction <= 1.0);
    }
}

fn check_bag(bag: &[f32], what: &str) {
    assert!(
        bag.iter().all(|x| x.is_finite() && *x >= 0.0),
        "{what}: {bag:?}"
    );
    let s: f32 = bag.iter().sum();
    assert!((s - 1.0).abs() < 1e-4, "{what} sums to {s}");
}
