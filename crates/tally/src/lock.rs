//! One writer per tally: [`TallyLock`] on `<tally>.lock`.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::atomic::companion_path;
use crate::error::TallyFileError;

/// An exclusive advisory lock (`flock`) on `<tally>.lock`, held by the one
/// writer of a tally for its whole run; the lock file names the holder
/// (pid and host) and is removed on drop. A killed holder's lock is
/// released by the kernel.
#[derive(Debug)]
pub struct TallyLock {
    file: std::fs::File,
    path: PathBuf,
}

/// `<tally>.lock`.
pub fn lock_path(tally_path: &Path) -> PathBuf {
    companion_path(tally_path, ".lock")
}

impl TallyLock {
    /// Takes the lock of `tally_path` without waiting; `holder` (e.g.
    /// `pid 123 on host`) is written into the lock file. Fails with
    /// [`TallyFileError::Locked`] naming the current holder.
    pub fn acquire(tally_path: &Path, holder: &str) -> Result<TallyLock, TallyFileError> {
        let path = lock_path(tally_path);
        let io = |error| TallyFileError::Io {
            path: path.clone(),
            error,
        };
        loop {
            let mut file = std::fs::OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .map_err(io)?;
            match file.try_lock() {
                Ok(()) => {}
                Err(std::fs::TryLockError::WouldBlock) => {
                    let mut held = String::new();
                    let _ = std::io::Read::read_to_string(&mut file, &mut held);
                    let held = held.trim();
                    return Err(TallyFileError::Locked {
                        tally: tally_path.to_path_buf(),
                        holder: if held.is_empty() {
                            "another stokes process".into()
                        } else {
                            held.to_string()
                        },
                        lock: path,
                    });
                }
                Err(std::fs::TryLockError::Error(e)) => return Err(io(e)),
            }
            // The previous holder may have removed the file between our
            // open and lock: retry unless we hold the file at the path.
            #[cfg(unix)]
            {
                use std::os::unix::fs::MetadataExt;
                let ours = file.metadata().map_err(io)?;
                match std::fs::metadata(&path) {
                    Ok(m) if m.ino() == ours.ino() && m.dev() == ours.dev() => {}
                    _ => continue,
                }
            }
            file.set_len(0).map_err(io)?;
            file.write_all(format!("{holder}\n").as_bytes())
                .map_err(io)?;
            return Ok(TallyLock { file, path });
        }
    }
}

impl Drop for TallyLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
        let _ = self.file.unlock();
    }
}
