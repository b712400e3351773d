//! The folder lock: one sweep writes into a folder at a time.

use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};

/// An exclusive claim on a sweep folder while a sweep writes into it: the file
/// `DIR/sweep.lock` holding the process id, removed when dropped. A lock left by a
/// process that no longer runs (killed or interrupted) is taken over; where that cannot be
/// checked (no `/proc`), the message says to delete the file.
#[derive(Debug)]
pub struct FolderLock {
    path: PathBuf,
}

impl FolderLock {
    /// Claim `dir` (which must exist).
    pub fn acquire(dir: &Path) -> Result<Self> {
        let path = dir.join("sweep.lock");
        for _ in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    use std::io::Write;
                    writeln!(f, "{}", std::process::id())
                        .with_context(|| format!("writing {}", path.display()))?;
                    return Ok(Self { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let holder = std::fs::read_to_string(&path).unwrap_or_default();
                    let holder = holder.trim();
                    let alive = holder.parse::<u32>().is_ok_and(process_runs);
                    if alive {
                        bail!(
                            "{} is in use by another sweep (process {holder}, see {}); wait for it, or delete that file if no sweep is running",
                            dir.display(),
                            path.display()
                        );
                    }
                    eprintln!(
                        "note: taking over {} left by process {holder:?}, which no longer runs",
                        path.display()
                    );
                    std::fs::remove_file(&path)
                        .with_context(|| format!("removing the stale {}", path.display()))?;
                }
                Err(e) => {
                    return Err(e).with_context(|| format!("creating {}", path.display()));
                }
            }
        }
        bail!(
            "could not claim {} (another sweep keeps recreating {})",
            dir.display(),
            path.display()
        )
    }
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Whether process `pid` still runs: its `/proc` entry exists and is not a zombie. Where
/// there is no `/proc`, every process is assumed to run (the lock is never taken over).
fn process_runs(pid: u32) -> bool {
    if !Path::new("/proc/self/stat").exists() {
        return true;
    }
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        // The state follows the parenthesised command name: `pid (comm) S …`.
        Ok(stat) => stat
            .rsplit_once(')')
            .and_then(|(_, rest)| rest.split_whitespace().next())
            .is_none_or(|state| state != "Z" && state != "X"),
        Err(_) => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folder_lock_is_exclusive_released_and_taken_over_when_stale() {
        let dir = tempfile::tempdir().unwrap();
        let lock = FolderLock::acquire(dir.path()).unwrap();
        let e = FolderLock::acquire(dir.path()).unwrap_err().to_string();
        assert!(e.contains("in use by another sweep"), "{e}");
        drop(lock);
        assert!(!dir.path().join("sweep.lock").exists());
        let again = FolderLock::acquire(dir.path()).unwrap();
        drop(again);
        if Path::new("/proc/self/stat").exists() {
            assert!(process_runs(std::process::id()));
            assert!(!process_runs(4_294_967));
            // A pid above Linux's pid_max: a process that no longer runs.
            std::fs::write(dir.path().join("sweep.lock"), "4294967\n").unwrap();
            let taken = FolderLock::acquire(dir.path()).unwrap();
            let holder = std::fs::read_to_string(dir.path().join("sweep.lock")).unwrap();
            assert_eq!(holder.trim(), std::process::id().to_string());
            drop(taken);
        }
    }
}
