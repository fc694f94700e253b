//! Lock files, so two builds of the same network into the same cache, or two installs of SUMO
//! (parallel tests, two terminals), take turns instead of overwriting each other's files.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::error::NetworkError;

/// An exclusive lock file holding this process's id; removed on drop.
///
/// Used for the SUMO install and by the network builder, so parallel tests and two terminals
/// take turns instead of overwriting each other's files. A lock whose process is gone (or whose
/// content is unreadable and older than a minute) is taken over.
#[derive(Debug)]
pub struct FileLock(PathBuf);

impl FileLock {
    /// Waits up to `wait` until `path` can be created; `ErrorKind::TimedOut` after that.
    pub fn acquire(path: &Path, wait: Duration) -> std::io::Result<Self> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)?;
        }
        let deadline = Instant::now() + wait;
        loop {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(path)
            {
                Ok(mut f) => {
                    let _ = write!(f, "{}", std::process::id());
                    return Ok(Self(path.to_path_buf()));
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    if lock_holder_dead(path) {
                        let _ = std::fs::remove_file(path);
                        continue;
                    }
                    if Instant::now() > deadline {
                        return Err(std::io::Error::new(
                            std::io::ErrorKind::TimedOut,
                            format!("lock {} still held", path.display()),
                        ));
                    }
                    std::thread::sleep(Duration::from_millis(200));
                }
                Err(e) => return Err(e),
            }
        }
    }
}

fn lock_holder_dead(path: &Path) -> bool {
    let Ok(text) = std::fs::read_to_string(path) else {
        return false;
    };
    match text.trim().parse::<u32>() {
        Ok(pid) => !crate::cache::process_alive(pid),
        // Being written right now, or garbage: treat garbage older than a minute as stale.
        Err(_) => std::fs::metadata(path)
            .and_then(|m| m.modified())
            .is_ok_and(|t| t.elapsed().is_ok_and(|e| e > Duration::from_secs(60))),
    }
}

impl Drop for FileLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// How long a build waits for another build of the same network before giving up.
const WAIT: Duration = Duration::from_secs(15 * 60);

/// Held while building; removes its file on drop.
#[derive(Debug)]
pub(crate) struct BuildLock {
    _held: FileLock,
}

impl BuildLock {
    /// Waits until the lock at `path` is free; a lock left by a dead process is taken over.
    pub(crate) fn acquire(path: &Path) -> Result<BuildLock, NetworkError> {
        FileLock::acquire(path, WAIT)
            .map(|held| BuildLock { _held: held })
            .map_err(|e| {
                if e.kind() == std::io::ErrorKind::TimedOut {
                    NetworkError::LockTimeout {
                        path: path.to_path_buf(),
                    }
                } else {
                    NetworkError::io(path)(e)
                }
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn second_holder_waits_and_a_dead_holder_is_taken_over() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("n.lock");
        let wait = Duration::from_secs(60);
        let first = FileLock::acquire(&path, wait).unwrap();
        let p2 = path.clone();
        let waiter =
            std::thread::spawn(move || FileLock::acquire(&p2, wait).map(|_| Instant::now()));
        std::thread::sleep(Duration::from_millis(300));
        let released = Instant::now();
        drop(first);
        let got = waiter.join().unwrap().unwrap();
        assert!(
            got >= released,
            "the second holder did not wait for the first"
        );
        // No process has pid u32::MAX: the lock is stale and taken over at once.
        std::fs::write(&path, u32::MAX.to_string()).unwrap();
        drop(FileLock::acquire(&path, wait).unwrap());
        assert!(!path.exists());
        // A live holder (this process) makes a short wait time out.
        let held = FileLock::acquire(&path, wait).unwrap();
        let err = FileLock::acquire(&path, Duration::from_millis(300)).unwrap_err();
        assert_eq!(err.kind(), std::io::ErrorKind::TimedOut);
        drop(held);
    }
}
