//! What each fuzz target does with one input, and what it asserts. One copy of the logic:
//! the cargo-fuzz targets (`fuzz/fuzz_targets/*.rs`, nightly) call these functions, and the
//! stable test `tests/fuzz_regressions.rs` includes this file (`#[path]`) and runs every
//! committed seed and regression input through the same functions.
//!
//! Contract checked on every input: no panic; a reader's `Err` is a typed
//! [`heatseek_mesh::MeshError`] whose message names where; an `Ok` mesh is what the reader
//! promises (indices in range, finite coordinates) and, after `load`/`clean`, what the
//! Laplacian needs (no degenerate, duplicate or unused vertex or face; facts that agree
//! with the mesh); writing it and reading it back gives the same mesh. The pipeline target
//! checks that a bag has no NaN, sums to 1, and that every error is a typed descriptor or
//! vocabulary error.
//!
//! Self-contained on purpose (only heatseek crates and std), so that `#[path]` inclusion
//! works from the root package's tests.

#![allow(dead_code)]

use std::collections::HashSet;
use std::path::Path;
use std::sync::OnceLock;

use heatseek_index::{Index, IndexError, IndexParams, Vocabulary, INDEX_FORMAT};
use heatseek_mesh::io::{self, Format};
use heatseek_mesh::{load_bytes, validate, ErrorKind, MeshError, MeshReport, TriMesh};

/// What a target does with one input.
pub type Target = fn(&[u8]);

/// All targets, by name (the names of `fuzz/fuzz_targets/*.rs` and of the seed folders).
pub const TARGETS: &[(&str, Target)] = &[
    ("read_obj", read_obj),
    ("read_off", read_off),
    ("read_ply_ascii", read_ply_ascii),
    ("read_ply_binary", read_ply_binary),
    ("read_stl_ascii", read_stl_ascii),
    ("read_stl_binary", read_stl_binary),
    ("clean", clean),
    ("index_file", index_file),
    ("descriptor_cache", descriptor_cache),
    ("pipeline", pipeline),
];

// ---------------------------------------------------------------------------------------
// Mesh readers

/// OBJ: the input is the file.
pub fn read_obj(data: &[u8]) {
    reader(data, Format::Obj);
}

/// OFF: the input is the file.
pub fn read_off(data: &[u8]) {
    reader(data, Format::Off);
}

/// The header lines a PLY target puts before its input.
pub const PLY_ASCII_PREFIX: &[u8] = b"ply\nformat ascii 1.0\n";
/// Binary PLY prefixes, little and big endian.
pub const PLY_LE_PREFIX: &[u8] = b"ply\nformat binary_little_endian 1.0\n";
/// See [`PLY_LE_PREFIX`].
pub const PLY_BE_PREFIX: &[u8] = b"ply\nformat binary_big_endian 1.0\n";

/// ASCII PLY: the input is the file after `ply` and `format ascii 1.0` (the rest of the
/// header and the body), so every mutation lands in the ASCII paths.
pub fn read_ply_ascii(data: &[u8]) {
    reader(&[PLY_ASCII_PREFIX, data].concat(), Format::Ply);
}

/// Binary PLY: the first byte's low bit picks little (0) or big (1) endian; the rest is the
/// file after the `format` line.
pub fn read_ply_binary(data: &[u8]) {
    let Some((&sel, rest)) = data.split_first() else {
        return;
    };
    let prefix = if sel & 1 == 0 {
        PLY_LE_PREFIX
    } else {
        PLY_BE_PREFIX
    };
    reader(&[prefix, rest].concat(), Format::Ply);
}

/// The line an ASCII STL target puts before its input.
pub const STL_ASCII_PREFIX: &[u8] = b"solid fuzz\n";

/// ASCII STL: the input is the file after its `solid` line. (A binary-looking input still
/// goes to the binary reader, as it would in a file.)
pub fn read_stl_ascii(data: &[u8]) {
    reader(&[STL_ASCII_PREFIX, data].concat(), Format::Stl);
}

/// Binary STL: the input is the file after its 80-byte header (the header is zeros, so it
/// never reads as ASCII): triangle count and records.
pub fn read_stl_binary(data: &[u8]) {
    reader(&[&[0u8; 80][..], data].concat(), Format::Stl);
}

/// Runs the raw reader and the full load on `data` and checks both.
pub fn reader(data: &[u8], format: Format) {
    match io::read_raw(data, format) {
        Ok(raw) => {
            check_raw(&raw.mesh);
            roundtrip(&raw.mesh, format);
        }
        Err(e) => check_error(&e),
    }
    match load_bytes(data, format) {
        Ok((mesh, report)) => check_clean(&mesh, &report),
        Err(e) => check_error(&e),
    }
}

/// A refusal: typed, with a message that says where (or the file as a whole).
pub fn check_error(e: &MeshError) {
    assert_ne!(
        e.kind(),
        ErrorKind::Io,
        "an in-memory read failed with I/O: {e}"
    );
    let msg = e.to_string();
    assert!(
        msg.starts_with("<bytes>"),
        "message does not name the input: {msg}"
    );
    assert!(
        msg.len() < 400,
        "message too long ({} bytes): {msg}",
        msg.len()
    );
    assert!(e.location().is_some(), "{msg}");
}

/// What a reader promises: indices in range, coordinates finite.
pub fn check_raw(m: &TriMesh) {
    let n = m.positions.len();
    for (i, p) in m.positions.iter().enumerate() {
        assert!(
            p.iter().all(|x| x.is_finite()),
            "vertex {i} not finite: {p:?}"
        );
    }
    for (f, t) in m.faces.iter().enumerate() {
        assert!(
            t.iter().all(|&v| (v as usize) < n),
            "face {f} {t:?} out of range ({n} vertices)"
        );
    }
}

/// Writing a mesh as read and reading it back gives the same mesh (every writer is
/// bit-exact for what its reader returns: STL positions are f32 already).
pub fn roundtrip(m: &TriMesh, format: Format) {
    if m.faces.is_empty() {
        return; // Writers of an empty mesh give files the readers refuse (no faces).
    }
    if format == Format::Stl && m.positions.len() != referenced(m) {
        return; // STL has no unreferenced vertices to write.
    }
    let mut buf = Vec::new();
    io::write_to(&mut buf, m, format).expect("writing to memory");
    let back = io::read_bytes(&buf, format)
        .unwrap_or_else(|e| panic!("re-reading a written {format} file failed: {e}"));
    if format == Format::Obj {
        // OBJ welds equal positions; the writer keeps them, so compare face corners by position.
        assert_eq!(back.faces.len(), m.faces.len(), "OBJ round trip face count");
        for (a, b) in back.faces.iter().zip(&m.faces) {
            let pa = a.map(|v| back.positions[v as usize]);
            let pb = b.map(|v| m.positions[v as usize]);
            assert_eq!(pa, pb, "OBJ round trip changed a face");
        }
    } else {
        assert_eq!(&back, m, "{format} round trip changed the mesh");
    }
}

fn referenced(m: &TriMesh) -> usize {
    m.faces.iter().flatten().collect::<HashSet<_>>().len()
}

/// What `load`/`clean` promise, checked against the mesh itself; and cleaning is idempotent.
pub fn check_clean(m: &TriMesh, r: &MeshReport) {
    check_raw(m);
    let n = m.positions.len();
    assert!(!m.faces.is_empty(), "a clean mesh without faces");
    let mut used = vec![false; n];
    let mut seen = HashSet::new();
    for (f, t) in m.faces.iter().enumerate() {
        assert!(
            t[0] != t[1] && t[1] != t[2] && t[0] != t[2],
            "face {f} {t:?} repeats a vertex"
        );
        let mut key = *t;
        key.sort_unstable();
        assert!(
            seen.insert(key),
            "face {f} {t:?} duplicates an earlier face"
        );
        let a = m.face_area(f);
        assert!(a.is_finite() && a > 0.0, "face {f} has area {a}");
        for &v in t {
            used[v as usize] = true;
        }
    }
    assert!(
        used.iter().all(|&u| u),
        "a clean mesh has an unreferenced vertex"
    );
    let facts = &r.facts;
    assert_eq!(facts.vertices, n);
    assert_eq!(facts.faces, m.faces.len());
    assert_eq!(facts.component_vertices.len(), facts.components);
    assert_eq!(facts.component_vertices.iter().sum::<usize>(), n);
    assert_eq!(r.component_labels.len(), n);
    assert_eq!(
        facts.euler_characteristic,
        n as i64 - facts.edges as i64 + m.faces.len() as i64
    );
    assert!(facts.total_area.is_finite() && facts.total_area > 0.0);
    assert_eq!(r.old_to_new.len(), r.input_vertices);
    let kept = r.old_to_new.iter().flatten().count();
    assert_eq!(kept, n, "old_to_new maps {kept} vertices to a mesh of {n}");
    let again = validate::clean(m.clone()).expect("cleaning a clean mesh failed");
    assert_eq!(&again.0, m, "cleaning is not idempotent");
    assert!(!again.1.repairs.changed(), "{:?}", again.1.repairs);
}

// ---------------------------------------------------------------------------------------
// Meshes from bytes (clean and pipeline targets)

/// Reads bytes as numbers, zeros after the end.
pub struct Bytes<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Bytes<'a> {
    /// Reads from the start of `data`.
    pub fn new(data: &'a [u8]) -> Self {
        Bytes { data, pos: 0 }
    }
    /// The next byte (0 after the end).
    pub fn u8(&mut self) -> u8 {
        let b = self.data.get(self.pos).copied().unwrap_or(0);
        self.pos += 1;
        b
    }
    /// The next two bytes, little endian.
    pub fn u16(&mut self) -> u16 {
        u16::from_le_bytes([self.u8(), self.u8()])
    }
    /// Bytes left.
    pub fn left(&self) -> usize {
        self.data.len().saturating_sub(self.pos)
    }
}

/// A triangle soup from bytes: vertex count, a power-of-two scale, coordinates on a small
/// grid (so coincident, collinear and coplanar corners are common), then faces as index
/// triples. With `hostile`, the byte 0x80 gives a NaN or infinite coordinate and indices
/// may point one past the end (what `clean` must refuse).
pub fn soup(data: &[u8], hostile: bool) -> TriMesh {
    let mut b = Bytes::new(data);
    let nv = 3 + (b.u8() % 62) as usize;
    let scale = 2f64.powi((b.u8() as i8 as i32) / 4);
    let mut positions = Vec::with_capacity(nv);
    for _ in 0..nv {
        let mut p = [0.0; 3];
        for x in &mut p {
            let c = b.u8();
            *x = match c {
                0x80 if hostile => {
                    [f64::NAN, f64::INFINITY, f64::NEG_INFINITY][b.u8() as usize % 3]
                }
                _ => (c as i8) as f64 / 16.0 * scale,
            };
        }
        positions.push(p);
    }
    let range = nv as u32 + u32::from(hostile);
    let mut faces = Vec::new();
    while b.left() >= 3 && faces.len() < 512 {
        faces.push([0; 3].map(|_: u32| b.u8() as u32 % range));
    }
    TriMesh::new(positions, faces)
}

/// A level-2 icosphere (162 vertices, 320 faces) changed by byte-coded edits: move a
/// vertex, delete a face, move a vertex onto another (degenerate faces, pinches), add a
/// face, flatten the sphere; the first byte scales the whole by a power of two.
pub fn edited_sphere(data: &[u8]) -> TriMesh {
    static BASE: OnceLock<TriMesh> = OnceLock::new();
    let mut m = BASE
        .get_or_init(|| heatseek_mesh::subdivide::icosphere(2))
        .clone();
    let mut b = Bytes::new(data);
    let e = (b.u8() as i8 as i32) / 2;
    let nv = m.positions.len();
    let mut deleted = vec![false; m.faces.len()];
    let mut ops = 0;
    while b.left() >= 3 && ops < 64 {
        ops += 1;
        match b.u8() % 5 {
            0 => {
                let v = b.u16() as usize % nv;
                for k in 0..3 {
                    m.positions[v][k] += (b.u8() as i8) as f64 / 64.0;
                }
            }
            1 => {
                let f = b.u16() as usize % deleted.len();
                deleted[f] = true;
            }
            2 => {
                let (v, w) = (b.u8() as usize % nv, b.u8() as usize % nv);
                m.positions[v] = m.positions[w];
            }
            3 => {
                let t = [0; 3].map(|_: u32| (b.u8() as u32) % nv as u32);
                m.faces.push(t);
                deleted.push(false);
            }
            _ => {
                let axis = b.u8() as usize % 3;
                let s = (b.u8() as f64) / 255.0;
                m.positions.iter_mut().for_each(|p| p[axis] *= s);
            }
        }
    }
    let faces = m
        .faces
        .iter()
        .zip(&deleted)
        .filter(|(_, d)| !**d)
        .map(|(f, _)| *f)
        .collect();
    let mut m = TriMesh::new(m.positions, faces);
    heatseek_mesh::transform::scale(&mut m, 2f64.powi(e));
    m
}

/// `clean` (validation and repair) on a hostile soup: Err is typed, Ok is a clean mesh.
pub fn clean(data: &[u8]) {
    let m = soup(data, true);
    match validate::clean(m) {
        Ok((mesh, report)) => check_clean(&mesh, &report),
        Err(e) => check_error(&e),
    }
}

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
/// See [`CACHE_MAGIC`].
pub const CACHE_VERSION: u32 = 2;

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

/// Two small indexes sharing one vocabulary: the product's parameters (K = 100, parts of
/// at least 50 vertices) and small ones (K = 8, parts of 4 vertices and up) so that the
/// soups' little components are solved too.
fn pipeline_indexes() -> &'static [Index; 2] {
    static IDX: OnceLock<[Index; 2]> = OnceLock::new();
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
        [make(params), make(small)]
    })
}

/// First byte: bit 0 picks the mesh (edited sphere or soup), bit 1 the index parameters
/// (product or small). The mesh is cleaned as `load` cleans it; then (a) the Laplacian and
/// the Lanczos path of the eigensolver (forced for small meshes, where the product takes
/// the dense path) must give finite values and vectors or a typed error, and (b)
/// `Index::bag_for_mesh` must give a bag of finite non-negative numbers summing to 1 (and
/// such part bags), or a typed descriptor/vocabulary error.
pub fn pipeline(data: &[u8]) {
    let Some((&sel, rest)) = data.split_first() else {
        return;
    };
    let raw = if sel & 1 == 0 {
        edited_sphere(rest)
    } else {
        soup(rest, false)
    };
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
    let index = &pipeline_indexes()[usize::from(sel & 2 != 0)];
    match index.bag_for_mesh(&mesh) {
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
