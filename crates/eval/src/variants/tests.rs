use super::*;
use crate::synth::check::check;
use crate::synth::{generate, SynthOptions};

fn shape(class: &str, resolution: usize) -> TriMesh {
    generate(&SynthOptions {
        classes: vec![class.into()],
        poses: 1,
        resolution,
        ..Default::default()
    })
    .unwrap()
    .remove(0)
    .mesh
}

fn valid(m: &TriMesh) {
    assert!(m.face_count() > 0);
    assert!(m.positions.iter().flatten().all(|x| x.is_finite()));
    assert!(m
        .faces
        .iter()
        .flatten()
        .all(|&v| (v as usize) < m.vertex_count()));
}

#[test]
fn every_kind_and_strength_gives_a_valid_manifold_deterministically() {
    let m = shape("capsule", 28);
    for kind in Kind::ALL {
        for s in 1..=5 {
            if kind == Kind::Articulation {
                assert!(matches!(
                    make(&m, kind, s, 3),
                    Err(VariantError::NeedsSkeleton)
                ));
                continue;
            }
            let v = make(&m, kind, s, 3).unwrap_or_else(|e| panic!("{kind} {s}: {e}"));
            valid(&v);
            let t = check(&v);
            assert!(t.is_manifold(), "{kind} {s}: {t:?}");
            let opens = matches!(kind, Kind::Holes | Kind::MicroHoles | Kind::Partial);
            assert_eq!(t.boundary_edges == 0, !opens, "{kind} {s}: {t:?}");
            assert_eq!(make(&m, kind, s, 3).unwrap(), v, "{kind} {s} deterministic");
            if !matches!(kind, Kind::Subdivide | Kind::Decimate) {
                assert_ne!(v, m, "{kind} {s} changes the mesh");
            }
        }
    }
    assert!(matches!(
        make(&m, Kind::Scale, 0, 3),
        Err(VariantError::Strength(0))
    ));
    assert!(matches!(
        make(&m, Kind::Scale, 6, 3),
        Err(VariantError::Strength(6))
    ));
}

#[test]
fn scale_multiplies_area_by_the_square() {
    let m = shape("dumbbell", 24);
    for s in 1..=5 {
        for (kind, f) in [(Kind::Scale, SCALE), (Kind::ScaleDown, SCALE_DOWN)] {
            let v = make(&m, kind, s, 1).unwrap();
            let ratio = v.total_area() / m.total_area();
            let want = f[s as usize - 1].powi(2);
            assert!(
                (ratio / want - 1.0).abs() < 1e-9,
                "{kind} {s}: {ratio} vs {want}"
            );
        }
    }
}

#[test]
fn split_makes_two_closed_parts_apart_and_add_part_one_more() {
    let m = shape("capsule", 28);
    for s in 1..=5 {
        let v = make(&m, Kind::Split, s, 0).unwrap();
        let t = check(&v);
        assert!(t.is_closed_manifold(), "{t:?}");
        assert_eq!(t.components, 2, "strength {s}");
        // Area: the original plus two caps (each at most the largest cross-section).
        assert!(v.total_area() > m.total_area());
        // The halves are `gap` apart along the principal axis.
        let frame = geom::principal_frame(&m);
        let comps = heatseek_mesh::connected_components(&v);
        let (mut hi0, mut lo1) = (f64::NEG_INFINITY, f64::INFINITY);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for p in &m.positions {
            let t = frame.local(*p)[0];
            lo = lo.min(t);
            hi = hi.max(t);
        }
        for (p, &c) in v.positions.iter().zip(&comps.labels) {
            let t = frame.local(*p)[0];
            if c == comps.labels[0] {
                hi0 = hi0.max(t);
            } else {
                lo1 = lo1.min(t);
            }
        }
        let gap = (lo1 - hi0).abs();
        let want = SPLIT_GAP[s as usize - 1] * (hi - lo);
        assert!(
            (gap - want).abs() < 1e-6 * (hi - lo),
            "strength {s}: gap {gap} want {want}"
        );
    }
    let two = shape("ball-on-stand", 24);
    for s in [1, 5] {
        let v = make(&two, Kind::AddPart, s, 0).unwrap();
        let t = check(&v);
        assert!(t.is_closed_manifold());
        assert_eq!(t.components, 3);
    }
}

#[test]
fn decimation_reaches_the_ratio_and_keeps_the_topology() {
    let m = shape("ring", 28);
    let base = check(&m);
    for s in 1..=5 {
        let v = make(&m, Kind::Decimate, s, 0).unwrap();
        let t = check(&v);
        let ratio = v.face_count() as f64 / m.face_count() as f64;
        let want = DECIMATE[s as usize - 1];
        assert!(
            (ratio - want).abs() < 0.02,
            "strength {s}: {ratio} vs {want}"
        );
        assert!(t.is_closed_manifold(), "{t:?}");
        assert_eq!((t.components, t.genus), (base.components, base.genus));
        // Quadric placement keeps the shape: area within 10% at 25% of the faces.
        if s <= 4 {
            assert!(
                (v.total_area() / m.total_area() - 1.0).abs() < 0.1,
                "strength {s}"
            );
        }
    }
}

#[test]
fn noise_moves_vertices_by_the_requested_amount() {
    let m = shape("dumbbell", 28);
    let e = geom::mean_edge(&m);
    for s in 1..=5 {
        let v = make(&m, Kind::Noise, s, 11).unwrap();
        let n = (m.vertex_count() * 3) as f64;
        let ms: f64 = m
            .positions
            .iter()
            .zip(&v.positions)
            .flat_map(|(p, q)| (0..3).map(move |i| (p[i] - q[i]).powi(2)))
            .sum::<f64>()
            / n;
        let sigma = NOISE[s as usize - 1] * e;
        assert!(
            (ms.sqrt() / sigma - 1.0).abs() < 0.05,
            "strength {s}: rms {} vs σ {sigma}",
            ms.sqrt()
        );
    }
    for s in 1..=5 {
        let v = make(&m, Kind::ShotNoise, s, 11).unwrap();
        let moved: Vec<f64> = m
            .positions
            .iter()
            .zip(&v.positions)
            .map(|(p, q)| heatseek_mesh::norm(heatseek_mesh::sub(*p, *q)))
            .filter(|d| *d > 0.0)
            .collect();
        let want = ((SHOT[s as usize - 1] * m.vertex_count() as f64).round() as usize).max(1);
        assert_eq!(moved.len(), want);
        assert!(moved
            .iter()
            .all(|d| (d / (SHOT_AMPLITUDE * e) - 1.0).abs() < 1e-9));
    }
}

#[test]
fn holes_partial_and_refinement_change_what_they_should() {
    let m = shape("capsule", 32);
    for s in 1..=5 {
        let v = make(&m, Kind::Holes, s, 5).unwrap();
        assert_eq!(
            geom::boundary_loops(&v).len(),
            HOLES[s as usize - 1],
            "holes {s}"
        );
        assert_eq!(check(&v).components, 1);
        assert!(v.total_area() < m.total_area());
        let v = make(&m, Kind::MicroHoles, s, 5).unwrap();
        assert_eq!(
            geom::boundary_loops(&v).len(),
            micro_hole_count(m.vertex_count(), s),
            "micro-holes {s}"
        );
        let v = make(&m, Kind::Partial, s, 5).unwrap();
        let removed = 1.0 - v.total_area() / m.total_area();
        let want = PARTIAL[s as usize - 1];
        assert!(
            removed > 0.7 * want && removed < 1.3 * want + 0.02,
            "partial {s}: {removed} vs {want}"
        );
        assert_eq!(check(&v).components, 1);
        let v = make(&m, Kind::Subdivide, s, 5).unwrap();
        assert!(
            (v.total_area() / m.total_area() - 1.0).abs() < 1e-9,
            "midpoint keeps the surface"
        );
        assert!(v.vertex_count() > m.vertex_count());
        let v = make(&m, Kind::Loop, s, 5).unwrap();
        assert_eq!(v.face_count(), 4 * m.face_count());
    }
    // Regions are nested across strengths: more strength, more refined, more removed.
    let counts: Vec<usize> = (1..=5)
        .map(|s| make(&m, Kind::Subdivide, s, 5).unwrap().vertex_count())
        .collect();
    assert!(counts.windows(2).all(|w| w[0] < w[1]), "{counts:?}");
    let areas: Vec<f64> = (1..=5)
        .map(|s| make(&m, Kind::Partial, s, 5).unwrap().total_area())
        .collect();
    assert!(areas.windows(2).all(|w| w[0] > w[1]), "{areas:?}");
    let all = make(&m, Kind::Subdivide, 5, 5).unwrap();
    assert_eq!(all.face_count(), 4 * m.face_count());
    let part = make(&m, Kind::Subdivide, 2, 5).unwrap();
    assert!(part.face_count() < 3 * m.face_count() && part.face_count() > m.face_count());
    // Loop smooths: the fully Loop-subdivided shape is slightly smaller than its midpoint one.
    let lp = make(&m, Kind::Loop, 5, 5).unwrap();
    assert!(lp.total_area() < all.total_area());
}

#[test]
fn bend_twist_and_local_scale_keep_what_they_should() {
    let m = shape("capsule", 28);
    let frame = geom::principal_frame(&m);
    for s in 1..=5 {
        // Twist is a rotation about the principal axis at each height.
        let v = make(&m, Kind::Twist, s, 0).unwrap();
        for (p, q) in m.positions.iter().zip(&v.positions) {
            let (a, b) = (frame.local(*p), frame.local(*q));
            assert!((a[0] - b[0]).abs() < 1e-9);
            assert!((a[1].hypot(a[2]) - b[1].hypot(b[2])).abs() < 1e-9);
        }
        // Bend keeps the centre line's length: the area changes little for a slim shape.
        let v = make(&m, Kind::Bend, s, 0).unwrap();
        let r = v.total_area() / m.total_area();
        assert!((r - 1.0).abs() < 0.1, "bend {s}: area ratio {r}");
        // Local scale moves a region and leaves the far side alone.
        let v = make(&m, Kind::LocalScale, s, 0).unwrap();
        let moved = m
            .positions
            .iter()
            .zip(&v.positions)
            .filter(|(p, q)| p != q)
            .count();
        assert!(
            moved > 0 && moved < m.vertex_count() / 2,
            "local-scale {s}: {moved}"
        );
        assert!(v.total_area() > m.total_area());
    }
    // The bend of 180° brings the two ends of the centre line to 2L/π apart.
    let v = make(&m, Kind::Bend, 5, 0).unwrap();
    let extent = |mesh: &TriMesh| {
        let t: Vec<f64> = mesh.positions.iter().map(|p| frame.local(*p)[0]).collect();
        t.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            - t.iter().cloned().fold(f64::INFINITY, f64::min)
    };
    assert!(extent(&v) < 0.85 * extent(&m));
}

#[test]
fn write_variants_writes_files_and_a_manifest_and_reposes_synthetic_shapes() {
    let opts = SynthOptions {
        classes: vec!["dumbbell".into(), "ball-on-stand".into()],
        poses: 1,
        resolution: 24,
        ..Default::default()
    };
    let col = tempfile::tempdir().unwrap();
    let shapes = generate(&opts).unwrap();
    synth::write_collection(col.path(), &shapes, &opts, MeshFormat::Ply).unwrap();
    let vopts = VariantOptions {
        kinds: vec![Kind::Scale, Kind::Split, Kind::Articulation],
        strengths: vec![1, 5],
        seed: 4,
        ..Default::default()
    };
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let ma = write_variants(col.path(), a.path(), &vopts, &|_| {}).unwrap();
    let mb = write_variants(col.path(), b.path(), &vopts, &|_| {}).unwrap();
    assert!(ma.skipped.is_empty(), "{:?}", ma.skipped);
    assert_eq!(ma.variants.len(), 2 * 3 * 2);
    assert_eq!(read_manifest(a.path()).unwrap(), ma);
    let csv = std::fs::read_to_string(a.path().join("manifest.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + ma.variants.len());
    for (ra, rb) in ma.variants.iter().zip(&mb.variants) {
        let fa = std::fs::read(a.path().join(&ra.path)).unwrap();
        let fb = std::fs::read(b.path().join(&rb.path)).unwrap();
        assert_eq!(fa, fb, "{} deterministic", ra.path);
        let (mesh, _) = heatseek_mesh::load(&a.path().join(&ra.path)).unwrap();
        assert_eq!(mesh.vertex_count(), ra.vertices);
        if ra.kind == Kind::Articulation {
            let c = synth::class(&ra.class).unwrap();
            assert!(synth::validate(c, &mesh).is_ok(), "{}", ra.path);
        }
    }
    let row = &ma.variants[0];
    assert_eq!(row.source, "ball-on-stand/ball-on-stand-00.ply");
    assert_eq!(row.path, "ball-on-stand/ball-on-stand-00--scale-1.ply");
    // Picks: exactly the variants asked for.
    let p = tempfile::tempdir().unwrap();
    let picks = VariantOptions {
        picks: vec![
            ("dumbbell/dumbbell-00.ply".into(), Kind::Split, 3),
            ("dumbbell/dumbbell-00.ply".into(), Kind::Articulation, 5),
        ],
        ..vopts.clone()
    };
    let mp = write_variants(col.path(), p.path(), &picks, &|_| {}).unwrap();
    let got: Vec<(Kind, u8)> = mp.variants.iter().map(|r| (r.kind, r.strength)).collect();
    assert_eq!(got, vec![(Kind::Split, 3), (Kind::Articulation, 5)]);
    // A plain collection cannot be re-posed: the manifest says so.
    std::fs::remove_file(col.path().join(synth::MANIFEST)).unwrap();
    let c = tempfile::tempdir().unwrap();
    let mc = write_variants(col.path(), c.path(), &vopts, &|_| {}).unwrap();
    assert_eq!(mc.skipped.len(), 2 * 2);
    assert!(mc.skipped.iter().all(|s| s.kind == Kind::Articulation));
}
