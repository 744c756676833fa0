//! The bundled demo: index the repository's `index/` library, query every mesh in
//! `queries/`, print each query's top hits and a precision/recall summary.
//!
//! It is the product's main job end to end — [`heatseek_ingest::ingest_dir`] builds the
//! index exactly as `heatseek index` does, [`heatseek_query::Searcher`] answers exactly as
//! `heatseek query` does — plus a score: each query's intended class (from the queries
//! folder's manifest, its sub-folder, or its file name) against its full ranking of the
//! library. The query is not in the library, so K = the class's size there.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use heatseek_ingest::{ingest_dir, scan_dir, IngestOptions, IngestSummary};
use heatseek_query::{Hit, Searcher};
use serde::Serialize;

use crate::metrics::{query_metrics, QueryMetrics, Summary};

/// Where the demo reads and writes.
#[derive(Clone, Debug)]
pub struct DemoOptions {
    /// The library folder (the repo's `index/`).
    pub library: PathBuf,
    /// The queries folder (the repo's `queries/`).
    pub queries: PathBuf,
    /// Where the index file and the descriptor cache go (`None`: in memory, nothing written).
    pub work: Option<PathBuf>,
    /// Worker threads (0: all cores).
    pub jobs: usize,
    /// Hits printed per query.
    pub top: usize,
}

/// One query's outcome.
#[derive(Clone, Debug, Serialize)]
pub struct DemoQuery {
    /// Path relative to the queries folder.
    pub path: String,
    /// The class it should find, when known.
    pub intended: Option<String>,
    /// How the query was made, when the manifest says (e.g. "scale 3").
    pub variant: Option<String>,
    /// Its top hits.
    pub hits: Vec<Hit>,
    /// Warnings from the searcher (τ band outside the window, ...).
    pub warnings: Vec<String>,
    /// Metrics of the full ranking against the intended class.
    pub metrics: Option<QueryMetrics>,
    /// The error, when the query failed.
    pub error: Option<String>,
    /// Seconds for this query (load, eigenpairs, bag, search).
    pub seconds: f64,
}

/// Everything the demo did.
#[derive(Clone, Debug, Serialize)]
pub struct DemoResult {
    /// The library folder.
    pub library: String,
    /// Shapes indexed, and per class.
    pub classes: BTreeMap<String, usize>,
    /// What ingest reported.
    pub ingest: IngestSummary,
    /// Where the index file was written, if it was.
    pub index_file: Option<PathBuf>,
    /// The queries, in path order.
    pub queries: Vec<DemoQuery>,
    /// mAP, NN, FT... over the queries whose intended class is known.
    pub summary: Option<Summary>,
    /// Seconds: indexing, querying, total.
    pub timings: Vec<(String, f64)>,
}

/// Why the demo could not run.
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    /// A folder is missing (the message says which and how to make it).
    #[error("{0}")]
    Missing(String),
    /// Indexing failed as a whole.
    #[error("indexing {path}: {source}")]
    Ingest {
        /// The library folder.
        path: String,
        /// Ingest's error.
        source: heatseek_ingest::IngestError,
    },
    /// Opening a searcher or writing the index failed.
    #[error("{0}")]
    Other(String),
}

/// A query's intended class and variant, as the queries folder's manifest gives them.
#[derive(Clone, Debug, Default)]
pub struct Intended {
    /// Class of the source shape.
    pub class: Option<String>,
    /// "kind strength" of the variant.
    pub variant: Option<String>,
}

/// Splits one CSV line (fields may be double-quoted, with `""` for a quote).
fn csv_fields(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur).trim().to_string()),
            _ => cur.push(c),
        }
    }
    out.push(cur.trim().to_string());
    out
}

/// The queries folder's manifest, if present: `manifest.json` as `heatseek variants`
/// writes it ([`crate::variants::VariantManifest`]), else `manifest.csv` with a header row
/// naming at least `path` (relative to the folder) and `class` (optionally `kind`,
/// `strength`). Returns path → intended.
pub fn read_manifest(queries: &Path) -> BTreeMap<String, Intended> {
    if let Some(m) = std::fs::read_to_string(queries.join("manifest.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<crate::variants::VariantManifest>(&t).ok())
    {
        return m
            .variants
            .into_iter()
            .map(|v| {
                (
                    v.path,
                    Intended {
                        class: Some(v.class),
                        variant: Some(format!("{} {}", v.kind.name(), v.strength)),
                    },
                )
            })
            .collect();
    }
    let mut out = BTreeMap::new();
    let Ok(text) = std::fs::read_to_string(queries.join("manifest.csv")) else {
        return out;
    };
    let mut lines = text
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'));
    let Some(header) = lines.next() else {
        return out;
    };
    let cols: Vec<String> = csv_fields(header)
        .into_iter()
        .map(|c| c.to_lowercase())
        .collect();
    let col = |name: &str| cols.iter().position(|c| c == name);
    let (Some(pc), cc) = (col("path").or_else(|| col("file")), col("class")) else {
        return out;
    };
    let (kc, sc) = (col("kind"), col("strength"));
    for l in lines {
        let f = csv_fields(l);
        let get = |c: Option<usize>| c.and_then(|i| f.get(i)).cloned();
        let Some(path) = get(Some(pc)) else { continue };
        let variant = match (get(kc), get(sc)) {
            (Some(k), Some(s)) => Some(format!("{k} {s}")),
            (Some(k), None) => Some(k),
            _ => None,
        };
        out.insert(
            path,
            Intended {
                class: get(cc).filter(|c| !c.is_empty()),
                variant,
            },
        );
    }
    out
}

/// A query's intended class without a manifest: its sub-folder when that names a library
/// class, else the longest library class its file name starts with (`lion-3-scaled.obj`
/// → `lion`, `ball_on_stand_2.obj` → `ball_on_stand`).
pub fn intended_from_name(rel: &str, classes: &[String]) -> Option<String> {
    let parts: Vec<&str> = rel.split('/').collect();
    if parts.len() > 1 {
        let folder = parts[..parts.len() - 1].join("/");
        if classes.contains(&folder) {
            return Some(folder);
        }
    }
    let file = parts.last()?.to_lowercase();
    classes
        .iter()
        .filter(|c| {
            let c = c.to_lowercase();
            let base = c.rsplit('/').next().unwrap_or(&c).to_string();
            file.starts_with(&base)
                && file[base.len()..]
                    .chars()
                    .next()
                    .is_none_or(|ch| !ch.is_alphabetic())
        })
        .max_by_key(|c| c.len())
        .cloned()
}

/// Runs the demo (see the module docs).
pub fn run(opts: &DemoOptions) -> Result<DemoResult, DemoError> {
    let t0 = Instant::now();
    for (what, p) in [("library", &opts.library), ("queries", &opts.queries)] {
        if !p.is_dir() {
            return Err(DemoError::Missing(format!(
                "the {what} folder {} does not exist (run from the repository root, or pass --{}; it is made by `heatseek synth` / `heatseek variants`)",
                p.display(),
                if what == "library" { "library" } else { "queries" }
            )));
        }
    }
    let io = IngestOptions {
        jobs: opts.jobs,
        cache_dir: opts.work.as_ref().map(|w| w.join("cache")),
        quiet: true,
        progress: false,
        ..Default::default()
    };
    let (index, ingest) = ingest_dir(&opts.library, &io).map_err(|source| DemoError::Ingest {
        path: opts.library.display().to_string(),
        source,
    })?;
    let t_index = t0.elapsed().as_secs_f64();
    let index_file = match &opts.work {
        Some(w) => {
            let f = w.join("library.hsx");
            index
                .save(&f)
                .map_err(|e| DemoError::Other(format!("saving the index: {e}")))?;
            Some(f)
        }
        None => None,
    };
    let classes: BTreeMap<String, usize> = index.class_counts().into_iter().collect();
    let class_names: Vec<String> = classes.keys().cloned().collect();
    let n_shapes = index.shapes.len();
    let searcher = Searcher::new(index).map_err(|e| DemoError::Other(e.to_string()))?;

    let t1 = Instant::now();
    let files = scan_dir(&opts.queries).map_err(|e| DemoError::Other(e.to_string()))?;
    let manifest = read_manifest(&opts.queries);
    let paths: Vec<&Path> = files.iter().map(|f| f.0.as_path()).collect();
    let results = if opts.jobs > 0 {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(opts.jobs)
            .build()
            .map_err(|e| DemoError::Other(e.to_string()))?;
        pool.install(|| searcher.search_many(&paths, n_shapes))
    } else {
        searcher.search_many(&paths, n_shapes)
    };
    let mut queries = Vec::new();
    for ((_, rel, _), r) in files.iter().zip(results) {
        let m = manifest.get(rel).cloned().unwrap_or_default();
        let intended = m
            .class
            .clone()
            .or_else(|| intended_from_name(rel, &class_names));
        let mut q = DemoQuery {
            path: rel.clone(),
            intended: intended.clone(),
            variant: m.variant.clone(),
            hits: Vec::new(),
            warnings: Vec::new(),
            metrics: None,
            error: None,
            seconds: 0.0,
        };
        match r {
            Ok(res) => {
                if let Some(c) = &intended {
                    let ranked: Vec<bool> = res.hits.iter().map(|h| &h.class == c).collect();
                    let k = classes.get(c).copied().unwrap_or(0);
                    q.metrics = query_metrics(&ranked, k).ok();
                }
                q.seconds = res.timings.total_s;
                q.warnings = res.warnings;
                q.hits = res.hits.into_iter().take(opts.top).collect();
            }
            Err(e) => q.error = Some(e.to_string()),
        }
        queries.push(q);
    }
    let summary = Summary::of(queries.iter().filter_map(|q| q.metrics.as_ref()));
    let t_query = t1.elapsed().as_secs_f64();
    Ok(DemoResult {
        library: opts.library.display().to_string(),
        classes,
        ingest,
        index_file,
        queries,
        summary,
        timings: vec![
            ("index the library".into(), t_index),
            ("answer the queries".into(), t_query),
            ("total".into(), t0.elapsed().as_secs_f64()),
        ],
    })
}

/// The demo's terminal output: per query its top hits (rank, distance, class, path), then
/// the summary.
pub fn render(r: &DemoResult) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let total: usize = r.classes.values().sum();
    let _ = writeln!(
        s,
        "indexed {total} shapes of {} classes from {} ({} skipped)",
        r.classes.len(),
        r.library,
        r.ingest.skipped.len()
    );
    for k in &r.ingest.skipped {
        let _ = writeln!(s, "  skipped {}: {}", k.path, k.reason);
    }
    for q in &r.queries {
        let _ = writeln!(s);
        let mut head = format!("query {}", q.path);
        if let Some(c) = &q.intended {
            let _ = write!(head, "  (intended: {c}");
            if let Some(v) = &q.variant {
                let _ = write!(head, ", {v}");
            }
            head.push(')');
        }
        let _ = writeln!(s, "{head}");
        if let Some(e) = &q.error {
            let _ = writeln!(s, "  error: {e}");
            continue;
        }
        for w in &q.warnings {
            let _ = writeln!(s, "  warning: {w}");
        }
        let _ = writeln!(
            s,
            "  {:>4}  {:>8}  {:<16}  path  (* = the intended class)",
            "rank", "distance", "class"
        );
        for h in &q.hits {
            let mark = match &q.intended {
                Some(c) if c == &h.class => "  *",
                _ => "",
            };
            let _ = writeln!(
                s,
                "  {:>4}  {:>8.4}  {:<16}  {}{mark}",
                h.rank, h.distance, h.class, h.path
            );
        }
        if let Some(m) = &q.metrics {
            let _ = writeln!(
                s,
                "  AP {:.3}  NN {:.0}  FT {:.3}  ({:.2} s)",
                m.ap, m.nn, m.ft, q.seconds
            );
        }
    }
    let _ = writeln!(s);
    let scored = r.queries.iter().filter(|q| q.metrics.is_some()).count();
    let failed = r.queries.iter().filter(|q| q.error.is_some()).count();
    match &r.summary {
        Some(m) => {
            let _ = writeln!(
                s,
                "summary over {scored} of {} queries: mAP {:.3}  NN {:.3}  FT {:.3}  ST {:.3}  E {:.3}  DCG {:.3}",
                r.queries.len(),
                m.map,
                m.nn,
                m.ft,
                m.st,
                m.e_measure,
                m.dcg
            );
            let pr: Vec<String> = [1usize, 4, 9, 14, 19]
                .iter()
                .map(|&i| {
                    format!(
                        "P@R{:.2}={:.2}",
                        (i + 1) as f64 / 20.0,
                        m.precision_at_recall[i]
                    )
                })
                .collect();
            let _ = writeln!(s, "precision at recall: {}", pr.join("  "));
        }
        None => {
            let _ = writeln!(s, "no query has a known intended class: no summary");
        }
    }
    if failed > 0 {
        let _ = writeln!(s, "{failed} queries failed");
    }
    let times: Vec<String> = r
        .timings
        .iter()
        .map(|(n, t)| format!("{n} {t:.1} s"))
        .collect();
    let _ = writeln!(s, "time: {}", times.join(", "));
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn intended_class_from_names() {
        let classes: Vec<String> = ["ball", "ball_on_stand", "lion", "cat"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        assert_eq!(
            intended_from_name("lion-3-scaled.obj", &classes).as_deref(),
            Some("lion")
        );
        assert_eq!(
            intended_from_name("ball_on_stand_2.obj", &classes).as_deref(),
            Some("ball_on_stand")
        );
        assert_eq!(
            intended_from_name("ball-1.obj", &classes).as_deref(),
            Some("ball")
        );
        assert_eq!(
            intended_from_name("cat/x.obj", &classes).as_deref(),
            Some("cat")
        );
        assert_eq!(intended_from_name("catapult.obj", &classes), None);
        assert_eq!(intended_from_name("dog-1.obj", &classes), None);
    }

    #[test]
    fn manifest_columns_by_header() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join("manifest.csv"),
            "source,kind,strength,seed,path,note,class\nlion/lion-1.obj,scale,3,7,lion-1-scale-3.obj,\"a, \"\"b\"\"\",lion\n",
        )
        .unwrap();
        let m = read_manifest(dir.path());
        let e = &m["lion-1-scale-3.obj"];
        assert_eq!(e.class.as_deref(), Some("lion"));
        assert_eq!(e.variant.as_deref(), Some("scale 3"));
        assert_eq!(csv_fields(r#"a,"b, ""c""",d"#), vec!["a", "b, \"c\"", "d"]);
    }
}
