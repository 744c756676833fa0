//! heatseek-query: "here is an example mesh, rank the library's shapes".
//!
//! * [`Searcher`]: opens an index once ([`Searcher::open`] / [`Searcher::new`]) and ranks
//!   its shapes for a mesh ([`Searcher::search`]), a mesh file ([`Searcher::search_file`]),
//!   a bag ([`Searcher::search_bag`]) or many files in parallel ([`Searcher::search_many`],
//!   input order). The query's bag comes from `Index::bag_for_mesh` — ingest's own
//!   function, with the index's stored parameters — so a library mesh given as a query gets
//!   its stored bag, bit for bit. Options: distance override (L1, L2, tf-idf), exclude
//!   the query's own source file (leave-one-out), strategy.
//! * [`engine`]: exact k-nearest-bag search over a plain bag matrix, independent of any
//!   index: an f32 scan (the reference), a kiddo tree over a PCA projection with
//!   branch and bound, and a u8-quantised filter-and-refine scan (the default: fastest as
//!   measured by `benches/search.rs`). All three return the same hits, distances to the
//!   bit, ties broken by shape id. Nothing is approximate.
//! * [`report`]: the JSON objects of an answer and of a library, the same for every front
//!   end (CLI `--json`, HTTP).
//! * [`synthetic`]: synthetic bag matrices for tests and benchmarks.
//!
//! ```
//! use heatseek_query::{BagMatrix, Engine, Metric, Strategy};
//! // Three 4-word bags; the query is closest to row 2, then row 0.
//! let bags = BagMatrix::with_row_keys(4, vec![
//!     0.4, 0.3, 0.2, 0.1,
//!     0.0, 0.0, 0.5, 0.5,
//!     0.5, 0.3, 0.1, 0.1,
//! ]).unwrap();
//! let engine = Engine::build(bags, Metric::L1, Strategy::Quantised);
//! let (hits, _stats) = engine.search(&[0.5, 0.3, 0.15, 0.05], 2, &|_row| false).unwrap();
//! assert_eq!(hits.iter().map(|h| h.row).collect::<Vec<_>>(), vec![2, 0]);
//! ```

pub mod engine;
pub mod groups;
mod huge_pages;
pub mod report;
pub mod searcher;
pub mod synthetic;

pub use engine::{BagMatrix, Engine, EngineError, Metric, Neighbour, SearchStats, Strategy};
pub use searcher::{
    bag_matrix, items_matrix, same_source, Exclusion, Hit, QueryError, QueryResult, QueryTimings,
    SearchOptions, Searcher,
};
