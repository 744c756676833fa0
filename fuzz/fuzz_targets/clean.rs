//! Fuzzes validation and repair (`clean`) of byte-coded triangle soups. The logic and the assertions are in
//! `fuzz/src/checks.rs` (shared with the stable regression test `tests/fuzz_regressions.rs`).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| heatseek_fuzz::checks::clean(data));
