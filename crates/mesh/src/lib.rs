//! heatseek-mesh: here is a file, give me a clean triangle mesh.
//!
//! [`TriMesh`] is the one mesh type of heatseek: positions and triangles, nothing else.
//! [`load`] reads OBJ, OFF, PLY or STL (by extension, else by content), refuses what cannot
//! be used with a [`MeshError`] naming the file and the line or element, repairs what can
//! be repaired (degenerate and duplicate faces, unreferenced vertices) and returns a
//! [`MeshReport`] with the repairs and the facts (counts, boundary, non-manifold edges and
//! vertices, components, Euler characteristic, area, bounding box). [`io`] has the raw
//! readers and the writers (OBJ, OFF, PLY with colours and float properties, STL);
//! [`components`], [`transform`] and [`subdivide`] work on a loaded mesh; [`walk`] is the
//! one folder walk (which mesh files a folder holds) that index, query and eval share.
//!
//! Point clouds: [`load_shape`] reads any file as a [`Shape`] — a mesh, or a
//! [`PointCloud`] for a file without faces (`.xyz`, vertex-only PLY, `v`-only OBJ, OFF with
//! 0 faces); [`load`] is for callers that need triangles and refuses a cloud as "no faces".
//! [`sample`] draws an area-uniform, seeded point cloud from a mesh.
//!
//! ```
//! use heatseek_mesh::{load_bytes, Format, TriMesh};
//! let off = b"OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n3 0 0 1\n";
//! let (mesh, report) = load_bytes(off, Format::Off).unwrap();
//! assert_eq!(mesh.face_count(), 2); // the quad, fan-triangulated
//! assert_eq!(report.repairs.repeated_index_faces_dropped, 1);
//! assert_eq!(report.facts.boundary_loops, 1);
//! assert!((mesh.total_area() - 1.0).abs() < 1e-12);
//!
//! let bad = heatseek_mesh::load_bytes(b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n", Format::Off);
//! assert_eq!(bad.unwrap_err().to_string(),
//!            "<bytes>: line 6: face index 7 out of range (the file has 3 vertices)");
//! # let _ = TriMesh::default();
//! ```

pub mod cloud;
pub mod components;
pub mod crop;
pub mod error;
pub mod io;
pub mod sample;
pub mod spikes;
pub mod subdivide;
pub mod transform;
pub mod validate;
pub mod walk;

use std::path::Path;

pub use cloud::{clean_points, PointCloud, Shape, ShapeRef};
pub use components::{connected_components, Components};
pub use error::{ErrorKind, Location, MeshError, Problem};
pub use io::{Format, PlyExtras};
pub use validate::{clean, Facts, MeshReport, Repairs};

/// Reads a mesh file (format by extension, else by content), validates and repairs it.
///
/// The mesh's vertices keep the file's order, less removed ones
/// ([`MeshReport::old_to_new`] translates ids). The error's `Display` names the file and
/// the line or element at fault.
pub fn load(path: &Path) -> Result<(TriMesh, MeshReport), MeshError> {
    let data = std::fs::read(path).map_err(|source| MeshError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let format = io::detect(path, &data)?;
    let (mesh, mut report) = load_bytes(&data, format).map_err(|e| e.with_path(path))?;
    report.path = Some(path.display().to_string());
    Ok((mesh, report))
}

/// [`load`] for bytes in memory of a known format.
pub fn load_bytes(data: &[u8], format: Format) -> Result<(TriMesh, MeshReport), MeshError> {
    let raw = io::read_raw(data, format)?;
    if raw.point_cloud {
        let at = if format == Format::Ply {
            Location::Header
        } else {
            Location::File
        };
        return Err(MeshError::at(at, Problem::NoFaces));
    }
    let (mesh, mut report) = validate::clean_raw(raw)?;
    report.format = Some(format);
    Ok((mesh, report))
}

/// Reads a file as a [`Shape`]: a mesh as [`load`] reads it, or, for a file that declares
/// no faces, a point cloud cleaned by [`clean_points`] (too few points are refused with
/// that reason). The report's `facts.faces` is 0 for a cloud.
pub fn load_shape(path: &Path) -> Result<(Shape, MeshReport), MeshError> {
    let data = std::fs::read(path).map_err(|source| MeshError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let format = io::detect(path, &data)?;
    let (shape, mut report) = load_shape_bytes(&data, format).map_err(|e| e.with_path(path))?;
    report.path = Some(path.display().to_string());
    Ok((shape, report))
}

/// [`load_shape`] for bytes in memory of a known format.
pub fn load_shape_bytes(data: &[u8], format: Format) -> Result<(Shape, MeshReport), MeshError> {
    let raw = io::read_raw(data, format)?;
    let (shape, mut report) = if raw.point_cloud {
        let (cloud, report) = clean_points(raw.mesh.positions)?;
        (Shape::Cloud(cloud), report)
    } else {
        let (mesh, report) = validate::clean_raw(raw)?;
        (Shape::Mesh(mesh), report)
    };
    report.format = Some(format);
    Ok((shape, report))
}

/// A triangle mesh: vertex positions and faces as indices into them (counter-clockwise
/// seen from outside, when the source says so; nothing here depends on orientation).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriMesh {
    /// Vertex positions, in the file's order.
    pub positions: Vec<[f64; 3]>,
    /// Triangles as indices into `positions`.
    pub faces: Vec<[u32; 3]>,
}

impl TriMesh {
    /// A mesh from positions and faces, taken as they are (no validation).
    pub fn new(positions: Vec<[f64; 3]>, faces: Vec<[u32; 3]>) -> Self {
        Self { positions, faces }
    }

    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// Number of triangles.
    pub fn face_count(&self) -> usize {
        self.faces.len()
    }

    /// The three corner positions of face `f`.
    pub fn corners(&self, f: usize) -> [[f64; 3]; 3] {
        let [a, b, c] = self.faces[f];
        [
            self.positions[a as usize],
            self.positions[b as usize],
            self.positions[c as usize],
        ]
    }

    /// Area of face `f` (half the norm of the edge cross product).
    pub fn face_area(&self, f: usize) -> f64 {
        let [a, b, c] = self.corners(f);
        0.5 * norm(cross(sub(b, a), sub(c, a)))
    }

    /// Sum of all face areas.
    pub fn total_area(&self) -> f64 {
        (0..self.faces.len()).map(|f| self.face_area(f)).sum()
    }

    /// Axis-aligned bounding box `(min, max)`; `None` for a mesh without vertices.
    pub fn bounding_box(&self) -> Option<([f64; 3], [f64; 3])> {
        let first = *self.positions.first()?;
        let mut lo = first;
        let mut hi = first;
        for p in &self.positions {
            for i in 0..3 {
                lo[i] = lo[i].min(p[i]);
                hi[i] = hi[i].max(p[i]);
            }
        }
        Some((lo, hi))
    }

    /// The sub-mesh spanned by `vertices` (old ids, in the order given): the faces whose
    /// three corners are all listed, re-indexed to positions in `vertices`.
    pub fn submesh(&self, vertices: &[u32]) -> TriMesh {
        let mut new_id = vec![u32::MAX; self.positions.len()];
        for (i, &v) in vertices.iter().enumerate() {
            new_id[v as usize] = i as u32;
        }
        let positions = vertices
            .iter()
            .map(|&v| self.positions[v as usize])
            .collect();
        let faces = self
            .faces
            .iter()
            .filter_map(|f| {
                let g = f.map(|v| new_id[v as usize]);
                (!g.contains(&u32::MAX)).then_some(g)
            })
            .collect();
        TriMesh { positions, faces }
    }

    /// Appends `other` as a separate part (its faces re-indexed after this mesh's vertices).
    pub fn append(&mut self, other: &TriMesh) {
        let offset = self.positions.len() as u32;
        self.positions.extend_from_slice(&other.positions);
        self.faces
            .extend(other.faces.iter().map(|f| f.map(|v| v + offset)));
    }
}

/// `a - b`.
pub fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Cross product `a × b`.
pub fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Dot product.
pub fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Euclidean norm.
pub fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}
