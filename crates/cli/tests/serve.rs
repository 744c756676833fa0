//! `heatseek serve` as a process: it answers the JSON of `heatseek query --json` and
//! `heatseek info --json`, and stops gracefully on SIGTERM.

use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use heatseek_serve::client::{get, request};
use serde_json::Value;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_heatseek"))
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Three classes of the bundled library, indexed by the binary.
fn library(dir: &Path) -> (PathBuf, PathBuf) {
    let meshes = dir.join("meshes");
    for c in ["biped", "hand", "ring"] {
        let to = meshes.join(c);
        std::fs::create_dir_all(&to).unwrap();
        for e in std::fs::read_dir(repo().join("index").join(c)).unwrap() {
            let p = e.unwrap().path();
            std::fs::copy(&p, to.join(p.file_name().unwrap())).unwrap();
        }
    }
    let lib = dir.join("lib.hsx");
    let o = bin()
        .args([
            "index",
            meshes.to_str().unwrap(),
            "-o",
            lib.to_str().unwrap(),
            "-q",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    (lib, meshes)
}

#[test]
fn serve_answers_like_query_and_info_and_stops_on_sigterm() {
    let dir = tempfile::tempdir().unwrap();
    let (lib, meshes) = library(dir.path());
    let mut child = bin()
        .args([
            "serve",
            lib.to_str().unwrap(),
            "--addr",
            "127.0.0.1:0",
            "--meshes",
        ])
        .arg(&meshes)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let addr: SocketAddr = line
        .trim()
        .strip_prefix("listening on http://")
        .and_then(|s| s.strip_suffix('/'))
        .unwrap_or_else(|| panic!("first line: {line:?}"))
        .parse()
        .unwrap();
    assert!(addr.ip().is_loopback());

    let q = repo().join("queries/biped/biped-02--articulation-5.ply");
    let o = bin()
        .args([
            "query",
            lib.to_str().unwrap(),
            q.to_str().unwrap(),
            "--json",
            "-k",
            "7",
        ])
        .output()
        .unwrap();
    assert!(o.status.success());
    let cli: Value = serde_json::from_slice(&o.stdout).unwrap();
    let r = request(
        addr,
        "POST",
        "/api/query?k=7&name=biped-02--articulation-5.ply",
        &[],
        &std::fs::read(&q).unwrap(),
    )
    .unwrap();
    assert_eq!(r.status, 200, "{}", r.text());
    let http: Value = r.json().unwrap();
    let keys = |v: &Value| v.as_object().unwrap().keys().cloned().collect::<Vec<_>>();
    assert_eq!(keys(&http), keys(&cli));
    for k in [
        "ok",
        "distance",
        "band",
        "rescaled_by",
        "rescale_exponent",
        "hits",
        "notes",
        "warnings",
    ] {
        assert_eq!(http[k], cli[k], "{k}");
    }
    assert_eq!(keys(&http["timings"]), keys(&cli["timings"]));
    assert_eq!(http["query"], "biped-02--articulation-5.ply");

    let o = bin()
        .args(["info", lib.to_str().unwrap(), "--json"])
        .output()
        .unwrap();
    let mut info: Value = serde_json::from_slice(&o.stdout).unwrap();
    let mut served = get(addr, "/api/library").unwrap().json().unwrap();
    for v in [&mut info, &mut served] {
        let m = v.as_object_mut().unwrap();
        m.remove("library");
        m.remove("generation");
    }
    assert_eq!(served, info);

    // SIGTERM: exits 0, saying so.
    let kill = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "serve did not stop on SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
    assert!(status.success(), "{status}: {err}");
    assert!(err.contains("shutting down"), "{err}");
    assert!(std::net::TcpStream::connect_timeout(&addr, Duration::from_millis(300)).is_err());
}

#[test]
fn serve_refuses_a_library_that_does_not_open() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.hsx");
    std::fs::write(&bad, b"not an index").unwrap();
    let o = bin()
        .args(["serve", bad.to_str().unwrap(), "--addr", "127.0.0.1:0"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.hsx"), "{err}");
    let o = bin()
        .args(["serve", bad.to_str().unwrap(), "--max-upload", "12 parsecs"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("parsecs"));
}
