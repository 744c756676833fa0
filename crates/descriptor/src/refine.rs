//! Coarse meshes: refine what is too coarse for a meaningful spectrum, drop only noise.
//!
//! CAD libraries (ModelNet, ShapeNet, Thingi10K) are full of meshes with a few dozen
//! vertices: a cube has 8, an icosahedron 12, a flat polygon 5. Their surfaces are fine —
//! only the *sampling* is too coarse for ~100 eigenpairs. [`prepare`] subdivides each
//! such connected component (midpoint 1→4, positions not moved, so the geometry is
//! unchanged; [`heatseek_mesh::subdivide::subdivide_components`]) until it has
//!
//! * at least [`SpectrumParams::min_component_vertices`] vertices, and
//! * at least [`SpectrumParams::refine_faces`] × (its share of the shape's area) faces —
//!   the resolution is measured against the shape's area, so a chair's leg gets the
//!   leg's share of the faces, not a whole shape's worth.
//!
//! A component is **noise** — left undescribed, and counted in [`Refinement`] so the
//! caller can say so per file — only when it is both under `min_component_vertices`
//! vertices and under [`SpectrumParams::noise_area_fraction`] of the shape's area (loose
//! triangles, screws, scan crumbs). Refinement never touches a component that already
//! meets both targets, so a finely meshed shape is left exactly as it is, and refining a
//! refined mesh again changes nothing.
//!
//! Measured (`tests/coarse.rs`): refined to the default 4000 faces, the cube's and the
//! icosahedron's first 30 eigenvalues are within a few per cent of the same shapes
//! subdivided far finer; see that test for the numbers.

use std::borrow::Cow;
use std::collections::HashSet;

use heatseek_mesh::{connected_components, TriMesh};
use serde::{Deserialize, Serialize};

use crate::{DescriptorError, SpectrumParams};

/// What [`prepare`] did to a mesh: the per-file note ingest and query print.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Refinement {
    /// Connected components of the mesh.
    pub components: u32,
    /// Components that were subdivided.
    pub refined_components: u32,
    /// Vertices added by the subdivision (appended after the mesh's own).
    pub added_vertices: u32,
    /// Components left undescribed as noise (under `min_component_vertices` vertices and
    /// under `noise_area_fraction` of the area).
    pub noise_components: u32,
    /// Their vertices.
    pub noise_vertices: u32,
    /// Their share of the shape's area.
    pub noise_area_fraction: f64,
}

impl Refinement {
    /// One line for a person ("refined 1 of 1 components (+1530 vertices)"), `None` when
    /// nothing was refined or dropped.
    pub fn note(&self) -> Option<String> {
        let mut parts = Vec::new();
        if self.refined_components > 0 {
            parts.push(format!(
                "refined {} of {} component(s) by midpoint subdivision (+{} vertices, surface unchanged)",
                self.refined_components, self.components, self.added_vertices
            ));
        }
        if self.noise_components > 0 {
            parts.push(format!(
                "left out {} noise component(s) ({} vertices, {:.2}% of the area)",
                self.noise_components,
                self.noise_vertices,
                100.0 * self.noise_area_fraction
            ));
        }
        (!parts.is_empty()).then(|| parts.join("; "))
    }
}

/// The plan for one connected component.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Plan {
    levels: u8,
    noise: bool,
}

/// Most subdivision levels for one component (4^8 = 65536 faces per input face).
pub const MAX_REFINE_LEVELS: u8 = 8;

/// The mesh [`crate::spectrum`] decomposes: `mesh` itself when nothing is too coarse, else
/// with its coarse components subdivided (old vertex ids kept, new ones appended); plus
/// what was done and which components (in `connected_components` order of the result)
/// are noise.
///
/// Errors: every component is noise (the message says how many, and how big the largest
/// is), or the mesh has no area at all.
pub fn prepare<'a>(
    mesh: &'a TriMesh,
    params: &SpectrumParams,
) -> Result<(Cow<'a, TriMesh>, Refinement, Vec<bool>), DescriptorError> {
    let comps = connected_components(mesh);
    let nc = comps.count;
    let mut verts = vec![0usize; nc];
    for &l in &comps.labels {
        verts[l as usize] += 1;
    }
    let mut faces = vec![0usize; nc];
    let mut area = vec![0.0f64; nc];
    for (f, face) in mesh.faces.iter().enumerate() {
        let c = comps.labels[face[0] as usize] as usize;
        faces[c] += 1;
        area[c] += mesh.face_area(f);
    }
    let total: f64 = area.iter().sum();
    // Shares of the area; by vertex count when the area itself is not usable (overflow).
    let share: Vec<f64> = if total > 0.0 && total.is_finite() {
        area.iter().map(|a| a / total).collect()
    } else {
        let n = mesh.vertex_count().max(1) as f64;
        verts.iter().map(|&v| v as f64 / n).collect()
    };
    if total.is_nan() || total <= 0.0 {
        return Err(DescriptorError::NoSurface(format!(
            "the mesh has no surface area ({} faces, all of zero area)",
            mesh.face_count()
        )));
    }
    let refine = params.refine_faces > 0 && params.per_component;
    let min_v = params.min_component_vertices;
    let coarse =
        |c: usize| verts[c] < min_v || (faces[c] as f64) < params.refine_faces as f64 * share[c];
    // Edge counts, only of the components that may be refined (the subdivision's vertex
    // count grows by the edge count at each level).
    let mut edges: Vec<HashSet<(u32, u32)>> = vec![HashSet::new(); nc];
    if refine && (0..nc).any(coarse) {
        for face in &mesh.faces {
            let c = comps.labels[face[0] as usize] as usize;
            if coarse(c) {
                for (a, b) in [(face[0], face[1]), (face[1], face[2]), (face[2], face[0])] {
                    edges[c].insert((a.min(b), a.max(b)));
                }
            }
        }
    }
    let plans: Vec<Plan> = (0..nc)
        .map(|c| {
            if !refine {
                return Plan {
                    levels: 0,
                    noise: false,
                };
            }
            if faces[c] == 0 || (verts[c] < min_v && share[c] < params.noise_area_fraction) {
                return Plan {
                    levels: 0,
                    noise: true,
                };
            }
            let want_faces = params.refine_faces as f64 * share[c];
            let (mut v, mut e, mut f) = (verts[c], edges[c].len(), faces[c]);
            let mut levels = 0u8;
            while (v < min_v || (f as f64) < want_faces) && levels < MAX_REFINE_LEVELS {
                (v, e, f) = (v + e, 2 * e + 3 * f, 4 * f);
                levels += 1;
            }
            Plan {
                levels,
                noise: false,
            }
        })
        .collect();
    let noise: Vec<bool> = plans.iter().map(|p| p.noise).collect();
    let mut r = Refinement {
        components: nc as u32,
        ..Refinement::default()
    };
    for c in 0..nc {
        if plans[c].noise {
            r.noise_components += 1;
            r.noise_vertices += verts[c] as u32;
            r.noise_area_fraction += share[c];
        } else if plans[c].levels > 0 {
            r.refined_components += 1;
        }
    }
    if refine && noise.iter().all(|&x| x) {
        let big =
            (0..nc).max_by(|&a, &b| share[a].total_cmp(&share[b]).then(verts[a].cmp(&verts[b])));
        let big = big.map_or(String::new(), |c| {
            format!(
                " (the largest has {} vertices and {:.2}% of the area)",
                verts[c],
                100.0 * share[c]
            )
        });
        return Err(DescriptorError::NoSurface(format!(
            "nothing to describe: all {nc} connected component(s) are noise, each under \
             {min_v} vertices and under {:.1}% of the surface area{big}",
            100.0 * params.noise_area_fraction
        )));
    }
    if r.refined_components == 0 {
        return Ok((Cow::Borrowed(mesh), r, noise));
    }
    let levels: Vec<u8> = plans.iter().map(|p| p.levels).collect();
    let out = heatseek_mesh::subdivide::subdivide_components(mesh, &comps.labels, &levels);
    r.added_vertices = (out.vertex_count() - mesh.vertex_count()) as u32;
    Ok((Cow::Owned(out), r, noise))
}

/// The mesh [`crate::spectrum`] decomposes and describes (see [`prepare`]): what a caller
/// that shows descriptors on the surface (`heatseek describe`) must draw them on. Its first
/// `mesh.vertex_count()` vertices are `mesh`'s own.
pub fn refined_mesh<'a>(
    mesh: &'a TriMesh,
    params: &SpectrumParams,
) -> Result<Cow<'a, TriMesh>, DescriptorError> {
    prepare(mesh, params).map(|(m, _, _)| m)
}
