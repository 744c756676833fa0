//! heatseek-serve: `heatseek serve`, an HTTP front end over the same library calls as the
//! CLI's `query` and `info` (`heatseek_query::Searcher::search_bytes`,
//! `heatseek_query::report`), and the search page.
//!
//! * [`App`] holds the [`library::Library`] (immutable snapshots, swapped atomically on
//!   reload), two bounded [`compute::Pool`]s (queries; meshes and thumbnails), the
//!   [`metrics::Metrics`] and the configuration. [`router`] maps routes to handlers:
//!   `POST /api/query`, `POST /api/preview`, `GET /api/library`, `/api/shapes`,
//!   `/api/shapes/{id}`, `/api/shapes/{id}/mesh`, `/api/shapes/{id}/thumbnail.png`,
//!   `/healthz`, `/metrics` and the page (`/`, assets embedded with `include_str!`).
//! * [`start`] runs a server on a thread (tests, benchmarks); [`run`] is `heatseek serve`:
//!   binds, reloads on change or SIGHUP, shuts down gracefully on SIGTERM or Ctrl-C.
//! * [`thumbs`] is the software rasteriser; [`client`] a tiny blocking HTTP client for
//!   tests and benchmarks.
//!
//! Nothing a client sends becomes a path: shapes are named by numeric id, looked up in
//! the snapshot, and their files are the library's own relative paths under `--meshes`.

pub mod client;
pub mod compute;
pub mod library;
pub mod metrics;
pub mod thumbs;

mod api;
mod page;

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

pub use api::router;
use compute::Pool;
use library::{Library, Reload};
use metrics::Metrics;

/// How to serve.
#[derive(Clone, Debug)]
pub struct Config {
    /// The library file written by `heatseek index`.
    pub library: PathBuf,
    /// The collection folder the library's shape paths are relative to (the folder given
    /// to `heatseek index`); default: the library file's folder.
    pub meshes: Option<PathBuf>,
    /// Where to listen (default 127.0.0.1:7878: loopback only).
    pub addr: SocketAddr,
    /// Queries computed at once (default: the number of cores).
    pub workers: usize,
    /// Queries waiting for a worker beyond which a new one gets 503 (default 4 × workers).
    pub queue: usize,
    /// Largest upload in bytes (default 256 MiB); larger → 413.
    pub max_upload: usize,
    /// A query not answered within this (waiting + computing) gets 503.
    pub timeout: Option<Duration>,
    /// How often to look whether the library file changed (0: never; SIGHUP still works).
    pub reload_every: Duration,
    /// Thumbnail cache folder (default: LIBRARY.thumbs beside the library).
    pub thumbnails: Option<PathBuf>,
}

impl Config {
    /// The defaults for a library file.
    pub fn new(library: impl Into<PathBuf>) -> Config {
        let workers = std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(2);
        Config {
            library: library.into(),
            meshes: None,
            addr: SocketAddr::from(([127, 0, 0, 1], 7878)),
            workers,
            queue: 4 * workers,
            max_upload: 256 << 20,
            timeout: Some(Duration::from_secs(60)),
            reload_every: Duration::from_secs(1),
            thumbnails: None,
        }
    }
}

/// Why the server could not start or stopped.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The library did not open.
    #[error("cannot open library {path}: {message}")]
    Library {
        /// The file.
        path: String,
        /// What was wrong.
        message: String,
    },
    /// Binding or serving failed.
    #[error("{what}: {source}")]
    Io {
        /// What was being done.
        what: String,
        /// The error.
        source: std::io::Error,
    },
}

/// The server's state, shared by every request.
pub struct App {
    /// The configuration it was started with.
    pub config: Config,
    /// The library snapshots.
    pub library: Library,
    /// Queries.
    pub queries: Pool,
    /// Shape meshes, previews and thumbnails.
    pub assets: Pool,
    /// Counters.
    pub metrics: Metrics,
    meshes: PathBuf,
    thumbnails: PathBuf,
    shutting_down: AtomicBool,
}

impl App {
    /// Opens the library and sets up the pools.
    pub fn new(config: Config) -> Result<Arc<App>, ServeError> {
        let library = Library::open(&config.library).map_err(|e| ServeError::Library {
            path: config.library.display().to_string(),
            message: e.to_string(),
        })?;
        let meshes = config.meshes.clone().unwrap_or_else(|| {
            config
                .library
                .parent()
                .map(Path::to_path_buf)
                .unwrap_or_else(|| PathBuf::from("."))
        });
        let thumbnails = config.thumbnails.clone().unwrap_or_else(|| {
            let mut name = config
                .library
                .file_name()
                .map(|n| n.to_os_string())
                .unwrap_or_else(|| "library".into());
            name.push(".thumbs");
            config.library.with_file_name(name)
        });
        let workers = config.workers.max(1);
        Ok(Arc::new(App {
            queries: Pool::new("query", workers, config.queue),
            assets: Pool::new("assets", workers, 256),
            metrics: Metrics::default(),
            library,
            meshes,
            thumbnails,
            shutting_down: AtomicBool::new(false),
            config,
        }))
    }

    /// The folder shape paths are relative to.
    pub fn meshes(&self) -> &Path {
        &self.meshes
    }

    /// The thumbnail cache folder.
    pub fn thumbnails(&self) -> &Path {
        &self.thumbnails
    }

    /// Looks at the library file and reloads it if it changed (or always, `force`);
    /// logs and counts the outcome.
    pub fn reload(&self, force: bool) -> Reload {
        let r = self.library.reload(force);
        match &r {
            Reload::Unchanged => {}
            Reload::Swapped(g) => {
                self.metrics.reload("ok");
                let n = self.library.snapshot().searcher.index().shapes.len();
                eprintln!(
                    "reloaded {}: {n} shapes (generation {g})",
                    self.library.path().display()
                );
            }
            Reload::Refused(msg) => {
                self.metrics.reload("refused");
                eprintln!(
                    "refused the new {}, keeping generation {}: {msg}",
                    self.library.path().display(),
                    self.library.snapshot().generation
                );
            }
        }
        r
    }

    /// A warning when the first shape's file is not under the meshes folder.
    pub fn meshes_warning(&self) -> Option<String> {
        let snap = self.library.snapshot();
        let first = snap.searcher.index().shapes.first()?;
        match api::shape_file(&self.meshes, &first.path) {
            Some(p) if p.is_file() => None,
            _ => Some(format!(
                "warning: {} is not under {}: shape meshes and thumbnails will be unavailable (pass --meshes DIR, the folder given to `heatseek index`)",
                first.path,
                self.meshes.display()
            )),
        }
    }
}

async fn watch(app: Arc<App>) {
    if app.config.reload_every.is_zero() {
        return std::future::pending().await;
    }
    let mut tick = tokio::time::interval(app.config.reload_every);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tick.tick().await;
        let a = app.clone();
        let _ = tokio::task::spawn_blocking(move || a.reload(false)).await;
    }
}

#[cfg(unix)]
async fn hangups(app: Arc<App>) {
    use tokio::signal::unix::{signal, SignalKind};
    let Ok(mut hup) = signal(SignalKind::hangup()) else {
        return std::future::pending().await;
    };
    while hup.recv().await.is_some() {
        let a = app.clone();
        let _ = tokio::task::spawn_blocking(move || a.reload(true)).await;
    }
}

#[cfg(not(unix))]
async fn hangups(_app: Arc<App>) {
    std::future::pending().await
}

async fn terminate() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        match signal(SignalKind::terminate()) {
            Ok(mut term) => {
                tokio::select! {
                    _ = term.recv() => {},
                    _ = tokio::signal::ctrl_c() => {},
                }
            }
            Err(_) => {
                let _ = tokio::signal::ctrl_c().await;
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
    }
}

/// Serves `app` on `listener` until `shutdown` completes, then finishes the requests in
/// flight (new connections are refused) and returns.
pub async fn serve(
    listener: tokio::net::TcpListener,
    app: Arc<App>,
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    let watcher = tokio::spawn(watch(app.clone()));
    let hup = tokio::spawn(hangups(app.clone()));
    let a = app.clone();
    let result = axum::serve(listener, router(app.clone()))
        .with_graceful_shutdown(async move {
            shutdown.await;
            a.shutting_down.store(true, Ordering::SeqCst);
        })
        .await;
    watcher.abort();
    hup.abort();
    result
}

fn runtime(workers: usize) -> Result<tokio::runtime::Runtime, ServeError> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(workers.clamp(1, 4))
        .max_blocking_threads(2 * workers.max(1) + 8)
        .enable_all()
        .build()
        .map_err(|source| ServeError::Io {
            what: "cannot start the runtime".into(),
            source,
        })
}

async fn bind(addr: SocketAddr) -> Result<tokio::net::TcpListener, ServeError> {
    tokio::net::TcpListener::bind(addr)
        .await
        .map_err(|source| ServeError::Io {
            what: format!("cannot listen on {addr}"),
            source,
        })
}

/// `heatseek serve`: opens the library, listens, prints `listening on http://ADDR/`, and
/// serves until SIGTERM or Ctrl-C (then in-flight requests finish).
pub fn run(config: Config) -> Result<(), ServeError> {
    let app = App::new(config)?;
    let rt = runtime(app.config.workers)?;
    let result = rt.block_on(async {
        let listener = bind(app.config.addr).await?;
        let addr = listener.local_addr().map_err(|source| ServeError::Io {
            what: "no local address".into(),
            source,
        })?;
        let snap = app.library.snapshot();
        eprintln!(
            "serving {} ({} shapes) with {} worker(s), queue {}",
            app.library.path().display(),
            snap.searcher.index().shapes.len(),
            app.queries.capacity().0,
            app.queries.capacity().1
        );
        if let Some(w) = app.meshes_warning() {
            eprintln!("{w}");
        }
        println!("listening on http://{addr}/");
        use std::io::Write;
        let _ = std::io::stdout().flush();
        serve(listener, app.clone(), async {
            terminate().await;
            eprintln!("shutting down: finishing the requests in flight");
        })
        .await
        .map_err(|source| ServeError::Io {
            what: "serving".into(),
            source,
        })
    });
    rt.shutdown_timeout(Duration::from_secs(30));
    result
}

/// A server running on its own thread (tests, benchmarks).
pub struct Running {
    /// Where it listens.
    pub addr: SocketAddr,
    /// Its state.
    pub app: Arc<App>,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<std::io::Result<()>>>,
}

impl Running {
    /// Graceful shutdown (as on SIGTERM): waits until in-flight requests are answered.
    pub fn stop(mut self) -> std::io::Result<()> {
        self.stop_inner()
    }

    fn stop_inner(&mut self) -> std::io::Result<()> {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
        match self.thread.take() {
            Some(t) => t
                .join()
                .unwrap_or_else(|_| Err(std::io::Error::other("server thread panicked"))),
            None => Ok(()),
        }
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.stop_inner();
    }
}

/// Starts a server on `config.addr` (port 0: an ephemeral port) on a thread of its own.
pub fn start(config: Config) -> Result<Running, ServeError> {
    let app = App::new(config)?;
    let rt = runtime(app.config.workers)?;
    let listener = rt.block_on(bind(app.config.addr))?;
    let addr = listener.local_addr().map_err(|source| ServeError::Io {
        what: "no local address".into(),
        source,
    })?;
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    let a = app.clone();
    let thread = std::thread::spawn(move || {
        let r = rt.block_on(serve(listener, a, async {
            let _ = rx.await;
        }));
        rt.shutdown_timeout(Duration::from_secs(30));
        r
    });
    Ok(Running {
        addr,
        app,
        stop: Some(tx),
        thread: Some(thread),
    })
}
