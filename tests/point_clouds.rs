//! Point clouds through the whole pipeline: a cloud sampled from a pose retrieves its
//! class from an index of the pose meshes; twice the density gives nearly the same bag; a
//! sampled cloud's eigenvalues are close to its mesh's.
//!
//! Clouds are made here with `heatseek_mesh::sample::sample_surface` (area-uniform, seeded)
//! and go through `Searcher::search` → `Index::bag_for_mesh` → `spectrum`, which gives a
//! cloud the point-cloud Laplacian (`heatseek_spectral::cloud`). One index of the 9 bundled
//! pose meshes per test binary; the 31 shared poses as an extra.
//!
//! Run with `-- --nocapture` for the measured numbers.

use std::sync::OnceLock;

use heatseek_ingest::{ingest_dir, IngestOptions};
use heatseek_mesh::sample::sample_surface;
use heatseek_mesh::{load, PointCloud};
use heatseek_query::Searcher;
use heatseek_spectral::{eigs, EigOptions, LaplacianKind, MassKind};
use heatseek_suite::{fixtures, shared, Data};
use rayon::prelude::*;

/// Points per sampled cloud: about the meshes' own vertex count (7–10k for the fixtures).
const POINTS: usize = 6000;

fn fixture_library() -> &'static Searcher {
    static LIB: OnceLock<Searcher> = OnceLock::new();
    LIB.get_or_init(|| library(&fixtures(), 9))
}

fn library(data: &Data, n: usize) -> Searcher {
    let root = data.poses_dir();
    let (index, summary) = ingest_dir(&root, &IngestOptions::default())
        .unwrap_or_else(|e| panic!("ingest of {}: {e}", root.display()));
    assert_eq!(index.shapes.len(), n, "skipped: {:?}", summary.skipped);
    Searcher::new(index).expect("searcher")
}

fn cloud(data: &Data, class: &str, pose: &str, n: usize, seed: u64) -> PointCloud {
    let (mesh, _) = load(&data.pose(class, pose)).unwrap();
    sample_surface(&mesh, n, seed).unwrap()
}

/// The classes of the first `k` hits for a cloud of `class`-`pose`.
fn top_classes(s: &Searcher, c: &PointCloud, k: usize) -> Vec<String> {
    let r = s.search(c, k).unwrap();
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    r.hits.iter().map(|h| h.class.clone()).collect()
}

#[test]
fn a_cloud_sampled_from_each_pose_class_retrieves_its_class_first() {
    let s = fixture_library();
    let data = fixtures();
    let jobs = [("cat", "01"), ("horse", "02"), ("lion", "reference")];
    let results: Vec<(String, Vec<String>)> = jobs
        .par_iter()
        .map(|&(class, pose)| {
            let c = cloud(&data, class, pose, POINTS, 1);
            (format!("{class}-{pose}"), top_classes(s, &c, 9))
        })
        .collect();
    for (name, hits) in &results {
        println!("{name} as a {POINTS}-point cloud: {}", hits.join(" "));
    }
    for ((class, _), (name, hits)) in jobs.iter().zip(&results) {
        assert_eq!(&hits[0], class, "{name}: first hit {hits:?}");
    }
}

#[test]
fn twice_the_density_gives_nearly_the_same_bag_and_another_class_is_farther() {
    let s = fixture_library();
    let index = s.index();
    let data = fixtures();
    let clouds = [
        cloud(&data, "cat", "01", POINTS, 11),
        cloud(&data, "cat", "01", 2 * POINTS, 12),
        cloud(&data, "horse", "01", POINTS, 13),
    ];
    let bags: Vec<_> = clouds
        .par_iter()
        .map(|c| index.bag_for_mesh(c).unwrap())
        .collect();
    let d = |a: usize, b: usize| {
        index
            .params
            .distance
            .eval(&bags[a].bag, &bags[b].bag, &index.idf)
    };
    let mesh_bag = &index.shape_by_path("cat/cat-01.ply").unwrap().bag;
    let to_mesh = |a: usize| {
        index
            .params
            .distance
            .eval(&bags[a].bag, mesh_bag, &index.idf)
    };
    let (same, other) = (d(0, 1), d(0, 2));
    println!(
        "L1 bag distance: cat-01 at {POINTS} vs {} points {same:.4}; cat-01 vs horse-01 clouds \
         {other:.4}; cloud vs the cat-01 mesh {:.4} ({POINTS}) / {:.4} ({})",
        2 * POINTS,
        to_mesh(0),
        to_mesh(1),
        2 * POINTS
    );
    // Measured (L1, bags sum to 1; main of session 3): 0.080 for twice the density against
    // 0.44 for another class; each cloud is 0.38 from the cat-01 mesh's own bag (cat-01
    // touches itself: see the issue-13 note, session 3).
    assert!(same < 0.1, "density changed the bag by {same}");
    assert!(same < other / 3.0, "same {same} vs another class {other}");
    assert!((to_mesh(1) - to_mesh(0)).abs() < 0.1);
}

/// Relative errors of the first `m` non-zero eigenvalues of `cloud` against `mesh`'s.
fn eigen_errors(mesh: &heatseek_mesh::TriMesh, cloud: &PointCloud, m: usize) -> Vec<f64> {
    let opts = EigOptions::default();
    let lm = LaplacianKind::Robust.build(mesh, MassKind::Barycentric);
    let lc = heatseek_spectral::cloud::cloud_laplacian(
        &cloud.positions,
        heatseek_mesh::cloud::CLOUD_NEIGHBOURS,
    );
    let a = eigs(&lm, m + 1, &opts).unwrap().values;
    let b = eigs(&lc, m + 1, &opts).unwrap().values;
    let area_m: f64 = lm.mass.iter().sum();
    let area_c: f64 = lc.mass.iter().sum();
    println!(
        "  area: mesh {area_m:.6}, cloud {area_c:.6} ({:+.2}%)",
        100.0 * (area_c / area_m - 1.0)
    );
    // The point mass is the surface area: a wrong factor (the union covers it ~3 times)
    // would be far off.
    assert!(
        (area_c / area_m - 1.0).abs() < 0.01,
        "area {area_c} vs {area_m}"
    );
    (1..=m).map(|i| (b[i] - a[i]) / a[i]).collect()
}

#[test]
fn eigenvalues_of_sampled_clouds_are_close_to_the_meshes() {
    let sphere = heatseek_mesh::subdivide::icosphere(4);
    let cat = load(&fixtures().pose("cat", "reference")).unwrap().0;
    let cases = [
        // Measured: sphere −4.3..−4.8% (robust_laplacian 1.1.0 is as far below l(l+1) on a
        // random sphere: −5%), cat −2.8..−8.4%.
        ("sphere (icosphere 4, 2562 v)", &sphere, 5000usize, 0.06),
        ("cat-reference (7207 v)", &cat, 8000, 0.10),
    ];
    let mut worst = Vec::new();
    for (name, mesh, n, tol) in cases {
        let c = sample_surface(mesh, n, 5).unwrap();
        println!("{name}, {n}-point cloud, λ1..10 relative to the mesh's (robust):");
        let e = eigen_errors(mesh, &c, 10);
        println!(
            "  {}",
            e.iter()
                .map(|x| format!("{:+.2}%", 100.0 * x))
                .collect::<Vec<_>>()
                .join(" ")
        );
        worst.push((name, e.iter().fold(0.0f64, |m, x| m.max(x.abs())), tol));
    }
    for (name, w, tol) in worst {
        assert!(w < tol, "{name}: worst relative error {w}");
    }
}

#[test]
fn a_cloud_is_translation_and_order_invariant() {
    // Same points shifted by 100 and in reverse order: the same bag up to rounding.
    let s = fixture_library();
    let c = cloud(&fixtures(), "lion", "01", 3000, 3);
    let mut moved = c.clone();
    moved.positions.reverse();
    moved.positions.iter_mut().for_each(|p| p[0] += 100.0);
    let a = s.index().bag_for_mesh(&c).unwrap();
    let b = s.index().bag_for_mesh(&moved).unwrap();
    let d = s
        .index()
        .params
        .distance
        .eval(&a.bag, &b.bag, &s.index().idf);
    assert!(d < 1e-3, "moved cloud's bag differs by {d}");
}

/// Per query: class precision in the first 10, average precision, NN.
fn class_metrics(hits: &[String], class: &str) -> (f64, f64, bool) {
    let relevant = hits.iter().filter(|h| *h == class).count().max(1);
    let (mut found, mut ap) = (0usize, 0.0);
    for (i, h) in hits.iter().enumerate() {
        if h == class {
            found += 1;
            ap += found as f64 / (i + 1) as f64;
        }
    }
    let p10 = hits.iter().take(10).filter(|h| *h == class).count() as f64 / 10.0;
    (p10, ap / relevant as f64, hits[0] == class)
}

#[test]
fn extra_a_cloud_from_each_of_the_31_poses_retrieves_its_class() {
    // The check: a cloud sampled from each pose, queried against the index of the
    // 31 pose meshes (the whole ranking, through `Searcher::search`), and the bag at twice
    // the density. `cargo run --release -p heatseek-eval --example cloud_retrieval --
    // ../shared/data/poses --density` prints the same table for other settings.
    let Some(data) = shared() else { return };
    let s = library(&data, 31);
    let n = s.index().shapes.len();
    let shapes: Vec<(String, String)> = s
        .index()
        .shapes
        .iter()
        .map(|r| (r.path.clone(), r.class.clone()))
        .collect();
    let rows: Vec<(String, String, Vec<String>, Option<f32>)> = shapes
        .par_iter()
        .enumerate()
        .map(|(i, (path, class))| {
            let (mesh, _) = load(&data.poses_dir().join(path)).unwrap();
            let c = sample_surface(&mesh, POINTS, 100 + i as u64).unwrap();
            let hits = top_classes(&s, &c, n);
            // Twice the density for the first pose of each class.
            let twice = (path.ends_with("-01.obj")).then(|| {
                let c2 = sample_surface(&mesh, 2 * POINTS, 200 + i as u64).unwrap();
                let (a, b) = (
                    s.index().bag_for_mesh(&c).unwrap(),
                    s.index().bag_for_mesh(&c2).unwrap(),
                );
                s.index()
                    .params
                    .distance
                    .eval(&a.bag, &b.bag, &s.index().idf)
            });
            (path.clone(), class.clone(), hits, twice)
        })
        .collect();
    let mut per_class: std::collections::BTreeMap<&str, Vec<(f64, f64, bool)>> = Default::default();
    for (path, class, hits, twice) in &rows {
        let m = class_metrics(hits, class);
        println!(
            "{path:<26} P@10 {:.1} AP {:.3} NN {} {}{}",
            m.0,
            m.1,
            m.2 as u8,
            hits[..10].iter().map(|h| &h[..1]).collect::<String>(),
            twice.map_or(String::new(), |t| format!("  2× density: {t:.3}"))
        );
        per_class.entry(class).or_default().push(m);
    }
    let mean = |v: &[(f64, f64, bool)], f: fn(&(f64, f64, bool)) -> f64| {
        v.iter().map(f).sum::<f64>() / v.len() as f64
    };
    let all: Vec<_> = per_class.values().flatten().cloned().collect();
    for (class, v) in &per_class {
        println!(
            "{class}: NN {:.2}, P@10 {:.2}, mAP {:.3}",
            mean(v, |m| m.2 as u8 as f64),
            mean(v, |m| m.0),
            mean(v, |m| m.1)
        );
    }
    println!(
        "all {POINTS}-point clouds: NN {:.3}, P@10 {:.3}, mAP {:.3}",
        mean(&all, |m| m.2 as u8 as f64),
        mean(&all, |m| m.0),
        mean(&all, |m| m.1)
    );
    // Measured (6000 points, k = 30; 117 s under load): every cat and horse cloud's first
    // hit is its class; P@10 cats 0.92, horses 1.00, lions 0.71; all: NN 0.903, P@10 0.881,
    // mAP 0.918. lion-01, -04, -07 miss: the cloud bridges places where the pose touches
    // itself (see the issue-13 note, session 3). 2× density: 0.095 / 0.151 / 0.098.
    let cats = &per_class["cat"];
    assert!(
        cats.iter().all(|m| m.2),
        "a cat cloud's first hit is not a cat"
    );
    assert!(
        mean(cats, |m| m.0) >= 0.8,
        "cat P@10 {}",
        mean(cats, |m| m.0)
    );
    assert!(mean(&all, |m| m.1) >= 0.85, "mAP {}", mean(&all, |m| m.1));
    for (path, _, _, twice) in &rows {
        if let Some(t) = twice {
            assert!(*t < 0.25, "{path}: twice the density moved the bag by {t}");
        }
    }
}

#[test]
fn a_cloud_of_two_separate_balls_has_two_parts_each_with_its_own_zero_mode() {
    // Parts of a cloud are the connected components of its local triangles: two balls far
    // apart (farther than any point's 30 neighbours reach) are two parts.
    let ball = heatseek_mesh::subdivide::icosphere(3);
    let mut c = sample_surface(&ball, 600, 8).unwrap();
    let mut far = sample_surface(&ball, 400, 9).unwrap();
    far.positions.iter_mut().for_each(|p| p[0] += 10.0);
    c.positions.extend(far.positions);
    let s = heatseek_descriptor::spectrum(&c, &Default::default()).unwrap();
    assert_eq!(s.components.len(), 2);
    let mut sizes: Vec<usize> = s.components.iter().map(|p| p.vertices.len()).collect();
    sizes.sort_unstable();
    assert_eq!(sizes, [400, 600]);
    for p in &s.components {
        assert!(!p.too_small);
        assert_eq!(p.clamped_values()[0], 0.0);
        assert!(p.clamped_values()[1] > 0.0, "one zero mode per part");
        // Each ball's area is about the icosphere's (4π·0.98²).
        assert!(
            (p.area / ball.total_area() - 1.0).abs() < 0.03,
            "{}",
            p.area
        );
    }
}
