//! Distances between bags, and the inverse document frequencies for tf-idf weighting.

use serde::{Deserialize, Serialize};

use crate::{LocalBags, PartBag};

/// How two bags are compared. L1 between normalised bags is Shape Google's default.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Distance {
    /// Σ |a_i − b_i| (bags sum to 1, so this lies in [0, 2]).
    #[default]
    L1,
    /// sqrt(Σ (a_i − b_i)²).
    L2,
    /// L1 between the idf-weighted bags, each renormalised to sum 1: words common to
    /// every shape count less than distinctive ones.
    TfIdf,
    /// sqrt(Σ (√a_i − √b_i)²): L2 between the square roots of the bags (√2 × the
    /// Hellinger distance; in [0, √2] for bags that sum to 1). Words of small mass count
    /// more than under L1 — where a partial, bent or noisy shape still agrees with its
    /// source once the few heavy words have moved (docs/passes.md, tenth pass: poses mAP 0.932 →
    /// 0.947 on the whole protocol). A query in pieces keeps L1 ([`pieces_distance`]).
    Hellinger,
}

impl Distance {
    /// Every distance, in declaration order (tests and benchmarks that try each).
    pub const ALL: [Distance; 4] = [
        Distance::L1,
        Distance::L2,
        Distance::TfIdf,
        Distance::Hellinger,
    ];

    /// The distance between bags `a` and `b` (same length); `idf` is used by
    /// [`Distance::TfIdf`] only (one weight per word).
    pub fn eval(&self, a: &[f32], b: &[f32], idf: &[f32]) -> f32 {
        match self {
            Distance::L1 => a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum(),
            Distance::L2 => a
                .iter()
                .zip(b)
                .map(|(x, y)| (x - y) * (x - y))
                .sum::<f32>()
                .sqrt(),
            Distance::TfIdf => {
                let (na, nb) = (tfidf_scale(a, idf), tfidf_scale(b, idf));
                a.iter()
                    .zip(b)
                    .zip(idf)
                    .map(|((x, y), w)| (x * w * na - y * w * nb).abs())
                    .sum()
            }
            Distance::Hellinger => a
                .iter()
                .zip(b)
                .map(|(x, y)| {
                    let d = x.max(0.0).sqrt() - y.max(0.0).sqrt();
                    d * d
                })
                .sum::<f32>()
                .sqrt(),
        }
    }

    /// Parses `l1`, `l2`, `tfidf` or `hellinger` (case-insensitive; CLI flags).
    pub fn parse(s: &str) -> Option<Distance> {
        match s.to_ascii_lowercase().as_str() {
            "l1" => Some(Distance::L1),
            "l2" => Some(Distance::L2),
            "tfidf" | "tf-idf" => Some(Distance::TfIdf),
            "hellinger" => Some(Distance::Hellinger),
            _ => None,
        }
    }

    /// The name [`Distance::parse`] reads.
    pub fn name(&self) -> &'static str {
        match self {
            Distance::L1 => "l1",
            Distance::L2 => "l2",
            Distance::TfIdf => "tfidf",
            Distance::Hellinger => "hellinger",
        }
    }
}

/// A shape as the shape distance sees it: its whole bag and its part bags.
#[derive(Clone, Copy, Debug)]
pub struct ShapeBags<'a> {
    /// The whole shape's bag.
    pub bag: &'a [f32],
    /// Its components' bags (empty for one component).
    pub parts: &'a [PartBag],
    /// Its local-signature bags, if the index has them.
    pub local: Option<&'a LocalBags>,
    /// Bags of its partial views (library shapes of an index with views; empty for a
    /// query): an open one-part query meets them as it meets the shape's parts.
    pub views: &'a [Vec<f32>],
    /// Bags of its plane views ([`crate::ViewParams::plane_fraction`]): met only by an
    /// open one-part query, never by a query's pieces.
    pub plane_views: &'a [Vec<f32>],
    /// Whether this shape, as a query, is open ([`crate::is_open`]): only an open query
    /// meets the library's views.
    pub open: bool,
}

impl<'a> ShapeBags<'a> {
    /// A shape without parts.
    pub fn whole(bag: &'a [f32]) -> Self {
        ShapeBags {
            bag,
            parts: &[],
            local: None,
            views: &[],
            plane_views: &[],
            open: false,
        }
    }

    /// Whether this query is compared by its local signature: it comes in several
    /// parts and both sides have local bags (see [`shape_distance`]).
    pub fn uses_local(&self, other: &ShapeBags) -> bool {
        !self.parts.is_empty() && self.local.is_some() && other.local.is_some()
    }
}

/// The distance the local bags are compared with: the index's, except tf-idf (its weights
/// are the SI-HKS words') and Hellinger ([`pieces_distance`]), for which it is L1.
pub fn local_distance(distance: Distance) -> Distance {
    match distance {
        Distance::TfIdf | Distance::Hellinger => Distance::L1,
        d => d,
    }
}

/// How much a local-bag distance counts against the SI-HKS distances it is compared with
/// in the rule for pieces ([`pieces_rule`]). The explanations of a query in pieces are
/// distances between different descriptors over different vocabularies, and at the same
/// quality of match the local bags' runs larger: the small-time signature also sees what
/// is small in the surface (its tessellation, the cut's edges), so with both counted alike
/// a broken shape's "pieces of one object" lost the minimum to another class's piece or
/// view by SI-HKS. Chosen on the development part (protocol 2, synth with 2 sources per
/// class and the cat and horse poses; scales 1, 0.8, 0.75, 0.7, 0.65, 0.6, 0.5): synth
/// 0.954 → 0.958, cat / horse 0.962 / 0.987 → 0.973 / 0.989, flat from 0.7 to 0.8
/// (docs/passes.md, twenty-third pass).
pub const LOCAL_SCALE: f32 = 0.75;

/// The "pieces of one object" explanation of a query in pieces: its local whole bag
/// against the library shape's, by [`local_distance`], scaled by [`LOCAL_SCALE`].
pub fn pieces_of_one_object(distance: Distance, q_local: &[f32], l_local: &[f32]) -> f32 {
    LOCAL_SCALE * local_distance(distance).eval(q_local, l_local, &[])
}

/// The distance of the SI-HKS part term of a query in pieces ([`shape_distance`]): the
/// index's, except Hellinger, for which it is L1. The two explanations of such a query
/// are compared by their minimum, so they share one distance; with Hellinger for both,
/// synth's split fell 0.73 → 0.62 (docs/passes.md, ninth pass), with L1 kept it stays.
pub fn pieces_distance(distance: Distance) -> Distance {
    match distance {
        Distance::Hellinger => Distance::L1,
        d => d,
    }
}

/// The factor that renormalises `bag`'s idf-weighted entries to sum 1: 1 / Σ bag·idf, or 0
/// for a bag with no weighted mass, or too little for f32 to invert (a bag of subnormal
/// entries in a forged index made it infinite: an `index_file` fuzz finding).
pub fn tfidf_scale(bag: &[f32], idf: &[f32]) -> f32 {
    let n: f32 = bag.iter().zip(idf).map(|(x, w)| x * w).sum();
    let r = if n > 0.0 { 1.0 / n } else { 0.0 };
    if r.is_finite() {
        r
    } else {
        0.0
    }
}

/// The distance between query shape `q` and library shape `l`: with `part_matching`,
/// min( d(q, l), min over query parts c of d(q_c, l), min over library parts e of
/// d(q, l_e) ), each d being `distance` between two bags. A query with a piece added beside
/// its source matches it through one of its parts; a query that is one piece of a
/// library shape matches through that shape's part. Part-vs-part pairs are not compared
/// (two shapes sharing one small piece must not look identical). An open one-part query
/// ([`ShapeBags::open`]) also meets each of the library shape's partial views (`l.views`
/// and `l.plane_views`, [`crate::views`]): a query with a region cut away matches its
/// source through the view cut nearest to it. Without
/// part matching, or without parts and views, this is `distance.eval(q.bag, l.bag, idf)`.
///
/// A query in several parts, with part matching and local bags on both sides
/// ([`ShapeBags::uses_local`]), is one of two things, and its distance is the smaller of
/// the two explanations:
/// - **pieces of one object**: SI-HKS describes each piece as a whole object, so the
///   halves of a shape cut in two look like nothing in the library, while their local
///   signatures, in units of the whole query's area, are the source's: the local bags,
///   whole against whole (`local_distance(distance)`);
/// - **an object with pieces added**: one of its parts is the source, whole against
///   whole by SI-HKS: min over query parts c of d(q_c, l), d being
///   [`pieces_distance`]`(distance)`;
/// - and, when the library shape has partial views, **pieces of one object** again, each
///   piece near the shape or one of its views by SI-HKS ([`pieces_through_views`]).
///
/// Measured against using the local bags alone for such queries (explore, development
/// data, README ablation): add-part 0.88 → 0.94–0.95 at equal or better split.
///
/// A closed one-part query and a library shape in pieces (with local bags on both sides)
/// are the same two things seen from the other side, so the rule above is also applied
/// with the roles swapped ([`pieces_rule`]`(l, q)`, a query having no views), and the
/// smaller distance counts: a whole object finds a broken copy of itself in the library as
/// a broken query finds the whole one. Before, only the library shape's parts were compared
/// with the query (an object with pieces added), so every whole query ranked its own
/// class's broken shapes last (protocol 2, twenty-first pass: poses 0.968 → 0.972, synth
/// 0.942 → 0.947; README). Not for an open query: a shape with a region cut away is not the
/// whole object a broken shape's pieces make up (its views explain it), and with it synth's
/// partial shapes at 40% removed fell 0.821 → 0.793 (closed only: 0.803).
pub fn shape_distance(
    distance: Distance,
    part_matching: bool,
    q: ShapeBags,
    l: ShapeBags,
    idf: &[f32],
) -> f32 {
    if part_matching {
        if let Some(d) = pieces_rule(distance, q, l, idf) {
            return d;
        }
    }
    let mut best = distance.eval(q.bag, l.bag, idf);
    if part_matching {
        for c in q.parts {
            best = best.min(distance.eval(&c.bag, l.bag, idf));
        }
        for e in l.parts {
            best = best.min(distance.eval(q.bag, &e.bag, idf));
        }
        if q.open && q.parts.is_empty() {
            best = best.min(nearest_view(distance, q.bag, l, idf));
        }
        if q.parts.is_empty() && !q.open {
            if let Some(d) = pieces_rule(distance, l, q, idf) {
                best = best.min(d);
            }
        }
    }
    best
}

/// The distance of the rule for a shape in pieces `q` (see [`shape_distance`]) to `l`:
/// the smallest of the local bags' distance (pieces of one object), a part of `q` alone
/// against `l` (an object with pieces added) and `q`'s parts through `l`'s views. `None`
/// unless `q` is in pieces and both have local bags ([`ShapeBags::uses_local`]).
pub fn pieces_rule(distance: Distance, q: ShapeBags, l: ShapeBags, idf: &[f32]) -> Option<f32> {
    if !q.uses_local(&l) {
        return None;
    }
    let (ql, ll) = (q.local?, l.local?);
    let pieces = pieces_of_one_object(distance, &ql.bag, &ll.bag);
    let part = pieces_distance(distance);
    Some(
        pieces
            .min(part_alone(part, q.parts, l, idf))
            .min(pieces_through_views(part, q.parts, l, idf)),
    )
}

/// How an open one-part query `bag` meets a library shape through its views: the nearest
/// of its whole bag, its disc views and its plane views.
pub fn nearest_view(distance: Distance, bag: &[f32], l: ShapeBags, idf: &[f32]) -> f32 {
    l.views
        .iter()
        .chain(l.plane_views)
        .map(|v| distance.eval(bag, v, idf))
        .fold(distance.eval(bag, l.bag, idf), f32::min)
}

/// How a query in pieces with pieces added meets its source: one of its parts alone,
/// min_c d(q_c, l) over the whole bag (infinity for no parts).
pub fn part_alone(distance: Distance, parts: &[PartBag], l: ShapeBags, idf: &[f32]) -> f32 {
    parts
        .iter()
        .map(|c| distance.eval(&c.bag, l.bag, idf))
        .fold(f32::INFINITY, f32::min)
}

/// How a query in pieces meets a library shape with partial views: each part c finds the
/// nearest of the shape and its views, Σ_c w_c min(d(q_c, l), min_v d(q_c, v)) over the
/// parts' area shares w_c (normalised to sum 1); infinity when `l` has no views or the
/// query no parts. A piece of a broken object resembles its source with a large region
/// cut away, which is what the views are: on the development sets, with expansion, split
/// 0.81 → 0.90 (synth) and 0.78 → 0.82 (poses, cat and horse), no new eigensolve
/// (docs/passes.md, fourteenth pass). The plane views are left out: with them a piece found some
/// other class's plane view nearer too (a second generator's shapes shattered by two
/// planes 0.80 → 0.66; docs/passes.md, eighteenth pass).
pub fn pieces_through_views(
    distance: Distance,
    parts: &[PartBag],
    l: ShapeBags,
    idf: &[f32],
) -> f32 {
    let total: f32 = parts.iter().map(|c| c.area_fraction).sum();
    if l.views.is_empty() || parts.is_empty() || total.is_nan() || total <= 0.0 {
        return f32::INFINITY;
    }
    parts
        .iter()
        .map(|c| {
            let near = l
                .views
                .iter()
                .map(|v| distance.eval(&c.bag, v, idf))
                .fold(distance.eval(&c.bag, l.bag, idf), f32::min);
            c.area_fraction * near
        })
        .sum::<f32>()
        / total
}

/// A word "occurs" in a shape when the shape's bag gives it at least this fraction of a
/// uniform share (1/V). Soft bags give every word some mass, so occurrence needs a cut.
pub const OCCURRENCE_FRACTION: f32 = 0.5;

/// Inverse document frequencies: idf_i = ln((N + 1) / (df_i + 1)) + 1, where df_i counts the
/// shapes in which word i occurs (bag_i ≥ [`OCCURRENCE_FRACTION`] / V). Smoothed so that a
/// word present everywhere keeps weight 1 and an empty library gives all ones.
pub fn idf<'a>(bags: impl IntoIterator<Item = &'a [f32]>, v: usize) -> Vec<f32> {
    let cut = OCCURRENCE_FRACTION / v.max(1) as f32;
    let mut df = vec![0u64; v];
    let mut n = 0u64;
    for b in bags {
        n += 1;
        for (d, x) in df.iter_mut().zip(b) {
            if *x >= cut {
                *d += 1;
            }
        }
    }
    df.iter()
        .map(|d| (((n + 1) as f64 / (*d + 1) as f64).ln() + 1.0) as f32)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{LocalBags, PartBag};

    #[test]
    fn a_whole_shape_meets_a_shape_in_pieces_as_the_pieces_would_meet_it() {
        // `broken` is `whole` in two pieces: SI-HKS sees each piece as another object,
        // the local bags (units of the whole area) are the same.
        let local = LocalBags {
            bag: vec![0.5, 0.3, 0.2, 0.0],
            parts: Vec::new(),
        };
        let whole = ShapeBags {
            local: Some(&local),
            ..ShapeBags::whole(&[0.7, 0.1, 0.1, 0.1])
        };
        let parts = vec![
            PartBag {
                area_fraction: 0.5,
                bag: vec![0.1, 0.7, 0.1, 0.1],
            },
            PartBag {
                area_fraction: 0.5,
                bag: vec![0.1, 0.1, 0.7, 0.1],
            },
        ];
        let broken = ShapeBags {
            parts: &parts,
            local: Some(&local),
            ..ShapeBags::whole(&[0.1, 0.4, 0.4, 0.1])
        };
        let idf = [1.0; 4];
        for d in [Distance::L1, Distance::Hellinger] {
            // The broken shape as the query: the rule for pieces, local bags at 0.
            assert_eq!(shape_distance(d, true, broken, whole, &idf), 0.0);
            // The whole shape as the query finds it at 0 too, where whole vs whole and
            // whole vs either piece are far.
            assert_eq!(shape_distance(d, true, whole, broken, &idf), 0.0);
            // Not when the one-part shape is open (a region cut away: not the whole).
            let open = ShapeBags {
                open: true,
                ..whole
            };
            let old = parts
                .iter()
                .map(|p| d.eval(whole.bag, &p.bag, &idf))
                .fold(d.eval(whole.bag, broken.bag, &idf), f32::min);
            assert!(old > 0.3, "{d:?}: {old}");
            assert_eq!(shape_distance(d, true, open, broken, &idf), old);
            // No local bags, no rule for pieces: the old terms.
            let (w, b) = (
                ShapeBags {
                    local: None,
                    ..whole
                },
                ShapeBags {
                    local: None,
                    ..broken
                },
            );
            assert_eq!(shape_distance(d, true, w, b, &idf), old);
            assert_eq!(pieces_rule(d, whole, broken, &idf), None);
        }
    }

    #[test]
    fn pieces_of_one_object_count_less_than_an_sihks_match_as_far() {
        // A query in two pieces: its local bag is 0.5 (L1) from its source's, while one
        // piece alone is 0.45 from another shape's whole SI-HKS bag. Counted alike, the
        // other shape would be nearer; the local term counts LOCAL_SCALE of its distance.
        let q_local = LocalBags {
            bag: vec![0.5, 0.5, 0.0],
            parts: Vec::new(),
        };
        let parts = vec![
            PartBag {
                area_fraction: 0.6,
                bag: vec![0.0, 0.0, 1.0],
            },
            PartBag {
                area_fraction: 0.4,
                bag: vec![0.0, 1.0, 0.0],
            },
        ];
        let query = ShapeBags {
            parts: &parts,
            local: Some(&q_local),
            ..ShapeBags::whole(&[0.0, 0.5, 0.5])
        };
        let source_local = LocalBags {
            bag: vec![0.75, 0.25, 0.0],
            parts: Vec::new(),
        };
        let source = ShapeBags {
            local: Some(&source_local),
            ..ShapeBags::whole(&[1.0, 0.0, 0.0])
        };
        let other_local = LocalBags {
            bag: vec![0.0, 0.0, 1.0],
            parts: Vec::new(),
        };
        let other = ShapeBags {
            local: Some(&other_local),
            ..ShapeBags::whole(&[0.0, 0.225, 0.775])
        };
        let d = |l| shape_distance(Distance::L1, true, query, l, &[]);
        assert!(
            (d(source) - LOCAL_SCALE * 0.5).abs() < 1e-6,
            "{}",
            d(source)
        );
        assert!((d(other) - 0.45).abs() < 1e-6, "{}", d(other));
        assert!(LOCAL_SCALE * 0.5 < 0.45 && d(source) < d(other));
    }

    #[test]
    fn tfidf_of_a_bag_too_light_to_renormalise_is_finite() {
        let idf = [1.0, 2.0, 64.0];
        assert_eq!(tfidf_scale(&[0.5, 0.25, 0.0], &idf), 1.0);
        assert_eq!(tfidf_scale(&[0.0; 3], &idf), 0.0);
        // Σ bag·idf = 2.9e-43: its reciprocal overflows f32, so the bag counts as empty.
        let light = [0.0, 0.0, 4.5e-45];
        assert!(1.0 / light.iter().zip(&idf).map(|(x, w)| x * w).sum::<f32>() == f32::INFINITY);
        assert_eq!(tfidf_scale(&light, &idf), 0.0);
        let d = Distance::TfIdf.eval(&light, &[0.5, 0.5, 0.0], &idf);
        assert!(d.is_finite(), "{d}");
    }
}
