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
            eprintln!("SKIPPED: SUMO not available ({e})");
            None
        }
    }
}

/// Launch options for `sumo` of `sumo` running the configuration `cfg`.
pub fn launch_options(
    sumo: &dreamr_networks::sumo::Sumo,
    cfg: impl AsRef<std::path::Path>,
) -> traci_client::LaunchOptions {
    traci_client::LaunchOptions::new(sumo.binary("sumo"))
        .env("SUMO_HOME", &sumo.home)
        .config(cfg)
}
