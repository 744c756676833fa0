//! Shared logic of the fuzz targets (see `checks` and `checks_index`).

pub mod checks;
#[cfg(feature = "index")]
pub mod checks_index;
