//! `heatseek inspect`: load mesh files and print what was read, repaired and measured.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use heatseek_mesh::{load_shape, MeshError, MeshReport, Shape};

/// Arguments of `heatseek inspect`.
#[derive(clap::Args)]
#[command(after_help = "\
Each file is loaded as `heatseek index` would load it: read by extension (.obj, .off,
.ply, .stl, .xyz; anything else is sniffed by content), validated and repaired. A file
without faces (.xyz, vertex-only PLY, OBJ with only `v` lines) is a point cloud: its
points, merged near-duplicates and bounding box are shown. The report
gives vertex/face/edge counts, boundary edges and loops, non-manifold edges and vertices,
connected components, Euler characteristic, area, bounding box, and every repair made
(degenerate and duplicate faces dropped, unreferenced vertices removed, STL corners welded).

A broken file prints its error (file, line or element, what is wrong) and the remaining
files are still inspected.

Exit status: 0 when every file loaded, 1 when any failed.

Examples:
  heatseek inspect ../shared/data/poses/cat/*.obj
  heatseek inspect --json scan.ply part.stl > reports.jsonl")]
pub struct Args {
    /// Mesh files to inspect.
    #[arg(required = true, value_name = "FILE")]
    pub files: Vec<PathBuf>,
    /// Print one JSON object per file, one per line (JSON Lines), instead of tables.
    /// Loaded files: {"path", "ok": true, "report": {...}}; broken ones:
    /// {"path", "ok": false, "error": {"kind", "location", "message"}}.
    #[arg(long)]
    pub json: bool,
}

/// Runs `heatseek inspect`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let mut failed = 0usize;
    let mut tables = 0usize;
    for path in &args.files {
        let result = load_shape(path);
        if args.json {
            let v = match &result {
                Ok((shape, report)) => serde_json::json!({
                    "path": path.display().to_string(),
                    "ok": true,
                    "kind": shape.kind(),
                    "report": report,
                }),
                Err(e) => serde_json::json!({
                    "path": path.display().to_string(),
                    "ok": false,
                    "error": error_json(e),
                }),
            };
            writeln!(out, "{v}")?;
        } else {
            match &result {
                Ok((shape, report)) => {
                    if tables > 0 {
                        writeln!(out)?;
                    }
                    tables += 1;
                    match shape {
                        Shape::Mesh(_) => write_table(&mut out, report)?,
                        Shape::Cloud(_) => write_cloud_table(&mut out, report)?,
                    }
                }
                Err(e) => {
                    out.flush()?;
                    eprintln!("error: {e}");
                }
            }
        }
        if result.is_err() {
            failed += 1;
        }
    }
    if failed > 0 && !args.json && args.files.len() > 1 {
        out.flush()?;
        eprintln!("{failed} of {} files failed", args.files.len());
    }
    out.flush()?;
    Ok(if failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

fn error_json(e: &MeshError) -> serde_json::Value {
    serde_json::json!({
        "kind": e.kind(),
        "location": e.location(),
        "message": e.to_string(),
    })
}

/// Plain decimals for everyday magnitudes, scientific notation otherwise.
fn num(x: f64) -> String {
    if x == 0.0 || (1e-3..1e6).contains(&x.abs()) {
        format!("{x:.6}")
    } else {
        format!("{x:.6e}")
    }
}

fn yes_no(b: bool) -> &'static str {
    if b {
        "yes"
    } else {
        "no"
    }
}

/// A point cloud has points, merged duplicates and a bounding box; nothing else is measured
/// before its Laplacian is built.
fn write_cloud_table(out: &mut impl Write, r: &MeshReport) -> std::io::Result<()> {
    let f = &r.facts;
    let fmt3 = |v: [f64; 3]| format!("[{:.6}, {:.6}, {:.6}]", v[0], v[1], v[2]);
    let format = r.format.map(|f| f.to_string()).unwrap_or_default();
    writeln!(
        out,
        "{} ({format}, point cloud)",
        r.path.as_deref().unwrap_or("?")
    )?;
    let rows: Vec<(&str, String)> = vec![
        ("points", f.vertices.to_string()),
        ("points in the file", r.input_vertices.to_string()),
        (
            "near-duplicates merged",
            r.repairs.near_vertices_welded.to_string(),
        ),
        ("bounding box min", fmt3(f.bbox_min)),
        ("bounding box max", fmt3(f.bbox_max)),
        ("bounding box diagonal", num(f.bbox_diagonal)),
    ];
    for (k, v) in rows {
        writeln!(out, "  {k:<30} {v}")?;
    }
    Ok(())
}

fn write_table(out: &mut impl Write, r: &MeshReport) -> std::io::Result<()> {
    let f = &r.facts;
    let p = &r.repairs;
    let fmt3 = |v: [f64; 3]| format!("[{:.6}, {:.6}, {:.6}]", v[0], v[1], v[2]);
    let format = r.format.map(|f| f.to_string()).unwrap_or_default();
    writeln!(out, "{} ({format})", r.path.as_deref().unwrap_or("?"))?;
    let rows: Vec<(&str, String)> = vec![
        ("vertices", f.vertices.to_string()),
        ("faces", f.faces.to_string()),
        ("edges", f.edges.to_string()),
        ("components", f.components.to_string()),
        ("euler characteristic", f.euler_characteristic.to_string()),
        ("closed", yes_no(f.closed).to_string()),
        (
            "boundary edges",
            format!("{} ({} loops)", f.boundary_edges, f.boundary_loops),
        ),
        ("non-manifold edges", f.nonmanifold_edges.to_string()),
        ("non-manifold vertices", f.nonmanifold_vertices.to_string()),
        (
            "inconsistently oriented edges",
            f.inconsistently_oriented_edges.to_string(),
        ),
        ("total area", num(f.total_area)),
        (
            "face area min / max",
            format!("{:.3e} / {:.3e}", f.min_face_area, f.max_face_area),
        ),
        ("bbox min", fmt3(f.bbox_min)),
        ("bbox max", fmt3(f.bbox_max)),
        ("bbox diagonal", num(f.bbox_diagonal)),
    ];
    for (k, v) in &rows {
        writeln!(out, "  {k:<30} {v}")?;
    }
    if f.components > 1 {
        let mut sizes = f.component_vertices.clone();
        sizes.sort_unstable_by(|a, b| b.cmp(a));
        let shown: Vec<String> = sizes.iter().take(8).map(|s| s.to_string()).collect();
        let more = if sizes.len() > 8 { ", ..." } else { "" };
        writeln!(
            out,
            "  {:<30} {}{more}",
            "component vertices",
            shown.join(", ")
        )?;
    }
    let repairs = [
        (
            "repeated-index faces dropped",
            p.repeated_index_faces_dropped,
        ),
        ("zero-area faces dropped", p.zero_area_faces_dropped),
        ("short faces dropped", p.short_faces_dropped),
        ("duplicate faces dropped", p.duplicate_faces_dropped),
        (
            "unreferenced vertices removed",
            p.unreferenced_vertices_removed,
        ),
        ("vertices welded", p.welded_vertices),
        ("near vertices welded (1e-7 diag)", p.near_vertices_welded),
        ("polygons triangulated", p.polygons_triangulated),
    ];
    let done: Vec<_> = repairs.iter().filter(|r| r.1 > 0).collect();
    if done.is_empty() {
        writeln!(out, "  {:<30} none", "repairs")?;
    } else {
        writeln!(
            out,
            "  repairs (read {} vertices, {} faces):",
            r.input_vertices, r.input_faces
        )?;
        for (k, v) in done {
            writeln!(out, "    {k:<30} {v}")?;
        }
    }
    for w in &r.warnings {
        writeln!(out, "  warning: {w}")?;
    }
    Ok(())
}
