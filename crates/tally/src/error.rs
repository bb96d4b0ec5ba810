//! The error of every file operation of the crate: reading a tally, the
//! atomic writer, the lock and the sidecar.

use std::path::PathBuf;

/// Why a tally could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum TallyFileError {
    /// The file does not start with the tally magic `STOKESTL`.
    #[error("not a stokes tally file (it does not start with `STOKESTL`, found {found:?}): check the file name")]
    Foreign {
        /// The file's first bytes (up to 8), lossily as text.
        found: String,
    },
    /// A format version newer than this build reads.
    #[error(
        "tally format version {found}, but this stokes reads version {supported} and older: \
         regenerate it with `stokes trace` of this build (or read it with the stokes version that wrote it)"
    )]
    UnsupportedVersion {
        /// The file's format version.
        found: u32,
        /// The newest version this build reads.
        supported: u32,
    },
    /// The file is cut short: shorter than its header (or the smallest tally) requires.
    #[error(
        "truncated tally: {found} bytes, its own header promises {expected}: the file was cut short; \
         delete it and re-run `stokes trace`"
    )]
    Truncated {
        /// The file's length, bytes.
        found: u64,
        /// The length its header promises, bytes.
        expected: u64,
    },
    /// The file's content is inconsistent (sizes, checksum, values); the message says where.
    #[error("damaged tally: {0}; delete it and re-run `stokes trace`")]
    Corrupt(String),
    /// An I/O error on `path` (the cause is in the message, not a `source`).
    #[error("{}: {error}", path.display())]
    Io {
        /// The file operated on.
        path: PathBuf,
        /// The underlying I/O error.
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
        /// The tally file.
        tally: PathBuf,
        /// Who holds the lock (pid and host, as the lock file records it).
        holder: String,
        /// The lock file.
        lock: PathBuf,
    },
    /// A `<tally>.run.json` that is not a [`crate::RunInfo`].
    #[error(
        "{}: not the run record `stokes trace` writes ({message}); it only records wall time, threads and \
         host: delete it (the next `stokes trace` writes a new one)",
        path.display()
    )]
    Sidecar {
        /// The sidecar file.
        path: PathBuf,
        /// Why it could not be read as a run record.
        message: String,
    },
    /// A format error in the file at `path`.
    #[error("{}: {error}", path.display())]
    File {
        /// The tally file.
        path: PathBuf,
        /// What is wrong with it.
        error: Box<TallyFileError>,
    },
}
