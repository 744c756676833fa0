//! `heatseek spectrum FILE`: the k smallest Laplace–Beltrami eigenpairs of one mesh, with
//! per-stage timings and quality; `--npy DIR` writes `evals.npy` (k) and `evecs.npy` (n × k,
//! A-orthonormal columns) for numpy.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use heatseek_spectral::{eigs_with_stats, laplacian, quality, EigOptions, MassKind};

/// Flags of `heatseek spectrum`.
#[derive(clap::Args)]
pub struct Args {
    /// Mesh file (OBJ, OFF, PLY, STL).
    pub file: PathBuf,
    /// Number of eigenpairs (capped at the vertex count).
    #[arg(long, default_value_t = 100)]
    pub k: usize,
    /// Lumped mass: barycentric (libigl igl-bary) or voronoi (Meyer mixed, libigl default).
    #[arg(long, value_enum, default_value_t = Mass::Barycentric)]
    pub mass: Mass,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Write evals.npy and evecs.npy into this folder (created if missing).
    #[arg(long)]
    pub npy: Option<PathBuf>,
}

/// `--mass` values.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum Mass {
    /// One third of incident triangle areas.
    Barycentric,
    /// Meyer's mixed Voronoi areas.
    Voronoi,
}

/// Runs `heatseek spectrum`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let t0 = Instant::now();
    let (mesh, report) = heatseek_mesh::load(&args.file)?;
    let t_load = t0.elapsed().as_secs_f64();
    let kind = match args.mass {
        Mass::Barycentric => MassKind::Barycentric,
        Mass::Voronoi => MassKind::Voronoi,
    };
    let t1 = Instant::now();
    let lap = laplacian(&mesh, kind);
    let t_lap = t1.elapsed().as_secs_f64();
    let (ep, stats) = eigs_with_stats(&lap, args.k, &EigOptions::default())
        .with_context(|| format!("{}: eigensolve failed", args.file.display()))?;
    let q = quality(&lap, &ep);
    if let Some(dir) = &args.npy {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        write_npy(&dir.join("evals.npy"), &[ep.values.len()], &ep.values)?;
        let (n, k) = (ep.vectors.nrows(), ep.vectors.ncols());
        // C order (row-major n × k).
        let mut data = Vec::with_capacity(n * k);
        for i in 0..n {
            for j in 0..k {
                data.push(ep.vectors[(i, j)]);
            }
        }
        write_npy(&dir.join("evecs.npy"), &[n, k], &data)?;
    }
    let total = t0.elapsed().as_secs_f64();
    if args.json {
        let out = serde_json::json!({
            "file": args.file.display().to_string(),
            "vertices": mesh.vertex_count(),
            "faces": mesh.face_count(),
            "repairs_removed_vertices": report.input_vertices.saturating_sub(mesh.vertex_count()),
            "mass": match kind { MassKind::Barycentric => "barycentric", MassKind::Voronoi => "voronoi" },
            "k": ep.values.len(),
            "eigenvalues": ep.values,
            "timings_s": {
                "load": t_load,
                "laplacian": t_lap,
                "factorization": stats.factorization_s,
                "lanczos": stats.lanczos_s,
                "total": total,
            },
            "quality": q,
            "solver": stats,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!(
            "{}: {} vertices, {} faces, {} component(s)",
            args.file.display(),
            mesh.vertex_count(),
            mesh.face_count(),
            stats.components
        );
        println!(
            "timings: load {:.3}s  laplacian {:.3}s  factorization {:.3}s  lanczos {:.3}s  total {:.3}s",
            t_load, t_lap, stats.factorization_s, stats.lanczos_s, total
        );
        if stats.dense {
            println!("solver: dense (n small)");
        } else {
            println!(
                "solver: shift-invert block Lanczos, σ = {:.3e}, block {}, basis {}, {} restarts, {} operator applications, factor nnz {}",
                stats.shift, stats.block_size, stats.basis_size, stats.restarts,
                stats.operator_applications, stats.factor_nnz
            );
        }
        println!(
            "quality: residual {:.2e}  backward error {:.2e}  orthogonality {:.2e}",
            q.residual, q.backward_error, q.orthogonality
        );
        println!("eigenvalues ({}):", ep.values.len());
        for (i, v) in ep.values.iter().enumerate() {
            println!("{i:5} {v:.12e}");
        }
        if let Some(dir) = &args.npy {
            println!("wrote {0}/evals.npy and {0}/evecs.npy", dir.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Writes a little-endian float64 `.npy` (format version 1.0), C order.
fn write_npy(path: &Path, shape: &[usize], data: &[f64]) -> anyhow::Result<()> {
    let shape_s = match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let mut header = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': {shape_s}, }}");
    // magic(6) + version(2) + len(2) + header + '\n' must be a multiple of 64.
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut buf = Vec::with_capacity(10 + header.len() + 8 * data.len());
    buf.extend_from_slice(b"\x93NUMPY\x01\x00");
    buf.extend_from_slice(&(header.len() as u16).to_le_bytes());
    buf.extend_from_slice(header.as_bytes());
    for x in data {
        buf.extend_from_slice(&x.to_le_bytes());
    }
    let mut f =
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    f.write_all(&buf)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}
