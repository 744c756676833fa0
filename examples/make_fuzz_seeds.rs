//! Writes the fuzz seed corpora, `fuzz/seeds/<target>/`: small valid files of every format
//! and flavour (from heatseek's own writers and by hand), the bad-input corpus of
//! `crates/mesh/tests/bad/`, a real index file and real descriptor cache entries (from an
//! ingest of two small meshes), and byte-coded meshes for `clean` and `pipeline`. Each seed
//! is stripped of what its target prepends (see `fuzz/src/checks.rs`).
//!
//! ```text
//! cargo run --release --example make_fuzz_seeds     # rewrites fuzz/seeds/
//! ```

use std::path::{Path, PathBuf};

use heatseek_ingest::{ingest_dir, IngestOptions};
use heatseek_mesh::io::{self, Format, PlyExtras};
use heatseek_mesh::TriMesh;

#[path = "../fuzz/src/checks.rs"]
#[allow(unused)]
mod checks;

fn tetra_plus() -> TriMesh {
    TriMesh::new(
        vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.5, 0.5, 0.5],
        ],
        vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2], [4, 1, 2]],
    )
}

fn written(m: &TriMesh, f: Format) -> Vec<u8> {
    let mut b = Vec::new();
    io::write_to(&mut b, m, f).unwrap();
    b
}

fn strip<'a>(data: &'a [u8], prefix: &[u8]) -> Option<&'a [u8]> {
    data.strip_prefix(prefix)
}

/// The file after its first line (for inputs whose first line the target supplies).
fn after_first_line(data: &[u8]) -> &[u8] {
    match data.iter().position(|&b| b == b'\n') {
        Some(i) => &data[i + 1..],
        None => &[],
    }
}

struct Out {
    root: PathBuf,
    count: usize,
}

impl Out {
    fn put(&mut self, target: &str, name: &str, data: &[u8]) {
        let dir = self.root.join(target);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(name), data).unwrap();
        self.count += 1;
    }
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let seeds = root.join("fuzz/seeds");
    let _ = std::fs::remove_dir_all(&seeds);
    let mut out = Out {
        root: seeds.clone(),
        count: 0,
    };
    let m = tetra_plus();
    let small = heatseek_mesh::subdivide::icosphere(1);

    // OBJ
    out.put("read_obj", "tetra.obj", &written(&m, Format::Obj));
    out.put(
        "read_obj",
        "groups_slashes_negative.obj",
        b"mtllib x.mtl\no a\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1/1 2//1 -1\ng b\nusemtl m\ns 1\nv 1 1 0\nf 2 4 3 1\nl 1 2 3\np 1\n",
    );
    out.put(
        "read_obj",
        "crlf_comments.obj",
        b"# c\r\nv 0 0 0 1\r\nv 1 0 0\r\nv 0 1 0\r\n\r\nf 1 2 3 # t\r\n",
    );
    // OFF
    out.put("read_off", "tetra.off", &written(&m, Format::Off));
    out.put(
        "read_off",
        "modelnet_quad.off",
        b"OFF5 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n0 0 1\n4 0 1 2 3\n3 0 1 4\n",
    );
    out.put(
        "read_off",
        "coff_comments.off",
        b"# c\nCOFF\n\n3 1 3\n0 0 0 255 0 0 255\n1 0 0 0 255 0 255 # v\n0 1 0 0 0 255 255\n3 0 1 2 9 9 9\n",
    );
    // PLY ASCII: colours and a float property, and the fan of a quad.
    let q = [0.5f32; 5];
    let props = [("quality", &q[..])];
    let mut ascii = Vec::new();
    let extras = PlyExtras {
        colors: Some(&[[1, 2, 3]; 5]),
        properties: &props,
    };
    io::write_ply_to(&mut ascii, &m, &extras, false).unwrap();
    out.put(
        "read_ply_ascii",
        "tetra_colours.ply",
        strip(&ascii, checks::PLY_ASCII_PREFIX).unwrap(),
    );
    out.put(
        "read_ply_ascii",
        "quad_uint_list_extra_element.ply",
        b"comment c\nobj_info o\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar uint vertex_index\nelement edge 1\nproperty int vertex1\nproperty int vertex2\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n0 1\n",
    );
    // PLY binary: little endian from the writer (with extras), big endian by hand.
    let mut le = Vec::new();
    io::write_ply_to(&mut le, &small, &extras_for(&small), true).unwrap();
    let body = strip(&le, checks::PLY_LE_PREFIX).unwrap();
    out.put(
        "read_ply_binary",
        "icosphere1_le.ply",
        &[&[0u8][..], body].concat(),
    );
    let mut be = vec![1u8];
    be.extend_from_slice(b"element vertex 3\nproperty double x\nproperty double y\nproperty double z\nelement face 1\nproperty list uint short vertex_index\nend_header\n");
    for x in [0.0f64, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0] {
        be.extend_from_slice(&x.to_be_bytes());
    }
    be.extend_from_slice(&[0, 0, 0, 3, 0, 0, 0, 1, 0, 2]);
    out.put("read_ply_binary", "triangle_be.ply", &be);
    let mut le2 = vec![0u8];
    le2.extend_from_slice(b"element vertex 3\nproperty uchar x\nproperty char y\nproperty ushort z\nproperty list uchar float junk\nelement face 1\nproperty list char int vertex_indices\nend_header\n");
    le2.extend_from_slice(&[0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 1, 0, 0, 0]);
    le2.extend_from_slice(&[3, 0, 0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0]);
    out.put("read_ply_binary", "small_types_le.ply", &le2);
    // STL
    let ascii_stl = b"solid s\nfacet normal 0 0 1\n outer loop\n  vertex 0 0 0\n  vertex 1 0 0\n  vertex 0 1 0\n endloop\nendfacet\nfacet normal 0 0 1\n outer loop\n  vertex 1 0 0\n  vertex 1 1 0\n  vertex 0 1 0\n  vertex 0.5 2 0\n endloop\nendfacet\nendsolid s\n";
    out.put(
        "read_stl_ascii",
        "two_facets.stl",
        after_first_line(ascii_stl),
    );
    out.put(
        "read_stl_binary",
        "tetra.stl",
        &written(&m, Format::Stl)[80..],
    );
    out.put(
        "read_stl_binary",
        "icosphere1.stl",
        &written(&small, Format::Stl)[80..],
    );

    // XYZ: a small cloud (a bumpy 8 × 8 grid: clouds need 50 points), with a comment,
    // tabs and extra columns (normals); and the same points as a vertex-only OBJ, for
    // the cloud path of that reader.
    let grid: Vec<[i32; 3]> = (0..64).map(|i| [i % 8, i / 8, (i * 7) % 3]).collect();
    let mut xyz = b"# grid\n".to_vec();
    for (i, p) in grid.iter().enumerate() {
        let sep = if i % 2 == 0 { " " } else { "\t" };
        xyz.extend(format!("{}{sep}{}{sep}{} 0 0 1\n", p[0], p[1], p[2]).bytes());
    }
    out.put("read_xyz", "grid64.xyz", &xyz);
    let mut v_only = Vec::new();
    for p in &grid {
        v_only.extend(format!("v {} {} {}\n", p[0], p[1], p[2]).bytes());
    }
    out.put("read_obj", "grid64_points.obj", &v_only);

    // The bad-input corpus, to the target whose prefix it has.
    let bad = root.join("crates/mesh/tests/bad");
    let mut names: Vec<_> = std::fs::read_dir(&bad)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    names.sort();
    for p in names {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        let data = std::fs::read(&p).unwrap();
        let bad_name = format!("bad_{name}");
        match p.extension().and_then(|e| e.to_str()) {
            Some("obj") => out.put("read_obj", &bad_name, &data),
            Some("xyz") => out.put("read_xyz", &bad_name, &data),
            Some("off") => out.put("read_off", &bad_name, &data),
            Some("ply") => {
                if let Some(rest) = strip(&data, checks::PLY_ASCII_PREFIX) {
                    out.put("read_ply_ascii", &bad_name, rest);
                } else if let Some(rest) = strip(&data, checks::PLY_LE_PREFIX) {
                    out.put("read_ply_binary", &bad_name, &[&[0u8][..], rest].concat());
                } else if let Some(rest) = strip(&data, checks::PLY_BE_PREFIX) {
                    out.put("read_ply_binary", &bad_name, &[&[1u8][..], rest].concat());
                } else {
                    // Bad before the format line: the ASCII target still sees the rest.
                    out.put("read_ply_ascii", &bad_name, &data);
                }
            }
            Some("stl") if name.starts_with("stl_ascii") => {
                out.put("read_stl_ascii", &bad_name, after_first_line(&data))
            }
            Some("stl") => out.put("read_stl_binary", &bad_name, data.get(80..).unwrap_or(&[])),
            _ => {}
        }
    }

    // clean: byte-coded soups (see checks::soup): a tetrahedron, one with a duplicate and a
    // degenerate face, one with a NaN and an index one past the end.
    let tet = [2u8, 0, 0, 0, 0, 16, 0, 0, 0, 16, 0, 0, 0, 16];
    let faces = [0u8, 2, 1, 0, 1, 3, 1, 2, 3, 0, 3, 2];
    out.put("clean", "tetra", &[&tet[..], &faces[..]].concat());
    out.put(
        "clean",
        "duplicate_degenerate",
        &[&tet[..], &faces[..], &[2, 1, 0, 0, 0, 1, 0, 1, 2]].concat(),
    );
    out.put(
        "clean",
        "hostile",
        &[
            &[2u8, 0, 0x80, 0, 0, 16, 0, 0, 0, 16, 0, 0, 0, 16][..],
            &[0, 1, 4, 0, 1, 2],
        ]
        .concat(),
    );
    // pipeline (and pipeline_small, the same bytes on a level-1 sphere with small
    // parameters): the sphere untouched (product parameters, with the Lanczos check),
    // edited (moved, deleted, pinched, flattened), and a soup with small parameters.
    for target in ["pipeline", "pipeline_small"] {
        out.put(target, "sphere", &[4u8, 0]);
        out.put(
            target,
            "sphere_edited",
            &[
                0x0cu8, 0xfe, 0, 7, 0, 20, 30, 40, 1, 9, 0, 2, 5, 6, 4, 2, 128, 3, 1, 2, 3,
            ],
        );
        out.put(
            target,
            "soup_small_params",
            &[&[7u8][..], &tet[..], &faces[..]].concat(),
        );
    }

    // A real index file and cache entries: ingest two small meshes with a cache.
    let dir = tempfile::tempdir().unwrap();
    let lib = dir.path().join("lib");
    std::fs::create_dir_all(lib.join("round")).unwrap();
    std::fs::create_dir_all(lib.join("flat")).unwrap();
    let ball = heatseek_mesh::subdivide::icosphere(2);
    let mut flat = ball.clone();
    flat.positions.iter_mut().for_each(|p| p[2] *= 0.3);
    let mut two = ball.clone();
    let mut moved = small.clone();
    heatseek_mesh::transform::translate(&mut moved, [3.0, 0.0, 0.0]);
    two.append(&moved);
    io::write(&lib.join("round/ball.ply"), &ball, Format::Ply).unwrap();
    io::write(&lib.join("flat/flat.ply"), &flat, Format::Ply).unwrap();
    io::write(&lib.join("round/two_parts.ply"), &two, Format::Ply).unwrap();
    let cache = dir.path().join("cache");
    let mut opts = IngestOptions {
        jobs: 1,
        cache_dir: Some(cache.clone()),
        ..Default::default()
    };
    opts.params.vocab_size = 4;
    let (index, _) = ingest_dir(&lib, &opts).unwrap();
    let file = index.to_bytes().unwrap();
    out.put("index_file", "ingested.hsx", &[&[0u8][..], &file].concat());
    out.put(
        "index_file",
        "ingested_body",
        &[&[1u8][..], &file[24..]].concat(),
    );
    let mut entries: Vec<_> = std::fs::read_dir(&cache)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort_by_key(|p| std::fs::metadata(p).unwrap().len());
    let entry = std::fs::read(&entries[0]).unwrap();
    out.put(
        "descriptor_cache",
        "entry.hsd",
        &[&[0u8][..], &entry].concat(),
    );
    out.put(
        "descriptor_cache",
        "entry_body",
        &[&[1u8][..], &entry[24..]].concat(),
    );

    println!("wrote {} seeds under {}", out.count, seeds.display());
}

fn extras_for(m: &TriMesh) -> PlyExtras<'static> {
    let n = m.vertex_count();
    let colors: &'static [[u8; 3]] = Box::leak(vec![[9, 8, 7]; n].into_boxed_slice());
    PlyExtras {
        colors: Some(colors),
        properties: &[],
    }
}
