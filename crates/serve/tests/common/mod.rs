//! Shared by the serve crate's tests: a small library made once per test binary from four
//! classes of the bundled library (`index/` at the repository root), and a second one of
//! two classes for reload tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Duration;

use heatseek_ingest::{ingest_dir, IngestOptions};
use heatseek_serve::{start, Config, Running};

/// The classes of library A; library B has the first two.
pub const CLASSES: [&str; 4] = ["biped", "dumbbell", "hand", "ring"];

pub struct Libs {
    /// The collection root (class folders of meshes).
    pub meshes: PathBuf,
    /// Library A (12 shapes).
    pub a: PathBuf,
    /// Library B (6 shapes: biped, dumbbell).
    pub b: PathBuf,
}

pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A query of class biped (an articulated variant of biped-02).
pub fn biped_query() -> PathBuf {
    repo().join("queries/biped/biped-02--articulation-5.ply")
}

/// A slower query: a 360 kB cat pose from the fixtures.
pub fn slow_query() -> PathBuf {
    heatseek_suite::fixtures().pose("cat", "reference")
}

fn copy_classes(dst: &Path, classes: &[&str]) {
    for c in classes {
        let from = repo().join("index").join(c);
        let to = dst.join(c);
        std::fs::create_dir_all(&to).unwrap();
        for e in std::fs::read_dir(&from).unwrap() {
            let p = e.unwrap().path();
            std::fs::copy(&p, to.join(p.file_name().unwrap())).unwrap();
        }
    }
}

/// The libraries, made once per test binary under `name` in Cargo's test temp folder.
pub fn libs(name: &str) -> &'static Libs {
    static LIBS: OnceLock<Libs> = OnceLock::new();
    LIBS.get_or_init(|| {
        let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
        let _ = std::fs::remove_dir_all(&root);
        let meshes = root.join("meshes");
        let only_b = root.join("meshes-b");
        copy_classes(&meshes, &CLASSES);
        copy_classes(&only_b, &CLASSES[..2]);
        let opts = IngestOptions {
            jobs: 2,
            ..Default::default()
        };
        let (a, _) = ingest_dir(&meshes, &opts).unwrap();
        let (b, _) = ingest_dir(&only_b, &opts).unwrap();
        let (pa, pb) = (root.join("a.hsx"), root.join("b.hsx"));
        a.save(&pa).unwrap();
        b.save(&pb).unwrap();
        Libs {
            meshes,
            a: pa,
            b: pb,
        }
    })
}

/// A config serving `library` on an ephemeral loopback port.
pub fn config(libs: &Libs, library: &Path) -> Config {
    let mut c = Config::new(library);
    c.addr = "127.0.0.1:0".parse().unwrap();
    c.meshes = Some(libs.meshes.clone());
    c.workers = 2;
    c.queue = 8;
    c.reload_every = Duration::from_millis(30);
    c
}

pub fn serve(c: Config) -> Running {
    start(c).unwrap()
}

/// A fresh copy of a library file in its own folder (tests that replace it).
pub fn copy_of(lib: &Path, name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("library.hsx");
    std::fs::copy(lib, &p).unwrap();
    p
}

/// Replaces `dst` by the bytes of `src` atomically (temp file + rename), as
/// `Index::save` does.
pub fn replace(dst: &Path, bytes: &[u8]) {
    let tmp = dst.with_extension("tmp-replace");
    std::fs::write(&tmp, bytes).unwrap();
    std::fs::rename(&tmp, dst).unwrap();
}

/// Polls `f` until it is true or `secs` pass.
pub fn eventually(secs: f64, mut f: impl FnMut() -> bool) -> bool {
    let t0 = std::time::Instant::now();
    while t0.elapsed().as_secs_f64() < secs {
        if f() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    f()
}
