//! Average query expansion (Chum et al., ICCV 2007): re-rank a query's shortlist by its
//! nearest library shapes as well as by itself.
//!
//! A damaged query (a part cut away, a shape in pieces) is far from much of its class, but
//! its nearest hits are almost always right (NN 0.997 on the shared poses). Those hits are
//! whole, undamaged shapes of the class, and they are near the rest of it. So a library
//! shape's score becomes its distance to the query plus `weight` × its mean distance to the
//! query's first `neighbours` hits, each hit ranked as a query itself under the same shape
//! distance. It changes rankings, not bags: no index parameter and no format change.

use serde::{Deserialize, Serialize};

/// How a ranking is expanded. [`Expansion::default`] is the searcher's and the evaluation's.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Expansion {
    /// The query's first hits whose distances are averaged in (0: off).
    pub neighbours: usize,
    /// Weight of their mean distance against the query's own.
    pub weight: f32,
    /// Hits re-ranked: the first `max(shortlist, k)` of the plain ranking when k hits are
    /// asked for (the rest are not returned).
    pub shortlist: usize,
}

impl Expansion {
    /// No expansion: the plain ranking.
    pub const OFF: Expansion = Expansion {
        neighbours: 0,
        weight: 0.0,
        shortlist: 0,
    };

    /// Whether rankings are changed at all.
    pub fn is_off(&self) -> bool {
        self.neighbours == 0 || self.weight == 0.0
    }

    /// This expansion in a library whose classes hold `median_class` shapes (median over
    /// its classes): at most a quarter of a class is averaged in, so that most of the
    /// neighbours are of the query's class even where its plain ranking is not all right;
    /// a library of a few shapes per object is ranked plainly (the bundled nine poses,
    /// three per class, rank worse with expansion: `tests/pieces.rs`).
    pub fn for_classes(&self, median_class: usize) -> Expansion {
        Expansion {
            neighbours: self.neighbours.min(median_class / 4),
            ..*self
        }
    }

    /// How many hits of the plain ranking to fetch and re-rank when `k` are asked for.
    pub fn fetch(&self, k: usize) -> usize {
        if self.is_off() {
            k
        } else {
            k.max(self.shortlist)
        }
    }
}

impl Default for Expansion {
    /// 10 neighbours at weight 1, over the first 300 hits: chosen on the development sets
    /// (docs/passes.md, eleventh pass).
    fn default() -> Self {
        Expansion {
            neighbours: 10,
            weight: 1.0,
            shortlist: 300,
        }
    }
}

/// The median number of shapes per class, over the classes of `labels` (0 for none).
pub fn median_class_size<'a>(labels: impl IntoIterator<Item = &'a str>) -> usize {
    let mut count: std::collections::HashMap<&str, usize> = Default::default();
    for l in labels {
        *count.entry(l).or_default() += 1;
    }
    let mut sizes: Vec<usize> = count.into_values().collect();
    sizes.sort_unstable();
    sizes.get(sizes.len() / 2).copied().unwrap_or(0)
}

/// Re-ranks `ranked` (best first, as `(item, distance)`): each item's distance becomes
/// d(q, l) + weight · mean over the first `neighbours` items r of `between(r, l)`
/// (`between(r, r)` is taken as 0), then the list is sorted again by that score, ties
/// keeping the plain order. The caller passes the shortlist ([`Expansion::fetch`]).
pub fn expand<T: Copy + PartialEq>(
    ranked: &mut Vec<(T, f32)>,
    e: &Expansion,
    between: impl Fn(T, T) -> f32,
) {
    if e.is_off() || ranked.is_empty() {
        return;
    }
    let n = e.neighbours.min(ranked.len());
    let top: Vec<T> = ranked[..n].iter().map(|x| x.0).collect();
    let mut scored: Vec<(usize, T, f32)> = ranked
        .iter()
        .enumerate()
        .map(|(i, &(l, d))| {
            let sum: f32 = top
                .iter()
                .map(|&r| if r == l { 0.0 } else { between(r, l) })
                .sum();
            (i, l, d + e.weight * sum / n as f32)
        })
        .collect();
    scored.sort_by(|a, b| a.2.total_cmp(&b.2).then(a.0.cmp(&b.0)));
    *ranked = scored.into_iter().map(|(_, l, s)| (l, s)).collect();
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points on a line; distance = |a − b|.
    fn line(points: &[f32]) -> impl Fn(usize, usize) -> f32 + '_ {
        move |a, b| (points[a] - points[b]).abs()
    }

    #[test]
    fn off_changes_nothing() {
        let pts = [0.0, 1.0, 2.0];
        let mut r = vec![(1, 0.5), (0, 0.6), (2, 0.7)];
        let before = r.clone();
        expand(&mut r, &Expansion::OFF, line(&pts));
        assert_eq!(r, before);
        let zero_weight = Expansion {
            weight: 0.0,
            ..Expansion::default()
        };
        expand(&mut r, &zero_weight, line(&pts));
        assert_eq!(r, before);
    }

    #[test]
    fn the_neighbours_pull_their_cluster_forward() {
        // The query sits between two clusters, a little nearer its own (0, 1, 2) at
        // 0.0..0.2 than the other (3, 4) at 1.0..1.1; item 5 of its own cluster is far
        // from the query (a damaged view) but next to items 0..2.
        let pts = [0.0, 0.1, 0.2, 1.0, 1.1, 0.15];
        let query_dist = [0.40, 0.42, 0.44, 0.45, 0.46, 0.60];
        let mut r: Vec<(usize, f32)> = (0..6).map(|i| (i, query_dist[i])).collect();
        let e = Expansion {
            neighbours: 3,
            weight: 1.0,
            shortlist: 6,
        };
        expand(&mut r, &e, line(&pts));
        let order: Vec<usize> = r.iter().map(|x| x.0).collect();
        // Plain: 5 is last, behind the other cluster; expanded, it comes right after its
        // own cluster's three.
        let mut first: Vec<usize> = order[..3].to_vec();
        first.sort();
        assert_eq!(first, vec![0, 1, 2], "{r:?}");
        assert_eq!(&order[3..], &[5, 3, 4], "{r:?}");
        // Score of item 5: 0.60 + (0.15 + 0.05 + 0.05) / 3.
        let s5 = r.iter().find(|x| x.0 == 5).unwrap().1;
        assert!((s5 - (0.60 + 0.25 / 3.0)).abs() < 1e-6, "{s5}");
    }

    #[test]
    fn small_classes_get_few_or_no_neighbours() {
        assert_eq!(median_class_size(["a", "a", "a", "b", "b", "c"]), 2);
        assert_eq!(median_class_size(std::iter::empty()), 0);
        let e = Expansion::default();
        assert!(e.for_classes(3).is_off());
        assert_eq!(e.for_classes(10).neighbours, 2);
        assert_eq!(e.for_classes(1000).neighbours, e.neighbours);
    }

    #[test]
    fn fewer_items_than_neighbours() {
        let pts = [0.0, 5.0];
        let mut r = vec![(0, 1.0), (1, 1.2)];
        expand(&mut r, &Expansion::default(), line(&pts));
        // Each gets the other's distance over 2: 1.0 + 5/2, 1.2 + 5/2: order kept.
        assert_eq!(r.iter().map(|x| x.0).collect::<Vec<_>>(), vec![0, 1]);
        assert!((r[0].1 - 3.5).abs() < 1e-6);
    }
}
