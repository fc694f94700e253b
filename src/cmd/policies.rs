//! `dreamr policies ...`: solve and cache the macro-action policies.
use clap::Subcommand;

/// Policy subcommands.
#[derive(Debug, Subcommand)]
pub enum PoliciesCommand {
    /// Solve the policy set for one alpha and beta and cache it.
    Build,
}

/// Runs a policies subcommand.
pub fn run(_cmd: PoliciesCommand) -> anyhow::Result<()> {
    anyhow::bail!("`dreamr policies` is not available in this build yet")
}
