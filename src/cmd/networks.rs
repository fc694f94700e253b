//! `dreamr networks ...`: build road networks and demand from recipes.
use clap::Subcommand;

/// Network subcommands.
#[derive(Debug, Subcommand)]
pub enum NetworksCommand {
    /// Build a network.
    Build,
}

/// Runs a networks subcommand.
pub fn run(_cmd: NetworksCommand) -> anyhow::Result<()> {
    anyhow::bail!("`dreamr networks` is not available in this build yet")
}
