//! The advisory lock of a run folder, `.lock`: one process trains a run at a time, and a second
//! one is refused with the holder's PID.
//!
//! What it relies on: a whole-file advisory lock (`flock(2)` on Unix, through std's
//! [`File::try_lock`]), which the kernel drops when its holder exits however it exits, SIGKILL and
//! power loss of the holder included. So a lock left by a killed process is never stale in the
//! kernel's eyes: the next process takes it at once. The file's content, the holder's PID and host
//! name, is only for messages; a holder that ends normally empties it, so content found by a new
//! holder means the previous one was killed, which the run's log records.
//!
//! The lock is per run folder, so processes that train *different* runs of one compare folder
//! (several `compare` processes, one per shard of the grid) never wait for each other. On a
//! network file system it needs one that carries `flock` across clients: NFSv4 does (Linux maps
//! `flock` to byte-range locks there); Lustre only when mounted with `-o flock` (otherwise taking
//! the lock fails, and the run stops with that error rather than train unguarded). The host name
//! is in the file because a PID alone does not name a process on another node.
//!
//! Only `train` (and the runs of `compare`) take it; reading a run folder (eval, reports) does not.

use super::ExperimentError;
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// The lock file's name in a run folder.
pub const LOCK_FILE: &str = ".lock";

/// A held run-folder lock; released (and its file emptied) on drop.
#[derive(Debug)]
pub struct RunLock {
    file: File,
}

/// Who holds, or held, a lock, as its file says.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Holder(pub String);

impl std::fmt::Display for Holder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// `PID <pid>` and, where the system says, ` on <host>`.
fn this_process() -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty());
    match host {
        Some(h) => format!("PID {} on {h}", std::process::id()),
        None => format!("PID {}", std::process::id()),
    }
}

/// The holder recorded in the file, if any (one line, at most 200 bytes, read as text).
fn recorded(file: &mut File) -> Option<Holder> {
    let mut bytes = Vec::new();
    file.seek(SeekFrom::Start(0)).ok()?;
    file.take(200).read_to_end(&mut bytes).ok()?;
    let text = String::from_utf8_lossy(&bytes);
    let line = text.lines().next()?.trim();
    (!line.is_empty()).then(|| Holder(line.to_string()))
}

impl RunLock {
    /// Takes the lock of run folder `dir`. Returns it with the holder a killed process left in the
    /// file, if any; refuses with [`ExperimentError::Busy`], naming the holder, while another
    /// process holds it.
    pub fn acquire(dir: &Path) -> Result<(RunLock, Option<Holder>), ExperimentError> {
        let path: PathBuf = dir.join(LOCK_FILE);
        let mut file = OpenOptions::new()
            .create(true)
            .truncate(false)
            .read(true)
            .write(true)
            .open(&path)
            .map_err(|e| ExperimentError::io(&path, e))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                return Err(ExperimentError::Busy {
                    dir: dir.display().to_string(),
                    holder: recorded(&mut file)
                        .map_or_else(|| "PID not yet recorded".to_string(), |h| h.0),
                })
            }
            Err(TryLockError::Error(e)) => return Err(ExperimentError::io(&path, e)),
        }
        let stale = recorded(&mut file);
        let write = |file: &mut File| -> std::io::Result<()> {
            file.set_len(0)?;
            file.seek(SeekFrom::Start(0))?;
            writeln!(file, "{}", this_process())?;
            file.sync_data()
        };
        write(&mut file).map_err(|e| ExperimentError::io(&path, e))?;
        Ok((RunLock { file }, stale))
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        // An empty file tells the next holder that this one ended normally; closing the file
        // (after this) releases the lock.
        let _ = self.file.set_len(0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_holder_is_refused_with_the_first_ones_pid() {
        let dir = tempfile::tempdir().unwrap();
        let (lock, stale) = RunLock::acquire(dir.path()).unwrap();
        assert_eq!(stale, None);
        // Another open file description of the same file conflicts, as another process would.
        let err = RunLock::acquire(dir.path()).unwrap_err().to_string();
        assert!(
            err.contains(&format!("PID {}", std::process::id())),
            "{err}"
        );
        drop(lock);
        assert_eq!(std::fs::read(dir.path().join(LOCK_FILE)).unwrap(), b"");
        let (_again, stale) = RunLock::acquire(dir.path()).unwrap();
        assert_eq!(stale, None, "a lock released normally leaves no holder");
    }

    #[test]
    fn a_killed_holders_record_is_reported_and_replaced() {
        let dir = tempfile::tempdir().unwrap();
        // What a SIGKILLed holder leaves: its record, and no lock (the kernel dropped it).
        std::fs::write(dir.path().join(LOCK_FILE), "PID 4242 on elsewhere\n").unwrap();
        let (_lock, stale) = RunLock::acquire(dir.path()).unwrap();
        assert_eq!(stale, Some(Holder("PID 4242 on elsewhere".into())));
        let now = std::fs::read_to_string(dir.path().join(LOCK_FILE)).unwrap();
        assert!(
            now.starts_with(&format!("PID {}", std::process::id())),
            "{now}"
        );
    }
}
