//! heatseek-eval: here is a labelled collection, tell me how well heatseek retrieves it.
//!
//! - [`metrics`]: NN, first/second tier, E-measure, DCG, AP/mAP and the P/R curve of one
//!   ranked list, as the Princeton Shape Benchmark and SHREC define them.
//! - [`runner`]: the two protocols: leave-one-out over a collection, and SHREC 2010 style
//!   variants (queries are transformed shapes, the database is everything else), each
//!   with the SI-HKS index and a plain-HKS baseline computed from the same eigenpairs.
//! - [`report`]: `report.md` (tables), `report.json` (everything), and [`plots`] (SVG).
//! - [`demo`]: the bundled library and queries, ranked and summarised.
//! - [`spectra_cache`]: eigenpairs of collection shapes and variants kept across runs.
//!
//! ```
//! use heatseek_eval::metrics::query_metrics;
//! // Best match first; `true` = same class as the query; 3 relevant shapes exist.
//! let m = query_metrics(&[true, false, true, false, false, true], 3).unwrap();
//! assert_eq!(m.nn, 1.0);
//! assert!((m.ap - (1.0 + 2.0 / 3.0 + 0.5) / 3.0).abs() < 1e-12);
//! ```

pub mod demo;
pub mod metrics;
pub mod plots;
pub mod report;
pub mod runner;
pub mod spectra_cache;
pub mod synth;
pub mod variants;
