//! SUMO provisioning: find a SUMO installation, check its version, and install the pinned
//! PyPI wheel into a project-local directory when there is none.
//!
//! This is the one piece of code the CLI, the tests and the benchmarks use to get at SUMO.
//! Search order: `SUMO_HOME`, then `sumo` on `PATH`, then the project-local install
//! (`<cache>/venv`, see [`crate::cache::project_cache_dir`]). The version must be 1.28.x unless the caller
//! explicitly allows any version.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The SUMO release this project is written and tested against.
pub const PINNED_VERSION: &str = "1.28.0";
/// Version prefix accepted without `allow_any_version`.
pub const ACCEPTED_SERIES: &str = "1.28.";
/// What `install` puts into the project-local virtual environment.
pub const WHEELS: [&str; 3] = ["eclipse-sumo==1.28.0", "traci==1.28.0", "libsumo==1.28.0"];

/// Marker written last by a completed install; its presence makes `install` a no-op.
const INSTALLED_MARKER: &str = ".dreamr-installed";

/// Where SUMO was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// The `SUMO_HOME` environment variable.
    SumoHome,
    /// A `sumo` executable on `PATH`.
    Path,
    /// The project-local install made by [`install`].
    ProjectLocal,
}

impl std::fmt::Display for Source {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Source::SumoHome => "SUMO_HOME",
            Source::Path => "PATH",
            Source::ProjectLocal => "project-local install",
        })
    }
}

/// A located SUMO installation.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Sumo {
    /// `SUMO_HOME`: the directory holding `bin/`, `tools/`, `data/`.
    pub home: PathBuf,
    /// Directory of the executables (`sumo`, `netconvert`, ...).
    pub bin_dir: PathBuf,
    /// Version reported by `sumo --version`, e.g. `1.28.0`.
    pub version: String,
    /// How it was found.
    pub source: Source,
    /// The python interpreter that runs SUMO's tools.
    pub python_exe: PathBuf,
}

impl Sumo {
    /// Path of a SUMO executable (`sumo`, `sumo-gui`, `netconvert`, `netgenerate`, `duarouter`).
    pub fn binary(&self, name: &str) -> PathBuf {
        self.bin_dir.join(name)
    }

    /// Path of one of SUMO's python tools, relative to `$SUMO_HOME/tools`.
    pub fn tool(&self, rel: &str) -> PathBuf {
        self.home.join("tools").join(rel)
    }

    /// A python interpreter that can run SUMO's tools (sumolib importable through `SUMO_HOME`).
    pub fn python(&self) -> PathBuf {
        self.python_exe.clone()
    }

    /// The environment SUMO's programs run with: `SUMO_HOME`, and, when the installation
    /// ships PROJ's data (the PyPI wheel's `data/proj/proj.db`), `PROJ_DATA` and `PROJ_LIB`
    /// (the name PROJ before 9.1 reads) pointing at it. Without them the wheel's bundled PROJ
    /// looks for `proj.db` where it was built, prints `pj_obj_create: Cannot find proj.db`
    /// for every projected network and cannot transform coordinates.
    pub fn env(&self) -> Vec<(&'static str, OsString)> {
        let mut env = vec![("SUMO_HOME", self.home.clone().into_os_string())];
        if let Some(proj) = self.proj_data() {
            env.push(("PROJ_DATA", proj.clone().into_os_string()));
            env.push(("PROJ_LIB", proj.into_os_string()));
        }
        env
    }

    /// The installation's PROJ data directory (`data/proj` holding `proj.db`), if it has one.
    pub fn proj_data(&self) -> Option<PathBuf> {
        let dir = self.home.join("data").join("proj");
        dir.join("proj.db").is_file().then_some(dir)
    }

    /// A command for a SUMO executable, with [`Sumo::env`] set in its environment.
    pub fn command(&self, name: &str) -> Command {
        let mut c = Command::new(self.binary(name));
        c.envs(self.env());
        c
    }

    /// A command running one of SUMO's python tools with [`Sumo::python`], `SUMO_HOME` set.
    pub fn tool_command(&self, rel: &str) -> Command {
        let mut c = Command::new(self.python());
        c.arg(self.tool(rel)).envs(self.env());
        let tools = self.home.join("tools");
        let pythonpath = match std::env::var_os("PYTHONPATH") {
            Some(old) if !old.is_empty() => {
                let mut p = OsString::from(tools);
                p.push(":");
                p.push(old);
                p
            }
            _ => tools.into_os_string(),
        };
        c.env("PYTHONPATH", pythonpath);
        c
    }
}

/// Options for [`locate`].
#[derive(Debug, Clone, Default)]
pub struct LocateOptions {
    /// Accept a SUMO whose version is not 1.28.x (also enabled by `DREAMR_ALLOW_ANY_SUMO=1`).
    pub allow_any_version: bool,
}

impl LocateOptions {
    fn any_version(&self) -> bool {
        self.allow_any_version || std::env::var("DREAMR_ALLOW_ANY_SUMO").is_ok_and(|v| v == "1")
    }
}

/// Errors of SUMO provisioning. Each message says what to do.
#[derive(Debug, thiserror::Error)]
pub enum SumoError {
    /// No SUMO anywhere.
    #[error(
        "SUMO not found (SUMO_HOME unset, no `sumo` on PATH, no project-local install in {local})"
    )]
    NotFound {
        /// Where the project-local install would be.
        local: PathBuf,
    },
    /// `SUMO_HOME` set but holds no SUMO.
    #[error("SUMO_HOME={home} has no bin/sumo")]
    BadSumoHome {
        /// The value of SUMO_HOME.
        home: PathBuf,
    },
    /// The found SUMO has the wrong version.
    #[error("found SUMO {found} at {path} (via {source_}), but dreamr needs {ACCEPTED_SERIES}x")]
    WrongVersion {
        /// The version the binary reported.
        found: String,
        /// The binary.
        path: PathBuf,
        /// How it was found.
        source_: Source,
    },
    /// `sumo --version` failed or printed nothing recognisable.
    #[error("could not read the version of {path}: {detail}")]
    Version {
        /// The binary.
        path: PathBuf,
        /// What went wrong.
        detail: String,
    },
    /// No usable python.
    #[error("no python 3 found to install SUMO (tried {tried})")]
    NoPython {
        /// Interpreters tried.
        tried: String,
    },
    /// Creating the virtual environment failed.
    #[error("could not create a python virtual environment in {dir}: {detail}")]
    Venv {
        /// Target directory.
        dir: PathBuf,
        /// Last output lines.
        detail: String,
    },
    /// pip failed (registry unreachable, wheel missing for this platform ...).
    #[error("pip could not install {what}: {detail}")]
    Pip {
        /// Requirements.
        what: String,
        /// Last output lines.
        detail: String,
    },
    /// Another process holds the install lock for too long.
    #[error("timed out waiting for another install to finish (lock file {0})")]
    LockTimeout(PathBuf),
    /// Filesystem error.
    #[error("{context}")]
    Io {
        /// What was being done.
        context: String,
        /// The error.
        #[source]
        source: std::io::Error,
    },
}

impl SumoError {
    /// What the user can do about it.
    pub fn fix(&self) -> String {
        match self {
            SumoError::NotFound { .. } => "run `dreamr sumo install`, or set SUMO_HOME".into(),
            SumoError::BadSumoHome { .. } => {
                format!("point SUMO_HOME at a SUMO {PINNED_VERSION} install or unset it")
            }
            SumoError::WrongVersion { .. } => format!(
                "set SUMO_HOME to a SUMO {PINNED_VERSION} (`dreamr sumo install` makes one project-locally and prints it), or pass --allow-any-sumo-version (DREAMR_ALLOW_ANY_SUMO=1) to try this one"
            ),
            SumoError::Version { .. } => format!(
                "check that this SUMO runs (`sumo --version`), or set SUMO_HOME to a SUMO {PINNED_VERSION}"
            ),
            SumoError::NoPython { .. } => "install python3 with pip and venv (Debian: apt install python3-pip python3-venv) or set DREAMR_PYTHON".into(),
            SumoError::Venv { .. } => "install python3-venv (or set DREAMR_PYTHON)".into(),
            SumoError::Pip { .. } => {
                "check that the package registry is reachable (PIP_INDEX_URL selects another)".into()
            }
            SumoError::LockTimeout(p) => {
                format!("remove {} if no install is running", p.display())
            }
            SumoError::Io { .. } => {
                "check that the cache directory can be written (DREAMR_CACHE_DIR selects another)".into()
            }
        }
    }
}

fn io_err(context: impl Into<String>) -> impl FnOnce(std::io::Error) -> SumoError {
    let context = context.into();
    move |source| SumoError::Io { context, source }
}

/// The project-local virtual environment holding the pinned wheels.
pub fn local_venv() -> PathBuf {
    crate::cache::project_cache_dir().join("venv")
}

/// Finds SUMO: `SUMO_HOME`, then `PATH`, then the project-local install; checks the version.
pub fn locate(opts: &LocateOptions) -> Result<Sumo, SumoError> {
    let found = find_candidate()?;
    let Some((bin_dir, home, source)) = found else {
        return Err(SumoError::NotFound {
            local: local_venv(),
        });
    };
    let sumo_bin = bin_dir.join("sumo");
    let version = read_version(&sumo_bin, &home)?;
    if !version.starts_with(ACCEPTED_SERIES) && !opts.any_version() {
        return Err(SumoError::WrongVersion {
            found: version,
            path: sumo_bin,
            source_: source,
        });
    }
    let python_exe = match source {
        Source::ProjectLocal => local_venv().join("bin").join("python"),
        _ => system_python().unwrap_or_else(|| PathBuf::from("python3")),
    };
    Ok(Sumo {
        home,
        bin_dir,
        version,
        source,
        python_exe,
    })
}

/// Finds SUMO as [`locate`] does, and installs the pinned wheel project-locally when none is found.
pub fn locate_or_install(opts: &LocateOptions) -> Result<Sumo, SumoError> {
    match locate(opts) {
        Err(SumoError::NotFound { .. }) => {
            install(&mut std::io::stderr())?;
            locate(opts)
        }
        other => other,
    }
}

/// The (bin dir, SUMO_HOME, source) of the first candidate in search order.
fn find_candidate() -> Result<Option<(PathBuf, PathBuf, Source)>, SumoError> {
    if let Some(home) = std::env::var_os("SUMO_HOME").filter(|h| !h.is_empty()) {
        let home = PathBuf::from(home);
        let bin = home.join("bin");
        if !is_executable(&bin.join("sumo")) {
            return Err(SumoError::BadSumoHome { home });
        }
        return Ok(Some((bin, home, Source::SumoHome)));
    }
    if let Some(exe) = find_on_path("sumo") {
        let (bin, home) = home_of_path_binary(&exe);
        return Ok(Some((bin, home, Source::Path)));
    }
    Ok(local_home().map(|home| (home.join("bin"), home, Source::ProjectLocal)))
}

/// SUMO_HOME inside the project-local venv, if a completed install is there.
fn local_home() -> Option<PathBuf> {
    let venv = local_venv();
    if !venv.join(INSTALLED_MARKER).exists() {
        return None;
    }
    let lib = venv.join("lib");
    let mut entries: Vec<PathBuf> = std::fs::read_dir(&lib)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    entries.sort();
    entries
        .into_iter()
        .map(|p| p.join("site-packages").join("sumo"))
        .find(|home| is_executable(&home.join("bin").join("sumo")))
}

/// For a `sumo` found on PATH, the directory of the real binaries and SUMO_HOME.
///
/// Handles a plain install (`<home>/bin/sumo`), Debian (`/usr/bin/sumo`, `/usr/share/sumo`) and a
/// pip wheel's entry-point script (`<venv>/bin/sumo`, binaries in `site-packages/sumo/bin`).
fn home_of_path_binary(exe: &Path) -> (PathBuf, PathBuf) {
    let exe = std::fs::canonicalize(exe).unwrap_or_else(|_| exe.to_path_buf());
    let bin = exe.parent().map(Path::to_path_buf).unwrap_or_default();
    let parent = bin.parent().map(Path::to_path_buf).unwrap_or_default();
    if parent.join("tools").is_dir() {
        return (bin, parent);
    }
    let share = parent.join("share").join("sumo");
    if share.join("tools").is_dir() {
        return (bin, share);
    }
    if let Ok(lib) = std::fs::read_dir(parent.join("lib")) {
        for entry in lib.flatten() {
            let home = entry.path().join("site-packages").join("sumo");
            if is_executable(&home.join("bin").join("sumo")) {
                return (home.join("bin"), home);
            }
        }
    }
    (bin, parent)
}

fn find_on_path(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(name))
        .find(|p| is_executable(p))
}

fn is_executable(p: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt as _;
    std::fs::metadata(p).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
}

/// Runs `sumo --version` (bounded in time) and extracts `X.Y.Z`.
fn read_version(sumo_bin: &Path, home: &Path) -> Result<String, SumoError> {
    let err = |detail: String| SumoError::Version {
        path: sumo_bin.to_path_buf(),
        detail,
    };
    let mut child = Command::new(sumo_bin)
        .arg("--version")
        .env("SUMO_HOME", home)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| err(e.to_string()))?;
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        match child.try_wait() {
            Ok(Some(_)) => break,
            Ok(None) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(20)),
            Ok(None) => {
                let _ = child.kill();
                let _ = child.wait();
                return Err(err("`sumo --version` did not finish within 30 s".into()));
            }
            Err(e) => return Err(err(e.to_string())),
        }
    }
    let out = child.wait_with_output().map_err(|e| err(e.to_string()))?;
    let text = String::from_utf8_lossy(&out.stdout);
    parse_version(&text).ok_or_else(|| {
        let first = text.lines().next().unwrap_or("").trim().to_string();
        err(format!("unrecognised output {first:?}"))
    })
}

/// Extracts the version from the first line of `sumo --version`.
///
/// Accepts `Eclipse SUMO sumo 1.28.0`, `Eclipse SUMO sumo Version 1.8.0`, `... v1_8_0+0123`.
pub fn parse_version(text: &str) -> Option<String> {
    let first = text.lines().next()?;
    first.split_whitespace().find_map(|tok| {
        let tok = tok.trim_start_matches('v').split(['+', '-']).next()?;
        let tok = tok.replace('_', ".");
        let parts: Vec<&str> = tok.split('.').collect();
        let ok = parts.len() >= 2
            && parts
                .iter()
                .all(|p| !p.is_empty() && p.bytes().all(|b| b.is_ascii_digit()));
        ok.then_some(tok)
    })
}

/// A python 3 interpreter: `DREAMR_PYTHON`, else `python3`, else `python` on PATH.
fn system_python() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("DREAMR_PYTHON").filter(|p| !p.is_empty()) {
        return Some(PathBuf::from(p));
    }
    find_on_path("python3").or_else(|| find_on_path("python"))
}

/// Installs the pinned SUMO wheel (and traci, libsumo) into the project-local venv.
///
/// Idempotent: when a completed install is present it only says so. Progress and pip's own
/// output go to `log` and stderr. Safe against concurrent callers (a lock file).
pub fn install(log: &mut dyn std::io::Write) -> Result<Sumo, SumoError> {
    let venv = local_venv();
    let cache = crate::cache::project_cache_dir();
    std::fs::create_dir_all(&cache).map_err(io_err(format!("creating {}", cache.display())))?;
    let lock_path = cache.join("install.lock");
    let _lock =
        crate::lock::FileLock::acquire(&lock_path, Duration::from_secs(30 * 60)).map_err(|e| {
            if e.kind() == std::io::ErrorKind::TimedOut {
                SumoError::LockTimeout(lock_path.clone())
            } else {
                io_err(format!("creating {}", lock_path.display()))(e)
            }
        })?;
    if venv.join(INSTALLED_MARKER).exists() {
        let _ = writeln!(
            log,
            "SUMO {PINNED_VERSION} already installed in {}",
            venv.display()
        );
        return locate_local();
    }
    let python = system_python().ok_or_else(|| SumoError::NoPython {
        tried: "DREAMR_PYTHON, python3, python".into(),
    })?;
    let _ = writeln!(
        log,
        "[1/2] creating a python virtual environment in {}",
        venv.display()
    );
    if venv.exists() {
        std::fs::remove_dir_all(&venv).map_err(io_err(format!(
            "removing the incomplete {}",
            venv.display()
        )))?;
    }
    let out = run_captured(Command::new(&python).args(["-m", "venv"]).arg(&venv), false).map_err(
        |e| SumoError::NoPython {
            tried: format!("{} ({e})", python.display()),
        },
    )?;
    if !out.0 {
        return Err(SumoError::Venv {
            dir: venv,
            detail: out.1,
        });
    }
    let pip = venv.join("bin").join("pip");
    let _ = writeln!(
        log,
        "[2/2] pip install {} (about 200 MB download)",
        WHEELS.join(" ")
    );
    let mut cmd = Command::new(&pip);
    cmd.args([
        "install",
        "--disable-pip-version-check",
        "--progress-bar",
        "on",
    ])
    .args(WHEELS);
    let out = run_captured(&mut cmd, true).map_err(|e| SumoError::Pip {
        what: WHEELS.join(" "),
        detail: e.to_string(),
    })?;
    if !out.0 {
        return Err(SumoError::Pip {
            what: WHEELS.join(" "),
            detail: out.1,
        });
    }
    std::fs::write(
        venv.join(INSTALLED_MARKER),
        format!("{}\n", WHEELS.join("\n")),
    )
    .map_err(io_err("writing the install marker"))?;
    let sumo = locate_local()?;
    let _ = writeln!(
        log,
        "installed SUMO {} in {}",
        sumo.version,
        sumo.home.display()
    );
    Ok(sumo)
}

/// The project-local install, version-checked.
fn locate_local() -> Result<Sumo, SumoError> {
    let home = local_home().ok_or(SumoError::NotFound {
        local: local_venv(),
    })?;
    let bin_dir = home.join("bin");
    let version = read_version(&bin_dir.join("sumo"), &home)?;
    let python_exe = local_venv().join("bin").join("python");
    Ok(Sumo {
        home,
        bin_dir,
        version,
        source: Source::ProjectLocal,
        python_exe,
    })
}

/// Runs a command; with `show` its stdout/stderr pass through to ours (pip's progress bar),
/// stderr is always kept for the error message. Returns (success, last lines of stderr).
fn run_captured(cmd: &mut Command, show: bool) -> std::io::Result<(bool, String)> {
    cmd.stdin(Stdio::null()).stderr(Stdio::piped());
    if show {
        cmd.stdout(Stdio::inherit());
    } else {
        cmd.stdout(Stdio::piped());
    }
    let out = cmd.output()?;
    let err = String::from_utf8_lossy(&out.stderr);
    if show {
        eprint!("{err}");
    }
    let tail: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    let tail = tail[tail.len().saturating_sub(2)..].join(" | ");
    Ok((out.status.success(), tail))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_version_lines_of_several_releases() {
        assert_eq!(
            parse_version("Eclipse SUMO sumo 1.28.0\n Build features: x").as_deref(),
            Some("1.28.0")
        );
        assert_eq!(
            parse_version("Eclipse SUMO sumo Version 1.8.0\n").as_deref(),
            Some("1.8.0")
        );
        assert_eq!(
            parse_version("Eclipse SUMO sumo Version v1_8_0+0123-abc").as_deref(),
            Some("1.8.0")
        );
        assert_eq!(
            parse_version("SUMO sumo Version 1.19.0\n").as_deref(),
            Some("1.19.0")
        );
        assert_eq!(parse_version("hello world"), None);
        assert_eq!(parse_version(""), None);
    }

    #[test]
    fn tool_command_sets_sumo_home() {
        let s = Sumo {
            home: PathBuf::from("/opt/sumo"),
            bin_dir: PathBuf::from("/opt/sumo/bin"),
            version: "1.28.0".into(),
            source: Source::SumoHome,
            python_exe: PathBuf::from("/usr/bin/python3"),
        };
        assert_eq!(
            s.binary("netconvert"),
            PathBuf::from("/opt/sumo/bin/netconvert")
        );
        assert_eq!(
            s.tool("randomTrips.py"),
            PathBuf::from("/opt/sumo/tools/randomTrips.py")
        );
        let c = s.tool_command("randomTrips.py");
        assert_eq!(c.get_program(), "/usr/bin/python3");
        let home = c
            .get_envs()
            .find(|(k, _)| *k == "SUMO_HOME")
            .and_then(|(_, v)| v);
        assert_eq!(home, Some(std::ffi::OsStr::new("/opt/sumo")));
    }

    #[test]
    fn proj_data_is_set_only_when_the_installation_ships_it() {
        let dir = tempfile::tempdir().unwrap();
        let s = Sumo {
            home: dir.path().to_path_buf(),
            bin_dir: dir.path().join("bin"),
            version: "1.28.0".into(),
            source: Source::SumoHome,
            python_exe: PathBuf::from("/usr/bin/python3"),
        };
        let names = |s: &Sumo| s.env().into_iter().map(|(k, _)| k).collect::<Vec<_>>();
        assert_eq!(names(&s), ["SUMO_HOME"]);
        let proj = dir.path().join("data").join("proj");
        std::fs::create_dir_all(&proj).unwrap();
        std::fs::write(proj.join("proj.db"), b"").unwrap();
        assert_eq!(names(&s), ["SUMO_HOME", "PROJ_DATA", "PROJ_LIB"]);
        let c = s.command("sumo");
        let env = |k: &str| c.get_envs().find(|(n, _)| *n == k).and_then(|(_, v)| v);
        assert_eq!(env("PROJ_DATA"), Some(proj.as_os_str()));
        assert_eq!(env("PROJ_LIB"), Some(proj.as_os_str()));
    }
}
