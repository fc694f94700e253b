//! A lock file per network, so two builds of the same network into the same cache (parallel
//! tests, two terminals) take turns instead of overwriting each other's files.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::error::NetworkError;

/// How long a build waits for another build of the same network before giving up.
const WAIT: Duration = Duration::from_secs(15 * 60);

/// Held while building; removes its file on drop.
#[derive(Debug)]
pub(crate) struct BuildLock(PathBuf);

impl BuildLock {
    /// Waits until `path` can be created (holding this process's id); a lock left by a dead
    /// process is taken over.
    pub(crate) fn acquire(path: &Path) -> Result<BuildLock, NetworkError> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(NetworkError::io(dir))?;
        }
        let deadline = Instant::now() + WAIT;
        loop {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(path)
            {
                Ok(mut f) => {
                    let _ = write!(f, "{}", std::process::id());
                    return Ok(BuildLock(path.to_path_buf()));
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    if holder_dead(path) {
                        let _ = std::fs::remove_file(path);
                        continue;
                    }
                    if Instant::now() > deadline {
                        return Err(NetworkError::LockTimeout {
                            path: path.to_path_buf(),
                        });
                    }
                    std::thread::sleep(Duration::from_millis(200));
                }
                Err(e) => return Err(NetworkError::io(path)(e)),
            }
        }
    }
}

impl Drop for BuildLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// Whether the process named in the lock file is gone (Linux `/proc`); unreadable or garbage
/// content older than a minute counts as stale too.
fn holder_dead(path: &Path) -> bool {
    let Ok(text) = std::fs::read_to_string(path) else {
        return false;
    };
    match text.trim().parse::<u32>() {
        Ok(pid) => Path::new("/proc/self").exists() && !Path::new(&format!("/proc/{pid}")).exists(),
        Err(_) => std::fs::metadata(path)
            .and_then(|m| m.modified())
            .is_ok_and(|t| t.elapsed().is_ok_and(|e| e > Duration::from_secs(60))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn second_holder_waits_and_a_dead_holder_is_taken_over() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("n.lock");
        let first = BuildLock::acquire(&path).unwrap();
        let p2 = path.clone();
        let waiter = std::thread::spawn(move || BuildLock::acquire(&p2).map(|_| Instant::now()));
        std::thread::sleep(Duration::from_millis(300));
        let released = Instant::now();
        drop(first);
        let got = waiter.join().unwrap().unwrap();
        assert!(
            got >= released,
            "the second build did not wait for the first"
        );
        // No process has pid u32::MAX: the lock is stale and taken over at once.
        std::fs::write(&path, u32::MAX.to_string()).unwrap();
        let taken = BuildLock::acquire(&path).unwrap();
        drop(taken);
        assert!(!path.exists());
    }
}
