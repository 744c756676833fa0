//! The distances between two shapes' signatures that `explore` compares, and the
//! rules built from them (parts, pieces, views, re-ranking).

/// Everything a distance may look at for one shape and one descriptor.
#[derive(Clone, Default)]
pub(crate) struct Sig {
    pub(crate) bag: Vec<f32>,
    /// (area fraction, bag) per described component.
    pub(crate) parts: Vec<(f32, Vec<f32>)>,
    /// log of the first normalised eigenvalues of the largest component.
    pub(crate) dna: Vec<f32>,
    /// Spatially-sensitive bags (Shape Google's SS-BoF, Fᵀ A K_t A F, upper triangle,
    /// summing to 1), one per time of [`SS_TIMES`].
    pub(crate) ss: Vec<Vec<f32>>,
    /// [`NN_DENSE`] descriptor rows drawn area-weighted (stratified over the cumulative
    /// area in vertex order), scaled as the words see them; every [`NN_SPARSE_STEP`]-th is
    /// the sparse sample. For the nearest-neighbour (NBNN-style) distances.
    pub(crate) pts: Vec<f32>,
    pub(crate) dim: usize,
}

pub(crate) const NN_DENSE: usize = 512;
pub(crate) const NN_SPARSE_STEP: usize = 8;

/// Mean over `a`'s sparse rows of the distance to the nearest of `b`'s dense rows: how well
/// `b` explains `a`, whatever `b` has beyond it.
pub(crate) fn explained(a: &Sig, b: &Sig) -> f32 {
    let d = a.dim;
    let (mut sum, mut n) = (0.0f32, 0usize);
    for x in a.pts.chunks_exact(d).step_by(NN_SPARSE_STEP) {
        let mut best = f32::INFINITY;
        for y in b.pts.chunks_exact(d) {
            let mut s = 0.0f32;
            for k in 0..d {
                let t = x[k] - y[k];
                s += t * t;
            }
            best = best.min(s);
        }
        sum += best.sqrt();
        n += 1;
    }
    if n == 0 {
        f32::INFINITY
    } else {
        sum / n as f32
    }
}

thread_local! {
    /// Set while `gate3` ranks a query in pieces (see [`l1`]).
    pub(crate) static IN_PIECES_RULE: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// The bag distance every recipe uses: L1, or with EXPLORE_BAGDIST=hel the squared
/// Hellinger distance Σ (√a − √b)², or =chi the χ² distance Σ (a − b)² / (a + b) (all three
/// in [0, 2] for bags that sum to 1).
/// A mode ending in 1 (`hel1`, `chi1`) keeps L1 inside `gate3`'s rule for queries in pieces.
pub(crate) fn l1(a: &[f32], b: &[f32]) -> f32 {
    static MODE: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    let mode = MODE.get_or_init(|| std::env::var("EXPLORE_BAGDIST").unwrap_or_default());
    let plain = mode.ends_with('1') && IN_PIECES_RULE.with(|p| p.get());
    match if plain {
        ""
    } else {
        mode.trim_end_matches('1')
    } {
        "hel" => a
            .iter()
            .zip(b)
            .map(|(x, y)| (x.max(0.0).sqrt() - y.max(0.0).sqrt()).powi(2))
            .sum(),
        // The product's Hellinger distance (`Distance::Hellinger`): the square root of
        // "hel". Same rankings, but sums of distances (query expansion) differ.
        "hels" => a
            .iter()
            .zip(b)
            .map(|(x, y)| (x.max(0.0).sqrt() - y.max(0.0).sqrt()).powi(2))
            .sum::<f32>()
            .sqrt(),
        "chi" => a
            .iter()
            .zip(b)
            .map(|(x, y)| {
                let s = x + y;
                if s > 0.0 {
                    (x - y) * (x - y) / s
                } else {
                    0.0
                }
            })
            .sum(),
        _ => a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum(),
    }
}

pub(crate) fn dna_dist(a: &[f32], b: &[f32]) -> f32 {
    let n = a.len().min(b.len()).max(1);
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f32>() / n as f32
}

/// Distance recipes.
pub(crate) fn distance(name: &str, q: &Sig, l: &Sig) -> f32 {
    let whole = l1(&q.bag, &l.bag);
    let part = |pen: f32| {
        let mut best = whole;
        for (w, b) in &q.parts {
            best = best.min(l1(b, &l.bag) + pen * (1.0 - w));
        }
        for (w, b) in &l.parts {
            best = best.min(l1(&q.bag, b) + pen * (1.0 - w));
        }
        best
    };
    match name {
        "l1" => whole,
        "contain" => contain(&q.bag, &l.bag).min(contain(&l.bag, &q.bag)),
        "part-contain" => {
            let mut best = contain(&q.bag, &l.bag).min(contain(&l.bag, &q.bag));
            for (_, b) in &q.parts {
                best = best.min(contain(b, &l.bag));
            }
            for (_, b) in &l.parts {
                best = best.min(contain(b, &q.bag));
            }
            best
        }
        // partP: part-aware, a part of area fraction w costs P · (1 − w) more.
        n if n.starts_with("part") && n[4..].parse::<f32>().is_ok() => {
            part(n[4..].parse().unwrap())
        }
        "dna" => dna_dist(&q.dna, &l.dna),
        "nnq" => explained(q, l),
        "nnl" => explained(l, q),
        "nnmin" => explained(q, l).min(explained(l, q)),
        "nnsum" => explained(q, l) + explained(l, q),
        "l1+dna" => whole + 1.0 * dna_dist(&q.dna, &l.dna),
        "l1+.3dna" => whole + 0.3 * dna_dist(&q.dna, &l.dna),
        "part.5+.3dna" => part(0.5) + 0.3 * dna_dist(&q.dna, &l.dna),
        n if n.starts_with("ss") => {
            // ss{i}  : the SS-BoF at SS_TIMES[i] alone;
            // ss{i}+ : part0 + that SS-BoF's L1 distance.
            let i: usize = n[2..3].parse().unwrap();
            let d = l1(&q.ss[i], &l.ss[i]);
            if n.ends_with('+') {
                part(0.0) + d
            } else {
                d
            }
        }
        _ => panic!("unknown distance {name}"),
    }
}

pub(crate) const DISTANCES: [&str; 8] = [
    "l1",
    "part0",
    "contain",
    "part-contain",
    "nnq",
    "nnl",
    "nnmin",
    "nnsum",
];

/// How much of `q`'s mass `l` does not explain when only a share f of the shape is
/// present: min over f of Σ max(0, f·q − l) + (1 − f)/2 (f = 1: half the L1 distance).
/// The local hypothesis of `gate3` for a query in pieces: `part0` L1 between the local
/// whole bags, `scaleF` F × that L1, anything else containment in both directions.
pub(crate) fn local_term(d2: &str, q: &Sig, l: &Sig) -> f32 {
    if d2 == "part0" {
        distance("l1", q, l)
    } else if let Some(f) = d2.strip_prefix("scale") {
        f.parse::<f32>().unwrap() * l1(&q.bag, &l.bag)
    } else {
        distance("contain", q, l)
    }
}

/// min over f of Σ max(0, f·q − l) + (1 − f)/2. For bags that sum to 1 this is
/// ½ min over f of ‖f·q − l‖₁ (Σ max(0, x) = (‖x‖₁ + Σ x)/2 and Σ (f·q − l) = f − 1).
/// k-reciprocal re-ranking (Zhong et al., CVPR 2017) of one query's candidates, for
/// `EXPLORE_KR`. `matrix[x][y]`: the rule's distance with x as the query; `sorted[x]`: every
/// other entry, nearest to x first; `in_u`: the entries of this query's universe (its
/// candidates and itself: its own excluded variants never count, as a library would not
/// hold them). Returns (1 − λ)·Jaccard + λ·d(q, ·) for every entry (unused outside `in_u`).
pub(crate) fn k_reciprocal(
    matrix: &[Vec<f32>],
    sorted: &[Vec<usize>],
    q: usize,
    in_u: &[bool],
    (k1, k2, lambda): (usize, usize, f32),
) -> Vec<f32> {
    let n = matrix.len();
    let knn = |x: usize, k: usize| -> Vec<usize> {
        std::iter::once(x)
            .chain(sorted[x].iter().copied().filter(|&y| in_u[y]))
            .take(k + 1)
            .collect()
    };
    let universe: Vec<usize> = (0..n).filter(|&x| in_u[x]).collect();
    let mut near1: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut near_h: Vec<Vec<usize>> = vec![Vec::new(); n];
    for &x in &universe {
        near1[x] = knn(x, k1);
        near_h[x] = knn(x, k1.div_ceil(2));
    }
    let reciprocal = |x: usize, near: &[Vec<usize>]| -> Vec<usize> {
        near[x]
            .iter()
            .copied()
            .filter(|&y| near[y].contains(&x))
            .collect()
    };
    // V_x over R*(x): exp(−d), summing to 1; sparse (entry, weight).
    let mut v: Vec<Vec<(usize, f32)>> = vec![Vec::new(); n];
    for &x in &universe {
        let r = reciprocal(x, &near1);
        let mut set = r.clone();
        for &c in &r {
            let rc = reciprocal(c, &near_h);
            let common = rc.iter().filter(|y| r.contains(y)).count();
            if 3 * common > 2 * rc.len() {
                for y in rc {
                    if !set.contains(&y) {
                        set.push(y);
                    }
                }
            }
        }
        let w: Vec<(usize, f32)> = set.iter().map(|&g| (g, (-matrix[x][g]).exp())).collect();
        let total: f32 = w.iter().map(|p| p.1).sum();
        v[x] = w.into_iter().map(|(g, a)| (g, a / total)).collect();
    }
    // Local expansion: V_x ← mean of V over x's k2 nearest (itself included).
    let mut dense = vec![0.0f32; n];
    let mut expanded: Vec<Vec<(usize, f32)>> = vec![Vec::new(); n];
    for &x in &universe {
        let near = knn(x, k2.saturating_sub(1));
        let mut touched: Vec<usize> = Vec::new();
        for &y in &near {
            for &(g, a) in &v[y] {
                if dense[g] == 0.0 {
                    touched.push(g);
                }
                dense[g] += a / near.len() as f32;
            }
        }
        expanded[x] = touched.iter().map(|&g| (g, dense[g])).collect();
        for g in touched {
            dense[g] = 0.0;
        }
    }
    for &(g, a) in &expanded[q] {
        dense[g] = a;
    }
    let mut out = vec![f32::INFINITY; n];
    for &g in &universe {
        let m: f32 = expanded[g].iter().map(|&(y, a)| a.min(dense[y])).sum();
        let jaccard = 1.0 - m / (2.0 - m).max(1e-12);
        out[g] = (1.0 - lambda) * jaccard + lambda * matrix[q][g];
    }
    out
}

pub(crate) fn contain(q: &[f32], l: &[f32]) -> f32 {
    [1.0f32, 0.85, 0.7, 0.55]
        .iter()
        .map(|&f| {
            q.iter()
                .zip(l)
                .map(|(x, y)| (f * x - y).max(0.0))
                .sum::<f32>()
                + 0.5 * (1.0 - f)
        })
        .fold(f32::INFINITY, f32::min)
}

/// Views with `view ≥ PIECE_VIEW` are piece views (EXPLORE_PIECES), axis = view − PIECE_VIEW.
pub(crate) const PIECE_VIEW: u8 = 200;

/// L1 between two bags (the rule for pieces' distance).
pub(crate) fn pieces_l1(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum()
}

/// How a query in pieces `q` meets a library piece view `p` (both with part bags):
/// `sum`: Σ_c w_c min_e L1(q_c, p_e), w the query parts' area shares (normalised);
/// `pair`: the best one-to-one assignment of the query's two largest parts to the view's
/// two halves, area-weighted, the rest of the query's parts by their nearest half;
/// `max`: max_c min_e L1(q_c, p_e).
pub(crate) fn pieces_term(rule: &str, q: &Sig, p: &Sig) -> f32 {
    if p.parts.is_empty() || q.parts.is_empty() {
        return f32::INFINITY;
    }
    let d = pieces_l1;
    let total: f32 = q.parts.iter().map(|c| c.0).sum::<f32>().max(1e-12);
    let nearest = |c: &(f32, Vec<f32>)| {
        p.parts
            .iter()
            .map(|e| d(&c.1, &e.1))
            .fold(f32::INFINITY, f32::min)
    };
    match rule {
        "max" => q.parts.iter().map(nearest).fold(0.0, f32::max),
        "pair" if q.parts.len() >= 2 && p.parts.len() >= 2 => {
            let (a, b) = (&q.parts[0], &q.parts[1]);
            let (e, f) = (&p.parts[0].1, &p.parts[1].1);
            let two =
                (a.0 * d(&a.1, e) + b.0 * d(&b.1, f)).min(a.0 * d(&a.1, f) + b.0 * d(&b.1, e));
            let rest: f32 = q.parts[2..].iter().map(|c| c.0 * nearest(c)).sum();
            (two + rest) / total
        }
        _ => q.parts.iter().map(|c| c.0 * nearest(c)).sum::<f32>() / total,
    }
}
