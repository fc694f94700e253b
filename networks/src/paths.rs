//! Where the builder reads data and writes networks.
//!
//! Data: the `--data-dir` flag, else `DREAMR_OSM_DIR`, else `../shared/data/osm` next to the
//! root of the checkout the current directory is inside (next to the current directory
//! outside a checkout). Output: `<project cache>/networks/<name>/`, see
//! [`crate::cache::project_cache_dir`].

use std::path::{Path, PathBuf};

/// The environment variable naming the OSM data directory.
pub const DATA_DIR_ENV: &str = "DREAMR_OSM_DIR";

/// The data directory: `flag`, else `DREAMR_OSM_DIR`, else [`default_data_dir`].
pub fn data_dir(flag: Option<&Path>) -> PathBuf {
    if let Some(dir) = flag {
        return dir.to_path_buf();
    }
    if let Some(dir) = std::env::var_os(DATA_DIR_ENV).filter(|d| !d.is_empty()) {
        return PathBuf::from(dir);
    }
    default_data_dir()
}

/// `../shared/data/osm` relative to the checkout root (or to the current directory outside a
/// checkout), found at run time.
pub fn default_data_dir() -> PathBuf {
    let base = crate::cache::current_checkout()
        .or_else(|| std::env::current_dir().ok())
        .unwrap_or_default();
    base.join("..").join("shared").join("data").join("osm")
}

/// The directory holding all built networks: `cache` if given, else `<project cache>/networks`.
pub fn networks_dir(cache: Option<&Path>) -> PathBuf {
    match cache {
        Some(dir) => dir.to_path_buf(),
        None => crate::cache::project_cache_dir().join("networks"),
    }
}

/// A data file of a recipe: absolute paths stay, relative ones are taken inside `data_dir`.
pub fn data_file(data_dir: &Path, file: &Path) -> PathBuf {
    if file.is_absolute() {
        file.to_path_buf()
    } else {
        data_dir.join(file)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flag_wins_and_relative_files_go_into_the_data_dir() {
        let flag = Path::new("/data/here");
        assert_eq!(data_dir(Some(flag)), flag);
        assert_eq!(
            data_file(flag, Path::new("a.osm.xml.gz")),
            Path::new("/data/here/a.osm.xml.gz")
        );
        assert_eq!(
            data_file(flag, Path::new("/abs/b.net.xml")),
            Path::new("/abs/b.net.xml")
        );
        assert!(default_data_dir().ends_with("shared/data/osm"));
    }
}
