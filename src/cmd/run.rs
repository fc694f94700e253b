//! `dreamr run` and `dreamr export-episode`: the co-simulation on a SUMO network.
use clap::Args;

/// Arguments of `dreamr run`.
#[derive(Debug, Args)]
pub struct RunArgs {}

/// Arguments of `dreamr export-episode`.
#[derive(Debug, Args)]
pub struct ExportArgs {}

/// Runs `dreamr run`.
pub fn run(_args: RunArgs) -> anyhow::Result<()> {
    anyhow::bail!("`dreamr run` is not available in this build yet")
}

/// Runs `dreamr export-episode`.
pub fn run_export(_args: ExportArgs) -> anyhow::Result<()> {
    anyhow::bail!("`dreamr export-episode` is not available in this build yet")
}
