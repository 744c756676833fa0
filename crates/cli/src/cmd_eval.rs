//! `heatseek synth|variants|eval|demo` (being built).

use std::process::ExitCode;

#[derive(clap::Args)]
pub struct SynthArgs {}
#[derive(clap::Args)]
pub struct VariantsArgs {}
/// `heatseek eval`: protocol 1 (leave-one-out) and protocol 2 (variants) with the SI-HKS
/// index and a plain-HKS baseline, written as report.md, report.json and SVG plots.
#[derive(clap::Args)]
pub struct EvalArgs {
    /// A labelled collection folder (class = first sub-folder, or the file name without
    /// its number), or an index file written by `heatseek index` (its parameters and
    /// labels are used; meshes are read from --root).
    pub collection: std::path::PathBuf,
    /// Folder for report.md, report.json and the plots (created).
    #[arg(long)]
    pub out: std::path::PathBuf,
    /// Variant kinds for protocol 2, comma-separated; `all` (default) or `none`.
    #[arg(long, default_value = "all")]
    pub variants: String,
    /// Strengths for protocol 2: `1..5`, `2..3` or a list `1,3,5`.
    #[arg(long, default_value = "1..5")]
    pub strengths: String,
    /// Skip protocol 1 (leave-one-out).
    #[arg(long)]
    pub no_loo: bool,
    /// Use at most this many shapes per class (first by path): a quick subset.
    #[arg(long)]
    pub per_class: Option<usize>,
    /// `path,class` CSV overriding the folder labels of a collection.
    #[arg(long)]
    pub labels: Option<std::path::PathBuf>,
    /// Ingest's descriptor cache folder (default: in memory).
    #[arg(long)]
    pub cache: Option<std::path::PathBuf>,
    /// Root folder of the meshes when COLLECTION is an index file (default: its folder).
    #[arg(long)]
    pub root: Option<std::path::PathBuf>,
    /// Seed of the variants.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Number of HKS times of the baseline (0: no baseline).
    #[arg(long, default_value_t = 6)]
    pub hks_times: usize,
    /// Eigenpairs per component (default: the descriptor default, 100).
    #[arg(long)]
    pub eigenpairs: Option<usize>,
    /// Vocabulary size (default 48).
    #[arg(long)]
    pub vocab_size: Option<usize>,
    /// Worker threads (default: all cores).
    #[arg(long, short = 'j', default_value_t = 0)]
    pub jobs: usize,
    /// Hide the progress bar.
    #[arg(long, short = 'q')]
    pub quiet: bool,
}
/// `heatseek demo`: index the bundled library, query the bundled queries, print rankings
/// and a precision/recall summary.
#[derive(clap::Args)]
pub struct DemoArgs {
    /// The library folder to index.
    #[arg(long, default_value = "index")]
    pub library: std::path::PathBuf,
    /// The folder of query meshes.
    #[arg(long, default_value = "queries")]
    pub queries: std::path::PathBuf,
    /// Where to keep the index file and descriptor cache (default: a temporary folder,
    /// removed afterwards).
    #[arg(long)]
    pub work: Option<std::path::PathBuf>,
    /// Hits shown per query.
    #[arg(long, default_value_t = 5)]
    pub top: usize,
    /// Worker threads (default: all cores).
    #[arg(long, short = 'j', default_value_t = 0)]
    pub jobs: usize,
    /// Print the whole result as JSON instead of tables.
    #[arg(long)]
    pub json: bool,
}

pub fn run_synth(_a: SynthArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("not built yet")
}
pub fn run_variants(_a: VariantsArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("not built yet")
}
/// Parses `1..5`, `1..=5`, `3` or `1,3,5` into strengths 1..=5.
fn parse_strengths(s: &str) -> anyhow::Result<Vec<u8>> {
    let s = s.trim();
    let mut out: Vec<u8> = if let Some((a, b)) = s.split_once("..") {
        let a: u8 = a.trim().parse()?;
        let b: u8 = b.trim().trim_start_matches('=').parse()?;
        (a..=b).collect()
    } else {
        s.split(',')
            .map(|x| x.trim().parse::<u8>())
            .collect::<Result<_, _>>()?
    };
    out.sort_unstable();
    out.dedup();
    if out.is_empty() || out.iter().any(|&x| !(1..=5).contains(&x)) {
        anyhow::bail!("strengths must lie in 1..5, got {s:?}");
    }
    Ok(out)
}

pub fn run_eval(a: EvalArgs) -> anyhow::Result<ExitCode> {
    use anyhow::Context;
    use heatseek_eval::runner::{self, EvalOptions, LabelledShape};

    let maker = heatseek_eval::runner::Variants;
    let known = runner::VariantMaker::kinds(&maker);
    let kinds: Vec<String> = match a.variants.trim() {
        "all" => known.clone(),
        "none" | "" => Vec::new(),
        list => list.split(',').map(|k| k.trim().to_string()).collect(),
    };
    for k in &kinds {
        if !known.contains(k) {
            anyhow::bail!("unknown variant kind {k:?}; known: {}", known.join(", "));
        }
    }
    let mut opts = EvalOptions {
        kinds,
        strengths: parse_strengths(&a.strengths)?,
        leave_one_out: !a.no_loo,
        seed: a.seed,
        hks_times: a.hks_times,
        jobs: a.jobs,
        command: std::env::args().collect::<Vec<_>>().join(" "),
        collection: a.collection.display().to_string(),
        ..Default::default()
    };
    let mut index = None;
    let mut shapes: Vec<LabelledShape> = if a.collection.is_file() {
        let ix = heatseek_index::Index::open(&a.collection)?;
        let root = a.root.clone().unwrap_or_else(|| {
            a.collection
                .parent()
                .map(|p| p.to_path_buf())
                .unwrap_or_default()
        });
        let shapes = ix
            .shapes
            .iter()
            .map(|s| LabelledShape {
                path: s.path.clone(),
                class: s.class.clone(),
                file: root.join(&s.path),
            })
            .collect();
        index = Some(ix);
        shapes
    } else {
        runner::scan_collection_with_labels(&a.collection, a.labels.as_deref())
            .with_context(|| format!("reading collection {}", a.collection.display()))?
    };
    opts.cache_dir = a.cache.clone();
    if let Some(k) = a.eigenpairs {
        opts.params.descriptor.spectrum.k = k;
    }
    if let Some(v) = a.vocab_size {
        opts.params.vocab_size = v;
    }
    if let Some(n) = a.per_class {
        let mut seen = std::collections::BTreeMap::<String, usize>::new();
        shapes.retain(|s| {
            let c = seen.entry(s.class.clone()).or_default();
            *c += 1;
            *c <= n
        });
    }
    if shapes.is_empty() {
        anyhow::bail!(
            "no mesh files (.obj .off .ply .stl) in {}",
            a.collection.display()
        );
    }
    eprintln!(
        "evaluating {} shapes; protocol 2: {} kinds x {} strengths = {} variants",
        shapes.len(),
        opts.kinds.len(),
        opts.strengths.len(),
        shapes.len() * opts.kinds.len() * opts.strengths.len()
    );

    let bar = indicatif::ProgressBar::new(0);
    if a.quiet {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg:32} [{bar:40}] {pos}/{len} {elapsed_precise} eta {eta}",
        )
        .expect("template")
        .progress_chars("=> "),
    );
    let cb = |stage: &str, done: usize, total: usize| {
        if bar.length() != Some(total as u64) || bar.message() != stage {
            bar.set_length(total as u64);
            bar.set_message(stage.to_string());
        }
        bar.set_position(done as u64);
    };
    if index.is_some() && (a.eigenpairs.is_some() || a.vocab_size.is_some()) {
        anyhow::bail!("--eigenpairs and --vocab-size apply when indexing a collection, not to an existing index");
    }
    if let (Some(ix), Some(n)) = (index.as_mut(), a.per_class) {
        let keep: std::collections::BTreeSet<&str> =
            shapes.iter().map(|s| s.path.as_str()).collect();
        ix.shapes.retain(|r| keep.contains(r.path.as_str()));
        let _ = n;
    }
    let report = runner::run(&shapes, index, &opts, Some(&maker), Some(&cb))?;
    bar.finish_and_clear();
    let files = heatseek_eval::report::write(&a.out, &report)?;

    println!("| protocol | method | queries | mAP | NN | FT | ST |");
    println!("|---|---|---:|---:|---:|---:|---:|");
    for p in &report.protocols {
        for m in &p.methods {
            if let Some(o) = &m.overall {
                println!(
                    "| {} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3} |",
                    p.title, m.method, o.queries, o.map, o.nn, o.ft, o.st
                );
            }
        }
    }
    for n in &report.notes {
        println!("note: {n}");
    }
    if let Some(t) = report.timings.iter().find(|t| t.stage == "total (wall)") {
        println!("total {:.1} s", t.seconds);
    }
    println!("wrote {}", files.markdown.display());
    println!("wrote {}", files.json.display());
    for p in &files.plots {
        println!("wrote {}", p.display());
    }
    Ok(ExitCode::SUCCESS)
}
pub fn run_demo(a: DemoArgs) -> anyhow::Result<ExitCode> {
    use heatseek_eval::demo;
    let opts = demo::DemoOptions {
        library: a.library,
        queries: a.queries,
        work: a.work,
        jobs: a.jobs,
        top: a.top,
    };
    eprintln!(
        "heatseek demo: indexing {}, then querying every mesh in {}",
        opts.library.display(),
        opts.queries.display()
    );
    let r = demo::run(&opts)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        print!("{}", demo::render(&r));
    }
    let failed = r.queries.iter().any(|q| q.error.is_some());
    Ok(if failed || r.queries.is_empty() {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}
