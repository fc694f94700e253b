//! Shared fixtures for the integration tests: finding (or installing) SUMO once per test binary.

use std::sync::OnceLock;

/// The SUMO to test against, or `None` (after printing a visible skip) when there is none.
///
/// With `REQUIRE_SUMO=1` a missing SUMO panics, so CI fails instead of skipping. When SUMO is not
/// found the pinned wheel is installed project-locally first, so a fresh machine needs no manual
/// set-up.
pub fn sumo() -> Option<dreamr_networks::sumo::Sumo> {
    static SUMO: OnceLock<Result<dreamr_networks::sumo::Sumo, String>> = OnceLock::new();
    let found = SUMO.get_or_init(|| {
        let opts = dreamr_networks::sumo::LocateOptions::default();
        dreamr_networks::sumo::locate_or_install(&opts).map_err(|e| e.to_string())
    });
    match found {
        Ok(s) => Some(s.clone()),
        Err(e) if std::env::var("REQUIRE_SUMO").is_ok_and(|v| v == "1") => {
            panic!("REQUIRE_SUMO=1 but SUMO is not available: {e}")
        }
        Err(e) => {
            skipped(&format!("SUMO not available ({e})"));
            None
        }
    }
}

/// Launch options for `sumo` of `sumo` running the configuration `cfg`.
pub fn launch_options(
    sumo: &dreamr_networks::sumo::Sumo,
    cfg: impl AsRef<std::path::Path>,
) -> traci_client::LaunchOptions {
    let mut opts = traci_client::LaunchOptions::new(sumo.binary("sumo"));
    for (k, v) in sumo.env() {
        opts = opts.env(k, v);
    }
    opts.config(cfg)
}

/// Whether the OpenStreetMap data that the built-in network `network` is built from is at
/// hand (in [`dreamr_networks::paths::data_dir`]: `DREAMR_OSM_DIR`, else
/// `../shared/data/osm`). When it is not, prints a visible skip naming the test's need and
/// returns `false`; with `REQUIRE_OSM_DATA=1` (CI, which has the data) it panics instead.
pub fn osm_data(network: &str) -> bool {
    let recipe = dreamr_networks::Recipe::builtin(network)
        .unwrap_or_else(|e| panic!("built-in network {network}: {e}"));
    let file = match &recipe.source {
        dreamr_networks::Source::SumoNet { file, .. }
        | dreamr_networks::Source::Osm { file, .. } => file,
        dreamr_networks::Source::Netgenerate { .. } => return true,
    };
    let dir = dreamr_networks::paths::data_dir(None);
    let path = dreamr_networks::paths::data_file(&dir, file);
    if path.is_file() {
        return true;
    }
    let why = format!(
        "the {network} network needs the OpenStreetMap data file {} (set DREAMR_OSM_DIR to the directory holding it)",
        path.display()
    );
    if std::env::var("REQUIRE_OSM_DATA").is_ok_and(|v| v == "1") {
        panic!("REQUIRE_OSM_DATA=1 but {why}");
    }
    skipped(&why);
    false
}

/// Says a test skipped, and why, where the test output shows it: straight to stderr, past the
/// test harness's capture of passing tests' output.
pub fn skipped(why: &str) {
    use std::io::Write as _;
    let line = format!(
        "SKIPPED {}: {why}\n",
        std::thread::current().name().unwrap_or("test")
    );
    let _ = std::io::stderr().write_all(line.as_bytes());
}

/// The `dreamr` binary as the tests run it, the one builder: with `sumo`'s `SUMO_HOME` when
/// given, so it uses the SUMO under test.
pub fn dreamr(sumo: Option<&dreamr_networks::sumo::Sumo>) -> std::process::Command {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_dreamr"));
    if let Some(s) = sumo {
        c.env("SUMO_HOME", &s.home);
    }
    c
}

/// Prints SUMO's log (its last lines) when the test holding it fails, so a failure against a
/// real SUMO shows what SUMO said; silent when the test passes.
#[derive(Debug)]
pub struct SumoLogOnFailure(std::path::PathBuf);

impl SumoLogOnFailure {
    /// Watches the log file `path`.
    pub fn new(path: &std::path::Path) -> Self {
        SumoLogOnFailure(path.to_path_buf())
    }
}

impl Drop for SumoLogOnFailure {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            return;
        }
        let text = std::fs::read_to_string(&self.0).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        let tail = &lines[lines.len().saturating_sub(40)..];
        eprintln!(
            "--- SUMO's log {} (last {} lines):\n{}\n---",
            self.0.display(),
            tail.len(),
            tail.join("\n")
        );
    }
}
