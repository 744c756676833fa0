//! Exact search for the groups of rows nearest a query in pieces, where each piece meets
//! the nearest row of a group: score(g) = Σ_c w_c min_{r ∈ g} d(q_c, r) / Σ_c w_c, or the
//! smaller of that and one piece alone against the group's first row.
//!
//! This is how a query in pieces meets a library shape and its partial views
//! ([`heatseek_index::pieces_through_views`]), or the shape alone (pieces added to it): a
//! group is one shape's whole bag, then its views. Searching each piece's nearest rows
//! separately and bounding the unseen shapes by the sum of the pieces' last distances
//! needed deep lists when the pieces are unrelated (234 ms at 1M shapes). Here one pass
//! over the u8 codes of every row, all pieces at once, bounds every group's score; the
//! groups whose lower bound exceeds the k-th smallest upper bound are dropped, and the rest
//! are scored exactly by the caller's function, in increasing lower bound, until the bound
//! passes the k-th exact score. Exact by construction, like the quantised engine
//! ([`crate::engine`]); 47 ms at 1M shapes with query expansion (`part_search`).

use crate::engine::{
    code_distances, l1_code_distances_many, largest, Metric, Quantised, UpperBounds,
    BOUND_ABS_SLACK, BOUND_REL_SLACK,
};

/// Rows per block: their code distances (every piece's) stay in cache for the bounds.
const BLOCK_ROWS: usize = 1024;

/// The u8 codes of every group's rows, groups stored one after the other.
pub struct GroupCodes {
    dim: usize,
    metric: Metric,
    quant: Quantised,
    /// Group g holds rows `start[g]..start[g + 1]`.
    start: Vec<u32>,
    /// Each group's key (the shape id): ties are broken by it.
    keys: Vec<u32>,
    /// The number of rows of every group, when they all have the same (the usual case:
    /// every shape has its whole bag and the same number of views).
    rows_each: Option<u32>,
    /// The largest quantisation error of each group's rows (both of its bounds').
    group_err: Vec<f32>,
}

/// The smallest of each run of `each` numbers of `dist` (whole runs only), into `out`.
fn least_of_equal_groups(dist: &[u32], each: usize, out: &mut Vec<u32>) {
    fn runs<const R: usize>(dist: &[u32], out: &mut Vec<u32>) {
        out.extend(
            dist.chunks_exact(R)
                .map(|c| c.iter().copied().fold(u32::MAX, u32::min)),
        );
    }
    match each {
        1 => out.extend_from_slice(dist),
        2 => runs::<2>(dist, out),
        3 => runs::<3>(dist, out),
        4 => runs::<4>(dist, out),
        5 => runs::<5>(dist, out),
        6 => runs::<6>(dist, out),
        7 => runs::<7>(dist, out),
        8 => runs::<8>(dist, out),
        9 => runs::<9>(dist, out),
        10 => runs::<10>(dist, out),
        11 => runs::<11>(dist, out),
        12 => runs::<12>(dist, out),
        _ => out.extend(
            dist.chunks_exact(each.max(1))
                .map(|c| c.iter().copied().fold(u32::MAX, u32::min)),
        ),
    }
}

impl std::fmt::Debug for GroupCodes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GroupCodes")
            .field("groups", &self.keys.len())
            .field("rows", &self.quant.err.len())
            .field("dim", &self.dim)
            .finish()
    }
}

impl GroupCodes {
    /// The length of every row (and of every piece `nearest` takes).
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Codes for `keys.len()` groups, group g's rows (each `dim` long, already transformed
    /// for `metric`) given by `rows(g)`; called twice per group (the step, then the codes).
    /// None when a row is not `dim` long or a group has no rows.
    pub fn build(
        dim: usize,
        metric: Metric,
        keys: Vec<u32>,
        rows: impl Fn(usize) -> Vec<Vec<f32>>,
    ) -> Option<GroupCodes> {
        let mut start = Vec::with_capacity(keys.len() + 1);
        start.push(0u32);
        let mut max = 0f32;
        for g in 0..keys.len() {
            let r = rows(g);
            if r.is_empty() || r.iter().any(|x| x.len() != dim) {
                return None;
            }
            max = r.iter().map(|x| largest(x)).fold(max, f32::max);
            let n = start[g] as usize + r.len();
            start.push(u32::try_from(n).ok()?);
        }
        let all = (0..keys.len()).flat_map(&rows);
        let count = *start.last().unwrap_or(&0) as usize;
        let quant = Quantised::from_rows(dim, metric, max, count, all);
        let sizes = start.windows(2).map(|w| w[1] - w[0]);
        let first = sizes.clone().next();
        let rows_each = first.filter(|&f| sizes.clone().all(|s| s == f));
        let group_err = start
            .windows(2)
            .map(|w| {
                quant.err[w[0] as usize..w[1] as usize]
                    .iter()
                    .fold(0f32, |m, &e| m.max(e))
            })
            .collect();
        Some(GroupCodes {
            dim,
            metric,
            quant,
            start,
            keys,
            rows_each,
            group_err,
        })
    }

    /// Each of `groups`' least code distance in `dist` (one piece's, to the rows of those
    /// groups alone) into `least`, and into `heads`, when asked, its first row's.
    fn least_per_group(
        &self,
        dist: &[u32],
        groups: std::ops::Range<usize>,
        least: &mut Vec<u32>,
        mut heads: Option<&mut Vec<u32>>,
    ) {
        least.clear();
        if let Some(h) = heads.as_deref_mut() {
            h.clear();
        }
        match self.rows_each {
            Some(each) => {
                least_of_equal_groups(dist, each as usize, least);
                if let Some(h) = heads {
                    h.extend(dist.iter().step_by(each as usize));
                }
            }
            None => {
                let r0 = self.start[groups.start] as usize;
                for g in groups {
                    let (a, b) = (self.start[g] as usize - r0, self.start[g + 1] as usize - r0);
                    least.push(dist[a..b].iter().copied().fold(u32::MAX, u32::min));
                    if let Some(h) = heads.as_deref_mut() {
                        h.push(dist[a]);
                    }
                }
            }
        }
    }

    /// The k groups of smallest score for the pieces `parts` (each a transformed bag and its
    /// weight), sorted by (score, key), skipping groups for which `exclude(g)` is true. The
    /// score is Σ_c w_c min_{r ∈ g} d(q_c, r) / Σ_c w_c; with `alone`, the smaller of that
    /// and min_c d(q_c, g's first row) (a piece alone meeting the shape's whole bag: the
    /// query's pieces were added to it). `exact(g)` is the score itself, the caller's
    /// function, which may differ from these rows' sums in the last bits: the bounds'
    /// relative slack covers it. Empty for no parts, a total weight that is not positive,
    /// or a part of the wrong length.
    pub fn nearest(
        &self,
        parts: &[(&[f32], f32)],
        alone: bool,
        k: usize,
        exclude: &dyn Fn(u32) -> bool,
        exact: &dyn Fn(u32) -> f32,
    ) -> Vec<(u32, f32)> {
        let total: f32 = parts.iter().map(|p| p.1).sum();
        let k = k.min(self.keys.len());
        if k == 0
            || parts.is_empty()
            || !(total > 0.0 && total.is_finite())
            || parts.iter().any(|p| p.0.len() != self.dim)
        {
            return Vec::new();
        }
        let (metric, dim, qz) = (self.metric, self.dim, &self.quant);
        // Each piece's codes, its own quantisation error and its share of the weight.
        let queries: Vec<(Vec<u8>, f32, f32)> = parts
            .iter()
            .map(|(q, w)| {
                let (c, e) = qz.query(metric, q);
                (c, e, w / total)
            })
            .collect();
        let qcodes: Vec<&[u8]> = queries.iter().map(|q| q.0.as_slice()).collect();
        // Pass 1: bounds of every group's score; keep the groups whose lower bound is at
        // most the running k-th smallest upper bound.
        let mut ub_top = UpperBounds::new(k);
        let mut thresh = f32::INFINITY;
        // The code cut of the threshold (Quantised::code_cut), for one piece alone.
        let mut ccut = u32::MAX;
        let mut cands: Vec<(f32, u32)> = Vec::new();
        let mut buf = vec![0u32; queries.len() * BLOCK_ROWS];
        let (mut quick, mut upper, mut first) = (Vec::new(), Vec::new(), Vec::new());
        let mut reals = Vec::new();
        let (mut least, mut heads) = (Vec::new(), Vec::new());
        let n = self.keys.len();
        let mut g0 = 0;
        while g0 < n {
            // Whole groups up to BLOCK_ROWS rows (at least one group).
            let r0 = self.start[g0] as usize;
            let mut g1 = g0 + 1;
            while g1 < n && self.start[g1 + 1] as usize - r0 <= BLOCK_ROWS {
                g1 += 1;
            }
            let rows = self.start[g1] as usize - r0;
            if buf.len() < queries.len() * rows {
                buf.resize(queries.len() * rows, 0);
            }
            let codes = &qz.codes[r0 * dim..(r0 + rows) * dim];
            match metric {
                Metric::L1 => l1_code_distances_many(&qcodes, codes, dim, &mut buf),
                Metric::L2 => {
                    for (c, q) in qcodes.iter().enumerate() {
                        code_distances(metric, q, codes, dim, &mut buf[c * rows..(c + 1) * rows]);
                    }
                }
            }
            let groups = g0..g1;
            let m = groups.len();
            let err = &self.group_err[groups.clone()];
            // One piece on its own: a group whose least code distance exceeds the code cut
            // of the threshold cannot pass, and most groups end on that integer compare.
            let one = queries.len() == 1 && !alone;
            if one {
                self.least_per_group(&buf[..rows], groups.clone(), &mut least, None);
            }
            // Each group's bounds on its score, from each piece's least code distance (and
            // first row's, with `alone`) and the group's largest row error.
            quick.clear();
            quick.resize(m, 0.0);
            upper.clear();
            upper.resize(m, 0.0);
            first.clear();
            first.resize(if alone { m } else { 0 }, (f32::INFINITY, f32::INFINITY));
            if !one {
                for (c, (_, qerr, w)) in queries.iter().enumerate() {
                    let dist = &buf[c * rows..(c + 1) * rows];
                    let first_rows = alone.then_some(&mut heads);
                    self.least_per_group(dist, groups.clone(), &mut least, first_rows);
                    reals.resize(m, 0.0);
                    qz.to_reals(metric, &least, &mut reals);
                    for (((q, u), &r), &e) in quick.iter_mut().zip(&mut upper).zip(&reals).zip(err)
                    {
                        *q += w * (r - e - qerr).max(0.0);
                        *u += w * (r + e + qerr);
                    }
                    if alone {
                        qz.to_reals(metric, &heads, &mut reals);
                        for ((f, &r), &e) in first.iter_mut().zip(&reals).zip(err) {
                            f.0 = f.0.min((r - e - qerr).max(0.0));
                            f.1 = f.1.min(r + e + qerr);
                        }
                    }
                }
            }
            if alone {
                for ((q, u), f) in quick.iter_mut().zip(&mut upper).zip(&first) {
                    *q = q.min(f.0);
                    *u = u.min(f.1);
                }
            }
            for (i, g) in groups.enumerate() {
                let (lo, hi) = if one {
                    if least[i] > ccut {
                        continue;
                    }
                    // The bounds of the group alone (the others' ended above).
                    let (r, e) = (qz.to_real(metric, least[i]), err[i] + queries[0].1);
                    ((r - e).max(0.0), r + e)
                } else {
                    (quick[i], upper[i])
                };
                let lower = lo * (1.0 - BOUND_REL_SLACK) - BOUND_ABS_SLACK;
                if lower > thresh || exclude(g as u32) {
                    continue;
                }
                cands.push((lower, g as u32));
                if let Some(t) = ub_top.offer(hi * (1.0 + BOUND_REL_SLACK) + BOUND_ABS_SLACK) {
                    thresh = t;
                    ccut = qz.code_cut(metric, t, queries[0].1);
                }
            }
            g0 = g1;
        }
        // Pass 2: exact scores in increasing lower bound, until the bound passes the k-th.
        cands.retain(|c| c.0 <= thresh);
        cands.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut top: Vec<(u32, f32)> = Vec::with_capacity(k + 1);
        let key = |g: u32| self.keys[g as usize];
        for &(lower, g) in &cands {
            if top.len() >= k && lower > top[k - 1].1 {
                break;
            }
            let s = exact(g);
            let pos =
                top.partition_point(|x| x.1.total_cmp(&s).then(key(x.0).cmp(&key(g))).is_lt());
            top.insert(pos, (g, s));
            top.truncate(k);
        }
        top
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `n` groups of `rows` rows (1 to 5 when 0) of `dim` values.
    fn library(n: usize, rows: usize, dim: usize, seed: u64) -> Vec<Vec<Vec<f32>>> {
        let mut x = seed | 1;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        (0..n)
            .map(|_| {
                let rows = if rows == 0 {
                    1 + (next() % 5) as usize
                } else {
                    rows
                };
                (0..rows)
                    .map(|_| (0..dim).map(|_| (next() % 1000) as f32 / 4000.0).collect())
                    .collect()
            })
            .collect()
    }

    /// The score by brute force over the f32 rows.
    fn score(metric: Metric, parts: &[(&[f32], f32)], alone: bool, group: &[Vec<f32>]) -> f32 {
        let d = |q: &[f32], r: &[f32]| crate::engine::exact_distance(metric, q, r);
        let total: f32 = parts.iter().map(|p| p.1).sum();
        let sum = parts
            .iter()
            .map(|(q, w)| w * group.iter().map(|r| d(q, r)).fold(f32::INFINITY, f32::min))
            .sum::<f32>()
            / total;
        let first = parts
            .iter()
            .map(|(q, _)| d(q, &group[0]))
            .fold(f32::INFINITY, f32::min);
        if alone {
            sum.min(first)
        } else {
            sum
        }
    }

    #[test]
    fn the_nearest_groups_are_the_brute_force_ones() {
        // 48 dimensions and 9 rows per group are a default index's (the kernels' and the
        // group minimum's specialised paths); 8 and 5 the generic ones.
        for (dim, rows) in [(8, 0), (8, 5), (48, 9)] {
            let queries = library(6, 3, dim, 99);
            let lib = library(700, rows, dim, 7 + rows as u64);
            for metric in [Metric::L1, Metric::L2] {
                let keys = (0..700).rev().collect();
                let codes =
                    GroupCodes::build(dim, metric, keys, |g| lib[g].clone()).expect("codes");
                assert_eq!(codes.rows_each, (rows > 0).then_some(rows as u32));
                for q in &queries {
                    for (pieces, alone) in [(1, false), (2, true), (3, false), (3, true)] {
                        // Pieces of unequal weight.
                        let parts: Vec<(&[f32], f32)> = q
                            .iter()
                            .take(pieces)
                            .enumerate()
                            .map(|(i, r)| (r.as_slice(), 0.2 + 0.3 * i as f32))
                            .collect();
                        let exclude = |g: u32| g % 11 == 3;
                        let exact = |g: u32| score(metric, &parts, alone, &lib[g as usize]);
                        let got = codes.nearest(&parts, alone, 10, &exclude, &exact);
                        let mut want: Vec<(u32, f32)> = (0..700u32)
                            .filter(|&g| !exclude(g))
                            .map(|g| (g, exact(g)))
                            .collect();
                        // Ties by key, and key = 699 - g.
                        want.sort_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)));
                        want.truncate(10);
                        assert_eq!(got, want, "{metric:?}, {dim}×{rows} rows, {pieces} pieces");
                    }
                }
            }
        }
    }

    #[test]
    fn bad_pieces_give_no_groups() {
        let lib = library(20, 0, 8, 3);
        let codes =
            GroupCodes::build(8, Metric::L1, (0..20).collect(), |g| lib[g].clone()).expect("codes");
        let q = vec![0.1f32; 8];
        let short = vec![0.1f32; 7];
        let none = |_: u32| false;
        let exact = |_: u32| 0.0;
        assert!(codes.nearest(&[], false, 5, &none, &exact).is_empty());
        assert!(codes
            .nearest(&[(&q, 0.0)], false, 5, &none, &exact)
            .is_empty());
        assert!(codes
            .nearest(&[(&short, 1.0)], false, 5, &none, &exact)
            .is_empty());
        assert!(codes
            .nearest(&[(&q, 1.0)], false, 0, &none, &exact)
            .is_empty());
        assert_eq!(codes.nearest(&[(&q, 1.0)], true, 5, &none, &exact).len(), 5);
        // A k beyond the groups returns each once, and sizes nothing by k.
        let all = codes.nearest(&[(&q, 1.0)], true, usize::MAX, &none, &exact);
        assert_eq!(all.len(), 20);
        // A group with no rows, or a row of the wrong length, builds no codes.
        assert!(GroupCodes::build(8, Metric::L1, vec![0], |_| Vec::new()).is_none());
        assert!(GroupCodes::build(8, Metric::L1, vec![0], |_| vec![vec![0.0; 7]]).is_none());
    }
}
