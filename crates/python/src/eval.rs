//! `evaluate`: heatseek-eval's retrieval benchmark, called as `heatseek eval` calls it.

use std::path::PathBuf;

use heatseek_eval::runner::{self, EvalOptions, VariantMaker};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::library::to_py;
use crate::{err, EvalError};

/// evaluate(collection, out, kinds, strengths, leave_one_out, variant_sources, labels, cache,
/// seed, hks_times, eigenpairs, vocab_size, jobs, progress) -> report dict; writes
/// out/report.md, out/report.json and the SVG plots.
#[pyfunction]
#[pyo3(signature = (collection, out, kinds=None, strengths=None, leave_one_out=true,
    variant_sources=None, labels=None, cache=None, seed=1, hks_times=6, eigenpairs=None,
    vocab_size=None, jobs=0, progress=true))]
#[allow(clippy::too_many_arguments)]
fn evaluate<'py>(
    py: Python<'py>,
    collection: PathBuf,
    out: PathBuf,
    kinds: Option<Vec<String>>,
    strengths: Option<Vec<u8>>,
    leave_one_out: bool,
    variant_sources: Option<usize>,
    labels: Option<PathBuf>,
    cache: Option<PathBuf>,
    seed: u64,
    hks_times: usize,
    eigenpairs: Option<usize>,
    vocab_size: Option<usize>,
    jobs: usize,
    progress: bool,
) -> PyResult<Bound<'py, PyAny>> {
    if !collection.is_dir() {
        return Err(err::<EvalError>(format!(
            "{}: not a folder (evaluate takes a labelled collection folder)",
            collection.display()
        )));
    }
    let maker = heatseek_eval::variants::Generator::new(&collection);
    let known = maker.kinds();
    let kinds = kinds.unwrap_or_else(|| known.clone());
    if let Some(k) = kinds.iter().find(|k| !known.contains(k)) {
        return Err(err::<PyValueError>(format!(
            "unknown variant kind {k:?}; known: {}",
            known.join(", ")
        )));
    }
    let mut strengths = strengths.unwrap_or_else(|| (1..=5).collect());
    strengths.sort_unstable();
    strengths.dedup();
    if strengths.is_empty() || strengths.iter().any(|s| !(1..=5).contains(s)) {
        return Err(err::<PyValueError>(format!(
            "strengths must lie in 1..5, got {strengths:?}"
        )));
    }
    let mut opts = EvalOptions {
        kinds,
        strengths,
        leave_one_out,
        variant_sources,
        seed,
        hks_times,
        jobs,
        cache_dir: cache,
        command: format!("heatseek.evaluate({:?}, {:?})", collection, out),
        collection: collection.display().to_string(),
        ..Default::default()
    };
    if let Some(k) = eigenpairs {
        opts.params.descriptor.spectrum.k = k;
    }
    if let Some(v) = vocab_size {
        opts.params.vocab_size = v;
    }
    let report = py
        .detach(|| -> Result<_, String> {
            let shapes = runner::scan_collection_with_labels(&collection, labels.as_deref())
                .map_err(|e| format!("reading collection {}: {e}", collection.display()))?;
            if shapes.is_empty() {
                return Err(format!(
                    "no mesh files (.obj .off .ply .stl) in {}",
                    collection.display()
                ));
            }
            let t0 = std::time::Instant::now();
            // A line per 10% of each stage on stderr (no bar: stderr may be a notebook).
            let cb = |stage: &str, done: usize, total: usize| {
                if total > 0 && (done * 10 / total) != ((done.max(1) - 1) * 10 / total) {
                    eprintln!(
                        "{stage}: {done}/{total} ({:.0} s)",
                        t0.elapsed().as_secs_f64()
                    );
                }
            };
            let progress_cb: Option<runner::Progress<'_>> = if progress { Some(&cb) } else { None };
            let report = runner::run(&shapes, None, &opts, Some(&maker), progress_cb)
                .map_err(|e| e.to_string())?;
            heatseek_eval::report::write(&out, &report).map_err(|e| e.to_string())?;
            Ok(report)
        })
        .map_err(err::<EvalError>)?;
    to_py(py, &report)
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    Ok(())
}
