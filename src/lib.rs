//! Test support shared by the integration tests in `tests/` and the benchmarks in `benches/`.
//!
//! The real meshes live outside the repository, in `../shared/data` (or wherever
//! `HEATSEEK_SHARED_DATA` points). They are required: CI always has them, so a missing
//! file is a failure, never a skip.

use std::path::PathBuf;

/// The shared data folder: `$HEATSEEK_SHARED_DATA`, or `../shared/data` from the repo root.
///
/// Panics with a message naming the folder when it does not exist (tests only).
pub fn shared_data() -> PathBuf {
    let dir = std::env::var_os("HEATSEEK_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data"));
    assert!(
        dir.join("poses").is_dir(),
        "shared data not found at {} (set HEATSEEK_SHARED_DATA)",
        dir.display()
    );
    dir
}

/// Path of one shared pose mesh, e.g. `pose("cat", "reference")` or `pose("horse", "03")`.
pub fn pose(class: &str, name: &str) -> PathBuf {
    let p = shared_data().join(format!("poses/{class}/{class}-{name}.obj"));
    assert!(p.is_file(), "shared mesh missing: {}", p.display());
    p
}

/// All 31 shared pose meshes, sorted by path.
pub fn all_poses() -> Vec<PathBuf> {
    let mut out = Vec::new();
    for class in ["cat", "horse", "lion"] {
        let dir = shared_data().join("poses").join(class);
        let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("cannot read {}: {e}", dir.display()))
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "obj"))
            .collect();
        files.sort();
        out.extend(files);
    }
    assert_eq!(out.len(), 31, "expected 31 shared pose meshes");
    out
}
