//! `dreamr grid` and `dreamr simulate`: synthetic episodes and offline agent runs.
use clap::Args;

/// Arguments of `dreamr grid`.
#[derive(Debug, Args)]
pub struct GridArgs {}

/// Arguments of `dreamr simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {}

/// Runs `dreamr grid`.
pub fn run_grid(_args: GridArgs) -> anyhow::Result<()> {
    anyhow::bail!("`dreamr grid` is not available in this build yet")
}

/// Runs `dreamr simulate`.
pub fn run_simulate(_args: SimulateArgs) -> anyhow::Result<()> {
    anyhow::bail!("`dreamr simulate` is not available in this build yet")
}
