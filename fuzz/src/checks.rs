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
//! works from the root package's tests. This file needs only `heatseek-mesh`; the targets
//! that go through `heatseek-index` (and so faer: the costly part of an ASan build) are in
//! `checks_index.rs`, which the fuzz crate builds only with its default `index` feature
//! (`--no-default-features` builds the mesh targets alone, as CI's short run does).

#![allow(dead_code)]

use std::collections::HashSet;
use std::sync::OnceLock;

use heatseek_mesh::cloud::MIN_CLOUD_POINTS;
use heatseek_mesh::io::{self, Format};
use heatseek_mesh::validate::MAX_COORDINATE;
use heatseek_mesh::{
    clean_points, load_bytes, load_shape_bytes, validate, ErrorKind, MeshError, MeshReport,
    PointCloud, Shape, TriMesh,
};

/// What a target does with one input.
pub type Target = fn(&[u8]);

/// The mesh targets, by name (the names of `fuzz/fuzz_targets/*.rs` and of the seed
/// folders); the others are in `checks_index.rs` ([`TARGETS`] and theirs: every target).
pub const TARGETS: &[(&str, Target)] = &[
    ("read_obj", read_obj),
    ("read_off", read_off),
    ("read_ply_ascii", read_ply_ascii),
    ("read_ply_binary", read_ply_binary),
    ("read_stl_ascii", read_stl_ascii),
    ("read_stl_binary", read_stl_binary),
    ("read_xyz", read_xyz),
    ("clean", clean),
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

/// XYZ point clouds: the input is the file (the reader is also reached by every vertex-only
/// input of the other targets, through [`reader`]'s shape load).
pub fn read_xyz(data: &[u8]) {
    reader(data, Format::Xyz);
}

/// Runs the raw reader, the mesh load and the shape load (mesh or point cloud) on `data`
/// and checks all three.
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
    match load_shape_bytes(data, format) {
        Ok((Shape::Mesh(mesh), report)) => check_clean(&mesh, &report),
        Ok((Shape::Cloud(cloud), report)) => check_cloud(&cloud, &report),
        Err(e) => check_error(&e),
    }
}

/// What `clean_points` promises: enough distinct finite points within the coordinate bound,
/// a finite bounding box, facts and map consistent; and cleaning is idempotent.
pub fn check_cloud(c: &PointCloud, r: &MeshReport) {
    let n = c.positions.len();
    assert!(n >= MIN_CLOUD_POINTS, "a clean cloud of {n} points");
    for (i, p) in c.positions.iter().enumerate() {
        assert!(
            p.iter().all(|x| x.is_finite() && x.abs() <= MAX_COORDINATE),
            "point {i} out of bounds: {p:?}"
        );
    }
    let facts = &r.facts;
    assert_eq!(facts.vertices, n);
    assert_eq!(facts.faces, 0);
    assert!(facts.bbox_diagonal.is_finite(), "{}", facts.bbox_diagonal);
    check_old_to_new(r, n);
    let (again, rep) = clean_points(c.positions.clone()).expect("cleaning a clean cloud failed");
    assert_eq!(&again, c, "cleaning a cloud is not idempotent");
    assert_eq!(rep.repairs.near_vertices_welded, 0);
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

/// Writing a mesh as read and reading it back gives the same mesh: bit-exact for OFF and
/// PLY; OBJ (which welds equal positions) and STL (binary f32, welded) by face corners,
/// STL's rounded to f32 (the ASCII STL reader keeps a double's digits; the writer has only
/// f32: a finding of the campaign, `regressions/read_stl_ascii/f64_digits_round_trip`).
pub fn roundtrip(m: &TriMesh, format: Format) {
    if m.faces.is_empty() {
        return; // Writers of an empty mesh give files the readers refuse (no faces).
    }
    if format == Format::Stl
        && (m.positions.len() != referenced(m)
            || m.positions
                .iter()
                .flatten()
                .any(|x| x.abs() > f32::MAX as f64))
    {
        // STL has no unreferenced vertices to write, nor coordinates beyond f32 (a raw
        // read may have them; `clean` refuses them).
        return;
    }
    let mut buf = Vec::new();
    io::write_to(&mut buf, m, format).expect("writing to memory");
    let back = io::read_bytes(&buf, format)
        .unwrap_or_else(|e| panic!("re-reading a written {format} file failed: {e}"));
    let as_f32 = |p: [f64; 3]| p.map(|x| x as f32);
    match format {
        Format::Obj | Format::Stl => {
            assert_eq!(
                back.faces.len(),
                m.faces.len(),
                "{format} round trip face count"
            );
            for (a, b) in back.faces.iter().zip(&m.faces) {
                let pa = a.map(|v| back.positions[v as usize]);
                let pb = b.map(|v| m.positions[v as usize]);
                if format == Format::Obj {
                    assert_eq!(pa, pb, "OBJ round trip changed a face");
                } else {
                    assert_eq!(
                        pa.map(as_f32),
                        pb.map(as_f32),
                        "STL round trip changed a face"
                    );
                }
            }
        }
        _ => assert_eq!(&back, m, "{format} round trip changed the mesh"),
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
    check_old_to_new(r, n);
    let again = validate::clean(m.clone()).expect("cleaning a clean mesh failed");
    assert_eq!(&again.0, m, "cleaning is not idempotent");
    assert!(!again.1.repairs.changed(), "{:?}", again.1.repairs);
}

/// `old_to_new` maps every input vertex onto the clean mesh of `n` vertices: a removed one
/// to `None`, a welded one (`Repairs::near_vertices_welded`) to the vertex it was merged
/// into, so several input vertices may share a target. Every target is in range, every
/// clean vertex is a target, the clean vertices keep the file order of their first input
/// vertex, and the counts add up: input = clean + welded + unreferenced removed.
pub fn check_old_to_new(r: &MeshReport, n: usize) {
    let map = &r.old_to_new;
    assert_eq!(
        map.len(),
        r.input_vertices,
        "old_to_new has one entry per input vertex"
    );
    let mut next = 0usize; // The first input vertex of each clean vertex comes in order.
    let mut kept = 0usize;
    for (i, &t) in map.iter().enumerate() {
        let Some(t) = t else { continue };
        kept += 1;
        let t = t as usize;
        assert!(
            t < n,
            "old_to_new[{i}] = {t}, out of range for {n} vertices"
        );
        assert!(t <= next, "old_to_new[{i}] = {t} skips clean vertex {next}");
        if t == next {
            next += 1;
        }
    }
    assert_eq!(
        next, n,
        "clean vertices {next}..{n} are no input vertex's target"
    );
    let welded = r.repairs.near_vertices_welded;
    assert!(
        kept - n <= welded,
        "{kept} input vertices map onto {n}, but only {welded} were welded"
    );
    assert_eq!(
        r.input_vertices,
        n + welded + r.repairs.unreferenced_vertices_removed,
        "input vertices != clean + welded + unreferenced removed ({:?})",
        r.repairs
    );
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
    edit(icosphere(2), data)
}

/// [`edited_sphere`] from a level-1 icosphere (42 vertices, 80 faces): the cheap pipeline
/// target's mesh, whose dense eigensolve costs a fiftieth of the level-2 one's.
pub fn edited_small_sphere(data: &[u8]) -> TriMesh {
    edit(icosphere(1), data)
}

/// A copy of the icosphere of subdivision `level` (0..=2), made once.
fn icosphere(level: usize) -> TriMesh {
    static BASE: [OnceLock<TriMesh>; 3] = [OnceLock::new(), OnceLock::new(), OnceLock::new()];
    BASE[level]
        .get_or_init(|| heatseek_mesh::subdivide::icosphere(level as u32))
        .clone()
}

/// The byte-coded edits of [`edited_sphere`] applied to `m`.
fn edit(mut m: TriMesh, data: &[u8]) -> TriMesh {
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
