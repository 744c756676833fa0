//! The shape classes: each builds a [`Solid`] (capsule skeleton, smooth union) from a pose
//! vector `u` in [-1, 1]^n. Angles come from `u` by linear maps onto ranges chosen so that
//! limbs never touch (a touch would add a handle; the generator checks the genus anyway).
//!
//! Axes: z up, x forward.

use std::f64::consts::PI;

use super::sdf::{Prim, Solid};

/// A shape class: its name, how many pose parameters it reads, its intended topology, and
/// the builder.
pub struct ClassDef {
    /// Name (also the folder name in a written collection).
    pub name: &'static str,
    /// Length of the pose vector.
    pub params: usize,
    /// Intended number of connected components.
    pub components: usize,
    /// Intended genus (sum over components).
    pub genus: usize,
    /// Nominal size (world units): the grid cell is `size / resolution`, the same for
    /// every pose of the class.
    pub size: f64,
    /// Builds the solid for pose vector `u` (length `params`, entries in [-1, 1]).
    pub build: fn(&[f64]) -> Solid,
}

/// Every class, in a fixed order.
pub const CLASSES: &[ClassDef] = &[
    ClassDef {
        name: "quadruped",
        params: 13,
        components: 1,
        genus: 0,
        size: 1.6,
        build: quadruped,
    },
    ClassDef {
        name: "biped",
        params: 14,
        components: 1,
        genus: 0,
        size: 1.5,
        build: biped,
    },
    ClassDef {
        name: "spider",
        params: 24,
        components: 1,
        genus: 0,
        size: 1.7,
        build: spider,
    },
    ClassDef {
        name: "snake",
        params: 6,
        components: 1,
        genus: 0,
        size: 0.9,
        build: snake,
    },
    ClassDef {
        name: "hand",
        params: 10,
        components: 1,
        genus: 0,
        size: 0.96,
        build: hand,
    },
    ClassDef {
        name: "bird",
        params: 11,
        components: 1,
        genus: 0,
        size: 1.2,
        build: bird,
    },
    ClassDef {
        name: "tree",
        params: 12,
        components: 1,
        genus: 0,
        size: 1.06,
        build: tree,
    },
    ClassDef {
        name: "capsule",
        params: 6,
        components: 1,
        genus: 0,
        size: 1.25,
        build: capsule,
    },
    ClassDef {
        name: "dumbbell",
        params: 2,
        components: 1,
        genus: 0,
        size: 1.26,
        build: dumbbell,
    },
    ClassDef {
        name: "ball-on-stand",
        params: 5,
        components: 2,
        genus: 0,
        size: 1.17,
        build: ball_on_stand,
    },
    ClassDef {
        name: "genus2",
        params: 4,
        components: 1,
        genus: 2,
        size: 1.55,
        build: genus2,
    },
    ClassDef {
        name: "ring",
        params: 3,
        components: 1,
        genus: 1,
        size: 1.44,
        build: ring,
    },
];

/// The class called `name`.
pub fn class(name: &str) -> Option<&'static ClassDef> {
    CLASSES.iter().find(|c| c.name == name)
}

type V = [f64; 3];

fn add(a: V, b: V) -> V {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn mul(a: V, s: f64) -> V {
    a.map(|x| x * s)
}
fn unit(a: V) -> V {
    let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    mul(a, 1.0 / n)
}
/// Rotates `v` by `deg` degrees about the unit axis `k` (Rodrigues).
fn rot(v: V, k: V, deg: f64) -> V {
    let (s, c) = (deg * PI / 180.0).sin_cos();
    let kv = k[0] * v[0] + k[1] * v[1] + k[2] * v[2];
    let kxv = [
        k[1] * v[2] - k[2] * v[1],
        k[2] * v[0] - k[0] * v[2],
        k[0] * v[1] - k[1] * v[0],
    ];
    [0, 1, 2].map(|i| v[i] * c + kxv[i] * s + k[i] * kv * (1.0 - c))
}
/// Maps `u` in [-1, 1] linearly onto [lo, hi].
fn lerp(lo: f64, hi: f64, u: f64) -> f64 {
    lo + (hi - lo) * (u.clamp(-1.0, 1.0) + 1.0) * 0.5
}
const X: V = [1.0, 0.0, 0.0];
const Y: V = [0.0, 1.0, 0.0];
const Z: V = [0.0, 0.0, 1.0];

/// Capsules along a chain from `start`, segment `i` of length `len[i]` along `dirs[i]`,
/// radii going linearly through `radii` (one more entry than segments). Returns the end.
fn chain(out: &mut Vec<Prim>, start: V, dirs: &[V], len: &[f64], radii: &[f64]) -> V {
    let mut p = start;
    for i in 0..dirs.len() {
        let q = add(p, mul(unit(dirs[i]), len[i]));
        out.push(Prim::cone(p, q, radii[i], radii[i + 1]));
        p = q;
    }
    p
}

fn quadruped(u: &[f64]) -> Solid {
    let mut p = vec![Prim::cone(
        [-0.45, 0.0, 0.62],
        [0.45, 0.0, 0.66],
        0.17,
        0.15,
    )];
    // Neck and head.
    let neck = rot(
        rot(X, Y, -lerp(25.0, 65.0, u[0])),
        Z,
        lerp(-30.0, 30.0, u[1]),
    );
    let head = chain(&mut p, [0.45, 0.0, 0.68], &[neck], &[0.3], &[0.08, 0.07]);
    p.push(Prim::ball(head, 0.12));
    let snout = unit([neck[0], neck[1], -0.3]);
    p.push(Prim::cone(head, add(head, mul(snout, 0.17)), 0.08, 0.05));
    // Legs: front legs' shins swing forward, hind legs' backward (feet move apart).
    for (i, &(x, y)) in [(0.38f64, 0.1f64), (0.38, -0.1), (-0.38, 0.1), (-0.38, -0.1)]
        .iter()
        .enumerate()
    {
        let front = x > 0.0;
        let swing = lerp(-25.0, 25.0, u[2 + 2 * i]);
        let knee = lerp(0.0, 40.0, u[3 + 2 * i]) * if front { 1.0 } else { -1.0 };
        let splay = 6.0 * y.signum();
        let thigh = rot(rot([0.0, 0.0, -1.0], X, splay), Y, -swing);
        let shin = rot(thigh, Y, -knee);
        let foot = chain(
            &mut p,
            [x, y, 0.58],
            &[thigh, shin],
            &[0.3, 0.3],
            &[0.065, 0.05, 0.045],
        );
        p.push(Prim::ball(foot, 0.05));
    }
    // Tail.
    let t1 = rot(
        rot([-1.0, 0.0, 0.0], Y, lerp(-40.0, 20.0, u[10])),
        Z,
        lerp(-30.0, 30.0, u[12]),
    );
    let t2 = rot(t1, Y, lerp(-30.0, 30.0, u[11]));
    chain(
        &mut p,
        [-0.55, 0.0, 0.68],
        &[t1, t2],
        &[0.2, 0.2],
        &[0.045, 0.037, 0.03],
    );
    Solid {
        parts: vec![p],
        blend: 0.06,
    }
}

fn biped(u: &[f64]) -> Solid {
    let mut p = vec![
        Prim::cone([0.0, 0.0, 0.95], [0.0, 0.0, 1.35], 0.14, 0.16),
        Prim::capsule([0.0, -0.1, 0.92], [0.0, 0.1, 0.92], 0.1),
        Prim::capsule([0.0, -0.22, 1.38], [0.0, 0.22, 1.38], 0.07),
        Prim::capsule([0.0, 0.0, 1.4], [0.0, 0.0, 1.5], 0.06),
    ];
    let head = add(
        [0.0, 0.0, 1.5],
        mul(
            rot(
                rot(Z, Y, lerp(-20.0, 20.0, u[0])),
                X,
                lerp(-15.0, 15.0, u[1]),
            ),
            0.12,
        ),
    );
    p.push(Prim::ball(head, 0.12));
    for (i, side) in [1.0f64, -1.0].iter().enumerate() {
        let o = 2 + 3 * i;
        // Arm: abduct outwards, flex forward/back, bend the elbow forward.
        let upper = rot(
            rot([0.0, 0.0, -1.0], X, side * lerp(25.0, 80.0, u[o])),
            Y,
            lerp(-45.0, 45.0, u[o + 1]),
        );
        let fore = rot(upper, Y, lerp(0.0, 80.0, u[o + 2]));
        let hand = chain(
            &mut p,
            [0.0, 0.24 * side, 1.38],
            &[upper, fore],
            &[0.3, 0.28],
            &[0.055, 0.045, 0.035],
        );
        p.push(Prim::ball(hand, 0.05));
        // Leg: abduct a little, flex at the hip, bend the knee backwards, foot forwards.
        let o = 8 + 3 * i;
        let thigh = rot(
            rot([0.0, 0.0, -1.0], X, side * lerp(3.0, 15.0, u[o])),
            Y,
            lerp(-35.0, 35.0, u[o + 1]),
        );
        let shin = rot(thigh, Y, -lerp(0.0, 60.0, u[o + 2]));
        let ankle = chain(
            &mut p,
            [0.0, 0.1 * side, 0.9],
            &[thigh, shin],
            &[0.42, 0.42],
            &[0.075, 0.06, 0.045],
        );
        p.push(Prim::cone(
            ankle,
            add(ankle, [0.13, 0.0, -0.02]),
            0.045,
            0.035,
        ));
    }
    Solid {
        parts: vec![p],
        blend: 0.06,
    }
}

fn spider(u: &[f64]) -> Solid {
    let mut p = vec![
        Prim::capsule([0.15, 0.0, 0.3], [0.05, 0.0, 0.3], 0.14),
        Prim::capsule([-0.02, 0.0, 0.31], [-0.3, 0.0, 0.34], 0.06),
        Prim::cone([-0.45, 0.0, 0.38], [-0.62, 0.0, 0.4], 0.19, 0.14),
    ];
    let yaws = [32.0, 62.0, 95.0, 128.0];
    let mut k = 0;
    for side in [1.0f64, -1.0] {
        for &yaw in &yaws {
            let a = side * (yaw + lerp(-6.0, 6.0, u[k]));
            let out = rot(X, Z, a);
            let axis = rot(Y, Z, a); // horizontal, perpendicular to `out`
            let femur = rot(out, axis, -lerp(30.0, 55.0, u[k + 1]));
            let tibia = rot(out, axis, lerp(45.0, 75.0, u[k + 2]));
            let root = add([0.1, 0.0, 0.3], mul(out, 0.1));
            let tip = chain(
                &mut p,
                root,
                &[femur, tibia],
                &[0.35, 0.45],
                &[0.05, 0.042, 0.032],
            );
            p.push(Prim::ball(tip, 0.034));
            k += 3;
        }
    }
    Solid {
        parts: vec![p],
        blend: 0.05,
    }
}

fn snake(u: &[f64]) -> Solid {
    let mut p = vec![Prim::ball([0.0, 0.0, 0.0], 0.075)];
    p.push(Prim::cone([0.0, 0.0, 0.0], [0.1, 0.0, 0.0], 0.06, 0.03));
    let amp = lerp(12.0, 30.0, u[0]);
    let freq = lerp(0.35, 0.8, u[1]);
    let phase = u[2] * PI;
    let pamp = lerp(0.0, 10.0, u[3]);
    let pfreq = lerp(0.3, 0.7, u[4]);
    let pphase = u[5] * PI;
    let n = 14;
    let mut dir = [-1.0, 0.0, 0.0];
    let mut pos = [0.0, 0.0, 0.0];
    for i in 0..n {
        let t = i as f64;
        dir = rot(dir, Z, amp * (freq * t + phase).sin());
        let side = unit([dir[1], -dir[0], 0.0]);
        dir = unit(rot(dir, side, pamp * (pfreq * t + pphase).sin()));
        let r0 = 0.07 - 0.035 * t / n as f64;
        let r1 = 0.07 - 0.035 * (t + 1.0) / n as f64;
        pos = chain(&mut p, pos, &[dir], &[0.12], &[r0, r1]);
    }
    Solid {
        parts: vec![p],
        blend: 0.04,
    }
}

fn hand(u: &[f64]) -> Solid {
    let mut p = vec![Prim::RoundBox {
        center: [0.0, 0.0, 0.0],
        half: [0.17, 0.17, 0.025],
        round: 0.04,
    }];
    let spreads = [-12.0, -4.0, 4.0, 12.0];
    let lengths = [
        [0.14, 0.1, 0.07],
        [0.16, 0.11, 0.08],
        [0.15, 0.1, 0.08],
        [0.12, 0.08, 0.06],
    ];
    for f in 0..4 {
        let s = spreads[f] + lerp(-3.0, 3.0, u[2 * f]);
        let curl = lerp(0.0, 1.0, u[2 * f + 1]);
        let d0 = rot(X, Z, s);
        let axis = rot(Y, Z, s);
        let d1 = rot(d0, axis, 45.0 * curl);
        let d2 = rot(d1, axis, 55.0 * curl);
        let d3 = rot(d2, axis, 40.0 * curl);
        let root = [0.2, -0.165 + 0.11 * f as f64, 0.0];
        p.push(Prim::capsule([0.12, root[1], 0.0], root, 0.045));
        let tip = chain(
            &mut p,
            root,
            &[d1, d2, d3],
            &lengths[f],
            &[0.042, 0.037, 0.033, 0.03],
        );
        let _ = tip;
    }
    // Thumb: from the palm's side, pointing out and forward; it swings and bends.
    let base = unit(rot([0.6, -0.8, 0.0], Z, lerp(-15.0, 15.0, u[8])));
    let axis = unit([base[1], -base[0], 0.0]);
    let t1 = rot(base, axis, -lerp(0.0, 40.0, u[9]));
    let t2 = rot(t1, axis, -lerp(0.0, 40.0, u[9]));
    chain(
        &mut p,
        [0.02, -0.2, 0.0],
        &[base, t1, t2],
        &[0.1, 0.1, 0.08],
        &[0.055, 0.048, 0.04, 0.035],
    );
    Solid {
        parts: vec![p],
        blend: 0.04,
    }
}

fn bird(u: &[f64]) -> Solid {
    let mut p = vec![Prim::cone([-0.3, 0.0, 0.5], [0.2, 0.0, 0.55], 0.11, 0.16)];
    let neck = rot(
        rot(X, Y, -lerp(30.0, 70.0, u[0])),
        Z,
        lerp(-25.0, 25.0, u[1]),
    );
    let head = chain(&mut p, [0.25, 0.0, 0.58], &[neck], &[0.17], &[0.08, 0.07]);
    p.push(Prim::ball(head, 0.1));
    let beak = unit([neck[0] + 0.8, neck[1], 0.0]);
    p.push(Prim::cone(head, add(head, mul(beak, 0.2)), 0.045, 0.01));
    for (i, side) in [1.0f64, -1.0].iter().enumerate() {
        let o = 2 + 3 * i;
        let up = lerp(-30.0, 50.0, u[o]);
        let sweep = lerp(-20.0, 20.0, u[o + 1]);
        let hum = rot(rot([0.0, *side, 0.0], X, side * up), Z, -side * sweep);
        let fold = rot(hum, Z, side * lerp(0.0, 70.0, u[o + 2]));
        let tip = chain(
            &mut p,
            [0.1, 0.12 * side, 0.6],
            &[hum, fold],
            &[0.35, 0.35],
            &[0.055, 0.042, 0.03],
        );
        let _ = tip;
        let leg = rot([0.0, 0.0, -1.0], Y, lerp(-30.0, 20.0, u[9 + i]));
        let shin = rot(leg, Y, 40.0);
        let foot = chain(
            &mut p,
            [0.0, 0.07 * side, 0.42],
            &[leg, shin],
            &[0.15, 0.15],
            &[0.035, 0.032, 0.028],
        );
        p.push(Prim::cone(foot, add(foot, [0.08, 0.0, 0.0]), 0.028, 0.022));
    }
    let tp = lerp(-25.0, 25.0, u[8]);
    for dy in [-0.35, 0.0, 0.35] {
        let d = rot(unit([-1.0, dy, 0.0]), Y, tp);
        chain(&mut p, [-0.32, 0.0, 0.5], &[d], &[0.26], &[0.035, 0.022]);
    }
    Solid {
        parts: vec![p],
        blend: 0.05,
    }
}

fn tree(u: &[f64]) -> Solid {
    let mut p = vec![Prim::cone([0.0, 0.0, -0.02], [0.0, 0.0, 0.1], 0.14, 0.09)];
    let trunk = rot(rot(Z, X, lerp(-8.0, 8.0, u[0])), Y, lerp(-8.0, 8.0, u[1]));
    let top = chain(&mut p, [0.0, 0.0, 0.0], &[trunk], &[0.5], &[0.09, 0.07]);
    let leader = rot(trunk, X, lerp(-10.0, 10.0, u[2]));
    chain(&mut p, top, &[leader], &[0.3], &[0.055, 0.03]);
    for b in 0..3 {
        let yaw = 120.0 * b as f64 + lerp(-20.0, 20.0, u[3 + 3 * b]);
        let pitch = lerp(30.0, 55.0, u[4 + 3 * b]);
        let out = rot(X, Z, yaw);
        let axis = rot(Y, Z, yaw);
        let d = rot(Z, axis, pitch);
        let _ = out;
        let end = chain(&mut p, top, &[d], &[0.35], &[0.055, 0.04]);
        let spread = lerp(25.0, 45.0, u[5 + 3 * b]);
        for s in [-1.0, 1.0] {
            let sd = rot(rot(Z, axis, pitch + 10.0), Z, s * spread);
            chain(&mut p, end, &[sd], &[0.25], &[0.036, 0.02]);
        }
    }
    Solid {
        parts: vec![p],
        blend: 0.04,
    }
}

fn capsule(u: &[f64]) -> Solid {
    let mut p = Vec::new();
    let mut dir = X;
    let mut pos = [0.0; 3];
    for i in 0..4 {
        if i > 0 {
            dir = rot(
                rot(dir, Z, lerp(-15.0, 15.0, u[2 * (i - 1)])),
                Y,
                lerp(-15.0, 15.0, u[2 * (i - 1) + 1]),
            );
        }
        pos = chain(&mut p, pos, &[dir], &[0.28], &[0.15, 0.15]);
    }
    Solid {
        parts: vec![p],
        blend: 0.05,
    }
}

fn dumbbell(u: &[f64]) -> Solid {
    let mut p = vec![Prim::ball([0.0; 3], 0.22)];
    let d1 = X;
    let d2 = rot(
        rot(X, Z, lerp(-35.0, 35.0, u[0])),
        Y,
        lerp(-35.0, 35.0, u[1]),
    );
    let end = chain(
        &mut p,
        [0.0; 3],
        &[d1, d2],
        &[0.38, 0.38],
        &[0.06, 0.06, 0.06],
    );
    p.push(Prim::ball(end, 0.22));
    Solid {
        parts: vec![p],
        blend: 0.05,
    }
}

fn ball_on_stand(u: &[f64]) -> Solid {
    let mut stand = vec![Prim::RoundBox {
        center: [0.0, 0.0, 0.04],
        half: [0.22, 0.22, 0.015],
        round: 0.03,
    }];
    let pole = rot(
        rot(Z, X, lerp(-10.0, 10.0, u[0])),
        Y,
        lerp(-10.0, 10.0, u[1]),
    );
    let top = chain(
        &mut stand,
        [0.0, 0.0, 0.05],
        &[pole],
        &[0.55],
        &[0.045, 0.045],
    );
    stand.push(Prim::ball(top, 0.07));
    let r = 0.2;
    let gap = lerp(0.09, 0.15, u[4]);
    let c = add(
        top,
        [
            lerp(-0.05, 0.05, u[2]),
            lerp(-0.05, 0.05, u[3]),
            0.07 + gap + r,
        ],
    );
    Solid {
        parts: vec![stand, vec![Prim::ball(c, r)]],
        blend: 0.04,
    }
}

/// A polygonal loop of capsules: `n` points `f(theta)`, consecutive ones joined.
fn loop_of(p: &mut Vec<Prim>, n: usize, r: f64, f: impl Fn(f64) -> V) {
    let pts: Vec<V> = (0..n).map(|i| f(2.0 * PI * i as f64 / n as f64)).collect();
    for i in 0..n {
        p.push(Prim::capsule(pts[i], pts[(i + 1) % n], r));
    }
}

fn genus2(u: &[f64]) -> Solid {
    let mut p = Vec::new();
    let fold = lerp(-40.0, 40.0, u[0]);
    let twist = lerp(-20.0, 20.0, u[1]);
    let e1 = lerp(0.85, 1.15, u[2]);
    let e2 = lerp(0.85, 1.15, u[3]);
    loop_of(&mut p, 16, 0.085, |t| {
        [-0.3 + 0.33 * t.cos(), 0.33 * e1 * t.sin(), 0.0]
    });
    loop_of(&mut p, 16, 0.085, |t| {
        let q = [0.3 - 0.33 * t.cos(), 0.33 * e2 * t.sin(), 0.0];
        rot(rot(q, Y, fold), X, twist)
    });
    Solid {
        parts: vec![p],
        blend: 0.04,
    }
}

fn ring(u: &[f64]) -> Solid {
    let mut p = Vec::new();
    let a = lerp(0.0, 0.15, u[0]);
    let e = lerp(0.8, 1.2, u[1]);
    let ph = u[2] * PI;
    loop_of(&mut p, 16, 0.1, |t| {
        [0.4 * t.cos(), 0.4 * e * t.sin(), a * (2.0 * t + ph).sin()]
    });
    Solid {
        parts: vec![p],
        blend: 0.04,
    }
}
