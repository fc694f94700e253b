//! `dreamr tradeoff`: the paper's energy-time trade-off and hops-vs-beta figures on synthetic
//! grid episodes, as a preset of `dreamr sweep run` and `dreamr sweep report`: HHP at every
//! beta, the RHC baseline and the direct flight, at every alpha, on the same seeded episodes,
//! swept into `--out` (resumable like any sweep) and reported there.
use std::path::PathBuf;

use clap::Args;

use super::grid::{PlannerArgs, ScenarioArgs};
use super::sweep::exec::{self, RunSpec, SourceSpec};
use super::sweep::method::MethodName;
use super::sweep::report;

/// Arguments of `dreamr tradeoff`.
#[derive(Debug, Args)]
pub struct TradeoffArgs {
    /// Energy weights alpha, comma-separated, each in [0, 1] [default: 9 evenly spaced on
    /// [0, 1], as the paper].
    #[arg(long, value_delimiter = ',', value_parser = super::unit_interval)]
    alphas: Vec<f64>,
    /// Abort risk factors beta, comma-separated [default: 0.35,0.55,0.75,0.95, as the paper].
    #[arg(long, value_delimiter = ',', value_parser = super::unit_interval)]
    betas: Vec<f64>,
    /// Episodes per point (the same seeded episodes for every method and alpha).
    #[arg(long, default_value_t = 20)]
    count: u32,
    #[command(flatten)]
    scenario: ScenarioArgs,
    #[command(flatten)]
    planner: PlannerArgs,
    /// The sweep and report directory: sweep.json, results.jsonl, summary.csv, summary.json,
    /// hops.csv, tradeoff.svg, hops.svg.
    #[arg(long, default_value = "out/tradeoff")]
    out: PathBuf,
}

/// Runs `dreamr tradeoff`: `dreamr sweep run --methods hhp,rhc,direct` into `--out`, then
/// `dreamr sweep report` of it into the same directory.
pub fn run(args: TradeoffArgs) -> anyhow::Result<()> {
    if args.count == 0 {
        anyhow::bail!("--count must be at least 1");
    }
    let spec = RunSpec {
        methods: vec![MethodName::Hhp, MethodName::Rhc, MethodName::Direct],
        betas: args.betas.clone(),
        alphas: args.alphas.clone(),
        episodes: Some(args.count),
        source: SourceSpec::Synthetic {
            generator: args.scenario.config()?,
            seed: args.scenario.seed(),
        },
        params: args.planner.params.clone(),
        cache_dir: args.planner.cache_dir.clone(),
        replan_period: args.planner.replan_period,
        sim_seed: args.planner.sim_seed,
        shard: None,
        jobs: None,
        keep_going: false,
        keep_runs: false,
        prepare_only: false,
        out: args.out.clone(),
    };
    if !exec::run(&spec)?.complete {
        anyhow::bail!("the sweep in {} is not complete", args.out.display());
    }
    let sweep = report::load(None, &args.out, false)?;
    report::write(&[sweep], &args.out)?;
    Ok(())
}
