//! Fuzz the OFF reader and the full load (validation + repair): any bytes must give
//! Ok or Err, never a panic.
#![no_main]

use heatseek_mesh::{io, load_bytes, Format};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = io::read_bytes(data, Format::Off);
    let _ = load_bytes(data, Format::Off);
});
