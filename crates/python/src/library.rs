//! `Library`: build, open, query and change a library file — heatseek-ingest,
//! heatseek-index (the writer lock) and heatseek-query, called as `heatseek index / add /
//! remove / query / info` call them.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, RwLock};
use std::time::Duration;

use heatseek_index::lock::{LibraryWriter, LockError, Wait};
use heatseek_index::{Distance, Index, IndexParams};
use heatseek_ingest::{
    add_files, default_cache_dir, file_entries, ingest_dir, remove_paths, IngestError,
    IngestOptions,
};
use heatseek_query::{QueryError, QueryResult, Searcher};
use numpy::PyReadonlyArray2;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use crate::spectra::window_of;
use crate::{err, mesh_from_arrays, LibraryError, MeshError, SpectralError, ARRAYS};

/// A serialisable value as the Python object `json.loads` makes of it.
pub(crate) fn to_py<'py>(
    py: Python<'py>,
    v: &impl serde::Serialize,
) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(v).map_err(err::<PyRuntimeError>)?;
    py.import("json")?.call_method1("loads", (text,))
}

/// Runs `f` on its own thread with the GIL released, checking for signals (Ctrl-C) every
/// 50 ms on the calling thread; on one, sets `cancel` (ingest stops between shapes), waits
/// for `f` to return and raises the signal's exception (KeyboardInterrupt).
pub(crate) fn interruptible<T: Send>(
    py: Python<'_>,
    cancel: &AtomicBool,
    f: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    py.detach(|| {
        std::thread::scope(|s| {
            let (tx, rx) = mpsc::channel();
            s.spawn(move || {
                let _ = tx.send(f());
            });
            let mut interrupted: Option<PyErr> = None;
            loop {
                match rx.recv_timeout(Duration::from_millis(50)) {
                    Ok(v) => {
                        return match interrupted {
                            Some(e) => Err(e),
                            None => Ok(v),
                        }
                    }
                    Err(mpsc::RecvTimeoutError::Timeout) => {
                        if interrupted.is_none() {
                            if let Err(e) = Python::attach(|py| py.check_signals()) {
                                cancel.store(true, Ordering::Relaxed);
                                interrupted = Some(e);
                            }
                        }
                    }
                    Err(mpsc::RecvTimeoutError::Disconnected) => {
                        return Err(interrupted.unwrap_or_else(|| {
                            err::<PyRuntimeError>("internal error: the worker thread panicked")
                        }))
                    }
                }
            }
        })
    })
}

fn lock_err(e: LockError) -> PyErr {
    match e {
        LockError::Held { .. } | LockError::Changed { .. } => {
            err::<crate::LockError>(format!("{e}"))
        }
        e => err::<LibraryError>(e),
    }
}

fn ingest_err(e: IngestError) -> PyErr {
    err::<LibraryError>(e)
}

fn query_err(e: QueryError) -> PyErr {
    match e {
        QueryError::Mesh(m) => err::<MeshError>(m),
        QueryError::Index(heatseek_index::IndexError::Descriptor(d)) => err::<SpectralError>(d),
        e => err::<LibraryError>(e),
    }
}

fn wait_mode(block: bool) -> Wait<'static> {
    if block {
        Wait::printing()
    } else {
        Wait::Fail
    }
}

/// A library file opened for queries: an immutable snapshot (`heatseek_query::Searcher`),
/// replaced by a new one after `add` and `remove`. Safe to query from several threads.
#[pyclass(module = "heatseek", frozen)]
pub struct Library {
    path: PathBuf,
    searcher: RwLock<Arc<Searcher>>,
}

impl Library {
    fn snapshot(&self) -> Arc<Searcher> {
        match self.searcher.read() {
            Ok(g) => g.clone(),
            Err(p) => p.into_inner().clone(),
        }
    }

    fn replace(&self, s: Searcher) {
        let mut g = match self.searcher.write() {
            Ok(g) => g,
            Err(p) => p.into_inner(),
        };
        *g = Arc::new(s);
    }

    fn from_index(path: PathBuf, index: Index) -> PyResult<Library> {
        let s = Searcher::new(index).map_err(query_err)?;
        Ok(Library {
            path,
            searcher: RwLock::new(Arc::new(s)),
        })
    }
}

/// (shape_id, path, class, distance, rank) per hit, warnings, notes, rescaled_by.
type Answer = (
    Vec<(u32, String, String, f32, usize)>,
    Vec<String>,
    Vec<String>,
    i32,
);

fn answer(r: QueryResult) -> Answer {
    let hits = r
        .hits
        .into_iter()
        .map(|h| (h.shape_id, h.path, h.class, h.distance, h.rank))
        .collect();
    (hits, r.warnings, r.notes, r.rescaled_by)
}

#[pymethods]
impl Library {
    /// Opens a library file written by `heatseek index` or `Library.build`.
    #[staticmethod]
    fn open(py: Python<'_>, path: PathBuf) -> PyResult<Library> {
        let s = py.detach(|| Searcher::open(&path)).map_err(|e| {
            err::<LibraryError>(format!("cannot open library {}: {e}", path.display()))
        })?;
        Ok(Library {
            path,
            searcher: RwLock::new(Arc::new(s)),
        })
    }

    /// Builds a library as `heatseek index DIR -o OUT` does (or from files, as `add`
    /// names them); returns (Library, summary dict).
    #[staticmethod]
    #[pyo3(signature = (out, folder=None, files=None, root=None, class_=None, jobs=0, progress=true,
        labels=None, cache=None, no_cache=false, tau=None, absolute_time=false, vocab=None, k=None,
        bins=None, seed=None, sample_cap=None, distance=None, wait=true))]
    #[allow(clippy::too_many_arguments)]
    fn build<'py>(
        py: Python<'py>,
        out: PathBuf,
        folder: Option<PathBuf>,
        files: Option<Vec<PathBuf>>,
        root: Option<PathBuf>,
        class_: Option<String>,
        jobs: usize,
        progress: bool,
        labels: Option<PathBuf>,
        cache: Option<PathBuf>,
        no_cache: bool,
        tau: Option<(f64, f64, f64)>,
        absolute_time: bool,
        vocab: Option<usize>,
        k: Option<usize>,
        bins: Option<usize>,
        seed: Option<u64>,
        sample_cap: Option<usize>,
        distance: Option<String>,
        wait: bool,
    ) -> PyResult<(Library, Bound<'py, PyAny>)> {
        let mut params = if absolute_time {
            IndexParams::absolute_time()
        } else {
            IndexParams::default()
        };
        let bad = |m: &str| Err(err::<PyValueError>(m));
        if let Some(v) = vocab {
            if v < 1 {
                return bad("vocab must be at least 1");
            }
            params.vocab_size = v;
        }
        if let Some(k) = k {
            if k < 2 {
                return bad("k must be at least 2");
            }
            params.descriptor.spectrum.k = k;
        }
        if let Some(b) = bins {
            if b < 1 {
                return bad("bins must be at least 1");
            }
            params.descriptor.sihks.bins = b;
        }
        if let Some(s) = seed {
            params.seed = s;
        }
        if let Some(c) = sample_cap {
            params.sample_cap = c;
        }
        if let Some(d) = distance {
            params.distance = Distance::parse(&d).ok_or_else(|| {
                err::<PyValueError>(format!("unknown distance {d:?} (hellinger, l1, l2, tfidf)"))
            })?;
        }
        let tau = match tau {
            Some(t) => {
                let w = window_of(t)?;
                if w.len() < 8 {
                    return bad("tau window too short (need at least 8 samples)");
                }
                Some(w)
            }
            None => None,
        };
        let entries = match (&folder, &files) {
            (Some(d), None) => {
                if !d.is_dir() {
                    return Err(err::<LibraryError>(format!(
                        "{}: not a folder",
                        d.display()
                    )));
                }
                None
            }
            (None, Some(f)) => {
                if labels.is_some() {
                    return bad("labels apply to a folder; give class_ for files");
                }
                Some(file_entries(f, root.as_deref(), class_.as_deref()))
            }
            _ => return bad("give a folder or a list of files"),
        };
        let cancel = Arc::new(AtomicBool::new(false));
        let opts = IngestOptions {
            params,
            tau,
            jobs,
            cache_dir: if no_cache {
                None
            } else {
                Some(cache.unwrap_or_else(|| default_cache_dir(&out)))
            },
            labels,
            quiet: !progress,
            progress,
            cancel: Some(cancel.clone()),
        };
        let out2 = out.clone();
        let res = interruptible(py, &cancel, move || -> Result<_, PyErr> {
            // Locked before the work, as `heatseek index`.
            let writer = LibraryWriter::create(&out2, wait_mode(wait)).map_err(lock_err)?;
            let (index, summary) = match (&folder, entries) {
                (Some(d), _) => ingest_dir(d, &opts),
                (None, Some(e)) => heatseek_ingest::ingest_files(&e, &opts),
                (None, None) => unreachable!("checked above"),
            }
            .map_err(ingest_err)?;
            writer.commit(&index).map_err(lock_err)?;
            Ok((index, summary))
        })??;
        let (index, summary) = res;
        let summary = to_py(py, &summary)?;
        Ok((Library::from_index(out, index)?, summary))
    }

    /// The library file.
    #[getter]
    fn path(&self) -> PathBuf {
        self.path.clone()
    }

    fn __len__(&self) -> usize {
        self.snapshot().index().shapes.len()
    }

    fn __repr__(&self) -> String {
        let s = self.snapshot();
        format!(
            "<heatseek.Library {}: {} shapes in {} classes>",
            self.path.display(),
            s.index().shapes.len(),
            s.index().class_counts().len()
        )
    }

    /// Ranks the library for a mesh given as arrays (repaired as a file would be).
    #[pyo3(signature = (v, f, k=10))]
    fn query(
        &self,
        py: Python<'_>,
        v: PyReadonlyArray2<'_, f64>,
        f: PyReadonlyArray2<'_, i64>,
        k: usize,
    ) -> PyResult<Answer> {
        let mesh = mesh_from_arrays(&v, &f)?;
        let s = self.snapshot();
        let r = py
            .detach(|| {
                let (mesh, _) = heatseek_mesh::clean(mesh).map_err(|e| e.with_path(ARRAYS))?;
                s.search(&mesh, k)
            })
            .map_err(query_err)?;
        Ok(answer(r))
    }

    /// Loads a mesh file and ranks the library for it.
    #[pyo3(signature = (path, k=10))]
    fn query_file(&self, py: Python<'_>, path: PathBuf, k: usize) -> PyResult<Answer> {
        let s = self.snapshot();
        let r = py.detach(|| s.search_file(&path, k)).map_err(query_err)?;
        Ok(answer(r))
    }

    /// Adds (or replaces) files as `heatseek add` does; returns the summary dict.
    #[pyo3(signature = (files, root=None, class_=None, jobs=0, progress=true, cache=None, wait=true))]
    #[allow(clippy::too_many_arguments)]
    fn add<'py>(
        &self,
        py: Python<'py>,
        files: Vec<PathBuf>,
        root: Option<PathBuf>,
        class_: Option<String>,
        jobs: usize,
        progress: bool,
        cache: Option<PathBuf>,
        wait: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let entries = file_entries(&files, root.as_deref(), class_.as_deref());
        let cancel = Arc::new(AtomicBool::new(false));
        let path = self.path.clone();
        let cache = cache.unwrap_or_else(|| default_cache_dir(&path));
        let (index, summary) = interruptible(py, &cancel, || -> Result<_, PyErr> {
            let (writer, mut index) =
                LibraryWriter::open(&path, wait_mode(wait)).map_err(lock_err)?;
            let opts = IngestOptions {
                params: index.params.clone(),
                jobs,
                cache_dir: Some(cache),
                quiet: !progress,
                progress,
                cancel: Some(cancel.clone()),
                ..Default::default()
            };
            let summary = add_files(&mut index, &entries, &opts).map_err(ingest_err)?;
            if summary.indexed > 0 || !summary.skipped.is_empty() {
                writer.commit(&index).map_err(lock_err)?;
            }
            Ok((index, summary))
        })??;
        self.replace(Searcher::new(index).map_err(query_err)?);
        to_py(py, &summary)
    }

    /// Removes shapes by stored path; returns the paths that matched nothing.
    #[pyo3(signature = (paths, wait=true))]
    fn remove(&self, py: Python<'_>, paths: Vec<String>, wait: bool) -> PyResult<Vec<String>> {
        let path = self.path.clone();
        let (index, missing) = py
            .detach(|| -> Result<_, LockError> {
                let (writer, mut index) = LibraryWriter::open(&path, wait_mode(wait))?;
                let missing = remove_paths(&mut index, &paths);
                writer.commit(&index)?;
                Ok((index, missing))
            })
            .map_err(lock_err)?;
        self.replace(Searcher::new(index).map_err(query_err)?);
        Ok(missing)
    }

    /// What `heatseek info --json [--shapes]` prints, as a dict.
    #[pyo3(signature = (shapes=false))]
    fn info<'py>(&self, py: Python<'py>, shapes: bool) -> PyResult<Bound<'py, PyAny>> {
        let s = self.snapshot();
        to_py(
            py,
            &heatseek_query::report::library_json(
                &self.path.display().to_string(),
                s.index(),
                shapes,
            ),
        )
    }
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Library>()?;
    Ok(())
}
