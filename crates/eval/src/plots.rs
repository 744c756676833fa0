//! SVG figures of a report (plotters' SVG backend: text is emitted as SVG `<text>`, so no
//! font library is needed): a grid of small line charts that share one legend.
//!
//! The report draws two kinds with [`draw`]: P/R curves (one panel per variant kind, one
//! curve per method) and mAP against strength (one panel per method, one curve per kind).
//! Curves with the same label have the same colour and dash in every panel.

use std::path::Path;

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// One line of a chart: its legend label and its points in data coordinates.
#[derive(Clone, Debug)]
pub struct Curve {
    /// Legend label; the same label gets the same style in every panel.
    pub label: String,
    /// Points (x, y); drawn in the given order, with a marker at each.
    pub points: Vec<(f64, f64)>,
}

/// One small chart of a figure.
#[derive(Clone, Debug)]
pub struct Panel {
    /// Caption above the chart.
    pub title: String,
    /// The lines to draw.
    pub curves: Vec<Curve>,
}

/// A figure: panels on a grid, one legend on the right.
#[derive(Clone, Debug)]
pub struct Figure {
    /// Title across the top.
    pub title: String,
    /// Label of every panel's x axis.
    pub x_label: String,
    /// Label of every panel's y axis.
    pub y_label: String,
    /// x range of every panel.
    pub x_range: (f64, f64),
    /// y range of every panel.
    pub y_range: (f64, f64),
    /// Label x ticks as integers (strengths) instead of decimals.
    pub integer_x: bool,
    /// Panels per row.
    pub columns: usize,
    /// The panels, row by row.
    pub panels: Vec<Panel>,
}

/// Why a figure could not be written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Drawing or writing the SVG failed.
    #[error("cannot draw {path}: {message}")]
    Draw {
        /// The file being written.
        path: String,
        /// What plotters said.
        message: String,
    },
}

const PANEL_W: u32 = 380;
const PANEL_H: u32 = 290;
const TITLE_H: u32 = 44;
const LEGEND_W: u32 = 200;

/// Colour-blind-friendly palette (Okabe–Ito plus Tableau), cycled with dashes after it.
const PALETTE: [RGBColor; 10] = [
    RGBColor(0, 114, 178),   // blue
    RGBColor(213, 94, 0),    // vermillion
    RGBColor(0, 158, 115),   // green
    RGBColor(204, 121, 167), // purple-pink
    RGBColor(230, 159, 0),   // orange
    RGBColor(86, 180, 233),  // sky blue
    RGBColor(120, 120, 120), // grey
    RGBColor(140, 86, 75),   // brown
    RGBColor(148, 103, 189), // violet
    RGBColor(188, 189, 34),  // olive
];

/// Line width and marker radius of the `i`-th label: the first wider than the rest.
fn widths(i: usize) -> (u32, u32) {
    if i == 0 {
        (4, 4)
    } else {
        (2, 3)
    }
}

fn style_of(i: usize) -> (RGBColor, bool) {
    (PALETTE[i % PALETTE.len()], (i / PALETTE.len()) % 2 == 1)
}

/// Writes `fig` as an SVG file at `path`.
pub fn draw(path: &Path, fig: &Figure) -> Result<(), PlotError> {
    let err = |e: String| PlotError::Draw {
        path: path.display().to_string(),
        message: e,
    };
    draw_inner(path, fig).map_err(|e| err(e.to_string()))
}

fn draw_inner(path: &Path, fig: &Figure) -> Result<(), Box<dyn std::error::Error>> {
    let mut labels: Vec<String> = Vec::new();
    for p in &fig.panels {
        for c in &p.curves {
            if !labels.contains(&c.label) {
                labels.push(c.label.clone());
            }
        }
    }
    let columns = fig.columns.max(1).min(fig.panels.len().max(1));
    let rows = fig.panels.len().div_ceil(columns).max(1);
    let legend_h = 40 + 22 * labels.len() as u32;
    let height = TITLE_H + (rows as u32 * PANEL_H).max(legend_h);
    let width = columns as u32 * PANEL_W + LEGEND_W;

    let root = SVGBackend::new(path, (width, height)).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, body) = root.split_vertically(TITLE_H);
    top.draw(&Text::new(
        fig.title.clone(),
        (width as i32 / 2, TITLE_H as i32 / 2),
        ("sans-serif", 22)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Center)),
    ))?;
    let (grid, legend) = body.split_horizontally(columns as u32 * PANEL_W);
    let cells = grid
        .margin(0, 0, 0, 0)
        .split_evenly((rows, columns))
        .into_iter();

    for (panel, area) in fig.panels.iter().zip(cells) {
        let mut chart = ChartBuilder::on(&area)
            .caption(&panel.title, ("sans-serif", 17))
            .margin(10)
            .x_label_area_size(38)
            .y_label_area_size(48)
            .build_cartesian_2d(fig.x_range.0..fig.x_range.1, fig.y_range.0..fig.y_range.1)?;
        let integer_x = fig.integer_x;
        let x_ticks = if integer_x {
            (fig.x_range.1 - fig.x_range.0).round() as usize + 1
        } else {
            6
        };
        chart
            .configure_mesh()
            .x_desc(&fig.x_label)
            .y_desc(&fig.y_label)
            .x_labels(x_ticks)
            .y_labels(6)
            .x_label_formatter(&|x| {
                if integer_x {
                    format!("{}", x.round() as i64)
                } else {
                    format!("{x:.1}")
                }
            })
            .y_label_formatter(&|y| format!("{y:.1}"))
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 14))
            .max_light_lines(4)
            .light_line_style(RGBColor(240, 240, 240))
            .bold_line_style(RGBColor(210, 210, 210))
            .draw()?;
        for c in &panel.curves {
            let i = labels.iter().position(|l| l == &c.label).unwrap_or(0);
            let (colour, dashed) = style_of(i);
            // The first curve is drawn widest, so a later one lying on top of it (equal
            // values) leaves it visible as a border.
            let (width, dot) = widths(i);
            let line = colour.stroke_width(width);
            if dashed {
                chart.draw_series(DashedLineSeries::new(c.points.iter().copied(), 8, 5, line))?;
            } else {
                chart.draw_series(LineSeries::new(c.points.iter().copied(), line))?;
            }
            chart.draw_series(
                c.points
                    .iter()
                    .map(|&p| Circle::new(p, dot, colour.filled())),
            )?;
        }
    }

    // The shared legend, on the right.
    let font = ("sans-serif", 14).into_font().color(&BLACK);
    for (i, label) in labels.iter().enumerate() {
        let y = 40 + 22 * i as i32;
        let (colour, dashed) = style_of(i);
        let (width, dot) = widths(i);
        let line = colour.stroke_width(width);
        if dashed {
            legend.draw(&PathElement::new(vec![(12, y), (22, y)], line))?;
            legend.draw(&PathElement::new(vec![(28, y), (38, y)], line))?;
        } else {
            legend.draw(&PathElement::new(vec![(12, y), (38, y)], line))?;
        }
        legend.draw(&Circle::new((25, y), dot, colour.filled()))?;
        legend.draw(&Text::new(
            label.clone(),
            (46, y),
            font.clone().pos(Pos::new(HPos::Left, VPos::Center)),
        ))?;
    }
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_an_svg_with_titles_and_legend() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("f.svg");
        let fig = Figure {
            title: "P/R by kind".into(),
            x_label: "recall".into(),
            y_label: "precision".into(),
            x_range: (0.0, 1.0),
            y_range: (0.0, 1.0),
            integer_x: false,
            columns: 2,
            panels: (0..3)
                .map(|k| Panel {
                    title: format!("kind{k}"),
                    curves: (0..12)
                        .map(|c| Curve {
                            label: format!("method{c}"),
                            points: vec![(0.05, 1.0), (1.0, 0.1 * c as f64 / 12.0)],
                        })
                        .collect(),
                })
                .collect(),
        };
        draw(&path, &fig).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.starts_with("<svg"));
        for want in ["P/R by kind", "kind2", "method11", "recall", "precision"] {
            assert!(svg.contains(want), "missing {want}");
        }
    }
}
