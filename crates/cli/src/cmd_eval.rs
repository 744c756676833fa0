//! `heatseek synth|variants|eval|demo` (being built).

use std::process::ExitCode;

/// `heatseek synth`: synthetic shape families — watertight, manifold meshes of posed
/// capsule skeletons — written as DIR/<class>/<class>-<pose>.<ext> plus DIR/synth.json.
#[derive(clap::Args)]
pub struct SynthArgs {
    /// Output folder (created).
    #[arg(long, required_unless_present = "list")]
    pub out: Option<std::path::PathBuf>,
    /// Classes, comma-separated (default: all; see --list).
    #[arg(long)]
    pub classes: Option<String>,
    /// Poses per class.
    #[arg(long, default_value_t = 10)]
    pub poses: usize,
    /// Seed of the poses (same seed, same bytes).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Grid cells across a class's nominal size: 40 gives about 2k vertices, 100 about
    /// 12.5k, 126 about 20k.
    #[arg(long, default_value_t = 48)]
    pub resolution: usize,
    /// Fit the resolution per shape to about this many vertices instead.
    #[arg(long)]
    pub vertices: Option<usize>,
    /// Mesh format: ply (binary, float), off or obj.
    #[arg(long, default_value = "ply")]
    pub format: String,
    /// Print the classes and exit.
    #[arg(long)]
    pub list: bool,
    /// Worker threads (default: all cores).
    #[arg(long, short = 'j', default_value_t = 0)]
    pub jobs: usize,
    /// Hide the progress bar.
    #[arg(long, short = 'q')]
    pub quiet: bool,
}
/// `heatseek variants`: transformed copies of a collection's shapes (scale, bend, noise,
/// holes, remeshing, splits...), each a mesh file, listed in manifest.json / manifest.csv.
#[derive(clap::Args)]
pub struct VariantsArgs {
    /// The collection folder (class = first sub-folder). A synthetic collection (with
    /// synth.json, from `heatseek synth`) can also be re-posed (`articulation`).
    pub collection: std::path::PathBuf,
    /// Output folder (created): OUT/<class>/<stem>--<kind>-<strength>.<ext>.
    #[arg(long)]
    pub out: std::path::PathBuf,
    /// Kinds, comma-separated, or `all`: scale, scale-down, local-scale, bend, twist,
    /// articulation, noise, shot-noise, holes, micro-holes, partial, subdivide, loop,
    /// decimate, split, add-part.
    #[arg(long, default_value = "all")]
    pub kinds: String,
    /// Strengths: `1..5`, `2..3` or a list `1,3,5`.
    #[arg(long, default_value = "1..5")]
    pub strengths: String,
    /// Base seed (each source mixes in its path).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Only these sources (paths relative to the collection, comma-separated).
    #[arg(long)]
    pub only: Option<String>,
    /// Exactly these variants instead, comma-separated `SOURCE=KIND:STRENGTH`
    /// (e.g. `hand/hand-01.ply=scale:4`); --kinds, --strengths and --only are ignored.
    #[arg(long)]
    pub pick: Option<String>,
    /// Mesh format: ply (binary, float), off or obj.
    #[arg(long, default_value = "ply")]
    pub format: String,
    /// Worker threads (default: all cores).
    #[arg(long, short = 'j', default_value_t = 0)]
    pub jobs: usize,
    /// Hide the progress bar.
    #[arg(long, short = 'q')]
    pub quiet: bool,
}
/// `heatseek eval`: protocol 1 (leave-one-out) and protocol 2 (variants) with the SI-HKS
/// index and a plain-HKS baseline, written as report.md, report.json and SVG plots.
#[derive(clap::Args)]
pub struct EvalArgs {
    /// A labelled collection folder (class = first sub-folder, or the file name without
    /// its number), or an index file written by `heatseek index` (its parameters and
    /// labels are used; meshes are read from --root). Folders are walked as `index` walks
    /// them: sorted, hidden files and folders skipped, symlinked folders not followed.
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
    /// Make variants of only the first N shapes per class (protocol 1 and the database
    /// still use every shape): a cheaper protocol 2 on a large collection.
    #[arg(long)]
    pub variant_sources: Option<usize>,
    /// `path,class` CSV overriding the folder labels of a collection.
    #[arg(long)]
    pub labels: Option<std::path::PathBuf>,
    /// Cache folder: ingest's descriptors and the eigenpairs of every variant, so a rerun
    /// (say, with another bag or distance) skips generation and eigensolves (default: none).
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
    /// Laplacian of the SI-HKS index and the HKS baseline: cotan (default) or robust
    /// (Sharp & Crane 2020). Part of the spectra cache key, so both can share a cache.
    #[arg(long, value_enum)]
    pub laplacian: Option<crate::cmd_spectrum::Lap>,
    /// Fairing step of the SI-HKS index and the HKS baseline for meshes that look noisy,
    /// in units of each part's area (default 1e-4, as `heatseek index`; 0: off). Part of
    /// the spectra cache key.
    #[arg(long, value_name = "F", value_parser = crate::cmd_spectrum::parse_fairing)]
    pub fairing: Option<f64>,
    /// Fair every mesh, not only those that look noisy (as `heatseek index --fair-every-mesh`).
    #[arg(long)]
    pub fair_every_mesh: bool,
    /// Query expansion of the SI-HKS rankings, as `heatseek query` does it: the number of
    /// first hits whose distances are averaged in (0: plain ranking).
    #[arg(long, value_name = "N", default_value_t = heatseek_index::Expansion::default().neighbours)]
    pub expand: usize,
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

/// A progress bar on stderr when it is a terminal and not `quiet`.
fn gen_progress(total: usize, what: &str, quiet: bool) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if quiet || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(total as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(&format!(
            "{what} {{bar:40}} {{pos}}/{{len}} [{{elapsed_precise}} < {{eta}}] {{msg}}"
        ))
        .expect("valid template"),
    );
    bar
}

/// Runs `f` on a pool of `jobs` threads (all cores when 0).
fn with_jobs<T: Send>(jobs: usize, f: impl FnOnce() -> T + Send) -> anyhow::Result<T> {
    let most = heatseek_ingest::MAX_JOBS;
    anyhow::ensure!(
        jobs <= most,
        "{jobs} worker threads asked for, at most {most} (0: every core)"
    );
    let pool = rayon::ThreadPoolBuilder::new().num_threads(jobs).build()?;
    Ok(pool.install(f))
}

fn parse_format(s: &str) -> anyhow::Result<heatseek_eval::synth::MeshFormat> {
    heatseek_eval::synth::MeshFormat::parse(s)
        .ok_or_else(|| anyhow::anyhow!("unknown mesh format {s:?}: use ply, off or obj"))
}

pub fn run_synth(a: SynthArgs) -> anyhow::Result<ExitCode> {
    use heatseek_eval::synth::{self, SynthOptions};
    if a.list {
        for c in synth::CLASSES {
            println!(
                "{:14} components {}  genus {}  pose parameters {}",
                c.name, c.components, c.genus, c.params
            );
        }
        return Ok(ExitCode::SUCCESS);
    }
    let out = a.out.clone().expect("clap requires --out");
    let format = parse_format(&a.format)?;
    let opts = SynthOptions {
        classes: a
            .classes
            .as_deref()
            .map(|s| {
                s.split(',')
                    .map(|c| c.trim().to_string())
                    .filter(|c| !c.is_empty())
                    .collect()
            })
            .unwrap_or_default(),
        poses: a.poses,
        seed: a.seed,
        resolution: a.resolution,
        target_vertices: a.vertices,
        ..Default::default()
    };
    let n_classes = if opts.classes.is_empty() {
        synth::CLASSES.len()
    } else {
        opts.classes.len()
    };
    let t0 = std::time::Instant::now();
    let bar = gen_progress(n_classes * opts.poses, "synth", a.quiet);
    let shapes = with_jobs(a.jobs, || {
        synth::generate_with(&opts, &|s| {
            bar.inc(1);
            bar.set_message(format!("{}-{:02}", s.class, s.pose));
        })
    })??;
    bar.finish_and_clear();
    let manifest = synth::write_collection(&out, &shapes, &opts, format)?;
    let verts: Vec<usize> = manifest.shapes.iter().map(|r| r.vertices).collect();
    println!(
        "wrote {} shapes ({} classes x {} poses) to {} in {:.1} s; vertices {}..{}; manifest {}",
        manifest.shapes.len(),
        n_classes,
        opts.poses,
        out.display(),
        t0.elapsed().as_secs_f64(),
        verts.iter().min().copied().unwrap_or(0),
        verts.iter().max().copied().unwrap_or(0),
        out.join(synth::MANIFEST).display()
    );
    Ok(ExitCode::SUCCESS)
}

pub fn run_variants(a: VariantsArgs) -> anyhow::Result<ExitCode> {
    use heatseek_eval::variants::{self, Kind, VariantOptions};
    let kinds: Vec<Kind> = match a.kinds.trim() {
        "all" => {
            let synthetic = a.collection.join(heatseek_eval::synth::MANIFEST).is_file();
            Kind::ALL
                .iter()
                .copied()
                .filter(|k| *k != Kind::Articulation || synthetic)
                .collect()
        }
        list => list
            .split(',')
            .map(|k| {
                Kind::parse(k).ok_or_else(|| {
                    let known: Vec<&str> = Kind::ALL.iter().map(|k| k.name()).collect();
                    anyhow::anyhow!("unknown variant kind {k:?}; known: {}", known.join(", "))
                })
            })
            .collect::<anyhow::Result<_>>()?,
    };
    let opts = VariantOptions {
        kinds,
        strengths: parse_strengths(&a.strengths)?,
        seed: a.seed,
        format: parse_format(&a.format)?,
        only: a
            .only
            .as_deref()
            .map(|s| s.split(',').map(|p| p.trim().to_string()).collect())
            .unwrap_or_default(),
        picks: match a.pick.as_deref() {
            None => Vec::new(),
            Some(list) => list
                .split(',')
                .map(|item| {
                    let bad = || anyhow::anyhow!("--pick wants SOURCE=KIND:STRENGTH, got {item:?}");
                    let (src, rest) = item.trim().rsplit_once('=').ok_or_else(bad)?;
                    let (kind, strength) = rest.split_once(':').ok_or_else(bad)?;
                    let kind = Kind::parse(kind).ok_or_else(bad)?;
                    Ok((src.to_string(), kind, strength.trim().parse::<u8>()?))
                })
                .collect::<anyhow::Result<_>>()?,
        },
    };
    let sources = variants::collection_files(&a.collection)?
        .iter()
        .filter(|(rel, _, _)| {
            if opts.picks.is_empty() {
                opts.only.is_empty() || opts.only.contains(rel)
            } else {
                opts.picks.iter().any(|p| &p.0 == rel)
            }
        })
        .count();
    if sources == 0 {
        anyhow::bail!(
            "no mesh files (obj, off, ply, stl) under {}",
            a.collection.display()
        );
    }
    let t0 = std::time::Instant::now();
    let bar = gen_progress(sources, "variants", a.quiet);
    let manifest = with_jobs(a.jobs, || {
        variants::write_variants(&a.collection, &a.out, &opts, &|src| {
            bar.inc(1);
            bar.set_message(src.to_string());
        })
    })??;
    bar.finish_and_clear();
    println!(
        "wrote {} variants of {} shapes to {} in {:.1} s (manifest.json, manifest.csv)",
        manifest.variants.len(),
        sources,
        a.out.display(),
        t0.elapsed().as_secs_f64()
    );
    if !manifest.skipped.is_empty() {
        println!("skipped {}:", manifest.skipped.len());
        for s in manifest.skipped.iter().take(10) {
            println!("  {} {} {}: {}", s.source, s.kind, s.strength, s.reason);
        }
    }
    Ok(ExitCode::SUCCESS)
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

    let root = if a.collection.is_file() {
        a.root.clone().unwrap_or_else(|| {
            a.collection
                .parent()
                .map(|p| p.to_path_buf())
                .unwrap_or_default()
        })
    } else {
        a.collection.clone()
    };
    let maker = heatseek_eval::variants::Generator::new(&root);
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
        variant_sources: a.variant_sources,
        seed: a.seed,
        hks_times: a.hks_times,
        expansion: crate::cmd_query::expansion(a.expand),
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
    if let Some(l) = a.laplacian {
        opts.params.descriptor.spectrum.laplacian = l.into();
    }
    if let Some(f) = a.fairing {
        opts.params.descriptor.spectrum.fairing = f;
    }
    if a.fair_every_mesh {
        opts.params.descriptor.spectrum.fairing_only_noisy = false;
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
    let n_sources = match a.variant_sources {
        Some(n) => {
            let mut per = std::collections::BTreeMap::<&str, usize>::new();
            for s in &shapes {
                *per.entry(s.class.as_str()).or_default() += 1;
            }
            per.values().map(|&c| c.min(n)).sum()
        }
        None => shapes.len(),
    };
    eprintln!(
        "evaluating {} shapes; protocol 2: {} sources x {} kinds x {} strengths = {} variants",
        shapes.len(),
        n_sources,
        opts.kinds.len(),
        opts.strengths.len(),
        n_sources * opts.kinds.len() * opts.strengths.len()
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
    // Without a terminal (logs, CI) the bar is invisible: print a line per 10% instead.
    let plain = !a.quiet && !std::io::IsTerminal::is_terminal(&std::io::stderr());
    let t0 = std::time::Instant::now();
    let cb = |stage: &str, done: usize, total: usize| {
        if bar.length() != Some(total as u64) || bar.message() != stage {
            bar.set_length(total as u64);
            bar.set_message(stage.to_string());
        }
        bar.set_position(done as u64);
        if plain && total > 0 && (done * 10 / total) != ((done.max(1) - 1) * 10 / total) {
            eprintln!(
                "{stage}: {done}/{total} ({:.0} s)",
                t0.elapsed().as_secs_f64()
            );
        }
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
