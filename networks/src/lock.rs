//! A lock file per network, so two builds of the same network into the same cache (parallel
//! tests, two terminals) take turns instead of overwriting each other's files.

use std::path::Path;
use std::time::Duration;

use traci_client::sumo::FileLock;

use crate::error::NetworkError;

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
