//! Method exploration on cached eigenpairs: protocol 2 of `heatseek eval` for several
//! descriptor / bag / distance choices in one pass, from the spectra `heatseek eval
//! --cache DIR` left behind (missing ones are computed and cached).
//!
//! "product" is SI-HKS as the index's parameters configure it (area-normalised time since
//! issue 12); the others are the recipes measured against it (see the README's ablation).
//!
//! cargo run --release -p heatseek-eval --example explore -- COLLECTION --cache DIR
//!     [--variant-sources N] [--strengths 1,3,5] [--methods a,b] [--seed 1] [--fairing F]
//!     [--fair-every-mesh]
//!
//! `--fairing F` sets the index's fairing step (`SpectrumParams::fairing`; default the
//! index's, 1e-4 on meshes that look noisy; 0: off), `--fair-every-mesh` fairs clean meshes
//! too; the spectra are `heatseek eval`'s, under the same cache keys
//! (`SpectraCache::variant_spectrum`).
//!
//! Modules: `methods` (the descriptor recipes and the signatures they make), `distances`
//! (the distances and rules between two signatures); this file drives the experiment.
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

use heatseek_descriptor::{Descriptors, ShapeSpectrum};
use heatseek_eval::metrics::{query_metrics, rank_by_distance};
use heatseek_eval::runner::{scan_collection, training_sample, VariantMaker};
use heatseek_eval::spectra_cache::SpectraCache;
use heatseek_eval::variants::{variant_seed, Generator};
use heatseek_index::{IndexParams, Vocabulary};
use heatseek_ingest::{ingest_files, IngestOptions};
use rayon::prelude::*;

mod distances;
mod methods;

use distances::*;
use methods::*;

struct Entry {
    class: String,
    source: usize,
    kind: Option<usize>,
    strength: u8,
    sigs: Vec<Option<Sig>>,
    /// The longest open-boundary loop of the (cleaned) variant over √area; 0 when closed.
    open: f64,
    /// 0, or v + 1 for the v-th library view (EXPLORE_VIEWS): a partial copy of collection
    /// shape `source`, cut at its own random centre, that never queries nor is ranked.
    view: u8,
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut root = None;
    let mut cache_dir = None;
    let mut sources: Option<usize> = None;
    let mut strengths: Vec<u8> = vec![1, 2, 3, 4, 5];
    let mut only: Option<Vec<String>> = None;
    let mut seed = 1u64;
    let mut fair_every_mesh = false;
    let mut fairing: Option<f64> = None;
    let mut i = 0;
    while i < args.len() {
        match args[i].as_str() {
            "--cache" => {
                cache_dir = Some(PathBuf::from(&args[i + 1]));
                i += 1;
            }
            "--variant-sources" => {
                sources = Some(args[i + 1].parse().unwrap());
                i += 1;
            }
            "--strengths" => {
                strengths = args[i + 1].split(',').map(|x| x.parse().unwrap()).collect();
                i += 1;
            }
            "--methods" => {
                only = Some(args[i + 1].split(',').map(String::from).collect());
                i += 1;
            }
            "--fairing" => {
                fairing = Some(args[i + 1].parse().unwrap());
                i += 1;
            }
            "--fair-every-mesh" => fair_every_mesh = true,
            "--seed" => {
                seed = args[i + 1].parse().unwrap();
                i += 1;
            }
            a => root = Some(PathBuf::from(a)),
        }
        i += 1;
    }
    let root = root.expect("COLLECTION");
    let cache_dir = cache_dir.expect("--cache DIR");
    let shapes = scan_collection(&root).unwrap();
    let mut params = IndexParams::default();
    if let Some(f) = fairing {
        params.descriptor.spectrum.fairing = f;
    }
    if fair_every_mesh {
        params.descriptor.spectrum.fairing_only_noisy = false;
    }
    let sp = params.descriptor.spectrum.clone();
    let cache = SpectraCache::new(Some(&cache_dir));
    let generator = Generator::new(&root);
    let kinds = VariantMaker::kinds(&generator);

    // The product index (window, vocabulary), as `heatseek eval` builds it.
    let files: Vec<_> = shapes
        .iter()
        .map(|s| (s.file.clone(), s.path.clone(), s.class.clone()))
        .collect();
    let io = IngestOptions {
        params: params.clone(),
        cache_dir: Some(cache_dir.clone()),
        quiet: true,
        progress: false,
        ..Default::default()
    };
    let (index, _) = ingest_files(&files, &io).unwrap();
    let lib = index.params.clone();
    // The same library in absolute time, as heatseek indexed it before issue 12.
    let mut abs = io.clone();
    abs.params.descriptor.sihks = heatseek_descriptor::SiHksParams::default();
    let (abs_index, _) = ingest_files(&files, &abs).unwrap();
    eprintln!("library window {:?}", lib.descriptor.sihks.window);

    let hashes: Vec<String> = shapes
        .iter()
        .map(|s| {
            blake3::hash(&std::fs::read(&s.file).unwrap())
                .to_hex()
                .to_string()
        })
        .collect();
    let coll_spec: Vec<ShapeSpectrum> = shapes
        .par_iter()
        .zip(&hashes)
        .map(|(s, h)| {
            let (m, _) = heatseek_mesh::load(&s.file).unwrap();
            let key = SpectraCache::shape_key(h, &sp, (&m).into());
            cache
                .get_or_compute(&key, || {
                    heatseek_descriptor::spectrum(&m, &sp).map_err(|e| e.to_string())
                })
                .unwrap()
                .0
        })
        .collect();

    let mut methods: Vec<Method> = Vec::new();
    let mut add = |name: &str, desc: Desc| {
        methods.push(Method {
            name: name.into(),
            desc,
            window: None,
            hks: None,
            vocab: None,
            abs_sihks: None,
            scale: None,
        })
    };
    add("absolute", Desc::Absolute);
    add("lambda1-sihks", Desc::Lambda1Sihks { margin: 3.0 });
    add("product", Desc::Product);
    for size in [24, 48, 96, 192] {
        add(
            &format!("pv{size}"),
            Desc::ProductVocab { size, sigma: 1.0 },
        );
    }
    for sigma in [0.5, 0.25] {
        add(
            &format!("pv48s{sigma}"),
            Desc::ProductVocab { size: 48, sigma },
        );
        add(
            &format!("pv96s{sigma}"),
            Desc::ProductVocab { size: 96, sigma },
        );
    }
    for min in [-22.0, -17.0, -16.0, -14.0, -13.0, -12.0, -11.0, -10.0, -8.0] {
        for max in [6.0, 4.0, 2.0, 1.0, 0.0, -2.0, -5.0] {
            for bins in [4, 6, 8] {
                let name = if bins == 6 {
                    format!("win{min}..{max}")
                } else {
                    format!("win{min}..{max}b{bins}")
                };
                add(&name, Desc::Window { min, max, bins });
            }
        }
    }
    for (first, bins) in [
        (1, 4),
        (1, 8),
        (1, 12),
        (2, 5),
        (2, 8),
        (3, 6),
        (4, 8),
        (5, 8),
        (4, 12),
    ] {
        for (unit, std, u) in [(false, false, ""), (true, false, "u"), (false, true, "s")] {
            add(
                &format!("bins{first}+{bins}{u}"),
                Desc::Bins {
                    first,
                    bins,
                    unit,
                    std,
                },
            );
        }
    }
    add(
        "unit",
        Desc::Bins {
            first: 1,
            bins: 6,
            unit: true,
            std: false,
        },
    );
    for r in [0.05, 0.1, 0.2, 0.4] {
        add(&format!("bnd{r}"), Desc::Boundary(r));
    }
    add("capped-2", Desc::Capped(2.0));
    add("capped-1.25", Desc::Capped(1.25));
    add(
        "nhks-part",
        Desc::NormHks {
            per_part: true,
            times: 6,
            lo_frac: 0.0,
            hi_frac: 1.0,
        },
    );
    add(
        "nsihks-part",
        Desc::NormSihks {
            per_part: true,
            margin: 3.0,
            bins: 6,
            first: 1,
        },
    );
    add(
        "nsihks-whole",
        Desc::NormSihks {
            per_part: false,
            margin: 3.0,
            bins: 6,
            first: 1,
        },
    );
    for (c_lo, c_hi) in [(16.0, 4.0), (16.0, 0.25), (16.0, 0.05)] {
        add(
            &format!("conv-hks-{c_lo}-{c_hi}"),
            Desc::Conv {
                times: 6,
                c_lo,
                c_hi,
                sihks: false,
            },
        );
    }
    for (lo, hi, n) in [
        (0.008, 0.016, 3),
        (0.012, 0.05, 4),
        (0.004, 0.012, 3),
        (0.01, 0.01, 1),
    ] {
        add(
            &format!("fixed-{lo}-{hi}-{n}"),
            Desc::Fixed { lo, hi, times: n },
        );
    }
    if let Some(o) = &only {
        methods.retain(|m| o.contains(&m.name));
    }

    // Vocabularies from the collection.
    for m in &mut methods {
        m.prepare(&coll_spec, &lib);
        if let Desc::Product | Desc::Capped(_) | Desc::Boundary(_) = m.desc {
            m.vocab = Some(index.vocabulary.clone());
            continue;
        }
        if let Desc::Absolute = m.desc {
            m.abs_sihks = Some(abs_index.params.descriptor.sihks.clone());
            m.vocab = Some(abs_index.vocabulary.clone());
            continue;
        }
        let d: Vec<Descriptors> = coll_spec.par_iter().map(|s| m.describe(s, &lib)).collect();
        let (x, w) = training_sample(&d.iter().collect::<Vec<_>>(), lib.sample_cap, lib.seed);
        let (size, sigma) = match m.desc {
            Desc::ProductVocab { size, sigma } => (size, sigma),
            _ => (lib.vocab_size, 1.0),
        };
        let mut voc = Vocabulary::train(&x, d[0].dim, &w, size, lib.seed).unwrap();
        voc.sigma *= sigma;
        m.vocab = Some(voc);
        eprintln!(
            "{}: window {:?} hks {:?}",
            m.name,
            m.window,
            m.hks.as_ref().map(|h| h.times.len())
        );
    }

    // Jobs: collection shapes, then variants.
    let mut jobs: Vec<(usize, Option<usize>, u8, u8)> =
        (0..shapes.len()).map(|i| (i, None, 0, 0)).collect();
    // EXPLORE_VIEWS="s:n,…": every collection shape also gets n partial views at strength s
    // (cut by the partial generator at centres of its own seeds, never the queries'): an open
    // query may match a collection shape through its nearest view (EXPLORE_VIEWS_OPEN=c,
    // default 0.5: longest open loop ≥ c·√A).
    let partial_kind = kinds.iter().position(|k| k == "partial");
    // EXPLORE_VIEWS="fps,N,f1/f2/…": the product's views instead
    // (`heatseek_mesh::crop::partial_views`: N well-spread centres × the fractions).
    let fps_views: Option<(usize, Vec<f64>)> = std::env::var("EXPLORE_VIEWS")
        .ok()
        .and_then(|v| v.strip_prefix("fps,").map(String::from))
        .map(|v| {
            let (n, f) = v.split_once(',').unwrap();
            (
                n.parse().unwrap(),
                f.split('/').map(|x| x.parse().unwrap()).collect(),
            )
        });
    if let (Some((n, fr)), Some(pk)) = (&fps_views, partial_kind) {
        for v in 1..=(n * fr.len()) as u8 {
            for si in 0..shapes.len() {
                jobs.push((si, Some(pk), v, v));
            }
        }
    } else if let (Ok(spec), Some(pk)) = (std::env::var("EXPLORE_VIEWS"), partial_kind) {
        let mut v = 0u8;
        for part in spec.split(',') {
            let (st, count) = part.split_once(':').unwrap();
            let (st, count): (u8, u8) = (st.parse().unwrap(), count.parse().unwrap());
            for _ in 0..count {
                v += 1;
                for si in 0..shapes.len() {
                    jobs.push((si, Some(pk), st, v));
                }
            }
        }
    }
    // EXPLORE_PIECES="0,1,2": every collection shape also gets, per listed principal axis
    // a, a piece view: the shape cut in two capped halves by the plane through its
    // centroid normal to axis a (the split generator's cut, axis 0 being its own). A query
    // in pieces may match a collection shape through them (EXPLORE_PIECES_RULE).
    let split_kind = kinds.iter().position(|k| k == "split");
    // An entry "a:x" cuts normal to axis a at x × the extent from the centroid instead.
    let piece_cuts: Vec<(usize, f64)> = std::env::var("EXPLORE_PIECES")
        .ok()
        .map(|v| {
            v.split(',')
                .filter(|c| !c.is_empty())
                .map(|c| match c.split_once(':') {
                    Some((a, x)) => (a.parse().unwrap(), x.parse().unwrap()),
                    None => (c.parse().unwrap(), 0.0),
                })
                .collect()
        })
        .unwrap_or_default();
    if let Some(sk) = split_kind {
        for i in 0..piece_cuts.len() {
            for si in 0..shapes.len() {
                jobs.push((si, Some(sk), 1, PIECE_VIEW + i as u8));
            }
        }
    }
    let mut per_class: BTreeMap<&str, usize> = BTreeMap::new();
    for (si, s) in shapes.iter().enumerate() {
        let n = per_class.entry(s.class.as_str()).or_default();
        *n += 1;
        if sources.is_some_and(|c| *n > c) {
            continue;
        }
        for k in 0..kinds.len() {
            for &st in &strengths {
                jobs.push((si, Some(k), st, 0));
            }
        }
    }
    let done = AtomicUsize::new(0);
    let entries: Vec<Entry> = jobs
        .par_iter()
        .filter_map(|&(si, k, st, view)| {
            let vs = if view == 0 {
                variant_seed(seed, &shapes[si].path)
            } else if view >= PIECE_VIEW {
                let (a, x) = piece_cuts[usize::from(view - PIECE_VIEW)];
                let key = 0x9ecf_0000 ^ (a as u64 + 1) ^ ((x * 1e4).round() as i64 as u64) << 8;
                variant_seed(seed ^ key, &shapes[si].path)
            } else if let Some((n, fr)) = &fps_views {
                // A cache key of its own per configuration.
                let key = fr.iter().fold(*n as u64 * 1_000_003, |a, f| {
                    a.wrapping_mul(31).wrapping_add((f * 1e6) as u64)
                });
                variant_seed(seed ^ key ^ 0xf95, &shapes[si].path)
            } else {
                variant_seed(seed.wrapping_add(7919 * u64::from(view)), &shapes[si].path)
            };
            let spec = match k {
                None => coll_spec[si].clone(),
                Some(k) => {
                    let kind = &kinds[k];
                    let make = || {
                        let (m, _) =
                            heatseek_mesh::load(&shapes[si].file).map_err(|e| e.to_string())?;
                        let v = match &fps_views {
                            _ if view >= PIECE_VIEW => {
                                let f = heatseek_eval::variants::geom::principal_frame(&m);
                                let (a, x) = piece_cuts[usize::from(view - PIECE_VIEW)];
                                let [mut h, mut g] =
                                    heatseek_eval::variants::cut::halves(&m, &f, a, x);
                                // Apart, or cleaning would weld the caps together.
                                let far = m
                                    .bounding_box()
                                    .map_or(1.0, |(lo, hi)| (0..3).map(|i| hi[i] - lo[i]).sum());
                                heatseek_mesh::transform::translate(
                                    &mut g,
                                    f.axes[a].map(|v| v * far),
                                );
                                h.append(&g);
                                h
                            }
                            Some((n, fr)) if view > 0 => {
                                heatseek_mesh::crop::partial_views(&m, *n, fr)
                                    .into_iter()
                                    .nth(usize::from(view) - 1)
                                    .ok_or("no such view")?
                            }
                            _ => VariantMaker::make(&generator, &m, &shapes[si], kind, st, vs)?,
                        };
                        heatseek_mesh::clean(v)
                            .map(|(v, _)| v)
                            .map_err(|e| e.to_string())
                    };
                    let describe = |v: &heatseek_mesh::TriMesh, p: &_| {
                        heatseek_descriptor::spectrum(v, p).map_err(|e| e.to_string())
                    };
                    let r = cache.variant_spectrum(&hashes[si], kind, st, vs, &sp, make, describe);
                    match r {
                        Ok((s, _)) => s,
                        Err(_) => return None,
                    }
                }
            };
            // Distances to the boundary, for the `bnd*` methods (made again: the cache
            // holds only the spectrum; the collection's shapes are closed).
            let remade = match k {
                Some(_) if std::env::var_os("EXPLORE_NO_OPEN").is_some() || view > 0 => None,
                Some(k) => heatseek_mesh::load(&shapes[si].file)
                    .ok()
                    .and_then(|(m, _)| {
                        VariantMaker::make(&generator, &m, &shapes[si], &kinds[k], st, vs).ok()
                    })
                    .and_then(|v| heatseek_mesh::clean(v).ok())
                    .map(|(v, _)| v),
                None => None,
            };
            let open = remade
                .as_ref()
                .map_or(0.0, heatseek_mesh::crop::longest_boundary_loop);
            let to_boundary = remade
                .as_ref()
                .filter(|_| methods.iter().any(|m| matches!(m.desc, Desc::Boundary(_))))
                .map(boundary_distance);
            let sigs = methods
                .iter()
                .map(|m| {
                    let parts = m.describe_parts(&spec, &lib);
                    let mut d = m.describe(&spec, &lib);
                    if let (Desc::Boundary(r), Some(db)) = (&m.desc, &to_boundary) {
                        weigh_by_boundary(&mut d, &spec, db, *r);
                    }
                    m.sig(&d, parts.as_ref(), &spec)
                })
                .collect();
            let d = done.fetch_add(1, Ordering::Relaxed) + 1;
            if d.is_multiple_of(200) {
                eprintln!("{d}/{}", jobs.len());
            }
            Some(Entry {
                class: shapes[si].class.clone(),
                source: si,
                kind: k,
                strength: st,
                sigs,
                open,
                view,
            })
        })
        .collect();
    let (pieces, entries): (Vec<Entry>, Vec<Entry>) =
        entries.into_iter().partition(|e| e.view >= PIECE_VIEW);
    let (mut views, entries): (Vec<Entry>, Vec<Entry>) =
        entries.into_iter().partition(|e| e.view > 0);
    // EXPLORE_VIEW_MIX=a1,a2,…: each view v of a shape with bag w also gives the mixtures
    // (1 − a)·w + a·v (no eigensolve: a guess at a smaller cut than the view's).
    if let Ok(mix) = std::env::var("EXPLORE_VIEW_MIX") {
        let alphas: Vec<f32> = mix.split(',').map(|a| a.parse().unwrap()).collect();
        let mut more = Vec::new();
        for v in &views {
            let Some(e) = entries
                .iter()
                .find(|e| e.kind.is_none() && e.source == v.source)
            else {
                continue;
            };
            for &a in &alphas {
                let sigs = v
                    .sigs
                    .iter()
                    .zip(&e.sigs)
                    .map(|(sv, se)| match (sv, se) {
                        (Some(sv), Some(se)) => Some(Sig {
                            bag: se
                                .bag
                                .iter()
                                .zip(&sv.bag)
                                .map(|(w, x)| (1.0 - a) * w + a * x)
                                .collect(),
                            parts: Vec::new(),
                            dna: sv.dna.clone(),
                            ss: sv.ss.clone(),
                            pts: sv.pts.clone(),
                            dim: sv.dim,
                        }),
                        _ => None,
                    })
                    .collect();
                more.push(Entry {
                    class: v.class.clone(),
                    source: v.source,
                    kind: v.kind,
                    strength: v.strength,
                    sigs,
                    open: 0.0,
                    view: v.view,
                });
            }
        }
        views.extend(more);
    }
    let pieces_of: Vec<Vec<usize>> = entries
        .iter()
        .map(|e| {
            if e.kind.is_some() {
                return Vec::new();
            }
            (0..pieces.len())
                .filter(|&v| pieces[v].source == e.source)
                .collect()
        })
        .collect();
    if !pieces.is_empty() {
        eprintln!("{} piece views", pieces.len());
    }
    let pieces_rule = std::env::var("EXPLORE_PIECES_RULE").unwrap_or_else(|_| "sum".into());
    // "1": each piece meets the nearest of the shape and its views; "distinct": no two
    // pieces meet the same view (the pieces of one object lack different regions).
    let via_views_rule = std::env::var("EXPLORE_PIECES_VIA_VIEWS").unwrap_or_default();
    let via_views = ["1", "distinct", "mean"].contains(&via_views_rule.as_str());
    // "mean": the views' term is averaged with the rule's own distance (both must agree).
    let mean_views = via_views_rule == "mean";
    let distinct_views = via_views_rule == "distinct";
    let pieces_factor: f32 = std::env::var("EXPLORE_PIECES_F")
        .ok()
        .map_or(1.0, |f| f.parse().unwrap());
    // The views of each entry (collection entries only), as indices into `views`.
    let views_of: Vec<Vec<usize>> = entries
        .iter()
        .map(|e| {
            if e.kind.is_some() {
                return Vec::new();
            }
            (0..views.len())
                .filter(|&v| views[v].source == e.source)
                .collect()
        })
        .collect();
    let views_open: f64 = std::env::var("EXPLORE_VIEWS_OPEN")
        .ok()
        .map_or(0.5, |c| c.parse().unwrap());
    if !views.is_empty() {
        eprintln!("{} views", views.len());
    }

    // Protocol 2 per (method, distance).
    // EXPLORE_QUERY_CLASSES=a,b: only those classes' variants query (the database stays
    // whole): a held-out class reported on its own.
    let query_classes: Option<Vec<String>> = std::env::var("EXPLORE_QUERY_CLASSES")
        .ok()
        .map(|s| s.split(',').map(String::from).collect());
    let queries: Vec<usize> = (0..entries.len())
        .filter(|&q| entries[q].kind.is_some())
        .filter(|&q| {
            query_classes
                .as_ref()
                .is_none_or(|c| c.contains(&entries[q].class))
        })
        .collect();
    println!(
        "{} entries, {} queries, kinds: {}",
        entries.len(),
        queries.len(),
        kinds.join(",")
    );
    if let Some(p) = methods.iter().position(|m| m.name == "product") {
        let mut multi: BTreeMap<String, (usize, usize)> = BTreeMap::new();
        for e in &entries {
            let k = e
                .kind
                .map_or("collection".to_string(), |k| kinds[k].clone());
            let c = multi.entry(k).or_default();
            c.1 += 1;
            if e.sigs[p].as_ref().is_some_and(|s| s.parts.len() > 1) {
                c.0 += 1;
            }
        }
        eprintln!("shapes of several parts, per kind: {multi:?}");
    }
    // The longest open boundary loop (over √A) per kind and strength: min / median / max.
    let mut opens: BTreeMap<(String, u8), Vec<f64>> = BTreeMap::new();
    for e in &entries {
        if let Some(k) = e.kind {
            opens
                .entry((kinds[k].clone(), e.strength))
                .or_default()
                .push(e.open);
        }
    }
    for ((k, st), mut v) in opens {
        v.sort_by(|a, b| a.total_cmp(b));
        eprintln!(
            "open loop {k} s{st}: {:.3} / {:.3} / {:.3}",
            v[0],
            v[v.len() / 2],
            v[v.len() - 1]
        );
    }
    // (label, [(method, distance)] combined by "one" / "sum" / "min")
    type Eval<'a> = (String, Vec<(usize, &'a str)>, &'a str);
    let mut evals: Vec<Eval> = Vec::new();
    for (mi, m) in methods.iter().enumerate() {
        for dn in DISTANCES {
            // EXPLORE_SKIP_NN=1: not the (slow) plain nearest-neighbour rows.
            if dn.starts_with("nn") && std::env::var_os("EXPLORE_SKIP_NN").is_some() {
                continue;
            }
            evals.push((m.name.clone(), vec![(mi, dn)], "one"));
        }
        if matches!(m.desc, Desc::Product) {
            for i in 0..SS_TIMES.len() {
                for sfx in ["", "+"] {
                    let dn: &str = Box::leak(format!("ss{i}{sfx}").into_boxed_str());
                    evals.push((m.name.clone(), vec![(mi, dn)], "one"));
                }
            }
        }
    }
    // Gated: the first recipe for one-part queries, the second for queries of several parts.
    let product = methods.iter().position(|m| m.name == "product");
    let others: Vec<String> = methods
        .iter()
        .filter(|m| {
            m.name.starts_with("fixed")
                || m.name.starts_with("conv-hks-16-0")
                || m.name.starts_with("bins")
        })
        .map(|m| m.name.clone())
        .collect();
    // Gates with the product's SI-HKS or any `win*` window as the one-part recipe.
    let firsts: Vec<usize> = methods
        .iter()
        .enumerate()
        .filter(|(_, m)| {
            m.name.starts_with("win")
                || m.name.starts_with("bnd")
                || m.name.starts_with("bins")
                || m.name == "unit"
        })
        .map(|(i, _)| i)
        .chain(product)
        .collect();
    for (a, other) in firsts
        .iter()
        .flat_map(|&a| others.iter().map(move |o| (a, o.as_str())))
    {
        let tag = if Some(a) == product {
            String::new()
        } else {
            format!("{}:", methods[a].name)
        };
        if let Some(b) = methods.iter().position(|m| m.name == other) {
            for dn in [
                "part0",
                "part-contain",
                "scale0.7",
                "scale0.75",
                "scale0.85",
                "scale0.9",
            ] {
                if dn.starts_with("scale") {
                    evals.push((
                        format!("{tag}gate3({other})"),
                        vec![(a, "part0"), (b, dn)],
                        "gate3",
                    ));
                    continue;
                }
                evals.push((
                    format!("{tag}gate({other})"),
                    vec![(a, "part0"), (b, dn)],
                    "gate",
                ));
                evals.push((
                    format!("{tag}gate2({other})"),
                    vec![(a, "part0"), (b, dn)],
                    "gate2",
                ));
                evals.push((
                    format!("{tag}gate3({other})"),
                    vec![(a, "part0"), (b, dn)],
                    "gate3",
                ));
                if dn == "part0" {
                    for pen in ["part.1", "part.25", "part.5", "part1"] {
                        evals.push((
                            format!("{tag}gate3({other})"),
                            vec![(a, pen), (b, dn)],
                            "gate3",
                        ));
                    }
                }
                // gate6:c / gate7:c: gate3, and a one-part query whose longest open
                // boundary loop is ≥ c·√A also takes min(SI-HKS, local whole) (gate6) or
                // min(SI-HKS, SI-HKS containment) (gate7).
                // gate10 / gate11 / gate12: a query in pieces takes min(local
                // nearest-neighbour distance, best SI-HKS part), each over its median
                // between collection shapes (10), unscaled (11), or the local
                // nearest-neighbour distance alone (12); one-part queries as gate3.
                if dn == "part0" {
                    for nd in ["nnl", "nnmin", "l1"] {
                        for g in ["gate13:0", "gate13:10", "gate13:50", "gate13:200", "gate14"] {
                            evals.push((
                                format!("{tag}{g}({other})"),
                                vec![(a, "part0"), (b, nd)],
                                g,
                            ));
                        }
                    }
                    for nd in ["nnl", "nnmin", "nnsum"] {
                        for g in ["gate10", "gate11", "gate12"] {
                            evals.push((
                                format!("{tag}{g}({other})"),
                                vec![(a, "part0"), (b, nd)],
                                g,
                            ));
                        }
                    }
                }
                // gate8: a query in pieces takes the sum of the local whole distance and
                // the best SI-HKS part distance, each over its median between collection
                // shapes; gate9:c: gate8, and an open query (as gate6) the scaled sum of
                // the local whole and the SI-HKS part-aware distances.
                evals.push((
                    format!("{tag}gate8({other})"),
                    vec![(a, "part0"), (b, dn)],
                    "gate8",
                ));
                for c in ["0.3", "0.5", "0.8", "1.2"] {
                    let how: &str = Box::leak(format!("gate9:{c}").into_boxed_str());
                    evals.push((
                        format!("{tag}gate9({other})@{c}"),
                        vec![(a, "part0"), (b, dn)],
                        how,
                    ));
                }
                for c in ["0.3", "0.5", "0.8", "1.2"] {
                    for g in ["gate6", "gate7"] {
                        let how: &str = Box::leak(format!("{g}:{c}").into_boxed_str());
                        evals.push((
                            format!("{tag}{g}({other})@{c}"),
                            vec![(a, "part0"), (b, dn)],
                            how,
                        ));
                    }
                }
                // gate15:P: gate3, except that a one-part query meets a library shape
                // in several parts only through those parts, each costing P·(1 − its
                // area fraction) more: SI-HKS describes each piece as a whole object,
                // so the pooled bag of a shape cut in two is no whole object at all.
                for g in ["gate16", "gate17", "gate18"] {
                    evals.push((format!("{tag}{g}({other})"), vec![(a, "part0"), (b, dn)], g));
                }
                if dn == "part0" {
                    for p in ["0", "0.25", "0.5", "1"] {
                        let how: &str = Box::leak(format!("gate15:{p}").into_boxed_str());
                        evals.push((
                            format!("{tag}gate15({other})@{p}"),
                            vec![(a, "part0"), (b, dn)],
                            how,
                        ));
                    }
                }
                evals.push((
                    format!("{tag}gate4({other})"),
                    vec![(a, "part0"), (b, dn)],
                    "gate4",
                ));
                evals.push((
                    format!("{tag}gate5({other})"),
                    vec![(a, "part0"), (b, dn)],
                    "gate5",
                ));
            }
        }
    }
    let local = methods.iter().position(|m| m.name == "conv-hks-16-0.05");
    let global = methods.iter().position(|m| m.name == "conv-hks-16-4");
    if let (Some(a), Some(b)) = (local, global) {
        for dn in ["part0", "part-contain"] {
            evals.push(("local+global".into(), vec![(a, dn), (b, dn)], "sum"));
            evals.push(("min(local,global)".into(), vec![(a, dn), (b, dn)], "min"));
        }
    }
    // EXPLORE_ROWS=a,b: only the rows whose rule (`one`, `gate3`, `gate15:…`) starts
    // with one of these.
    if let Ok(rows) = std::env::var("EXPLORE_ROWS") {
        let keep: Vec<&str> = rows.split(',').collect();
        evals.retain(|(_, _, how)| keep.iter().any(|k| how.starts_with(k)));
    }
    // Median distance between collection shapes, per (method, distance): the scale that
    // makes two recipes' distances comparable in "gate2".
    let coll: Vec<usize> = (0..entries.len())
        .filter(|&i| entries[i].kind.is_none())
        .collect();
    let median_of = |m: usize, dn: &str| -> f32 {
        let mut v = Vec::new();
        for (x, &i) in coll.iter().enumerate() {
            for &j in &coll[x + 1..] {
                if let (Some(a), Some(b)) =
                    (entries[i].sigs[m].as_ref(), entries[j].sigs[m].as_ref())
                {
                    v.push(distance(dn, a, b));
                }
            }
        }
        v.sort_by(|a, b| a.total_cmp(b));
        v.get(v.len() / 2).copied().unwrap_or(1.0).max(1e-9)
    };
    // EXPLORE_DIAG=KIND: for the gate3 rows, which kinds of other classes' shapes take the
    // relevant ranks of KIND's queries.
    let diag = std::env::var("EXPLORE_DIAG").ok();
    let diag_counts = std::sync::Mutex::new(BTreeMap::<String, usize>::new());
    for (name, parts, how) in &evals {
        let scales: Vec<f32> = if *how == "gate2"
            || how.starts_with("gate8")
            || how.starts_with("gate9")
            || *how == "gate10"
        {
            parts.iter().map(|&(m, d)| median_of(m, d)).collect()
        } else {
            Vec::new()
        };
        {
            let mi = parts[0].0;
            let dn = parts.iter().map(|p| p.1).collect::<Vec<_>>().join("+");
            let dn = dn.as_str();
            let _ = name;
            let aps: Vec<(usize, f64, f64)> = queries
                .par_iter()
                .filter_map(|&q| {
                    let qe = &entries[q];
                    let qs = qe.sigs[mi].as_ref()?;
                    let mut dist = Vec::new();
                    let mut rel = Vec::new();
                    let mut who = Vec::new();
                    // gate13:k / gate14: the two hypotheses' distances, normalised per query.
                    let mut hyp: [Vec<f32>; 2] = [Vec::new(), Vec::new()];
                    for (j, e) in entries.iter().enumerate() {
                        if j == q || (e.source == qe.source && e.kind == qe.kind) {
                            continue;
                        }
                        who.push(j);
                        let Some(_) = e.sigs[mi].as_ref() else {
                            continue;
                        };
                        let _ = qs;
                        if *how == "gate2" {
                            let several = qe.sigs[parts[0].0].as_ref().unwrap().parts.len() > 1
                                || e.sigs[parts[0].0].as_ref().unwrap().parts.len() > 1;
                            let g = usize::from(several);
                            let (m2, d2) = parts[g];
                            dist.push(
                                distance(
                                    d2,
                                    qe.sigs[m2].as_ref().unwrap(),
                                    e.sigs[m2].as_ref().unwrap(),
                                ) / scales[g],
                            );
                            rel.push(e.class == qe.class);
                            continue;
                        }
                        if *how == "gate3"
                            || *how == "gate16"
                            || *how == "gate17"
                            || *how == "gate18"
                            || how.starts_with("gate15:")
                        {
                            // Several parts: min(local whole vs whole, SI-HKS parts vs whole).
                            // The first distance's part penalty applies to both.
                            let q0 = qe.sigs[parts[0].0].as_ref().unwrap();
                            let l0 = e.sigs[parts[0].0].as_ref().unwrap();
                            let pen: f32 = parts[0].1[4..].parse().unwrap_or(0.0);
                            let d = if q0.parts.len() > 1 {
                                IN_PIECES_RULE.with(|p| p.set(true));
                                let (m2, d2) = parts[1];
                                let local = if *how == "gate18" {
                                    // gate18: how much of the library shape's local bag
                                    // the query lacks (its own extra words, such as the
                                    // caps of a cut, cost nothing), on L1's scale.
                                    2.0 * contain(
                                        &e.sigs[m2].as_ref().unwrap().bag,
                                        &qe.sigs[m2].as_ref().unwrap().bag,
                                    )
                                } else {
                                    local_term(
                                        d2,
                                        qe.sigs[m2].as_ref().unwrap(),
                                        e.sigs[m2].as_ref().unwrap(),
                                    )
                                };
                                let mut best = local;
                                // gate16: a library shape in pieces is met by the local
                                // bags only (a piece against pooled pieces is a part-vs-part
                                // comparison).
                                // gate17: only a library shape in pieces of comparable
                                // size (largest part under 3/4 of the area), not one with a
                                // small piece added.
                                let largest = l0.parts.iter().map(|p| p.0).fold(0.0f32, f32::max);
                                let pieces = l0.parts.len() > 1
                                    && (*how == "gate16" || (*how == "gate17" && largest < 0.75));
                                if !pieces {
                                    for (w, b) in &q0.parts {
                                        best = best.min(l1(b, &l0.bag) + pen * (1.0 - w));
                                    }
                                }
                                IN_PIECES_RULE.with(|p| p.set(false));
                                best
                            } else if let Some(p) = how.strip_prefix("gate15:") {
                                let p: f32 = p.parse().unwrap();
                                if l0.parts.len() > 1 {
                                    l0.parts
                                        .iter()
                                        .map(|(w, b)| l1(&q0.bag, b) + p * (1.0 - w))
                                        .fold(f32::INFINITY, f32::min)
                                } else {
                                    distance(parts[0].1, q0, l0)
                                }
                            } else {
                                distance(parts[0].1, q0, l0)
                            };
                            dist.push(d);
                            rel.push(e.class == qe.class);
                            continue;
                        }
                        if how.starts_with("gate13:") || *how == "gate14" {
                            let q0 = qe.sigs[parts[0].0].as_ref().unwrap();
                            let l0 = e.sigs[parts[0].0].as_ref().unwrap();
                            if q0.parts.len() > 1 {
                                let (m2, d2) = parts[1];
                                hyp[0].push(distance(
                                    d2,
                                    qe.sigs[m2].as_ref().unwrap(),
                                    e.sigs[m2].as_ref().unwrap(),
                                ));
                                let mut best = f32::INFINITY;
                                for (_, b) in &q0.parts {
                                    best = best.min(l1(b, &l0.bag));
                                }
                                hyp[1].push(best);
                                dist.push(0.0);
                            } else {
                                dist.push(distance("part0", q0, l0));
                            }
                            rel.push(e.class == qe.class);
                            continue;
                        }
                        if *how == "gate10" || *how == "gate11" || *how == "gate12" {
                            let q0 = qe.sigs[parts[0].0].as_ref().unwrap();
                            let l0 = e.sigs[parts[0].0].as_ref().unwrap();
                            let d = if q0.parts.len() > 1 {
                                let (m2, d2) = parts[1];
                                let (s0, s1) = if *how == "gate10" {
                                    (scales[0], scales[1])
                                } else {
                                    (1.0, 1.0)
                                };
                                let local = distance(
                                    d2,
                                    qe.sigs[m2].as_ref().unwrap(),
                                    e.sigs[m2].as_ref().unwrap(),
                                ) / s1;
                                if *how == "gate12" {
                                    local
                                } else {
                                    let mut best = local;
                                    for (_, b) in &q0.parts {
                                        best = best.min(l1(b, &l0.bag) / s0);
                                    }
                                    best
                                }
                            } else {
                                distance("part0", q0, l0)
                            };
                            dist.push(d);
                            rel.push(e.class == qe.class);
                            continue;
                        }
                        if *how == "gate8" || how.starts_with("gate9:") {
                            let c: f64 = how
                                .strip_prefix("gate9:")
                                .map_or(f64::INFINITY, |c| c.parse().unwrap());
                            let q0 = qe.sigs[parts[0].0].as_ref().unwrap();
                            let l0 = e.sigs[parts[0].0].as_ref().unwrap();
                            let (m2, d2) = parts[1];
                            let local = distance(
                                if d2 == "part0" { "l1" } else { "contain" },
                                qe.sigs[m2].as_ref().unwrap(),
                                e.sigs[m2].as_ref().unwrap(),
                            ) / scales[1];
                            let d = if q0.parts.len() > 1 {
                                let mut best = f32::INFINITY;
                                for (_, b) in &q0.parts {
                                    best = best.min(l1(b, &l0.bag));
                                }
                                local + best / scales[0]
                            } else if qe.open >= c {
                                local + distance("part0", q0, l0) / scales[0]
                            } else {
                                distance("part0", q0, l0)
                            };
                            dist.push(d);
                            rel.push(e.class == qe.class);
                            continue;
                        }
                        if let Some(c) = how
                            .strip_prefix("gate6:")
                            .or_else(|| how.strip_prefix("gate7:"))
                        {
                            let c: f64 = c.parse().unwrap();
                            let q0 = qe.sigs[parts[0].0].as_ref().unwrap();
                            let l0 = e.sigs[parts[0].0].as_ref().unwrap();
                            let (m2, d2) = parts[1];
                            let local = || {
                                distance(
                                    if d2 == "part0" { "l1" } else { "contain" },
                                    qe.sigs[m2].as_ref().unwrap(),
                                    e.sigs[m2].as_ref().unwrap(),
                                )
                            };
                            let d = if q0.parts.len() > 1 {
                                let mut best = local();
                                for (_, b) in &q0.parts {
                                    best = best.min(l1(b, &l0.bag));
                                }
                                best
                            } else if qe.open >= c {
                                let si = distance("part0", q0, l0);
                                if how.starts_with("gate6") {
                                    si.min(local())
                                } else {
                                    si.min(distance("part-contain", q0, l0))
                                }
                            } else {
                                distance("part0", q0, l0)
                            };
                            dist.push(d);
                            rel.push(e.class == qe.class);
                            continue;
                        }
                        if *how == "gate4" || *how == "gate5" {
                            // gate4: either side in pieces; gate5: every pair —
                            // min(local whole vs whole, SI-HKS part-aware).
                            let q0 = qe.sigs[parts[0].0].as_ref().unwrap();
                            let l0 = e.sigs[parts[0].0].as_ref().unwrap();
                            let si = distance("part0", q0, l0);
                            let several = q0.parts.len() > 1 || l0.parts.len() > 1;
                            let d = if several || *how == "gate5" {
                                let (m2, d2) = parts[1];
                                let local = distance(
                                    if d2 == "part0" { "l1" } else { "contain" },
                                    qe.sigs[m2].as_ref().unwrap(),
                                    e.sigs[m2].as_ref().unwrap(),
                                );
                                si.min(local)
                            } else {
                                si
                            };
                            dist.push(d);
                            rel.push(e.class == qe.class);
                            continue;
                        }
                        if *how == "gate" {
                            let several = qe.sigs[parts[0].0].as_ref().unwrap().parts.len() > 1;
                            let (m2, d2) = parts[usize::from(several)];
                            dist.push(distance(
                                d2,
                                qe.sigs[m2].as_ref().unwrap(),
                                e.sigs[m2].as_ref().unwrap(),
                            ));
                            rel.push(e.class == qe.class);
                            continue;
                        }
                        let ds = parts.iter().map(|&(m2, d2)| {
                            distance(
                                d2,
                                qe.sigs[m2].as_ref().unwrap(),
                                e.sigs[m2].as_ref().unwrap(),
                            )
                        });
                        dist.push(if *how == "min" {
                            ds.fold(f32::INFINITY, f32::min)
                        } else {
                            ds.sum()
                        });
                        rel.push(e.class == qe.class);
                    }
                    if !hyp[0].is_empty() {
                        // Per query: each hypothesis's distances over its k-th smallest
                        // (gate13:k), or its ranks (gate14); the smaller of the two.
                        let norm: Vec<Vec<f32>> = hyp
                            .iter()
                            .map(|h| {
                                if let Some(k) = how.strip_prefix("gate13:") {
                                    let k: usize = k.parse().unwrap();
                                    let mut v = h.clone();
                                    v.sort_by(|a, b| a.total_cmp(b));
                                    let s = v[k.min(v.len() - 1)].max(1e-12);
                                    h.iter().map(|x| x / s).collect()
                                } else {
                                    let o = rank_by_distance(h);
                                    let mut r = vec![0.0f32; h.len()];
                                    for (i, &j) in o.iter().enumerate() {
                                        r[j] = i as f32;
                                    }
                                    r
                                }
                            })
                            .collect();
                        for (i, d) in dist.iter_mut().enumerate() {
                            *d = norm[0][i].min(norm[1][i]);
                        }
                    }
                    let order = rank_by_distance(&dist);
                    let ranked: Vec<bool> = order.iter().map(|&o| rel[o]).collect();
                    let relevant = rel.iter().filter(|&&r| r).count();
                    if *how == "gate3" && diag.as_deref() == qe.kind.map(|k| kinds[k].as_str()) {
                        // Who takes the places of the relevant: the other classes' shapes in
                        // the first `relevant` ranks, by kind.
                        let mut d = diag_counts.lock().unwrap();
                        for &o in order.iter().take(relevant) {
                            if !rel[o] {
                                let e = &entries[who[o]];
                                let k = e.kind.map_or("original", |k| kinds[k].as_str());
                                *d.entry(format!("{name} {k}")).or_insert(0) += 1;
                            }
                        }
                        // And which relevant shapes are pushed out of those ranks, by kind.
                        for &o in order.iter().skip(relevant) {
                            if rel[o] {
                                let e = &entries[who[o]];
                                let k = e.kind.map_or("original", |k| kinds[k].as_str());
                                *d.entry(format!("{name} missing {k}")).or_insert(0) += 1;
                            }
                        }
                        *d.entry(format!("{name} (queries)")).or_insert(0) += 1;
                    }
                    let mm = query_metrics(&ranked, relevant).ok()?;
                    Some((q, mm.ap, mm.nn))
                })
                .collect();
            print_row(name, dn, &aps, &entries, &kinds);
        }
    }
    // EXPLORE_QE=k,..: average query expansion (Chum et al. 2007) over the gate3 rows:
    // a query's distance to l becomes d(q, l) + β · mean over its k nearest r of d(r, l)
    // (r ranked as a query itself, under the same rule), β = EXPLORE_QE_BETA (1).
    if let Ok(ks) = std::env::var("EXPLORE_QE") {
        let ks: Vec<usize> = ks.split(',').map(|k| k.parse().unwrap()).collect();
        let betas: Vec<f32> = std::env::var("EXPLORE_QE_BETA")
            .unwrap_or_else(|_| "1".into())
            .split(',')
            .map(|b| b.parse().unwrap())
            .collect();
        let shortlist: usize = std::env::var("EXPLORE_QE_SHORTLIST")
            .ok()
            .map_or(0, |m| m.parse().unwrap());
        for (name, parts, how) in evals.iter().filter(|e| e.2 == "gate3") {
            let _ = how;
            let (m1, d1) = parts[0];
            let (m2, d2) = parts[1];
            // The gate3 rule, entry qe as the query and e as the library shape.
            let pair_e = |qe: &Entry, e: &Entry| -> f32 {
                let (Some(q0), Some(l0)) = (qe.sigs[m1].as_ref(), e.sigs[m1].as_ref()) else {
                    return f32::INFINITY;
                };
                if q0.parts.len() > 1 {
                    IN_PIECES_RULE.with(|p| p.set(true));
                    let mut best = local_term(
                        d2,
                        qe.sigs[m2].as_ref().unwrap(),
                        e.sigs[m2].as_ref().unwrap(),
                    );
                    // EXPLORE_QE_G17=1: gate17's rule (a library shape in pieces of
                    // comparable size, largest under 3/4 of the area, is met by the local
                    // bags only).
                    let largest = l0.parts.iter().map(|p| p.0).fold(0.0f32, f32::max);
                    let g17 = std::env::var("EXPLORE_QE_G17").is_ok_and(|v| v == "1");
                    if !(g17 && l0.parts.len() > 1 && largest < 0.75) {
                        for (_, b) in &q0.parts {
                            best = best.min(l1(b, &l0.bag));
                        }
                    }
                    IN_PIECES_RULE.with(|p| p.set(false));
                    best
                } else {
                    distance(d1, q0, l0)
                }
            };
            // An open query (EXPLORE_VIEWS) meets a collection shape through the nearer of
            // the shape itself and its views.
            let pair = |i: usize, j: usize| -> f32 {
                let d = pair_e(&entries[i], &entries[j]);
                // As the product: a query in pieces is ranked by its own rule, without views.
                let in_pieces = entries[i].sigs[m1]
                    .as_ref()
                    .is_some_and(|s| s.parts.len() > 1);
                // EXPLORE_PIECES_VIA_VIEWS=1: a query in pieces also meets a collection
                // shape by Σ_c w_c min over the shape and its partial views of d(q_c, ·).
                if in_pieces && via_views && !views_of[j].is_empty() {
                    let q = entries[i].sigs[m1].as_ref().unwrap();
                    let l = entries[j].sigs[m1].as_ref().unwrap();
                    let total: f32 = q.parts.iter().map(|c| c.0).sum::<f32>().max(1e-12);
                    if distinct_views {
                        let vs: Vec<&[f32]> = views_of[j]
                            .iter()
                            .filter_map(|&v| views[v].sigs[m1].as_ref())
                            .map(|v| v.bag.as_slice())
                            .take(16)
                            .collect();
                        // Min over assignments: DP over the set of views used so far.
                        let mut best = vec![f32::INFINITY; 1 << vs.len()];
                        best[0] = 0.0;
                        for (w, b) in &q.parts {
                            let whole = w * pieces_l1(b, &l.bag);
                            let dv: Vec<f32> = vs.iter().map(|v| w * pieces_l1(b, v)).collect();
                            let mut next = vec![f32::INFINITY; best.len()];
                            for (mask, &c) in best.iter().enumerate() {
                                if !c.is_finite() {
                                    continue;
                                }
                                next[mask] = next[mask].min(c + whole);
                                for (v, &x) in dv.iter().enumerate() {
                                    if mask & (1 << v) == 0 {
                                        let m = mask | (1 << v);
                                        next[m] = next[m].min(c + x);
                                    }
                                }
                            }
                            best = next;
                        }
                        let term = best.iter().copied().fold(f32::INFINITY, f32::min) / total;
                        return d.min(pieces_factor * term);
                    }
                    let term: f32 = q
                        .parts
                        .iter()
                        .map(|(w, b)| {
                            let near = views_of[j]
                                .iter()
                                .filter_map(|&v| views[v].sigs[m1].as_ref())
                                .map(|v| pieces_l1(b, &v.bag))
                                .fold(pieces_l1(b, &l.bag), f32::min);
                            w * near
                        })
                        .sum::<f32>()
                        / total;
                    if mean_views {
                        return d.min(0.5 * (d + term));
                    }
                    return d.min(pieces_factor * term);
                }
                if in_pieces && !pieces_of[j].is_empty() {
                    let q = entries[i].sigs[m1].as_ref().unwrap();
                    return pieces_of[j]
                        .iter()
                        .filter_map(|&p| pieces[p].sigs[m1].as_ref())
                        .map(|p| pieces_factor * pieces_term(&pieces_rule, q, p))
                        .fold(d, f32::min);
                }
                if views_of[j].is_empty() || entries[i].open < views_open || in_pieces {
                    return d;
                }
                views_of[j]
                    .iter()
                    .map(|&v| pair_e(&entries[i], &views[v]))
                    .fold(d, f32::min)
            };
            let n = entries.len();
            let matrix: Vec<Vec<f32>> = (0..n)
                .into_par_iter()
                .map(|i| {
                    (0..n)
                        .map(|j| if i == j { 0.0 } else { pair(i, j) })
                        .collect()
                })
                .collect();
            // EXPLORE_KR="k1,k2,λ;…": k-reciprocal re-ranking of every query instead of
            // the expansion ([`k_reciprocal`]).
            if let Ok(spec) = std::env::var("EXPLORE_KR") {
                let sorted: Vec<Vec<usize>> = (0..n)
                    .into_par_iter()
                    .map(|l| {
                        let mut o: Vec<usize> = (0..n).filter(|&j| j != l).collect();
                        o.sort_by(|&a, &b| matrix[l][a].total_cmp(&matrix[l][b]));
                        o
                    })
                    .collect();
                for setting in spec.split(';') {
                    let f: Vec<&str> = setting.split(',').collect();
                    let kr = (
                        f[0].parse::<usize>().unwrap(),
                        f[1].parse::<usize>().unwrap(),
                        f[2].parse::<f32>().unwrap(),
                    );
                    let aps: Vec<(usize, f64, f64)> = queries
                        .par_iter()
                        .filter_map(|&q| {
                            let qe = &entries[q];
                            let keep = |j: usize| {
                                j != q
                                    && !(entries[j].source == qe.source
                                        && entries[j].kind == qe.kind)
                                    && matrix[q][j].is_finite()
                            };
                            let cand: Vec<usize> = (0..n).filter(|&j| keep(j)).collect();
                            let in_u: Vec<bool> = (0..n).map(|j| j == q || keep(j)).collect();
                            let d = k_reciprocal(&matrix, &sorted, q, &in_u, kr);
                            let dist: Vec<f32> = cand.iter().map(|&j| d[j]).collect();
                            let order = rank_by_distance(&dist);
                            let ranked: Vec<bool> = order
                                .iter()
                                .map(|&o| entries[cand[o]].class == qe.class)
                                .collect();
                            let relevant = ranked.iter().filter(|&&r| r).count();
                            let mm = query_metrics(&ranked, relevant).ok()?;
                            Some((q, mm.ap, mm.nn))
                        })
                        .collect();
                    print_row(&format!("{name}+kr{setting}"), d1, &aps, &entries, &kinds);
                }
            }
            // EXPLORE_QE_ROUNDS=r: the expanded ranking's first k become the neighbours of
            // a next round (r = 1: plain average expansion). EXPLORE_QE_LIB=m,γ: a library
            // side term too, γ · mean over l's m nearest candidates s of d(q, s)
            // (database-side augmentation; l's neighbours among the query's candidates,
            // so the query's own excluded variants never count).
            let rounds: usize = std::env::var("EXPLORE_QE_ROUNDS")
                .ok()
                .map_or(1, |m| m.parse().unwrap());
            // EXPLORE_QE_LIB=m,γ;m,γ;..: several settings in one run ("0,0": none).
            let libs: Vec<Option<(usize, f32)>> =
                std::env::var("EXPLORE_QE_LIB")
                    .ok()
                    .map_or(vec![None], |v| {
                        v.split(';')
                            .map(|x| {
                                let (m, g) = x.split_once(',').unwrap();
                                let (m, g): (usize, f32) = (m.parse().unwrap(), g.parse().unwrap());
                                (m > 0).then_some((m, g))
                            })
                            .collect()
                    });
            // EXPLORE_QE_NORM=1: each neighbour's distances are put on the query's scale
            // (times median_q / median_r, medians over each row), so a neighbour ranked by
            // another rule (local bags, L1) counts as much as one ranked by Hellinger.
            let qe_norm = std::env::var("EXPLORE_QE_NORM").is_ok_and(|v| v == "1");
            let medians: Vec<f32> = (0..n)
                .into_par_iter()
                .map(|i| {
                    let mut r: Vec<f32> = (0..n)
                        .filter(|&j| j != i && matrix[i][j].is_finite())
                        .map(|j| matrix[i][j])
                        .collect();
                    if r.is_empty() {
                        return 1.0;
                    }
                    let mid = r.len() / 2;
                    let m = *r.select_nth_unstable_by(mid, |a, b| a.total_cmp(b)).1;
                    if m > 0.0 {
                        m
                    } else {
                        1.0
                    }
                })
                .collect();
            // Every entry's others, nearest first (as a query, under the rule).
            let neighbours: Vec<Vec<usize>> = if libs.iter().any(|l| l.is_some()) {
                (0..n)
                    .into_par_iter()
                    .map(|l| {
                        let mut o: Vec<usize> = (0..n).filter(|&j| j != l).collect();
                        o.sort_by(|&a, &b| matrix[l][a].total_cmp(&matrix[l][b]));
                        o
                    })
                    .collect()
            } else {
                Vec::new()
            };
            for &k in &ks {
                for (&beta, &lib) in betas.iter().flat_map(|b| libs.iter().map(move |l| (b, l))) {
                    let aps: Vec<(usize, f64, f64)> = queries
                        .par_iter()
                        .filter_map(|&q| {
                            let qe = &entries[q];
                            let cand: Vec<usize> = (0..n)
                                .filter(|&j| {
                                    j != q
                                        && !(entries[j].source == qe.source
                                            && entries[j].kind == qe.kind)
                                        && matrix[q][j].is_finite()
                                })
                                .collect();
                            let base: Vec<f32> = cand.iter().map(|&j| matrix[q][j]).collect();
                            let order = rank_by_distance(&base);
                            let top: Vec<usize> = order.iter().take(k).map(|&o| cand[o]).collect();
                            // Only the first `shortlist` of the base ranking are re-ranked
                            // (0: all); the rest keep their order behind them.
                            let mut in_short = vec![shortlist == 0; cand.len()];
                            for &o in order.iter().take(shortlist) {
                                in_short[o] = true;
                            }
                            // A library shape's neighbours: among the re-ranked
                            // candidates (the shortlist, as the searcher sees them).
                            let is_cand = {
                                let mut v = vec![false; n];
                                cand.iter()
                                    .zip(&in_short)
                                    .filter(|x| *x.1)
                                    .for_each(|(&j, _)| v[j] = true);
                                v
                            };
                            let mut top = top;
                            let mut dist: Vec<f32> = Vec::new();
                            for _ in 0..rounds {
                                dist = cand
                                    .iter()
                                    .zip(&base)
                                    .enumerate()
                                    .map(|(x, (&j, &d))| {
                                        if !in_short[x] {
                                            return 1e6 + d;
                                        }
                                        let mut out = d;
                                        if !top.is_empty() {
                                            let m: f32 = top
                                                .iter()
                                                .map(|&r| {
                                                    if qe_norm {
                                                        matrix[r][j] * medians[q] / medians[r]
                                                    } else {
                                                        matrix[r][j]
                                                    }
                                                })
                                                .sum::<f32>()
                                                / top.len() as f32;
                                            out += beta * m;
                                        }
                                        if let Some((m, g)) = lib {
                                            let near: Vec<usize> = neighbours[j]
                                                .iter()
                                                .copied()
                                                .filter(|&s| is_cand[s])
                                                .take(m)
                                                .collect();
                                            if !near.is_empty() {
                                                let a: f32 =
                                                    near.iter().map(|&s| matrix[q][s]).sum::<f32>()
                                                        / near.len() as f32;
                                                out += g * a;
                                            }
                                        }
                                        out
                                    })
                                    .collect();
                                top = rank_by_distance(&dist)
                                    .iter()
                                    .take(k)
                                    .map(|&o| cand[o])
                                    .collect();
                            }
                            let rel: Vec<bool> =
                                cand.iter().map(|&j| entries[j].class == qe.class).collect();
                            let order = rank_by_distance(&dist);
                            let ranked: Vec<bool> = order.iter().map(|&o| rel[o]).collect();
                            let relevant = rel.iter().filter(|&&r| r).count();
                            let mm = query_metrics(&ranked, relevant).ok()?;
                            Some((q, mm.ap, mm.nn))
                        })
                        .collect();
                    print_row(
                        &format!(
                            "{name}+qe{k}x{beta}@{shortlist}r{rounds}{}",
                            lib.map_or(String::new(), |(m, g)| format!("L{m}x{g}"))
                        ),
                        d1,
                        &aps,
                        &entries,
                        &kinds,
                    );
                }
            }
        }
    }
    for (k, n) in diag_counts.into_inner().unwrap() {
        println!("diag {k}: {n}");
    }
}

/// One row of the table: mAP, NN, the worst kind, mAP per kind (and at strength 5), and
/// per query class.
fn print_row(name: &str, dn: &str, aps: &[(usize, f64, f64)], entries: &[Entry], kinds: &[String]) {
    let n = aps.len() as f64;
    let map = aps.iter().map(|x| x.1).sum::<f64>() / n;
    let nn = aps.iter().map(|x| x.2).sum::<f64>() / n;
    let mut per: BTreeMap<usize, (f64, f64, f64, f64)> = BTreeMap::new();
    for &(q, ap, _) in aps {
        let e = &entries[q];
        let p = per.entry(e.kind.unwrap()).or_default();
        p.0 += ap;
        p.1 += 1.0;
        if e.strength == 5 {
            p.2 += ap;
            p.3 += 1.0;
        }
    }
    let cells: Vec<String> = per
        .iter()
        .map(|(k, p)| {
            let s5 = if p.3 > 0.0 { p.2 / p.3 } else { f64::NAN };
            format!("{}={:.2}/{:.2}", short(&kinds[*k]), p.0 / p.1, s5)
        })
        .collect();
    // mAP per query class (a held-out class beside the development ones).
    let mut by_class: BTreeMap<&str, (f64, f64)> = BTreeMap::new();
    for &(q, ap, _) in aps {
        let c = by_class.entry(entries[q].class.as_str()).or_default();
        c.0 += ap;
        c.1 += 1.0;
    }
    let classes: Vec<String> = by_class
        .iter()
        .map(|(c, (s, n))| format!("{c}={:.3}", s / n))
        .collect();
    let worst = per.values().map(|p| p.0 / p.1).fold(1.0, f64::min);
    println!(
        "{:16} {:13} mAP {:.3} NN {:.3} worst {:.2} | {}",
        name,
        dn,
        map,
        nn,
        worst,
        cells.join(" ")
    );
    if by_class.len() <= 4 {
        println!("{:16} {:13} by query class: {}", "", "", classes.join(" "));
    }
}

fn short(k: &str) -> String {
    k.split('-')
        .map(|w| &w[..w.len().min(3)])
        .collect::<Vec<_>>()
        .join("-")
}
