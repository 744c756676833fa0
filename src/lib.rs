//! Test support shared by the integration tests in `tests/`, the benchmarks in `benches/`
//! and the binary's tests in `crates/cli/tests/`: where the real meshes are.
//!
//! Two data sets with the same layout (`poses/CLASS/CLASS-NAME.EXT`,
//! `reference/CLASS-reference.json`):
//!
//! * [`fixtures`]: bundled in `tests/data/` (see its README): the three reference poses
//!   and two other poses per class as binary PLY, and the reference JSON trimmed to what
//!   the tests read. Always there; the README's test command needs nothing else.
//! * [`shared`]: the full shared data (31 OBJ poses, full reference JSON), only when
//!   `HEATSEEK_SHARED_DATA` names it. Tests that need it are named `extra_*` and return
//!   early without it (the build script prints one line saying so). With it set, as
//!   `.ci/run` does, they run, and a missing file is a failure, never a skip.
//!
//! The benchmarks measure on the shared data and alone may fall back to `../shared/data`
//! ([`shared_or_exit`]).

use std::path::{Path, PathBuf};

/// The environment variable that names the shared data folder.
pub const SHARED_DATA_VAR: &str = "HEATSEEK_SHARED_DATA";

/// One data set: a folder with `poses/` and `reference/`, meshes in one format.
#[derive(Clone, Debug)]
pub struct Data {
    /// The folder holding `poses/` and `reference/`.
    pub root: PathBuf,
    /// The meshes' extension: `ply` (fixtures) or `obj` (shared data).
    pub ext: &'static str,
}

impl Data {
    /// The folder of class folders, e.g. for `ingest_dir`.
    pub fn poses_dir(&self) -> PathBuf {
        self.root.join("poses")
    }

    /// One pose mesh, e.g. `pose("cat", "reference")` or `pose("horse", "02")`.
    ///
    /// Panics naming the path when the file is missing (tests only).
    pub fn pose(&self, class: &str, name: &str) -> PathBuf {
        let p = self
            .poses_dir()
            .join(format!("{class}/{class}-{name}.{}", self.ext));
        assert!(p.is_file(), "mesh missing: {}", p.display());
        p
    }

    /// Every pose mesh of the three classes, sorted by path (31 shared, 9 bundled).
    pub fn poses(&self) -> Vec<PathBuf> {
        let mut out = Vec::new();
        for class in ["cat", "horse", "lion"] {
            let dir = self.poses_dir().join(class);
            let entries = std::fs::read_dir(&dir)
                .unwrap_or_else(|e| panic!("cannot read {}: {e}", dir.display()));
            let mut files: Vec<PathBuf> = entries
                .map(|e| {
                    e.unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
                        .path()
                })
                .filter(|p| p.extension().is_some_and(|x| x == self.ext))
                .collect();
            files.sort();
            out.extend(files);
        }
        out
    }

    /// The Python reference's JSON for a class's reference pose, parsed by the caller.
    pub fn reference(&self, class: &str) -> PathBuf {
        let p = self.root.join(format!("reference/{class}-reference.json"));
        assert!(p.is_file(), "reference JSON missing: {}", p.display());
        p
    }
}

/// The bundled fixtures in `tests/data/` (binary PLY meshes, trimmed reference JSON).
pub fn fixtures() -> Data {
    Data {
        root: Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data"),
        ext: "ply",
    }
}

/// The shared data named by `HEATSEEK_SHARED_DATA`, or `None` when the variable is unset.
///
/// Panics when the variable is set but the folder lacks `poses/` or `reference/`: where
/// the extras are asked for, missing data is a failure.
pub fn shared() -> Option<Data> {
    let dir = PathBuf::from(std::env::var_os(SHARED_DATA_VAR)?);
    assert!(
        dir.join("poses").is_dir() && dir.join("reference").is_dir(),
        "{SHARED_DATA_VAR}={}: no poses/ and reference/ there",
        dir.display()
    );
    Some(Data {
        root: dir,
        ext: "obj",
    })
}

/// The shared data for the benchmarks, which measure on the shared meshes: `$HEATSEEK_SHARED_DATA`,
/// else `../shared/data` beside the repository when it is there (benchmarks are run by
/// hand on a machine set up with it, never by the test command), else exits saying how
/// to point at it.
pub fn shared_or_exit() -> Data {
    if let Some(d) = shared() {
        return d;
    }
    let beside = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
    if beside.join("poses").is_dir() {
        return Data {
            root: beside,
            ext: "obj",
        };
    }
    eprintln!(
        "this benchmark reads the shared meshes, not found at {}: \
         set {SHARED_DATA_VAR} to the shared data folder",
        beside.display()
    );
    std::process::exit(2)
}
