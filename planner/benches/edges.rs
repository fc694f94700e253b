//! Constrained-flight edges and connections: what the beta test rejects, how likely the edges
//! the planner prices and attempts are to miss their connection, how each CF edge cost predicts
//! the executed cost of the flights that boarded, and why connections fail.
//!
//! For every beta, the HHP agent (alpha `EDGES_ALPHA`, default 0.5) runs a set of episodes
//! through a local layer that records every CF edge the search prices, and follows every
//! attempted CF macro-action to its end. The episodes are `EDGES_EPISODES` (default 40) seeded
//! grid episodes (seeds 5.., the simulator seeded 15 + i, as `dreamr tradeoff`), or every
//! episode file (`.json`, `.json.gz`, e.g. from `dreamr export-episode`) in `EDGES_EPISODE_DIR`,
//! each with `EDGES_PAIRS` start and goal pairs (default 1: the file's own; more are drawn as
//! `dreamr simulate --pairs` draws them, with seed `EDGES_PAIR_SEED` + j, default 1).
//!
//! For each priced edge the probability of missing the connection is the one the planner's beta
//! test uses (`PolicySet::cf_miss_probability` with the graph's forecast of the waypoint's ETA);
//! an edge's truth is whether its car reached the waypoint before the drone could have been at
//! rest on it (per-axis minimum time from the edge's state), known once the car passes. Attempts
//! (a CF macro-action followed from its first plan until BOARD, a miss, an abort or a new
//! target) give the realised miss rate, why each failure happened, and the executed cost.
//!
//! Run: `cargo bench -p dreamr-planner --bench edges` (env: `EDGES_EPISODES`, `EDGES_ALPHA`,
//! `EDGES_BETAS`, comma-separated; `EDGES_PARAMS=FILE`, planner parameters as TOML (e.g.
//! `cf_edge_cost = "expected"`); `EDGES_COST=value|expected` sets only `cf_edge_cost`;
//! `EDGES_BETA_TEST=0` to search without the beta test; `EDGES_EPISODE_DIR`, `EDGES_PAIRS`,
//! `EDGES_PAIR_SEED` as above; `EDGES_DUMP=FILE` writes every attempt as a JSON line, `EDGES_DUMP_PRICED=FILE` every
//! priced edge whose car passed, `EDGES_DUMP_RUNS=FILE` every run's energy, time and attempts; the
//! policy cache as the other benches).

use std::cell::RefCell;
use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::Arc;

use dreamr_planner::agent::{AgentConfig, LocalLayer, PlanningAgent};
use dreamr_planner::dynamics::{DroneModel, DroneState};
use dreamr_planner::episode::{EpisodeHeader, EpisodeReader, draw_start_goal, traffic_half_extent};
use dreamr_planner::feed::{Epoch, TransitFeed, Vec2};
use dreamr_planner::global::{
    EdgeWeights, Graph, HhpBounds, HhpWeights, MacroKind, Plan, Planner, SearchConfig, VertexId,
};
use dreamr_planner::params::Params;
use dreamr_planner::policy::{
    CfAction, EtaForecast, PolicyCache, PolicySet, RideAction, axis_time_to_rest,
};
use dreamr_planner::sim::{Action, Agent, Drone, SimRules, StepEvent, StepView, step};
use dreamr_planner::synthetic::{SyntheticConfig, SyntheticFeed};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// One priced CF edge, keyed by its target waypoint until the car passes it.
#[derive(Debug, Clone, serde::Serialize)]
struct Priced {
    rejected: bool,
    /// The forecast P(miss) the planner's beta test uses.
    p_forecast: f64,
    /// The same under the forecast's Gaussian prior alone.
    p_prior: f64,
    /// The look-ahead (s), the graph time, the passes its band had seen, and the arrival
    /// error that would miss (need - dt, s).
    ahead: f64,
    now: f64,
    passes: u32,
    x: f64,
    /// When the drone could be at rest on the waypoint at the earliest (s, episode time).
    ready: f64,
    /// Whether the car reached the waypoint before `ready` (`None` until it passes).
    missed: Option<bool>,
}

#[derive(Debug, Default)]
struct Log {
    /// Priced edges per (car id, waypoint id), resolved when the car passes the waypoint.
    open: HashMap<(String, u32), Vec<Priced>>,
    resolved: Vec<Priced>,
    now: f64,
}

/// HHP's local layer with a recording edge-weight wrapper.
#[derive(Debug)]
struct Probe {
    set: Arc<PolicySet>,
    bounds: Arc<HhpBounds>,
    log: Rc<RefCell<Log>>,
}

struct Recording<'a> {
    inner: HhpWeights<'a>,
    set: &'a PolicySet,
    graph: &'a Graph,
    /// The remaining waypoints by position (the edge-weight calls see a position and a
    /// forecast, whose look-ahead tells waypoints at the same place apart).
    at: HashMap<(u64, u64), Vec<VertexId>>,
    log: &'a RefCell<Log>,
}

fn need(p: &Params, from: &DroneState, to: Vec2) -> f64 {
    let rel = from.relative_to(to);
    let t = |i: usize| axis_time_to_rest(rel.pos[i], rel.vel[i], p.speed_limit, p.accel_limit);
    t(0).max(t(1))
}

impl Recording<'_> {
    fn record(&self, from: &DroneState, to: Vec2, dt: f64, f: &EtaForecast, rejected: bool) {
        let p = self.set.params();
        let g = self.graph;
        let Some(&v) = self
            .at
            .get(&(to[0].to_bits(), to[1].to_bits()))
            .and_then(|vs| {
                vs.iter()
                    .find(|&&v| (g.time(v) - g.now() - f.ahead).abs() < 1e-6)
            })
        else {
            return;
        };
        let Some(c) = g.car(v) else { return };
        let key = (g.car_route(c).id.clone(), g.waypoint_id(v));
        let mut log = self.log.borrow_mut();
        let n = need(p, from, to);
        let ready = log.now + (f.ahead - dt) + n;
        let prior = EtaForecast::observed(f.ahead, Some(f.prior_std()), 0.0);
        let e = Priced {
            rejected,
            p_forecast: self.set.cf_miss_probability(from, to, dt, f),
            p_prior: prior.arrival_cdf(n - dt),
            ahead: f.ahead,
            now: log.now,
            passes: g.eta_errors().passes(f.ahead),
            x: n - dt,
            ready,
            missed: None,
        };
        log.open.entry(key).or_default().push(e);
    }
}

impl EdgeWeights for Recording<'_> {
    fn flight(&self, from: &DroneState, to: Vec2, dt: f64, f: &EtaForecast) -> f64 {
        self.record(from, to, dt, f, false);
        self.inner.flight(from, to, dt, f)
    }
    fn to_goal(&self, from: &DroneState, goal: Vec2) -> f64 {
        self.inner.to_goal(from, goal)
    }
    fn to_goal_at_rest(&self, pos: Vec2, goal: Vec2) -> f64 {
        self.inner.to_goal_at_rest(pos, goal)
    }
    fn ride(&self, dt: f64) -> f64 {
        self.inner.ride(dt)
    }
    fn flight_lower_bound(&self, r: Option<Vec2>, a: f64, dt: f64, s: Option<f64>) -> f64 {
        self.inner.flight_lower_bound(r, a, dt, s)
    }
    fn flight_lower_bound_any(&self, a: f64) -> f64 {
        self.inner.flight_lower_bound_any(a)
    }
    fn rejected(&self, from: &DroneState, to: Vec2, dt: f64, f: &EtaForecast) -> bool {
        let r = self.inner.rejected(from, to, dt, f);
        if r {
            self.record(from, to, dt, f, true);
        }
        r
    }
    fn flight_bound_steps(&self) -> &[(f64, f64)] {
        self.inner.flight_bound_steps()
    }
}

impl LocalLayer for Probe {
    fn params(&self) -> &Params {
        self.set.params()
    }
    fn alpha(&self) -> f64 {
        self.set.alpha()
    }
    fn plan(
        &self,
        planner: &mut Planner,
        graph: &Graph,
        source: VertexId,
        vel: Vec2,
        search: &SearchConfig,
        beta_test: bool,
    ) -> Option<Plan> {
        let mut inner = HhpWeights::new(&self.set, &self.bounds).with_goal(graph.pos(graph.goal()));
        inner.beta_test = beta_test;
        self.log.borrow_mut().now = graph.now();
        let mut at: HashMap<(u64, u64), Vec<VertexId>> = HashMap::new();
        for c in 0..graph.cars_len() {
            let r = graph.car_route(dreamr_planner::global::CarIdx(c as u32));
            for v in r.remaining..r.end {
                let p = graph.pos(VertexId(v));
                at.entry((p[0].to_bits(), p[1].to_bits()))
                    .or_default()
                    .push(VertexId(v));
            }
        }
        let w = Recording {
            inner,
            set: &self.set,
            graph,
            at,
            log: &self.log,
        };
        planner.plan(graph, source, vel, &w, search)
    }
    fn cf_action(
        &mut self,
        d: &DroneState,
        t: Vec2,
        tau: f64,
        s: Option<f64>,
        rng: &mut ChaCha8Rng,
    ) -> CfAction {
        self.set.cf_action(d, t, tau, s, rng)
    }
    fn uf_action(&mut self, d: &DroneState, g: Vec2, rng: &mut ChaCha8Rng) -> Vec2 {
        self.set.uf_action(d, g, rng)
    }
    fn ride_action(&mut self, tau: f64, s: Option<f64>, rng: &mut ChaCha8Rng) -> RideAction {
        self.set.ride_action(tau, s, rng)
    }
}

/// One attempted CF macro-action.
#[derive(Debug, Clone, serde::Serialize)]
struct Attempt {
    episode: String,
    beta: f64,
    car: String,
    waypoint: u32,
    /// When the attempt started, its ETA then (s), and the drone's minimum time to be at rest
    /// on the waypoint then.
    start: f64,
    tau: f64,
    need: f64,
    /// The std of the waypoint's observed ETAs, and how many were observed.
    eta_std: Option<f64>,
    /// The forecast P(miss) the beta test uses.
    p_forecast: f64,
    predicted_v: f64,
    predicted_expected: f64,
    executed: f64,
    outcome: Outcome,
    /// The target's ETA when last seen.
    eta: f64,
    /// When the drone was first at rest on the waypoint (boardable), if it was.
    ready: Option<f64>,
    /// When the car passed the waypoint (from the feed), if seen.
    arrival: Option<f64>,
    /// When the attempt ended.
    end: f64,
    /// BOARDs the car did not come for.
    board_failures: u32,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
enum Outcome {
    Open,
    Boarded,
    /// BOARD sent at rest on the waypoint, but the car was not within reach during the step,
    /// and it passed without the drone on board.
    BoardFailed,
    /// The connection came due with the drone not at rest on the waypoint.
    NotReady,
    /// The car passed the waypoint before the connection came due.
    Passed,
    Aborted,
    /// A new plan chose another target while this one was still valid.
    Switched,
}

#[derive(Debug, Default)]
struct Totals {
    priced: Vec<Priced>,
    unresolved: usize,
    attempts: Vec<Attempt>,
    energy: Vec<f64>,
    time: Vec<f64>,
    success: usize,
    episodes: usize,
    /// Per run: (name, success, energy, time s, attempts that ended: not switched away from).
    runs: Vec<(String, bool, f64, f64, usize)>,
}

/// Where the episodes come from.
enum Source {
    Synthetic(u64),
    Files {
        files: Vec<PathBuf>,
        pairs: u32,
        pair_seed: u64,
    },
}

impl Source {
    fn runs(&self) -> usize {
        match self {
            Source::Synthetic(n) => *n as usize,
            Source::Files { files, pairs, .. } => files.len() * *pairs as usize,
        }
    }

    /// Run `i`: its name, header, feed and simulator seed.
    fn open(&self, i: usize) -> (String, EpisodeHeader, Box<dyn TransitFeed>, u64) {
        match self {
            Source::Synthetic(_) => {
                let feed = SyntheticFeed::new(&SyntheticConfig::default(), 5 + i as u64);
                let h = *feed.header();
                (format!("grid-{}", 5 + i), h, Box::new(feed), 15 + i as u64)
            }
            Source::Files {
                files,
                pairs,
                pair_seed,
            } => {
                let (f, j) = (i / *pairs as usize, i % *pairs as usize);
                let open = || EpisodeReader::open(&files[f]).unwrap_or_else(|e| panic!("{e}"));
                let mut h = *open().header();
                if j > 0 {
                    let first = open().next_epoch().unwrap().expect("an epoch");
                    (h.start, h.goal) =
                        draw_start_goal(traffic_half_extent(&first), pair_seed + j as u64);
                }
                let name = format!("{}#{j}", files[f].display());
                (name, h, Box::new(open()), 15 + i as u64)
            }
        }
    }
}

fn run_beta(p: &Params, alpha: f64, beta: f64, src: &Source, dir: &Path) -> Totals {
    let set = Arc::new(
        PolicyCache::new(dir)
            .get(p, alpha, beta, &|_| {})
            .unwrap_or_else(|e| panic!("{e}")),
    );
    let bounds = Arc::new(HhpBounds::new(&set));
    let model = DroneModel::new(p);
    let mut tot = Totals::default();
    for i in 0..src.runs() {
        let log = Rc::new(RefCell::new(Log::default()));
        let probe = Probe {
            set: set.clone(),
            bounds: bounds.clone(),
            log: log.clone(),
        };
        let (name, h, mut feed, seed) = src.open(i);
        let acfg = AgentConfig {
            seed,
            beta_test: std::env::var("EDGES_BETA_TEST").map_or(true, |v| v != "0"),
            ..AgentConfig::for_params(p)
        };
        let mut agent = PlanningAgent::with_local(probe, acfg, h.start, h.goal);
        let rules = SimRules::new(p).with_goal(h.goal);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let Some(mut prev) = feed.next_epoch().unwrap() else {
            continue;
        };
        // Every waypoint seen: (when last seen, its ETA then); its pass once it is gone.
        let mut seen: HashMap<(String, u32), (f64, f64)> = HashMap::new();
        let mut passes: HashMap<(String, u32), f64> = HashMap::new();
        let note = |e: &Epoch, seen: &mut HashMap<(String, u32), (f64, f64)>| {
            for c in &e.cars {
                for w in c.waypoints() {
                    seen.insert((c.id.clone(), w.id), (e.time, w.eta));
                }
            }
        };
        note(&prev, &mut seen);
        agent.observe(&prev);
        let mut drone = Drone::at_rest(h.start);
        let (mut energy, mut steps, mut done) = (0.0, 0u32, false);
        let mut current: Option<(String, u32, usize)> = None;
        let mut ahead: Option<Epoch> = None;
        let mut attempts: Vec<Attempt> = Vec::new();
        while steps < h.num_epochs - 1 {
            let aborts = agent.counters().aborts;
            let action = agent.act(&drone.state, drone.riding.as_deref());
            let target = agent
                .target()
                .filter(|t| t.kind == MacroKind::ConstrainedFlight && drone.riding.is_none());
            let key = target
                .as_ref()
                .map(|t| (t.car.clone().unwrap_or_default(), t.waypoint));
            if agent.counters().aborts > aborts
                && let Some((.., k)) = current.take()
            {
                attempts[k].outcome = Outcome::Aborted;
                attempts[k].end = prev.time;
            }
            if current.as_ref().map(|c| (c.0.clone(), c.1)) != key {
                if let Some((car, wp, k)) = current.take()
                    && attempts[k].outcome == Outcome::Open
                {
                    attempts[k].outcome =
                        match (passes.contains_key(&(car, wp)), attempts[k].board_failures) {
                            (true, 0) => Outcome::Passed,
                            (true, _) => Outcome::BoardFailed,
                            (false, _) => Outcome::Switched,
                        };
                    attempts[k].end = prev.time;
                }
                if let (Some(t), Some(k)) = (&target, &key) {
                    let pl = agent.plan().unwrap();
                    let value = pl.macros.first().map_or(f64::NAN, |m| m.value);
                    let to = pl.macros[0].to;
                    let graph = agent.graph();
                    let tau = t.eta - prev.time;
                    let sigma = graph.eta_std(to);
                    let from = drone.state;
                    let f = graph.eta_forecast(to, p.car_time_std);
                    attempts.push(Attempt {
                        episode: name.clone(),
                        beta,
                        car: k.0.clone(),
                        waypoint: k.1,
                        start: prev.time,
                        tau,
                        need: need(p, &from, t.pos),
                        eta_std: sigma,
                        p_forecast: set.cf_miss_probability(&from, t.pos, tau, &f),
                        predicted_v: value,
                        predicted_expected: set.cf_estimate(&from, t.pos, tau, &f).flight,
                        executed: 0.0,
                        outcome: Outcome::Open,
                        eta: t.eta,
                        ready: None,
                        arrival: None,
                        end: f64::NAN,
                        board_failures: 0,
                    });
                    current = Some((k.0.clone(), k.1, attempts.len() - 1));
                }
            }
            if let (Some((.., k)), Some(t)) = (&current, &target) {
                attempts[*k].eta = t.eta;
                // Due with the drone not at rest on the waypoint: the connection is missed.
                if t.eta - prev.time < p.timestep && !matches!(action, Action::Board(_)) {
                    attempts[*k].outcome = Outcome::NotReady;
                    attempts[*k].end = prev.time;
                    current = None;
                }
            }
            let Some(cur) = ahead.take().or_else(|| feed.next_epoch().unwrap()) else {
                break;
            };
            // As the episode simulator: a BOARD without tracks peeks one epoch ahead.
            if matches!(action, Action::Board(_)) {
                ahead = feed.next_epoch().unwrap();
            }
            let view = StepView {
                prev: &prev,
                cur: &cur,
                next: ahead.as_ref(),
            };
            let out = step(&mut drone, &action, &view, &model, &rules, &mut rng);
            energy += out.energy;
            steps += 1;
            if let (Some((.., k)), Some(t)) = (&current, &target) {
                let a = &mut attempts[*k];
                a.executed += model.step_cost(alpha, out.energy);
                let rel = drone.state.relative_to(t.pos);
                if a.ready.is_none() && drone.riding.is_none() && model.in_success_set(&rel) {
                    a.ready = Some(cur.time);
                }
                match out.event {
                    StepEvent::Boarded => {
                        a.outcome = Outcome::Boarded;
                        a.end = cur.time;
                        current = None;
                    }
                    // The agent may wait for the car and board again.
                    StepEvent::BoardFailed => a.board_failures += 1,
                    _ => {}
                }
            }
            // Passes: waypoints of a car still in the feed that are no longer in its route.
            for c in &prev.cars {
                let Some(now) = cur.car(&c.id) else { continue };
                for w in c.waypoints() {
                    if now.waypoint(w.id).is_none() {
                        let k = (c.id.clone(), w.id);
                        let (t0, eta) = seen[&k];
                        let at = eta.clamp(t0, cur.time);
                        let mut log = log.borrow_mut();
                        if let Some(es) = log.open.remove(&k) {
                            for mut e in es {
                                e.missed = Some(at < e.ready);
                                log.resolved.push(e);
                            }
                        }
                        passes.insert(k, at);
                    }
                }
            }
            note(&cur, &mut seen);
            if out.at_goal {
                done = true;
                break;
            }
            agent.observe(&cur);
            prev = cur;
        }
        tot.episodes += 1;
        if done {
            tot.success += 1;
            tot.energy.push(energy);
            tot.time.push(f64::from(steps) * p.timestep);
        }
        for a in &mut attempts {
            a.arrival = passes.get(&(a.car.clone(), a.waypoint)).copied();
        }
        tot.runs.push((
            name.clone(),
            done,
            energy,
            f64::from(steps) * p.timestep,
            attempts
                .iter()
                .filter(|a| !matches!(a.outcome, Outcome::Switched | Outcome::Open))
                .count(),
        ));
        let mut log = log.borrow_mut();
        tot.unresolved += log.open.values().map(Vec::len).sum::<usize>();
        tot.priced.append(&mut log.resolved);
        tot.attempts.extend(attempts);
    }
    tot
}

fn mean(v: impl Iterator<Item = f64>) -> (f64, f64, usize) {
    let v: Vec<f64> = v.collect();
    let n = v.len();
    if n == 0 {
        return (f64::NAN, f64::NAN, 0);
    }
    let m = v.iter().sum::<f64>() / n as f64;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n.max(2) - 1) as f64;
    (m, (var / n as f64).sqrt(), n)
}

/// Reliability bins of predicted probabilities.
const BINS: [(f64, f64); 8] = [
    (0.0, 0.01),
    (0.01, 0.05),
    (0.05, 0.1),
    (0.1, 0.2),
    (0.2, 0.35),
    (0.35, 0.55),
    (0.55, 0.75),
    (0.75, 1.01),
];

fn reliability(rows: &[(f64, bool)]) {
    println!("| predicted P(miss) | count | mean predicted | observed miss rate (se) |");
    println!("|---|---|---|---|");
    for (lo, hi) in BINS {
        let sel: Vec<&(f64, bool)> = rows.iter().filter(|r| r.0 >= lo && r.0 < hi).collect();
        if sel.is_empty() {
            println!("| {lo}-{} | 0 | | |", hi.min(1.0));
            continue;
        }
        let n = sel.len() as f64;
        let obs = sel.iter().filter(|r| r.1).count() as f64 / n;
        println!(
            "| {lo}-{} | {} | {:.3} | {:.3} ({:.3}) |",
            hi.min(1.0),
            sel.len(),
            sel.iter().map(|r| r.0).sum::<f64>() / n,
            obs,
            (obs * (1.0 - obs) / n).sqrt()
        );
    }
}

fn main() {
    let env = |k: &str| std::env::var(k).ok();
    let alpha: f64 = env("EDGES_ALPHA")
        .and_then(|v| v.parse().ok())
        .unwrap_or(0.5);
    let betas: Vec<f64> = env("EDGES_BETAS")
        .map(|v| v.split(',').filter_map(|x| x.parse().ok()).collect())
        .unwrap_or_else(|| vec![0.35, 0.55, 0.75, 0.95]);
    let dir = PolicyCache::dir_from_env(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../.dreamr/policies"),
    );
    let mut p = match env("EDGES_PARAMS") {
        Some(f) => Params::from_toml_str(&std::fs::read_to_string(&f).expect("EDGES_PARAMS"))
            .unwrap_or_else(|e| panic!("{f}: {e}")),
        None => Params::paper(),
    };
    match env("EDGES_COST").as_deref() {
        Some("expected") => p.cf_edge_cost = dreamr_planner::params::CfEdgeCost::Expected,
        Some("value") => p.cf_edge_cost = dreamr_planner::params::CfEdgeCost::Value,
        _ => {}
    }
    let src = match env("EDGES_EPISODE_DIR") {
        Some(d) => {
            let mut files: Vec<PathBuf> = std::fs::read_dir(&d)
                .unwrap_or_else(|e| panic!("{d}: {e}"))
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| {
                    let n = f.to_string_lossy();
                    n.ends_with(".json") || n.ends_with(".json.gz")
                })
                .collect();
            files.sort();
            Source::Files {
                files,
                pairs: env("EDGES_PAIRS").and_then(|v| v.parse().ok()).unwrap_or(1),
                pair_seed: env("EDGES_PAIR_SEED")
                    .and_then(|v| v.parse().ok())
                    .unwrap_or(1),
            }
        }
        None => Source::Synthetic(
            env("EDGES_EPISODES")
                .and_then(|v| v.parse().ok())
                .unwrap_or(40),
        ),
    };
    println!(
        "alpha {alpha}, {} runs per beta, cf_edge_cost {:?}, beta test {}\n",
        src.runs(),
        p.cf_edge_cost,
        env("EDGES_BETA_TEST").map_or("on", |v| if v == "0" { "off" } else { "on" })
    );
    println!(
        "| beta | priced CF edges | rejected by the beta test | P(miss) forecast: mean / share > 0.1 / > beta | attempts / run | boarded | board failed | not ready | passed | aborted | switched | energy (se) | time s (se) | success |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut all_attempts = Vec::new();
    let mut all_priced = Vec::new();
    let mut runs_out = env("EDGES_DUMP_RUNS")
        .map(|f| std::io::BufWriter::new(std::fs::File::create(&f).expect("EDGES_DUMP_RUNS")));
    for &beta in &betas {
        let t = run_beta(&p, alpha, beta, &src, &dir);
        if let Some(out) = runs_out.as_mut() {
            for (name, success, energy, time, attempts) in &t.runs {
                let row = serde_json::json!({
                    "beta": beta, "episode": name, "success": success,
                    "energy": energy, "time": time, "attempts": attempts,
                });
                writeln!(out, "{row}").expect("EDGES_DUMP_RUNS");
            }
            out.flush().expect("EDGES_DUMP_RUNS");
        }
        let n = t.priced.len().max(1) as f64;
        let rej = t.priced.iter().filter(|e| e.rejected).count();
        let share =
            |f: &dyn Fn(&Priced) -> bool| t.priced.iter().filter(|e| f(e)).count() as f64 / n;
        let count = |o: Outcome| t.attempts.iter().filter(|a| a.outcome == o).count();
        let (e, ese, _) = mean(t.energy.iter().copied());
        let (tm, tse, _) = mean(t.time.iter().copied());
        println!(
            "| {beta} | {} (+{} unresolved) | {rej} | {:.3} / {:.1}% / {:.1}% | {:.2} | {} | {} | {} | {} | {} | {} | {e:.0} ({ese:.0}) | {tm:.0} ({tse:.0}) | {}/{} |",
            t.priced.len(),
            t.unresolved,
            t.priced.iter().map(|e| e.p_forecast).sum::<f64>() / n,
            100.0 * share(&|e| e.p_forecast > 0.1),
            100.0 * share(&|e| e.p_forecast > beta),
            t.attempts.len() as f64 / t.episodes.max(1) as f64,
            count(Outcome::Boarded),
            count(Outcome::BoardFailed),
            count(Outcome::NotReady),
            count(Outcome::Passed),
            count(Outcome::Aborted),
            count(Outcome::Switched),
            t.success,
            t.episodes,
        );
        all_priced.extend(t.priced);
        all_attempts.extend(t.attempts);
    }
    println!(
        "\nReliability of the forecast over every priced edge (truth: the car passed before the drone could be at rest there)"
    );
    let rows: Vec<(f64, bool)> = all_priced
        .iter()
        .filter_map(|e| e.missed.map(|m| (e.p_forecast, m)))
        .collect();
    reliability(&rows);
    println!(
        "\nReliability over the attempts that ended (boarded, failed, not ready, passed or aborted)"
    );
    let rows: Vec<(f64, bool)> = all_attempts
        .iter()
        .filter(|a| !matches!(a.outcome, Outcome::Switched | Outcome::Open))
        .map(|a| (a.p_forecast, a.outcome != Outcome::Boarded))
        .collect();
    reliability(&rows);
    println!(
        "\nPredicted vs executed weighted cost of the attempts that boarded (from the first plan)"
    );
    println!("| beta | boarded | planned edge value (A*'s cost) | cf_expected_cost | executed |");
    println!("|---|---|---|---|---|");
    for &beta in &betas {
        let sel: Vec<&Attempt> = all_attempts
            .iter()
            .filter(|a| a.beta == beta && a.outcome == Outcome::Boarded)
            .collect();
        let (v, vse, n) = mean(sel.iter().map(|a| a.predicted_v));
        let (x, xse, _) = mean(sel.iter().map(|a| a.predicted_expected));
        let (ex, exse, _) = mean(sel.iter().map(|a| a.executed));
        println!("| {beta} | {n} | {v:.0} ({vse:.0}) | {x:.0} ({xse:.0}) | {ex:.0} ({exse:.0}) |");
    }
    if let Some(path) = env("EDGES_DUMP_PRICED") {
        let mut out = std::io::BufWriter::new(std::fs::File::create(&path).expect("dump"));
        for e in &all_priced {
            serde_json::to_writer(&mut out, e).expect("dump");
            writeln!(out).expect("dump");
        }
    }
    if let Some(path) = env("EDGES_DUMP") {
        let mut out = std::io::BufWriter::new(std::fs::File::create(&path).expect("EDGES_DUMP"));
        for a in &all_attempts {
            serde_json::to_writer(&mut out, a).expect("dump");
            writeln!(out).expect("dump");
        }
    }
}
