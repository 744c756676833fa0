//! Fuzzes the XYZ point-cloud reader and `clean_points` (the input is the file). The logic
//! and the assertions are in `fuzz/src/checks.rs` (shared with the stable regression test
//! `tests/fuzz_regressions.rs`).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| heatseek_fuzz::checks::read_xyz(data));
