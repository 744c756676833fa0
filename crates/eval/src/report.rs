//! The benchmark report: one serde structure ([`Report`]) written three ways —
//! `report.json` (everything, including every query's metrics and top hits), `report.md`
//! (the tables a person reads, linking the plots) and SVG plots ([`crate::plots`]).
//!
//! Groups: every protocol has one [`MethodResult`] per method (SI-HKS, and the plain-HKS
//! baseline on the same shapes and eigenpairs), each with its overall [`Summary`] and the
//! same summary per class, per variant kind and per (kind, strength).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::metrics::{recall_levels, QueryMetrics, Summary};
use crate::plots::{self, Curve, Figure, Panel};

/// Everything a benchmark run produced.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Report {
    /// The command line that produced it (to rerun).
    pub command: String,
    /// The collection evaluated (as given on the command line).
    pub collection: String,
    /// Shapes per class in the collection.
    pub classes: BTreeMap<String, usize>,
    /// Files the collection had but the run could not use, with the reason.
    pub skipped: Vec<(String, String)>,
    /// Settings (descriptor, vocabulary, variants, seed) as JSON.
    pub settings: serde_json::Value,
    /// One entry per protocol run.
    pub protocols: Vec<ProtocolReport>,
    /// Wall time per stage, in run order.
    pub timings: Vec<StageTime>,
    /// Things a reader should know (warnings, out-of-window shapes, undefined queries).
    pub notes: Vec<String>,
}

/// Wall-clock time of one stage of a run.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StageTime {
    /// Stage name ("load", "eigenpairs", "vocabulary SI-HKS", ...).
    pub stage: String,
    /// Seconds of wall time.
    pub seconds: f64,
    /// Items the stage processed (meshes, queries...).
    pub items: usize,
}

/// The results of one protocol.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ProtocolReport {
    /// Short id used in file names ("loo", "variants").
    pub id: String,
    /// Heading.
    pub title: String,
    /// What is queried against what, and what is excluded.
    pub description: String,
    /// Shapes in the database.
    pub database: usize,
    /// One per method, the first being heatseek's own (SI-HKS).
    pub methods: Vec<MethodResult>,
}

/// One method's metrics under one protocol.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct MethodResult {
    /// "SI-HKS" or "HKS".
    pub method: String,
    /// Over all queries with defined metrics.
    pub overall: Option<Summary>,
    /// Queries whose class has no other member among the candidates (K = 0): left out.
    pub undefined: usize,
    /// Per query class.
    pub per_class: BTreeMap<String, Summary>,
    /// Per variant kind (protocol 2).
    pub per_kind: BTreeMap<String, Summary>,
    /// Per variant kind, then strength (protocol 2).
    pub per_kind_strength: BTreeMap<String, BTreeMap<u32, Summary>>,
    /// Every query.
    pub queries: Vec<QueryRecord>,
}

/// One query's result.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct QueryRecord {
    /// Path of the query shape (relative to the collection or the variants folder).
    pub path: String,
    /// Its class.
    pub class: String,
    /// Variant kind, for protocol 2.
    pub kind: Option<String>,
    /// Variant strength, for protocol 2.
    pub strength: Option<u32>,
    /// Metrics; `None` when undefined (K = 0).
    pub metrics: Option<QueryMetrics>,
    /// The first few hits: (path, class, distance).
    pub top: Vec<(String, String, f32)>,
}

impl MethodResult {
    /// Groups `queries` into the overall, per-class, per-kind and per-(kind, strength)
    /// summaries.
    pub fn from_queries(method: &str, queries: Vec<QueryRecord>) -> MethodResult {
        let defined: Vec<&QueryRecord> = queries.iter().filter(|q| q.metrics.is_some()).collect();
        let overall = Summary::of(defined.iter().filter_map(|q| q.metrics.as_ref()));
        let mut by_class: BTreeMap<String, Vec<&QueryMetrics>> = BTreeMap::new();
        let mut by_kind: BTreeMap<String, Vec<&QueryMetrics>> = BTreeMap::new();
        let mut by_ks: BTreeMap<String, BTreeMap<u32, Vec<&QueryMetrics>>> = BTreeMap::new();
        for q in &defined {
            let qm = q.metrics.as_ref().expect("filtered");
            by_class.entry(q.class.clone()).or_default().push(qm);
            if let Some(kind) = &q.kind {
                by_kind.entry(kind.clone()).or_default().push(qm);
                if let Some(s) = q.strength {
                    by_ks
                        .entry(kind.clone())
                        .or_default()
                        .entry(s)
                        .or_default()
                        .push(qm);
                }
            }
        }
        let summarise = |v: Vec<&QueryMetrics>| Summary::of(v).expect("non-empty group");
        MethodResult {
            method: method.to_string(),
            overall,
            undefined: queries.len() - defined.len(),
            per_class: by_class
                .into_iter()
                .map(|(k, v)| (k, summarise(v)))
                .collect(),
            per_kind: by_kind
                .into_iter()
                .map(|(k, v)| (k, summarise(v)))
                .collect(),
            per_kind_strength: by_ks
                .into_iter()
                .map(|(k, m)| (k, m.into_iter().map(|(s, v)| (s, summarise(v))).collect()))
                .collect(),
            queries,
        }
    }
}

/// Why a report could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// Creating or writing a file failed.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// A plot failed.
    #[error(transparent)]
    Plot(#[from] plots::PlotError),
    /// JSON serialisation failed.
    #[error("cannot serialise the report: {0}")]
    Json(#[from] serde_json::Error),
}

/// The files a written report consists of.
#[derive(Clone, Debug, Serialize)]
pub struct ReportFiles {
    /// report.md
    pub markdown: PathBuf,
    /// report.json
    pub json: PathBuf,
    /// The SVG plots.
    pub plots: Vec<PathBuf>,
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> ReportError + '_ {
    move |source| ReportError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Writes `report.md`, `report.json` and the SVG plots into `dir` (created if missing).
pub fn write(dir: &Path, report: &Report) -> Result<ReportFiles, ReportError> {
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let plots = write_plots(dir, report)?;
    let json = dir.join("report.json");
    let text = serde_json::to_string_pretty(report)?;
    std::fs::write(&json, text).map_err(io_err(&json))?;
    let markdown = dir.join("report.md");
    let names: Vec<String> = plots
        .iter()
        .map(|p| {
            p.file_name()
                .unwrap_or_default()
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    std::fs::write(&markdown, render_markdown(report, &names)).map_err(io_err(&markdown))?;
    Ok(ReportFiles {
        markdown,
        json,
        plots,
    })
}

fn pr_points(s: &Summary) -> Vec<(f64, f64)> {
    recall_levels()
        .into_iter()
        .zip(s.precision_at_recall.iter().copied())
        .collect()
}

/// File name of a protocol's P/R figure.
pub fn pr_file(protocol: &str) -> String {
    format!("pr_{protocol}.svg")
}

/// File name of a protocol's mAP-against-strength figure.
pub fn strength_file(protocol: &str) -> String {
    format!("map_vs_strength_{protocol}.svg")
}

fn write_plots(dir: &Path, report: &Report) -> Result<Vec<PathBuf>, ReportError> {
    let mut out = Vec::new();
    for p in &report.protocols {
        // P/R: one panel for all queries, then one per variant kind; a curve per method.
        let mut panels = vec![Panel {
            title: "all queries".into(),
            curves: p
                .methods
                .iter()
                .filter_map(|m| {
                    m.overall.as_ref().map(|s| Curve {
                        label: m.method.clone(),
                        points: pr_points(s),
                    })
                })
                .collect(),
        }];
        let kinds: Vec<&String> = p
            .methods
            .first()
            .map(|m| m.per_kind.keys().collect())
            .unwrap_or_default();
        for kind in &kinds {
            panels.push(Panel {
                title: kind.to_string(),
                curves: p
                    .methods
                    .iter()
                    .filter_map(|m| {
                        m.per_kind.get(*kind).map(|s| Curve {
                            label: m.method.clone(),
                            points: pr_points(s),
                        })
                    })
                    .collect(),
            });
        }
        let path = dir.join(pr_file(&p.id));
        plots::draw(
            &path,
            &Figure {
                title: format!("{}: precision against recall", p.title),
                x_label: "recall".into(),
                y_label: "precision".into(),
                x_range: (0.0, 1.0),
                y_range: (0.0, 1.02),
                integer_x: false,
                columns: 4,
                panels,
            },
        )?;
        out.push(path);

        // mAP against strength: a panel for all kinds, then one per kind; a curve per method.
        let strengths: Vec<u32> = p
            .methods
            .iter()
            .flat_map(|m| m.per_kind_strength.values().flat_map(|s| s.keys().copied()))
            .collect();
        if let (Some(&lo), Some(&hi)) = (strengths.iter().min(), strengths.iter().max()) {
            let mut panels = vec![Panel {
                title: "all kinds".into(),
                curves: p
                    .methods
                    .iter()
                    .map(|m| Curve {
                        label: m.method.clone(),
                        points: map_by_strength(m),
                    })
                    .collect(),
            }];
            for kind in &kinds {
                panels.push(Panel {
                    title: kind.to_string(),
                    curves: p
                        .methods
                        .iter()
                        .filter_map(|m| {
                            m.per_kind_strength.get(*kind).map(|by| Curve {
                                label: m.method.clone(),
                                points: by.iter().map(|(&s, v)| (s as f64, v.map)).collect(),
                            })
                        })
                        .collect(),
                });
            }
            let path = dir.join(strength_file(&p.id));
            let pad = if hi > lo { 0.2 } else { 1.0 };
            plots::draw(
                &path,
                &Figure {
                    title: format!("{}: mAP against strength", p.title),
                    x_label: "strength".into(),
                    y_label: "mAP".into(),
                    x_range: (lo as f64 - pad, hi as f64 + pad),
                    y_range: (0.0, 1.02),
                    integer_x: true,
                    columns: 4,
                    panels,
                },
            )?;
            out.push(path);
        }
    }
    Ok(out)
}

/// mAP over all kinds at each strength (query-weighted), for the "all kinds" panel.
fn map_by_strength(m: &MethodResult) -> Vec<(f64, f64)> {
    let mut acc: BTreeMap<u32, (f64, usize)> = BTreeMap::new();
    for by in m.per_kind_strength.values() {
        for (&s, v) in by {
            let e = acc.entry(s).or_default();
            e.0 += v.map * v.queries as f64;
            e.1 += v.queries;
        }
    }
    acc.into_iter()
        .map(|(s, (sum, n))| (s as f64, sum / n as f64))
        .collect()
}

fn f3(x: f64) -> String {
    format!("{x:.3}")
}

/// The cell "a / b" comparing the methods, or "–" where a method has no value.
fn pair(vals: &[Option<f64>]) -> String {
    vals.iter()
        .map(|v| v.map(f3).unwrap_or_else(|| "–".into()))
        .collect::<Vec<_>>()
        .join(" / ")
}

/// The Markdown text of `report`; `plots` are the figure file names to link.
pub fn render_markdown(report: &Report, plots: &[String]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# heatseek retrieval report\n");
    let _ = writeln!(s, "- collection: `{}`", report.collection);
    let _ = writeln!(s, "- command: `{}`", report.command);
    let total: usize = report.classes.values().sum();
    let _ = writeln!(
        s,
        "- shapes: {total} in {} classes ({})",
        report.classes.len(),
        report
            .classes
            .iter()
            .map(|(c, n)| format!("{c} {n}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if !report.skipped.is_empty() {
        let _ = writeln!(s, "- skipped files: {}", report.skipped.len());
        for (p, r) in &report.skipped {
            let _ = writeln!(s, "  - `{p}`: {r}");
        }
    }
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "Metrics as in the Princeton Shape Benchmark / SHREC: the query is never in its own \
         ranked list; K = the number of shapes of the query's class among the candidates \
         (class size − 1 for leave-one-out). NN = top hit relevant; FT/ST = relevant in the \
         top K / 2K, over K; E = E-measure over the first 32; DCG normalised by the ideal \
         list's; mAP = mean average precision. E looks at the first 32 hits only, so when K is \
         much larger than 32 (protocol 2) it is bounded by 64/(32 + K). Cells \"a / b\" \
         compare methods in the order given in each table's header.\n"
    );

    // Overview.
    let _ = writeln!(s, "## Summary\n");
    let _ = writeln!(
        s,
        "| protocol | method | queries | mAP | NN | FT | ST | E | DCG |\n|---|---|---:|---:|---:|---:|---:|---:|---:|"
    );
    for p in &report.protocols {
        for m in &p.methods {
            match &m.overall {
                Some(o) => {
                    let _ = writeln!(
                        s,
                        "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                        p.title,
                        m.method,
                        o.queries,
                        f3(o.map),
                        f3(o.nn),
                        f3(o.ft),
                        f3(o.st),
                        f3(o.e_measure),
                        f3(o.dcg)
                    );
                }
                None => {
                    let _ = writeln!(
                        s,
                        "| {} | {} | 0 | – | – | – | – | – | – |",
                        p.title, m.method
                    );
                }
            }
        }
    }
    let _ = writeln!(s);

    for p in &report.protocols {
        let methods: Vec<&str> = p.methods.iter().map(|m| m.method.as_str()).collect();
        let header = methods.join(" / ");
        let _ = writeln!(s, "## {}\n\n{}\n", p.title, p.description);
        let _ = writeln!(s, "Database: {} shapes.\n", p.database);
        for m in &p.methods {
            if m.undefined > 0 {
                let _ = writeln!(
                    s,
                    "{}: {} queries have no other member of their class among the candidates (K = 0) and are left out.\n",
                    m.method, m.undefined
                );
            }
        }
        let pr = pr_file(&p.id);
        if plots.contains(&pr) {
            let _ = writeln!(s, "![P/R curves]({pr})\n");
        }
        let st = strength_file(&p.id);
        if plots.contains(&st) {
            let _ = writeln!(s, "![mAP against strength]({st})\n");
        }

        let table = |s: &mut String,
                     title: &str,
                     keys: Vec<String>,
                     get: &dyn Fn(&MethodResult, &str) -> Option<Summary>| {
            let _ = writeln!(s, "### {title}\n");
            let _ = writeln!(
                s,
                "| {title} | queries | mAP ({header}) | NN | FT | ST | E | DCG |\n|---|---:|---:|---:|---:|---:|---:|---:|"
            );
            for k in keys {
                let sums: Vec<Option<Summary>> = p.methods.iter().map(|m| get(m, &k)).collect();
                let col = |f: &dyn Fn(&Summary) -> f64| {
                    pair(&sums.iter().map(|o| o.as_ref().map(f)).collect::<Vec<_>>())
                };
                let queries = sums.iter().flatten().map(|x| x.queries).max().unwrap_or(0);
                let _ = writeln!(
                    s,
                    "| {k} | {queries} | {} | {} | {} | {} | {} | {} |",
                    col(&|x| x.map),
                    col(&|x| x.nn),
                    col(&|x| x.ft),
                    col(&|x| x.st),
                    col(&|x| x.e_measure),
                    col(&|x| x.dcg),
                );
            }
            let _ = writeln!(s);
        };

        let mut kinds: Vec<String> = p
            .methods
            .iter()
            .flat_map(|m| m.per_kind.keys().cloned())
            .collect();
        kinds.sort();
        kinds.dedup();
        if !kinds.is_empty() {
            table(&mut s, "variant kind", kinds.clone(), &|m, k| {
                m.per_kind.get(k).cloned()
            });
            // mAP per kind and strength.
            let mut strengths: Vec<u32> = p
                .methods
                .iter()
                .flat_map(|m| m.per_kind_strength.values().flat_map(|v| v.keys().copied()))
                .collect();
            strengths.sort();
            strengths.dedup();
            let _ = writeln!(s, "### mAP by kind and strength ({header})\n");
            let _ = write!(s, "| kind |");
            for st in &strengths {
                let _ = write!(s, " {st} |");
            }
            let _ = write!(s, "\n|---|");
            for _ in &strengths {
                let _ = write!(s, "---:|");
            }
            let _ = writeln!(s);
            for k in &kinds {
                let _ = write!(s, "| {k} |");
                for st in &strengths {
                    let vals: Vec<Option<f64>> = p
                        .methods
                        .iter()
                        .map(|m| {
                            m.per_kind_strength
                                .get(k)
                                .and_then(|v| v.get(st))
                                .map(|x| x.map)
                        })
                        .collect();
                    let _ = write!(s, " {} |", pair(&vals));
                }
                let _ = writeln!(s);
            }
            let _ = writeln!(s);
            // What the strengths mean, for the scale kinds (whose range is the point).
            for k in &kinds {
                let Some(kind) = crate::variants::Kind::parse(k) else {
                    continue;
                };
                if !matches!(
                    kind,
                    crate::variants::Kind::Scale | crate::variants::Kind::ScaleDown
                ) {
                    continue;
                }
                let meaning: Vec<String> = strengths
                    .iter()
                    .filter(|&&st| (1..=5).contains(&st))
                    .map(|&st| format!("{st} = {}", kind.describe(st as u8)))
                    .collect();
                let _ = writeln!(s, "{k}: {}  ", meaning.join(", "));
            }
            let _ = writeln!(s);
        }
        let mut classes: Vec<String> = p
            .methods
            .iter()
            .flat_map(|m| m.per_class.keys().cloned())
            .collect();
        classes.sort();
        classes.dedup();
        table(&mut s, "class", classes, &|m, k| {
            m.per_class.get(k).cloned()
        });
    }

    let _ = writeln!(s, "## Time per stage\n");
    let _ = writeln!(s, "| stage | items | seconds |\n|---|---:|---:|");
    for t in &report.timings {
        let items = if t.items > 0 {
            t.items.to_string()
        } else {
            String::new()
        };
        let _ = writeln!(s, "| {} | {items} | {:.2} |", t.stage, t.seconds);
    }
    let _ = writeln!(
        s,
        "\nStages run one after another (wall time); \"of which\" rows sum per-mesh times over \
         the worker threads (thread-seconds), so they can exceed the wall time of their stage; \
         on a loaded machine they include time the threads waited for a core.\n"
    );

    if !report.notes.is_empty() {
        let _ = writeln!(s, "## Notes\n");
        for n in &report.notes {
            let _ = writeln!(s, "- {n}");
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(
        s,
        "## Settings\n\n```json\n{}\n```",
        serde_json::to_string_pretty(&report.settings).unwrap_or_default()
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::query_metrics;

    fn record(
        class: &str,
        kind: Option<&str>,
        strength: Option<u32>,
        ranked: &[bool],
        k: usize,
    ) -> QueryRecord {
        QueryRecord {
            path: format!("{class}/x.obj"),
            class: class.into(),
            kind: kind.map(Into::into),
            strength,
            metrics: query_metrics(ranked, k).ok(),
            top: vec![],
        }
    }

    fn sample() -> Report {
        let t = true;
        let f = false;
        let si = MethodResult::from_queries(
            "SI-HKS",
            vec![
                record("cat", Some("scale"), Some(1), &[t, t, f], 2),
                record("cat", Some("scale"), Some(2), &[t, f, t], 2),
                record("dog", Some("noise"), Some(1), &[f, t, f], 1),
                record("dog", Some("noise"), Some(2), &[f, f, f], 0),
            ],
        );
        let hks = MethodResult::from_queries(
            "HKS",
            vec![
                record("cat", Some("scale"), Some(1), &[f, t, t], 2),
                record("cat", Some("scale"), Some(2), &[f, f, t], 2),
                record("dog", Some("noise"), Some(1), &[t, f, f], 1),
            ],
        );
        Report {
            command: "heatseek eval x --out y".into(),
            collection: "x".into(),
            classes: [("cat".to_string(), 3), ("dog".to_string(), 2)].into(),
            skipped: vec![],
            settings: serde_json::json!({"seed": 1}),
            protocols: vec![ProtocolReport {
                id: "variants".into(),
                title: "Protocol 2: variants".into(),
                description: "d".into(),
                database: 5,
                methods: vec![si, hks],
            }],
            timings: vec![StageTime {
                stage: "eigenpairs".into(),
                seconds: 1.5,
                items: 5,
            }],
            notes: vec![],
        }
    }

    #[test]
    fn groups_by_class_kind_and_strength() {
        let r = sample();
        let si = &r.protocols[0].methods[0];
        assert_eq!(si.undefined, 1);
        let o = si.overall.as_ref().unwrap();
        assert_eq!(o.queries, 3);
        // APs: [t,t,f] K2 -> 1; [t,f,t] K2 -> (1 + 2/3)/2; [f,t,f] K1 -> 1/2.
        let want = (1.0 + (1.0 + 2.0 / 3.0) / 2.0 + 0.5) / 3.0;
        assert!((o.map - want).abs() < 1e-12);
        assert_eq!(si.per_class["cat"].queries, 2);
        assert_eq!(si.per_kind["noise"].queries, 1);
        assert!((si.per_kind_strength["scale"][&2].map - (1.0 + 2.0 / 3.0) / 2.0).abs() < 1e-12);
        assert!(!si.per_kind_strength["noise"].contains_key(&2)); // only the undefined query
    }

    #[test]
    fn writes_markdown_json_and_plots() {
        let dir = tempfile::tempdir().unwrap();
        let files = write(dir.path(), &sample()).unwrap();
        let md = std::fs::read_to_string(&files.markdown).unwrap();
        for want in [
            "## Summary",
            "| Protocol 2: variants | SI-HKS | 3 |",
            "mAP by kind and strength (SI-HKS / HKS)",
            "![P/R curves](pr_variants.svg)",
            "![mAP against strength](map_vs_strength_variants.svg)",
            "| eigenpairs | 5 | 1.50 |",
            "left out",
        ] {
            assert!(md.contains(want), "report.md lacks {want:?}:\n{md}");
        }
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&files.json).unwrap()).unwrap();
        assert_eq!(json["protocols"][0]["methods"][1]["method"], "HKS");
        assert_eq!(files.plots.len(), 2);
        for p in &files.plots {
            assert!(std::fs::read_to_string(p).unwrap().contains("<svg"));
        }
    }
}
