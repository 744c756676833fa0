//! Pictures of descriptors a person can check: per-vertex colours, the vertices and HKS
//! times worth plotting, and the three-panel signature plot (HKS vs t, log-derivative vs τ,
//! |SI-HKS| vs frequency) as SVG.
//!
//! It lives here, not in the CLI, because every choice in it is about the descriptor —
//! which percentiles make a readable colour scale, which HKS times fall inside the
//! informative band, which DFT bins are kept — and the CLI is kept thin: `heatseek
//! describe` parses flags, calls these functions and writes the files.

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use crate::{band, hks_curves, Derivative, Descriptors, ShapeSpectrum, SiHksParams, VertexCurves};

/// Legend roles of the vertices [`default_vertices`] picks, in its order.
pub const DEFAULT_VERTEX_ROLES: [&str; 3] = ["min SI-HKS₁", "median", "max"];

/// Why a picture could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PictureError {
    /// A requested vertex id is not a vertex of the mesh.
    #[error("vertex {vertex} is out of range (mesh has {vertices} vertices)")]
    VertexOutOfRange {
        /// The requested id.
        vertex: u32,
        /// The mesh's vertex count.
        vertices: usize,
    },
    /// The SVG file could not be drawn or written.
    #[error("drawing {}: {message}", path.display())]
    Plot {
        /// The SVG file being drawn.
        path: PathBuf,
        /// What the plotting backend reported.
        message: String,
    },
}

/// The vertices to plot and their legend roles: `requested` as given (no roles) after
/// checking every id is a vertex of `d`, or else [`default_vertices`] with
/// [`DEFAULT_VERTEX_ROLES`].
pub fn plot_vertices(
    d: &Descriptors,
    requested: Option<&[u32]>,
) -> Result<(Vec<u32>, &'static [&'static str]), PictureError> {
    match requested {
        Some(v) => match v.iter().find(|&&x| x as usize >= d.len()) {
            Some(&vertex) => Err(PictureError::VertexOutOfRange {
                vertex,
                vertices: d.len(),
            }),
            None => Ok((v.to_vec(), &[])),
        },
        None => Ok((default_vertices(d), &DEFAULT_VERTEX_ROLES)),
    }
}

/// Three HKS times inside the informative band of `s`: short, middle and long diffusion
/// (30 %, 55 % and 80 % of the way through the band in τ = log2 t). Falls back to
/// 1e-3, 1e-2, 1e-1 when the band is not finite.
pub fn hks_times(s: &ShapeSpectrum) -> Vec<f64> {
    let (lo, hi) = band(s);
    if !(lo.is_finite() && hi.is_finite()) {
        return vec![1e-3, 1e-2, 1e-1];
    }
    [0.3, 0.55, 0.8]
        .iter()
        .map(|f| 2f64.powf(lo + f * (hi - lo)))
        .collect()
}

/// Vertices of minimum, median and maximum first descriptor component (valid ones only,
/// ties broken by vertex id); `[0, 0, 0]` when no vertex is valid.
pub fn default_vertices(d: &Descriptors) -> Vec<u32> {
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

/// The first three columns of `d` as RGB, each scaled linearly between its 2nd and 98th
/// percentile over the valid vertices (robust to the few extreme vertices at tips) and
/// clamped; `log` scales ln(x) instead, for HKS, whose values span decades. A constant
/// column maps to 0; invalid vertices are grey (128), as are channels beyond `d.dim`.
pub fn percentile_colors(d: &Descriptors, log: bool) -> Vec<[u8; 3]> {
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

/// Every descriptor column as a named per-vertex property (`sihks{first_bin + j}`), for a
/// PLY file.
pub fn named_columns(d: &Descriptors, first_bin: usize) -> Vec<(String, Vec<f32>)> {
    (0..d.dim)
        .map(|j| {
            (
                format!("sihks{}", first_bin + j),
                (0..d.len()).map(|v| d.row(v)[j]).collect(),
            )
        })
        .collect()
}

/// The curves [`plot_signatures`] draws for `vertices`: HKS, log-derivative and the |DFT|
/// up to at least 12 bins (six past the last kept bin), so the kept bins sit inside the plot.
fn signature_curves(
    s: &ShapeSpectrum,
    params: &SiHksParams,
    vertices: &[u32],
) -> Vec<VertexCurves> {
    let plot_bins = (params.first_bin + params.bins + 6).max(12);
    hks_curves(s, params, vertices, plot_bins)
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

/// Draws the three-panel signature plot to the SVG file `path` (1650 × 560): HKS vs t
/// (log-log), the log-derivative vs τ, and |SI-HKS| vs frequency with the kept bins shaded.
/// The curves are those of `vertices` on `main`'s spectrum and, drawn dashed, on `other`'s
/// (a second shape with the same vertices); `roles` label the legend entries
/// (`vertex 12 (median)`), in order, and may be shorter than `vertices`.
pub fn plot_signatures(
    path: &Path,
    title: &str,
    main: &ShapeSpectrum,
    other: Option<&ShapeSpectrum>,
    p: &SiHksParams,
    vertices: &[u32],
    roles: &[&str],
) -> Result<(), PictureError> {
    let err = |e: &dyn std::fmt::Display| PictureError::Plot {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let main_curves = signature_curves(main, p, vertices);
    let other_curves = other.map(|o| signature_curves(o, p, vertices));
    let (main, other) = (main_curves.as_slice(), other_curves.as_deref());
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

#[cfg(test)]
mod tests {
    use super::*;

    /// `n` vertices with the given columns (row v = cols[..][v]) and validity.
    fn descriptors(cols: &[Vec<f32>], valid: Vec<bool>) -> Descriptors {
        let n = valid.len();
        let dim = cols.len();
        let values = (0..n)
            .flat_map(|v| cols.iter().map(move |c| c[v]))
            .collect();
        Descriptors {
            dim,
            values,
            vertex_area: vec![1.0; n],
            component: vec![0; n],
            valid,
        }
    }

    #[test]
    fn percentiles_map_to_0_and_255_and_constants_do_not_blow_up() {
        // Column 0: 0..=100 in a scrambled order, plus one invalid outlier that must not
        // move the scale. Over 101 valid values the 2nd/98th percentiles are 2 and 98.
        let mut c0: Vec<f32> = (0..=100).map(|i| ((i * 37) % 101) as f32).collect();
        c0.push(1e6);
        let n = c0.len();
        let c1 = vec![3.5f32; n]; // constant
        let c2 = vec![0.0f32; n]; // constant zero (ln would be -inf without the floor)
        let mut valid = vec![true; n];
        valid[n - 1] = false;
        let d = descriptors(&[c0.clone(), c1, c2.clone()], valid.clone());
        let rgb = percentile_colors(&d, false);
        let at = |x: f32| rgb[c0.iter().position(|&y| y == x).unwrap()][0];
        assert_eq!(at(2.0), 0);
        assert_eq!(at(0.0), 0);
        assert!(at(3.0) > 0);
        assert_eq!(at(98.0), 255);
        assert_eq!(at(100.0), 255);
        assert!(at(97.0) < 255);
        assert_eq!(at(50.0), 128); // (50 − 2) / 96 · 255 = 127.5
        assert!(rgb[..n - 1].iter().all(|c| c[1] == 0 && c[2] == 0));
        assert_eq!(rgb[n - 1], [128; 3], "invalid vertex is grey");

        // Log scale on a constant-zero column: no NaN casts, every value 0.
        let log = percentile_colors(&descriptors(&[c2], valid), true);
        assert!(log[..n - 1].iter().all(|c| c[0] == 0));
        assert_eq!(log[0][1], 128, "channels past dim stay grey");
    }

    #[test]
    fn default_vertices_are_min_median_max_of_valid_ones() {
        let c0 = vec![5.0, -1.0, 9.0, 2.0, -7.0];
        let d = descriptors(&[c0], vec![true, true, true, true, false]);
        // Valid, sorted: 1 (−1), 3 (2), 0 (5), 2 (9); the median is the upper middle (index 4 / 2).
        assert_eq!(default_vertices(&d), vec![1, 0, 2]);
        let (v, roles) = plot_vertices(&d, None).unwrap();
        assert_eq!((v, roles.len()), (vec![1, 0, 2], 3));
        assert_eq!(
            plot_vertices(&d, Some(&[4, 0, 1])).unwrap().0,
            vec![4, 0, 1]
        );
        assert!(matches!(
            plot_vertices(&d, Some(&[0, 5, 1])),
            Err(PictureError::VertexOutOfRange {
                vertex: 5,
                vertices: 5
            })
        ));
    }
}
