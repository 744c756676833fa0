//! Retrieval metrics, as the Princeton Shape Benchmark (Shilane et al. 2004) and the SHREC
//! contests define them, computed from one ranked list per query.
//!
//! A query's ranked list is given as `ranked: &[bool]`, best match first, `true` where the
//! retrieved shape is in the query's class. The query itself is never in the list. `relevant`
//! is K, the number of shapes of the query's class that the list *could* contain: the class
//! size minus one for leave-one-out (the query is in the database), the class size when the
//! query is not in the database, and in general the number of same-class shapes left after
//! the protocol's exclusions. A list may be truncated (fewer than K relevant shapes in it):
//! the missing ones count as never retrieved.
//!
//! | metric | definition |
//! | --- | --- |
//! | NN | 1 if the first retrieved shape is relevant |
//! | FT (first tier) | relevant shapes in the top K, divided by K |
//! | ST (second tier) | relevant shapes in the top 2K, divided by K |
//! | E-measure | 2PR/(P+R) over the top n = min(32, list length): P = hits/n, R = hits/K |
//! | DCG | Σ rel_i / log2(i) (rel_1 undivided), divided by the same sum for a perfect list |
//! | AP | (1/K) Σ_k rel_k · P@k; mAP is its mean over queries |
//! | P@recall r | interpolated: the best precision at any rank whose recall is ≥ r |
//!
//! Recall levels are 0.05, 0.10, …, 1.00 ([`RECALL_LEVELS`] of them). A query with K = 0
//! has no defined metrics and is refused with [`MetricsError::NoRelevant`]; the runner
//! counts such queries and reports them instead of averaging a made-up value.

use serde::{Deserialize, Serialize};

/// Depth of the E-measure (the PSB's "first 32 retrieved").
pub const E_MEASURE_DEPTH: usize = 32;

/// Number of recall levels of the P/R curve: 0.05, 0.10, …, 1.00.
pub const RECALL_LEVELS: usize = 20;

/// The recall levels 0.05, 0.10, …, 1.00 at which [`QueryMetrics::precision_at_recall`]
/// is sampled (for plotting P/R curves).
pub fn recall_levels() -> Vec<f64> {
    (1..=RECALL_LEVELS)
        .map(|j| j as f64 / RECALL_LEVELS as f64)
        .collect()
}

/// Why a ranked list has no metrics.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum MetricsError {
    /// K = 0: the query's class has no other member among the candidates.
    #[error("the query's class has no other member in the database (K = 0)")]
    NoRelevant,
    /// The list holds more relevant shapes than K says exist: the caller's K is wrong.
    #[error("the ranked list holds {found} relevant shapes but K = {relevant}")]
    TooManyRelevant {
        /// Relevant shapes found in the list.
        found: usize,
        /// The K the caller gave.
        relevant: usize,
    },
}

/// The metrics of one query's ranked list (all in [0, 1]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct QueryMetrics {
    /// Nearest neighbour: 1 if the top match is relevant.
    pub nn: f64,
    /// First tier: recall in the top K.
    pub ft: f64,
    /// Second tier: relevant in the top 2K, over K.
    pub st: f64,
    /// E-measure at depth 32.
    pub e_measure: f64,
    /// Discounted cumulative gain normalised by the ideal list's.
    pub dcg: f64,
    /// Average precision.
    pub ap: f64,
    /// Interpolated precision at recall 0.05, 0.10, …, 1.00.
    pub precision_at_recall: Vec<f64>,
    /// K: the number of relevant shapes among the candidates.
    pub relevant: usize,
    /// Length of the ranked list.
    pub retrieved: usize,
}

/// Metrics of one ranked list (see the module docs for the definitions).
pub fn query_metrics(ranked: &[bool], relevant: usize) -> Result<QueryMetrics, MetricsError> {
    if relevant == 0 {
        return Err(MetricsError::NoRelevant);
    }
    let found = ranked.iter().filter(|&&r| r).count();
    if found > relevant {
        return Err(MetricsError::TooManyRelevant { found, relevant });
    }
    let k = relevant;
    let hits_in = |depth: usize| ranked.iter().take(depth).filter(|&&r| r).count();

    let nn = if ranked.first().copied().unwrap_or(false) {
        1.0
    } else {
        0.0
    };
    let ft = hits_in(k) as f64 / k as f64;
    let st = hits_in(2 * k) as f64 / k as f64;

    let depth = E_MEASURE_DEPTH.min(ranked.len());
    let e_hits = hits_in(depth);
    let e_measure = if e_hits == 0 {
        0.0
    } else {
        let p = e_hits as f64 / depth as f64;
        let r = e_hits as f64 / k as f64;
        2.0 * p * r / (p + r)
    };

    let gain = |i: usize| {
        if i == 0 {
            1.0
        } else {
            1.0 / ((i + 1) as f64).log2()
        }
    };
    let dcg_sum: f64 = ranked
        .iter()
        .enumerate()
        .filter(|(_, &r)| r)
        .map(|(i, _)| gain(i))
        .sum();
    let ideal: f64 = (0..k).map(gain).sum();
    let dcg = dcg_sum / ideal;

    // Points of the P/R curve: (hits, rank) at every relevant rank.
    let mut points = Vec::with_capacity(found);
    let mut hits = 0usize;
    for (i, &r) in ranked.iter().enumerate() {
        if r {
            hits += 1;
            points.push((hits, i + 1));
        }
    }
    let ap = points
        .iter()
        .map(|&(h, rank)| h as f64 / rank as f64)
        .sum::<f64>()
        / k as f64;
    // Interpolated precision at recall j/20: max precision over points with
    // hits/K >= j/20, i.e. hits*20 >= j*K (integer test, no rounding).
    let precision_at_recall = (1..=RECALL_LEVELS)
        .map(|j| {
            points
                .iter()
                .filter(|&&(h, _)| h * RECALL_LEVELS >= j * k)
                .map(|&(h, rank)| h as f64 / rank as f64)
                .fold(0.0, f64::max)
        })
        .collect();

    Ok(QueryMetrics {
        nn,
        ft,
        st,
        e_measure,
        dcg,
        ap,
        precision_at_recall,
        relevant: k,
        retrieved: ranked.len(),
    })
}

/// Means of [`QueryMetrics`] over a set of queries (mAP is the mean AP); the P/R curve is
/// the mean of the queries' interpolated curves.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Queries averaged.
    pub queries: usize,
    /// Mean nearest-neighbour score.
    pub nn: f64,
    /// Mean first tier.
    pub ft: f64,
    /// Mean second tier.
    pub st: f64,
    /// Mean E-measure.
    pub e_measure: f64,
    /// Mean normalised DCG.
    pub dcg: f64,
    /// Mean average precision.
    pub map: f64,
    /// Mean interpolated precision at recall 0.05, …, 1.00.
    pub precision_at_recall: Vec<f64>,
}

impl Summary {
    /// Averages `items`; `None` when there are none (so an empty group shows as missing, not 0).
    pub fn of<'a, I>(items: I) -> Option<Summary>
    where
        I: IntoIterator<Item = &'a QueryMetrics>,
    {
        let mut n = 0usize;
        let mut s = Summary {
            queries: 0,
            nn: 0.0,
            ft: 0.0,
            st: 0.0,
            e_measure: 0.0,
            dcg: 0.0,
            map: 0.0,
            precision_at_recall: vec![0.0; RECALL_LEVELS],
        };
        for m in items {
            n += 1;
            s.nn += m.nn;
            s.ft += m.ft;
            s.st += m.st;
            s.e_measure += m.e_measure;
            s.dcg += m.dcg;
            s.map += m.ap;
            for (a, b) in s.precision_at_recall.iter_mut().zip(&m.precision_at_recall) {
                *a += b;
            }
        }
        if n == 0 {
            return None;
        }
        let d = n as f64;
        s.queries = n;
        s.nn /= d;
        s.ft /= d;
        s.st /= d;
        s.e_measure /= d;
        s.dcg /= d;
        s.map /= d;
        for a in &mut s.precision_at_recall {
            *a /= d;
        }
        Some(s)
    }
}

/// Ranks candidates by ascending distance (ties broken by the candidate's position, so the
/// order is deterministic) and returns their indices.
pub fn rank_by_distance(distances: &[f32]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..distances.len()).collect();
    order.sort_by(|&a, &b| distances[a].total_cmp(&distances[b]).then(a.cmp(&b)));
    order
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: bool = true;
    const F: bool = false;

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-12, "{a} != {b}");
    }

    /// Hand-computed: ranked = T F T F F T, K = 3.
    #[test]
    fn hand_computed_ranking() {
        let m = query_metrics(&[T, F, T, F, F, T], 3).unwrap();
        close(m.nn, 1.0);
        close(m.ft, 2.0 / 3.0); // T F T in the top 3
        close(m.st, 1.0); // all 3 in the top 6
                          // E: n = 6, P = 3/6, R = 3/3 -> 2*0.5*1/1.5
        close(m.e_measure, 2.0 / 3.0);
        // DCG = 1 + 1/log2(3) + 1/log2(6); ideal = 1 + 1 + 1/log2(3)
        let l3 = 3f64.log2();
        let l6 = 6f64.log2();
        close(m.dcg, (1.0 + 1.0 / l3 + 1.0 / l6) / (2.0 + 1.0 / l3));
        // AP = (1/1 + 2/3 + 3/6) / 3
        close(m.ap, (1.0 + 2.0 / 3.0 + 0.5) / 3.0);
        // Curve points: (R 1/3, P 1), (R 2/3, P 2/3), (R 1, P 1/2).
        let mut want = vec![1.0; 6]; // 0.05..0.30 <= 1/3
        want.extend(vec![2.0 / 3.0; 7]); // 0.35..0.65 <= 2/3
        want.extend(vec![0.5; 7]); // 0.70..1.00
        assert_eq!(m.precision_at_recall.len(), 20);
        for (a, b) in m.precision_at_recall.iter().zip(&want) {
            close(*a, *b);
        }
        assert_eq!(m.relevant, 3);
        assert_eq!(m.retrieved, 6);
    }

    /// Hand-computed: F T F F T, K = 2 (FT counts only the top 2; ST the top 4).
    #[test]
    fn hand_computed_late_hits() {
        let m = query_metrics(&[F, T, F, F, T], 2).unwrap();
        close(m.nn, 0.0);
        close(m.ft, 0.5);
        close(m.st, 0.5);
        // E: n = 5, hits 2: P = 2/5, R = 1 -> 2*0.4/1.4
        close(m.e_measure, 0.8 / 1.4);
        // DCG = 1/log2(2) + 1/log2(5); ideal = 1 + 1
        close(m.dcg, (1.0 + 1.0 / 5f64.log2()) / 2.0);
        close(m.ap, (0.5 + 2.0 / 5.0) / 2.0);
        // Points (R .5, P .5), (R 1, P .4): interpolation takes the max at recall >= r.
        for (j, p) in m.precision_at_recall.iter().enumerate() {
            close(*p, if j < 10 { 0.5 } else { 0.4 });
        }
    }

    #[test]
    fn perfect_and_worst() {
        let m = query_metrics(&[T, T, T, F, F], 3).unwrap();
        for v in [m.nn, m.ft, m.st, m.dcg, m.ap] {
            close(v, 1.0);
        }
        assert!(m.precision_at_recall.iter().all(|&p| p == 1.0));
        // E at depth min(32, 5) = 5: P = 3/5, R = 1.
        close(m.e_measure, 2.0 * 0.6 / 1.6);

        let w = query_metrics(&[F, F, F, F, T, T, T], 3).unwrap();
        close(w.nn, 0.0);
        close(w.ft, 0.0); // top 3: none
        close(w.st, 2.0 / 3.0); // top 6: two of three
        close(w.ap, (1.0 / 5.0 + 2.0 / 6.0 + 3.0 / 7.0) / 3.0);
    }

    /// A truncated list: the relevant shapes not in it are never retrieved.
    #[test]
    fn truncated_list() {
        let m = query_metrics(&[F, T], 3).unwrap();
        close(m.ap, 0.5 / 3.0);
        close(m.ft, 1.0 / 3.0);
        // Recall reaches only 1/3: levels above are 0.
        for (j, p) in m.precision_at_recall.iter().enumerate() {
            close(*p, if j < 6 { 0.5 } else { 0.0 });
        }
        let ideal = 1.0 + 1.0 + 1.0 / 3f64.log2();
        close(m.dcg, 1.0 / ideal);
    }

    /// The E-measure looks at the first 32 only.
    #[test]
    fn e_measure_depth_32() {
        let mut ranked = vec![F; 40];
        ranked[0] = T;
        ranked[35] = T; // beyond 32: ignored by E
        let m = query_metrics(&ranked, 2).unwrap();
        let p = 1.0 / 32.0;
        let r = 0.5;
        close(m.e_measure, 2.0 * p * r / (p + r));
    }

    #[test]
    fn refuses_undefined_and_inconsistent() {
        assert_eq!(query_metrics(&[F, F], 0), Err(MetricsError::NoRelevant));
        assert_eq!(
            query_metrics(&[T, T, T], 2),
            Err(MetricsError::TooManyRelevant {
                found: 3,
                relevant: 2
            })
        );
        // Empty list with K > 0: everything 0, not a panic.
        let m = query_metrics(&[], 2).unwrap();
        close(m.nn + m.ft + m.st + m.e_measure + m.dcg + m.ap, 0.0);
    }

    #[test]
    fn summary_means() {
        let a = query_metrics(&[T, F, T, F, F, T], 3).unwrap();
        let b = query_metrics(&[F, T, F, F, T], 2).unwrap();
        let s = Summary::of([&a, &b]).unwrap();
        assert_eq!(s.queries, 2);
        close(s.map, (a.ap + b.ap) / 2.0);
        close(s.nn, 0.5);
        close(s.precision_at_recall[0], (1.0 + 0.5) / 2.0);
        assert!(Summary::of(std::iter::empty()).is_none());
    }

    #[test]
    fn ranking_is_stable_on_ties() {
        assert_eq!(rank_by_distance(&[0.5, 0.1, 0.5, 0.0]), vec![3, 1, 0, 2]);
    }

    #[test]
    fn recall_levels_are_005_to_1() {
        let l = recall_levels();
        assert_eq!(l.len(), 20);
        close(l[0], 0.05);
        close(l[19], 1.0);
    }
}
