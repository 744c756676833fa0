//! `heatseek spectrum FILE`: the k smallest Laplace–Beltrami eigenpairs of one mesh, with
//! per-stage timings and quality; `--npy DIR` writes `evals.npy` (k) and `evecs.npy` (n × k,
//! A-orthonormal columns) for numpy.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use heatseek_mesh::Shape;
use heatseek_spectral::{eigs_with_stats, quality, EigOptions, LaplacianKind, MassKind};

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
    /// Laplacian: cotan (the mesh's cotangent weights) or robust (Sharp & Crane 2020:
    /// tufted cover and intrinsic Delaunay, for non-manifold meshes, soups and slivers;
    /// its own barycentric mass, --mass does not apply).
    #[arg(long, value_enum, default_value_t = Lap::Cotan)]
    pub laplacian: Lap,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Write evals.npy and evecs.npy into this folder (created if missing).
    #[arg(long)]
    pub npy: Option<PathBuf>,
}

/// `--mass` values.
/// `--mass` values (shared with `heatseek describe`).
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum Mass {
    /// One third of incident triangle areas.
    Barycentric,
    /// Meyer's mixed Voronoi areas.
    Voronoi,
}

/// `--laplacian` values (shared with `describe`, `index` and `eval`).
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum Lap {
    /// Cotangent weights of the mesh as given.
    Cotan,
    /// Sharp & Crane's robust Laplacian (intrinsic Delaunay on the tufted cover).
    Robust,
}

/// `--fairing` values (shared with `index` and `eval`): a step in units of a part's area,
/// 0 (off) to 0.01.
pub fn parse_fairing(s: &str) -> Result<f64, String> {
    let f: f64 = s
        .parse()
        .map_err(|_| format!("{s:?} is not a number (a step in units of the area, e.g. 1e-4)"))?;
    if f.is_finite() && (0.0..=0.01).contains(&f) {
        Ok(f)
    } else {
        Err(format!(
            "the fairing step must be between 0 and 0.01; got {s}"
        ))
    }
}

impl From<Lap> for LaplacianKind {
    fn from(l: Lap) -> LaplacianKind {
        match l {
            Lap::Cotan => LaplacianKind::Cotan,
            Lap::Robust => LaplacianKind::Robust,
        }
    }
}

impl From<Mass> for MassKind {
    fn from(m: Mass) -> MassKind {
        match m {
            Mass::Barycentric => MassKind::Barycentric,
            Mass::Voronoi => MassKind::Voronoi,
        }
    }
}

/// Runs `heatseek spectrum`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let t0 = Instant::now();
    let (mesh, report) = heatseek_mesh::load_shape(&args.file)?;
    let t_load = t0.elapsed().as_secs_f64();
    let kind = MassKind::from(args.mass);
    let t1 = Instant::now();
    let lk = LaplacianKind::from(args.laplacian);
    // A point cloud has one operator: the point-cloud Laplacian (local triangulations
    // through the robust Laplacian), whatever --laplacian says.
    let (lap, lk_name) = match &mesh {
        Shape::Mesh(m) => (lk.build(m, kind), lk.name()),
        Shape::Cloud(c) => (
            heatseek_spectral::cloud::cloud_laplacian(
                &c.positions,
                heatseek_mesh::cloud::CLOUD_NEIGHBOURS,
            ),
            "point-cloud",
        ),
    };
    let t_lap = t1.elapsed().as_secs_f64();
    let (ep, stats) = eigs_with_stats(&lap, args.k, &EigOptions::default())
        .with_context(|| format!("{}: eigensolve failed", args.file.display()))?;
    let q = quality(&lap, &ep);
    if let Some(dir) = &args.npy {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        crate::npy::write_f64(&dir.join("evals.npy"), &[ep.values.len()], &ep.values)?;
        let (n, k) = (ep.vectors.nrows(), ep.vectors.ncols());
        // C order (row-major n × k).
        let mut data = Vec::with_capacity(n * k);
        for i in 0..n {
            for j in 0..k {
                data.push(ep.vectors[(i, j)]);
            }
        }
        crate::npy::write_f64(&dir.join("evecs.npy"), &[n, k], &data)?;
    }
    let total = t0.elapsed().as_secs_f64();
    if args.json {
        let out = serde_json::json!({
            "file": args.file.display().to_string(),
            "vertices": mesh.vertex_count(),
            "faces": mesh.face_count(),
            "repairs_removed_vertices": report.input_vertices.saturating_sub(mesh.vertex_count()),
            "mass": match (lk, kind) {
                _ if mesh.face_count() == 0 => "point-cloud (intrinsic barycentric / 3)",
                (LaplacianKind::Robust, _) => "intrinsic barycentric",
                (_, MassKind::Barycentric) => "barycentric",
                (_, MassKind::Voronoi) => "voronoi",
            },
            "laplacian": lk_name,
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
            "{}: {} vertices, {} faces, {} component(s), {} Laplacian",
            args.file.display(),
            mesh.vertex_count(),
            mesh.face_count(),
            stats.components,
            lk_name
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

#[cfg(test)]
mod tests {
    use super::parse_fairing;

    #[test]
    fn fairing_steps_outside_0_to_1_percent_or_not_numbers_are_refused() {
        assert_eq!(parse_fairing("1e-4"), Ok(1e-4));
        assert_eq!(parse_fairing("0"), Ok(0.0));
        for bad in ["0.02", "-1e-4", "NaN", "inf", "abc", ""] {
            assert!(parse_fairing(bad).is_err(), "{bad}");
        }
    }
}
