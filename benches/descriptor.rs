//! Descriptor benchmark: SI-HKS (k = 100, the default window: ~400 τ samples) against the
//! eigensolve it is computed from, on every shared mesh (31 poses). The issue's target:
//! descriptors cost under 10% of the eigensolve. Prints a table; medians of `--repeat`.
//!
//! ```text
//! cargo bench --bench descriptor                   # all 31 shared meshes, 3 repeats
//! cargo bench --bench descriptor -- --only cat --repeat 5
//! ```
//! Columns: eigensolve alone (median), `spectrum()` once (Laplacian + per-component
//! solve), SI-HKS (median), ratio of the medians, and `best`: ratio of the fastest runs
//! (eigensolve and SI-HKS are interleaved; on a shared machine the minimum is the least
//! disturbed by other processes). Flags: `--repeat N` (default 3), `--only SUBSTRING` (mesh names containing it),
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
        "{:<18} {:>6} {:>5} {:>9} {:>10} {:>9} {:>8} {:>8} {:>8}",
        "mesh", "n", "τ", "eigs s", "spectrum s", "sihks s", "ratio", "best", "hks s"
    );
    let mut worst: f64 = 0.0;
    let mut worst_min: f64 = 0.0;
    let mut ratios = Vec::new();
    let mut ratios_min = Vec::new();
    for path in heatseek_suite::shared_or_exit().poses() {
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        if only.as_ref().is_some_and(|o| !name.contains(o.as_str())) {
            continue;
        }
        let (mesh, _) = heatseek_mesh::load(&path).unwrap_or_else(|e| panic!("{e}"));
        let lap = laplacian(&mesh, MassKind::Barycentric);
        let opts = EigOptions::default();
        let sp = SpectrumParams::default();
        let t = Instant::now();
        let spec = spectrum(&mesh, &sp).expect("spectrum");
        let spec_s = t.elapsed().as_secs_f64();
        let window = choose_window(&[band(&spec)], (0.01, 100.0), step);
        let p = SiHksParams {
            window,
            ..Default::default()
        };
        // Interleaved, so both see the same load from other processes: the eigensolve
        // alone (101 pairs, as spectrum() asks: one more than k, to keep degenerate
        // eigenspaces whole), then SI-HKS from the spectrum.
        let (mut eig_t, mut si_t) = (Vec::new(), Vec::new());
        for _ in 0..repeat {
            let t = Instant::now();
            std::hint::black_box(eigs(&lap, 101, &opts).expect("eigs"));
            eig_t.push(t.elapsed().as_secs_f64());
            let t = Instant::now();
            std::hint::black_box(sihks(&spec, &p));
            si_t.push(t.elapsed().as_secs_f64());
        }
        let min = |v: &[f64]| v.iter().cloned().fold(f64::INFINITY, f64::min);
        let ratio_min = min(&si_t) / min(&eig_t);
        let (eig_s, si_s) = (median(eig_t), median(si_t));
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
        worst_min = worst_min.max(ratio_min);
        ratios.push(ratio);
        ratios_min.push(ratio_min);
        println!(
            "{:<18} {:>6} {:>5} {:>9.4} {:>10.4} {:>9.4} {:>7.1}% {:>7.1}% {:>8}",
            name,
            mesh.vertex_count(),
            window.len(),
            eig_s,
            spec_s,
            si_s,
            100.0 * ratio,
            100.0 * ratio_min,
            hks_s
        );
    }
    if !ratios.is_empty() {
        println!(
            "SI-HKS / eigensolve (ratio of medians): median {:.1}%, worst {:.1}%; \
             best-of-{repeat} ratio: median {:.1}%, worst {:.1}% (target < 10%)",
            100.0 * median(ratios),
            100.0 * worst,
            100.0 * median(ratios_min),
            100.0 * worst_min
        );
    }
}
