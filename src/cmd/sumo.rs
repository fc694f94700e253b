//! `dreamr sumo locate|install`.
use clap::Subcommand;

/// SUMO subcommands.
#[derive(Debug, Subcommand)]
pub enum SumoCommand {
    /// Print where SUMO is.
    Locate,
}

/// Runs a sumo subcommand.
pub fn run(_cmd: SumoCommand) -> anyhow::Result<()> {
    anyhow::bail!("`dreamr sumo` is not available in this build yet")
}
