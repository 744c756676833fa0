//! The progress bar of a pass (on a terminal only, never with `quiet`).

use std::io::IsTerminal;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use crate::IngestOptions;

/// One pass's bar: shapes done, and the vertex rate.
pub(crate) struct Progress {
    bar: Option<indicatif::ProgressBar>,
    start: Instant,
    vertices: AtomicU64,
}

impl Progress {
    pub(crate) fn new(opts: &IngestOptions, len: usize, what: &str) -> Self {
        let show = opts.progress && !opts.quiet && std::io::stderr().is_terminal();
        let bar = show.then(|| {
            let b = indicatif::ProgressBar::new(len as u64);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{prefix} [{bar:30}] {pos}/{len} shapes  {msg}  ETA {eta}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            b.set_prefix(what.to_string());
            b
        });
        Self {
            bar,
            start: Instant::now(),
            vertices: AtomicU64::new(0),
        }
    }
    pub(crate) fn tick(&self, vertices: u64) {
        let total = self.vertices.fetch_add(vertices, Ordering::Relaxed) + vertices;
        if let Some(b) = &self.bar {
            let rate = total as f64 / self.start.elapsed().as_secs_f64().max(1e-9);
            b.set_message(format!("{rate:.0} vertices/s"));
            b.inc(1);
        }
    }
    pub(crate) fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
