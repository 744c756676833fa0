//! Fuzzes `Index::from_bytes` and a search on what it opens. The logic and the assertions are in
//! `fuzz/src/checks.rs` (shared with the stable regression test `tests/fuzz_regressions.rs`).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| heatseek_fuzz::checks_index::index_file(data));
