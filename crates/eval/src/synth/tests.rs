use super::*;

fn opts(classes: &[&str], poses: usize, resolution: usize) -> SynthOptions {
    SynthOptions {
        classes: classes.iter().map(|s| s.to_string()).collect(),
        poses,
        resolution,
        ..Default::default()
    }
}

#[test]
fn every_class_is_closed_manifold_with_its_components_and_genus() {
    let shapes = generate(&opts(&[], 3, 40)).unwrap();
    assert_eq!(shapes.len(), CLASSES.len() * 3);
    for s in &shapes {
        let c = class(&s.class).unwrap();
        let t = check::check(&s.mesh);
        assert!(t.is_closed_manifold(), "{} {}: {t:?}", s.class, s.pose);
        assert_eq!(t.components, c.components, "{} {}", s.class, s.pose);
        assert_eq!(t.genus, c.genus, "{} {}", s.class, s.pose);
        // Resolution 40 is the small end of the promised sizes (about 2k vertices).
        assert!(
            (1500..3000).contains(&s.mesh.vertex_count()),
            "{} {}: {}",
            s.class,
            s.pose,
            s.mesh.vertex_count()
        );
        assert!(mesher::signed_volume(&s.mesh) > 0.0, "outward faces");
    }
    let two = shapes.iter().find(|s| s.class == "ball-on-stand").unwrap();
    assert_eq!(check::check(&two.mesh).components, 2);
    let g2 = shapes.iter().find(|s| s.class == "genus2").unwrap();
    assert_eq!(check::check(&g2.mesh).genus, 2);
}

#[test]
fn poses_differ_within_a_class() {
    let shapes = generate(&opts(&["quadruped", "hand"], 2, 32)).unwrap();
    assert_ne!(shapes[0].params, shapes[1].params);
    assert_ne!(shapes[0].mesh.positions, shapes[1].mesh.positions);
    assert_ne!(shapes[2].params, shapes[3].params);
}

#[test]
fn target_vertices_sets_the_size() {
    for (name, target) in [("spider", 2000), ("dumbbell", 20000)] {
        let o = SynthOptions {
            target_vertices: Some(target),
            ..opts(&[name], 1, 40)
        };
        let s = generate(&o).unwrap().remove(0);
        let n = s.mesh.vertex_count() as f64;
        assert!(
            (n / target as f64 - 1.0).abs() < 0.15,
            "{name}: {n} for {target}"
        );
    }
}

#[test]
fn same_seed_same_bytes_other_seed_other_shapes() {
    let o = opts(&["biped", "ring", "ball-on-stand"], 2, 28);
    let a = generate(&o).unwrap();
    let b = generate(&o).unwrap();
    assert_eq!(a, b);
    let (da, db) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    write_collection(da.path(), &a, &o, MeshFormat::Ply).unwrap();
    write_collection(db.path(), &b, &o, MeshFormat::Ply).unwrap();
    for s in &a {
        let rel = format!(
            "{}/{}",
            s.class,
            file_name(&s.class, s.pose, MeshFormat::Ply)
        );
        let x = std::fs::read(da.path().join(&rel)).unwrap();
        let y = std::fs::read(db.path().join(&rel)).unwrap();
        assert!(!x.is_empty());
        assert_eq!(x, y, "{rel}");
    }
    assert_eq!(
        std::fs::read(da.path().join(MANIFEST)).unwrap(),
        std::fs::read(db.path().join(MANIFEST)).unwrap()
    );
    let c = generate(&SynthOptions {
        seed: 1,
        ..o.clone()
    })
    .unwrap();
    assert_ne!(a[0].params, c[0].params);
    // A class's shapes do not depend on which other classes are generated.
    let ring_alone = generate(&opts(&["ring"], 2, 28)).unwrap();
    assert_eq!(ring_alone[1], a[3]);
}

#[test]
fn written_files_load_back_as_the_same_mesh() {
    let o = opts(&["snake"], 1, 28);
    let shapes = generate(&o).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let m = write_collection(dir.path(), &shapes, &o, MeshFormat::Ply).unwrap();
    assert_eq!(m.shapes[0].path, "snake/snake-00.ply");
    assert_eq!(read_manifest(dir.path()).unwrap(), m);
    for fmt in [MeshFormat::Ply, MeshFormat::Off, MeshFormat::Obj] {
        let p = dir.path().join(format!("x.{}", fmt.extension()));
        io::write(&p, &shapes[0].mesh, fmt).unwrap();
        let (back, _) = heatseek_mesh::load(&p).unwrap();
        assert_eq!(back.faces, shapes[0].mesh.faces, "{fmt:?}");
        for (a, b) in back.positions.iter().zip(&shapes[0].mesh.positions) {
            for i in 0..3 {
                assert!((a[i] - b[i]).abs() <= 1e-6 * b[i].abs().max(1.0), "{fmt:?}");
            }
        }
    }
    // The manifest row re-meshes to the same shape.
    assert_eq!(m.shapes[0].to_shape().unwrap().mesh, shapes[0].mesh);
}

#[test]
fn repose_moves_the_pose_by_the_strength() {
    let s = generate(&opts(&["quadruped"], 1, 32)).unwrap().remove(0);
    let dist = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let r1 = repose(&s, 1, 9, 24).unwrap();
    let r5 = repose(&s, 5, 9, 24).unwrap();
    assert_eq!(r1.class, "quadruped");
    assert!(validate(class("quadruped").unwrap(), &r5.mesh).is_ok());
    assert!(dist(&r1.params, &s.params) < dist(&r5.params, &s.params));
    assert!(dist(&r1.params, &s.params) > 0.0);
    assert_eq!(repose(&s, 5, 9, 24).unwrap(), r5, "deterministic");
}

#[test]
fn bad_options_are_errors() {
    assert!(matches!(
        generate(&opts(&["unicorn"], 1, 32)),
        Err(SynthError::UnknownClass(_))
    ));
    assert!(matches!(
        generate(&opts(&["ring"], 1, 4)),
        Err(SynthError::Resolution(4))
    ));
    // Sizes that once panicked, ran for ever or aborted are refused up front.
    assert!(matches!(
        generate(&opts(&["ring"], 1, 100_000_000)),
        Err(SynthError::Resolution(100_000_000))
    ));
    assert!(matches!(
        generate(&opts(&["ring"], 100_000_000_000, 32)),
        Err(SynthError::TooMany {
            what: "poses per class",
            ..
        })
    ));
    let mut o = opts(&["ring"], 1, 32);
    o.target_vertices = Some(100_000_000_000);
    assert!(matches!(
        generate(&o),
        Err(SynthError::TooMany {
            what: "vertices per shape",
            ..
        })
    ));
}
