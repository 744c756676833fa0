//! The fuzz targets' inputs on stable, in the normal test suite: every committed seed
//! (`fuzz/seeds/TARGET/`) and every minimised crash found by a campaign
//! (`fuzz/regressions/TARGET/`) goes through the same function its cargo-fuzz target calls
//! (`fuzz/src/checks.rs` and `checks_index.rs`, included here), which asserts a typed
//! error or a valid result (a clean mesh that round-trips, an index that re-encodes to
//! itself, a finite bag).

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

#[path = "../fuzz/src/checks.rs"]
mod checks;
#[path = "../fuzz/src/checks_index.rs"]
mod checks_index;

/// Every target: the mesh ones and those through heatseek-index.
fn targets() -> impl Iterator<Item = &'static (&'static str, checks::Target)> {
    checks::TARGETS.iter().chain(checks_index::TARGETS)
}

fn inputs(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut v: Vec<_> = rd
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| (p.display().to_string(), std::fs::read(&p).unwrap()))
        .collect();
    v.sort();
    v
}

fn run(kind: &str) -> usize {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz")
        .join(kind);
    let mut failures = Vec::new();
    let mut n = 0;
    for (target, f) in targets() {
        for (name, data) in inputs(&root.join(target)) {
            n += 1;
            if let Err(e) = catch_unwind(AssertUnwindSafe(|| f(&data))) {
                let msg = e
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default();
                failures.push(format!("{target}: {name}: {msg}"));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    n
}

#[test]
fn every_seed_passes_its_target() {
    let n = run("seeds");
    // Every target has seeds (so a renamed target cannot silently lose its corpus).
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/seeds");
    for (target, _) in targets() {
        assert!(
            !inputs(&root.join(target)).is_empty(),
            "no seeds for fuzz target {target}"
        );
    }
    assert!(n >= 2 * targets().count(), "{n} seeds");
}

#[test]
fn every_fuzz_regression_passes_its_target() {
    run("regressions");
}
