//! Partial views of library shapes, for queries that are partial shapes.
//!
//! A shape with a region cut away (a scan of one side, a broken object) has a different
//! heat diffusion everywhere, so its SI-HKS matches no whole shape well: partial queries
//! were the weakest kind of issue 12 (mAP 0.69 on synth, 0.37 at 40% removed). The index
//! therefore also describes each library shape with a geodesic disc of
//! [`ViewParams::fraction`] of its area removed around each of [`ViewParams::count`]
//! well-spread centres (`heatseek_mesh::crop::partial_views`), and bags those views with
//! the library's words. An open one-part query is compared with a library shape's views as
//! with its parts: the distance is the smallest of the whole and each view
//! ([`crate::shape_distance`]); a query in pieces meets them part by part
//! ([`crate::pieces_through_views`]). Only the library pays (one eigensolve per view at
//! ingest); a query is described once, as before.
//!
//! A region around a point is not the only way a shape comes partial: a scan of one side,
//! or a saw, cuts it straight. So each shape also gets, for the same centres, a plane
//! view: the shape without the [`ViewParams::plane_fraction`] of its area beyond a plane
//! facing the centre (`heatseek_mesh::crop::plane_views`). Only open one-part queries meet
//! those; a query's pieces meet the disc views alone.

use heatseek_descriptor::{Descriptors, Params};
use heatseek_mesh::TriMesh;
use serde::{Deserialize, Serialize};

use crate::describe_mesh;

/// A query meets the library's views when its longest boundary loop is at least this many
/// times the square root of its area (`heatseek_mesh::crop::longest_boundary_loop`): a
/// shape with a region cut away, not a closed one nor one with a few small holes. On the
/// development data partial shapes measure 0.26–1.19 at 5% removed and 1.36–4.47 at 40%,
/// holes and micro-holes at most 0.40, every other kind at most 0.29. Closed queries must
/// not meet views: with every one-part query meeting them, synth's shot noise fell
/// 0.93 → 0.86 (docs/passes.md, thirteenth pass).
pub const OPEN_FROM: f32 = 0.5;

/// Whether a shape whose longest boundary loop over √area is `boundary` is open
/// ([`OPEN_FROM`]).
pub fn is_open(boundary: f32) -> bool {
    boundary >= OPEN_FROM
}

/// At most this many views per shape: each is one more row to search for a one-part
/// query, so the cap bounds search cost (with [`crate::MAX_PARTS`]).
pub const MAX_VIEWS: usize = 16;

/// How many partial views each library shape gets, and how much of it each view lacks.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ViewParams {
    /// Views per shape (0: none, the index as before format 8).
    pub count: u32,
    /// Share of the area each view removes, in (0, 1).
    pub fraction: f64,
    /// Share of the area each plane view removes, in (0, 1); 0: no plane views (indexes
    /// before format 9, `heatseek index --plane-views 0`).
    pub plane_fraction: f64,
}

impl ViewParams {
    /// No views (indexes of format 7 and older, `heatseek index --views 0`).
    pub const NONE: ViewParams = ViewParams {
        count: 0,
        fraction: 0.4,
        plane_fraction: 0.0,
    };

    /// Whether these parameters ask for plane views.
    pub fn has_planes(&self) -> bool {
        self.count > 0 && self.plane_fraction > 0.0 && self.plane_fraction < 1.0
    }
}

impl Default for ViewParams {
    /// 4 views with 40% removed. Chosen on the development sets (explore, strengths 1 and
    /// 5, with query expansion; synth / poses-dev, partial queries in brackets): no views
    /// 0.937 / 0.970 (0.68 / 0.88); 4 × 30% 0.947 / 0.972 (0.83 / 0.91); 4 × 40% 0.953 /
    /// 0.973 (0.92 / 0.93); 4 × 50% 0.951 on synth (0.88); 2, 6 or 8 views, or two cut
    /// sizes mixed, did worse (docs/passes.md, thirteenth pass). And 4 plane views with 30% cut
    /// away ([`DEFAULT_PLANE_FRACTION`]).
    fn default() -> Self {
        ViewParams {
            count: 4,
            fraction: 0.4,
            plane_fraction: DEFAULT_PLANE_FRACTION,
        }
    }
}

/// The default [`ViewParams::plane_fraction`]. Chosen on the development part (protocol 2,
/// synth with 2 sources per class / the cat and horse poses; all, then partial queries):
/// no plane views 0.936 / 0.962 (0.815 / 0.908); 20% 0.936 / 0.962 (0.824 / 0.915); 30%
/// 0.937 / 0.962 (0.833 / 0.910); 40% 0.936 / 0.962 (0.817 / 0.914). Held out, the lion's
/// queries: 0.952 → 0.952, partial 0.904 → 0.911 (docs/passes.md, eighteenth pass).
pub const DEFAULT_PLANE_FRACTION: f64 = 0.3;

/// The SI-HKS descriptors of `mesh`'s partial views under `params` (the index's
/// descriptor parameters; the local signature is not computed for views, which only one-part
/// queries meet). A view whose spectrum fails is left out: a shape keeps the views it has.
pub fn describe_views(mesh: &TriMesh, views: &ViewParams, params: &Params) -> Vec<Descriptors> {
    if views.count == 0 || !(views.fraction > 0.0 && views.fraction < 1.0) {
        return Vec::new();
    }
    let count = (views.count as usize).min(MAX_VIEWS);
    describe_each(
        &heatseek_mesh::crop::partial_views(mesh, count, &[views.fraction]),
        params,
    )
}

/// The SI-HKS descriptors of `mesh`'s plane views under `params`, as [`describe_views`]
/// describes its disc views; empty without plane views.
pub fn describe_plane_views(
    mesh: &TriMesh,
    views: &ViewParams,
    params: &Params,
) -> Vec<Descriptors> {
    if !views.has_planes() {
        return Vec::new();
    }
    let count = (views.count as usize).min(MAX_VIEWS);
    describe_each(
        &heatseek_mesh::crop::plane_views(mesh, count, views.plane_fraction),
        params,
    )
}

/// The SI-HKS of each view, without the local signature; a view whose spectrum fails is
/// left out.
fn describe_each(views: &[TriMesh], params: &Params) -> Vec<Descriptors> {
    let p = Params {
        local: heatseek_descriptor::LocalParams::default(),
        ..params.clone()
    };
    views
        .iter()
        .filter_map(|v| describe_mesh(v, &p).ok().map(|d| d.descriptors))
        .collect()
}
