//! `heatseek sample`: draw a point cloud from a mesh's surface (what a scanner would give).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context};
use heatseek_mesh::io::{write_points, Format};

/// Arguments of `heatseek sample`.
#[derive(clap::Args)]
#[command(after_help = "\
Points are drawn uniformly by area (a face with probability proportional to its area, then
a uniform point in it) by `heatseek_mesh::sample::sample_surface`; the same mesh, -n and
--seed give the same points on every machine. The output is `.xyz` text or a vertex-only
binary `.ply` (by OUT's extension), which `heatseek index`, `query` and `describe` read as
a point cloud.

Examples:
  heatseek sample tests/data/cat-01.ply -n 5000 -o cat-01.xyz
  heatseek sample chair.obj -n 20000 --seed 7 -o chair-scan.ply")]
pub struct Args {
    /// The mesh to sample.
    #[arg(value_name = "MESH")]
    pub mesh: PathBuf,
    /// Number of points.
    #[arg(short = 'n', long = "points", default_value_t = 5000)]
    pub points: usize,
    /// Seed of the generator.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output file: .xyz or .ply.
    #[arg(short = 'o', long = "out", value_name = "OUT")]
    pub out: PathBuf,
}

/// Runs `heatseek sample`.
pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let format = match Format::from_extension(&a.out) {
        Some(f @ (Format::Xyz | Format::Ply)) => f,
        _ => bail!("{}: the output must end in .xyz or .ply", a.out.display()),
    };
    if a.points == 0 {
        bail!("-n must be at least 1");
    }
    let (mesh, _) = heatseek_mesh::load(&a.mesh).map_err(|e| anyhow::anyhow!("{e}"))?;
    let cloud = heatseek_mesh::sample::sample_surface(&mesh, a.points, a.seed)
        .with_context(|| format!("{}", a.mesh.display()))?;
    write_points(&a.out, &cloud.positions, format)
        .with_context(|| format!("writing {}", a.out.display()))?;
    println!(
        "{}: {} points from {} ({} faces, area {:.6}), seed {}",
        a.out.display(),
        cloud.len(),
        a.mesh.display(),
        mesh.face_count(),
        mesh.total_area(),
        a.seed
    );
    Ok(ExitCode::SUCCESS)
}
