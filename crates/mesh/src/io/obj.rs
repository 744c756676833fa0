//! OBJ reader: faces through `tobj` (`triangulate: true, single_index: false`; points and
//! lines ignored), positions from our own pass over the `v` lines.
//!
//! Why two passes: tobj gives every `o`/`g` group (and `usemtl` change) its own model with
//! its own copy of the positions it uses, renumbered in order of first use. To get one
//! mesh in the file's vertex order (vertex i of the file is vertex i of the mesh, which
//! the shared pose meshes rely on), we read the `v` lines ourselves, map every tobj
//! position back to the first file vertex with the same bit pattern, and so weld across
//! groups. Our pass also gives line numbers for bad coordinates; when tobj refuses the
//! file, a diagnostic pass over the `f` lines finds the line to blame.

use std::borrow::Cow;

use super::text::{bits, parse_i64, parse_xyz, show, tokens, BitsMap, Lines};
use super::RawRead;
use crate::error::{Location, MeshError, Problem};
use crate::TriMesh;

/// Reads an OBJ file from bytes.
pub(crate) fn read(data: &[u8]) -> Result<RawRead, MeshError> {
    let mut positions: Vec<[f64; 3]> = Vec::with_capacity(data.len() / 40);
    let mut face_lines = 0usize;
    // Byte offsets of the lines commented out before tobj sees the file: `l` (polyline)
    // lines, which tobj reads as triangles even with `ignore_lines`, and `vt`/`vn` lines,
    // which heatseek does not use and whose face indices tobj checks with an `index * 2`
    // that overflows on a far negative one (a panic with overflow checks on: fuzz finding,
    // `f 1/-11/1` after one `vt`); without them tobj skips those indices.
    let mut polylines: Vec<usize> = Vec::new();
    for (n, line) in Lines::new(data) {
        let line = line.trim_ascii_start();
        match line {
            [b'v', w, rest @ ..] if w.is_ascii_whitespace() => {
                let mut t = tokens(rest);
                let p = parse_xyz(&mut t, n, "'v' line")?;
                positions.push(p);
            }
            [b'f', w, ..] if w.is_ascii_whitespace() => face_lines += 1,
            [b'l', w, ..] | [b'v', b't' | b'n', w, ..] if w.is_ascii_whitespace() => {
                polylines.push(line_start(data, line))
            }
            _ => {}
        }
    }
    if positions.is_empty() && face_lines == 0 {
        let blank = Lines::new(data).all(|(_, l)| super::text::strip_comment(l).is_empty());
        let problem = if blank {
            Problem::Empty
        } else {
            Problem::NoFaces
        };
        return Err(MeshError::at(Location::File, problem));
    }
    if face_lines == 0 {
        // Only `v` lines: a point cloud (`load` refuses it as "no faces").
        return Ok(RawRead {
            mesh: TriMesh::new(positions, Vec::new()),
            point_cloud: true,
            ..Default::default()
        });
    }

    let blanked: Cow<'_, [u8]> = if polylines.is_empty() {
        Cow::Borrowed(data)
    } else {
        let mut bytes = data.to_vec();
        for &o in &polylines {
            bytes[o] = b'#';
        }
        Cow::Owned(bytes)
    };
    // tobj reads lines as UTF-8; a stray Latin-1 byte in a comment must not refuse the file.
    let text: Cow<'_, str> = String::from_utf8_lossy(&blanked);
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ignore_points: true,
        ignore_lines: true,
    };
    let mut cursor = std::io::Cursor::new(text.as_bytes());
    let models =
        match tobj::load_obj_buf(&mut cursor, &opts, |_| Err(tobj::LoadError::OpenFileFailed)) {
            Ok((models, _materials)) => models,
            Err(e) => return Err(diagnose(data, &e)),
        };

    let mut first: BitsMap = BitsMap::default();
    first.reserve(positions.len());
    for (i, &p) in positions.iter().enumerate() {
        first.entry(bits(p)).or_insert(i as u32);
    }
    let mut faces = Vec::new();
    let mut local = Vec::new();
    for m in &models {
        let mesh = &m.mesh;
        local.clear();
        for (j, p) in mesh.positions.chunks_exact(3).enumerate() {
            let Some(&g) = first.get(&bits([p[0], p[1], p[2]])) else {
                return Err(MeshError::element(
                    "vertex",
                    j,
                    Problem::Syntax(format!(
                        "group '{}': a face position matches no 'v' line",
                        show(m.name.as_bytes())
                    )),
                ));
            };
            local.push(g);
        }
        for t in mesh.indices.chunks_exact(3) {
            let mut f = [0u32; 3];
            for (c, &i) in f.iter_mut().zip(t) {
                *c = *local.get(i as usize).ok_or_else(|| {
                    MeshError::at(
                        Location::File,
                        Problem::Syntax("tobj index out of its model".into()),
                    )
                })?;
            }
            faces.push(f);
        }
    }
    // File vertices that repeat an earlier position: faces now use the earlier one, and
    // the repeat is removed later as unreferenced.
    let read = RawRead {
        welded_vertices: positions.len() - first.len(),
        mesh: TriMesh::new(positions, faces),
        ..Default::default()
    };
    Ok(read)
}

/// Byte offset of `line` (a sub-slice of `data`) in `data`.
fn line_start(data: &[u8], line: &[u8]) -> usize {
    line.as_ptr() as usize - data.as_ptr() as usize
}

/// Finds the `f` line tobj refused; falls back to tobj's own message.
fn diagnose(data: &[u8], e: &tobj::LoadError) -> MeshError {
    let mut nv = 0i64;
    for (n, line) in Lines::new(data) {
        let line = line.trim_ascii_start();
        match line {
            [b'v', w, ..] if w.is_ascii_whitespace() => nv += 1,
            [b'f', w, rest @ ..] if w.is_ascii_whitespace() => {
                for tok in tokens(rest) {
                    let head = tok.split(|&b| b == b'/').next().unwrap_or_default();
                    let Some(i) = parse_i64(head) else {
                        return MeshError::syntax_line(
                            n,
                            format!("bad face vertex '{}'", show(tok)),
                        );
                    };
                    let resolved = if i < 0 { nv + i } else { i - 1 };
                    if i == 0 || resolved < 0 || resolved >= nv {
                        return MeshError::line(
                            n,
                            Problem::IndexOutOfRange {
                                index: i,
                                vertices: nv as usize,
                            },
                        );
                    }
                }
            }
            _ => {}
        }
    }
    MeshError::at(Location::File, Problem::Syntax(format!("OBJ: {e}")))
}
