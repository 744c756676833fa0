//! `pipeline` with small parameters only (K = 8, refinement below 200 faces): the same
//! mesh -> clean -> Laplacian -> eigensolve -> SI-HKS -> bag path at a rate that reaches a
//! million executions under ASan. The logic is in `fuzz/src/checks_index.rs`.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| heatseek_fuzz::checks_index::pipeline_small(data));
