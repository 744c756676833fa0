//! heatseek-query: "here is an example mesh, rank the library's shapes".
//!
//! * [`engine`]: exact k-nearest-bag search over a bag matrix (scan, kiddo tree over a
//!   PCA projection, quantised filter-and-refine), independent of any index.
//! * [`synthetic`]: synthetic bag matrices for tests and benchmarks.

pub mod engine;
pub mod synthetic;

pub use engine::{BagMatrix, Engine, EngineError, Metric, Neighbour, SearchStats, Strategy};
pub mod searcher;

pub use searcher::{
    bag_matrix, same_source, Exclusion, Hit, QueryError, QueryResult, QueryTimings, SearchOptions,
    Searcher,
};
