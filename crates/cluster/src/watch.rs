//! How a run learns that another process is gone.
//!
//! timely's network threads (`timely:recv-N`, `timely:send-N`, N = the remote process)
//! panic with "timely communication error: …" when a connection breaks, and the worker
//! threads then panic on the poisoned queues. A panic hook (installed once, active only
//! while a cluster run is) turns the first such panic into a [`Lost`] record, sets the
//! run's cancel flag (ingest stops between shapes), and keeps the consequences off stderr;
//! the driver reports the one clear error. Any other panic goes to the previous hook.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Instant;

/// Another process was lost: which one (when known) and what the connection said.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Lost {
    /// The remote process, when the failing thread named it.
    pub process: Option<usize>,
    /// What broke ("reading data: socket closed", …).
    pub cause: String,
}

/// The failure state of one run, shared by its threads.
pub struct Watch {
    lost: Mutex<Option<(Lost, Instant)>>,
    /// The first local worker that ended with an error, and when.
    failed: Mutex<Option<(String, Instant)>>,
    /// Set when the run must stop (a process is lost): ingest's cancel flag.
    pub cancel: Arc<AtomicBool>,
}

impl Watch {
    pub fn new() -> Arc<Self> {
        Arc::new(Self {
            lost: Mutex::new(None),
            failed: Mutex::new(None),
            cancel: Arc::new(AtomicBool::new(false)),
        })
    }

    /// Records a lost process (the first one wins) and cancels the run.
    pub fn lose(&self, lost: Lost) {
        if let Ok(mut g) = self.lost.lock() {
            if g.is_none() {
                *g = Some((lost, Instant::now()));
            }
        }
        self.cancel.store(true, Ordering::SeqCst);
    }

    /// The lost process and since when, if any.
    pub fn lost(&self) -> Option<(Lost, Instant)> {
        self.lost.lock().ok().and_then(|g| g.clone())
    }

    /// Records that a local worker ended with `error` (the first one wins).
    pub fn fail(&self, error: String) {
        if let Ok(mut g) = self.failed.lock() {
            if g.is_none() {
                *g = Some((error, Instant::now()));
            }
        }
    }

    /// The first local worker's error and since when, if any.
    pub fn failed(&self) -> Option<(String, Instant)> {
        self.failed.lock().ok().and_then(|g| g.clone())
    }

    pub fn is_lost(&self) -> bool {
        self.cancel.load(Ordering::SeqCst)
    }
}

static ACTIVE: Mutex<Option<Arc<Watch>>> = Mutex::new(None);
static HOOK: OnceLock<()> = OnceLock::new();

/// While alive, panics of this run's threads are classified by [`Watch`].
pub struct Active;

impl Drop for Active {
    fn drop(&mut self) {
        if let Ok(mut g) = ACTIVE.lock() {
            *g = None;
        }
    }
}

/// Makes `watch` the active run's (one cluster run per process at a time).
pub fn activate(watch: &Arc<Watch>) -> Active {
    HOOK.get_or_init(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            let active = ACTIVE.lock().ok().and_then(|g| g.clone());
            let Some(watch) = active else {
                return previous(info);
            };
            let msg = info
                .payload()
                .downcast_ref::<String>()
                .map(String::as_str)
                .or_else(|| info.payload().downcast_ref::<&str>().copied())
                .unwrap_or("");
            let thread = std::thread::current();
            let name = thread.name().unwrap_or("");
            if let Some(cause) = msg.strip_prefix("timely communication error: ") {
                let process = name
                    .strip_prefix("timely:recv-")
                    .or_else(|| name.strip_prefix("timely:send-"))
                    .and_then(|n| n.parse().ok());
                watch.lose(Lost {
                    process,
                    cause: cause.to_string(),
                });
                return;
            }
            if watch.is_lost() {
                // A consequence (poisoned queues, joins of panicked threads): the lost
                // process is the error reported.
                return;
            }
            previous(info)
        }));
    });
    if let Ok(mut g) = ACTIVE.lock() {
        *g = Some(watch.clone());
    }
    Active
}
