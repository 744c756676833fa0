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

use anyhow::{bail, Context};
use heatseek_descriptor::{
    band, choose_window, hks, hks_curves, sihks, spectrum, window_fit, Derivative, Descriptors,
    HksParams, ShapeSpectrum, SiHksParams, SpectrumParams, TauWindow, VertexCurves,
};
use heatseek_mesh::io::PlyExtras;
use heatseek_mesh::TriMesh;
use heatseek_spectral::MassKind;
use plotters::prelude::*;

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
    /// Lumped mass matrix.
    #[arg(long, value_enum, default_value_t = MassArg::Barycentric)]
    pub mass: MassArg,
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

/// `--mass` values.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum MassArg {
    /// One third of incident triangle areas (libigl barycentric).
    Barycentric,
    /// Mixed Voronoi areas (libigl Voronoi).
    Voronoi,
}

struct Shape {
    path: PathBuf,
    mesh: TriMesh,
    spec: ShapeSpectrum,
    spectrum_s: f64,
}

fn load_shape(path: &Path, sp: &SpectrumParams) -> anyhow::Result<Shape> {
    let (mesh, _report) = heatseek_mesh::load(path).map_err(|e| anyhow::anyhow!("{e}"))?;
    let t0 = Instant::now();
    let spec = spectrum(&mesh, sp).with_context(|| format!("spectrum of {}", path.display()))?;
    Ok(Shape {
        path: path.to_path_buf(),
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
        mass: match a.mass {
            MassArg::Barycentric => MassKind::Barycentric,
            MassArg::Voronoi => MassKind::Voronoi,
        },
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
        if o.mesh.vertex_count() != main.mesh.vertex_count() {
            bail!(
                "--compare needs the same vertex count: {} has {}, {} has {}",
                main.path.display(),
                main.mesh.vertex_count(),
                o.path.display(),
                o.mesh.vertex_count()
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
                    .map(|s| format!("; scaling the mesh by {s:.3} would centre it"))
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
    write_npy_f32(&a.out.join("descriptors.npy"), &d.values, &[d.len(), d.dim])?;
    write_npy_f64(&a.out.join("area.npy"), &d.vertex_area, &[d.len()])?;
    let names: Vec<String> = (0..d.dim)
        .map(|j| format!("sihks{}", a.first_bin + j))
        .collect();
    let cols: Vec<Vec<f32>> = (0..d.dim)
        .map(|j| (0..d.len()).map(|v| d.row(v)[j]).collect())
        .collect();
    let props: Vec<(&str, &[f32])> = names
        .iter()
        .zip(&cols)
        .map(|(n, c)| (n.as_str(), c.as_slice()))
        .collect();
    let colors = rgb(&d, false);
    write_ply(&a.out.join("descriptor.ply"), &main.mesh, &colors, &props)?;
    write_ply(&a.out.join("hks.ply"), &main.mesh, &rgb(&h, true), &[])?;

    let mut compare_diff = None;
    let od = other.as_ref().map(|o| sihks(&o.spec, &params));
    if let Some(od) = &od {
        write_npy_f32(
            &a.out.join("compare_descriptors.npy"),
            &od.values,
            &[od.len(), od.dim],
        )?;
        write_npy_f64(
            &a.out.join("compare_area.npy"),
            &od.vertex_area,
            &[od.len()],
        )?;
        compare_diff = Some(d.mean_relative_difference(od));
    }

    let verts = match &a.vertices {
        Some(v) => {
            if let Some(&bad) = v.iter().find(|&&x| x as usize >= d.len()) {
                bail!(
                    "--vertices: vertex {bad} is out of range (mesh has {} vertices)",
                    d.len()
                );
            }
            v.clone()
        }
        None => default_vertices(&d),
    };
    let plot_bins = (a.first_bin + a.bins + 6).max(12);
    let curves = hks_curves(&main.spec, &params, &verts, plot_bins);
    let other_curves = other
        .as_ref()
        .map(|o| hks_curves(&o.spec, &params, &verts, plot_bins));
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
        &curves,
        other_curves.as_deref(),
        &params,
        if a.vertices.is_some() {
            &[]
        } else {
            &["min SI-HKS₁", "median", "max"]
        },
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

/// Three HKS times inside the band: short, middle and long diffusion.
fn hks_times(s: &ShapeSpectrum) -> Vec<f64> {
    let (lo, hi) = band(s);
    if !(lo.is_finite() && hi.is_finite()) {
        return vec![1e-3, 1e-2, 1e-1];
    }
    [0.3, 0.55, 0.8]
        .iter()
        .map(|f| 2f64.powf(lo + f * (hi - lo)))
        .collect()
}

/// Vertices of minimum, median and maximum first descriptor component (valid ones only).
fn default_vertices(d: &Descriptors) -> Vec<u32> {
    let mut ids: Vec<u32> = (0..d.len() as u32)
        .filter(|&v| d.valid[v as usize])
        .collect();
    if ids.is_empty() {
        return vec![0, 0, 0];
    }
    ids.sort_by(|&a, &b| {
        d.row(a as usize)[0]
            .total_cmp(&d.row(b as usize)[0])
            .then(a.cmp(&b))
    });
    vec![ids[0], ids[ids.len() / 2], ids[ids.len() - 1]]
}

/// Three columns of `d` as RGB, each scaled between its 2nd and 98th percentile over the
/// valid vertices (robust to the few extreme vertices at tips); `log` for HKS, whose values
/// span decades. Invalid vertices are grey.
fn rgb(d: &Descriptors, log: bool) -> Vec<[u8; 3]> {
    let n = d.len();
    let mut out = vec![[128u8; 3]; n];
    for c in 0..3.min(d.dim) {
        let val = |v: usize| {
            let x = d.row(v)[c] as f64;
            if log {
                x.max(1e-300).ln()
            } else {
                x
            }
        };
        let mut xs: Vec<f64> = (0..n).filter(|&v| d.valid[v]).map(val).collect();
        if xs.is_empty() {
            continue;
        }
        xs.sort_by(f64::total_cmp);
        let q = |p: f64| xs[((xs.len() - 1) as f64 * p).round() as usize];
        let (lo, hi) = (q(0.02), q(0.98));
        let span = if hi > lo { hi - lo } else { 1.0 };
        for (v, o) in out.iter_mut().enumerate() {
            if d.valid[v] {
                o[c] = (((val(v) - lo) / span).clamp(0.0, 1.0) * 255.0).round() as u8;
            }
        }
    }
    out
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

/// A `.npy` file (format 1.0, little-endian, C order) that `numpy.load` reads.
fn write_npy(path: &Path, descr: &str, shape: &[usize], data: &[u8]) -> anyhow::Result<()> {
    let shape_txt = match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|s| s.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let mut header =
        format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape_txt}, }}");
    // magic (6) + version (2) + header length (2) + header, padded to 64 with a newline.
    let total = 10 + header.len() + 1;
    header.push_str(&" ".repeat((64 - total % 64) % 64));
    header.push('\n');
    let mut buf = Vec::with_capacity(10 + header.len() + data.len());
    buf.extend_from_slice(b"\x93NUMPY\x01\x00");
    buf.extend_from_slice(&(header.len() as u16).to_le_bytes());
    buf.extend_from_slice(header.as_bytes());
    buf.extend_from_slice(data);
    std::fs::write(path, buf).with_context(|| format!("writing {}", path.display()))
}

fn write_npy_f32(path: &Path, v: &[f32], shape: &[usize]) -> anyhow::Result<()> {
    let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
    write_npy(path, "<f4", shape, &bytes)
}

fn write_npy_f64(path: &Path, v: &[f64], shape: &[usize]) -> anyhow::Result<()> {
    let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
    write_npy(path, "<f8", shape, &bytes)
}

const COLORS: [RGBColor; 3] = [
    RGBColor(0x1f, 0x77, 0xb4),
    RGBColor(0xd6, 0x27, 0x28),
    RGBColor(0x2c, 0xa0, 0x2c),
];

fn bounds(it: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in it.filter(|x| x.is_finite()) {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi <= lo {
        return (lo - 0.5, hi + 0.5);
    }
    (lo, hi)
}

/// The three-panel signature plot.
fn plot_signatures(
    path: &Path,
    title: &str,
    main: &[VertexCurves],
    other: Option<&[VertexCurves]>,
    p: &SiHksParams,
    roles: &[&str],
) -> anyhow::Result<()> {
    let err = |e: &dyn std::fmt::Display| anyhow::anyhow!("drawing {}: {e}", path.display());
    let root = SVGBackend::new(path, (1650, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (top, body) = root.split_vertically(50);
    top.titled(&format!("signatures: {title}"), ("sans-serif", 24))
        .map_err(|e| err(&e))?;
    let panels = body.split_evenly((1, 3));
    let all: Vec<&VertexCurves> = main.iter().chain(other.into_iter().flatten()).collect();
    let sets: Vec<(&[VertexCurves], bool)> = std::iter::once((main, false))
        .chain(other.map(|o| (o, true)))
        .collect();
    let style = |i: usize| ShapeStyle::from(&COLORS[i % 3]).stroke_width(2);

    // Panel 1: HKS vs t, log-log. Long-t plateau values (1/area) are shown; zeros are not.
    {
        let (t0, t1) = bounds(all.iter().flat_map(|c| c.times.iter().cloned()));
        let (h0, h1) = bounds(
            all.iter()
                .flat_map(|c| c.hks.iter().cloned())
                .filter(|&h| h > 0.0),
        );
        let mut ch = ChartBuilder::on(&panels[0])
            .caption("HKS h(x, t)", ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d((t0..t1).log_scale(), (h0 / 1.5..h1 * 1.5).log_scale())
            .map_err(|e| err(&e))?;
        ch.configure_mesh()
            .x_desc("t (log)")
            .y_desc("h (log)")
            .x_labels(6)
            .x_label_formatter(&|x| format!("{x:.0e}"))
            .y_label_formatter(&|y| format!("{y:.0e}"))
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .light_line_style(RGBColor(0xf0, 0xf0, 0xf0))
            .x_max_light_lines(2)
            .y_max_light_lines(2)
            .draw()
            .map_err(|e| err(&e))?;
        for (set, dashed) in &sets {
            for (i, c) in set.iter().enumerate() {
                let pts: Vec<(f64, f64)> = c
                    .times
                    .iter()
                    .cloned()
                    .zip(c.hks.iter().cloned())
                    .filter(|&(_, h)| h > 0.0)
                    .collect();
                draw_series(&mut ch, pts, style(i), *dashed).map_err(|e| err(&e))?;
            }
        }
    }
    // Panel 2: log-derivative vs τ (the signal whose |DFT| is SI-HKS).
    {
        let off = |c: &VertexCurves| c.taus.len() - c.log_derivative.len();
        let (x0, x1) = bounds(all.iter().flat_map(|c| c.taus.iter().cloned()));
        let (y0, y1) = bounds(all.iter().flat_map(|c| c.log_derivative.iter().cloned()));
        let pad = 0.05 * (y1 - y0);
        let ylabel = match p.derivative {
            Derivative::Analytic => "d log h / dτ",
            Derivative::FiniteDifference => "Δ log h per step",
        };
        let mut ch = ChartBuilder::on(&panels[1])
            .caption("log-derivative along τ = log2 t", ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
            .map_err(|e| err(&e))?;
        ch.configure_mesh()
            .x_desc("τ")
            .y_desc(ylabel)
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .light_line_style(RGBColor(0xf0, 0xf0, 0xf0))
            .x_max_light_lines(2)
            .y_max_light_lines(2)
            .draw()
            .map_err(|e| err(&e))?;
        for (set, dashed) in &sets {
            for (i, c) in set.iter().enumerate() {
                let o = off(c);
                let pts: Vec<(f64, f64)> = c
                    .log_derivative
                    .iter()
                    .enumerate()
                    .map(|(j, &s)| (c.taus[j + o], s))
                    .collect();
                draw_series(&mut ch, pts, style(i), *dashed).map_err(|e| err(&e))?;
            }
        }
    }
    // Panel 3: |DFT| vs frequency; the kept bins shaded.
    {
        let nb = all.iter().map(|c| c.spectrum.len()).max().unwrap_or(1);
        let fmax = all
            .iter()
            .filter_map(|c| c.frequencies.last().cloned())
            .fold(0.0, f64::max)
            .max(1e-9);
        let df = fmax / (nb.max(2) - 1) as f64;
        let (_, y1) = bounds(all.iter().flat_map(|c| c.spectrum.iter().cloned()));
        let mut ch = ChartBuilder::on(&panels[2])
            .caption("|SI-HKS| (shaded: kept bins)", ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(-0.5 * df..fmax + 0.5 * df, 0.0..y1 * 1.08)
            .map_err(|e| err(&e))?;
        let lo = (p.first_bin as f64 - 0.5) * df;
        let hi = ((p.first_bin + p.bins) as f64 - 0.5) * df;
        ch.draw_series(std::iter::once(Rectangle::new(
            [(lo, 0.0), (hi, y1 * 1.08)],
            RGBColor(0xee, 0xee, 0xee).filled(),
        )))
        .map_err(|e| err(&e))?;
        ch.configure_mesh()
            .x_desc("frequency (cycles per unit τ)")
            .y_desc("|DFT|")
            .x_label_formatter(&|x| format!("{x:.2}"))
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .light_line_style(RGBColor(0xf0, 0xf0, 0xf0))
            .x_max_light_lines(2)
            .y_max_light_lines(2)
            .draw()
            .map_err(|e| err(&e))?;
        for (set, dashed) in &sets {
            for (i, c) in set.iter().enumerate() {
                let pts: Vec<(f64, f64)> = c
                    .frequencies
                    .iter()
                    .cloned()
                    .zip(c.spectrum.iter().cloned())
                    .collect();
                draw_series(&mut ch, pts.clone(), style(i), *dashed).map_err(|e| err(&e))?;
                let color = COLORS[i % 3];
                if *dashed {
                    ch.draw_series(
                        pts.iter()
                            .map(|&(x, y)| Circle::new((x, y), 4, color.stroke_width(1))),
                    )
                    .map_err(|e| err(&e))?;
                } else {
                    ch.draw_series(
                        pts.iter()
                            .map(|&(x, y)| Circle::new((x, y), 3, color.filled())),
                    )
                    .map_err(|e| err(&e))?
                    .label(match roles.get(i) {
                        Some(r) => format!("vertex {} ({r})", c.vertex),
                        None => format!("vertex {}", c.vertex),
                    })
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                    });
                }
            }
        }
        ch.configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .draw()
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

fn draw_series<DB: DrawingBackend, CT: plotters::coord::CoordTranslate<From = (f64, f64)>>(
    ch: &mut ChartContext<'_, DB, CT>,
    pts: Vec<(f64, f64)>,
    style: ShapeStyle,
    dashed: bool,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    if dashed {
        ch.draw_series(DashedLineSeries::new(pts, 8, 6, style))?;
    } else {
        ch.draw_series(LineSeries::new(pts, style))?;
    }
    Ok(())
}
