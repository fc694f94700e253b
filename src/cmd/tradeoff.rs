//! `dreamr tradeoff`: the paper's energy-time trade-off and hops-vs-beta figures on synthetic
//! grid episodes: HHP at every (beta, alpha), the RHC baseline and the direct flight at every
//! alpha, each on the same seeded episodes, as a CSV, every episode's metrics, and two SVG plots.
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::Context as _;
use clap::Args;
use dreamr_planner::global::HhpBounds;
use dreamr_planner::policy::PolicySet;
use dreamr_planner::sim::Metrics;
use dreamr_planner::synthetic::{SyntheticConfig, SyntheticFeed};

use super::grid::{PlannerArgs, ScenarioArgs, agent, bar, policy_set, run_one};
use crate::plot::{Chart, Point, Series};
use dreamr_planner::agent::AgentKind;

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
}

impl Sweep<'_> {
    /// `kind` with the policies `set` on every episode, in seed order.
    fn run(
        &self,
        kind: AgentKind,
        set: &Arc<PolicySet>,
        bounds: &Arc<HhpBounds>,
    ) -> anyhow::Result<Vec<Metrics>> {
        let (a, first) = (self.args, self.args.scenario.seed());
        let mut out = Vec::with_capacity(a.count as usize);
        for i in 0..u64::from(a.count) {
            let mut feed = SyntheticFeed::new(self.cfg, first + i);
            let h = *feed.header();
            let seed = a.planner.sim_seed + i;
            let mut agent = agent(kind, a.planner.replan_period, set, bounds, &h, seed);
            let r = run_one(agent.as_mut(), &mut feed, &h, set, seed, (None, false))
                .with_context(|| format!("episode of seed {}", first + i))?;
            out.push(r.metrics);
        }
        Ok(out)
    }
}

/// Runs `dreamr tradeoff`.
pub fn run(args: TradeoffArgs) -> anyhow::Result<()> {
    let params = super::load_params(args.planner.params.as_deref())?;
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
    let sweep = Sweep {
        args: &args,
        cfg: &cfg,
    };
    let mut settings: Vec<(AgentKind, Option<f64>)> =
        betas.iter().map(|&b| (AgentKind::Hhp, Some(b))).collect();
    settings.push((AgentKind::Rhc, None));
    settings.push((AgentKind::Direct, None));
    // runs[setting][alpha]; each (alpha, beta) policy set loaded once: RHC and the direct
    // flight need no abort policy, so they fly with the first beta's (RHC only takes its
    // parameters and alpha).
    let mut runs: Vec<Vec<Vec<Metrics>>> = vec![Vec::new(); settings.len()];
    let bar = bar((settings.len() * alphas.len()) as u64, "points");
    for &alpha in &alphas {
        for (k, &beta) in betas.iter().enumerate() {
            let dir = args.planner.cache_dir.as_deref();
            let set = Arc::new(policy_set(dir, &params, alpha, beta)?);
            let bounds = Arc::new(HhpBounds::new(&set));
            runs[k].push(sweep.run(AgentKind::Hhp, &set, &bounds)?);
            bar.inc(1);
            if k == 0 {
                for (j, &(kind, _)) in settings.iter().enumerate().skip(betas.len()) {
                    runs[j].push(sweep.run(kind, &set, &bounds)?);
                    bar.inc(1);
                }
            }
        }
    }
    let mut rows = Vec::new();
    for (&(kind, beta), per_alpha) in settings.iter().zip(&runs) {
        let method = kind.name();
        for (&alpha, point) in alphas.iter().zip(per_alpha) {
            for (i, m) in point.iter().enumerate() {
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
            rows.push(Row::new(method, beta, alpha, point));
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
        let name = match (r.beta, r.method) {
            (Some(b), _) => format!("HHP, beta = {b}"),
            (None, "rhc") => "RHC".to_owned(),
            (None, _) => "direct flight".to_owned(),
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
