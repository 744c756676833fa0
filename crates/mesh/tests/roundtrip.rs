//! Every writer/reader pair round-trips generated meshes: faces exactly, positions
//! bit-exact (binary formats, and the ASCII ones too since they print shortest
//! round-trip decimals); STL stores f32, so positions come back rounded to f32.

use heatseek_mesh::io::{self, Format, PlyExtras};
use heatseek_mesh::{load, load_bytes, TriMesh};
use rand::{Rng, SeedableRng};

/// A closed, irregular mesh: a UV sphere with jittered positions (awkward decimals,
/// negative values, tiny and large magnitudes).
fn sphere(seed: u64, rings: u32, segs: u32, scale: f64) -> TriMesh {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut p = vec![[0.0, 0.0, scale]];
    for r in 1..rings {
        let th = std::f64::consts::PI * r as f64 / rings as f64;
        for s in 0..segs {
            let ph = 2.0 * std::f64::consts::PI * s as f64 / segs as f64;
            let j = 1.0 + 0.1 * rng.random::<f64>();
            p.push([
                scale * j * th.sin() * ph.cos(),
                scale * j * th.sin() * ph.sin(),
                scale * j * th.cos(),
            ]);
        }
    }
    p.push([0.0, 0.0, -scale]);
    let south = p.len() as u32 - 1;
    let id = |r: u32, s: u32| 1 + (r - 1) * segs + (s % segs);
    let mut f = Vec::new();
    for s in 0..segs {
        f.push([0, id(1, s), id(1, s + 1)]);
        f.push([south, id(rings - 1, s + 1), id(rings - 1, s)]);
    }
    for r in 1..rings - 1 {
        for s in 0..segs {
            f.push([id(r, s), id(r + 1, s), id(r + 1, s + 1)]);
            f.push([id(r, s), id(r + 1, s + 1), id(r, s + 1)]);
        }
    }
    TriMesh::new(p, f)
}

fn meshes() -> Vec<TriMesh> {
    vec![
        sphere(1, 5, 7, 1.0),
        sphere(2, 9, 13, 1e-3),
        sphere(3, 4, 3, 12345.678),
    ]
}

fn bytes(mesh: &TriMesh, format: Format) -> Vec<u8> {
    let mut out = Vec::new();
    io::write_to(&mut out, mesh, format).unwrap();
    out
}

#[test]
fn obj_off_ply_round_trip_bit_exact() {
    for m in meshes() {
        for format in [Format::Obj, Format::Off, Format::Ply] {
            let data = bytes(&m, format);
            let back = io::read_bytes(&data, format).unwrap();
            assert_eq!(back.faces, m.faces, "{format}: faces");
            let same = back
                .positions
                .iter()
                .zip(&m.positions)
                .all(|(a, b)| a.map(f64::to_bits) == b.map(f64::to_bits));
            assert!(
                same && back.positions.len() == m.positions.len(),
                "{format}: positions"
            );
            // And through load (validation keeps a clean mesh as it is).
            let (clean, report) = load_bytes(&data, format).unwrap();
            assert_eq!(clean, m);
            assert!(!report.repairs.changed());
            assert_eq!(report.facts.euler_characteristic, 2);
        }
    }
}

#[test]
fn ply_ascii_and_binary_with_extras_round_trip() {
    let m = sphere(4, 6, 8, 2.5);
    let n = m.vertex_count();
    let colors: Vec<[u8; 3]> = (0..n)
        .map(|i| [i as u8, (2 * i) as u8, 255 - i as u8])
        .collect();
    let a: Vec<f32> = (0..n).map(|i| i as f32 * 0.1 - 1.0).collect();
    let b: Vec<f32> = (0..n).map(|i| (i as f32).sqrt() * 1e-7).collect();
    let props = [("hks_t0", &a[..]), ("sihks_1", &b[..])];
    let extras = PlyExtras {
        colors: Some(&colors),
        properties: &props,
    };
    let dir = tempfile::tempdir().unwrap();
    for binary in [false, true] {
        let path = dir.path().join(format!("x{binary}.ply"));
        io::write_ply(&path, &m, &extras, binary).unwrap();
        let (back, _) = load(&path).unwrap();
        assert_eq!(back, m, "binary={binary}");
        let data = std::fs::read(&path).unwrap();
        let text = String::from_utf8_lossy(&data);
        let header_end = text.find("end_header\n").unwrap() + "end_header\n".len();
        let header = &text[..header_end];
        for line in [
            "property uchar red",
            "property float hks_t0",
            "property float sihks_1",
        ] {
            assert!(header.contains(line), "{line}");
        }
        // Read the extras back by hand: the file layout must be what the header says.
        let (got_c, got_a, got_b) = if binary {
            let body = &data[header_end..];
            let stride = 24 + 3 + 8;
            assert_eq!(body.len(), n * stride + m.face_count() * 13);
            let mut c = Vec::new();
            let mut fa = Vec::new();
            let mut fb = Vec::new();
            for v in 0..n {
                let r = &body[v * stride..(v + 1) * stride];
                c.push([r[24], r[25], r[26]]);
                fa.push(f32::from_le_bytes(r[27..31].try_into().unwrap()));
                fb.push(f32::from_le_bytes(r[31..35].try_into().unwrap()));
            }
            (c, fa, fb)
        } else {
            let lines: Vec<&str> = text[header_end..].lines().take(n).collect();
            let mut c = Vec::new();
            let mut fa = Vec::new();
            let mut fb = Vec::new();
            for l in lines {
                let t: Vec<&str> = l.split_whitespace().collect();
                assert_eq!(t.len(), 8);
                c.push([
                    t[3].parse().unwrap(),
                    t[4].parse().unwrap(),
                    t[5].parse().unwrap(),
                ]);
                fa.push(t[6].parse::<f32>().unwrap());
                fb.push(t[7].parse::<f32>().unwrap());
            }
            (c, fa, fb)
        };
        assert_eq!(got_c, colors);
        assert_eq!(
            got_a.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            a.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
        );
        assert_eq!(
            got_b.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            b.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
        );
    }
}

#[test]
fn ply_extras_of_wrong_length_are_refused() {
    let m = sphere(5, 4, 4, 1.0);
    let short = [0.0f32; 3];
    let props = [("q", &short[..])];
    let mut out = Vec::new();
    let e = io::write_ply_to(
        &mut out,
        &m,
        &PlyExtras {
            colors: None,
            properties: &props,
        },
        true,
    );
    assert!(e.is_err());
}

#[test]
fn stl_round_trip_welds_back_to_the_same_mesh() {
    for m in meshes() {
        let data = bytes(&m, Format::Stl);
        assert_eq!(data.len(), 84 + 50 * m.face_count());
        let (back, report) = load_bytes(&data, Format::Stl).unwrap();
        assert_eq!(
            report.repairs.welded_vertices,
            3 * m.face_count() - m.vertex_count()
        );
        // STL has no vertex list: vertices come back in order of first use.
        let mut order = Vec::new();
        let mut seen = vec![false; m.vertex_count()];
        for f in &m.faces {
            for &v in f {
                if !seen[v as usize] {
                    seen[v as usize] = true;
                    order.push(v);
                }
            }
        }
        let mut new_id = vec![0u32; m.vertex_count()];
        for (i, &v) in order.iter().enumerate() {
            new_id[v as usize] = i as u32;
        }
        let want_faces: Vec<[u32; 3]> = m
            .faces
            .iter()
            .map(|f| f.map(|v| new_id[v as usize]))
            .collect();
        assert_eq!(back.faces, want_faces);
        for (i, &v) in order.iter().enumerate() {
            let want = m.positions[v as usize].map(|x| x as f32 as f64);
            assert_eq!(back.positions[i], want);
        }
    }
}

#[test]
fn obj_with_groups_polygons_and_negative_indices_keeps_file_order() {
    let text = "\
# two groups sharing an edge, one quad written with relative indices
o first
v 0 0 0
v 1 0 0
v 1 1 0
f 1 2 3
g second
v 0 1 0
v 0 2 0
v 1 2 0
f -3 -6 -4
f 4 3 6 5
";
    let (m, r) = load_bytes(text.as_bytes(), Format::Obj).unwrap();
    assert_eq!(m.vertex_count(), 6);
    assert_eq!(m.positions[3], [0.0, 1.0, 0.0]);
    assert_eq!(m.faces, vec![[0, 1, 2], [3, 0, 2], [3, 2, 5], [3, 5, 4]]);
    assert_eq!(
        r.repairs.polygons_triangulated, 0,
        "tobj triangulates OBJ polygons itself"
    );
    assert_eq!(r.facts.components, 1);
}

#[test]
fn off_header_variants() {
    let body = "4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n3 0 2 3\n";
    for header in ["OFF\n", "COFF\n", "NOFF\n", "# comment first\n\nOFF\n"] {
        let m = io::read_bytes(format!("{header}{body}").as_bytes(), Format::Off).unwrap();
        assert_eq!((m.vertex_count(), m.face_count()), (4, 2), "{header:?}");
    }
    let glued = "OFF4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n3 0 2 3\n";
    assert_eq!(
        io::read_bytes(glued.as_bytes(), Format::Off)
            .unwrap()
            .face_count(),
        2
    );
    let coloured =
        "COFF\n3 1 0\n0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n0 1 0 0 0 255 255\n3 0 1 2 10 20 30\n";
    assert_eq!(
        io::read_bytes(coloured.as_bytes(), Format::Off)
            .unwrap()
            .positions[1],
        [1.0, 0.0, 0.0]
    );
}

#[test]
fn random_positions_round_trip_through_text_formats() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let mut m = sphere(6, 5, 6, 1.0);
    for p in &mut m.positions {
        for x in p.iter_mut() {
            *x = f64::from_bits(rng.random::<u64>() >> 2) * if rng.random() { 1.0 } else { -1.0 };
            if !x.is_finite() {
                *x = 1.5;
            }
        }
    }
    for format in [Format::Obj, Format::Off, Format::Ply] {
        let mut out = Vec::new();
        io::write_ply_to(&mut out, &m, &PlyExtras::default(), false).unwrap();
        let back = io::read_bytes(&out, Format::Ply).unwrap();
        assert_eq!(back.positions, m.positions, "ascii ply");
        let back = io::read_bytes(&bytes(&m, format), format).unwrap();
        assert_eq!(back.positions, m.positions, "{format}");
    }
}

#[test]
fn obj_polylines_are_not_faces() {
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nl 1 2 3\nl 1 4\nf 1 2 4\n";
    let m = io::read_bytes(text.as_bytes(), Format::Obj).unwrap();
    assert_eq!(m.faces, vec![[0, 1, 3]]);
}
