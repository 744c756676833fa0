//! Point clouds against a mesh library (issue 13): for every shape of POSES_DIR, a cloud
//! sampled from it (`heatseek_mesh::sample::sample_surface`) is queried against the index
//! of the meshes themselves; prints per query the first hits, and NN, class precision at
//! 10 and mAP over all queries, for each neighbour count k of the point-cloud Laplacian.
//! With `--density`, also the bag distance between the cloud and one of twice as many points.
//!
//! cargo run --release -p heatseek-eval --example cloud_retrieval -- POSES_DIR
//!     [--points 6000] [--k 30,15] [--tilt none,45] [--offset none,1] [--seed 1]
//!     [--density] [--library-as-clouds] [--cache DIR]
//!
//! `--tilt` / `--offset`: leave out of each local triangulation the neighbours more than
//! that many degrees off the tangent plane / that many local spacings from it
//! (`heatseek_spectral::cloud::CloudOptions`); `--library-as-clouds` describes every
//! library mesh as the cloud of its own vertices, to compare like with like.
//!
//! Each cloud goes the query path (`describe_spectrum` → `Index::bag_for_descriptors` →
//! `Index::shape_distance`); only the Laplacian's neighbour count is varied here, through
//! `heatseek_spectral::cloud::cloud_laplacian` (k = `CLOUD_NEIGHBOURS` is what `heatseek`
//! itself uses, and that row equals the `Searcher`'s answer).
use std::path::PathBuf;

use heatseek_descriptor::ShapeSpectrum;
use heatseek_eval::metrics::{query_metrics, rank_by_distance};
use heatseek_index::{describe_spectrum, Index};
use heatseek_ingest::{ingest_dir, IngestOptions};
use heatseek_mesh::sample::sample_surface;
use heatseek_mesh::{load, PointCloud};
use rayon::prelude::*;

/// One setting of the point-cloud Laplacian: (k, max tilt in degrees, max offset in
/// spacings); `CloudOptions::with_neighbours(30)` is what `heatseek` uses.
type Setting = (usize, Option<f64>, Option<f64>);

/// One query's line: path, metrics, hits of its class in the first 10, its own mesh's rank,
/// bag distance to its own mesh, to the 2× density cloud, the top-10 classes' initials.
type Row = (
    String,
    heatseek_eval::metrics::QueryMetrics,
    usize,
    usize,
    f32,
    Option<f32>,
    String,
);

fn cloud_spectrum(c: &PointCloud, (k, tilt, offset): Setting, pairs: usize) -> ShapeSpectrum {
    let o = heatseek_spectral::cloud::CloudOptions {
        k,
        normal_k: k,
        max_tilt: tilt.map(f64::to_radians),
        max_offset: offset,
    };
    let lap = heatseek_spectral::cloud::cloud_laplacian_with(&c.positions, &o);
    // (A filter that leaves a point without triangles leaves it without mass: the
    // product's `spectrum` leaves such points out; this example stops.)
    let e = heatseek_spectral::eigs(&lap, pairs, &Default::default()).expect("eigs");
    let n = c.len();
    let mut vectors = Vec::with_capacity(n * e.values.len());
    for j in 0..e.values.len() {
        vectors.extend_from_slice(e.vectors.col_as_slice(j));
    }
    heatseek_descriptor::spectrum_from_eigenpairs(e.values.clone(), vectors, lap.mass.clone())
}

fn bag(index: &Index, c: &PointCloud, setting: Setting) -> heatseek_index::MeshBag {
    let p = &index.params.descriptor;
    let s = cloud_spectrum(c, setting, p.spectrum.k);
    index
        .bag_for_descriptors(&describe_spectrum(&s, p))
        .expect("bag")
}

fn main() {
    let mut args = std::env::args().skip(1);
    let root = PathBuf::from(args.next().expect("POSES_DIR"));
    let (mut points, mut ks, mut seed, mut density) = (6000usize, vec![30usize], 1u64, false);
    let mut tilts: Vec<Option<f64>> = vec![None];
    let mut as_clouds = false;
    let mut offsets: Vec<Option<f64>> = vec![None];
    let mut cache = PathBuf::from("/tmp/heatseek-cloud-retrieval-cache");
    while let Some(a) = args.next() {
        match a.as_str() {
            "--points" => points = args.next().unwrap().parse().unwrap(),
            "--k" => {
                ks = args
                    .next()
                    .unwrap()
                    .split(',')
                    .map(|x| x.parse().unwrap())
                    .collect()
            }
            "--tilt" => {
                tilts = args
                    .next()
                    .unwrap()
                    .split(',')
                    .map(|x| x.parse().ok())
                    .collect()
            }
            "--offset" => {
                offsets = args
                    .next()
                    .unwrap()
                    .split(',')
                    .map(|x| x.parse().ok())
                    .collect()
            }
            "--seed" => seed = args.next().unwrap().parse().unwrap(),
            "--density" => density = true,
            "--library-as-clouds" => as_clouds = true,
            "--cache" => cache = args.next().unwrap().into(),
            _ => panic!("unknown argument {a}"),
        }
    }
    let opts = IngestOptions {
        quiet: true,
        cache_dir: Some(cache),
        ..Default::default()
    };
    let (index, _) = ingest_dir(&root, &opts).expect("ingest");
    let n = index.shapes.len();
    println!(
        "library: {n} meshes of {}; clouds of {points} points, seed {seed}",
        root.display()
    );
    let mut configs: Vec<Setting> = Vec::new();
    for &k in &ks {
        for &t in &tilts {
            for &o in &offsets {
                configs.push((k, t, o));
            }
        }
    }
    for &setting in &configs {
        let (k, tilt, offset) = setting;
        let mut k_label = format!("{k}");
        if let Some(t) = tilt {
            k_label += &format!(", tilt ≤ {t}°");
        }
        if let Some(o) = offset {
            k_label += &format!(", normal offset ≤ {o} spacings");
        }
        // With --library-as-clouds: every library mesh described as the cloud of its own
        // vertices (the same operator as the queries), over the index's vocabulary.
        let lib: Vec<heatseek_index::MeshBag> = if as_clouds {
            (0..n)
                .into_par_iter()
                .map(|i| {
                    let (mesh, _) = load(&root.join(&index.shapes[i].path)).expect("load");
                    let c = PointCloud {
                        positions: mesh.positions,
                    };
                    bag(&index, &c, setting)
                })
                .collect()
        } else {
            Vec::new()
        };
        let rows: Vec<Row> = (0..n)
            .into_par_iter()
            .map(|q| {
                let rec = &index.shapes[q];
                let (mesh, _) = load(&root.join(&rec.path)).expect("load");
                let c = sample_surface(&mesh, points, seed + q as u64).expect("sample");
                let b = bag(&index, &c, setting);
                let qb = b.as_bags();
                let dist: Vec<f32> = index
                    .shapes
                    .iter()
                    .enumerate()
                    .map(|(i, r)| {
                        if as_clouds {
                            return index.shape_distance(qb, lib[i].as_bags());
                        }
                        index.shape_distance(qb, r.as_bags())
                    })
                    .collect();
                let order = rank_by_distance(&dist);
                let own_rank = order.iter().position(|&i| i == q).unwrap() + 1;
                let same: Vec<bool> = order
                    .iter()
                    .map(|&i| index.shapes[i].class == rec.class)
                    .collect();
                let relevant = same.iter().filter(|&&s| s).count();
                let m = query_metrics(&same, relevant).expect("metrics");
                let p10 = same.iter().take(10).filter(|&&s| s).count();
                let twice = density.then(|| {
                    let c2 = sample_surface(&mesh, 2 * points, seed + 1000 + q as u64).unwrap();
                    let b2 = bag(&index, &c2, setting);
                    index.params.distance.eval(&b.bag, &b2.bag, &index.idf)
                });
                let own = if as_clouds { &lib[q].bag } else { &rec.bag };
                let to_mesh = index.params.distance.eval(&b.bag, own, &index.idf);
                let top: Vec<String> = order[..10]
                    .iter()
                    .map(|&i| index.shapes[i].class[..1].to_string())
                    .collect();
                (
                    rec.path.clone(),
                    m,
                    p10,
                    own_rank,
                    to_mesh,
                    twice,
                    top.join(""),
                )
            })
            .collect();
        println!("\nk = {k_label}: query | NN | P@10 | AP | own mesh's rank | bag to own mesh | 2× density | top 10");
        for (path, m, p10, own, to_mesh, twice, top) in &rows {
            println!(
                "  {path:<24} {:.0} {p10:>2}/10 {:.3} {own:>2} {to_mesh:.3} {} {top}",
                m.nn,
                m.ap,
                twice.map_or("-".into(), |t| format!("{t:.3}"))
            );
        }
        let mean = |f: &dyn Fn(&Row) -> f64| rows.iter().map(f).sum::<f64>() / rows.len() as f64;
        println!(
            "k = {k_label}: NN {:.3}, P@10 {:.3}, mAP {:.3}, own mesh first {:.3}, bag to own mesh {:.3}{}",
            mean(&|r| r.1.nn),
            mean(&|r| r.2 as f64 / 10.0),
            mean(&|r| r.1.ap),
            mean(&|r| (r.3 == 1) as u8 as f64),
            mean(&|r| r.4 as f64),
            if density {
                format!(", 2× density bag distance {:.3} (max {:.3})", mean(&|r| r.5.unwrap() as f64),
                    rows.iter().map(|r| r.5.unwrap()).fold(0.0f32, f32::max))
            } else {
                String::new()
            }
        );
        for class in ["cat", "horse", "lion"] {
            let r: Vec<_> = rows.iter().filter(|r| r.0.starts_with(class)).collect();
            if r.is_empty() {
                continue;
            }
            println!(
                "    {class}: NN {:.2}, P@10 {:.2}, mAP {:.3}",
                r.iter().map(|r| r.1.nn).sum::<f64>() / r.len() as f64,
                r.iter().map(|r| r.2 as f64 / 10.0).sum::<f64>() / r.len() as f64,
                r.iter().map(|r| r.1.ap).sum::<f64>() / r.len() as f64
            );
        }
    }
}
