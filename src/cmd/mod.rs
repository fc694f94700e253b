//! One module per subcommand area; each owns its clap arguments and its `run` function.

pub mod grid;
pub mod networks;
pub mod policies;
pub mod run;
pub mod sumo;
pub mod sweep;
pub mod tradeoff;

use anyhow::Context as _;
use dreamr_planner::params::Params;
use std::path::Path;

/// Where solved policies are cached: `policies/` in the project cache (see
/// [`dreamr_networks::cache::project_cache_dir`]).
pub fn policy_cache_dir() -> std::path::PathBuf {
    dreamr_networks::cache::project_cache_dir().join("policies")
}

/// The planner parameters of `path` (TOML), or the paper's.
pub fn load_params(path: Option<&Path>) -> anyhow::Result<Params> {
    match path {
        Some(p) => Params::load(p).with_context(|| format!("planner parameters {}", p.display())),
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
