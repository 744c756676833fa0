//! Counters and histograms, rendered in the Prometheus text format (version 0.0.4) by
//! hand: requests by route and status, query latency by stage, refusals, reloads.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::sync::Mutex;

use heatseek_query::QueryTimings;

/// Upper bounds (seconds) of the latency histogram buckets.
const BUCKETS: [f64; 14] = [
    0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0,
];

#[derive(Default, Clone)]
struct Histogram {
    counts: [u64; BUCKETS.len()],
    sum: f64,
    n: u64,
}

impl Histogram {
    fn observe(&mut self, v: f64) {
        if !v.is_finite() {
            return;
        }
        for (c, b) in self.counts.iter_mut().zip(BUCKETS) {
            if v <= b {
                *c += 1;
            }
        }
        self.sum += v;
        self.n += 1;
    }
}

#[derive(Default)]
struct Inner {
    requests: BTreeMap<(String, u16), u64>,
    request_seconds: BTreeMap<String, Histogram>,
    stages: BTreeMap<&'static str, Histogram>,
    refused: BTreeMap<&'static str, u64>,
    reloads: BTreeMap<&'static str, u64>,
}

/// Everything `/metrics` shows that is counted (gauges are read when rendering).
#[derive(Default)]
pub struct Metrics {
    inner: Mutex<Inner>,
}

/// Gauges read at render time.
pub struct Gauges {
    /// (pool name, running, waiting, workers, queue places).
    pub pools: Vec<(&'static str, usize, usize, usize, usize)>,
    /// Shapes in the current library.
    pub library_shapes: usize,
    /// The current snapshot's generation.
    pub library_generation: u64,
}

fn escape(s: &str) -> String {
    s.replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n")
}

impl Metrics {
    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// One answered request.
    pub fn request(&self, route: &str, status: u16, seconds: f64) {
        let mut m = self.lock();
        *m.requests.entry((route.to_string(), status)).or_default() += 1;
        m.request_seconds
            .entry(route.to_string())
            .or_default()
            .observe(seconds);
    }

    /// One answered query's stage timings.
    pub fn query(&self, t: &QueryTimings) {
        let mut m = self.lock();
        for (stage, v) in [
            ("load", t.load_s),
            ("spectrum", t.spectrum_s),
            ("sihks", t.sihks_s),
            ("bag", t.bag_s),
            ("search", t.search_s),
            ("total", t.total_s),
        ] {
            m.stages.entry(stage).or_default().observe(v);
        }
    }

    /// A job refused (`busy`, `timeout`).
    pub fn refused(&self, reason: &'static str) {
        *self.lock().refused.entry(reason).or_default() += 1;
    }

    /// A reload (`ok`, `refused`).
    pub fn reload(&self, result: &'static str) {
        *self.lock().reloads.entry(result).or_default() += 1;
    }

    /// The Prometheus text.
    pub fn render(&self, g: &Gauges) -> String {
        let m = self.lock();
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# HELP heatseek_http_requests_total HTTP requests answered, by route and status."
        );
        let _ = writeln!(s, "# TYPE heatseek_http_requests_total counter");
        for ((route, status), n) in &m.requests {
            let _ = writeln!(
                s,
                "heatseek_http_requests_total{{route=\"{}\",status=\"{status}\"}} {n}",
                escape(route)
            );
        }
        let hist = |s: &mut String, name: &str, label: &str, value: &str, h: &Histogram| {
            for (c, b) in h.counts.iter().zip(BUCKETS) {
                let _ = writeln!(s, "{name}_bucket{{{label}=\"{value}\",le=\"{b}\"}} {c}");
            }
            let _ = writeln!(
                s,
                "{name}_bucket{{{label}=\"{value}\",le=\"+Inf\"}} {}",
                h.n
            );
            let _ = writeln!(s, "{name}_sum{{{label}=\"{value}\"}} {}", h.sum);
            let _ = writeln!(s, "{name}_count{{{label}=\"{value}\"}} {}", h.n);
        };
        let _ = writeln!(
            s,
            "# HELP heatseek_http_request_seconds Time to answer a request, by route."
        );
        let _ = writeln!(s, "# TYPE heatseek_http_request_seconds histogram");
        for (route, h) in &m.request_seconds {
            hist(
                &mut s,
                "heatseek_http_request_seconds",
                "route",
                &escape(route),
                h,
            );
        }
        let _ = writeln!(
            s,
            "# HELP heatseek_query_stage_seconds Time per stage of answered queries."
        );
        let _ = writeln!(s, "# TYPE heatseek_query_stage_seconds histogram");
        for (stage, h) in &m.stages {
            hist(&mut s, "heatseek_query_stage_seconds", "stage", stage, h);
        }
        let _ = writeln!(s, "# HELP heatseek_refused_total Jobs refused with 503, by reason (busy: queue full; timeout).");
        let _ = writeln!(s, "# TYPE heatseek_refused_total counter");
        for reason in ["busy", "timeout"] {
            let n = m.refused.get(reason).copied().unwrap_or(0);
            let _ = writeln!(s, "heatseek_refused_total{{reason=\"{reason}\"}} {n}");
        }
        let _ = writeln!(s, "# HELP heatseek_library_reloads_total Library reloads, by result (refused: the new file did not open; the old one is kept).");
        let _ = writeln!(s, "# TYPE heatseek_library_reloads_total counter");
        for result in ["ok", "refused"] {
            let n = m.reloads.get(result).copied().unwrap_or(0);
            let _ = writeln!(
                s,
                "heatseek_library_reloads_total{{result=\"{result}\"}} {n}"
            );
        }
        let _ = writeln!(
            s,
            "# HELP heatseek_queue_depth Jobs waiting for a worker, by pool."
        );
        let _ = writeln!(s, "# TYPE heatseek_queue_depth gauge");
        for (p, _, waiting, _, _) in &g.pools {
            let _ = writeln!(s, "heatseek_queue_depth{{pool=\"{p}\"}} {waiting}");
        }
        let _ = writeln!(
            s,
            "# HELP heatseek_jobs_running Jobs running on a worker, by pool."
        );
        let _ = writeln!(s, "# TYPE heatseek_jobs_running gauge");
        for (p, running, _, _, _) in &g.pools {
            let _ = writeln!(s, "heatseek_jobs_running{{pool=\"{p}\"}} {running}");
        }
        let _ = writeln!(
            s,
            "# HELP heatseek_pool_capacity Workers and queue places, by pool."
        );
        let _ = writeln!(s, "# TYPE heatseek_pool_capacity gauge");
        for (p, _, _, workers, queue) in &g.pools {
            let _ = writeln!(
                s,
                "heatseek_pool_capacity{{pool=\"{p}\",kind=\"workers\"}} {workers}"
            );
            let _ = writeln!(
                s,
                "heatseek_pool_capacity{{pool=\"{p}\",kind=\"queue\"}} {queue}"
            );
        }
        let _ = writeln!(
            s,
            "# HELP heatseek_library_shapes Shapes in the served library."
        );
        let _ = writeln!(s, "# TYPE heatseek_library_shapes gauge");
        let _ = writeln!(s, "heatseek_library_shapes {}", g.library_shapes);
        let _ = writeln!(
            s,
            "# HELP heatseek_library_generation Snapshot generation (1 + accepted reloads)."
        );
        let _ = writeln!(s, "# TYPE heatseek_library_generation gauge");
        let _ = writeln!(s, "heatseek_library_generation {}", g.library_generation);
        s
    }
}
