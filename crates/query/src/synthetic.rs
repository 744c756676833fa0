//! Synthetic bag matrices for tests and benchmarks: "give me n bags that look like an
//! index's, without an index".
//!
//! Two families, because the exactness of the search does not depend on the data but its
//! speed does:
//! * [`BagKind::Uniform`]: i.i.d. Dirichlet(1) bags — no structure at all, the worst case
//!   for any bound (intrinsic dimension = V − 1).
//! * [`BagKind::Clustered`]: bags as mixtures of a few "topics" (word distributions) plus
//!   noise, the way a real library's bags sit near a few shape families — low intrinsic
//!   dimension, many near neighbours.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use heatseek_index::{distance, Index, IndexParams, ShapeRecord, Vocabulary};

use crate::engine::BagMatrix;

/// Which synthetic family (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BagKind {
    /// Dirichlet(1): no structure.
    Uniform,
    /// Mixtures of 8 topics (Dirichlet(0.5) each) with 10 % uniform noise.
    Clustered,
}

fn exp1(rng: &mut ChaCha8Rng) -> f64 {
    let u: f64 = rng.random::<f64>();
    -(1.0 - u).ln()
}

/// Gamma(a, 1) for a ≤ 1 via Ahrens–Dieter-free trick: Gamma(a) = Gamma(a+1)·U^(1/a),
/// Gamma(a+1) by Marsaglia–Tsang.
fn gamma(rng: &mut ChaCha8Rng, a: f64) -> f64 {
    if a < 1.0 {
        let u: f64 = rng.random::<f64>();
        return gamma(rng, a + 1.0) * u.max(1e-300).powf(1.0 / a);
    }
    let d = a - 1.0 / 3.0;
    let c = 1.0 / (9.0 * d).sqrt();
    loop {
        // Standard normal by Box–Muller.
        let (u1, u2): (f64, f64) = (rng.random(), rng.random());
        let z = (-2.0 * (1.0 - u1).ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
        let v = (1.0 + c * z).powi(3);
        if v <= 0.0 {
            continue;
        }
        let u: f64 = rng.random();
        if u.ln() < 0.5 * z * z + d - d * v + d * v.ln() {
            return d * v;
        }
    }
}

fn dirichlet(rng: &mut ChaCha8Rng, a: f64, dim: usize) -> Vec<f64> {
    let mut v: Vec<f64> = (0..dim)
        .map(|_| if a == 1.0 { exp1(rng) } else { gamma(rng, a) })
        .collect();
    let s: f64 = v.iter().sum();
    for x in &mut v {
        *x /= s.max(1e-300);
    }
    v
}

/// `n` synthetic bags of dimension `dim` (each sums to 1), keyed by row, from `seed`.
pub fn synthetic_bags(n: usize, dim: usize, kind: BagKind, seed: u64) -> BagMatrix {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut data = Vec::with_capacity(n * dim);
    match kind {
        BagKind::Uniform => {
            for _ in 0..n {
                data.extend(dirichlet(&mut rng, 1.0, dim).into_iter().map(|x| x as f32));
            }
        }
        BagKind::Clustered => {
            let topics: Vec<Vec<f64>> = (0..8).map(|_| dirichlet(&mut rng, 0.5, dim)).collect();
            for _ in 0..n {
                let w = dirichlet(&mut rng, 0.5, topics.len());
                let noise = dirichlet(&mut rng, 1.0, dim);
                let mut bag = vec![0f64; dim];
                for (t, wt) in topics.iter().zip(&w) {
                    for (b, x) in bag.iter_mut().zip(t) {
                        *b += 0.9 * wt * x;
                    }
                }
                for (b, x) in bag.iter_mut().zip(&noise) {
                    *b += 0.1 * x;
                }
                let s: f64 = bag.iter().sum();
                data.extend(bag.iter().map(|x| (x / s) as f32));
            }
        }
    }
    BagMatrix::with_row_keys(dim, data).expect("synthetic bags are finite and well shaped")
}

/// A shape record for tests and benchmarks: shape `i` of `classes` classes (class `i %
/// classes`, a path from both), with id `id` and bag `bag` and nothing else described (one
/// component; no parts, local bags or views; a band that fits).
pub fn synthetic_record(i: usize, classes: usize, id: u32, bag: Vec<f32>) -> ShapeRecord {
    let class = format!("class{}", i % classes.max(1));
    ShapeRecord {
        id,
        path: format!("{class}/shape-{i:04}.obj"),
        class,
        vertices: 10,
        faces: 16,
        components: 1,
        bag,
        parts: Vec::new(),
        local: None,
        band: (-10.0, -2.0),
        fits_window: true,
        content_hash: String::new(),
        views: Vec::new(),
        plane_views: Vec::new(),
        open_boundary: 0.0,
    }
}

/// An index around `shapes` for tests and benchmarks: `params`, a vocabulary of
/// `params.vocab_size` words in a 2-D descriptor space (only its size matters to a search
/// over given bags), and the shapes' idf weights.
pub fn synthetic_index(params: IndexParams, shapes: Vec<ShapeRecord>) -> Index {
    let v = params.vocab_size;
    let samples: Vec<f32> = (0..4 * v)
        .flat_map(|i| [i as f32, (i * i % 17) as f32])
        .collect();
    let vocabulary =
        Vocabulary::train(&samples, 2, &vec![1.0; 4 * v], v, 1).expect("a vocabulary of v words");
    let idf = distance::idf(shapes.iter().map(|s| s.bag.as_slice()), v);
    Index {
        params,
        vocabulary,
        local_vocabulary: None,
        shapes,
        skipped: Vec::new(),
        idf,
    }
}
