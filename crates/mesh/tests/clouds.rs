//! Point clouds: every reader that can hold points without faces gives a `Shape::Cloud`
//! through `load_shape`, `load` still refuses them as "no faces", the writers round-trip,
//! and bad clouds are refused naming the file and the line.

use heatseek_mesh::io::{write_points, Format};
use heatseek_mesh::{load, load_shape, sample, ErrorKind, Location, Shape};

fn points(n: usize) -> Vec<[f64; 3]> {
    (0..n)
        .map(|i| {
            let t = i as f64 * 0.37;
            [t.cos(), t.sin(), 0.01 * i as f64 + 1.0 / 3.0]
        })
        .collect()
}

fn ascii_ply(p: &[[f64; 3]], face_element: bool) -> String {
    let mut s = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\n\
         property float z\nproperty uchar red\n",
        p.len()
    );
    if face_element {
        s += "element face 0\nproperty list uchar int vertex_indices\n";
    }
    s += "end_header\n";
    for q in p {
        s += &format!("{} {} {} 7\n", q[0], q[1], q[2]);
    }
    s
}

#[test]
fn every_point_cloud_form_loads_as_a_cloud() {
    let d = tempfile::tempdir().unwrap();
    let p = points(80);
    let obj: String = p
        .iter()
        .map(|q| format!("v {} {} {}\n", q[0], q[1], q[2]))
        .collect();
    let xyz: String = std::iter::once("# x y z nx ny nz\n".to_string())
        .chain(
            p.iter()
                .map(|q| format!("{} {} {} 0 0 1\n", q[0], q[1], q[2])),
        )
        .collect();
    let off = format!(
        "OFF\n{} 0 0\n{}",
        p.len(),
        p.iter()
            .map(|q| format!("{} {} {}\n", q[0], q[1], q[2]))
            .collect::<String>()
    );
    let files = [
        ("a.obj", obj),
        ("b.xyz", xyz),
        ("c.off", off),
        ("d.ply", ascii_ply(&p, false)),
        ("e.ply", ascii_ply(&p, true)),
    ];
    for (name, text) in &files {
        let path = d.path().join(name);
        std::fs::write(&path, text).unwrap();
        let (shape, report) = load_shape(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        let Shape::Cloud(c) = &shape else {
            panic!("{name}: read as a {}", shape.kind())
        };
        assert_eq!(c.len(), 80, "{name}");
        assert_eq!(report.facts.faces, 0);
        assert_eq!(shape.kind(), "point cloud");
        // ASCII PLY here is written with float properties, still parsed as f64 text.
        assert_eq!(c.positions, p, "{name}: positions");
        // `load` wants triangles.
        let e = load(&path).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::NoFaces, "{name}: {e}");
        assert!(e.to_string().contains(name), "{e}");
    }
    // Binary vertex-only PLY and .xyz written by heatseek read back bit for bit.
    for (name, fmt) in [("w.ply", Format::Ply), ("w.xyz", Format::Xyz)] {
        let path = d.path().join(name);
        write_points(&path, &p, fmt).unwrap();
        let (shape, _) = load_shape(&path).unwrap();
        assert_eq!(shape.positions(), &p[..], "{name}");
    }
    assert!(write_points(&d.path().join("x.stl"), &p, Format::Stl).is_err());
    // A mesh is still a mesh.
    let cube = d.path().join("t.off");
    std::fs::write(
        &cube,
        "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 1 2 3\n3 0 3 2\n",
    )
    .unwrap();
    let (shape, _) = load_shape(&cube).unwrap();
    assert!(matches!(shape, Shape::Mesh(ref m) if m.face_count() == 4));
}

#[test]
fn bad_clouds_are_refused_naming_file_and_line() {
    let d = tempfile::tempdir().unwrap();
    let small = d.path().join("few points.xyz");
    let text: String = points(20)
        .iter()
        .map(|q| format!("{} {} {}\n", q[0], q[1], q[2]))
        .collect();
    std::fs::write(&small, text).unwrap();
    let e = load_shape(&small).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::TooFewPoints);
    let msg = e.to_string();
    assert!(
        msg.contains("few points.xyz") && msg.contains("20 distinct point(s)"),
        "{msg}"
    );
    let bad = d.path().join("bad.xyz");
    std::fs::write(&bad, "1 2 3\n4 5 six\n").unwrap();
    let e = load_shape(&bad).unwrap_err();
    assert_eq!(e.location(), Some(&Location::Line(2)));
    assert_eq!(
        e.to_string(),
        format!("{}: line 2: bad coordinate 'six'", bad.display())
    );
    let obj = d.path().join("v.obj");
    std::fs::write(&obj, "v 0 0 0\nv 1 inf 0\n").unwrap();
    let e = load_shape(&obj).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::NonFinite);
    assert_eq!(e.location(), Some(&Location::Line(2)));
}

#[test]
fn a_sampled_mesh_is_a_cloud_that_loads() {
    let sphere = heatseek_mesh::subdivide::icosphere(3);
    let c = sample::sample_surface(&sphere, 500, 42).unwrap();
    assert_eq!(c.len(), 500);
    // More than MAX_POINTS is an error, not a petabyte allocation.
    let too_many = sample::MAX_POINTS + 1;
    assert_eq!(
        sample::sample_surface(&sphere, too_many, 42).unwrap_err(),
        sample::SampleError::TooMany { asked: too_many }
    );
    for q in &c.positions {
        let r = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt();
        assert!(
            r <= 1.0 + 1e-12 && r > 0.98,
            "inside the sphere's flat faces: {r}"
        );
    }
    let d = tempfile::tempdir().unwrap();
    let path = d.path().join("s.xyz");
    write_points(&path, &c.positions, Format::Xyz).unwrap();
    let (shape, _) = load_shape(&path).unwrap();
    assert_eq!(shape, Shape::Cloud(c));
}
