//! The error of every file operation of the crate: reading a tally, the
//! atomic writer, the lock and the sidecar.

use std::path::PathBuf;

/// Why a tally could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum TallyFileError {
    #[error("not a stokes tally file (it does not start with `STOKESTL`, found {found:?}): check the file name")]
    Foreign { found: String },
    #[error(
        "tally format version {found}, but this stokes reads version {supported} and older: \
         regenerate it with `stokes trace` of this build (or read it with the stokes version that wrote it)"
    )]
    UnsupportedVersion { found: u32, supported: u32 },
    #[error(
        "truncated tally: {found} bytes, its own header promises {expected}: the file was cut short; \
         delete it and re-run `stokes trace`"
    )]
    Truncated { found: u64, expected: u64 },
    #[error("damaged tally: {0}; delete it and re-run `stokes trace`")]
    Corrupt(String),
    /// An I/O error on `path` (the cause is in the message, not a `source`).
    #[error("{}: {error}", path.display())]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    /// Another process writes the tally.
    #[error(
        "{} is being written by {holder} (it holds the lock {}): two runs on one tally would lose one's photons; \
         wait for it to finish, or give each run its own -o (e.g. one file per --shard, then `stokes merge`)",
        tally.display(),
        lock.display()
    )]
    Locked {
        tally: PathBuf,
        holder: String,
        lock: PathBuf,
    },
    /// A `<tally>.run.json` that is not a [`crate::RunInfo`].
    #[error(
        "{}: not the run record `stokes trace` writes ({message}); it only records wall time, threads and \
         host: delete it (the next `stokes trace` writes a new one)",
        path.display()
    )]
    Sidecar { path: PathBuf, message: String },
    /// A format error in the file at `path`.
    #[error("{}: {error}", path.display())]
    File {
        path: PathBuf,
        error: Box<TallyFileError>,
    },
}
