//! Spectral benchmark: per-stage wall time (load, Laplacian, factorization, Lanczos) for
//! k = 100 on cat-reference, horse-reference, and the horse subdivided once and twice
//! (midpoint 1→4, our own `heatseek_mesh::subdivide`). Prints a table; medians of `--repeat`.
//!
//! ```text
//! cargo bench --bench spectral                                  # all four meshes
//! cargo bench --bench spectral -- --only horse-sub2 --json out.json
//! cargo bench --bench spectral -- --write-meshes benches/out/spectral   # OBJs for refpy
//! ```
//! Flags: `--repeat N` (default 3), `--only NAME` (repeatable), `--k K`,
//! `--mass barycentric|voronoi`, `--json FILE` (timings, eigenvalues, peak RSS),
//! `--block B`, `--basis M`, `--tol T` (solver experiments), `--write-meshes DIR` (write the four meshes as OBJ and exit). Threads: `RAYON_NUM_THREADS`.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use heatseek_mesh::subdivide::subdivide_midpoint;
use heatseek_mesh::TriMesh;
use heatseek_spectral::{eigs_with_stats, laplacian, quality, EigOptions, MassKind};

const NAMES: [&str; 4] = [
    "cat-reference",
    "horse-reference",
    "horse-sub1",
    "horse-sub2",
];

/// The mesh called `name`: one of [`NAMES`], or `CLASS-subN` (a shared pose class's
/// reference pose, `cat`, `horse` or `lion`, midpoint-subdivided N times), or
/// `synth-CLASS-subN` (pose 0 of a synthetic class near 5,000 vertices, subdivided N times)
/// — the scaling table's meshes (`benches/scaling.sh`). Returns it and its load time.
fn mesh(name: &str) -> Result<(TriMesh, f64), String> {
    let t = Instant::now();
    let (base, sub) = match name {
        "cat-reference" => ("cat", 0),
        "horse-reference" => ("horse", 0),
        _ => name
            .rsplit_once("-sub")
            .and_then(|(b, n)| Some((b, n.parse::<u32>().ok()?)))
            .ok_or_else(|| {
                format!("unknown mesh {name}: one of {NAMES:?}, CLASS-subN or synth-CLASS-subN")
            })?,
    };
    let mut m = if let Some(class) = base.strip_prefix("synth-") {
        let c = heatseek_eval::synth::class(class)
            .ok_or_else(|| format!("unknown synthetic class {class}"))?;
        let opts = heatseek_eval::synth::SynthOptions {
            target_vertices: Some(5000),
            ..Default::default()
        };
        heatseek_eval::synth::generate_one(c, 0, &opts)
            .map_err(|e| e.to_string())?
            .mesh
    } else {
        heatseek_mesh::load(&heatseek_suite::shared_or_exit().pose(base, "reference"))
            .map_err(|e| e.to_string())?
            .0
    };
    for _ in 0..sub {
        m = subdivide_midpoint(&m);
    }
    Ok((m, t.elapsed().as_secs_f64()))
}

fn write_obj(path: &Path, m: &TriMesh) {
    let mut out = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    for p in &m.positions {
        writeln!(out, "v {:?} {:?} {:?}", p[0], p[1], p[2]).unwrap();
    }
    for f in &m.faces {
        writeln!(out, "f {} {} {}", f[0] + 1, f[1] + 1, f[2] + 1).unwrap();
    }
}

fn peak_rss_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let mut args = std::env::args().skip(1);
    let mut repeat = 3usize;
    let mut only: Vec<String> = Vec::new();
    let mut k = 100usize;
    let mut kind = MassKind::Barycentric;
    let mut json: Option<PathBuf> = None;
    let mut write: Option<PathBuf> = None;
    let mut opts = EigOptions::default();
    while let Some(a) = args.next() {
        match a.as_str() {
            "--repeat" => repeat = args.next().unwrap().parse().unwrap(),
            "--only" => only.push(args.next().unwrap()),
            "--k" => k = args.next().unwrap().parse().unwrap(),
            "--mass" => {
                kind = match args.next().unwrap().as_str() {
                    "voronoi" => MassKind::Voronoi,
                    _ => MassKind::Barycentric,
                }
            }
            "--block" => opts.block_size = args.next().unwrap().parse().unwrap(),
            "--basis" => opts.basis_size = args.next().unwrap().parse().unwrap(),
            "--tol" => opts.tol = args.next().unwrap().parse().unwrap(),
            "--json" => json = Some(args.next().unwrap().into()),
            "--write-meshes" => write = Some(args.next().unwrap().into()),
            _ => {} // `cargo bench` passes --bench
        }
    }
    let names: Vec<&str> = if only.is_empty() {
        NAMES.to_vec()
    } else {
        only.iter().map(String::as_str).collect()
    };
    if let Some(dir) = write {
        std::fs::create_dir_all(&dir).unwrap();
        for name in &names {
            let (m, _) = mesh(name).unwrap_or_else(|e| panic!("{e}"));
            write_obj(&dir.join(format!("{name}.obj")), &m);
            println!("{name}: {} vertices", m.vertex_count());
        }
        return;
    }
    let threads = rayon::current_num_threads();
    println!("spectral bench: k = {k}, mass {kind:?}, rayon threads {threads}, median of {repeat}");
    println!(
        "{:<16} {:>8} {:>8} {:>10} {:>9} {:>9} {:>10} {:>6} {:>6} {:>9} {:>9} {:>8}",
        "mesh",
        "vertices",
        "load s",
        "laplace s",
        "factor s",
        "lanczos s",
        "eigsolve s",
        "rest.",
        "ops",
        "residual",
        "orth",
        "RSS MiB"
    );
    let mut records = Vec::new();
    for name in &names {
        let (m, t_load) = mesh(name).unwrap_or_else(|e| panic!("{e}"));
        let (mut tl, mut tf, mut tz, mut te) = (vec![], vec![], vec![], vec![]);
        let mut last = None;
        for _ in 0..repeat.max(1) {
            let t = Instant::now();
            let lap = laplacian(&m, kind);
            tl.push(t.elapsed().as_secs_f64());
            let t = Instant::now();
            let (ep, st) = eigs_with_stats(&lap, k, &opts).unwrap();
            te.push(t.elapsed().as_secs_f64());
            tf.push(st.factorization_s);
            tz.push(st.lanczos_s);
            last = Some((lap, ep, st));
        }
        let (lap, ep, st) = last.unwrap();
        let q = quality(&lap, &ep);
        eprintln!(
            "  {name}: solve {:.3}s orth {:.3}s ritz {:.3}s ({} checks) finish {:.3}s, {} full passes for {} blocks (update columns {:.0}% of gram columns), factor nnz {}",
            st.solve_s, st.orthogonalization_s, st.ritz_s, st.ritz_checks, st.finish_s, st.full_passes,
            st.operator_applications / st.block_size.max(1),
            100.0 * st.update_columns as f64 / st.gram_columns.max(1) as f64, st.factor_nnz
        );
        let rss = peak_rss_mib();
        let (ml, mf, mz, me) = (
            median(&mut tl),
            median(&mut tf),
            median(&mut tz),
            median(&mut te),
        );
        println!(
            "{:<16} {:>8} {:>8.3} {:>10.3} {:>9.3} {:>9.3} {:>10.3} {:>6} {:>6} {:>9.1e} {:>9.1e} {:>8.0}",
            name,
            m.vertex_count(),
            t_load,
            ml,
            mf,
            mz,
            me,
            st.restarts,
            st.operator_applications,
            q.residual,
            q.orthogonality,
            rss
        );
        records.push(serde_json::json!({
            "mesh": name, "vertices": m.vertex_count(), "threads": threads, "k": k,
            "load_s": t_load, "laplacian_s": ml, "factorization_s": mf, "lanczos_s": mz,
            "eigensolve_s": me, "eigensolve_all_s": te, "restarts": st.restarts,
            "operator_applications": st.operator_applications, "factor_nnz": st.factor_nnz,
            "quality": q, "peak_rss_mib": rss, "eigenvalues": ep.values,
        }));
    }
    if let Some(path) = json {
        std::fs::write(&path, serde_json::to_string_pretty(&records).unwrap()).unwrap();
    }
}
