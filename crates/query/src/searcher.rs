//! [`Searcher`]: "here is an index and an example mesh, rank the library's shapes".
//!
//! A searcher is an immutable snapshot of one index: it owns the [`Index`], and builds the
//! search [`Engine`] for each distance the first time that distance is used (the default
//! distance's engine at construction). Every query goes through
//! [`Index::bag_for_mesh`] — the function ingest used — so the index's stored parameters
//! (never the defaults) turn the query into its bag, and a library shape given as a
//! query gets exactly its stored bag.
//!
//! Shapes are ranked by the index's shape distance ([`heatseek_index::shape_distance`]):
//! with part matching on, the min over whole vs whole, query part vs library whole and
//! query whole vs library part. Exact: one "items" engine holds every shape's whole bag
//! and part bags (row → shape), searched with the query's whole bag for k × (rows per
//! shape) rows and reduced to shapes by min — that many rows always hold the k nearest
//! shapes; each query part searches the whole-bag engine for k. Candidates merge by
//! shape (min), sorted by (distance, shape id). Every shape of the true top k reaches
//! its own minimum in some term and is within that term's top k, so nothing is missed.
//! With no parts anywhere it is the plain whole-bag search. A query in several parts,
//! when the index has local bags, searches the local whole-bag engine for k (pieces of one
//! object) and the SI-HKS whole-bag engine for k per query part (an object with pieces
//! added), merged the same way.

use std::path::{Component, Path, PathBuf};
use std::sync::OnceLock;
use std::time::Instant;

use heatseek_index::{
    expand, local_distance, median_class_size, pieces_distance, shape_distance, Distance,
    Expansion, Index, IndexError, PartBag, ShapeBags, ShapeRecord, LOCAL_SCALE,
};
use heatseek_mesh::ShapeRef;
use rayon::prelude::*;
use serde::Serialize;

use crate::engine::{
    check_query_bag, exact_distance, BagMatrix, Engine, EngineError, Metric, Strategy,
};
use crate::groups::GroupCodes;

/// One ranked shape.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Hit {
    /// The shape's id in the index.
    pub shape_id: u32,
    /// Its source path (relative to the collection root, '/' separated).
    pub path: String,
    /// Its class label.
    pub class: String,
    /// Distance to the query under the distance used (smaller = more similar).
    pub distance: f32,
    /// 1-based rank.
    pub rank: usize,
}

/// Seconds spent per stage of one query.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct QueryTimings {
    /// Reading and repairing the mesh file (0 for an in-memory mesh).
    pub load_s: f64,
    /// Laplacian + eigensolve.
    pub spectrum_s: f64,
    /// SI-HKS descriptors.
    pub sihks_s: f64,
    /// Soft quantisation into the bag.
    pub bag_s: f64,
    /// Search in the engine (bag given).
    pub search_s: f64,
    /// Everything, end to end.
    pub total_s: f64,
}

/// The answer to one query.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct QueryResult {
    /// The query file, when the query came from one.
    pub query: Option<String>,
    /// The distance the hits were ranked with.
    pub distance: Distance,
    /// Ranked hits, best first; ties by shape id.
    pub hits: Vec<Hit>,
    /// Things the user should know because the ranking may be wrong (a band too wide for
    /// the τ window, ...).
    pub warnings: Vec<String>,
    /// Things the user may want to know that do not make the ranking worse (the query was
    /// rescaled into the window, ...).
    pub notes: Vec<String>,
    /// The query's informative τ band, at its own scale.
    pub band: Option<(f64, f64)>,
    /// k: the query was described as if scaled by 2^k, so that its band fits the
    /// library's τ window (0: as given). See `heatseek_index::describe_spectrum`.
    pub rescaled_by: i32,
    /// The query's bag (V numbers summing to 1).
    pub bag: Vec<f32>,
    /// Where the time went.
    pub timings: QueryTimings,
}

/// Why a query failed.
#[derive(Debug, thiserror::Error)]
pub enum QueryError {
    /// Opening the index or making the bag failed.
    #[error(transparent)]
    Index(#[from] IndexError),
    /// The query mesh could not be loaded (the message names the file).
    #[error("{0}")]
    Mesh(#[from] heatseek_mesh::MeshError),
    /// A bag had the wrong length or was not finite.
    #[error(transparent)]
    Engine(#[from] EngineError),
    /// The search structure for a distance could not be built (e.g. bad idf weights).
    #[error("cannot build the search structure: {0}")]
    Build(String),
    /// A tf-idf search on an index whose idf has the wrong length.
    #[error("the index has {idf} idf weights for bags of {dim}")]
    Idf {
        /// Weights stored.
        idf: usize,
        /// Bag length.
        dim: usize,
    },
}

/// How a searcher ranks.
#[derive(Clone, Debug, PartialEq)]
pub struct SearchOptions {
    /// Distance override; `None` = the index's own (`params.distance`).
    pub distance: Option<Distance>,
    /// Drop hits whose source file is the query file (leave-one-out). See [`same_source`].
    pub exclude_self: bool,
    /// Which exact engine path answers (all give the same hits; Quantised is fastest as
    /// measured by benches/search.rs).
    pub strategy: Strategy,
    /// Query expansion of the ranking ([`heatseek_index::expand`]; default on,
    /// [`Expansion::OFF`] for the plain shape distance).
    pub expansion: Expansion,
}

impl Default for SearchOptions {
    fn default() -> Self {
        Self {
            distance: None,
            exclude_self: false,
            strategy: Strategy::Quantised,
            expansion: Expansion::default(),
        }
    }
}

/// Shapes a single query must not return, besides [`SearchOptions::exclude_self`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Exclusion {
    /// Record paths (as stored in the index) to drop.
    pub paths: Vec<String>,
    /// Drop hits whose source file is this file (see [`same_source`]).
    pub source: Option<PathBuf>,
}

/// The rows a bag matrix for `distance` holds: the stored bags (L1, L2), the idf-weighted
/// bags renormalised to sum 1 (tf-idf, which is then L1 between them — exactly how
/// [`Distance::TfIdf`] is defined) or their square roots (Hellinger, then L2). Keys are
/// the shape ids.
pub fn bag_matrix(
    shapes: &[ShapeRecord],
    distance: Distance,
    idf: &[f32],
) -> Result<(BagMatrix, Metric), QueryError> {
    whole_matrix(shapes, Bags::SiHks, distance, idf)
}

/// Which bags of a shape record an engine searches.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Bags {
    /// The SI-HKS bags (`bag`, `parts`).
    SiHks,
    /// The local-signature bags (`local`), for queries in several parts.
    Local,
}

impl Bags {
    fn of(self, s: &ShapeRecord) -> (&[f32], &[PartBag]) {
        match (self, &s.local) {
            (Bags::Local, Some(l)) => (&l.bag, &l.parts),
            (Bags::Local, None) => (&[], &[]),
            (Bags::SiHks, _) => (&s.bag, &s.parts),
        }
    }
}

fn whole_matrix(
    shapes: &[ShapeRecord],
    which: Bags,
    distance: Distance,
    idf: &[f32],
) -> Result<(BagMatrix, Metric), QueryError> {
    let dim = shapes
        .first()
        .map_or(idf.len().max(1), |s| which.of(s).0.len());
    let mut data = Vec::with_capacity(shapes.len() * dim);
    for s in shapes {
        let bag = which.of(s).0;
        if bag.len() != dim {
            return Err(EngineError::Shape {
                len: bag.len(),
                dim,
            }
            .into());
        }
        data.extend(transform(distance, bag, idf)?);
    }
    let keys = shapes.iter().map(|s| s.id).collect();
    Ok((BagMatrix::new(dim, data, keys)?, metric(distance)))
}

fn metric(distance: Distance) -> Metric {
    match distance {
        Distance::L2 | Distance::Hellinger => Metric::L2,
        Distance::L1 | Distance::TfIdf => Metric::L1,
    }
}

/// A bag as the engine for `distance` holds it: as it is (L1, L2), idf-weighted and
/// renormalised (tf-idf), or its square roots (Hellinger, which is then L2 between them).
fn transform(distance: Distance, bag: &[f32], idf: &[f32]) -> Result<Vec<f32>, QueryError> {
    match distance {
        Distance::TfIdf => tfidf_transform(bag, idf),
        Distance::Hellinger => Ok(bag.iter().map(|x| x.max(0.0).sqrt()).collect()),
        Distance::L1 | Distance::L2 => Ok(bag.to_vec()),
    }
}

/// The bags an open one-part query meets in a shape's views' group: its disc and plane
/// views, or its whole bag when it has none (so that no group is empty).
fn open_rows(s: &ShapeRecord) -> Vec<&Vec<f32>> {
    if s.views.is_empty() && s.plane_views.is_empty() {
        vec![&s.bag]
    } else {
        s.views.iter().chain(&s.plane_views).collect()
    }
}

/// The items matrix of part matching: every shape's whole bag followed by its part bags
/// (transformed as in [`bag_matrix`]), keyed by shape id, with the shape index (position
/// in `shapes`) of every row.
pub fn items_matrix(
    shapes: &[ShapeRecord],
    distance: Distance,
    idf: &[f32],
) -> Result<(BagMatrix, Metric, Vec<u32>), QueryError> {
    items_of(shapes, Bags::SiHks, distance, idf)
}

fn items_of(
    shapes: &[ShapeRecord],
    which: Bags,
    distance: Distance,
    idf: &[f32],
) -> Result<(BagMatrix, Metric, Vec<u32>), QueryError> {
    let dim = shapes
        .first()
        .map_or(idf.len().max(1), |s| which.of(s).0.len());
    rows_matrix(shapes, dim, distance, idf, |s| {
        let (bag, parts) = which.of(s);
        std::iter::once(bag)
            .chain(parts.iter().map(|p| p.bag.as_slice()))
            .collect()
    })
}

/// Several rows per shape (`rows` of each, transformed as in [`bag_matrix`]), keyed by
/// shape id, with the shape index (position in `shapes`) of every row.
fn rows_matrix<'a>(
    shapes: &'a [ShapeRecord],
    dim: usize,
    distance: Distance,
    idf: &[f32],
    rows: impl Fn(&'a ShapeRecord) -> Vec<&'a [f32]>,
) -> Result<(BagMatrix, Metric, Vec<u32>), QueryError> {
    rows_matrix_of(shapes, 0..shapes.len() as u32, dim, distance, idf, rows)
}

/// [`rows_matrix`] over the shapes `which` (indices into `shapes`) only.
fn rows_matrix_of<'a>(
    shapes: &'a [ShapeRecord],
    which: impl IntoIterator<Item = u32>,
    dim: usize,
    distance: Distance,
    idf: &[f32],
    rows: impl Fn(&'a ShapeRecord) -> Vec<&'a [f32]>,
) -> Result<(BagMatrix, Metric, Vec<u32>), QueryError> {
    let mut data = Vec::new();
    let mut keys = Vec::new();
    let mut owner = Vec::new();
    for i in which {
        let s = &shapes[i as usize];
        for b in rows(s) {
            if b.len() != dim {
                return Err(EngineError::Shape { len: b.len(), dim }.into());
            }
            data.extend(transform(distance, b, idf)?);
            keys.push(s.id);
            owner.push(i);
        }
    }
    Ok((BagMatrix::new(dim, data, keys)?, metric(distance), owner))
}

fn tfidf_transform(bag: &[f32], idf: &[f32]) -> Result<Vec<f32>, QueryError> {
    if idf.len() != bag.len() {
        return Err(QueryError::Idf {
            idf: idf.len(),
            dim: bag.len(),
        });
    }
    let n = heatseek_index::distance::tfidf_scale(bag, idf);
    Ok(bag.iter().zip(idf).map(|(x, w)| x * w * n).collect())
}

/// Is `record_path` (relative, '/' separated, as stored in the index) the file `query`?
///
/// True when the record's path components are the trailing components of the query path,
/// compared both as given and canonicalised (so `./poses/cat/cat-01.obj`,
/// `/abs/poses/cat/cat-01.obj` and a symlink to it all match `cat/cat-01.obj`). The index
/// stores paths relative to its collection root, not the root itself, so a copy of the
/// collection elsewhere (same relative path) also counts as "self": that is what a
/// leave-one-out over a transformed copy of the collection wants.
pub fn same_source(query: &Path, record_path: &str) -> bool {
    let rec: Vec<&str> = record_path
        .split('/')
        .filter(|c| !c.is_empty() && *c != ".")
        .collect();
    if rec.is_empty() {
        return false;
    }
    let ends_with = |p: &Path| {
        let comps: Vec<String> = p
            .components()
            .filter_map(|c| match c {
                Component::Normal(s) => Some(s.to_string_lossy().into_owned()),
                _ => None,
            })
            .collect();
        comps.len() >= rec.len()
            && comps[comps.len() - rec.len()..]
                .iter()
                .zip(&rec)
                .all(|(a, b)| a == b)
    };
    if ends_with(query) {
        return true;
    }
    // An absolute record path, or a query given through a symlink / `..`.
    match std::fs::canonicalize(query) {
        Ok(c) => ends_with(&c) || std::fs::canonicalize(record_path).is_ok_and(|r| r == c),
        Err(_) => false,
    }
}

/// The `rows` nearest rows of an engine over several rows per shape to `q`, as (shape
/// index, distance), rows of excluded shapes left out: a shape may appear more than once.
fn search_rows(
    (engine, owner): &ItemsEngine,
    q: &[f32],
    rows: usize,
    exclude: &dyn Fn(u32) -> bool,
) -> Result<Vec<(u32, f32)>, QueryError> {
    let (neigh, _) = engine.search(q, rows, &|r| exclude(owner[r as usize]))?;
    Ok(neigh
        .iter()
        .map(|n| (owner[n.row as usize], n.distance))
        .collect())
}

/// The items engine of part matching and the shape index of each of its rows.
/// An engine over several rows per shape, and the shape index of every row.
type ItemsEngine = (Engine, Vec<u32>);

/// An index opened for searching. Immutable; `Sync`, so one searcher serves many threads.
pub struct Searcher {
    index: Index,
    options: SearchOptions,
    engines: [OnceLock<Result<Engine, String>>; 4],
    /// Whole + part bags of every shape (part matching), with each row's shape index.
    items: [OnceLock<Result<ItemsEngine, String>>; 4],
    /// Every shape's whole bag and disc views, as codes for queries in pieces, per distance.
    shape_views: [OnceLock<Result<GroupCodes, String>>; 4],
    /// Every shape's disc and plane views, as codes for open one-part queries, per
    /// distance ([`open_rows`]).
    open_views: [OnceLock<Result<GroupCodes, String>>; 4],
    /// Most views of one shape.
    views_per_shape: usize,
    /// Whether some shape has views an open one-part query meets (disc or plane views).
    has_open_views: bool,
    /// Most rows one shape has in the items engine (1 + its parts); 1 = no shape has parts.
    rows_per_shape: usize,
    /// The local-signature whole bags (queries in several parts), built on first use.
    local: [OnceLock<Result<Engine, String>>; 2],
    /// Every shape has local bags (and the index a local vocabulary).
    has_local: bool,
    /// The shapes in several parts (with part matching and local bags), which a closed
    /// one-part query also meets by the rule for pieces from their side
    /// ([`heatseek_index::pieces_rule`]).
    in_pieces: Vec<u32>,
    /// Over [`Searcher::in_pieces`], per distance: their local whole bags (the local
    /// distance) and their part bags (the pieces distance), built on first use.
    in_pieces_engines: [OnceLock<Result<(ItemsEngine, ItemsEngine), String>>; 4],
    /// [`SearchOptions::expansion`] for this library's class sizes
    /// ([`Expansion::for_classes`]).
    expansion: Expansion,
    build_s: f64,
    /// The library's descriptor cache (ingest's), consulted by [`Searcher::search_file`].
    descriptor_cache: Option<PathBuf>,
}

impl std::fmt::Debug for Searcher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Searcher")
            .field("shapes", &self.index.shapes.len())
            .field("options", &self.options)
            .finish()
    }
}

fn slot(d: Distance) -> usize {
    match d {
        Distance::L1 => 0,
        Distance::L2 => 1,
        Distance::TfIdf => 2,
        Distance::Hellinger => 3,
    }
}

impl Searcher {
    /// Opens an index file and builds the engine for its distance.
    pub fn open(path: &Path) -> Result<Searcher, QueryError> {
        Self::open_with(path, SearchOptions::default())
    }

    /// [`Searcher::open`] with options.
    pub fn open_with(path: &Path, options: SearchOptions) -> Result<Searcher, QueryError> {
        Self::with_options(Index::open(path)?, options)
    }

    /// A searcher over an index already in memory, default options.
    pub fn new(index: Index) -> Result<Searcher, QueryError> {
        Self::with_options(index, SearchOptions::default())
    }

    /// A searcher over an index with options (distance override, exclude-self, strategy).
    pub fn with_options(index: Index, options: SearchOptions) -> Result<Searcher, QueryError> {
        let rows_per_shape = if index.params.part_matching {
            1 + index
                .shapes
                .iter()
                .map(|s| s.parts.len())
                .max()
                .unwrap_or(0)
        } else {
            1
        };
        let views_per_shape = index
            .shapes
            .iter()
            .map(|s| s.views.len())
            .max()
            .unwrap_or(0);
        let has_open_views = index
            .shapes
            .iter()
            .any(|s| !s.views.is_empty() || !s.plane_views.is_empty());
        let has_local = index.local_vocabulary.is_some()
            && !index.shapes.is_empty()
            && index.shapes.iter().all(|s| s.local.is_some());
        let in_pieces = if has_local && index.params.part_matching {
            (0..index.shapes.len() as u32)
                .filter(|&i| !index.shapes[i as usize].parts.is_empty())
                .collect()
        } else {
            Vec::new()
        };
        let expansion = options.expansion.for_classes(median_class_size(
            index.shapes.iter().map(|s| s.class.as_str()),
        ));
        let s = Searcher {
            index,
            options,
            expansion,
            engines: Default::default(),
            items: Default::default(),
            shape_views: Default::default(),
            open_views: Default::default(),
            views_per_shape,
            has_open_views,
            rows_per_shape,
            local: Default::default(),
            has_local,
            in_pieces,
            in_pieces_engines: Default::default(),
            build_s: 0.0,
            descriptor_cache: None,
        };
        let t = Instant::now();
        s.engine(s.distance())?;
        if rows_per_shape > 1 {
            s.items_engine(s.distance())?;
        }
        Ok(Searcher {
            build_s: t.elapsed().as_secs_f64(),
            ..s
        })
    }

    /// Looks query files up in ingest's descriptor cache `dir` first (by content hash,
    /// for the index's parameters): a file that ingest described — a library shape, or a
    /// copy of one — is then bagged from its cached descriptors without an eigensolve,
    /// and gets exactly its stored bag. A miss (or `None`) computes as before.
    pub fn with_descriptor_cache(mut self, dir: Option<PathBuf>) -> Searcher {
        self.descriptor_cache = dir;
        self
    }

    /// The index searched.
    pub fn index(&self) -> &Index {
        &self.index
    }

    /// The options in force.
    pub fn options(&self) -> &SearchOptions {
        &self.options
    }

    /// The query expansion rankings use: the options' for this library's class sizes
    /// ([`Expansion::for_classes`]).
    pub fn expansion(&self) -> Expansion {
        self.expansion
    }

    /// The distance queries are ranked with (override or the index's).
    pub fn distance(&self) -> Distance {
        self.options.distance.unwrap_or(self.index.params.distance)
    }

    /// Seconds it took to build the default engine (reported on open).
    pub fn build_seconds(&self) -> f64 {
        self.build_s
    }

    fn engine(&self, d: Distance) -> Result<&Engine, QueryError> {
        let cell = &self.engines[slot(d)];
        let built = cell.get_or_init(|| {
            bag_matrix(&self.index.shapes, d, &self.index.idf)
                .map(|(m, metric)| Engine::build(m, metric, self.options.strategy))
                .map_err(|e| e.to_string())
        });
        built.as_ref().map_err(|e| QueryError::Build(e.clone()))
    }

    fn items_engine(&self, d: Distance) -> Result<&ItemsEngine, QueryError> {
        let cell = &self.items[slot(d)];
        let built = cell.get_or_init(|| {
            items_matrix(&self.index.shapes, d, &self.index.idf)
                .map(|(m, metric, owner)| (Engine::build(m, metric, self.options.strategy), owner))
                .map_err(|e| e.to_string())
        });
        built.as_ref().map_err(|e| QueryError::Build(e.clone()))
    }

    /// The codes of every shape's whole bag and disc views for distance `d`, one group per
    /// shape (queries in pieces, [`Searcher::pieces_through_views`]), built on first use.
    fn shape_and_views(&self, d: Distance) -> Result<&GroupCodes, QueryError> {
        self.groups(&self.shape_views, d, |s| {
            std::iter::once(&s.bag).chain(&s.views).collect()
        })
    }

    /// The codes of every shape's disc and plane views for distance `d` (its whole bag when
    /// it has none), one group per shape (open one-part queries, whose whole-bag term the
    /// shapes' engine searches), built on first use.
    fn open_view_groups(&self, d: Distance) -> Result<&GroupCodes, QueryError> {
        self.groups(&self.open_views, d, open_rows)
    }

    /// One group per shape, the bags `rows(shape)`, as codes for distance `d`, built on
    /// first use in `cells`.
    fn groups<'a>(
        &'a self,
        cells: &'a [OnceLock<Result<GroupCodes, String>>; 4],
        d: Distance,
        rows: impl Fn(&ShapeRecord) -> Vec<&Vec<f32>>,
    ) -> Result<&'a GroupCodes, QueryError> {
        let (shapes, idf) = (&self.index.shapes, &self.index.idf);
        cells[slot(d)]
            .get_or_init(|| {
                let dim = shapes.first().map_or(1, |s| s.bag.len());
                let rows = |i: usize| -> Result<Vec<Vec<f32>>, QueryError> {
                    rows(&shapes[i])
                        .into_iter()
                        .map(|b| transform(d, b, idf))
                        .collect()
                };
                // A row that cannot be transformed (tf-idf with an idf of the wrong length)
                // leaves its group empty, which the builder refuses.
                let keys = shapes.iter().map(|s| s.id).collect();
                GroupCodes::build(dim, metric(d), keys, |i| rows(i).unwrap_or_default()).ok_or_else(
                    || format!("a shape's bag or view does not fit the {} codes", d.name()),
                )
            })
            .as_ref()
            .map_err(|e| QueryError::Build(e.clone()))
    }

    /// The exact k nearest shapes to an open one-part query `bag` by its nearest of a
    /// shape's views, disc and plane ([`heatseek_index::nearest_view`] without the whole
    /// bag, which the caller's engine search adds: the k nearest by the smaller of the two
    /// are among the two lists' k nearest): one pass over the codes of every shape's group
    /// ([`GroupCodes::nearest`] with one part), where an engine over every view row
    /// searched k × views rows. Leaving the whole bags out of the groups spares a ninth of
    /// the codes it reads (README, search times).
    fn open_through_views(
        &self,
        d: Distance,
        bag: &[f32],
        k: usize,
        exclude: &dyn Fn(u32) -> bool,
    ) -> Result<Vec<(u32, f32)>, QueryError> {
        let groups = self.open_view_groups(d)?;
        let (shapes, idf) = (&self.index.shapes, &self.index.idf);
        let q = transform(d, bag, idf)?;
        check_query_bag(&q, groups.dim())?;
        // Scored as the engines score a row (the transformed bags' exact distance), so an
        // open query's distances and ties are those of its other terms.
        let m = metric(d);
        let exact = |i: u32| {
            open_rows(&shapes[i as usize])
                .into_iter()
                .filter_map(|r| transform(d, r, idf).ok())
                .map(|r| exact_distance(m, &q, &r))
                .fold(f32::INFINITY, f32::min)
        };
        Ok(groups.nearest(&[(q.as_slice(), 1.0)], false, k, exclude, &exact))
    }

    /// The engine over the local-signature whole bags for distance `d` (already the local
    /// distance, L1 or L2), built on first use.
    fn local_engine(&self, d: Distance) -> Result<&Engine, QueryError> {
        let shapes = &self.index.shapes;
        let slot = usize::from(d == Distance::L2);
        self.local[slot]
            .get_or_init(|| {
                whole_matrix(shapes, Bags::Local, d, &[])
                    .map(|(m, metric)| Engine::build(m, metric, self.options.strategy))
                    .map_err(|e| e.to_string())
            })
            .as_ref()
            .map_err(|e| QueryError::Build(e.clone()))
    }

    /// The exact k nearest shapes in pieces to a closed one-part query `q` (with local bags) by
    /// their rule for pieces ([`heatseek_index::pieces_rule`]`(l, q)`): the k nearest by
    /// their local whole bag, and the k nearest by their nearest part (k × the most parts
    /// rows, reduced by shape), each among those lists' k nearest. A query with views
    /// (never one made from a mesh) would add a views term: such a query is scored shape
    /// by shape.
    fn meet_in_pieces(
        &self,
        d: Distance,
        q: ShapeBags,
        k: usize,
        exclude: &dyn Fn(u32) -> bool,
    ) -> Result<Vec<(u32, f32)>, QueryError> {
        let (shapes, idf) = (&self.index.shapes, &self.index.idf);
        let Some(local) = q.local else {
            return Ok(Vec::new());
        };
        if !q.views.is_empty() {
            return Ok(self
                .in_pieces
                .iter()
                .filter(|&&i| !exclude(i))
                .filter_map(|&i| {
                    heatseek_index::pieces_rule(d, shapes[i as usize].as_bags(), q, idf)
                        .map(|x| (i, x))
                })
                .collect());
        }
        let (local_engine, part_engine) = self.in_pieces_engines(d)?;
        let local_q = transform(local_distance(d), &local.bag, &[])?;
        let mut out: Vec<(u32, f32)> = search_rows(local_engine, &local_q, k, exclude)?
            .into_iter()
            .map(|(i, x)| (i, LOCAL_SCALE * x))
            .collect();
        let rows = k.saturating_mul(self.rows_per_shape.max(2) - 1);
        let part_q = transform(pieces_distance(d), q.bag, idf)?;
        out.extend(search_rows(part_engine, &part_q, rows, exclude)?);
        Ok(out)
    }

    /// The engines of [`Searcher::meet_in_pieces`] for distance `d`, built on first use.
    fn in_pieces_engines(&self, d: Distance) -> Result<&(ItemsEngine, ItemsEngine), QueryError> {
        let (shapes, idf) = (&self.index.shapes, &self.index.idf);
        let strategy = self.options.strategy;
        self.in_pieces_engines[slot(d)]
            .get_or_init(|| {
                let which = || self.in_pieces.iter().copied();
                let first = &shapes[self.in_pieces[0] as usize];
                let local_dim = first.local.as_ref().map_or(1, |l| l.bag.len());
                let engine = |(m, metric, owner): (BagMatrix, Metric, Vec<u32>)| {
                    (Engine::build(m, metric, strategy), owner)
                };
                let local =
                    rows_matrix_of(shapes, which(), local_dim, local_distance(d), &[], |s| {
                        s.local.iter().map(|l| l.bag.as_slice()).collect()
                    });
                let parts = rows_matrix_of(
                    shapes,
                    which(),
                    first.bag.len(),
                    pieces_distance(d),
                    idf,
                    |s| s.parts.iter().map(|p| p.bag.as_slice()).collect(),
                );
                match (local, parts) {
                    (Ok(l), Ok(p)) => Ok((engine(l), engine(p))),
                    (Err(e), _) | (_, Err(e)) => Err(e.to_string()),
                }
            })
            .as_ref()
            .map_err(|e| QueryError::Build(e.clone()))
    }

    /// Hits for a bag (already made with this index's parameters), best first.
    /// A bag of the wrong length or with non-finite values gives no hits.
    pub fn search_bag(&self, bag: &[f32], k: usize) -> Vec<Hit> {
        self.search_bag_excluding(bag, k, &Exclusion::default())
            .unwrap_or_default()
    }

    /// [`Searcher::search_bag`] with exclusions, and errors instead of an empty list.
    pub fn search_bag_excluding(
        &self,
        bag: &[f32],
        k: usize,
        exclusion: &Exclusion,
    ) -> Result<Vec<Hit>, QueryError> {
        self.search_shape(bag, &[], k, exclusion)
    }

    /// The k nearest shapes to a query given by its whole bag and its part bags (as
    /// `Index::bag_for_mesh` makes them) under the index's shape distance, with exclusions.
    /// Sorted by (distance, shape id). Without local bags: see [`Searcher::search_bags`].
    pub fn search_shape(
        &self,
        bag: &[f32],
        parts: &[PartBag],
        k: usize,
        exclusion: &Exclusion,
    ) -> Result<Vec<Hit>, QueryError> {
        let q = ShapeBags {
            bag,
            parts,
            local: None,
            views: &[],
            plane_views: &[],
            open: false,
        };
        self.search_bags(q, k, exclusion)
    }

    /// The k nearest shapes to a query given by all its bags, under the index's shape
    /// distance ([`heatseek_index::shape_distance`]): a query in several parts, with local
    /// bags, is ranked by its local-signature bags. Sorted by (distance, shape id), then,
    /// unless [`SearchOptions::expansion`] is off, the first `max(k, shortlist)` re-ranked
    /// by query expansion (the hits' distances are then the expanded scores).
    pub fn search_bags(
        &self,
        q: ShapeBags,
        k: usize,
        exclusion: &Exclusion,
    ) -> Result<Vec<Hit>, QueryError> {
        let expansion = self.expansion;
        // No more hits than shapes: a huge k (`-k 10000000000000`) must not size the lists.
        let want = k.min(self.index.shapes.len());
        let k = expansion.fetch(want);
        let part_matching = self.index.params.part_matching;
        let d = self.distance();
        let idf = &self.index.idf;
        let shapes = &self.index.shapes;
        let exclude = |i: u32| {
            let rec = &shapes[i as usize];
            exclusion.paths.contains(&rec.path)
                || exclusion
                    .source
                    .as_deref()
                    .is_some_and(|src| same_source(src, &rec.path))
        };
        // (shape index, distance) candidates, merged by shape (min).
        let mut best: std::collections::HashMap<u32, f32> = Default::default();
        let mut offer = |i: u32, dist: f32| {
            let e = best.entry(i).or_insert(dist);
            *e = e.min(dist);
        };
        let parts = if part_matching { q.parts } else { &[] };
        // The distance of the query-part term: `pieces_distance` for a query in pieces
        // ranked by its local bags, else the index's.
        let mut part_d = d;
        // Whether a query part alone against the whole bags was already searched.
        let mut parts_alone_searched = false;
        match q.local {
            Some(l) if part_matching && self.has_local && !parts.is_empty() => {
                // Pieces of one object (local bags, whole vs whole) or an object with
                // pieces added (a query part vs the library's whole bags): see
                // heatseek_index::shape_distance.
                let local = self.local_engine(local_distance(d))?;
                let (neigh, _) = local.search(&l.bag, k, &exclude)?;
                // Scaled as heatseek_index::pieces_of_one_object scales it.
                neigh
                    .iter()
                    .for_each(|n| offer(n.row, LOCAL_SCALE * n.distance));
                part_d = pieces_distance(d);
                if let Some(found) = self.pieces_through_views(part_d, parts, k, &exclude)? {
                    found.into_iter().for_each(|(i, dist)| offer(i, dist));
                    parts_alone_searched = true;
                }
            }
            _ => {
                // Only an open one-part query meets views (shape_distance).
                let meets_views = part_matching && q.open && parts.is_empty();
                if meets_views && self.has_open_views {
                    for (i, dist) in self.open_through_views(d, q.bag, k, &exclude)? {
                        offer(i, dist);
                    }
                }
                // Library shapes in pieces meet a closed one-part query by their rule for
                // pieces too (shape_distance).
                if parts.is_empty() && !q.open && q.local.is_some() && !self.in_pieces.is_empty() {
                    for (i, dist) in self.meet_in_pieces(d, q, k, &exclude)? {
                        offer(i, dist);
                    }
                }
                let q = transform(d, q.bag, idf)?;
                if self.rows_per_shape > 1 && part_matching {
                    let rows = k.saturating_mul(self.rows_per_shape);
                    for (i, dist) in search_rows(self.items_engine(d)?, &q, rows, &exclude)? {
                        offer(i, dist);
                    }
                } else {
                    let (neigh, _) = self.engine(d)?.search(&q, k, &exclude)?;
                    neigh.iter().for_each(|n| offer(n.row, n.distance));
                }
            }
        }
        if !parts_alone_searched {
            let engine = self.engine(part_d)?;
            for p in parts {
                let (neigh, _) = engine.search(&transform(part_d, &p.bag, idf)?, k, &exclude)?;
                neigh.iter().for_each(|n| offer(n.row, n.distance));
            }
        }
        let mut found: Vec<(u32, f32)> = best.into_iter().collect();
        found.sort_by(|a, b| {
            a.1.total_cmp(&b.1)
                .then(shapes[a.0 as usize].id.cmp(&shapes[b.0 as usize].id))
        });
        found.truncate(k);
        expand(&mut found, &expansion, |r, l| {
            shape_distance(
                d,
                part_matching,
                shapes[r as usize].as_bags(),
                shapes[l as usize].as_bags(),
                idf,
            )
        });
        found.truncate(want);
        Ok(found
            .iter()
            .enumerate()
            .map(|(r, &(i, distance))| {
                let rec = &shapes[i as usize];
                Hit {
                    shape_id: rec.id,
                    path: rec.path.clone(),
                    class: rec.class.clone(),
                    distance,
                    rank: r + 1,
                }
            })
            .collect())
    }

    /// The exact k nearest shapes for two explanations of a query in pieces `parts`, by the
    /// smaller: [`heatseek_index::pieces_through_views`] and a part alone against the whole
    /// bag (min_c d(q_c, l), [`heatseek_index::shape_distance`]). One pass over the codes of
    /// every shape's whole bag and views bounds both ([`GroupCodes::nearest`]), and the
    /// shapes the bounds do not rule out are scored exactly. None without views (the caller
    /// then searches the parts alone).
    fn pieces_through_views(
        &self,
        d: Distance,
        parts: &[PartBag],
        k: usize,
        exclude: &dyn Fn(u32) -> bool,
    ) -> Result<Option<Vec<(u32, f32)>>, QueryError> {
        if self.views_per_shape == 0 {
            return Ok(None);
        }
        let groups = self.shape_and_views(d)?;
        let (shapes, idf) = (&self.index.shapes, &self.index.idf);
        let queries = parts
            .iter()
            .map(|p| transform(d, &p.bag, idf))
            .collect::<Result<Vec<_>, _>>()?;
        // Refused as the engines refuse a query bag: of the wrong length, or not finite.
        for q in &queries {
            check_query_bag(q, groups.dim())?;
        }
        let pieces: Vec<(&[f32], f32)> = queries
            .iter()
            .zip(parts)
            .map(|(q, p)| (q.as_slice(), p.area_fraction))
            .collect();
        let exact = |i: u32| {
            let l = shapes[i as usize].as_bags();
            heatseek_index::part_alone(d, parts, l, idf)
                .min(heatseek_index::pieces_through_views(d, parts, l, idf))
        };
        Ok(Some(groups.nearest(&pieces, true, k, exclude, &exact)))
    }

    /// Ranks the library for an in-memory mesh or point cloud (no source file, so nothing
    /// is excluded).
    pub fn search<'a>(
        &self,
        mesh: impl Into<ShapeRef<'a>>,
        k: usize,
    ) -> Result<QueryResult, QueryError> {
        self.search_mesh(mesh, k, &Exclusion::default())
    }

    /// Ranks the library for a mesh or a point cloud, with exclusions.
    pub fn search_mesh<'a>(
        &self,
        mesh: impl Into<ShapeRef<'a>>,
        k: usize,
        exclusion: &Exclusion,
    ) -> Result<QueryResult, QueryError> {
        let t0 = Instant::now();
        let mb = self.index.bag_for_mesh(mesh)?;
        self.search_bagged(mb, t0, k, exclusion)
    }

    /// The second half of [`Searcher::search_mesh`]: the query's bags (made since `t0`)
    /// ranked, with notes, warnings and timings.
    fn search_bagged(
        &self,
        mb: heatseek_index::MeshBag,
        t0: Instant,
        k: usize,
        exclusion: &Exclusion,
    ) -> Result<QueryResult, QueryError> {
        let t1 = Instant::now();
        let hits = self.search_bags(mb.as_bags(), k, exclusion)?;
        let t2 = Instant::now();
        let w = &self.index.params.descriptor.sihks.window;
        let mut warnings = Vec::new();
        let mut notes = Vec::new();
        if let Some(n) = mb.refinement.note() {
            notes.push(n);
        }
        if mb.rescaled_by != 0 {
            notes.push(rescale_note(mb.band, mb.rescaled_by));
        }
        if !mb.fits_window {
            warnings.push(misfit_warning(mb.band, mb.rescaled_by, w));
        }
        Ok(QueryResult {
            query: None,
            distance: self.distance(),
            hits,
            warnings,
            notes,
            band: Some(mb.band),
            rescaled_by: mb.rescaled_by,
            bag: mb.bag,
            timings: QueryTimings {
                load_s: 0.0,
                spectrum_s: mb.timings.spectrum_s,
                sihks_s: mb.timings.sihks_s,
                bag_s: mb.timings.bag_s
                    + ((t1 - t0).as_secs_f64()
                        - mb.timings.spectrum_s
                        - mb.timings.sihks_s
                        - mb.timings.bag_s)
                        .max(0.0),
                search_s: (t2 - t1).as_secs_f64(),
                total_s: (t2 - t0).as_secs_f64(),
            },
        })
    }

    /// Loads a mesh file and ranks the library for it; with `exclude_self` set, hits whose
    /// source is this file are dropped.
    pub fn search_file(&self, path: &Path, k: usize) -> Result<QueryResult, QueryError> {
        let t0 = Instant::now();
        let exclusion = Exclusion {
            paths: Vec::new(),
            source: self.options.exclude_self.then(|| path.to_path_buf()),
        };
        if let Some(mut mb) = self.cached_bag(path)? {
            // Nothing was eigensolved or described for this query.
            mb.timings.spectrum_s = 0.0;
            mb.timings.sihks_s = 0.0;
            // Reading, hashing and the cache entry count as load; the bag as bag.
            let load_s = (t0.elapsed().as_secs_f64() - mb.timings.bag_s).max(0.0);
            let mut r = self.search_bagged(mb, t0, k, &exclusion)?;
            r.query = Some(path.display().to_string());
            r.timings.load_s = load_s;
            r.timings.bag_s = (r.timings.bag_s - load_s).max(0.0);
            return Ok(r);
        }
        let (shape, _report) = heatseek_mesh::load_shape(path)?;
        let load_s = t0.elapsed().as_secs_f64();
        let mut r = self.search_mesh(&shape, k, &exclusion)?;
        r.query = Some(path.display().to_string());
        r.timings.load_s = load_s;
        r.timings.total_s += load_s;
        Ok(r)
    }

    /// The bag of `path` from the descriptor cache, when one is set and holds the file's
    /// content; `None` on a miss or an unreadable file (the normal path reports why).
    fn cached_bag(&self, path: &Path) -> Result<Option<heatseek_index::MeshBag>, QueryError> {
        let Some(dir) = &self.descriptor_cache else {
            return Ok(None);
        };
        let Ok(data) = std::fs::read(path) else {
            return Ok(None);
        };
        let hash = *blake3::hash(&data).as_bytes();
        match heatseek_ingest::cache::cached_descriptors(dir, &hash, &self.index.params) {
            Some(d) => Ok(Some(self.index.bag_for_descriptors(&d)?)),
            None => Ok(None),
        }
    }

    /// [`Searcher::search_file`] for the bytes of a mesh file already in memory (an upload):
    /// `name` labels the query and its errors (it is never opened), `format` is the file's
    /// format. Nothing is excluded.
    pub fn search_bytes(
        &self,
        data: &[u8],
        format: heatseek_mesh::Format,
        name: &str,
        k: usize,
    ) -> Result<QueryResult, QueryError> {
        let t0 = Instant::now();
        let (mesh, _report) = heatseek_mesh::load_shape_bytes(data, format)
            .map_err(|e| e.with_path(Path::new(name)))?;
        let load_s = t0.elapsed().as_secs_f64();
        let mut r = self.search_mesh(&mesh, k, &Exclusion::default())?;
        r.query = Some(name.to_string());
        r.timings.load_s = load_s;
        r.timings.total_s += load_s;
        Ok(r)
    }

    /// [`Searcher::search_file`] for many files in parallel (rayon); results in input order.
    pub fn search_many<P: AsRef<Path> + Sync>(
        &self,
        paths: &[P],
        k: usize,
    ) -> Vec<Result<QueryResult, QueryError>> {
        paths
            .par_iter()
            .map(|p| self.search_file(p.as_ref(), k))
            .collect()
    }
}

/// The one-line note for a query described as if scaled by 2^`k`.
pub fn rescale_note(band: (f64, f64), k: i32) -> String {
    let m = heatseek_descriptor::shift_band(band, k);
    format!(
        "rescaled by ×{} (≈ {}) into the library's τ window, band τ ∈ [{:.1}, {:.1}] → [{:.1}, \
         {:.1}] (SI-HKS is scale-invariant: this is the ranking at the library's scale)",
        heatseek_descriptor::pow2_superscript(k),
        heatseek_descriptor::readable_factor(2f64.powi(k)),
        band.0,
        band.1,
        m.0,
        m.1
    )
}

/// Why a query's band cannot be placed in the window `w` (after the rescale 2^`k`).
pub fn misfit_warning(band: (f64, f64), k: i32, w: &heatseek_descriptor::TauWindow) -> String {
    let unreliable = "its descriptors, and so this ranking, are unreliable";
    if !(band.0.is_finite() && band.1.is_finite()) {
        return format!(
            "the query has no informative τ band (no part has eigenpairs): {unreliable}"
        );
    }
    let width = (band.1 - band.0).abs();
    let room = w.max - w.min - 2.0 * heatseek_descriptor::WINDOW_MARGIN;
    let m = heatseek_descriptor::shift_band(band, k);
    let why = if width > room {
        format!(
            "is {width:.1} τ wide, wider than the {room:.1} τ the library's window [{:.2}, {:.2}] \
             holds inside its margins: no rescaling can fit it",
            w.min, w.max
        )
    } else {
        format!(
            "is {width:.1} τ wide and the library's window [{:.2}, {:.2}] holds {room:.1} τ inside \
             its margins, but a power of two moves the band by whole steps of 2 τ and none \
             places it inside (best: [{:.2}, {:.2}])",
            w.min, w.max, m.0, m.1
        )
    };
    format!(
        "the query's spectral band τ ∈ [{:.2}, {:.2}] {why}: {unreliable}",
        band.0, band.1
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use heatseek_descriptor::TauWindow;

    #[test]
    fn notes_and_warnings_say_what_happened() {
        let n = rescale_note((180.9, 198.1), -99);
        assert!(n.contains("×2⁻⁹⁹") && n.contains("1.6e-30"), "{n}");
        assert!(n.contains("[180.9, 198.1] → [-17.1, 0.1]"), "{n}");
        let w = TauWindow {
            min: -10.0,
            max: 6.0,
            step: 0.125,
        };
        // 17 τ wide, 10 τ usable: no rescaling can fit it.
        let m = misfit_warning((-18.4, -1.4), 2, &w);
        assert!(
            m.contains("17.0 τ wide, wider than the 10.0 τ") && m.contains("no rescaling"),
            "{m}"
        );
        // 9.5 wide, needing a shift in [-1, -0.5]: not a multiple of 2.
        let b = (-6.0, 3.5);
        let p = heatseek_descriptor::placement(b, &w);
        assert!(!p.fits);
        let m = misfit_warning(b, p.exponent, &w);
        assert!(m.contains("whole steps of 2 τ"), "{m}");
        assert!(misfit_warning((f64::NAN, f64::NAN), 0, &w).contains("no informative"));
    }
}
