//! `dreamr grid` and `dreamr simulate`: synthetic episodes and offline agent runs.
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::Context as _;
use clap::Args;
use dreamr_planner::agent::{AgentConfig, AgentKind};
use dreamr_planner::dynamics::DroneModel;
use dreamr_planner::episode::{
    EpisodeHeader, EpisodeReader, draw_start_goal, traffic_half_extent, write_feed,
};
use dreamr_planner::feed::{TransitFeed, Vec2};
use dreamr_planner::global::HhpBounds;
use dreamr_planner::params::Params;
use dreamr_planner::policy::{PolicySet, Progress};
use dreamr_planner::sim::{
    Agent, EpisodeResult, EpisodeSetup, Metrics, SimRules, TraceRow, run_episode,
};
use dreamr_planner::solver_log::TraceWriter;
use dreamr_planner::synthetic::{FixedSize, SyntheticConfig, SyntheticFeed};
use indicatif::{ProgressBar, ProgressStyle};
use rand::SeedableRng;

/// What episodes to generate.
#[derive(Debug, Args)]
pub struct ScenarioArgs {
    /// Fewest total cars per episode (half start at epoch 0).
    #[arg(long, default_value_t = 100)]
    min_cars: u32,
    /// Most total cars per episode.
    #[arg(long, default_value_t = 1000)]
    max_cars: u32,
    /// Fixed-size variant: this many cars, all at epoch 0 (with --fixed-waypoints).
    #[arg(long, requires = "fixed_waypoints")]
    fixed_cars: Option<u32>,
    /// Fixed-size variant: waypoints per car.
    #[arg(long, requires = "fixed_cars")]
    fixed_waypoints: Option<u32>,
    /// Generator settings (TOML, metres and seconds); flags above override it.
    #[arg(long, value_name = "FILE")]
    scenario: Option<PathBuf>,
    /// Seed of the first episode; episode i uses seed + i.
    #[arg(long, default_value_t = 5)]
    seed: u64,
}

impl ScenarioArgs {
    /// The seed of the first episode.
    pub(crate) fn seed(&self) -> u64 {
        self.seed
    }

    pub(crate) fn config(&self) -> anyhow::Result<SyntheticConfig> {
        let mut cfg = match &self.scenario {
            Some(p) => {
                let text = std::fs::read_to_string(p)
                    .with_context(|| format!("scenario file {}", p.display()))?;
                toml::from_str(&text).with_context(|| format!("scenario file {}", p.display()))?
            }
            None => SyntheticConfig::default(),
        };
        if self.min_cars > self.max_cars {
            anyhow::bail!(
                "--min-cars {} is above --max-cars {}",
                self.min_cars,
                self.max_cars
            );
        }
        (cfg.min_cars, cfg.max_cars) = (self.min_cars, self.max_cars);
        if let (Some(cars), Some(waypoints)) = (self.fixed_cars, self.fixed_waypoints) {
            cfg.fixed = Some(FixedSize { cars, waypoints });
        }
        Ok(cfg)
    }
}

/// Arguments of `dreamr grid`.
#[derive(Debug, Args)]
pub struct GridArgs {
    /// Output directory (created).
    #[arg(long, default_value = "out/grid")]
    out: PathBuf,
    /// File name prefix: episodes are written as `<prefix>-<i>.json`, i from 1.
    #[arg(long, default_value = "set-1-100-to-1000")]
    prefix: String,
    /// Number of episodes.
    #[arg(long, default_value_t = 1)]
    count: u32,
    #[command(flatten)]
    scenario: ScenarioArgs,
}

/// Runs `dreamr grid`.
pub fn run_grid(args: GridArgs) -> anyhow::Result<()> {
    let cfg = args.scenario.config()?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let bar = bar(args.count as u64, "episodes");
    for i in 0..args.count {
        let path = args.out.join(format!("{}-{}.json", args.prefix, i + 1));
        let mut feed = SyntheticFeed::new(&cfg, args.scenario.seed + i as u64);
        let header = *feed.header();
        let file = File::create(&path).with_context(|| format!("creating {}", path.display()))?;
        write_feed(BufWriter::new(file), &header, &mut feed)
            .with_context(|| format!("writing {}", path.display()))?;
        bar.inc(1);
    }
    bar.finish_and_clear();
    eprintln!("wrote {} episode(s) to {}", args.count, args.out.display());
    Ok(())
}

/// How the agents of `simulate` and `tradeoff` are set up.
#[derive(Debug, Args)]
pub struct PlannerArgs {
    /// Planner parameters (TOML) [default: the paper's values].
    #[arg(long, value_name = "FILE")]
    pub(crate) params: Option<PathBuf>,
    /// Policy cache directory [default: <project cache>/policies].
    #[arg(long, value_name = "DIR")]
    pub(crate) cache_dir: Option<PathBuf>,
    /// Periodic replanning period in seconds (the paper's Delta T); 0 for event-only replanning
    /// [default: 50, or event-only in the dreamrhhp-v0.2 fidelity, as that code].
    #[arg(long, value_parser = super::seconds)]
    pub(crate) replan_period: Option<f64>,
    /// Seed of the simulator's and the agent's RNGs (episode i uses seed + i).
    #[arg(long, default_value_t = 15)]
    pub(crate) sim_seed: u64,
}

/// Arguments of `dreamr simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// DreamrHHP episode file(s); without any, episodes are generated (see the scenario flags).
    #[arg(long = "episode", value_name = "FILE")]
    episodes: Vec<PathBuf>,
    /// Number of generated episodes (when no --episode is given).
    #[arg(long, default_value_t = 1)]
    count: u32,
    /// Start and goal pairs per episode: the episode's own, then pairs drawn as `dreamr run`
    /// draws its own (start near the centre, goal near a corner) over the extent of the
    /// episode's first-epoch traffic, pair j with seed `--pair-seed` + j. Each pair is a run
    /// of its own (simulator seed `--sim-seed` + episode x pairs + pair).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    pairs: u32,
    /// Seed of the drawn start and goal pairs (see --pairs).
    #[arg(long, default_value_t = 1)]
    pair_seed: u64,
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// The agent: hhp, rhc (the receding-horizon control baseline) or direct.
    #[arg(long, default_value = "hhp")]
    agent: AgentKind,
    /// Energy weight alpha of the paper's cost, in [0, 1].
    #[arg(long, value_parser = super::unit_interval, default_value_t = 0.5)]
    alpha: f64,
    /// Abort risk factor beta, in [0, 1].
    #[arg(long, value_parser = super::unit_interval, default_value_t = 0.75)]
    beta: f64,
    #[command(flatten)]
    planner: PlannerArgs,
    /// Most steps per episode [default: the episode's epochs - 1, as the reference].
    #[arg(long)]
    max_steps: Option<u32>,
    /// Metrics output, one JSON line per episode [default: stdout].
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Also write the per-epoch trace, one JSON line per epoch.
    #[arg(long, value_name = "FILE")]
    trace: Option<PathBuf>,
    /// Also write each episode as the DreamrHHP solver's log, `DIR/<episode>-output.json`
    /// (every epoch's cars and the drone after each step; the authors' solution_plotter.jl
    /// reads it, and `dreamr run` writes the same format as its trace.json).
    #[arg(long, value_name = "DIR")]
    solver_log: Option<PathBuf>,
}

/// One metrics line of `dreamr simulate`.
#[derive(Debug, serde::Serialize)]
struct MetricsLine<'a> {
    episode: &'a str,
    /// The start and goal pair (with `--pairs` above 1).
    #[serde(skip_serializing_if = "Option::is_none")]
    pair: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    start: Option<Vec2>,
    #[serde(skip_serializing_if = "Option::is_none")]
    goal: Option<Vec2>,
    agent: &'a str,
    alpha: f64,
    beta: f64,
    #[serde(flatten)]
    metrics: &'a Metrics,
}

/// One trace line: the episode name beside the row.
#[derive(Debug, serde::Serialize)]
struct TraceLine<'a> {
    episode: &'a str,
    #[serde(skip_serializing_if = "Option::is_none")]
    pair: Option<u32>,
    #[serde(flatten)]
    row: &'a TraceRow,
}

/// `simulate`'s inputs checked before the policy solve: every episode file read whole (its
/// errors name the file, epoch and car), the output paths writable.
fn check_simulate_inputs(args: &SimulateArgs) -> anyhow::Result<()> {
    for path in &args.episodes {
        EpisodeReader::open(path)?.validate()?;
    }
    for (flag, file) in [("--out", &args.out), ("--trace", &args.trace)] {
        if let Some(f) = file {
            super::check_out_file(flag, f)?;
        }
    }
    if let Some(dir) = &args.solver_log {
        super::check_out_dir("--solver-log", dir)?;
    }
    args.scenario.config()?;
    Ok(())
}

/// Runs `dreamr simulate`.
pub fn run_simulate(args: SimulateArgs) -> anyhow::Result<()> {
    let params = super::load_params(args.planner.params.as_deref())?;
    check_simulate_inputs(&args)?;
    if let Some(dir) = &args.solver_log {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating the solver log directory {}", dir.display()))?;
    }
    crate::interrupt::stage("solving or loading the policies");
    let set = Arc::new(load_policies(&args, &params)?);
    let bounds = Arc::new(HhpBounds::new(&set));
    let mut out: Box<dyn Write> = match &args.out {
        Some(p) => Box::new(BufWriter::new(
            File::create(p).with_context(|| format!("creating {}", p.display()))?,
        )),
        None => Box::new(std::io::stdout().lock()),
    };
    let mut trace = match &args.trace {
        Some(p) => Some(BufWriter::new(
            File::create(p).with_context(|| format!("creating {}", p.display()))?,
        )),
        None => None,
    };
    let n = if args.episodes.is_empty() {
        args.count as usize
    } else {
        args.episodes.len()
    };
    let cfg = args.scenario.config()?;
    crate::interrupt::stage("running the episodes");
    let pairs = args.pairs;
    let bar = bar(n as u64 * u64::from(pairs), "runs");
    for (i, j) in (0..n).flat_map(|i| (0..pairs).map(move |j| (i, j))) {
        let (name, mut header, mut feed) = open_episode(&args, &cfg, i)?;
        let pair = (pairs > 1).then_some(j);
        if j > 0 {
            let half = first_epoch_extent(&args, &cfg, i)?;
            (header.start, header.goal) = draw_start_goal(half, args.pair_seed + u64::from(j));
        }
        let seed = args.planner.sim_seed + (i as u64) * u64::from(pairs) + u64::from(j);
        let mut agent = make_agent(&args, &set, &bounds, &header, seed);
        let record = trace.is_some() || args.solver_log.is_some();
        let result = run_one(
            agent.as_mut(),
            feed.as_mut(),
            &header,
            &set,
            seed,
            (args.max_steps, record),
        )
        .with_context(|| format!("episode {name}"))?;
        let agent_name = args.agent.name();
        let line = MetricsLine {
            episode: &name,
            pair,
            start: pair.map(|_| header.start),
            goal: pair.map(|_| header.goal),
            agent: agent_name,
            alpha: args.alpha,
            beta: args.beta,
            metrics: &result.metrics,
        };
        serde_json::to_writer(&mut out, &line)?;
        writeln!(out).context("writing metrics")?;
        if let Some(dir) = &args.solver_log {
            let path = match pair {
                Some(j) => dir.join(format!("{name}-pair-{j}-output.json")),
                None => dir.join(format!("{name}-output.json")),
            };
            let (_, _, replay) = open_episode(&args, &cfg, i)?;
            write_solver_log(
                &path,
                &header,
                replay,
                &result.trace,
                result.metrics.success,
            )
            .with_context(|| format!("writing the solver log {}", path.display()))?;
        }
        if let Some(t) = trace.as_mut() {
            for row in &result.trace {
                serde_json::to_writer(
                    &mut *t,
                    &TraceLine {
                        episode: &name,
                        pair,
                        row,
                    },
                )?;
                writeln!(t).context("writing the trace")?;
            }
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    out.flush().context("writing metrics")?;
    if let Some(mut t) = trace {
        t.flush().context("writing the trace")?;
    }
    Ok(())
}

/// Runs `agent` through `feed`, the episode of header `h`, with the simulator seeded by
/// `seed`; `(max_steps, trace)`: the step limit (default: the episode's epochs - 1, as the
/// reference) and whether to record the trace.
pub(crate) fn run_one(
    agent: &mut dyn Agent,
    feed: &mut dyn TransitFeed,
    h: &EpisodeHeader,
    set: &PolicySet,
    seed: u64,
    (max_steps, trace): (Option<u32>, bool),
) -> anyhow::Result<EpisodeResult> {
    let setup = EpisodeSetup {
        start: h.start,
        max_steps: max_steps.unwrap_or(h.num_epochs.saturating_sub(1)),
        trace,
    };
    let (model, rules) = (
        DroneModel::new(set.params()),
        SimRules::new(set.params()).with_goal(h.goal),
    );
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    Ok(run_episode(agent, feed, &setup, &model, &rules, &mut rng)?)
}

/// The DreamrHHP solver log of one episode: its epochs read again from `feed` (the episode
/// file, or the generator with the same seed), each beside the drone after the step that
/// reached it.
fn write_solver_log(
    path: &Path,
    header: &EpisodeHeader,
    mut feed: Box<dyn TransitFeed>,
    trace: &[TraceRow],
    success: bool,
) -> anyhow::Result<()> {
    let file = File::create(path).context("creating the file")?;
    let mut log = TraceWriter::new(
        BufWriter::new(file),
        header.start,
        header.goal,
        feed.epoch_duration(),
    )?;
    let mut epoch = feed.next_epoch()?;
    for row in trace {
        while epoch.as_ref().is_some_and(|e| e.index < row.epoch) {
            epoch = feed.next_epoch()?;
        }
        let Some(e) = epoch.as_ref().filter(|e| e.index == row.epoch) else {
            anyhow::bail!("the episode has no epoch {} to replay", row.epoch);
        };
        log.epoch(e, row.pos, row.car.as_deref())?;
    }
    log.finish(success, None)?;
    Ok(())
}

fn load_policies(args: &SimulateArgs, params: &Params) -> anyhow::Result<PolicySet> {
    policy_set(
        args.planner.cache_dir.as_deref(),
        params,
        args.alpha,
        args.beta,
    )
}

/// The cached policies of (params, alpha, beta) in `cache_dir` (default: the project cache),
/// solved first if needed, with a progress bar while solving.
pub(crate) fn policy_set(
    cache_dir: Option<&Path>,
    params: &Params,
    alpha: f64,
    beta: f64,
) -> anyhow::Result<PolicySet> {
    let dir = cache_dir.map_or_else(super::policy_cache_dir, Path::to_path_buf);
    let cache = super::policy_cache(&dir);
    let bar = ProgressBar::new(1000);
    bar.set_style(
        ProgressStyle::with_template("policies [{bar:30}] {percent}% {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    if cache.path(params, alpha, beta).is_file() {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let set = cache.get(params, alpha, beta, &|p: Progress| {
        bar.set_position((p.overall * 1000.0) as u64);
        bar.set_message(p.to_string());
    });
    bar.finish_and_clear();
    set.with_context(|| format!("policies of alpha {alpha} beta {beta} in {}", dir.display()))
}

type Episode = (String, EpisodeHeader, Box<dyn TransitFeed>);

fn open_episode(args: &SimulateArgs, cfg: &SyntheticConfig, i: usize) -> anyhow::Result<Episode> {
    match args.episodes.get(i) {
        Some(path) => {
            let reader = EpisodeReader::open(path)?;
            // Checked whole by `check_episodes` before any work; named in errors.
            Ok((name_of(path), *reader.header(), Box::new(reader)))
        }
        None => {
            let seed = args.scenario.seed + i as u64;
            let feed = SyntheticFeed::new(cfg, seed);
            Ok((
                format!("generated-seed-{seed}"),
                *feed.header(),
                Box::new(feed),
            ))
        }
    }
}

/// The half-extents of episode `i`'s first-epoch traffic ([`traffic_half_extent`]).
fn first_epoch_extent(
    args: &SimulateArgs,
    cfg: &SyntheticConfig,
    i: usize,
) -> anyhow::Result<Vec2> {
    let (name, _, mut feed) = open_episode(args, cfg, i)?;
    let first = feed
        .next_epoch()
        .with_context(|| format!("episode {name}"))?
        .with_context(|| format!("episode {name} has no epoch to draw start and goal pairs in"))?;
    let half = traffic_half_extent(&first);
    if !(half[0] > 0.0 && half[1] > 0.0) {
        anyhow::bail!(
            "episode {name}: its first epoch has no traffic to draw start and goal pairs in"
        );
    }
    Ok(half)
}

fn name_of(path: &Path) -> String {
    path.file_stem().map_or_else(
        || path.display().to_string(),
        |s| s.to_string_lossy().into_owned(),
    )
}

fn make_agent(
    args: &SimulateArgs,
    set: &Arc<PolicySet>,
    bounds: &Arc<HhpBounds>,
    h: &EpisodeHeader,
    seed: u64,
) -> Box<dyn Agent> {
    agent(args.agent, args.planner.replan_period, set, bounds, h, seed)
}

/// A fresh agent of `kind` for the episode of header `h` (`replan_period`: the flag, 0 for
/// event-only; `None` for the fidelity's default).
pub(crate) fn agent(
    kind: AgentKind,
    replan_period: Option<f64>,
    set: &Arc<PolicySet>,
    bounds: &Arc<HhpBounds>,
    h: &EpisodeHeader,
    seed: u64,
) -> Box<dyn Agent> {
    let cfg = AgentConfig {
        replan_period: replan_period.map_or(set.params().default_replan_period(), |p| {
            (p > 0.0).then_some(p)
        }),
        seed,
        ..AgentConfig::default()
    };
    dreamr_planner::agent::build(kind, set, bounds, cfg, h.start, h.goal)
}

pub(crate) fn bar(len: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    let style =
        ProgressStyle::with_template(&format!("{{bar:30}} {{pos}}/{{len}} {what} {{elapsed}}"))
            .unwrap_or_else(|_| ProgressStyle::default_bar());
    bar.set_style(style);
    bar
}
