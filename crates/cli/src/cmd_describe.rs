//! `heatseek describe FILE [--compare OTHER] --out DIR [--vertices i,j,k]`: SI-HKS (and
//! HKS) of a mesh as arrays numpy loads and pictures a person can check.
//!
//! Writes into DIR: `descriptors.npy` (n × F, f32), `area.npy` (n, f64 vertex areas),
//! `descriptor.ply` (three SI-HKS components as RGB, all components as float
//! properties), `hks.ply` (HKS at three times as RGB, for comparison), `signatures.svg`
//! (HKS vs t, log-derivative vs τ, |SI-HKS| vs frequency for three vertices) and
//! `summary.json`. With `--compare OTHER`, OTHER's arrays go to `compare_*.npy` and its
//! curves are drawn dashed in the same panels.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use crate::cmd_spectrum::{Lap, Mass};
use crate::npy;
use anyhow::{bail, Context};
use heatseek_descriptor::pictures::{
    hks_times, named_columns, percentile_colors, plot_signatures, plot_vertices,
};
use heatseek_descriptor::{
    band, choose_window, hks, sihks, spectrum, window_fit, Derivative, Descriptors, HksParams,
    ShapeSpectrum, SiHksParams, SpectrumParams, TauWindow,
};
use heatseek_mesh::io::PlyExtras;
use heatseek_mesh::TriMesh;

/// Flags of `heatseek describe`.
#[derive(clap::Args)]
pub struct Args {
    /// Mesh file (OBJ, OFF, PLY, STL).
    pub file: PathBuf,
    /// A second mesh with the same vertex count (a scaled or re-posed copy): its curves are
    /// drawn dashed next to FILE's, and the mean relative descriptor difference is printed.
    #[arg(long)]
    pub compare: Option<PathBuf>,
    /// Output folder (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Three vertices to plot, e.g. `--vertices 0,100,1000` (default: the vertices of
    /// minimum, median and maximum first SI-HKS component).
    #[arg(long, value_delimiter = ',')]
    pub vertices: Option<Vec<u32>>,
    /// Eigenpairs per connected component.
    #[arg(long, default_value_t = 100)]
    pub k: usize,
    /// Lumped mass matrix (cotan Laplacian).
    #[arg(long, value_enum, default_value_t = Mass::Barycentric)]
    pub mass: Mass,
    /// Laplacian: cotan or robust (Sharp & Crane 2020).
    #[arg(long, value_enum, default_value_t = Lap::Cotan)]
    pub laplacian: Lap,
    /// First τ sample (τ = log2 t). Without --tau-min/--tau-max the window is chosen from
    /// the mesh's (and OTHER's) informative band widened for --scale-range.
    #[arg(long, allow_hyphen_values = true)]
    pub tau_min: Option<f64>,
    /// Last τ sample.
    #[arg(long, allow_hyphen_values = true)]
    pub tau_max: Option<f64>,
    /// τ step.
    #[arg(long, default_value_t = 0.125)]
    pub tau_step: f64,
    /// Scale range the automatic window promises, `LOW,HIGH`.
    #[arg(long, value_delimiter = ',', default_value = "0.01,100")]
    pub scale_range: Vec<f64>,
    /// First kept DFT bin (0 keeps DC).
    #[arg(long, default_value_t = 1)]
    pub first_bin: usize,
    /// Kept DFT bins (the descriptor dimension).
    #[arg(long, default_value_t = 6)]
    pub bins: usize,
    /// Use refpy's finite-difference derivative instead of the analytic one.
    #[arg(long)]
    pub finite_difference: bool,
    /// Decompose the whole mesh at once instead of per connected component (to see the
    /// disjoint-parts failure).
    #[arg(long)]
    pub shared_spectrum: bool,
}

struct Shape {
    path: PathBuf,
    /// Vertices of the file (before any refinement of coarse parts).
    own_vertices: usize,
    mesh: TriMesh,
    spec: ShapeSpectrum,
    spectrum_s: f64,
}

fn load_shape(path: &Path, sp: &SpectrumParams) -> anyhow::Result<Shape> {
    let (shape, _report) = heatseek_mesh::load_shape(path).map_err(|e| anyhow::anyhow!("{e}"))?;
    let own_vertices = shape.vertex_count();
    let t0 = Instant::now();
    let (mesh, spec) = match shape {
        heatseek_mesh::Shape::Mesh(mesh) => {
            // The mesh the descriptors live on: coarse components subdivided (the file's
            // own vertices first), so the pictures show every described vertex.
            let (mesh, refinement, _) = heatseek_descriptor::refine::prepare(&mesh, sp)
                .with_context(|| format!("{}", path.display()))?;
            if let Some(note) = refinement.note() {
                eprintln!("note: {}: {note}", path.display());
            }
            let mesh = mesh.into_owned();
            let spec =
                spectrum(&mesh, sp).with_context(|| format!("spectrum of {}", path.display()))?;
            (mesh, spec)
        }
        heatseek_mesh::Shape::Cloud(cloud) => {
            // A point cloud's pictures are coloured points (a PLY with no faces).
            let spec =
                spectrum(&cloud, sp).with_context(|| format!("spectrum of {}", path.display()))?;
            (TriMesh::new(cloud.positions, Vec::new()), spec)
        }
    };
    Ok(Shape {
        path: path.to_path_buf(),
        own_vertices,
        mesh,
        spec,
        spectrum_s: t0.elapsed().as_secs_f64(),
    })
}

/// Runs `heatseek describe`.
pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    if a.scale_range.len() != 2 {
        bail!("--scale-range takes two numbers, LOW,HIGH");
    }
    if !(a.tau_step > 0.0 && a.tau_step.is_finite()) {
        bail!("--tau-step must be positive");
    }
    if let Some(v) = &a.vertices {
        if v.len() != 3 {
            bail!("--vertices takes exactly three vertex ids, e.g. 0,100,1000");
        }
    }
    let sp = SpectrumParams {
        k: a.k,
        mass: a.mass.into(),
        laplacian: a.laplacian.into(),
        per_component: !a.shared_spectrum,
        ..Default::default()
    };
    let main = load_shape(&a.file, &sp)?;
    let other = a
        .compare
        .as_deref()
        .map(|p| load_shape(p, &sp))
        .transpose()?;
    if let Some(o) = &other {
        if o.own_vertices != main.own_vertices || o.mesh.vertex_count() != main.mesh.vertex_count()
        {
            bail!(
                "--compare needs the same vertex count: {} has {}, {} has {}",
                main.path.display(),
                main.own_vertices,
                o.path.display(),
                o.own_vertices
            );
        }
    }
    let range = (a.scale_range[0], a.scale_range[1]);
    let mut bands = vec![band(&main.spec)];
    if let Some(o) = &other {
        bands.push(band(&o.spec));
    }
    let auto = choose_window(&bands, range, a.tau_step);
    let window = TauWindow {
        min: a.tau_min.unwrap_or(auto.min),
        max: a.tau_max.unwrap_or(auto.max),
        step: a.tau_step,
    };
    if window.len() < 2 {
        bail!("the τ window {window:?} has fewer than two samples");
    }
    let params = SiHksParams {
        window,
        first_bin: a.first_bin,
        bins: a.bins,
        derivative: if a.finite_difference {
            Derivative::FiniteDifference
        } else {
            Derivative::Analytic
        },
        ..Default::default()
    };
    params.check().map_err(anyhow::Error::msg)?;
    for (shape, b) in std::iter::once(&main).chain(other.iter()).zip(&bands) {
        let fit = window_fit(*b, &window, (1.0, 1.0));
        if !fit.fits {
            eprintln!(
                "warning: {}: informative τ band [{:.1}, {:.1}] does not fit the window [{}, {}] \
                 with margin{}",
                shape.path.display(),
                b.0,
                b.1,
                window.min,
                window.max,
                fit.suggested_scale
                    .map(|s| format!(
                        "; scaling the mesh by {} would centre it",
                        heatseek_descriptor::readable_factor(s)
                    ))
                    .unwrap_or_default()
            );
        }
    }

    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let t0 = Instant::now();
    let d = sihks(&main.spec, &params);
    let sihks_s = t0.elapsed().as_secs_f64();
    let hks_times = HksParams {
        times: hks_times(&main.spec),
    };
    let h = hks(&main.spec, &hks_times);
    let write_arrays = |prefix: &str, d: &Descriptors| -> anyhow::Result<()> {
        let (n, out) = (d.len(), &a.out);
        npy::write_f32(
            &out.join(format!("{prefix}descriptors.npy")),
            &[n, d.dim],
            &d.values,
        )?;
        npy::write_f64(&out.join(format!("{prefix}area.npy")), &[n], &d.vertex_area)
    };
    write_arrays("", &d)?;
    let cols = named_columns(&d, a.first_bin);
    let props: Vec<(&str, &[f32])> = cols
        .iter()
        .map(|(n, c)| (n.as_str(), c.as_slice()))
        .collect();
    let colors = percentile_colors(&d, false);
    write_ply(&a.out.join("descriptor.ply"), &main.mesh, &colors, &props)?;
    let hks_colors = percentile_colors(&h, true);
    write_ply(&a.out.join("hks.ply"), &main.mesh, &hks_colors, &[])?;

    let mut compare_diff = None;
    let od = other.as_ref().map(|o| sihks(&o.spec, &params));
    if let Some(od) = &od {
        write_arrays("compare_", od)?;
        compare_diff = Some(d.mean_relative_difference(od));
    }

    let (verts, roles) = plot_vertices(&d, a.vertices.as_deref()).context("--vertices")?;
    let title = match &other {
        Some(o) => format!(
            "{} (solid) vs {} (dashed)",
            file_name(&main.path),
            file_name(&o.path)
        ),
        None => file_name(&main.path),
    };
    plot_signatures(
        &a.out.join("signatures.svg"),
        &title,
        &main.spec,
        other.as_ref().map(|o| &o.spec),
        &params,
        &verts,
        roles,
    )?;

    let summary = serde_json::json!({
        "file": main.path,
        "compare": other.as_ref().map(|o| &o.path),
        "vertices": d.len(),
        "dim": d.dim,
        "components": main.spec.components.len(),
        "components_too_small": main.spec.components.iter().filter(|c| c.too_small).count(),
        "band": bands[0],
        "compare_band": bands.get(1),
        "window": window,
        "params": params,
        "spectrum": sp,
        "plotted_vertices": verts,
        "hks_times": hks_times.times,
        "mean_relative_difference": compare_diff,
        "timings_s": {"spectrum": main.spectrum_s, "sihks": sihks_s},
    });
    std::fs::write(
        a.out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?,
    )?;
    println!(
        "{}: {} vertices, {} component(s), band τ ∈ [{:.2}, {:.2}], window [{}, {}] step {} ({} samples)",
        main.path.display(),
        d.len(),
        main.spec.components.len(),
        bands[0].0,
        bands[0].1,
        window.min,
        window.max,
        window.step,
        window.len()
    );
    println!(
        "spectrum {:.3} s, SI-HKS {:.3} s; plotted vertices {:?}",
        main.spectrum_s, sihks_s, verts
    );
    if let Some(r) = compare_diff {
        println!("mean relative SI-HKS difference to --compare: {r:.3e}");
    }
    println!("wrote {}", a.out.display());
    Ok(ExitCode::SUCCESS)
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
}

fn write_ply(
    path: &Path,
    mesh: &TriMesh,
    colors: &[[u8; 3]],
    props: &[(&str, &[f32])],
) -> anyhow::Result<()> {
    heatseek_mesh::io::write_ply(
        path,
        mesh,
        &PlyExtras {
            colors: Some(colors),
            properties: props,
        },
        true,
    )
    .with_context(|| format!("writing {}", path.display()))
}
