//! The sidecar `<tally>.run.json`: what a `stokes trace` run cost (wall
//! time, threads, host), kept out of the tally so that the tally stays
//! reproducible. [`RunInfo`] is its one typed form; every reader goes
//! through [`read_run_sidecar`].
//!
//! # Format
//!
//! A JSON object with the fields of [`RunInfo`] (names as in the struct,
//! seconds and photons as numbers, `host` and `producer` as strings), written
//! pretty-printed with a final newline through [`crate::write_atomic`].

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::atomic::{companion_path, write_atomic};
use crate::error::TallyFileError;

/// What a `trace` invocation cost — kept out of the tally so the tally stays
/// reproducible. Written as `<tally>.run.json` (e.g. `scene.tally.run.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// Wall-clock seconds of all the invocations that built the tally (the
    /// sum over resumed runs; for a merged tally, the sum over its shards).
    pub elapsed_s: f64,
    /// Wall-clock seconds of the last invocation.
    pub elapsed_s_last_run: f64,
    /// Photons traced by the last invocation.
    pub photons_last_run: u64,
    /// photons_last_run / elapsed_s_last_run.
    pub photons_per_s: f64,
    /// Photons in the tally.
    pub photons_total: u64,
    /// Worker threads of the last invocation.
    pub threads: usize,
    /// Host name of the machine of the last invocation.
    pub host: String,
    /// `stokes` version of the last invocation.
    pub producer: String,
}

/// `<tally>.run.json`: the tally's full file name with `.run.json` appended.
pub fn sidecar_path(tally_path: &Path) -> PathBuf {
    companion_path(tally_path, ".run.json")
}

/// Writes the sidecar of `tally_path` atomically.
pub fn write_run_sidecar(tally_path: &Path, info: &RunInfo) -> Result<(), TallyFileError> {
    let mut text = serde_json::to_string_pretty(info).expect("RunInfo serialises");
    text.push('\n');
    write_atomic(&sidecar_path(tally_path), text.as_bytes())
}

/// Reads the sidecar of `tally_path`: `Ok(None)` when there is none, an
/// error naming the file when it cannot be read or is not a [`RunInfo`]
/// (the caller decides whether a run's cost record matters to it).
pub fn read_run_sidecar(tally_path: &Path) -> Result<Option<RunInfo>, TallyFileError> {
    let path = sidecar_path(tally_path);
    let text = match std::fs::read_to_string(&path) {
        Ok(text) => text,
        Err(error) if error.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(error) => return Err(TallyFileError::Io { path, error }),
    };
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| TallyFileError::Sidecar {
            path,
            message: e.to_string(),
        })
}
