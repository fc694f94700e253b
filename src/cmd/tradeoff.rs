//! `dreamr tradeoff`: the paper's energy-time trade-off and hops-vs-beta figures on synthetic
//! grid episodes: HHP at every (beta, alpha) and the direct flight at every alpha, each on the
//! same seeded episodes, as a CSV, every episode's metrics, and two SVG plots.
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::Context as _;
use clap::Args;
use dreamr_planner::dynamics::DroneModel;
use dreamr_planner::global::HhpBounds;
use dreamr_planner::params::Params;
use dreamr_planner::sim::{EpisodeSetup, Metrics, SimRules, run_episode};
use dreamr_planner::synthetic::{SyntheticConfig, SyntheticFeed};
use rand::SeedableRng;

use super::grid::{AgentKind, ScenarioArgs, agent, bar, policy_set};
use crate::plot::{Chart, Point, Series};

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
    /// Planner parameters (TOML) [default: the paper's values].
    #[arg(long, value_name = "FILE")]
    params: Option<PathBuf>,
    /// Policy cache directory [default: <project cache>/policies].
    #[arg(long, value_name = "DIR")]
    cache_dir: Option<PathBuf>,
    /// Periodic replanning period in seconds; 0 for event-only replanning.
    #[arg(long, default_value_t = 50.0)]
    replan_period: f64,
    /// Seed of the simulator's and the agents' RNGs (episode i uses seed + i).
    #[arg(long, default_value_t = 15)]
    sim_seed: u64,
    /// Output directory: tradeoff.csv, episodes.jsonl, tradeoff.svg, hops.svg.
    #[arg(long, default_value = "out/tradeoff")]
    out: PathBuf,
}

/// One method at one (beta, alpha): means and standard errors over its successful episodes.
#[derive(Debug, Clone, serde::Serialize)]
struct Row {
    method: &'static str,
    beta: Option<f64>,
    alpha: f64,
    episodes: usize,
    successes: usize,
    energy: f64,
    energy_se: f64,
    time: f64,
    time_se: f64,
    hops_attempted: f64,
    hops_successful: f64,
    aborts: f64,
}

/// Mean and standard error of the mean (0 for fewer than two values).
fn mean_se(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mean = v.iter().sum::<f64>() / n;
    if v.len() < 2 {
        return (mean, 0.0);
    }
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

impl Row {
    fn new(method: &'static str, beta: Option<f64>, alpha: f64, runs: &[Metrics]) -> Self {
        let ok: Vec<&Metrics> = runs.iter().filter(|m| m.success).collect();
        let col = |f: fn(&Metrics) -> f64| ok.iter().map(|m| f(m)).collect::<Vec<_>>();
        let (energy, energy_se) = mean_se(&col(|m| m.energy));
        let (time, time_se) = mean_se(&col(|m| m.time));
        let all = |f: fn(&Metrics) -> u32| {
            runs.iter().map(|m| f64::from(f(m))).sum::<f64>() / runs.len().max(1) as f64
        };
        Row {
            method,
            beta,
            alpha,
            episodes: runs.len(),
            successes: ok.len(),
            energy,
            energy_se,
            time,
            time_se,
            hops_attempted: all(|m| m.hops_attempted),
            hops_successful: all(|m| m.hops_successful),
            aborts: all(|m| m.aborts),
        }
    }

    fn csv(&self) -> String {
        let beta = self.beta.map_or(String::new(), |b| b.to_string());
        format!(
            "{},{beta},{},{},{},{},{},{},{},{},{},{}",
            self.method,
            self.alpha,
            self.episodes,
            self.successes,
            self.energy,
            self.energy_se,
            self.time,
            self.time_se,
            self.hops_attempted,
            self.hops_successful,
            self.aborts
        )
    }
}

const CSV_HEADER: &str = "method,beta,alpha,episodes,successes,energy_mean,energy_se,time_mean_s,time_se_s,hops_attempted_mean,hops_successful_mean,aborts_mean";

/// One episode's metrics line in episodes.jsonl.
#[derive(Debug, serde::Serialize)]
struct EpisodeLine<'a> {
    method: &'a str,
    beta: Option<f64>,
    alpha: f64,
    seed: u64,
    #[serde(flatten)]
    metrics: &'a Metrics,
}

/// Everything one point needs to run its episodes.
struct Sweep<'a> {
    args: &'a TradeoffArgs,
    cfg: &'a SyntheticConfig,
    params: &'a Params,
}

impl Sweep<'_> {
    /// `kind` at (alpha, beta) on every episode, in seed order.
    fn run(&self, kind: AgentKind, alpha: f64, beta: f64) -> anyhow::Result<Vec<Metrics>> {
        let a = self.args;
        let set = Arc::new(policy_set(
            a.cache_dir.as_deref(),
            self.params,
            alpha,
            beta,
        )?);
        let bounds = Arc::new(HhpBounds::new(&set));
        let (model, rules0) = (DroneModel::new(set.params()), SimRules::new(set.params()));
        let mut out = Vec::with_capacity(a.count as usize);
        for i in 0..a.count {
            let mut feed = SyntheticFeed::new(self.cfg, a.scenario.seed() + u64::from(i));
            let h = *feed.header();
            let seed = a.sim_seed + u64::from(i);
            let mut agent = agent(kind, a.replan_period, &set, &bounds, &h, seed);
            let setup = EpisodeSetup {
                start: h.start,
                max_steps: h.num_epochs.saturating_sub(1),
                trace: false,
            };
            let rules = rules0.with_goal(h.goal);
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let r = run_episode(agent.as_mut(), &mut feed, &setup, &model, &rules, &mut rng)
                .with_context(|| format!("episode of seed {}", a.scenario.seed() + u64::from(i)))?;
            out.push(r.metrics);
        }
        Ok(out)
    }
}

/// Runs `dreamr tradeoff`.
pub fn run(args: TradeoffArgs) -> anyhow::Result<()> {
    let params = match &args.params {
        Some(p) => {
            Params::load(p).with_context(|| format!("planner parameters {}", p.display()))?
        }
        None => Params::paper(),
    };
    let cfg = args.scenario.config()?;
    let alphas = if args.alphas.is_empty() {
        (0..9).map(|k| f64::from(k) / 8.0).collect()
    } else {
        args.alphas.clone()
    };
    let betas = if args.betas.is_empty() {
        vec![0.35, 0.55, 0.75, 0.95]
    } else {
        args.betas.clone()
    };
    if args.count == 0 {
        anyhow::bail!("--count must be at least 1");
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let path = |f: &str| args.out.join(f);
    let mut episodes = BufWriter::new(
        File::create(path("episodes.jsonl"))
            .with_context(|| format!("creating {}", path("episodes.jsonl").display()))?,
    );
    let point = Sweep {
        args: &args,
        cfg: &cfg,
        params: &params,
    };
    let mut rows = Vec::new();
    let bar = bar(((betas.len() + 1) * alphas.len()) as u64, "points");
    let mut settings: Vec<(AgentKind, Option<f64>)> =
        betas.iter().map(|&b| (AgentKind::Hhp, Some(b))).collect();
    settings.push((AgentKind::Direct, None));
    for &(kind, beta) in &settings {
        for &alpha in &alphas {
            // The direct flight needs no abort policy: the first beta's set serves it.
            let runs = point.run(kind, alpha, beta.unwrap_or(betas[0]))?;
            let method = match kind {
                AgentKind::Hhp => "hhp",
                AgentKind::Direct => "direct",
            };
            for (i, m) in runs.iter().enumerate() {
                let line = EpisodeLine {
                    method,
                    beta,
                    alpha,
                    seed: args.scenario.seed() + i as u64,
                    metrics: m,
                };
                serde_json::to_writer(&mut episodes, &line)?;
                writeln!(episodes).context("writing episodes.jsonl")?;
            }
            rows.push(Row::new(method, beta, alpha, &runs));
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    episodes.flush().context("writing episodes.jsonl")?;
    let mut csv = String::from(CSV_HEADER);
    for r in &rows {
        csv.push('\n');
        csv.push_str(&r.csv());
    }
    csv.push('\n');
    write(&path("tradeoff.csv"), &csv)?;
    write(
        &path("tradeoff.svg"),
        &tradeoff_chart(&rows, args.count).svg(),
    )?;
    write(&path("hops.svg"), &hops_chart(&rows, &betas).svg())?;
    print_table(&rows);
    eprintln!(
        "wrote tradeoff.csv, episodes.jsonl, tradeoff.svg, hops.svg to {}",
        args.out.display()
    );
    Ok(())
}

fn write(path: &Path, text: &str) -> anyhow::Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// Energy against time, a line through the alphas per method (standard-error bars).
fn tradeoff_chart(rows: &[Row], count: u32) -> Chart {
    let mut series: Vec<Series> = Vec::new();
    for r in rows {
        let name = match r.beta {
            Some(b) => format!("HHP, beta = {b}"),
            None => "direct flight".to_owned(),
        };
        if series.last().is_none_or(|s| s.name != name) {
            series.push(Series {
                name,
                points: Vec::new(),
            });
        }
        if r.successes > 0
            && let Some(s) = series.last_mut()
        {
            s.points.push(Point {
                x: r.time,
                y: r.energy,
                x_err: r.time_se,
                y_err: r.energy_se,
                label: format!("{}", r.alpha),
            });
        }
    }
    Chart {
        title: format!(
            "Energy-time trade-off ({count} episodes per point, successful ones; labels: alpha)"
        ),
        x_label: "mean time to goal (s)".into(),
        y_label: "mean energy (m flown + hover)".into(),
        series,
    }
}

/// CF attempts and successes per episode against beta (means over the alphas).
fn hops_chart(rows: &[Row], betas: &[f64]) -> Chart {
    let mean_at = |b: f64, f: fn(&Row) -> f64| {
        let v: Vec<f64> = rows.iter().filter(|r| r.beta == Some(b)).map(f).collect();
        v.iter().sum::<f64>() / v.len().max(1) as f64
    };
    let line = |name: &str, f: fn(&Row) -> f64| Series {
        name: name.to_owned(),
        points: betas
            .iter()
            .map(|&b| Point {
                x: b,
                y: mean_at(b, f),
                x_err: 0.0,
                y_err: 0.0,
                label: String::new(),
            })
            .collect(),
    };
    Chart {
        title: "Hops per episode against beta (HHP, mean over the alphas)".into(),
        x_label: "beta".into(),
        y_label: "constrained flights per episode".into(),
        series: vec![
            line("attempted", |r| r.hops_attempted),
            line("successful", |r| r.hops_successful),
        ],
    }
}

fn print_table(rows: &[Row]) {
    println!("| method | beta | alpha | success | energy (se) | time s (se) | hops tried / made |");
    println!("|---|---|---|---|---|---|---|");
    for r in rows {
        let beta = r.beta.map_or("-".to_owned(), |b| b.to_string());
        println!(
            "| {} | {beta} | {} | {}/{} | {:.0} ({:.0}) | {:.0} ({:.0}) | {:.2} / {:.2} |",
            r.method,
            r.alpha,
            r.successes,
            r.episodes,
            r.energy,
            r.energy_se,
            r.time,
            r.time_se,
            r.hops_attempted,
            r.hops_successful
        );
    }
}
