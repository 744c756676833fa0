//! Whether a mesh looks noisy: the balance of its bending.
//!
//! A smooth closed surface bends mostly one way (outward): summed over the edges, the
//! dihedral angles at convex edges far outweigh those at concave ones. Vertex noise and
//! spikes bend it both ways at random, so the two sums tend to equal. The balance
//! |convex − concave| / (convex + concave) is 1 for a convex shape, about 0.3 for the
//! shared animal poses, and falls towards 0 with noise. It does not depend on scale, nor
//! (unlike the size of the angles) on how finely the surface is tessellated: a decimated
//! or subdivided smooth mesh keeps its balance. It is the same for a mesh turned inside out.

use heatseek_mesh::{cross, norm, sub, TriMesh};

/// Below this bending balance a mesh counts as noisy ([`looks_noisy`]): the middle of the
/// gap on the development data as first probed (the cat and horse poses and their
/// variants of every noise-free kind at strengths 1, 3, 5: balance ≥ 0.245, ≥ 0.242 at all
/// five; with vertex noise of σ = 0.05 mean edge, the weakest generated: ≤ 0.196;
/// `crates/eval/examples/roughness.rs` prints them).
pub const NOISY_BALANCE: f64 = 0.22;

/// |Σ convex dihedral angles − Σ concave ones| / Σ all, over the edges where two
/// consistently oriented faces meet (they traverse the edge in opposite directions). None
/// when there is no such edge or no bending at all (a plane).
pub fn bending_balance(mesh: &TriMesh) -> Option<f64> {
    let p = |v: u32| mesh.positions[v as usize];
    let normals: Vec<Option<[f64; 3]>> = mesh
        .faces
        .iter()
        .map(|f| {
            let n = cross(sub(p(f[1]), p(f[0])), sub(p(f[2]), p(f[0])));
            let l = norm(n);
            (l > 0.0 && l.is_finite()).then(|| n.map(|x| x / l))
        })
        .collect();
    // Directed edges (from, to, face), sorted so that an edge's two directions are found
    // by binary search.
    let mut directed: Vec<(u32, u32, u32)> = Vec::with_capacity(3 * mesh.faces.len());
    for (fi, f) in mesh.faces.iter().enumerate() {
        for k in 0..3 {
            directed.push((f[k], f[(k + 1) % 3], fi as u32));
        }
    }
    directed.sort_unstable();
    let (mut convex, mut concave) = (0.0f64, 0.0f64);
    for &(a, b, f) in &directed {
        if a > b {
            continue; // Each edge once, from its smaller end.
        }
        // The face on the other side traverses b → a: the only one for a manifold edge.
        let lo = directed.partition_point(|e| (e.0, e.1) < (b, a));
        let others = &directed[lo..];
        if others.is_empty() || (others[0].0, others[0].1) != (b, a) {
            continue;
        }
        if others.len() > 1 && (others[1].0, others[1].1) == (b, a) {
            continue; // Non-manifold: more than one face on the other side.
        }
        let g = others[0].2;
        let (Some(nf), Some(ng)) = (normals[f as usize], normals[g as usize]) else {
            continue;
        };
        let cos: f64 = (0..3).map(|i| nf[i] * ng[i]).sum();
        let angle = cos.clamp(-1.0, 1.0).acos();
        // g's far corner above f's plane: the surface folds towards f's normal (concave).
        let Some(&far) = mesh.faces[g as usize].iter().find(|&&v| v != a && v != b) else {
            continue;
        };
        let height: f64 = (0..3).map(|i| (p(far)[i] - p(a)[i]) * nf[i]).sum();
        if height > 0.0 {
            concave += angle;
        } else {
            convex += angle;
        }
    }
    let total = convex + concave;
    (total > 0.0 && total.is_finite()).then(|| (convex - concave).abs() / total)
}

/// Whether `mesh` bends both ways about equally ([`bending_balance`] below
/// [`NOISY_BALANCE`]): vertex noise or spikes, not a smooth surface.
pub fn looks_noisy(mesh: &TriMesh) -> bool {
    bending_balance(mesh).is_some_and(|b| b < NOISY_BALANCE)
}

#[cfg(test)]
mod tests {
    use super::*;
    use heatseek_mesh::subdivide::icosphere;

    #[test]
    fn a_sphere_is_balanced_one_way_and_noise_takes_it_towards_zero() {
        let sphere = icosphere(3);
        let b = bending_balance(&sphere).unwrap();
        assert!((b - 1.0).abs() < 1e-12, "{b}");
        assert!(!looks_noisy(&sphere));
        // Inside out: the same balance.
        let mut inverted = sphere.clone();
        inverted.faces.iter_mut().for_each(|f| f.swap(1, 2));
        assert!((bending_balance(&inverted).unwrap() - b).abs() < 1e-12);
        // Scaled: the same balance.
        let mut big = sphere.clone();
        heatseek_mesh::transform::scale(&mut big, 1e3);
        assert!((bending_balance(&big).unwrap() - b).abs() < 1e-9);
        // Radial noise of about an edge (edges are 0.16 of the radius) at every vertex.
        let mut noisy = sphere.clone();
        let mut s = 12345u64;
        for q in &mut noisy.positions {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let r = 1.0 + 0.4 * (((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5);
            *q = q.map(|x| x * r);
        }
        let bn = bending_balance(&noisy).unwrap();
        assert!(bn < NOISY_BALANCE, "{bn}");
        assert!(looks_noisy(&noisy));
    }

    #[test]
    fn a_plane_or_an_empty_mesh_has_no_balance() {
        let flat = TriMesh {
            positions: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [1.0, 1.0, 0.0],
                [0.0, 1.0, 0.0],
            ],
            faces: vec![[0, 1, 2], [0, 2, 3]],
        };
        assert_eq!(bending_balance(&flat), None);
        assert_eq!(bending_balance(&TriMesh::default()), None);
        assert!(!looks_noisy(&flat));
    }
}
