//! The one atomic writer of every stokes output ([`write_atomic`], and
//! [`write_atomic_set`] for a set of files all or nothing), and the names of
//! a tally's companion files ([`companion_path`]).

use std::io::Write;
use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use crate::error::TallyFileError;

/// Temporary files of [`write_atomic`] are named `.stokes-<random>.tmp`
/// in the target directory (short, so that any final name the file system
/// accepts works).
pub const TEMP_PREFIX: &str = ".stokes-";
const TEMP_SUFFIX: &str = ".tmp";
/// A temporary file older than this, that no live writer holds locked, is
/// the leftover of a killed run and is removed by the next write into its
/// directory.
const STALE_TEMP_AGE: std::time::Duration = std::time::Duration::from_secs(60);
/// The longest file name (bytes) of common Linux file systems.
const NAME_MAX: usize = 255;

fn dir_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// A file written in full to a temporary file next to its final path,
/// fsynced, and not yet renamed: [`StagedFile::commit`] renames it into
/// place; dropping it removes the temporary file.
#[derive(Debug)]
pub struct StagedFile {
    tmp: tempfile::NamedTempFile,
    path: PathBuf,
}

impl StagedFile {
    /// The final path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Renames the temporary file over the final path and fsyncs the
    /// directory.
    pub fn commit(self) -> Result<(), TallyFileError> {
        let path = self.path;
        let io = |error| TallyFileError::Io {
            path: path.clone(),
            error,
        };
        self.tmp.persist(&path).map_err(|e| io(e.error))?;
        if let Ok(d) = std::fs::File::open(dir_of(&path)) {
            let _ = d.sync_all();
        }
        Ok(())
    }
}

/// Writes `bytes` to a new temporary file beside `path` (see [`StagedFile`]):
/// a random name created exclusively (`O_CREAT | O_EXCL`, so a planted file
/// or symlink is never followed or reused), locked while it is written,
/// with the permissions of a new file (0666 less the umask), fsynced.
/// Stale temporary files of killed runs in that directory are removed.
pub fn stage_file(path: &Path, bytes: &[u8]) -> Result<StagedFile, TallyFileError> {
    let io = |error| TallyFileError::Io {
        path: path.to_path_buf(),
        error,
    };
    if path.file_name().is_none() {
        return Err(io(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "not a file name",
        )));
    }
    let dir = dir_of(path);
    remove_stale_temps(&dir);
    let mut tmp = new_temp_in(&dir).map_err(io)?;
    let written = (|| {
        let _ = tmp.as_file().try_lock();
        tmp.write_all(bytes)?;
        tmp.as_file().sync_all()
    })();
    written.map_err(io)?;
    Ok(StagedFile {
        tmp,
        path: path.to_path_buf(),
    })
}

fn new_temp_in(dir: &Path) -> std::io::Result<tempfile::NamedTempFile> {
    let mut b = tempfile::Builder::new();
    b.prefix(TEMP_PREFIX).suffix(TEMP_SUFFIX).rand_bytes(12);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        b.permissions(std::fs::Permissions::from_mode(0o666));
    }
    b.tempfile_in(dir)
}

/// Checks that a file can be created in the directory of `path` (creates
/// and removes a temporary file): run before a long computation, so that a
/// read-only or missing directory fails at once, not at the first save.
pub fn check_writable(path: &Path) -> Result<(), TallyFileError> {
    let dir = dir_of(path);
    new_temp_in(&dir)
        .map(drop)
        .map_err(|error| TallyFileError::Io {
            path: path.to_path_buf(),
            error,
        })
}

/// Removes `TEMP_PREFIX…TEMP_SUFFIX` regular files in `dir` older than
/// [`STALE_TEMP_AGE`] that no process holds locked. Best effort.
fn remove_stale_temps(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name();
        let name = name.to_string_lossy();
        if !(name.starts_with(TEMP_PREFIX) && name.ends_with(TEMP_SUFFIX)) {
            continue;
        }
        let Ok(meta) = std::fs::symlink_metadata(e.path()) else {
            continue;
        };
        let old = meta
            .modified()
            .ok()
            .and_then(|m| m.elapsed().ok())
            .is_some_and(|age| age > STALE_TEMP_AGE);
        if !meta.file_type().is_file() || !old {
            continue;
        }
        if let Ok(f) = std::fs::File::open(e.path()) {
            if f.try_lock().is_ok() {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

/// Writes `bytes` to `path` atomically: [`stage_file`], then rename over
/// `path` and fsync of the directory. A reader (or `make`) sees either the
/// old file or the whole new one, never a part; on error the temporary
/// file is removed. This is the one writer of every stokes output.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), TallyFileError> {
    stage_file(path, bytes)?.commit()
}

/// Writes a set of files all or nothing: every file is staged (written in
/// full, fsynced) before the first is renamed into place, in the given
/// order. An error while staging leaves every old file as it was and no
/// new one.
pub fn write_atomic_set(files: &[(PathBuf, Vec<u8>)]) -> Result<(), TallyFileError> {
    let staged = files
        .iter()
        .map(|(p, b)| stage_file(p, b))
        .collect::<Result<Vec<_>, _>>()?;
    for s in staged {
        s.commit()?;
    }
    Ok(())
}

/// `<path><suffix>` (e.g. `scene.tally.run.json`); when that name would be
/// longer than the file system allows, the name is shortened and made
/// unique with a hash of the full name, so every name `path` can have
/// has a companion.
pub fn companion_path(path: &Path, suffix: &str) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let full = format!("{name}{suffix}");
    if full.len() <= NAME_MAX {
        let mut s = path.as_os_str().to_owned();
        s.push(suffix);
        return PathBuf::from(s);
    }
    let hash: String = Sha256::digest(name.as_bytes())[..8]
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    let mut keep = NAME_MAX - suffix.len() - hash.len() - 1;
    while !name.is_char_boundary(keep) {
        keep -= 1;
    }
    dir_of(path).join(format!("{}~{hash}{suffix}", &name[..keep]))
}
