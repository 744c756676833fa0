//! Descriptor benchmark: SI-HKS (k = 100, the default window: ~400 τ samples) against the
//! eigensolve it is computed from, on every shared mesh (31 poses). The issue's target:
//! descriptors cost under 10% of the eigensolve. Prints a table; medians of `--repeat`.
//!
//! ```text
//! cargo bench --bench descriptor                   # all 31 shared meshes, 3 repeats
//! cargo bench --bench descriptor -- --only cat --repeat 5
//! ```
//! Flags: `--repeat N` (default 3), `--only SUBSTRING` (mesh names containing it),
//! `--step S` (τ step; default 1/8 → 385–400 samples), `--full` (also time plain HKS at
//! the same τ samples). Single-threaded inside a mesh, as ingest runs it.

use std::time::Instant;

use heatseek_descriptor::{
    band, choose_window, hks, sihks, spectrum, HksParams, SiHksParams, SpectrumParams,
};
use heatseek_spectral::{eigs, laplacian, EigOptions, MassKind};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mut repeat = 3usize;
    let mut only: Option<String> = None;
    let mut step = 0.125;
    let mut full = false;
    let mut i = 1;
    while i < args.len() {
        match args[i].as_str() {
            "--repeat" => {
                repeat = args[i + 1].parse().expect("--repeat N");
                i += 1;
            }
            "--only" => {
                only = Some(args[i + 1].clone());
                i += 1;
            }
            "--step" => {
                step = args[i + 1].parse().expect("--step S");
                i += 1;
            }
            "--full" => full = true,
            "--bench" => {}
            _ => {}
        }
        i += 1;
    }
    let repeat = repeat.max(1);
    println!(
        "{:<18} {:>6} {:>7} {:>10} {:>10} {:>10} {:>8} {:>10}",
        "mesh", "n", "τ", "eigs s", "spectrum s", "sihks s", "ratio", "hks s"
    );
    let mut worst: f64 = 0.0;
    let mut ratios = Vec::new();
    for path in heatseek_suite::all_poses() {
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        if only.as_ref().is_some_and(|o| !name.contains(o.as_str())) {
            continue;
        }
        let (mesh, _) = heatseek_mesh::load(&path).unwrap_or_else(|e| panic!("{e}"));
        let lap = laplacian(&mesh, MassKind::Barycentric);
        let opts = EigOptions::default();
        // The eigensolve alone: 101 pairs, as spectrum() asks (one more than k, to keep
        // degenerate eigenspaces whole).
        let eig_s = median(
            (0..repeat)
                .map(|_| {
                    let t = Instant::now();
                    let e = eigs(&lap, 101, &opts).expect("eigs");
                    std::hint::black_box(&e);
                    t.elapsed().as_secs_f64()
                })
                .collect(),
        );
        let sp = SpectrumParams::default();
        let mut spec = None;
        let spec_s = median(
            (0..repeat)
                .map(|_| {
                    let t = Instant::now();
                    spec = Some(spectrum(&mesh, &sp).expect("spectrum"));
                    t.elapsed().as_secs_f64()
                })
                .collect(),
        );
        let spec = spec.unwrap();
        let window = choose_window(&[band(&spec)], (0.01, 100.0), step);
        let p = SiHksParams {
            window,
            ..Default::default()
        };
        let si_s = median(
            (0..repeat)
                .map(|_| {
                    let t = Instant::now();
                    std::hint::black_box(sihks(&spec, &p));
                    t.elapsed().as_secs_f64()
                })
                .collect(),
        );
        let hks_s = if full {
            let hp = HksParams {
                times: window.taus().iter().map(|&t| 2f64.powf(t)).collect(),
            };
            let t = Instant::now();
            std::hint::black_box(hks(&spec, &hp));
            format!("{:.4}", t.elapsed().as_secs_f64())
        } else {
            "-".into()
        };
        let ratio = si_s / eig_s;
        worst = worst.max(ratio);
        ratios.push(ratio);
        println!(
            "{:<18} {:>6} {:>7} {:>10.4} {:>10.4} {:>10.4} {:>7.1}% {:>10}",
            name,
            mesh.vertex_count(),
            window.len(),
            eig_s,
            spec_s,
            si_s,
            100.0 * ratio,
            hks_s
        );
    }
    if !ratios.is_empty() {
        println!(
            "SI-HKS / eigensolve: median {:.1}%, worst {:.1}% (target < 10%)",
            100.0 * median(ratios),
            100.0 * worst
        );
    }
}
