//! `heatseek serve`: the HTTP query service and search page. Thin: parses flags into a
//! `heatseek_serve::Config` and calls `heatseek_serve::run`.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

#[derive(clap::Args)]
#[command(after_help = "\
Routes: POST /api/query?k=10 (body: a mesh file, or a multipart form with field `mesh`;
format from ?format=, the file name or Content-Type) answers the JSON of one line of
`heatseek query --json`; GET /api/library, /api/shapes?class=&page=, /api/shapes/ID,
/api/shapes/ID/mesh, /api/shapes/ID/thumbnail.png, /healthz, /metrics; the page at /.

The library file is reloaded when it changes (or on SIGHUP); a file that does not open
is refused and the old one kept. SIGTERM or Ctrl-C: requests in flight finish, new ones
are refused.")]
pub struct Args {
    /// The library file written by `heatseek index`.
    pub library: PathBuf,
    /// Where to listen (loopback unless told otherwise).
    #[arg(long, default_value = "127.0.0.1:7878")]
    pub addr: SocketAddr,
    /// The folder the library's shapes came from (the DIR given to `heatseek index`), for
    /// the viewer's meshes and the thumbnails; default: the library file's folder.
    #[arg(long)]
    pub meshes: Option<PathBuf>,
    /// Queries computed at once (default: the number of cores).
    #[arg(long)]
    pub workers: Option<usize>,
    /// Queries that may wait for a worker; beyond that a query gets 503 + Retry-After
    /// (default: 4 per worker).
    #[arg(long)]
    pub queue: Option<usize>,
    /// Largest upload (bytes, or with KiB/MiB/GiB); larger gets 413.
    #[arg(long, default_value = "256MiB", value_parser = parse_size)]
    pub max_upload: usize,
    /// A query not answered in this many seconds (waiting + computing) gets 503; 0: none.
    #[arg(long, default_value_t = 60.0)]
    pub timeout: f64,
    /// Seconds between looks at the library file for a new version; 0: only on SIGHUP.
    #[arg(long, default_value_t = 1.0)]
    pub reload_every: f64,
    /// Thumbnail cache folder (default: LIBRARY.thumbs beside the library).
    #[arg(long)]
    pub thumbnails: Option<PathBuf>,
}

/// "256MiB", "64 KiB", "1000" → bytes.
pub fn parse_size(s: &str) -> Result<usize, String> {
    let t = s.trim();
    let split = t.find(|c: char| !c.is_ascii_digit()).unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let n: usize = num
        .parse()
        .map_err(|_| format!("{s:?} is not a size (e.g. 256MiB)"))?;
    let mult: usize = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1,
        "k" | "kib" | "kb" => 1 << 10,
        "m" | "mib" | "mb" => 1 << 20,
        "g" | "gib" | "gb" => 1 << 30,
        u => return Err(format!("unknown size unit {u:?} (use B, KiB, MiB or GiB)")),
    };
    n.checked_mul(mult)
        .ok_or_else(|| format!("{s:?} is too large"))
}

fn seconds(what: &str, v: f64) -> anyhow::Result<Duration> {
    Duration::try_from_secs_f64(v)
        .map_err(|_| anyhow::anyhow!("--{what} must be a number of seconds ≥ 0, not {v}"))
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let mut c = heatseek_serve::Config::new(&a.library);
    c.addr = a.addr;
    c.meshes = a.meshes;
    if let Some(w) = a.workers {
        anyhow::ensure!(w >= 1, "--workers must be at least 1");
        c.workers = w;
        c.queue = 4 * w;
    }
    if let Some(q) = a.queue {
        c.queue = q;
    }
    c.max_upload = a.max_upload;
    let t = seconds("timeout", a.timeout)?;
    c.timeout = (!t.is_zero()).then_some(t);
    c.reload_every = seconds("reload-every", a.reload_every)?;
    c.thumbnails = a.thumbnails;
    heatseek_serve::run(c)?;
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    #[test]
    fn sizes() {
        assert_eq!(super::parse_size("256MiB"), Ok(256 << 20));
        assert_eq!(super::parse_size("64 KiB"), Ok(64 << 10));
        assert_eq!(super::parse_size("1000"), Ok(1000));
        assert!(super::parse_size("12 parsecs").is_err());
        assert!(super::parse_size("MiB").is_err());
        assert!(super::parse_size("99999999999999999999GiB").is_err());
    }
}
