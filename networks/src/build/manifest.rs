//! A network's cache entry vouched for: `build.key` holds the build key on its first line and
//! then one line per output file, `<sha256 hex> <bytes> <file name>`. It is written last,
//! atomically (a temporary file renamed into place), so it exists only once every output is
//! whole; on every use each file's size and checksum are checked against it (about 20 ms for
//! the 7 MB of a city network), so a truncated, edited or missing file is found and the entry
//! built again instead of failing later in SUMO or the parser.

use std::io::Read as _;
use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use super::{KEY_FILE, hex};
use crate::error::NetworkError;

/// What a network's cache entry holds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum CacheState {
    /// Nothing built yet.
    Missing,
    /// Built from another recipe, SUMO or data (an ordinary rebuild).
    Stale,
    /// Built for this key, but its files are not what the build wrote: why.
    Damaged(String),
    /// Every file is as the build wrote it.
    Valid,
}

/// Checks the entry in `dir` against `key` and the checksums of `files`.
pub(crate) fn check(dir: &Path, key: &str, files: &[PathBuf]) -> CacheState {
    let text = match std::fs::read_to_string(dir.join(KEY_FILE)) {
        Ok(t) => t,
        Err(_) if files.iter().any(|f| f.exists()) => {
            return CacheState::Damaged("an earlier build did not finish".into());
        }
        Err(_) => return CacheState::Missing,
    };
    let mut lines = text.lines();
    if lines.next().map(str::trim) != Some(key) {
        return CacheState::Stale;
    }
    let listed: Vec<&str> = lines.filter(|l| !l.trim().is_empty()).collect();
    if listed.is_empty() {
        // The one-line form of older builders: nothing to check the files against.
        return CacheState::Stale;
    }
    for file in files {
        let name = file_name(file);
        let Some(line) = listed
            .iter()
            .find(|l| l.split(' ').nth(2) == Some(name.as_str()))
        else {
            return CacheState::Damaged(format!("{KEY_FILE} does not list {name}"));
        };
        let mut parts = line.split(' ');
        let (sum, len) = (parts.next().unwrap_or(""), parts.next().unwrap_or(""));
        match digest(file) {
            Err(e) => return CacheState::Damaged(format!("{name}: {e}")),
            Ok((_, n)) if n.to_string() != len => {
                return CacheState::Damaged(format!("{name} has {n} bytes, the build wrote {len}"));
            }
            Ok((s, _)) if s != sum => {
                return CacheState::Damaged(format!(
                    "{name} has changed since the build (checksum mismatch)"
                ));
            }
            Ok(_) => {}
        }
    }
    CacheState::Valid
}

/// Writes `dir/build.key` for `key` and `files` (every one must be complete).
pub(crate) fn write(dir: &Path, key: &str, files: &[PathBuf]) -> Result<(), NetworkError> {
    let mut text = format!("{key}\n");
    for file in files {
        let (sum, len) = digest(file).map_err(NetworkError::io(file))?;
        text.push_str(&format!("{sum} {len} {}\n", file_name(file)));
    }
    let path = dir.join(KEY_FILE);
    let tmp = dir.join(format!("{KEY_FILE}.tmp{}", std::process::id()));
    std::fs::write(&tmp, text).map_err(NetworkError::io(&tmp))?;
    std::fs::rename(&tmp, &path).map_err(NetworkError::io(&path))
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// The hex SHA-256 and length of a file.
fn digest(path: &Path) -> std::io::Result<(String, u64)> {
    let mut f = std::fs::File::open(path)?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    let mut len = 0u64;
    loop {
        let n = f.read(&mut buf)?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
        len += n as u64;
    }
    Ok((hex(&h.finalize()), len))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_changed_truncated_or_missing_file_is_damage_and_another_key_is_stale() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let files = vec![d.join("a.net.xml"), d.join("a.rou.xml")];
        assert_eq!(check(d, "k1", &files), CacheState::Missing);
        std::fs::write(&files[0], "<net/>\n").unwrap();
        std::fs::write(&files[1], "<routes/>\n").unwrap();
        // Files without a key file: a build killed before it finished.
        assert!(
            matches!(check(d, "k1", &files), CacheState::Damaged(w) if w.contains("did not finish"))
        );
        write(d, "k1", &files).unwrap();
        assert_eq!(check(d, "k1", &files), CacheState::Valid);
        assert_eq!(check(d, "k2", &files), CacheState::Stale);
        std::fs::write(&files[0], "<net/>").unwrap();
        assert!(
            matches!(check(d, "k1", &files), CacheState::Damaged(w) if w.contains("a.net.xml has 6 bytes"))
        );
        std::fs::write(&files[0], "<nat/>\n").unwrap();
        assert!(matches!(check(d, "k1", &files), CacheState::Damaged(w) if w.contains("checksum")));
        std::fs::write(&files[0], "<net/>\n").unwrap();
        assert_eq!(check(d, "k1", &files), CacheState::Valid);
        std::fs::remove_file(&files[1]).unwrap();
        assert!(
            matches!(check(d, "k1", &files), CacheState::Damaged(w) if w.contains("a.rou.xml"))
        );
        // A key file of the one-line form (the key alone) vouches for nothing: built again.
        std::fs::write(d.join(KEY_FILE), "k1\n").unwrap();
        assert_eq!(check(d, "k1", &files), CacheState::Stale);
        assert!(
            std::fs::read_dir(d)
                .unwrap()
                .flatten()
                .all(|e| !e.file_name().to_string_lossy().contains(".tmp"))
        );
    }
}
