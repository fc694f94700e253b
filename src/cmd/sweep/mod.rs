//! `dreamr sweep run|merge|report`: methods x alphas x episodes on the synthetic grid, on
//! episode files or on a SUMO network, on every core, resumable, shardable across a cluster,
//! merged to the bytes an unsharded run writes, and reported as tables and paper figures.
//!
//! A sweep directory holds `sweep.json` (the configuration: a resume or a merge with another
//! is refused), `log/shard-I-of-N.jsonl` (each shard's results, appended as episodes end) and,
//! once every task has a result, `results.jsonl` (all of them in canonical order). See
//! `docs/sweeps.md`.

pub mod config;
pub mod exec;
pub mod method;
pub mod report;
pub mod store;
pub mod tasks;
mod worker;

use std::path::PathBuf;

use anyhow::{Context as _, bail};
use clap::{Args, Subcommand};

use self::exec::{RunSpec, SourceSpec};
use self::method::MethodName;
use self::store::{Collected, incomplete};
use self::tasks::ShardArg;
use crate::cmd::grid::ScenarioArgs;
use crate::cmd::sumo::VersionArgs;

/// Sweep subcommands.
#[derive(Debug, Subcommand)]
pub enum SweepCommand {
    /// Run (or resume) a sweep, or one shard of it, into a directory.
    Run(Box<RunArgs>),
    /// Merge sweep directories (shards, or a sweep run in pieces) into one.
    Merge(MergeArgs),
    /// Summarise sweeps as CSV and JSON and draw the paper's figures as SVG.
    Report(ReportArgs),
}

/// Arguments of `dreamr sweep run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Methods, comma-separated; `hhp` runs once per beta [default: every method].
    #[arg(long, value_delimiter = ',', value_enum)]
    methods: Vec<MethodName>,
    /// HHP's risk factors beta, comma-separated [default: the parameters' betas,
    /// 0.35,0.55,0.75,0.95 as the paper].
    #[arg(long, value_delimiter = ',', value_parser = crate::cmd::unit_interval)]
    betas: Vec<f64>,
    /// Energy weights alpha, comma-separated [default: 9 evenly spaced on [0, 1], as the paper].
    #[arg(long, value_delimiter = ',', value_parser = crate::cmd::unit_interval)]
    alphas: Vec<f64>,
    /// Episodes per (method, alpha), the same episodes for each [default with --episode-dir:
    /// all its files].
    #[arg(long)]
    episodes: Option<u32>,
    /// Synthetic grid episodes (the default source): the generator's flags.
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Episodes from DreamrHHP episode files (.json, .json.gz) in this directory, in natural
    /// name order.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["network", "min_cars", "max_cars", "fixed_cars", "scenario"])]
    episode_dir: Option<PathBuf>,
    /// Co-simulations on a SUMO network (a built-in name or a recipe .toml, as `dreamr run
    /// --network`): episode i runs SUMO with seed --seed + i, the drone's start and goal
    /// drawn from it.
    #[arg(long, value_name = "NAME|PATH", conflicts_with_all = ["min_cars", "max_cars", "fixed_cars", "scenario"])]
    network: Option<String>,
    /// Network episodes: minutes after the warm-up (the paper: 30).
    #[arg(long, default_value_t = 30.0)]
    minutes: f64,
    /// Network episodes: SUMO seconds simulated before the episode starts.
    #[arg(long, default_value_t = 120.0)]
    warmup: f64,
    /// Network episodes: planner epoch, seconds.
    #[arg(long, default_value_t = 5.0)]
    epoch: f64,
    /// Network episodes: least spacing of a car's waypoints along its route, metres.
    #[arg(long, default_value_t = 150.0)]
    waypoint_spacing: f64,
    #[command(flatten)]
    version: VersionArgs,
    /// Planner parameters (TOML) [default: the paper's values].
    #[arg(long, value_name = "FILE")]
    params: Option<PathBuf>,
    /// Policy cache directory [default: <project cache>/policies].
    #[arg(long, value_name = "DIR")]
    cache_dir: Option<PathBuf>,
    /// The planning agents' periodic replanning period in seconds (the paper's Delta T); 0 for
    /// event-only [default: 50, or event-only in the dreamrhhp-v0.2 fidelity, as that code].
    #[arg(long)]
    replan_period: Option<f64>,
    /// Seed of the drone's noise and the agent's RNG: episode i uses seed + i, for every method
    /// and alpha (common random numbers, as `dreamr simulate`).
    #[arg(long, default_value_t = 15)]
    sim_seed: u64,
    /// Run one shard: I/N (I from 0 to N-1) takes every N-th task; `auto` reads
    /// SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT, or JOB_COMPLETION_INDEX/DREAMR_SHARD_COUNT.
    #[arg(long, value_name = "I/N|auto")]
    shard: Option<ShardArg>,
    /// Workers (episodes at once; one SUMO each on a network) [default: the cores this
    /// process may use].
    #[arg(long, short = 'j', value_parser = clap::value_parser!(u32).range(1..))]
    jobs: Option<u32>,
    /// Run the other episodes past a failed one (its result stays missing; a rerun retries it).
    #[arg(long)]
    keep_going: bool,
    /// Keep every co-simulation's outputs (trace, metrics, map, SUMO log) in DIR/runs/.
    #[arg(long)]
    keep_runs: bool,
    /// Solve the policies (and build the network) the sweep needs, write its sweep.json, and
    /// stop: a first job before a cluster's shards.
    #[arg(long)]
    prepare_only: bool,
    /// The sweep directory (created; rerun with the same flags to resume).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
}

/// Arguments of `dreamr sweep merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// Sweep directories of one sweep (shards, or pieces), each with its sweep.json.
    #[arg(required = true, value_name = "DIR")]
    dirs: Vec<PathBuf>,
    /// Output directory (may be one of the inputs).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Write what there is even if tasks are missing (no results.jsonl then: a partial log).
    #[arg(long)]
    allow_partial: bool,
}

/// Arguments of `dreamr sweep report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// Sweep directories, each optionally labelled as LABEL=DIR [default label: the network,
    /// or "synthetic grid"]; several are drawn side by side on the same axes.
    #[arg(required = true, value_name = "[LABEL=]DIR")]
    dirs: Vec<String>,
    /// Output directory: summary.csv, summary.json, hops.csv, tradeoff.svg, hops.svg.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Report an unfinished sweep's results (a warning says how many are missing).
    #[arg(long)]
    allow_partial: bool,
}

/// Runs a sweep subcommand.
pub fn run(cmd: SweepCommand) -> anyhow::Result<()> {
    match cmd {
        SweepCommand::Run(a) => {
            exec::run(&a.spec()?)?;
            Ok(())
        }
        SweepCommand::Merge(a) => merge(&a),
        SweepCommand::Report(a) => report(&a),
    }
}

impl RunArgs {
    fn spec(&self) -> anyhow::Result<RunSpec> {
        let source = match (&self.episode_dir, &self.network) {
            (Some(dir), _) => SourceSpec::Episodes { dir: dir.clone() },
            (None, Some(network)) => SourceSpec::Network {
                network: network.clone(),
                seed: self.scenario.seed(),
                minutes: self.minutes,
                warmup: self.warmup,
                epoch: self.epoch,
                waypoint_spacing: self.waypoint_spacing,
                version: self.version.clone(),
            },
            (None, None) => SourceSpec::Synthetic {
                generator: self.scenario.config()?,
                seed: self.scenario.seed(),
            },
        };
        Ok(RunSpec {
            methods: self.methods.clone(),
            betas: self.betas.clone(),
            alphas: self.alphas.clone(),
            episodes: self.episodes,
            source,
            params: self.params.clone(),
            cache_dir: self.cache_dir.clone(),
            replan_period: self.replan_period,
            sim_seed: self.sim_seed,
            shard: self.shard,
            jobs: self.jobs.map(|j| j as usize),
            keep_going: self.keep_going,
            keep_runs: self.keep_runs,
            prepare_only: self.prepare_only,
            out: self.out.clone(),
        })
    }
}

/// `dreamr sweep merge`: the inputs' configs must be one, their results agree; the output
/// gets that config and, when every task has a result, the canonical `results.jsonl` (the
/// bytes of an unsharded run's).
fn merge(a: &MergeArgs) -> anyhow::Result<()> {
    let mut cfg = None;
    let mut found = Collected::default();
    for dir in &a.dirs {
        let Some(c) = config::read(dir)? else {
            bail!(
                "{} is not a sweep directory (no {})",
                dir.display(),
                config::CONFIG_FILE
            );
        };
        match &cfg {
            None => cfg = Some(c.clone()),
            Some(first) => config::check_same(dir, &c, first)
                .with_context(|| format!("{} is not a piece of the same sweep", dir.display()))?,
        }
        found.read_dir(dir, &c)?;
    }
    let Some(cfg) = cfg else {
        bail!("nothing to merge");
    };
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    config::write_or_check(&a.out, &cfg)?;
    match incomplete("the inputs", &found, &cfg) {
        None => {
            let path = found.write_results(&a.out)?;
            eprintln!(
                "merged {} results of {} director{} into {}",
                found.lines.len(),
                a.dirs.len(),
                if a.dirs.len() == 1 { "y" } else { "ies" },
                path.display()
            );
            Ok(())
        }
        Some(why) if a.allow_partial => {
            let log = a.out.join(store::LOG_DIR).join("merged.jsonl");
            let mut text = String::new();
            for (line, _) in found.lines.values() {
                text.push_str(line);
                text.push('\n');
            }
            config::write_atomic(&log, text.as_bytes())?;
            eprintln!(
                "{why}; wrote the {} there are to {} (a run into {} completes it)",
                found.lines.len(),
                log.display(),
                a.out.display()
            );
            Ok(())
        }
        Some(why) => bail!(
            "{why}: run the missing shards first (or merge what there is with --allow-partial)"
        ),
    }
}

/// `dreamr sweep report`.
fn report(a: &ReportArgs) -> anyhow::Result<()> {
    let mut sweeps: Vec<report::Sweep> = Vec::new();
    for arg in &a.dirs {
        let (label, dir) = report::parse_labelled(arg);
        let mut s = report::load(label, &dir, a.allow_partial)?;
        let base = s.label.clone();
        let mut k = 2;
        while sweeps.iter().any(|o| o.label == s.label) {
            s.label = format!("{base} ({k})");
            k += 1;
        }
        sweeps.push(s);
    }
    report::write(&sweeps, &a.out)?;
    Ok(())
}
