//! Point clouds: a file with points and no faces, and the [`Shape`] type the pipeline
//! dispatches on (a triangle mesh or a point cloud).
//!
//! A point cloud is read from `.xyz`, a PLY without faces, an OBJ with only `v` lines or an
//! OFF with 0 faces ([`crate::load_shape`]). [`clean_points`] refuses non-finite
//! coordinates, merges points closer than [`crate::validate::WELD_REL`] × the bounding-box
//! diagonal (duplicates would give zero-length neighbour edges) and refuses a cloud of
//! fewer than [`MIN_CLOUD_POINTS`] distinct points. Its Laplacian is
//! `heatseek_spectral::cloud` (Sharp & Crane's point-cloud Laplacian, [`CLOUD_NEIGHBOURS`]
//! nearest neighbours per point).

use serde::Serialize;

use crate::error::{Location, MeshError, Problem};
use crate::validate::{Facts, MeshReport};
use crate::TriMesh;

/// Neighbours per point of the point-cloud Laplacian (`robust_laplacian`'s default
/// `n_neighbors`): each point's tangent-plane Delaunay triangulation is built from itself
/// and its 30 nearest neighbours.
pub const CLOUD_NEIGHBOURS: usize = 30;

/// Fewer distinct points than this are refused: the same 50 as the descriptor's smallest
/// component (`heatseek_descriptor::DEFAULT_MIN_COMPONENT_VERTICES`: a spectrum of fewer
/// modes is dominated by sampling), and more than a neighbourhood of [`CLOUD_NEIGHBOURS`] + 1.
pub const MIN_CLOUD_POINTS: usize = 50;

/// Points in space, without connectivity.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct PointCloud {
    /// Point positions, in the file's order (less merged duplicates).
    pub positions: Vec<[f64; 3]>,
}

impl PointCloud {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// True for a cloud without points.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Axis-aligned bounding box `(min, max)`; `None` for an empty cloud.
    pub fn bounding_box(&self) -> Option<([f64; 3], [f64; 3])> {
        TriMesh::new(self.positions.clone(), Vec::new()).bounding_box()
    }
}

/// What a file holds: a triangle mesh or a point cloud. Every stage from descriptors to
/// bags takes either (`heatseek_descriptor::spectrum` dispatches on it).
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// A triangle mesh (cleaned by [`crate::clean`]).
    Mesh(TriMesh),
    /// A point cloud (cleaned by [`clean_points`]).
    Cloud(PointCloud),
}

impl Shape {
    /// Number of vertices or points.
    pub fn vertex_count(&self) -> usize {
        match self {
            Shape::Mesh(m) => m.vertex_count(),
            Shape::Cloud(c) => c.len(),
        }
    }

    /// Number of faces (0 for a point cloud).
    pub fn face_count(&self) -> usize {
        match self {
            Shape::Mesh(m) => m.face_count(),
            Shape::Cloud(_) => 0,
        }
    }

    /// The positions (vertices or points).
    pub fn positions(&self) -> &[[f64; 3]] {
        match self {
            Shape::Mesh(m) => &m.positions,
            Shape::Cloud(c) => &c.positions,
        }
    }

    /// "mesh" or "point cloud".
    pub fn kind(&self) -> &'static str {
        match self {
            Shape::Mesh(_) => "mesh",
            Shape::Cloud(_) => "point cloud",
        }
    }

    /// The mesh, if this is one.
    pub fn as_mesh(&self) -> Option<&TriMesh> {
        match self {
            Shape::Mesh(m) => Some(m),
            Shape::Cloud(_) => None,
        }
    }

    /// A borrowed view, for functions that take either kind.
    pub fn as_ref(&self) -> ShapeRef<'_> {
        match self {
            Shape::Mesh(m) => ShapeRef::Mesh(m),
            Shape::Cloud(c) => ShapeRef::Cloud(c),
        }
    }
}

/// A borrowed [`Shape`]: what the pipeline's functions take (`&TriMesh`, `&PointCloud` and
/// `&Shape` all convert into it, so a caller with a mesh passes `&mesh` as before).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ShapeRef<'a> {
    /// A triangle mesh.
    Mesh(&'a TriMesh),
    /// A point cloud.
    Cloud(&'a PointCloud),
}

impl<'a> ShapeRef<'a> {
    /// Number of vertices or points.
    pub fn vertex_count(self) -> usize {
        match self {
            ShapeRef::Mesh(m) => m.vertex_count(),
            ShapeRef::Cloud(c) => c.len(),
        }
    }

    /// Number of faces (0 for a point cloud).
    pub fn face_count(self) -> usize {
        match self {
            ShapeRef::Mesh(m) => m.face_count(),
            ShapeRef::Cloud(_) => 0,
        }
    }

    /// The positions (vertices or points).
    pub fn positions(self) -> &'a [[f64; 3]] {
        match self {
            ShapeRef::Mesh(m) => &m.positions,
            ShapeRef::Cloud(c) => &c.positions,
        }
    }
}

impl<'a> From<&'a TriMesh> for ShapeRef<'a> {
    fn from(m: &'a TriMesh) -> Self {
        ShapeRef::Mesh(m)
    }
}

impl<'a> From<&'a PointCloud> for ShapeRef<'a> {
    fn from(c: &'a PointCloud) -> Self {
        ShapeRef::Cloud(c)
    }
}

impl<'a> From<&'a Shape> for ShapeRef<'a> {
    fn from(s: &'a Shape) -> Self {
        s.as_ref()
    }
}

impl From<TriMesh> for Shape {
    fn from(m: TriMesh) -> Self {
        Shape::Mesh(m)
    }
}

impl From<PointCloud> for Shape {
    fn from(c: PointCloud) -> Self {
        Shape::Cloud(c)
    }
}

/// Validates a point cloud (see the module docs): finite coordinates within
/// ±[`crate::validate::MAX_COORDINATE`] (as for meshes), near-duplicates merged (first in
/// file order kept; counted in `repairs.near_vertices_welded`, mapped in `old_to_new`), at
/// least [`MIN_CLOUD_POINTS`] distinct points.
pub fn clean_points(positions: Vec<[f64; 3]>) -> Result<(PointCloud, MeshReport), MeshError> {
    let n = positions.len();
    for (i, p) in positions.iter().enumerate() {
        crate::validate::check_position(i, p)?;
    }
    let rep = crate::validate::weld_near(&positions, &vec![true; n]);
    let mut old_to_new: Vec<Option<u32>> = Vec::with_capacity(n);
    let mut kept = Vec::with_capacity(n);
    for (i, p) in positions.iter().enumerate() {
        if rep[i] as usize == i {
            old_to_new.push(Some(kept.len() as u32));
            kept.push(*p);
        } else {
            old_to_new.push(old_to_new[rep[i] as usize]);
        }
    }
    if kept.len() < MIN_CLOUD_POINTS {
        return Err(MeshError::at(
            Location::File,
            Problem::TooFewPoints {
                points: kept.len(),
                min: MIN_CLOUD_POINTS,
                neighbours: CLOUD_NEIGHBOURS,
            },
        ));
    }
    let cloud = PointCloud { positions: kept };
    let (lo, hi) = cloud.bounding_box().unwrap_or_default();
    let mut report = MeshReport {
        input_vertices: n,
        facts: Facts {
            vertices: cloud.len(),
            bbox_min: lo,
            bbox_max: hi,
            bbox_diagonal: crate::norm(crate::sub(hi, lo)),
            ..Default::default()
        },
        old_to_new,
        ..Default::default()
    };
    report.repairs.near_vertices_welded = n - cloud.len();
    Ok((cloud, report))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(n: usize) -> Vec<[f64; 3]> {
        (0..n)
            .map(|i| [(i % 10) as f64, (i / 10) as f64, 0.0])
            .collect()
    }

    #[test]
    fn duplicates_merge_and_small_clouds_are_refused() {
        let mut p = grid(60);
        p.push(p[3]);
        p.push([p[7][0] + 1e-12, p[7][1], p[7][2]]);
        let (c, r) = clean_points(p).unwrap();
        assert_eq!(c.len(), 60);
        assert_eq!(r.repairs.near_vertices_welded, 2);
        assert_eq!(r.old_to_new[60], Some(3));
        assert_eq!(r.old_to_new[61], Some(7));
        let mut few = grid(49);
        few.extend(grid(49)); // 98 points, 49 distinct
        let e = clean_points(few).unwrap_err();
        assert_eq!(e.kind(), crate::ErrorKind::TooFewPoints);
        assert_eq!(
            e.to_string(),
            "<bytes>: a point cloud of 49 distinct point(s) is too small: at least 50 are \
             needed (each point's Laplacian is built from its 30 nearest neighbours)"
        );
        let mut bad = grid(60);
        bad[5][1] = f64::NAN;
        assert_eq!(
            clean_points(bad).unwrap_err().to_string(),
            "<bytes>: vertex 5: coordinate is NaN or infinite"
        );
    }
}
