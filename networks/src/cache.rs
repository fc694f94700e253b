//! The project's cache directory (the project-local SUMO, built networks, solved policies),
//! chosen at run time so that an installed or copied binary never writes into the source tree
//! it was built in.
//!
//! In order: `DREAMR_CACHE_DIR`; else `.dreamr/` of the dreamr checkout the current directory
//! is inside (the nearest directory upwards holding this project's workspace `Cargo.toml`);
//! else the platform's cache directory (`$XDG_CACHE_HOME/dreamr` or `~/.cache/dreamr`;
//! `~/Library/Caches/dreamr` on macOS).

use std::ffi::OsString;
use std::path::{Path, PathBuf};

/// The environment variable that names the cache directory.
pub const CACHE_DIR_ENV: &str = "DREAMR_CACHE_DIR";

/// The cache directory's name inside a checkout (git-ignored).
pub const CHECKOUT_CACHE: &str = ".dreamr";

/// The project's cache directory for this process (see the module doc).
pub fn project_cache_dir() -> PathBuf {
    let cwd = std::env::current_dir().ok();
    resolve(&Env::from_process(), cwd.as_deref())
}

/// The root of the dreamr checkout that `dir` is inside: the nearest directory from `dir`
/// upwards whose `Cargo.toml` is this project's workspace manifest.
pub fn checkout_root(dir: &Path) -> Option<PathBuf> {
    dir.ancestors()
        .find(|d| is_project_manifest(&d.join("Cargo.toml")))
        .map(Path::to_path_buf)
}

/// The root of the checkout the current directory is inside, if any.
pub fn current_checkout() -> Option<PathBuf> {
    checkout_root(&std::env::current_dir().ok()?)
}

/// Whether `path` is dreamr's workspace manifest: a `[workspace]` whose root package is
/// `dreamr` (any other Cargo project, or a member crate's manifest, is not).
fn is_project_manifest(path: &Path) -> bool {
    let Ok(text) = std::fs::read_to_string(path) else {
        return false;
    };
    let Ok(doc) = text.parse::<toml::Table>() else {
        return false;
    };
    let package = doc.get("package").and_then(|p| p.get("name"));
    doc.contains_key("workspace") && package.and_then(|n| n.as_str()) == Some("dreamr")
}

/// The environment the choice reads (a value, so tests need not change the process's).
#[derive(Debug, Clone, Default)]
struct Env {
    cache_dir: Option<OsString>,
    xdg_cache_home: Option<OsString>,
    home: Option<OsString>,
}

impl Env {
    fn from_process() -> Env {
        let var = |k: &str| std::env::var_os(k).filter(|v| !v.is_empty());
        Env {
            cache_dir: var(CACHE_DIR_ENV),
            xdg_cache_home: var("XDG_CACHE_HOME"),
            home: var("HOME"),
        }
    }
}

fn resolve(env: &Env, cwd: Option<&Path>) -> PathBuf {
    if let Some(dir) = &env.cache_dir {
        return PathBuf::from(dir);
    }
    if let Some(root) = cwd.and_then(checkout_root) {
        return root.join(CHECKOUT_CACHE);
    }
    platform_cache(env).join("dreamr")
}

/// The platform's per-user cache directory (the temp dir when there is no home).
fn platform_cache(env: &Env) -> PathBuf {
    if cfg!(target_os = "macos")
        && let Some(home) = &env.home
    {
        return Path::new(home).join("Library").join("Caches");
    }
    match (&env.xdg_cache_home, &env.home) {
        (Some(xdg), _) if Path::new(xdg).is_absolute() => PathBuf::from(xdg),
        (_, Some(home)) => Path::new(home).join(".cache"),
        _ => std::env::temp_dir(),
    }
}

/// How old a temporary file must be to be removed even when a process of its PID is alive
/// (the PID reused): no save takes longer than a few seconds.
const STALE_TEMPORARY_AGE: std::time::Duration = std::time::Duration::from_secs(3600);

/// Removes the temporary files (`<name>.tmp<PID>`) that a process killed while saving a cache
/// entry left in `dir`: those whose process is gone, or older than an hour. Returns the
/// files removed (each is logged too).
pub fn remove_stale_temporaries(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut removed = Vec::new();
    for e in entries.flatten() {
        let path = e.path();
        let Some(pid) = temporary_pid(&path) else {
            continue;
        };
        let old = e
            .metadata()
            .and_then(|m| m.modified())
            .is_ok_and(|t| t.elapsed().is_ok_and(|age| age > STALE_TEMPORARY_AGE));
        if (old || !process_alive(pid)) && std::fs::remove_file(&path).is_ok() {
            tracing::info!("removed {}, left by an interrupted save", path.display());
            removed.push(path);
        }
    }
    removed
}

/// The PID of a `<name>.tmp<PID>` file name.
fn temporary_pid(path: &Path) -> Option<u32> {
    let name = path.file_name()?.to_str()?;
    let (_, pid) = name.rsplit_once(".tmp")?;
    if pid.is_empty() || !pid.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    pid.parse().ok()
}

/// Whether a process of that PID runs (this one's own counts); `true` where `/proc` cannot
/// tell, so only the age removes files there.
pub fn process_alive(pid: u32) -> bool {
    if pid == std::process::id() {
        return true;
    }
    if !Path::new("/proc/self").exists() {
        return true;
    }
    Path::new(&format!("/proc/{pid}")).exists()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn checkout(dir: &Path) {
        std::fs::write(
            dir.join("Cargo.toml"),
            "[workspace]\nmembers = [\".\"]\n\n[package]\nname = \"dreamr\"\n",
        )
        .unwrap();
    }

    #[test]
    fn the_variable_wins_over_the_checkout_and_the_platform() {
        let dir = tempfile::tempdir().unwrap();
        checkout(dir.path());
        let env = Env {
            cache_dir: Some("/elsewhere/cache".into()),
            home: Some("/home/u".into()),
            ..Env::default()
        };
        assert_eq!(
            resolve(&env, Some(dir.path())),
            Path::new("/elsewhere/cache")
        );
    }

    #[test]
    fn inside_a_checkout_the_cache_is_its_dreamr_directory() {
        let dir = tempfile::tempdir().unwrap();
        checkout(dir.path());
        let deep = dir.path().join("bridge").join("src");
        std::fs::create_dir_all(&deep).unwrap();
        // A member crate's manifest on the way up is not the workspace's.
        std::fs::write(
            dir.path().join("bridge/Cargo.toml"),
            "[package]\nname = \"dreamr-bridge\"\n",
        )
        .unwrap();
        let env = Env {
            home: Some("/home/u".into()),
            ..Env::default()
        };
        assert_eq!(resolve(&env, Some(&deep)), dir.path().join(".dreamr"));
        assert_eq!(checkout_root(&deep).as_deref(), Some(dir.path()));
    }

    #[test]
    fn outside_a_checkout_the_platform_cache_is_used() {
        let dir = tempfile::tempdir().unwrap();
        // Another project's workspace is not a dreamr checkout.
        std::fs::write(
            dir.path().join("Cargo.toml"),
            "[workspace]\n\n[package]\nname = \"other\"\n",
        )
        .unwrap();
        assert_eq!(checkout_root(dir.path()), None);
        let env = Env {
            home: Some("/home/u".into()),
            ..Env::default()
        };
        let expected = if cfg!(target_os = "macos") {
            PathBuf::from("/home/u/Library/Caches/dreamr")
        } else {
            PathBuf::from("/home/u/.cache/dreamr")
        };
        assert_eq!(resolve(&env, Some(dir.path())), expected);
        if !cfg!(target_os = "macos") {
            let xdg = Env {
                xdg_cache_home: Some("/xdg".into()),
                ..env.clone()
            };
            assert_eq!(resolve(&xdg, None), Path::new("/xdg/dreamr"));
            // A relative XDG_CACHE_HOME is invalid per the spec and ignored.
            let rel = Env {
                xdg_cache_home: Some("rel".into()),
                ..env
            };
            assert_eq!(resolve(&rel, None), Path::new("/home/u/.cache/dreamr"));
        }
    }

    #[test]
    fn temporaries_of_dead_processes_are_removed_and_others_kept() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let own = d.join(format!("p.tmp{}", std::process::id()));
        let dead = d.join(format!("q.dpol.tmp{}", u32::MAX - 1));
        for p in [&own, &dead, &d.join("r.dpol"), &d.join("s.tmpx1")] {
            std::fs::write(p, "x").unwrap();
        }
        let removed = remove_stale_temporaries(d);
        if Path::new("/proc/self").exists() {
            assert_eq!(removed, vec![dead.clone()]);
            assert!(!dead.exists());
        }
        assert!(own.exists() && d.join("r.dpol").exists() && d.join("s.tmpx1").exists());
        assert_eq!(temporary_pid(Path::new("a.tmp12")), Some(12));
        assert_eq!(temporary_pid(Path::new("a.tmp")), None);
    }

    #[test]
    fn this_source_tree_is_a_checkout() {
        let here = Path::new(env!("CARGO_MANIFEST_DIR"));
        let root = checkout_root(here).expect("networks/ is inside the dreamr workspace");
        assert!(root.join("networks").is_dir());
    }
}
