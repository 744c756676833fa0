//! Converts shared pose meshes (OBJ) to the binary PLY fixtures in `tests/data/poses/`,
//! and proves each conversion exact. Run by `tests/data/make_fixtures.sh`.
//!
//! ```text
//! cargo run --release --example make_fixtures -- SHARED_DATA OUT_DIR
//! ```
//!
//! For every pose it checks, and refuses to write otherwise, that
//! * our OBJ reader took the file as it is (no welded vertices, no polygons, no short
//!   faces), so the PLY holds the file's vertex list and triangles in the file's order;
//! * the PLY read back gives the same positions, bit for bit, and the same faces;
//! * those positions are also the `v` lines parsed by `str::parse::<f64>` (what the
//!   spectral reference test and the Python reference read).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use heatseek_mesh::io::{read_raw, write, Format};

/// The poses bundled per class: the reference pose and two others.
const POSES: [&str; 3] = ["reference", "01", "02"];
const CLASSES: [&str; 3] = ["cat", "horse", "lion"];

fn main() -> ExitCode {
    let args: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    let [shared, out] = args.as_slice() else {
        eprintln!("usage: make_fixtures SHARED_DATA OUT_DIR");
        return ExitCode::from(2);
    };
    for class in CLASSES {
        for pose in POSES {
            let name = format!("{class}-{pose}");
            let src = shared.join(format!("poses/{class}/{name}.obj"));
            let dst = out.join(format!("poses/{class}/{name}.ply"));
            match convert(&src, &dst) {
                Ok(summary) => println!("{}: {summary}", dst.display()),
                Err(e) => {
                    eprintln!("error: {}: {e}", src.display());
                    return ExitCode::FAILURE;
                }
            }
        }
    }
    ExitCode::SUCCESS
}

fn convert(src: &Path, dst: &Path) -> Result<String, String> {
    let data = std::fs::read(src).map_err(|e| format!("cannot read: {e}"))?;
    let raw = read_raw(&data, Format::Obj).map_err(|e| e.to_string())?;
    if raw.welded_vertices + raw.polygons_triangulated + raw.short_faces_dropped > 0 {
        return Err(format!(
            "not a plain triangle list: {} welded vertices, {} polygons, {} short faces",
            raw.welded_vertices, raw.polygons_triangulated, raw.short_faces_dropped
        ));
    }
    let mesh = raw.mesh;
    let text = std::str::from_utf8(&data).map_err(|e| format!("not UTF-8: {e}"))?;
    let v_lines = v_lines(text)?;
    if !same_bits(&mesh.positions, &v_lines) {
        return Err("the OBJ reader's positions differ from the 'v' lines".into());
    }

    if let Some(dir) = dst.parent() {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    write(dst, &mesh, Format::Ply).map_err(|e| format!("{}: {e}", dst.display()))?;
    let back_bytes = std::fs::read(dst).map_err(|e| format!("{}: {e}", dst.display()))?;
    let back = read_raw(&back_bytes, Format::Ply).map_err(|e| e.to_string())?;
    if !same_bits(&back.mesh.positions, &mesh.positions) || back.mesh.faces != mesh.faces {
        return Err(format!("{} does not read back bit-exactly", dst.display()));
    }
    Ok(format!(
        "{} vertices, {} faces, {} bytes, positions and faces bit-exact",
        mesh.vertex_count(),
        mesh.face_count(),
        back_bytes.len()
    ))
}

/// The `v` lines' coordinates, parsed independently of the mesh reader.
fn v_lines(text: &str) -> Result<Vec<[f64; 3]>, String> {
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let Some(rest) = line.strip_prefix("v ") else {
            continue;
        };
        let xyz: Vec<f64> = rest
            .split_whitespace()
            .map(|t| t.parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| format!("line {}: {e}", n + 1))?;
        let [x, y, z] = xyz[..] else {
            return Err(format!("line {}: expected 3 coordinates", n + 1));
        };
        out.push([x, y, z]);
    }
    Ok(out)
}

fn same_bits(a: &[[f64; 3]], b: &[[f64; 3]]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(p, q)| (0..3).all(|i| p[i].to_bits() == q[i].to_bits()))
}
