//! `heatseek query`: rank a library's shapes for example meshes.
//!
//! Thin: parses flags, expands folders into mesh files, calls
//! [`heatseek_query::Searcher::search_many`] (parallel, input order) and prints a table per
//! query or one JSON object per query (one per line). A query that fails prints its error
//! and the others still run; the exit code is non-zero if any failed.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use heatseek_index::{Distance, Expansion};
use heatseek_query::{QueryResult, SearchOptions, Searcher, Strategy};

/// Search strategy flag (all exact; they differ only in speed).
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum StrategyArg {
    /// Full f32 scan.
    Scan,
    /// kiddo tree over a PCA projection, branch and bound.
    Tree,
    /// u8-quantised filter and exact refine (default: fastest measured).
    Quantised,
}

/// Distance flag.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum DistanceArg {
    /// Σ|a−b| (Shape Google's default).
    L1,
    /// Euclidean.
    L2,
    /// L1 between idf-weighted, renormalised bags.
    Tfidf,
    /// L2 between the square roots of the bags (new indexes' default).
    Hellinger,
}

#[derive(clap::Args)]
pub struct Args {
    /// The library file written by `heatseek index`.
    pub library: PathBuf,
    /// Query mesh files or folders (searched recursively for .obj/.off/.ply/.stl, sorted;
    /// hidden files and folders skipped; symlinked folders are not followed, symlinked
    /// files are; each file once).
    #[arg(required = true)]
    pub queries: Vec<PathBuf>,
    /// How many hits per query.
    #[arg(short = 'k', long = "k", default_value_t = 10)]
    pub k: usize,
    /// One JSON object per query (query path, timings per stage, hits, notes, warnings,
    /// `rescaled_by`: "2^k" when the query was rescaled into the library's τ window, else
    /// null; `rescale_exponent`: k), one per line.
    #[arg(long)]
    pub json: bool,
    /// Distance (default: the library's own).
    #[arg(long, value_enum)]
    pub distance: Option<DistanceArg>,
    /// Drop hits whose source file is the query file (leave-one-out): matched by the
    /// library's relative path being the trailing part of the query path (or the same
    /// canonical file).
    #[arg(long)]
    pub exclude_self: bool,
    /// Query expansion: the number of first hits whose distances to every shortlisted
    /// shape are averaged into its score, which finds more of a damaged query's class
    /// (0: the plain shape distance).
    #[arg(long, value_name = "N", default_value_t = Expansion::default().neighbours)]
    pub expand: usize,
    /// Exact search strategy (same hits; for benchmarking).
    #[arg(long, value_enum, default_value = "quantised", hide = true)]
    pub strategy: StrategyArg,
    /// The library's descriptor cache (default: LIBRARY.cache beside it, as `index` writes
    /// it): a query file with the content of a described shape skips the eigensolve and
    /// gets exactly its stored bag. Read only; a miss computes as usual.
    #[arg(long)]
    pub cache: Option<PathBuf>,
    /// Do not read the descriptor cache.
    #[arg(long, conflicts_with = "cache")]
    pub no_cache: bool,
}

/// Files first as given; folders expanded by the one folder walk that `index` and `eval`
/// use ([`heatseek_mesh::walk::mesh_files`]: sorted, hidden entries skipped, symlinked
/// folders not followed, each file once).
fn expand(inputs: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in inputs {
        if p.is_dir() {
            let found = heatseek_mesh::walk::mesh_files(p)?;
            if found.is_empty() {
                eprintln!("warning: no mesh files in {}", p.display());
            }
            out.extend(found.into_iter().map(|f| f.path));
        } else {
            // A missing file is reported by the query itself (and counts as a failure).
            out.push(p.clone());
        }
    }
    Ok(out)
}

fn print_table(w: &mut impl Write, r: &QueryResult) -> std::io::Result<()> {
    let width = r
        .hits
        .iter()
        .map(|h| h.class.len())
        .max()
        .unwrap_or(5)
        .max(5);
    writeln!(
        w,
        "{:>4}  {:>9}  {:<width$}  path",
        "rank", "distance", "class"
    )?;
    for h in &r.hits {
        writeln!(
            w,
            "{:>4}  {:>9.5}  {:<width$}  {}",
            h.rank, h.distance, h.class, h.path
        )?;
    }
    let t = &r.timings;
    writeln!(
        w,
        "({} hits, {:?}; load {:.3}s, spectrum {:.3}s, SI-HKS {:.3}s, bag {:.3}s, search {:.2}ms, total {:.3}s)",
        r.hits.len(),
        r.distance,
        t.load_s,
        t.spectrum_s,
        t.sihks_s,
        t.bag_s,
        t.search_s * 1e3,
        t.total_s
    )
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let options = SearchOptions {
        distance: args.distance.map(|d| match d {
            DistanceArg::L1 => Distance::L1,
            DistanceArg::L2 => Distance::L2,
            DistanceArg::Tfidf => Distance::TfIdf,
            DistanceArg::Hellinger => Distance::Hellinger,
        }),
        exclude_self: args.exclude_self,
        strategy: match args.strategy {
            StrategyArg::Scan => Strategy::Scan,
            StrategyArg::Tree => Strategy::Tree,
            StrategyArg::Quantised => Strategy::Quantised,
        },
        expansion: expansion(args.expand),
    };
    let searcher = Searcher::open_with(&args.library, options)
        .with_context(|| format!("cannot open library {}", args.library.display()))?
        .with_descriptor_cache(if args.no_cache {
            None
        } else {
            Some(
                args.cache
                    .clone()
                    .unwrap_or_else(|| heatseek_ingest::default_cache_dir(&args.library)),
            )
        });
    let files = expand(&args.queries)?;
    let results = searcher.search_many(&files, args.k);
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let mut failed = 0usize;
    for (i, (file, r)) in files.iter().zip(results).enumerate() {
        match r {
            Ok(r) => {
                for w in &r.warnings {
                    eprintln!("warning: {}: {w}", file.display());
                }
                if args.json {
                    let v = heatseek_query::report::query_json(&file.display().to_string(), &r);
                    writeln!(out, "{v}")?;
                } else {
                    if i > 0 {
                        writeln!(out)?;
                    }
                    writeln!(out, "query: {}", file.display())?;
                    for n in &r.notes {
                        writeln!(out, "note: {n}")?;
                    }
                    print_table(&mut out, &r)?;
                }
            }
            Err(e) => {
                failed += 1;
                // Mesh errors already name the file; others get it prefixed.
                let msg = e.to_string();
                let shown = file.display().to_string();
                let msg = if msg.contains(&shown) {
                    msg
                } else {
                    format!("{shown}: {msg}")
                };
                eprintln!("error: {msg}");
                if args.json {
                    let v =
                        heatseek_query::report::query_error_json(&file.display().to_string(), &msg);
                    writeln!(out, "{v}")?;
                }
            }
        }
    }
    out.flush()?;
    if failed > 0 {
        eprintln!("{failed} of {} queries failed", files.len());
        return Ok(ExitCode::FAILURE);
    }
    Ok(ExitCode::SUCCESS)
}

/// The default expansion with `neighbours` first hits (0: off).
pub fn expansion(neighbours: usize) -> Expansion {
    if neighbours == 0 {
        Expansion::OFF
    } else {
        Expansion {
            neighbours,
            ..Expansion::default()
        }
    }
}
