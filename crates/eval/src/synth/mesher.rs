//! Samples a [`Solid`] on a regular grid and extracts its zero level set with
//! fast-surface-nets (naive surface nets: one vertex per sign-changing cell, one quad per
//! sign-changing grid edge, split along the shorter diagonal).
//!
//! Surface nets closes every surface that stays inside the grid, but it is not always
//! manifold: a grid face whose corners alternate in sign (+ - + -) makes a dual edge with
//! four quads, and a cell whose inside (or outside) corners fall apart into two groups
//! puts one vertex on two sheets. Both happen at every saddle of a smooth union (where a
//! limb meets the body, inside a ring), measured: 40 of 72 shapes non-manifold at
//! resolution 40 before this fix. So before meshing, [`make_unambiguous`] mirrors the value
//! of the corner nearest to the surface in each such cell (a move of the surface of at
//! most one cell, only at those saddles) until every cell is one of the
//! configurations for which surface nets makes a single disc. The result is then
//! validated anyway ([`super::check`]).

use fast_surface_nets::ndshape::{RuntimeShape, Shape};
use fast_surface_nets::{surface_nets, SurfaceNetsBuffer};
use heatseek_mesh::TriMesh;

use super::sdf::Solid;

/// Meshes `solid` with grid spacing `h` (world units). The grid covers the solid's bounds
/// plus a margin of the blend width and three cells, so nothing touches its border and
/// every surface comes out closed. Vertices are then moved once along the field gradient
/// onto the zero set (at most half a cell), and faces are oriented outwards.
pub fn mesh_solid(solid: &Solid, h: f64) -> TriMesh {
    let mut grid = sample(solid, h);
    make_unambiguous(&mut grid.values, grid.dims);
    let mut mesh = extract(&grid);
    let raw = mesh.positions.clone();
    for p in &mut mesh.positions {
        *p = project(solid, *p, h);
    }
    // Projection can squash a triangle (two cell vertices on one gradient line land on one
    // point) or flip it; put the corners of such triangles back where surface nets had them.
    for _ in 0..3 {
        let mut reverted = false;
        for f in &mesh.faces {
            let [a, b, c] = f.map(|v| v as usize);
            let n_new = tri_normal(mesh.positions[a], mesh.positions[b], mesh.positions[c]);
            let n_old = tri_normal(raw[a], raw[b], raw[c]);
            let (ln, lo) = (heatseek_mesh::norm(n_new), heatseek_mesh::norm(n_old));
            let bad = ln < 1e-4 * h * h || heatseek_mesh::dot(n_new, n_old) < 0.2 * ln * lo;
            if bad {
                for v in [a, b, c] {
                    if mesh.positions[v] != raw[v] {
                        mesh.positions[v] = raw[v];
                        reverted = true;
                    }
                }
            }
        }
        if !reverted {
            break;
        }
    }
    if signed_volume(&mesh) < 0.0 {
        for f in &mut mesh.faces {
            f.swap(1, 2);
        }
    }
    mesh
}

/// Samples of a field on a regular grid (x fastest).
#[derive(Clone, Debug)]
pub struct Grid {
    /// Values, `dims[0] * dims[1] * dims[2]` of them.
    pub values: Vec<f32>,
    /// Points per axis.
    pub dims: [u32; 3],
    /// Position of sample (0, 0, 0).
    pub lo: [f64; 3],
    /// Spacing.
    pub h: f64,
}

/// Samples `solid` with spacing `h` over its bounds plus a margin of the blend width and
/// three cells (so nothing touches the border and every surface comes out closed).
pub fn sample(solid: &Solid, h: f64) -> Grid {
    let (blo, bhi) = solid.bounds();
    let pad = solid.blend + 3.0 * h;
    // Offset the lattice by irrational fractions of a cell so that the flat and
    // axis-aligned parts of a skeleton (capsules along an axis, box faces) do not fall exactly
    // on grid planes, where surface nets would put the vertices of neighbouring cells on one
    // point.
    let shift = [0.302_775_637, 0.577_215_665, 0.141_421_356];
    let lo: [f64; 3] = [0, 1, 2].map(|i| blo[i] - pad - shift[i] * h);
    let dims: [u32; 3] = [0, 1, 2].map(|i| (((bhi[i] + pad - lo[i]) / h).ceil() as u32 + 1).max(3));
    let shape = RuntimeShape::<u32, 3>::new(dims);
    let mut values = vec![0f32; shape.usize()];
    let eps = (1e-4 * h) as f32;
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                let p = [
                    lo[0] + x as f64 * h,
                    lo[1] + y as f64 * h,
                    lo[2] + z as f64 * h,
                ];
                let mut d = solid.eval(p) as f32;
                // A sample on the surface would put the crossing on the grid point, shared
                // by eight cells; nudge it outwards a little.
                if d.abs() < eps {
                    d = eps;
                }
                values[shape.linearize([x, y, z]) as usize] = d;
            }
        }
    }
    Grid {
        values,
        dims,
        lo,
        h,
    }
}

/// Surface nets on `grid`, positions in world units (faces as surface nets winds them).
pub fn extract(grid: &Grid) -> TriMesh {
    let shape = RuntimeShape::<u32, 3>::new(grid.dims);
    let mut buf = SurfaceNetsBuffer::default();
    surface_nets(
        &grid.values,
        &shape,
        [0; 3],
        grid.dims.map(|d| d - 1),
        &mut buf,
    );
    let positions = buf
        .positions
        .iter()
        .map(|p| [0, 1, 2].map(|i| grid.lo[i] + p[i] as f64 * grid.h))
        .collect();
    let faces = buf
        .indices
        .chunks_exact(3)
        .map(|t| [t[0], t[1], t[2]])
        .collect();
    TriMesh::new(positions, faces)
}

/// Number of cells of `grid` whose configuration is not a single disc ([`good_mask`]).
pub fn bad_cells(values: &[f32], dims: [u32; 3]) -> usize {
    let [nx, ny, nz] = dims.map(|d| d as usize);
    let idx = |x: usize, y: usize, z: usize| x + nx * (y + ny * z);
    let mut bad = 0;
    for z in 0..nz - 1 {
        for y in 0..ny - 1 {
            for x in 0..nx - 1 {
                let mut mask = 0u8;
                for c in 0..8 {
                    if values[idx(x + (c & 1), y + (c >> 1 & 1), z + (c >> 2 & 1))] < 0.0 {
                        mask |= 1 << c;
                    }
                }
                if !good_mask(mask) {
                    bad += 1;
                }
            }
        }
    }
    bad
}

fn tri_normal(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> [f64; 3] {
    heatseek_mesh::cross(heatseek_mesh::sub(b, a), heatseek_mesh::sub(c, a))
}

/// One Newton step of `p` towards the zero set of `solid`, at most `h / 2` long.
fn project(solid: &Solid, p: [f64; 3], h: f64) -> [f64; 3] {
    let e = 0.05 * h;
    let f = solid.eval(p);
    let mut g = [0.0; 3];
    for (i, gi) in g.iter_mut().enumerate() {
        let mut a = p;
        let mut b = p;
        a[i] += e;
        b[i] -= e;
        *gi = (solid.eval(a) - solid.eval(b)) / (2.0 * e);
    }
    let g2 = g[0] * g[0] + g[1] * g[1] + g[2] * g[2];
    if g2.is_nan() || g2 <= 1e-12 || !f.is_finite() {
        return p;
    }
    let mut step = [0, 1, 2].map(|i| f * g[i] / g2);
    let len = (step[0] * step[0] + step[1] * step[1] + step[2] * step[2]).sqrt();
    if len > 0.5 * h {
        step = step.map(|s| s * 0.5 * h / len);
    }
    [p[0] - step[0], p[1] - step[1], p[2] - step[2]]
}

/// Signed volume enclosed by a closed mesh (positive when faces wind counter-clockwise
/// seen from outside).
pub fn signed_volume(mesh: &TriMesh) -> f64 {
    let mut v = 0.0;
    for f in 0..mesh.face_count() {
        let [a, b, c] = mesh.corners(f);
        v += heatseek_mesh::dot(a, heatseek_mesh::cross(b, c));
    }
    v / 6.0
}

/// Whether surface nets meshes a cell with inside-corner mask `mask` (bit `i` set when
/// corner `i = x + 2y + 4z` is inside) as one disc: no face with alternating signs, and
/// the inside corners and the outside corners each connected along cube edges.
fn good_mask(mask: u8) -> bool {
    if mask == 0 || mask == 255 {
        return true;
    }
    let inside = |c: u8| mask >> c & 1 == 1;
    // Faces: fix one axis bit to 0 or 1; the other two bits enumerate the corners in a cycle.
    for axis in 0..3u8 {
        let (a, b) = match axis {
            0 => (1u8, 2u8),
            1 => (0, 2),
            _ => (0, 1),
        };
        for side in 0..2u8 {
            let base = side << axis;
            let c = [base, base | 1 << a, base | 1 << a | 1 << b, base | 1 << b];
            if inside(c[0]) == inside(c[2])
                && inside(c[1]) == inside(c[3])
                && inside(c[0]) != inside(c[1])
            {
                return false;
            }
        }
    }
    for want in [true, false] {
        let members: Vec<u8> = (0..8).filter(|&c| inside(c) == want).collect();
        let mut seen = 1u8 << members[0];
        let mut stack = vec![members[0]];
        while let Some(c) = stack.pop() {
            for bit in 0..3 {
                let d = c ^ (1 << bit);
                if inside(d) == want && seen >> d & 1 == 0 {
                    seen |= 1 << d;
                    stack.push(d);
                }
            }
        }
        if members.iter().any(|&c| seen >> c & 1 == 0) {
            return false;
        }
    }
    true
}

/// Mirrors sample values (v -> -v) until every cell has a [`good_mask`] configuration. In
/// a bad cell it flips the corner nearest the surface among those whose flip makes the
/// cell good (or the nearest overall when no single flip does). After eight sweeps it only
/// flips inside corners to outside, which must end (the inside corners run out), so the
/// loop terminates. Sweeps in a fixed order, so the result is deterministic. Returns the
/// number of flips.
pub fn make_unambiguous(sdf: &mut [f32], dims: [u32; 3]) -> usize {
    let good: Vec<bool> = (0..=255u8).map(good_mask).collect();
    let [nx, ny, nz] = dims.map(|d| d as usize);
    let idx = |x: usize, y: usize, z: usize| x + nx * (y + ny * z);
    let mut flips = 0;
    let mut pass = 0;
    loop {
        let outwards_only = pass >= 8;
        pass += 1;
        let mut changed = false;
        for z in 0..nz - 1 {
            for y in 0..ny - 1 {
                for x in 0..nx - 1 {
                    let corner = |c: usize| idx(x + (c & 1), y + (c >> 1 & 1), z + (c >> 2 & 1));
                    let mut mask = 0u8;
                    for c in 0..8 {
                        if sdf[corner(c)] < 0.0 {
                            mask |= 1 << c;
                        }
                    }
                    if good[mask as usize] {
                        continue;
                    }
                    let allowed = |c: usize| !outwards_only || mask >> c & 1 == 1;
                    let nearest = |cands: &mut dyn Iterator<Item = usize>| {
                        cands.min_by(|&a, &b| sdf[corner(a)].abs().total_cmp(&sdf[corner(b)].abs()))
                    };
                    let fixing = nearest(
                        &mut (0..8).filter(|&c| allowed(c) && good[(mask ^ (1 << c)) as usize]),
                    );
                    let Some(c) = fixing.or_else(|| nearest(&mut (0..8).filter(|&c| allowed(c))))
                    else {
                        continue;
                    };
                    let i = corner(c);
                    let v = sdf[i];
                    sdf[i] = if v < 0.0 {
                        (-v).max(f32::MIN_POSITIVE)
                    } else {
                        -v.max(f32::MIN_POSITIVE)
                    };
                    flips += 1;
                    changed = true;
                }
            }
        }
        if !changed {
            break;
        }
    }
    flips
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mask_table() {
        assert!(good_mask(0b0000_0001));
        assert!(good_mask(0b0000_0011));
        assert!(!good_mask(0b1000_0001), "opposite corners: two sheets");
        assert!(!good_mask(0b0000_1001), "face diagonal: ambiguous face");
        assert!(!good_mask(!0b1000_0001), "outside corners apart");
        assert!(good_mask(0b0000_1111));
        let n = (0..=255u8).filter(|&m| good_mask(m)).count();
        assert!(n > 40 && n < 200, "{n}");
    }
}
