//! Validation and repair: what the Laplacian needs (no NaN, no degenerate triangles, no
//! loose vertices) and the facts a user wants to see about a mesh.
//!
//! [`clean`] refuses what cannot be repaired (out-of-range indices, non-finite
//! coordinates or ones beyond [`MAX_COORDINATE`], no faces left), repairs what can (drops degenerate and duplicate faces,
//! removes unreferenced vertices, keeping the old→new vertex map) and measures the result
//! ([`Facts`]).

use serde::Serialize;

use crate::components::connected_components;
use crate::error::{Location, MeshError, Problem};
use crate::io::text::BitsMap;
use crate::io::RawRead;
use crate::TriMesh;

/// A face is "zero area" when twice its area is at most this times its longest edge
/// squared, i.e. its height is below 1e-12 of its longest edge: numerically collinear
/// corners, whose cotangents would be inf/NaN or wildly large.
pub const ZERO_AREA_REL: f64 = 1e-12;

/// Largest coordinate magnitude [`clean`] accepts: the f32 range, so every float file
/// reads, while a triangle's area (4th power of the coordinates inside its norm) stays
/// finite. A double file with coordinates near 1e171 (found by fuzzing) gave faces of
/// infinite area.
pub const MAX_COORDINATE: f64 = f32::MAX as f64;

/// Vertex (or point) `i` is finite and within ±[`MAX_COORDINATE`], or the error naming it.
pub(crate) fn check_position(i: usize, p: &[f64; 3]) -> Result<(), MeshError> {
    if p.iter().any(|x| !x.is_finite()) {
        return Err(MeshError::element("vertex", i, Problem::NonFinite));
    }
    if let Some(x) = p.iter().find(|x| x.abs() > MAX_COORDINATE) {
        return Err(MeshError::element(
            "vertex",
            i,
            Problem::Unsupported(format!(
                "coordinate {x:e} beyond ±{MAX_COORDINATE:e} (areas would overflow)"
            )),
        ));
    }
    Ok(())
}

/// What repair did, counted.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Repairs {
    /// Faces with a repeated vertex index, dropped.
    pub repeated_index_faces_dropped: usize,
    /// Faces with (numerically) zero area, dropped (see [`ZERO_AREA_REL`]).
    pub zero_area_faces_dropped: usize,
    /// Faces with fewer than three corners in the file, dropped by the reader.
    pub short_faces_dropped: usize,
    /// Faces on the same three vertices as an earlier face (either orientation), dropped.
    pub duplicate_faces_dropped: usize,
    /// Vertices used by no remaining face, removed (see [`MeshReport::old_to_new`]).
    pub unreferenced_vertices_removed: usize,
    /// Vertices joined to an earlier one at exactly the same position by the reader
    /// (STL corners; OBJ file vertices repeating a position).
    pub welded_vertices: usize,
    /// Polygons with more than three corners, fan-triangulated by the reader.
    pub polygons_triangulated: usize,
    /// Vertices merged into an earlier one closer than [`WELD_REL`] × the bounding-box
    /// diagonal (a triangle soup, or a mesh whose parts were exported separately): the
    /// faces now share the earlier vertex, and the merged ones are not counted again in
    /// `unreferenced_vertices_removed`.
    pub near_vertices_welded: usize,
}

/// Vertices closer than this times the bounding-box diagonal are merged ([`clean`]): far
/// below any real feature (the shared poses' shortest edges are ~1e-4 of theirs) and far
/// above the rounding of a float32 export (6e-8 of a coordinate).
pub const WELD_REL: f64 = 1e-7;

impl Repairs {
    /// Degenerate faces dropped, all causes (repeated index, zero area, too few corners).
    pub fn degenerate_faces_dropped(&self) -> usize {
        self.repeated_index_faces_dropped + self.zero_area_faces_dropped + self.short_faces_dropped
    }

    /// True when the mesh was changed (welding and triangulation do not count).
    pub fn changed(&self) -> bool {
        self.degenerate_faces_dropped()
            + self.duplicate_faces_dropped
            + self.unreferenced_vertices_removed
            + self.near_vertices_welded
            > 0
    }
}

/// Measured facts about a (clean) mesh.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Facts {
    /// Vertex count.
    pub vertices: usize,
    /// Triangle count.
    pub faces: usize,
    /// Undirected edge count.
    pub edges: usize,
    /// Edges with exactly one incident face.
    pub boundary_edges: usize,
    /// Connected loops of boundary edges (holes), counted as components of the boundary graph.
    pub boundary_loops: usize,
    /// Edges with more than two incident faces.
    pub nonmanifold_edges: usize,
    /// Vertices whose incident faces do not form one fan (their link is disconnected).
    pub nonmanifold_vertices: usize,
    /// Interior edges whose two faces traverse them in the same direction.
    pub inconsistently_oriented_edges: usize,
    /// Connected components (through faces).
    pub components: usize,
    /// Vertices per component, in component-label order.
    pub component_vertices: Vec<usize>,
    /// V − E + F.
    pub euler_characteristic: i64,
    /// True when there are no boundary and no non-manifold edges.
    pub closed: bool,
    /// Sum of triangle areas.
    pub total_area: f64,
    /// Smallest triangle area.
    pub min_face_area: f64,
    /// Largest triangle area.
    pub max_face_area: f64,
    /// Bounding box minimum corner.
    pub bbox_min: [f64; 3],
    /// Bounding box maximum corner.
    pub bbox_max: [f64; 3],
    /// Bounding box diagonal length.
    pub bbox_diagonal: f64,
}

/// The report of a load: what was read, what was repaired, and the facts of the result.
#[derive(Clone, Debug, Default, Serialize)]
pub struct MeshReport {
    /// The file, when loaded from one.
    pub path: Option<String>,
    /// The format read, when known.
    pub format: Option<crate::io::Format>,
    /// Vertices as read (after reader welding), before repair.
    pub input_vertices: usize,
    /// Triangles as read (after triangulation), before repair.
    pub input_faces: usize,
    /// What repair did.
    pub repairs: Repairs,
    /// The facts of the cleaned mesh.
    pub facts: Facts,
    /// Component label of each vertex of the cleaned mesh (not serialised: large).
    #[serde(skip)]
    pub component_labels: Vec<u32>,
    /// For each input vertex, its id in the cleaned mesh (`None`: removed). Serialised only
    /// when some vertex was removed.
    #[serde(skip_serializing_if = "is_identity")]
    pub old_to_new: Vec<Option<u32>>,
    /// Remarks that did not stop the load.
    pub warnings: Vec<String>,
}

fn is_identity(map: &[Option<u32>]) -> bool {
    map.iter().enumerate().all(|(i, &m)| m == Some(i as u32))
}

/// Validates and repairs an in-memory mesh (see the module docs).
pub fn clean(mesh: TriMesh) -> Result<(TriMesh, MeshReport), MeshError> {
    clean_raw(RawRead {
        mesh,
        ..Default::default()
    })
}

/// [`clean`] for a reader's output, carrying its notes into the report.
pub fn clean_raw(raw: RawRead) -> Result<(TriMesh, MeshReport), MeshError> {
    let RawRead {
        mesh,
        welded_vertices,
        polygons_triangulated,
        short_faces_dropped,
        warnings,
        point_cloud: _,
    } = raw;
    let nv = mesh.positions.len();
    for (i, p) in mesh.positions.iter().enumerate() {
        check_position(i, p)?;
    }
    if nv > u32::MAX as usize {
        return Err(MeshError::at(
            Location::File,
            Problem::Unsupported("more than 2^32 vertices".into()),
        ));
    }
    for (fi, f) in mesh.faces.iter().enumerate() {
        if let Some(&bad) = f.iter().find(|&&i| i as usize >= nv) {
            return Err(MeshError::element(
                "face",
                fi,
                Problem::IndexOutOfRange {
                    index: bad as i64,
                    vertices: nv,
                },
            ));
        }
    }
    let mut repairs = Repairs {
        welded_vertices,
        polygons_triangulated,
        short_faces_dropped,
        ..Default::default()
    };
    let input_faces = mesh.faces.len();
    let TriMesh {
        positions,
        mut faces,
    } = mesh;
    // Weld near-coincident vertices (first in file order kept), before the degenerate
    // faces are counted: a face whose corners merged has a repeated index.
    let mut used = vec![false; nv];
    for f in &faces {
        for &i in f {
            used[i as usize] = true;
        }
    }
    let rep = weld_near(&positions, &used);
    let mut merged = vec![false; nv];
    for (i, &r) in rep.iter().enumerate() {
        if r as usize != i {
            merged[i] = true;
        }
    }
    if merged.iter().any(|&m| m) {
        for f in &mut faces {
            for i in f.iter_mut() {
                *i = rep[*i as usize];
            }
        }
    }

    // Drop degenerate faces, then duplicates (first one kept).
    let mut seen = BitsMap::default();
    seen.reserve(faces.len());
    let mut kept = Vec::with_capacity(faces.len());
    for f in faces {
        let [a, b, c] = f;
        if a == b || b == c || a == c {
            repairs.repeated_index_faces_dropped += 1;
            continue;
        }
        let [pa, pb, pc] = [a, b, c].map(|i| positions[i as usize]);
        let (e0, e1, e2) = (crate::sub(pb, pa), crate::sub(pc, pa), crate::sub(pc, pb));
        let twice_area = crate::norm(crate::cross(e0, e1));
        let longest = crate::dot(e0, e0)
            .max(crate::dot(e1, e1))
            .max(crate::dot(e2, e2));
        // Written so that a NaN area also counts as degenerate.
        if twice_area.partial_cmp(&(ZERO_AREA_REL * longest)) != Some(std::cmp::Ordering::Greater) {
            repairs.zero_area_faces_dropped += 1;
            continue;
        }
        let mut key = [a, b, c];
        key.sort_unstable();
        let key = key.map(u64::from);
        if seen.insert(key, 0).is_some() {
            repairs.duplicate_faces_dropped += 1;
            continue;
        }
        kept.push(f);
    }
    if kept.is_empty() {
        return Err(MeshError::at(Location::File, Problem::NoFaces));
    }

    // Remove unreferenced vertices, keeping the file order of the rest.
    let mut used = vec![false; nv];
    for f in &kept {
        for &i in f {
            used[i as usize] = true;
        }
    }
    let mut old_to_new = Vec::with_capacity(nv);
    let mut new_positions = Vec::with_capacity(nv);
    for (i, &u) in used.iter().enumerate() {
        if u {
            old_to_new.push(Some(new_positions.len() as u32));
            new_positions.push(positions[i]);
        } else {
            old_to_new.push(None);
        }
    }
    repairs.near_vertices_welded = merged.iter().filter(|&&m| m).count();
    repairs.unreferenced_vertices_removed = nv - new_positions.len() - repairs.near_vertices_welded;
    for (i, &m) in merged.iter().enumerate() {
        if m {
            old_to_new[i] = old_to_new[rep[i] as usize];
        }
    }
    if new_positions.len() < nv {
        for f in &mut kept {
            for i in f.iter_mut() {
                *i = old_to_new[*i as usize].unwrap_or(0);
            }
        }
    }
    let mesh = TriMesh::new(new_positions, kept);
    let (facts, component_labels) = facts(&mesh);
    let report = MeshReport {
        path: None,
        format: None,
        input_vertices: nv,
        input_faces: input_faces + short_faces_dropped,
        repairs,
        facts,
        component_labels,
        old_to_new,
        warnings,
    };
    Ok((mesh, report))
}

/// For every vertex, the first vertex (in file order) within [`WELD_REL`] × the bounding-box
/// diagonal of it, among those `used` (by a face; every point of a cloud) (itself when
/// there is none). The bounding box is that of the used vertices.
///
/// A grid of cells five tolerances wide, each cell one sorted `u64` key found by binary
/// search (no hashing: SipHash lookups were 60% of a fuzzed STL read, and a fast hash could
/// be driven into collisions by a crafted file). The vertices within a tolerance of a point
/// lie in the cells that its box of half-width 1.001 × tolerance touches, 2.7 on average:
/// the key is a monotone function of each coordinate, and rounding to nearest is monotone,
/// so no rounding hides one. The kept vertices of a cell are more than a tolerance apart,
/// so a cell holds a bounded number of them.
pub(crate) fn weld_near(positions: &[[f64; 3]], used: &[bool]) -> Vec<u32> {
    let n = positions.len();
    let mut rep: Vec<u32> = (0..n as u32).collect();
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for (p, _) in positions.iter().zip(used).filter(|(_, &u)| u) {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let diag = crate::norm(crate::sub(hi, lo));
    let tol = WELD_REL * diag;
    if !(tol > 0.0 && tol.is_finite()) {
        return rep;
    }
    // Cell coordinates run from 0 to 1 + diag / width = 2·10⁶ + 1 < 2²¹: three fit a u64.
    const BITS: u32 = 21;
    let width = 5.0 * tol;
    let reach = 1.001 * tol;
    // Truncation of a value ≥ 0 is its floor; it and the clamp are monotone whatever the input.
    let axis = |x: f64, k: usize| (((x - lo[k]) / width + 1.0) as u64).min((1 << BITS) - 1);
    let key = |c: [u64; 3]| (c[0] << (2 * BITS)) | (c[1] << BITS) | c[2];
    let cell = |p: [f64; 3]| key([0, 1, 2].map(|k| axis(p[k], k)));
    let mut cells: Vec<u64> = (0..n)
        .filter(|&i| used[i])
        .map(|i| cell(positions[i]))
        .collect();
    cells.sort_unstable();
    cells.dedup();
    // The vertices kept so far (those welded to none before them), per occupied cell.
    let mut kept: Vec<Vec<u32>> = vec![Vec::new(); cells.len()];
    for i in 0..n {
        if !used[i] {
            continue;
        }
        let p = positions[i];
        // At most two cells per axis in exact arithmetic; three bounds any rounding.
        let first = [0, 1, 2].map(|k| axis(p[k] - reach, k));
        let last = [0, 1, 2].map(|k| axis(p[k] + reach, k).min(first[k] + 2));
        let mut found: Option<u32> = None;
        for cx in first[0]..=last[0] {
            for cy in first[1]..=last[1] {
                for cz in first[2]..=last[2] {
                    if let Ok(id) = cells.binary_search(&key([cx, cy, cz])) {
                        for &j in &kept[id] {
                            let d = crate::norm(crate::sub(positions[j as usize], p));
                            if d <= tol && found.is_none_or(|f| j < f) {
                                found = Some(j);
                            }
                        }
                    }
                }
            }
        }
        match found {
            Some(j) => rep[i] = j,
            None => {
                // Always found: `cells` holds every used vertex's cell.
                if let Ok(own) = cells.binary_search(&cell(p)) {
                    kept[own].push(i as u32);
                }
            }
        }
    }
    rep
}

/// Measures a mesh whose indices are in range. Returns the facts and the per-vertex
/// component labels.
pub fn facts(mesh: &TriMesh) -> (Facts, Vec<u32>) {
    let nv = mesh.positions.len();
    let nf = mesh.faces.len();
    // Half-edges bucketed by their smaller vertex (counting sort, O(F)), each bucket
    // sorted by the larger one with the direction in the low bit: equal keys >> 1 are
    // the faces of one edge. Much faster than one global sort of 3F keys.
    let mut start = vec![0u32; nv + 1];
    for f in &mesh.faces {
        for k in 0..3 {
            let lo = f[k].min(f[(k + 1) % 3]);
            start[lo as usize + 1] += 1;
        }
    }
    for v in 0..nv {
        start[v + 1] += start[v];
    }
    let mut fill = start.clone();
    let mut half = vec![0u64; 3 * nf];
    for f in &mesh.faces {
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            let (lo, hi, fwd) = if a < b { (a, b, 1) } else { (b, a, 0) };
            half[fill[lo as usize] as usize] = (hi as u64) << 1 | fwd;
            fill[lo as usize] += 1;
        }
    }
    drop(fill);
    let mut edges = 0;
    let mut boundary: Vec<u64> = Vec::new();
    let mut nonmanifold_edges = 0;
    let mut inconsistent = 0;
    for lo in 0..nv {
        let bucket = &mut half[start[lo] as usize..start[lo + 1] as usize];
        bucket.sort_unstable();
        let mut i = 0;
        while i < bucket.len() {
            let hi = bucket[i] >> 1;
            let mut j = i + 1;
            while j < bucket.len() && bucket[j] >> 1 == hi {
                j += 1;
            }
            edges += 1;
            match j - i {
                1 => boundary.push((lo as u64) << 32 | hi),
                2 if bucket[i] == bucket[i + 1] => inconsistent += 1,
                2 => {}
                _ => nonmanifold_edges += 1,
            }
            i = j;
        }
    }
    drop(half);

    // Boundary loops: components of the boundary-edge graph.
    let boundary_loops = {
        let mut verts: Vec<u32> = boundary
            .iter()
            .flat_map(|&e| [(e >> 32) as u32, e as u32])
            .collect();
        verts.sort_unstable();
        verts.dedup();
        let id = |v: u32| verts.binary_search(&v).unwrap_or(0);
        let mut uf = UnionFind::new(verts.len());
        for &e in &boundary {
            uf.union(id((e >> 32) as u32), id(e as u32));
        }
        uf.count()
    };

    // Non-manifold vertices: the link (opposite edges of incident faces) is disconnected.
    let nonmanifold_vertices = {
        let mut start = vec![0usize; nv + 1];
        for f in &mesh.faces {
            for &v in f {
                start[v as usize + 1] += 1;
            }
        }
        for v in 0..nv {
            start[v + 1] += start[v];
        }
        let mut fill = start.clone();
        let mut link = vec![[0u32; 2]; 3 * nf];
        for f in &mesh.faces {
            for k in 0..3 {
                let v = f[k] as usize;
                link[fill[v]] = [f[(k + 1) % 3], f[(k + 2) % 3]];
                fill[v] += 1;
            }
        }
        let mut count = 0;
        let mut local: Vec<u32> = Vec::new();
        let mut parent: Vec<usize> = Vec::new();
        for v in 0..nv {
            let l = &link[start[v]..start[v + 1]];
            if l.len() <= 1 {
                continue;
            }
            local.clear();
            let small = l.len() <= 24;
            if small {
                // Typical valence: a linear scan beats sorting.
                for &w in l.iter().flatten() {
                    if !local.contains(&w) {
                        local.push(w);
                    }
                }
            } else {
                local.extend(l.iter().flatten());
                local.sort_unstable();
                local.dedup();
            }
            parent.clear();
            parent.extend(0..local.len());
            let id = |w: u32| {
                if small {
                    local.iter().position(|&x| x == w).unwrap_or(0)
                } else {
                    local.binary_search(&w).unwrap_or(0)
                }
            };
            for &[a, b] in l {
                let (ra, rb) = (root(&mut parent, id(a)), root(&mut parent, id(b)));
                if ra != rb {
                    parent[ra.max(rb)] = ra.min(rb);
                }
            }
            let fans = (0..parent.len())
                .filter(|&i| root(&mut parent, i) == i)
                .count();
            if fans > 1 {
                count += 1;
            }
        }
        count
    };

    let comps = connected_components(mesh);
    let mut component_vertices = vec![0usize; comps.count];
    for &c in &comps.labels {
        component_vertices[c as usize] += 1;
    }
    let (mut total, mut min_a, mut max_a) = (0.0, f64::INFINITY, 0.0f64);
    for f in 0..nf {
        let a = mesh.face_area(f);
        total += a;
        min_a = min_a.min(a);
        max_a = max_a.max(a);
    }
    if nf == 0 {
        min_a = 0.0;
    }
    let (bbox_min, bbox_max) = mesh.bounding_box().unwrap_or(([0.0; 3], [0.0; 3]));
    let facts = Facts {
        vertices: nv,
        faces: nf,
        edges,
        boundary_edges: boundary.len(),
        boundary_loops,
        nonmanifold_edges,
        nonmanifold_vertices,
        inconsistently_oriented_edges: inconsistent,
        components: comps.count,
        component_vertices,
        euler_characteristic: nv as i64 - edges as i64 + nf as i64,
        closed: boundary.is_empty() && nonmanifold_edges == 0,
        total_area: total,
        min_face_area: min_a,
        max_face_area: max_a,
        bbox_min,
        bbox_max,
        bbox_diagonal: crate::norm(crate::sub(bbox_max, bbox_min)),
    };
    (facts, comps.labels)
}

fn root(parent: &mut [usize], mut x: usize) -> usize {
    while parent[x] != x {
        parent[x] = parent[parent[x]];
        x = parent[x];
    }
    x
}

struct UnionFind {
    parent: Vec<usize>,
}

impl UnionFind {
    fn new(n: usize) -> Self {
        UnionFind {
            parent: (0..n).collect(),
        }
    }
    fn find(&mut self, mut x: usize) -> usize {
        while self.parent[x] != x {
            self.parent[x] = self.parent[self.parent[x]];
            x = self.parent[x];
        }
        x
    }
    fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            self.parent[ra.max(rb)] = ra.min(rb);
        }
    }
    fn count(&mut self) -> usize {
        (0..self.parent.len())
            .filter(|&i| self.find(i) == i)
            .count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tetra() -> TriMesh {
        TriMesh::new(
            vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 0.0, 1.0],
            ],
            vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]],
        )
    }

    #[test]
    fn tetra_is_closed_sphere() {
        let (m, r) = clean(tetra()).unwrap();
        assert_eq!(m.face_count(), 4);
        let f = &r.facts;
        assert_eq!((f.vertices, f.edges, f.faces), (4, 6, 4));
        assert_eq!(f.euler_characteristic, 2);
        assert!(f.closed);
        assert_eq!(f.inconsistently_oriented_edges, 0);
        assert_eq!(f.nonmanifold_vertices, 0);
    }

    #[test]
    fn repairs_are_counted_and_map_kept() {
        let mut m = tetra();
        m.positions.insert(0, [9.0, 9.0, 9.0]); // loose vertex 0
        for f in &mut m.faces {
            *f = f.map(|i| i + 1);
        }
        m.faces.push([1, 1, 2]); // repeated index
        m.faces.push([2, 1, 3]); // duplicate of [1,3,2] reversed
        m.positions.push([2.0, 0.0, 0.0]); // 5: collinear with 1 and 2
        m.faces.push([1, 2, 5]);
        let (c, r) = clean(m).unwrap();
        assert_eq!(r.repairs.repeated_index_faces_dropped, 1);
        assert_eq!(r.repairs.duplicate_faces_dropped, 1);
        assert_eq!(r.repairs.zero_area_faces_dropped, 1);
        assert_eq!(r.repairs.unreferenced_vertices_removed, 2);
        assert_eq!(
            r.old_to_new,
            vec![None, Some(0), Some(1), Some(2), Some(3), None]
        );
        assert_eq!(c.faces, tetra().faces);
    }

    #[test]
    fn two_triangles_at_a_vertex_are_nonmanifold() {
        let m = TriMesh::new(
            vec![
                [0.0; 3],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [-1.0, 0.0, 0.0],
                [0.0, -1.0, 0.0],
            ],
            vec![[0, 1, 2], [0, 3, 4]],
        );
        let (_, r) = clean(m).unwrap();
        assert_eq!(r.facts.nonmanifold_vertices, 1);
        assert_eq!(r.facts.boundary_edges, 6);
        assert_eq!(r.facts.boundary_loops, 1);
    }

    #[test]
    fn coordinates_beyond_the_f32_range_are_refused() {
        // 1e100: finite, but the area's norm squares a product of coordinates (1e400).
        let big = |s: f64| {
            TriMesh::new(
                vec![[0.0; 3], [s, 0.0, 0.0], [0.0, s, 0.0]],
                vec![[0, 1, 2]],
            )
        };
        assert!(!big(1e100).face_area(0).is_finite());
        let e = clean(big(1e100)).unwrap_err();
        assert_eq!(e.kind(), crate::ErrorKind::Unsupported, "{e}");
        assert!(e.to_string().contains("vertex 1"), "{e}");
        // The largest f32 still reads, with a finite area.
        let (m, _) = clean(big(f32::MAX as f64)).unwrap();
        assert!(m.total_area().is_finite());
    }
}

#[cfg(test)]
mod weld_tests {
    use crate::{load_bytes, Format};

    #[test]
    fn a_soup_with_near_duplicates_is_welded_and_counted() {
        // Two triangles of a square, each with its own corners; the shared corners differ
        // by 1e-9 (far below 1e-7 of the diagonal), so they weld; a third triangle folds
        // onto a welded edge and loses a corner: dropped as a repeated index.
        let obj =
            b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 0 1e-9\nv 1 1 1e-9\nv 0 1 0\nv 1.0000000001 0 0\n\
f 1 2 3\nf 4 5 6\nf 2 7 3\n";
        let (m, r) = load_bytes(obj, Format::Obj).unwrap();
        assert_eq!(r.repairs.near_vertices_welded, 3, "{:?}", r.repairs);
        assert_eq!(r.repairs.repeated_index_faces_dropped, 1);
        assert_eq!(r.repairs.unreferenced_vertices_removed, 0);
        assert_eq!((m.vertex_count(), m.face_count()), (4, 2));
        assert_eq!(r.facts.boundary_loops, 1);
        assert_eq!(r.old_to_new[3], r.old_to_new[0]);
        // Vertices 1e-3 apart stay apart.
        let far = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0.001 0 0\nv 1 1 0\nf 1 2 3\nf 4 5 3\n";
        let (m, r) = load_bytes(far, Format::Obj).unwrap();
        assert_eq!(r.repairs.near_vertices_welded, 0);
        assert_eq!(m.vertex_count(), 5);
    }

    /// The grid search is the plain definition: each used vertex goes to the first earlier
    /// kept vertex within the tolerance (itself when none), on clusters straddling cells.
    #[test]
    fn weld_near_agrees_with_the_quadratic_definition() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut unit = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut positions = Vec::new();
        for _ in 0..300 {
            // Cluster centres on a coarse lattice; members within ±2 tolerances of them.
            let c = [0, 1, 2].map(|_| (unit() * 4.0).floor());
            for _ in 0..1 + (unit() * 4.0) as usize {
                positions.push(c.map(|x| x + (unit() - 0.5) * 4e-7 * 3f64.sqrt() * 3.0));
            }
        }
        let used: Vec<bool> = (0..positions.len()).map(|i| i % 7 != 3).collect();
        let rep = super::weld_near(&positions, &used);
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for (p, _) in positions.iter().zip(&used).filter(|(_, &u)| u) {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let tol = super::WELD_REL * crate::norm(crate::sub(hi, lo));
        let mut expected: Vec<u32> = (0..positions.len() as u32).collect();
        let mut welded = 0;
        for i in 0..positions.len() {
            if !used[i] {
                continue;
            }
            let near = (0..i).find(|&j| {
                used[j]
                    && expected[j] == j as u32
                    && crate::norm(crate::sub(positions[j], positions[i])) <= tol
            });
            if let Some(j) = near {
                expected[i] = j as u32;
                welded += 1;
            }
        }
        assert!(welded > 100 && welded < positions.len() / 2, "{welded}");
        assert_eq!(rep, expected);
    }
}
