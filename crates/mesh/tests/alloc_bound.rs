//! Memory: no input of N bytes makes a reader (or the full load) allocate much more than a
//! small multiple of N. A counting global allocator measures the peak of live heap bytes
//! during each read, on headers that claim 2^31 (or 2^64 - 1) elements, truncated and
//! bad files, and valid files of several sizes in every format.
//!
//! The bound is `FACTOR * N + SLACK`: the worst valid file measured is an OBJ of bare
//! `v 0 0 0` lines (8 bytes each: our position, tobj's, the weld map); a reader that
//! trusted a header's count would need gigabytes.

use heatseek_mesh::io::{self, Format};
use heatseek_mesh::{load_bytes, TriMesh};

/// Peak live bytes allowed per input byte.
const FACTOR: usize = 24;
/// Plus this much whatever the input (buffers of fixed size, error messages).
const SLACK: usize = 256 << 10;

#[path = "../../../tests/support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::peak_of;

const FORMATS: [Format; 4] = [Format::Obj, Format::Off, Format::Ply, Format::Stl];

/// Inputs that claim far more than they hold.
fn hostile() -> Vec<(String, Format, Vec<u8>)> {
    let mut v: Vec<(String, Format, Vec<u8>)> = Vec::new();
    let mut add = |name: &str, f: Format, data: Vec<u8>| v.push((name.to_string(), f, data));
    for n in ["2147483648", "4294967295", "18446744073709551615"] {
        add(
            &format!("off {n} vertices"),
            Format::Off,
            format!("OFF\n{n} 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n").into_bytes(),
        );
        add(
            &format!("off {n} faces"),
            Format::Off,
            format!("OFF\n3 {n} 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n").into_bytes(),
        );
        add(
            &format!("off face of {n} corners"),
            Format::Off,
            format!("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n{n} 0 1 2\n").into_bytes(),
        );
        for enc in ["ascii", "binary_little_endian", "binary_big_endian"] {
            let head = |vcount: &str, fcount: &str, extra: &str| {
                format!(
                    "ply\nformat {enc} 1.0\n{extra}element vertex {vcount}\nproperty float x\nproperty float y\nproperty float z\nelement face {fcount}\nproperty list uchar int vertex_indices\nend_header\n"
                )
                .into_bytes()
            };
            let mut body = head(n, "1", "");
            body.extend_from_slice(&[0u8; 64]);
            add(&format!("ply {enc} {n} vertices"), Format::Ply, body);
            let mut body = head("3", n, "");
            body.extend_from_slice(&[0u8; 64]);
            add(&format!("ply {enc} {n} faces"), Format::Ply, body);
            // An element of no properties: no bytes per element, any count.
            let mut body = head("3", "1", &format!("element nothing {n}\n"));
            body.extend_from_slice(&[0u8; 64]);
            add(&format!("ply {enc} {n} empty elements"), Format::Ply, body);
        }
        // A binary face whose list says 2^32 - 1 indices.
        let mut b = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uint int vertex_indices\nend_header\n".to_vec();
        b.extend_from_slice(&[0u8; 36]);
        b.extend_from_slice(&u32::MAX.to_le_bytes());
        b.extend_from_slice(&[0u8; 16]);
        add("ply binary list of 2^32-1", Format::Ply, b);
    }
    for n in [1u32 << 31, u32::MAX, 3] {
        let mut b = vec![0u8; 80];
        b.extend_from_slice(&n.to_le_bytes());
        b.extend_from_slice(&[0u8; 60]);
        add(&format!("stl binary {n} triangles"), Format::Stl, b);
    }
    add(
        "obj far index",
        Format::Obj,
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 2147483648\n".to_vec(),
    );
    add(
        "obj negative far index",
        Format::Obj,
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4294967296\n".to_vec(),
    );
    v
}

fn written(m: &TriMesh, f: Format, binary: bool) -> Vec<u8> {
    let mut b = Vec::new();
    if f == Format::Ply {
        io::write_ply_to(&mut b, m, &Default::default(), binary).unwrap();
    } else {
        io::write_to(&mut b, m, f).unwrap();
    }
    b
}

/// Valid files of growing size, and prefixes of one (truncations at many points).
fn valid_and_truncated() -> Vec<(String, Format, Vec<u8>)> {
    let mut v = Vec::new();
    for level in 0..=4 {
        let m = heatseek_mesh::subdivide::icosphere(level);
        for f in FORMATS {
            for binary in [false, true] {
                if binary && f != Format::Ply {
                    continue;
                }
                let data = written(&m, f, binary);
                if level == 2 {
                    for cut in (1..data.len()).step_by(97) {
                        v.push((format!("{f} level 2 cut at {cut}"), f, data[..cut].to_vec()));
                    }
                }
                v.push((format!("{f} binary={binary} level {level}"), f, data));
            }
        }
    }
    // ASCII STL: written by hand (the writer writes binary).
    let m = heatseek_mesh::subdivide::icosphere(3);
    let mut s = String::from("solid s\n");
    for fi in 0..m.face_count() {
        s.push_str("facet normal 0 0 0\nouter loop\n");
        for p in m.corners(fi) {
            s.push_str(&format!("vertex {} {} {}\n", p[0], p[1], p[2]));
        }
        s.push_str("endloop\nendfacet\n");
    }
    s.push_str("endsolid s\n");
    v.push(("stl ascii level 3".into(), Format::Stl, s.into_bytes()));
    // The densest OBJ: bare vertices and one face.
    let mut obj = String::from("v 0 0 0\n");
    for i in 0..20_000 {
        obj.push_str(&format!("v {} 0 0\n", i % 10));
    }
    obj.push_str("f 1 2 3\n");
    v.push((
        "obj 20k short v lines".into(),
        Format::Obj,
        obj.into_bytes(),
    ));
    v
}

fn bad_corpus() -> Vec<(String, Format, Vec<u8>)> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad");
    let mut v = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if let Some(f) = Format::from_extension(&p) {
            v.push((p.display().to_string(), f, std::fs::read(&p).unwrap()));
        }
    }
    v
}

#[test]
fn no_reader_allocates_much_more_than_its_input() {
    let mut worst = (0.0f64, String::new());
    let mut failures = Vec::new();
    let inputs: Vec<_> = hostile()
        .into_iter()
        .chain(valid_and_truncated())
        .chain(bad_corpus())
        .collect();
    assert!(inputs.len() > 200, "{} inputs", inputs.len());
    for (name, _format, data) in &inputs {
        // Every input through the reader of its own format, and through every other one
        // (a file with the wrong extension is read by that reader).
        for f in FORMATS {
            let peak = peak_of(|| {
                let _ = io::read_raw(data, f);
                let _ = load_bytes(data, f);
            });
            let bound = FACTOR * data.len() + SLACK;
            if peak > bound {
                failures.push(format!(
                    "{name} ({} bytes) as {f}: peak {peak} bytes > {bound}",
                    data.len()
                ));
            }
            if data.len() > 4096 {
                let ratio = peak as f64 / data.len() as f64;
                if ratio > worst.0 {
                    worst = (ratio, format!("{name} as {f}"));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    eprintln!(
        "largest peak/size on inputs over 4 kB: {:.1} ({})",
        worst.0, worst.1
    );
}

#[test]
fn the_counter_sees_an_allocation() {
    // The measurement itself: a 1 MB vector is seen, and freeing older memory does not
    // make the peak negative.
    let old = vec![0u8; 1 << 20];
    let peak = peak_of(|| {
        drop(old);
        let v = vec![1u8; 1 << 20];
        std::hint::black_box(&v);
    });
    assert!((1 << 20..(1 << 20) + 4096).contains(&peak), "{peak}");
}
