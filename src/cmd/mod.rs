//! One module per subcommand area; each owns its clap arguments and its `run` function.

pub mod eta_check;
pub mod grid;
pub mod networks;
pub mod policies;
pub mod run;
pub mod sumo;
pub mod sweep;
pub mod tradeoff;

use dreamr_planner::params::{Params, ParamsError};
use std::path::Path;

/// Where solved policies are cached: `policies/` in the project cache (see
/// [`dreamr_networks::cache::project_cache_dir`]).
pub fn policy_cache_dir() -> std::path::PathBuf {
    dreamr_networks::cache::project_cache_dir().join("policies")
}

/// The policy cache in `dir`, with the temporaries of saves that were killed (`.tmp<PID>` of
/// a dead process) removed first.
pub fn policy_cache(dir: impl Into<std::path::PathBuf>) -> dreamr_planner::policy::PolicyCache {
    let dir = dir.into();
    dreamr_networks::cache::remove_stale_temporaries(&dir);
    dreamr_planner::policy::PolicyCache::new(dir)
}

/// The planner parameters of `path` (TOML), or the paper's.
pub fn load_params(path: Option<&Path>) -> anyhow::Result<Params> {
    match path {
        // A file that cannot be read names itself; the others are named here.
        Some(p) => Params::load(p).map_err(|e| match e {
            ParamsError::Io { .. } => anyhow::Error::new(e),
            e => anyhow::Error::new(e).context(format!("planner parameters {}", p.display())),
        }),
        None => Ok(Params::paper()),
    }
}

/// Parses a value in [0, 1] (alpha), so a bad flag fails before SUMO or a solver starts.
pub fn unit_interval(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("expected a number in [0, 1], found {s:?}"))?;
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("must be in [0, 1], found {v}"))
    }
}

/// A finite number in `lo..=hi` (`lo` itself excluded when `open`), so `nan`, `inf` and
/// absurd values fail on the command line (exit 2) before any work.
fn number_in(s: &str, lo: f64, hi: f64, open: bool, unit: &str) -> Result<f64, String> {
    let range = if open {
        format!("({lo}, {hi}]")
    } else {
        format!("[{lo}, {hi}]")
    };
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("expected a number of {unit} in {range}, found {s:?}"))?;
    let low_ok = if open { v > lo } else { v >= lo };
    if v.is_finite() && low_ok && v <= hi {
        Ok(v)
    } else {
        Err(format!(
            "expected a finite number of {unit} in {range}, found {v}"
        ))
    }
}

/// Minutes of an episode: more than 0, at most a week.
pub fn minutes(s: &str) -> Result<f64, String> {
    number_in(s, 0.0, 7.0 * 24.0 * 60.0, true, "minutes")
}

/// A duration in seconds, more than 0, at most a day (an epoch, a pickup stop).
pub fn positive_seconds(s: &str) -> Result<f64, String> {
    number_in(s, 0.0, 86_400.0, true, "seconds")
}

/// A duration in seconds, 0 allowed, at most a week (a warm-up, a replanning period).
pub fn seconds(s: &str) -> Result<f64, String> {
    number_in(s, 0.0, 7.0 * 86_400.0, false, "seconds")
}

/// A wall-clock delay in milliseconds, 0 to 1 minute.
pub fn millis(s: &str) -> Result<f64, String> {
    number_in(s, 0.0, 60_000.0, false, "milliseconds")
}

/// A length in metres, more than 0, at most 100 km.
pub fn metres(s: &str) -> Result<f64, String> {
    number_in(s, 0.0, 100_000.0, true, "metres")
}

/// Checks, before any work, that `dir` (given as `flag`) is, or can be created as, a
/// directory this process can write: its nearest existing ancestor is a directory and a file
/// can be created in it. Nothing is created.
pub fn check_out_dir(flag: &str, dir: &Path) -> anyhow::Result<()> {
    let shown = dir.display();
    let mut existing = dir;
    while !existing.as_os_str().is_empty() && !existing.exists() {
        existing = existing.parent().unwrap_or(Path::new(""));
    }
    let existing = if existing.as_os_str().is_empty() {
        Path::new(".")
    } else {
        existing
    };
    if !existing.is_dir() {
        let problem = if existing == dir {
            format!("{flag} {shown} is a file, not a directory")
        } else {
            format!(
                "{flag} {shown} cannot be a directory: {} is a file",
                existing.display()
            )
        };
        return crate::fix::invalid(
            problem,
            format!("give {flag} a directory (created if missing), or move the file away"),
        );
    }
    let probe = existing.join(format!(".dreamr-write-check.tmp{}", std::process::id()));
    match std::fs::File::create(&probe) {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => crate::fix::invalid(
            format!(
                "{flag} {shown} cannot be written ({}: {e})",
                existing.display()
            ),
            format!("give {flag} a directory you can write to"),
        ),
    }
}

/// Checks, before any work, that `file` (given as `flag`) can be created: not a directory,
/// and its directory writable (see [`check_out_dir`]).
pub fn check_out_file(flag: &str, file: &Path) -> anyhow::Result<()> {
    if file.is_dir() {
        return crate::fix::invalid(
            format!("{flag} {} is a directory, not a file", file.display()),
            format!("give {flag} a file name"),
        );
    }
    match file.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(dir) => check_out_dir(&format!("{flag}'s directory"), dir),
        None => check_out_dir(flag, Path::new(".")),
    }
}

/// Checks, before any work, that `--gui` can open a window.
pub fn check_display() -> anyhow::Result<()> {
    let set = |v: &str| std::env::var_os(v).is_some_and(|s| !s.is_empty());
    if set("DISPLAY") || set("WAYLAND_DISPLAY") {
        return Ok(());
    }
    crate::fix::invalid(
        "--gui needs a display: set DISPLAY or run under xvfb-run (neither DISPLAY nor WAYLAND_DISPLAY is set)",
        "set DISPLAY to your X display (e.g. DISPLAY=:0), or run under a virtual one: `xvfb-run -a -s \"-screen 0 1280x1024x24\" dreamr run --gui`; or leave out --gui (headless)",
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_must_be_finite_and_in_range() {
        assert_eq!(minutes("3"), Ok(3.0));
        for bad in ["nan", "inf", "-1", "0", "1e309", "x", "1e9"] {
            assert!(minutes(bad).is_err(), "{bad}");
        }
        assert_eq!(seconds("0"), Ok(0.0));
        assert!(seconds("NaN").is_err());
        assert!(positive_seconds("0").is_err());
        assert!(metres("inf").is_err());
    }

    #[test]
    fn out_paths_are_checked_without_creating_anything() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("f");
        std::fs::write(&file, "x").unwrap();
        let e = check_out_dir("--out", &file).unwrap_err();
        assert!(e.to_string().contains("is a file, not a directory"), "{e}");
        let e = check_out_dir("--out", &file.join("sub")).unwrap_err();
        assert!(e.to_string().contains("cannot be a directory"), "{e}");
        let fresh = dir.path().join("a/b");
        check_out_dir("--out", &fresh).unwrap();
        assert!(!dir.path().join("a").exists());
        assert!(check_out_file("--out", dir.path()).is_err());
        check_out_file("--out", &dir.path().join("e.json")).unwrap();
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
