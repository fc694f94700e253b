//! The workers of `dreamr sweep run`: each pulls the next pending task, runs its episode
//! (a synthetic or file episode through `grid::run_one`, a network episode as a whole
//! co-simulation through `dreamr_bridge::session::run_session`, one SUMO per worker) and
//! appends its result line to the shard's log.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use anyhow::{Context as _, bail};
use dreamr_bridge::session::{SessionConfig, default_start_goal, run_session};
use dreamr_bridge::sumo_feed::FeedConfig;
use dreamr_planner::dynamics::DroneModel;
use dreamr_planner::episode::{EpisodeHeader, EpisodeReader};
use dreamr_planner::global::HhpBounds;
use dreamr_planner::params::Params;
use dreamr_planner::policy::{PolicyCache, PolicySet};
use dreamr_planner::sim::SimRules;
use dreamr_planner::synthetic::SyntheticFeed;
use indicatif::ProgressBar;

use super::config::{Source, SweepConfig};
use super::exec::{INTERRUPTED, World, file_name};
use super::store::{CosimExtras, Log, Record};
use super::tasks::{self, Task};
use crate::cmd::grid::{agent, run_one};

/// One alpha's policy sets, by beta, with their edge-weight bounds.
type AlphaSets = Vec<(f64, Arc<PolicySet>, Arc<HhpBounds>)>;

/// The policy sets of the alphas in flight, loaded once and shared by the workers. Tasks come
/// in alpha order, so asking for an alpha forgets the smaller ones (a task still running
/// holds its own reference).
pub(super) struct PolicyStore {
    pub(super) cache: PolicyCache,
    pub(super) params: Params,
    pub(super) needed: BTreeMap<u64, (f64, Vec<f64>)>,
    pub(super) loaded: Mutex<Vec<(u64, Arc<AlphaSets>)>>,
}

impl PolicyStore {
    fn get(&self, alpha: f64) -> anyhow::Result<Arc<AlphaSets>> {
        let mut loaded = self.loaded.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((_, s)) = loaded.iter().find(|(a, _)| *a == alpha.to_bits()) {
            return Ok(s.clone());
        }
        let betas = self
            .needed
            .get(&alpha.to_bits())
            .map(|(_, b)| b.clone())
            .unwrap_or_default();
        let mut sets = Vec::new();
        for beta in betas {
            let set = self
                .cache
                .get(&self.params, alpha, beta, &|_| {})
                .with_context(|| format!("policies of alpha {alpha} beta {beta}"))?;
            let bounds = Arc::new(HhpBounds::new(&set));
            sets.push((beta, Arc::new(set), bounds));
        }
        let sets = Arc::new(sets);
        loaded.retain(|(a, _)| f64::from_bits(*a) > alpha);
        loaded.push((alpha.to_bits(), sets.clone()));
        Ok(sets)
    }
}

/// A task that did not finish because the sweep was interrupted.
#[derive(Debug)]
struct Interrupted;

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("interrupted")
    }
}

impl std::error::Error for Interrupted {}

/// Everything a worker needs.
pub(super) struct Exec<'a> {
    pub(super) cfg: &'a SweepConfig,
    pub(super) world: &'a World,
    pub(super) store: PolicyStore,
    pub(super) log: &'a Log,
    /// Where co-simulations write their outputs: kept runs, or a scratch directory.
    pub(super) runs: RunsDir,
    /// Run the other tasks past a failure.
    pub(super) keep_going: bool,
    /// Set after a failure (without --keep-going): no new task starts.
    pub(super) halt: AtomicBool,
}

pub(super) enum RunsDir {
    Keep(PathBuf),
    Scratch(tempfile::TempDir),
}

impl Exec<'_> {
    pub(super) fn worker(
        &self,
        w: usize,
        pending: &[Task],
        (next, ran): (&AtomicUsize, &AtomicUsize),
        failures: &Mutex<Vec<(Task, anyhow::Error)>>,
        bar: &ProgressBar,
    ) {
        loop {
            if INTERRUPTED.load(Ordering::SeqCst) || self.halt.load(Ordering::SeqCst) {
                return;
            }
            let k = next.fetch_add(1, Ordering::SeqCst);
            let Some(task) = pending.get(k) else {
                return;
            };
            let done = self
                .run_task(task, w)
                .and_then(|r| self.log.append(&r.to_line()));
            match done {
                Ok(()) => {
                    ran.fetch_add(1, Ordering::SeqCst);
                    bar.inc(1);
                }
                Err(e) if e.is::<Interrupted>() => return,
                Err(e) => {
                    bar.suspend(|| eprintln!("error: {}: {e:#}", task.describe()));
                    let mut f = failures.lock().unwrap_or_else(|e| e.into_inner());
                    f.push((*task, e));
                    bar.set_message(format!("{} failed", f.len()));
                    if !self.keep_going {
                        self.halt.store(true, Ordering::SeqCst);
                    }
                }
            }
        }
    }

    /// The task's result (the episode run start to end).
    fn run_task(&self, task: &Task, worker: usize) -> anyhow::Result<Record> {
        let sets = self.store.get(task.alpha)?;
        let beta = task.method.policy_beta(self.cfg.fallback_beta());
        let Some((_, set, bounds)) = sets.iter().find(|(b, _, _)| *b == beta) else {
            bail!(
                "no policy set of beta {beta} was loaded for alpha {}",
                task.alpha
            );
        };
        let episode_seed = tasks::episode_seed(&self.cfg.source, task.episode);
        let sim_seed = tasks::sim_seed(self.cfg.sim_seed, task);
        let kind = task.method.method.spec().agent;
        let mut rec = Record {
            method: task.method.method,
            beta: task.method.beta,
            alpha: task.alpha,
            episode: task.episode,
            episode_seed,
            episode_file: None,
            sim_seed,
            metrics: Default::default(),
            cosim: None,
        };
        let replan = self.cfg.replan_period;
        match self.world {
            World::Synthetic(generator) => {
                let mut feed = SyntheticFeed::new(generator, episode_seed.unwrap_or(0));
                let h = *feed.header();
                let mut a = agent(kind, replan, set, bounds, &h, sim_seed);
                rec.metrics =
                    run_one(a.as_mut(), &mut feed, &h, set, sim_seed, (None, false))?.metrics;
            }
            World::Episodes(paths) => {
                let path = &paths[task.episode as usize];
                let mut feed = EpisodeReader::open(path)
                    .with_context(|| format!("episode file {}", path.display()))?;
                let h = *feed.header();
                let mut a = agent(kind, replan, set, bounds, &h, sim_seed);
                rec.metrics = run_one(a.as_mut(), &mut feed, &h, set, sim_seed, (None, false))
                    .with_context(|| format!("episode file {}", path.display()))?
                    .metrics;
                rec.episode_file = Some(file_name(path));
            }
            World::Network(w) => {
                let seed = episode_seed.unwrap_or(0);
                let dir = self.run_dir(task, worker);
                let (m, extras) = self.cosim(w, set, bounds, (kind, seed, sim_seed), &dir)?;
                (rec.metrics, rec.cosim) = (m, Some(extras));
            }
        }
        Ok(rec)
    }

    fn run_dir(&self, task: &Task, worker: usize) -> PathBuf {
        match &self.runs {
            RunsDir::Keep(d) => d.join(format!(
                "{}-alpha{}-episode{}",
                task.method.key(),
                task.alpha,
                task.episode
            )),
            RunsDir::Scratch(t) => t.path().join(format!("worker-{worker}")),
        }
    }

    /// One co-simulated episode: SUMO seeded with the episode's seed, the drone's start and
    /// goal drawn from it, the drone's noise from the task's own seed.
    fn cosim(
        &self,
        w: &crate::cmd::run::World,
        set: &Arc<PolicySet>,
        bounds: &Arc<HhpBounds>,
        (kind, seed, sim_seed): (dreamr_planner::agent::AgentKind, u64, u64),
        dir: &Path,
    ) -> anyhow::Result<(dreamr_planner::sim::Metrics, CosimExtras)> {
        let Source::Network {
            minutes,
            warmup,
            epoch,
            waypoint_spacing,
            ..
        } = self.cfg.source
        else {
            bail!("a co-simulation needs a network source");
        };
        let (start, goal) = default_start_goal(w.net.location.conv_boundary, seed);
        let feed = feed_config(w, minutes, warmup, epoch, waypoint_spacing, seed)?;
        let header = EpisodeHeader {
            num_epochs: (feed.horizon / epoch).round() as u32,
            start,
            goal,
            epoch_duration: epoch,
        };
        let mut a = agent(kind, self.cfg.replan_period, set, bounds, &header, sim_seed);
        let session = SessionConfig {
            network: w.name.clone(),
            out_dir: dir.to_path_buf(),
            feed,
            start: Some(start),
            goal: Some(goal),
            seed: sim_seed,
            pickup: false,
            attribution: w.attribution.clone(),
            compress_trace: matches!(self.runs, RunsDir::Keep(_)),
            interrupt: Some(&INTERRUPTED),
        };
        let (model, rules) = (
            DroneModel::new(&self.cfg.params),
            SimRules::new(&self.cfg.params),
        );
        let report = run_session(
            &w.sumo,
            &w.sumocfg,
            w.net.clone(),
            &session,
            a.as_mut(),
            &model,
            &rules,
            &mut |_| {},
        )
        .context("running the co-simulation")?;
        if let Some(e) = &report.error {
            if INTERRUPTED.load(Ordering::SeqCst) {
                return Err(Interrupted.into());
            }
            bail!("the co-simulation ended early: {e}");
        }
        let extras = CosimExtras {
            start,
            goal,
            rides: report.rides.len() as u32,
            // fold from +0.0: an empty f64 sum is -0.0
            ridden_m: report.rides.iter().fold(0.0, |a, r| a + r.distance),
            cars_lost: report.cars_lost,
        };
        Ok((report.metrics, extras))
    }
}

/// The feed of one episode, as `dreamr run` sets it up, SUMO seeded with `seed` (a user's
/// scenario with its own options, cut at its end).
fn feed_config(
    w: &crate::cmd::run::World,
    minutes: f64,
    warmup: f64,
    epoch: f64,
    spacing: f64,
    seed: u64,
) -> anyhow::Result<FeedConfig> {
    let mut cfg = FeedConfig {
        epoch_duration: epoch,
        warmup,
        horizon: minutes * 60.0,
        ..FeedConfig::default()
    };
    cfg.waypoints.min_spacing = spacing;
    cfg.prior = w.eta_prior.clone();
    match &w.scenario {
        None => cfg.sumo_args = vec!["--seed".into(), seed.to_string().into()],
        Some(s) => crate::cmd::run::apply_scenario(s, (epoch, warmup), Some(seed), &mut cfg)?,
    }
    Ok(cfg)
}
