//! The `dreamr` command line: parses flags into a validated config and runs it.
//!
//! Every subcommand lives in `cmd/<area>.rs` as a clap `Args` struct plus a `run` function;
//! this file only dispatches and owns the tracing subscriber and the exit code.

mod cmd;
mod fix;
mod interrupt;
mod plot;

use clap::{Parser, Subcommand};

/// Plan and execute routes for a drone that flies or hitches rides on SUMO traffic (DREAMR / HHP).
#[derive(Debug, Parser)]
#[command(name = "dreamr", version, about, long_about = None)]
struct Cli {
    /// Log filter, as RUST_LOG (e.g. `info`, `dreamr_bridge=debug`).
    #[arg(long, global = true, env = "DREAMR_LOG", default_value = "warn")]
    log: String,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Find or install SUMO.
    #[command(subcommand)]
    Sumo(cmd::sumo::SumoCommand),
    /// Build road networks and their demand from recipes.
    #[command(subcommand)]
    Networks(cmd::networks::NetworksCommand),
    /// Solve and cache the macro-action MDP policies.
    #[command(subcommand)]
    Policies(cmd::policies::PoliciesCommand),
    /// Write synthetic grid episodes (the paper's scenarios) as DreamrHHP episode JSON.
    Grid(cmd::grid::GridArgs),
    /// Run an agent on an episode file or a generated episode.
    Simulate(cmd::grid::SimulateArgs),
    /// Run the HHP co-simulation on a SUMO network (the main job).
    Run(cmd::run::RunArgs),
    /// Write a SUMO network's traffic as a DreamrHHP episode file.
    ExportEpisode(cmd::run::ExportArgs),
    /// Batches of episodes: methods x alphas x episodes, resumable and shardable; merge; report.
    #[command(subcommand)]
    Sweep(cmd::sweep::SweepCommand),
    /// Check a run's ETAs against SUMO's own FCD output (a `run --sumo-outputs` directory).
    EtaCheck(cmd::eta_check::EtaCheckArgs),
    /// The paper's energy-time trade-off and hops-vs-beta figures on synthetic episodes (a
    /// preset of `sweep run` and `sweep report`).
    Tradeoff(cmd::tradeoff::TradeoffArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    init_tracing(&cli.log);
    interrupt::install();
    let result = match cli.command {
        Command::Sumo(c) => cmd::sumo::run(c),
        Command::Networks(c) => cmd::networks::run(c),
        Command::Policies(c) => cmd::policies::run(c),
        Command::Grid(a) => cmd::grid::run_grid(a),
        Command::Simulate(a) => cmd::grid::run_simulate(a),
        Command::Run(a) => cmd::run::run(a),
        Command::ExportEpisode(a) => cmd::run::run_export(a),
        Command::Sweep(c) => cmd::sweep::run(c),
        Command::Tradeoff(a) => cmd::tradeoff::run(a),
        Command::EtaCheck(a) => cmd::eta_check::run(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprint!("{}", fix::report(&e));
            std::process::ExitCode::FAILURE
        }
    }
}

fn init_tracing(filter: &str) {
    let filter = tracing_subscriber::EnvFilter::try_new(filter)
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_target(false)
        .init();
}
