//! Probe: how rough (dihedral angles between adjacent faces) the collection's shapes and
//! their variants are, per kind and strength; to see whether a noisy mesh can be told
//! from a clean one before describing it.
//!
//! cargo run --release -p heatseek-eval --example roughness -- COLLECTION [STRENGTHS]
use std::collections::{BTreeMap, HashMap};

use heatseek_eval::runner::{scan_collection, VariantMaker};
use heatseek_eval::variants::{variant_seed, Generator};
use heatseek_mesh::TriMesh;
use rayon::prelude::*;

/// Quantiles (0.5, 0.9, 0.95, 0.99) of the angle between the normals of two faces that
/// share an edge, in radians.
fn dihedral_quantiles(m: &TriMesh) -> [f64; 4] {
    let normal = |f: &[u32; 3]| {
        let [a, b, c] = f.map(|i| m.positions[i as usize]);
        let n = heatseek_mesh::cross(heatseek_mesh::sub(b, a), heatseek_mesh::sub(c, a));
        let l = heatseek_mesh::norm(n);
        n.map(|x| x / l)
    };
    let normals: Vec<[f64; 3]> = m.faces.iter().map(normal).collect();
    let mut first: HashMap<(u32, u32), usize> = HashMap::new();
    let mut angles = Vec::new();
    let (mut concave, mut pairs) = (0usize, 0usize);
    let (mut concave_angle, mut all_angle) = (0.0f64, 0.0f64);
    for (fi, f) in m.faces.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            let e = (a.min(b), a.max(b));
            if let Some(&g) = first.get(&e) {
                let d: f64 = (0..3).map(|i| normals[fi][i] * normals[g][i]).sum();
                angles.push(d.clamp(-1.0, 1.0).acos());
                // Concave when g's far corner lies above f's plane (outward normals).
                let far = m.faces[g].iter().find(|&&v| v != a && v != b);
                if let Some(&o) = far {
                    let h: f64 = (0..3)
                        .map(|i| {
                            (m.positions[o as usize][i] - m.positions[a as usize][i])
                                * normals[fi][i]
                        })
                        .sum();
                    pairs += 1;
                    let t = d.clamp(-1.0, 1.0).acos();
                    if t.is_finite() {
                        all_angle += t;
                    }
                    if h > 0.0 {
                        concave += 1;
                        if t.is_finite() {
                            concave_angle += t;
                        }
                    }
                }
            } else {
                first.insert(e, fi);
            }
        }
    }
    angles.retain(|x| x.is_finite());
    angles.sort_by(|a, b| a.total_cmp(b));
    let q = |p: f64| angles[((angles.len() - 1) as f64 * p) as usize];
    [
        q(0.5),
        concave_angle / all_angle,
        q(0.95),
        concave as f64 / pairs.max(1) as f64,
    ]
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let root = std::path::PathBuf::from(&args[0]);
    let strengths: Vec<u8> = args
        .get(1)
        .map(|s| s.split(',').map(|x| x.parse().unwrap()).collect())
        .unwrap_or(vec![1, 3, 5]);
    let shapes = scan_collection(&root).unwrap();
    let generator = Generator::new(&root);
    let kinds = VariantMaker::kinds(&generator);
    let mut jobs = vec![];
    for si in 0..shapes.len() {
        jobs.push((si, None, 0u8));
        for k in 0..kinds.len() {
            for &s in &strengths {
                jobs.push((si, Some(k), s));
            }
        }
    }
    let rows: Vec<(String, String, [f64; 4])> = jobs
        .par_iter()
        .filter_map(|&(si, k, s)| {
            let (m, _) = heatseek_mesh::load(&shapes[si].file).ok()?;
            let (label, mesh) = match k {
                None => ("original".to_string(), m),
                Some(k) => {
                    let vs = variant_seed(1, &shapes[si].path);
                    let v =
                        VariantMaker::make(&generator, &m, &shapes[si], &kinds[k], s, vs).ok()?;
                    let (v, _) = heatseek_mesh::clean(v).ok()?;
                    (format!("{}-{s}", kinds[k]), v)
                }
            };
            let mut q = dihedral_quantiles(&mesh);
            q[2] = heatseek_descriptor::roughness::bending_balance(&mesh).unwrap_or(f64::NAN);
            Some((shapes[si].class.clone(), label, q))
        })
        .collect();
    // Per label: the range over shapes of each quantile.
    let mut by: BTreeMap<String, Vec<[f64; 4]>> = BTreeMap::new();
    for (class, label, q) in &rows {
        by.entry(format!("{label:16} {class}"))
            .or_default()
            .push(*q);
    }
    println!(
        "{:28} {:>13} {:>13} {:>13} {:>13}",
        "label class", "p50", "wconcave", "balance", "concave"
    );
    for (l, qs) in by {
        let cell = |i: usize| {
            let lo = qs.iter().map(|q| q[i]).fold(f64::INFINITY, f64::min);
            let hi = qs.iter().map(|q| q[i]).fold(0.0, f64::max);
            format!("{lo:.3}-{hi:.3}")
        };
        println!(
            "{l:28} {:>13} {:>13} {:>13} {:>13}",
            cell(0),
            cell(1),
            cell(2),
            cell(3)
        );
    }
}
