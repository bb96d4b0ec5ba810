//! The library side of the `stokes` binary: the scene reader ([`scene`]) and
//! one entry point per file reader for the fuzz targets in `fuzz/` and their
//! replay tests ([`fuzz_entry`]). Everything else of the CLI stays in the
//! binary (`main.rs`, `cmd/`).

pub mod fuzz_entry;
pub mod scene;
