//! Shared logic of the fuzz targets (see `checks`).

pub mod checks;
