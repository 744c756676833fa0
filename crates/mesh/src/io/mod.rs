//! Reading and writing mesh files: OBJ, OFF, PLY, STL in; OBJ, OFF, PLY (ASCII or binary,
//! with vertex colours and float properties), binary STL out. Point clouds: PLY without a
//! face element (or with none in it), OBJ with only `v` lines, OFF with 0 faces, and `.xyz`
//! (whitespace-separated `x y z` per line, extra columns ignored, `#` comments) are read
//! as points ([`RawRead::point_cloud`]); [`write_points`] writes `.xyz` or vertex-only PLY.
//!
//! The readers return the mesh as the file has it (triangulated, indices and coordinates
//! checked, nothing else); [`crate::load`] adds validation and repair. Nothing here panics
//! on any input bytes.

use std::io::{self, Write};
use std::path::Path;

use crate::error::{Location, MeshError, Problem};
use crate::TriMesh;

mod obj;
mod off;
mod ply;
mod stl;
pub(crate) mod text;
mod xyz;

/// A mesh file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Format {
    /// Wavefront OBJ.
    Obj,
    /// Object File Format (Princeton / ModelNet).
    Off,
    /// Stanford polygon format (ASCII or binary).
    Ply,
    /// Stereolithography (ASCII or binary).
    Stl,
    /// A point cloud as text: `x y z` per line (more columns ignored), `#` comments.
    Xyz,
}

impl Format {
    /// The format a file extension names (case-insensitive), if any.
    pub fn from_extension(path: &Path) -> Option<Format> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        Some(match ext.as_str() {
            "obj" => Format::Obj,
            "off" => Format::Off,
            "ply" => Format::Ply,
            "stl" => Format::Stl,
            "xyz" => Format::Xyz,
            _ => return None,
        })
    }

    /// Guesses the format from the first bytes, for files without a known extension.
    pub fn sniff(data: &[u8]) -> Option<Format> {
        let head = &data[..data.len().min(4096)];
        let start = head.trim_ascii_start();
        if start.starts_with(b"ply") {
            return Some(Format::Ply);
        }
        if data.len() >= 84 {
            let n = u32::from_le_bytes([data[80], data[81], data[82], data[83]]) as u64;
            if 84 + 50 * n == data.len() as u64 {
                return Some(Format::Stl);
            }
        }
        if start.starts_with(b"solid") {
            return Some(Format::Stl);
        }
        for (_, line) in text::Lines::new(head) {
            let line = text::strip_comment(line);
            let Some(tok) = text::tokens(line).next() else {
                continue;
            };
            if tok.windows(3).any(|w| w == b"OFF") && tok.len() <= 12 {
                return Some(Format::Off);
            }
            if matches!(
                tok,
                b"v" | b"vn" | b"vt" | b"f" | b"o" | b"g" | b"mtllib" | b"usemtl" | b"s"
            ) {
                return Some(Format::Obj);
            }
            break;
        }
        None
    }

    /// The usual file extension.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Obj => "obj",
            Format::Off => "off",
            Format::Ply => "ply",
            Format::Stl => "stl",
            Format::Xyz => "xyz",
        }
    }
}

impl std::fmt::Display for Format {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.extension())
    }
}

/// A mesh as read, before repair, with what the reader already had to do to it.
#[derive(Clone, Debug, Default)]
pub struct RawRead {
    /// Triangles (polygons fan-triangulated), all indices in range, coordinates finite.
    pub mesh: TriMesh,
    /// Corners (STL) or file vertices (OBJ) that joined an earlier vertex at the same position.
    pub welded_vertices: usize,
    /// Polygons with more than three corners, fan-triangulated.
    pub polygons_triangulated: usize,
    /// Faces with fewer than three corners, dropped.
    pub short_faces_dropped: usize,
    /// Things worth telling that did not stop the read.
    pub warnings: Vec<String>,
    /// The file declares no faces at all (PLY without a face element or with 0 faces, OBJ
    /// without `f` lines, OFF with 0 faces, any `.xyz`): a point cloud, which
    /// [`crate::load_shape`] reads as one and [`crate::load`] refuses as "no faces".
    pub point_cloud: bool,
}

/// Fan-triangulates `poly` into `faces`, counting in `read`.
pub(crate) fn fan(poly: &[u32], faces: &mut Vec<[u32; 3]>, read: &mut RawRead) {
    if poly.len() < 3 {
        read.short_faces_dropped += 1;
        return;
    }
    if poly.len() > 3 {
        read.polygons_triangulated += 1;
    }
    for k in 1..poly.len() - 1 {
        faces.push([poly[0], poly[k], poly[k + 1]]);
    }
}

/// Reads `data` as `format`, with the reader's notes (see [`RawRead`]).
pub fn read_raw(data: &[u8], format: Format) -> Result<RawRead, MeshError> {
    match format {
        Format::Obj => obj::read(data),
        Format::Off => off::read(data),
        Format::Ply => ply::read(data),
        Format::Stl => stl::read(data),
        Format::Xyz => xyz::read(data),
    }
}

/// Reads `data` as `format` into a mesh as the file has it (no repair; see
/// [`crate::load_bytes`] for the cleaned mesh and its report).
pub fn read_bytes(data: &[u8], format: Format) -> Result<TriMesh, MeshError> {
    read_raw(data, format).map(|r| r.mesh)
}

/// The format of `path`: by extension, else by content.
pub fn detect(path: &Path, data: &[u8]) -> Result<Format, MeshError> {
    if let Some(f) = Format::from_extension(path) {
        return Ok(f);
    }
    if data.trim_ascii().is_empty() {
        return Err(MeshError::at(Location::File, Problem::Empty).with_path(path));
    }
    Format::sniff(data)
        .ok_or_else(|| MeshError::at(Location::File, Problem::UnknownFormat).with_path(path))
}

/// Extra per-vertex data for a PLY file: colours and named float properties (e.g. a
/// descriptor map to look at in MeshLab).
#[derive(Clone, Copy, Debug, Default)]
pub struct PlyExtras<'a> {
    /// Per-vertex RGB colour, written as `red`, `green`, `blue` (uchar).
    pub colors: Option<&'a [[u8; 3]]>,
    /// Per-vertex float properties `(name, values)`, written as `property float name`.
    pub properties: &'a [(&'a str, &'a [f32])],
}

/// Writes `mesh` to `path` as `format` (PLY: binary little-endian; STL: binary).
pub fn write(path: &Path, mesh: &TriMesh, format: Format) -> io::Result<()> {
    let mut w = io::BufWriter::new(std::fs::File::create(path)?);
    write_to(&mut w, mesh, format)?;
    w.flush()
}

/// Writes `mesh` to `w` as `format` (PLY: binary little-endian; STL: binary).
pub fn write_to(w: &mut impl Write, mesh: &TriMesh, format: Format) -> io::Result<()> {
    match format {
        Format::Obj => write_obj(w, mesh),
        Format::Off => write_off(w, mesh),
        Format::Ply => write_ply_to(w, mesh, &PlyExtras::default(), true),
        Format::Stl => write_stl(w, mesh),
        Format::Xyz => write_xyz(w, &mesh.positions),
    }
}

/// Writes points (a point cloud) to `path`: `.xyz` text for [`Format::Xyz`], a vertex-only
/// binary PLY for [`Format::Ply`] (the formats a point cloud is read back from bit for bit).
pub fn write_points(path: &Path, points: &[[f64; 3]], format: Format) -> io::Result<()> {
    let mut w = io::BufWriter::new(std::fs::File::create(path)?);
    write_points_to(&mut w, points, format)?;
    w.flush()
}

/// [`write_points`] to any writer.
pub fn write_points_to(w: &mut impl Write, points: &[[f64; 3]], format: Format) -> io::Result<()> {
    match format {
        Format::Xyz => write_xyz(w, points),
        Format::Ply => {
            writeln!(
                w,
                "ply\nformat binary_little_endian 1.0\ncomment written by heatseek"
            )?;
            writeln!(w, "element vertex {}", points.len())?;
            writeln!(
                w,
                "property double x\nproperty double y\nproperty double z\nend_header"
            )?;
            for p in points {
                for x in p {
                    w.write_all(&x.to_le_bytes())?;
                }
            }
            Ok(())
        }
        other => Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("points are written as .xyz or .ply, not .{other}"),
        )),
    }
}

fn write_xyz(w: &mut impl Write, points: &[[f64; 3]]) -> io::Result<()> {
    writeln!(w, "# heatseek: {} points", points.len())?;
    for p in points {
        writeln!(w, "{} {} {}", p[0], p[1], p[2])?;
    }
    Ok(())
}

/// Writes a PLY file with optional per-vertex colours and float properties; `binary`
/// chooses binary little-endian over ASCII. Positions are doubles (bit-exact round trip).
pub fn write_ply(
    path: &Path,
    mesh: &TriMesh,
    extras: &PlyExtras<'_>,
    binary: bool,
) -> io::Result<()> {
    let mut w = io::BufWriter::new(std::fs::File::create(path)?);
    write_ply_to(&mut w, mesh, extras, binary)?;
    w.flush()
}

// Display of f64/f32 prints the shortest text that parses back to the same bits, so the
// ASCII writers round-trip exactly.
fn write_obj(w: &mut impl Write, mesh: &TriMesh) -> io::Result<()> {
    writeln!(
        w,
        "# heatseek: {} vertices, {} faces",
        mesh.vertex_count(),
        mesh.face_count()
    )?;
    for p in &mesh.positions {
        writeln!(w, "v {} {} {}", p[0], p[1], p[2])?;
    }
    for f in &mesh.faces {
        writeln!(w, "f {} {} {}", f[0] + 1, f[1] + 1, f[2] + 1)?;
    }
    Ok(())
}

fn write_off(w: &mut impl Write, mesh: &TriMesh) -> io::Result<()> {
    writeln!(w, "OFF\n{} {} 0", mesh.vertex_count(), mesh.face_count())?;
    for p in &mesh.positions {
        writeln!(w, "{} {} {}", p[0], p[1], p[2])?;
    }
    for f in &mesh.faces {
        writeln!(w, "3 {} {} {}", f[0], f[1], f[2])?;
    }
    Ok(())
}

fn write_stl(w: &mut impl Write, mesh: &TriMesh) -> io::Result<()> {
    let mut header = [b' '; 80];
    header[..21].copy_from_slice(b"heatseek binary STL  ");
    w.write_all(&header)?;
    let n = u32::try_from(mesh.face_count())
        .map_err(|_| io::Error::new(io::ErrorKind::InvalidInput, "too many faces for STL"))?;
    w.write_all(&n.to_le_bytes())?;
    for fi in 0..mesh.face_count() {
        let [a, b, c] = mesh.corners(fi);
        let nrm = crate::cross(crate::sub(b, a), crate::sub(c, a));
        let len = crate::norm(nrm);
        let nrm = if len > 0.0 {
            nrm.map(|x| x / len)
        } else {
            [0.0; 3]
        };
        for p in [nrm, a, b, c] {
            for x in p {
                w.write_all(&(x as f32).to_le_bytes())?;
            }
        }
        w.write_all(&[0, 0])?;
    }
    Ok(())
}

/// [`write_ply`] to any writer.
pub fn write_ply_to(
    w: &mut impl Write,
    mesh: &TriMesh,
    extras: &PlyExtras<'_>,
    binary: bool,
) -> io::Result<()> {
    let nv = mesh.vertex_count();
    let invalid = |m: String| io::Error::new(io::ErrorKind::InvalidInput, m);
    if let Some(c) = extras.colors {
        if c.len() != nv {
            return Err(invalid(format!("{} colours for {nv} vertices", c.len())));
        }
    }
    for (name, vals) in extras.properties {
        if vals.len() != nv {
            return Err(invalid(format!(
                "property '{name}': {} values for {nv} vertices",
                vals.len()
            )));
        }
        if name.is_empty()
            || name
                .bytes()
                .any(|b| b.is_ascii_whitespace() || !b.is_ascii_graphic())
            || matches!(*name, "x" | "y" | "z" | "red" | "green" | "blue")
        {
            return Err(invalid(format!("bad PLY property name '{name}'")));
        }
    }
    let format = if binary {
        "binary_little_endian"
    } else {
        "ascii"
    };
    writeln!(w, "ply\nformat {format} 1.0\ncomment written by heatseek")?;
    writeln!(w, "element vertex {nv}")?;
    writeln!(w, "property double x\nproperty double y\nproperty double z")?;
    if extras.colors.is_some() {
        writeln!(
            w,
            "property uchar red\nproperty uchar green\nproperty uchar blue"
        )?;
    }
    for (name, _) in extras.properties {
        writeln!(w, "property float {name}")?;
    }
    writeln!(w, "element face {}", mesh.face_count())?;
    writeln!(w, "property list uchar int vertex_indices\nend_header")?;
    if binary {
        let mut buf = Vec::with_capacity(24 + 3 + 4 * extras.properties.len());
        for v in 0..nv {
            buf.clear();
            for x in mesh.positions[v] {
                buf.extend_from_slice(&x.to_le_bytes());
            }
            if let Some(c) = extras.colors {
                buf.extend_from_slice(&c[v]);
            }
            for (_, vals) in extras.properties {
                buf.extend_from_slice(&vals[v].to_le_bytes());
            }
            w.write_all(&buf)?;
        }
        for f in &mesh.faces {
            let mut rec = [3u8; 13];
            for (k, &i) in f.iter().enumerate() {
                rec[1 + 4 * k..5 + 4 * k].copy_from_slice(&(i as i32).to_le_bytes());
            }
            w.write_all(&rec)?;
        }
    } else {
        for v in 0..nv {
            let p = mesh.positions[v];
            write!(w, "{} {} {}", p[0], p[1], p[2])?;
            if let Some(c) = extras.colors {
                write!(w, " {} {} {}", c[v][0], c[v][1], c[v][2])?;
            }
            for (_, vals) in extras.properties {
                write!(w, " {}", vals[v])?;
            }
            writeln!(w)?;
        }
        for f in &mesh.faces {
            writeln!(w, "3 {} {} {}", f[0], f[1], f[2])?;
        }
    }
    Ok(())
}
