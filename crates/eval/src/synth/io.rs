//! Compact mesh writers for generated data: binary PLY with 32-bit float positions (the
//! default: a 3k-vertex shape takes about 110 kB, which keeps the bundled library small),
//! ASCII OFF and OBJ. Output bytes depend only on the mesh (no timestamps), so the same
//! seed gives the same files.

use std::io::{self, Write};
use std::path::Path;

use heatseek_mesh::TriMesh;

/// File format of written meshes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MeshFormat {
    /// Binary little-endian PLY, float positions, int indices.
    Ply,
    /// ASCII OFF.
    Off,
    /// ASCII Wavefront OBJ.
    Obj,
}

impl MeshFormat {
    /// File extension (without the dot).
    pub fn extension(self) -> &'static str {
        match self {
            MeshFormat::Ply => "ply",
            MeshFormat::Off => "off",
            MeshFormat::Obj => "obj",
        }
    }

    /// Parses `ply`, `off` or `obj` (case-insensitive).
    pub fn parse(s: &str) -> Option<MeshFormat> {
        match s.to_ascii_lowercase().as_str() {
            "ply" => Some(MeshFormat::Ply),
            "off" => Some(MeshFormat::Off),
            "obj" => Some(MeshFormat::Obj),
            _ => None,
        }
    }
}

/// Writes `mesh` to `w` in `format`.
pub fn write_to(w: &mut impl Write, mesh: &TriMesh, format: MeshFormat) -> io::Result<()> {
    match format {
        MeshFormat::Ply => {
            write!(
                w,
                "ply\nformat binary_little_endian 1.0\ncomment heatseek\nelement vertex {}\n\
                 property float x\nproperty float y\nproperty float z\nelement face {}\n\
                 property list uchar int vertex_indices\nend_header\n",
                mesh.vertex_count(),
                mesh.face_count()
            )?;
            let mut buf = Vec::with_capacity(mesh.vertex_count() * 12 + mesh.face_count() * 13);
            for p in &mesh.positions {
                for x in p {
                    buf.extend_from_slice(&(*x as f32).to_le_bytes());
                }
            }
            for f in &mesh.faces {
                buf.push(3);
                for v in f {
                    buf.extend_from_slice(&(*v as i32).to_le_bytes());
                }
            }
            w.write_all(&buf)
        }
        MeshFormat::Off => {
            writeln!(w, "OFF\n{} {} 0", mesh.vertex_count(), mesh.face_count())?;
            for p in &mesh.positions {
                writeln!(w, "{} {} {}", p[0] as f32, p[1] as f32, p[2] as f32)?;
            }
            for f in &mesh.faces {
                writeln!(w, "3 {} {} {}", f[0], f[1], f[2])?;
            }
            Ok(())
        }
        MeshFormat::Obj => {
            for p in &mesh.positions {
                writeln!(w, "v {} {} {}", p[0] as f32, p[1] as f32, p[2] as f32)?;
            }
            for f in &mesh.faces {
                writeln!(w, "f {} {} {}", f[0] + 1, f[1] + 1, f[2] + 1)?;
            }
            Ok(())
        }
    }
}

/// Writes `mesh` to the file `path` in `format`.
pub fn write(path: &Path, mesh: &TriMesh, format: MeshFormat) -> io::Result<()> {
    let mut buf = Vec::new();
    write_to(&mut buf, mesh, format)?;
    std::fs::write(path, buf)
}

/// `mesh` with positions rounded to `f32`, i.e. exactly what [`write`] stores.
pub fn as_stored(mesh: &TriMesh) -> TriMesh {
    TriMesh::new(
        mesh.positions
            .iter()
            .map(|p| p.map(|x| x as f32 as f64))
            .collect(),
        mesh.faces.clone(),
    )
}
