//! Implicit fairing (Desbrun, Meyer, Schröder & Barr 1999): one backward-Euler step of
//! mean-curvature flow, `(A + h W) x' = A x` per coordinate, with the operator's own
//! stiffness W and lumped mass A.
//!
//! Why: vertex noise and spikes are the highest frequencies of a surface, and the heat
//! kernel's small times — where SI-HKS tells vertices apart — see little else on a noisy
//! mesh. One implicit step of length h damps a mode of frequency λ by 1/(1 + hλ), so detail
//! finer than about √h goes and the shape above it stays. With h a fixed fraction of the
//! surface's area the step is scale invariant (W is unchanged by scaling, A and h scale
//! alike) and does not depend on the tessellation.
//!
//! The solve is Jacobi-preconditioned conjugate gradients, sequential: the same input
//! gives the same bits for any thread count, and a mesh scaled by a power of two gives
//! the faired mesh scaled by it exactly (every quantity scales by a power of two).

use crate::Laplacian;

/// Relative residual at which the conjugate-gradient solve stops.
const TOLERANCE: f64 = 1e-12;
/// Iteration cap; (A + hW) is well conditioned for the small steps fairing takes (the
/// default step converges in tens of iterations on the shared meshes).
const MAX_ITERATIONS: usize = 1000;

/// `positions` after one implicit fairing step of length `h` (in the units of the mass:
/// area) under `lap`, the operator of the same vertices. A vertex without positive finite
/// mass (a point in no local triangle of a cloud) gets the mean mass as its inertia, so the
/// system stays positive definite. Returns the positions unchanged when `h` is not positive
/// and finite, when no vertex has mass, or when the solve produces a non-finite value.
pub fn implicit_fairing(positions: &[[f64; 3]], lap: &Laplacian, h: f64) -> Vec<[f64; 3]> {
    let n = lap.len();
    let good = |m: &f64| *m > 0.0 && m.is_finite();
    let (sum, count) = lap
        .mass
        .iter()
        .filter(|m| good(m))
        .fold((0.0, 0usize), |(s, c), m| (s + m, c + 1));
    if !(h > 0.0 && h.is_finite()) || n != positions.len() || count == 0 {
        return positions.to_vec();
    }
    let mean = sum / count as f64;
    let mass: Vec<f64> = lap
        .mass
        .iter()
        .map(|m| if good(m) { *m } else { mean })
        .collect();
    let w = &lap.stiffness;
    let mut diag = mass.clone();
    for (col, v) in w.outer_iterator().enumerate() {
        if let Some(&a) = v.get(col) {
            diag[col] += h * a;
        }
    }
    let apply = |x: &[f64], y: &mut [f64]| {
        for ((yi, m), xi) in y.iter_mut().zip(&mass).zip(x) {
            *yi = m * xi;
        }
        for (col, v) in w.outer_iterator().enumerate() {
            let xc = h * x[col];
            for (row, &a) in v.iter() {
                y[row] += a * xc;
            }
        }
    };
    let mut out = positions.to_vec();
    for c in 0..3 {
        let x0: Vec<f64> = positions.iter().map(|p| p[c]).collect();
        let b: Vec<f64> = x0.iter().zip(&mass).map(|(x, m)| x * m).collect();
        let x = conjugate_gradients(&apply, &diag, &b, x0);
        if !x.iter().all(|v| v.is_finite()) {
            return positions.to_vec();
        }
        for (p, v) in out.iter_mut().zip(&x) {
            p[c] = *v;
        }
    }
    out
}

/// Solves `M x = b` for the SPD operator `apply` with the Jacobi preconditioner `diag`,
/// starting from `x`.
fn conjugate_gradients(
    apply: &impl Fn(&[f64], &mut [f64]),
    diag: &[f64],
    b: &[f64],
    mut x: Vec<f64>,
) -> Vec<f64> {
    let n = b.len();
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let precondition = |r: &[f64], z: &mut [f64]| {
        for ((zi, ri), d) in z.iter_mut().zip(r).zip(diag) {
            *zi = if *d > 0.0 { ri / d } else { *ri };
        }
    };
    let mut ax = vec![0.0; n];
    apply(&x, &mut ax);
    let mut r: Vec<f64> = b.iter().zip(&ax).map(|(b, a)| b - a).collect();
    let mut z = vec![0.0; n];
    precondition(&r, &mut z);
    let mut p = z.clone();
    let mut rz = dot(&r, &z);
    let stop = TOLERANCE * dot(b, b).sqrt();
    let mut ap = vec![0.0; n];
    for _ in 0..MAX_ITERATIONS {
        if dot(&r, &r).sqrt() <= stop {
            break;
        }
        apply(&p, &mut ap);
        let pap = dot(&p, &ap);
        if !(pap > 0.0 && pap.is_finite()) {
            break;
        }
        let alpha = rz / pap;
        for i in 0..n {
            x[i] += alpha * p[i];
            r[i] -= alpha * ap[i];
        }
        precondition(&r, &mut z);
        let rz_next = dot(&r, &z);
        let beta = rz_next / rz;
        rz = rz_next;
        for i in 0..n {
            p[i] = z[i] + beta * p[i];
        }
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{laplacian, MassKind};
    use heatseek_mesh::subdivide::icosphere;

    fn rms_radius_spread(p: &[[f64; 3]]) -> f64 {
        let r: Vec<f64> = p
            .iter()
            .map(|q| (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt())
            .collect();
        let mean = r.iter().sum::<f64>() / r.len() as f64;
        (r.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / r.len() as f64).sqrt() / mean
    }

    #[test]
    fn a_step_removes_vertex_noise_and_keeps_the_shape() {
        let mut m = icosphere(4);
        let mut s = 12345u64;
        for p in &mut m.positions {
            for x in p.iter_mut() {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                *x += 0.01 * (((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5);
            }
        }
        let before = rms_radius_spread(&m.positions);
        let lap = laplacian(&m, MassKind::Barycentric);
        let area: f64 = lap.mass.iter().sum();
        let out = implicit_fairing(&m.positions, &lap, 1e-4 * area);
        let after = rms_radius_spread(&out);
        assert!(after < 0.7 * before, "noise {before} -> {after}");
        let mean_r = out
            .iter()
            .map(|q| (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt())
            .sum::<f64>()
            / out.len() as f64;
        assert!((mean_r - 1.0).abs() < 0.01, "the sphere shrank to {mean_r}");
    }

    #[test]
    fn scaling_by_a_power_of_two_scales_the_result_exactly() {
        let m = icosphere(2);
        let lap = laplacian(&m, MassKind::Barycentric);
        let out = implicit_fairing(&m.positions, &lap, 1e-3 * lap.mass.iter().sum::<f64>());
        let mut big = m.clone();
        heatseek_mesh::transform::scale(&mut big, 8.0);
        let lap_big = laplacian(&big, MassKind::Barycentric);
        let out_big = implicit_fairing(
            &big.positions,
            &lap_big,
            1e-3 * lap_big.mass.iter().sum::<f64>(),
        );
        for (a, b) in out.iter().zip(&out_big) {
            for c in 0..3 {
                assert_eq!(a[c] * 8.0, b[c]);
            }
        }
    }

    #[test]
    fn no_step_or_no_mass_changes_nothing_and_a_massless_vertex_is_no_singularity() {
        let m = icosphere(1);
        let mut lap = laplacian(&m, MassKind::Barycentric);
        assert_eq!(implicit_fairing(&m.positions, &lap, 0.0), m.positions);
        assert_eq!(implicit_fairing(&m.positions, &lap, f64::NAN), m.positions);
        lap.mass[3] = 0.0;
        let out = implicit_fairing(&m.positions, &lap, 1e-2);
        assert!(out.iter().flatten().all(|x| x.is_finite()));
        assert_ne!(out, m.positions);
        lap.mass.iter_mut().for_each(|x| *x = 0.0);
        assert_eq!(implicit_fairing(&m.positions, &lap, 1e-3), m.positions);
    }
}
