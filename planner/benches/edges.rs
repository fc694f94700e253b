//! Constrained-flight edges on synthetic episodes: what the beta test rejects, how likely the
//! edges the planner prices and attempts are to miss their connection, and how each CF edge
//! cost predicts the executed cost of the flights that boarded.
//!
//! For every beta, the HHP agent (alpha `EDGES_ALPHA`, default 0.5) runs `EDGES_EPISODES`
//! (default 40) seeded grid episodes (seeds 5.., the simulator seeded 15 + i, as `dreamr
//! tradeoff`) through a local layer that records every CF edge the search prices. For each
//! edge the probability of missing the connection is estimated two ways: under the planner's
//! D (N(tau, sigma), sigma the std of the waypoint's observed ETAs or 2.5 s) and under a
//! forecast of the ETA at arrival, N(tau, sqrt(sigma^2 + q tau)) with q the mean squared ETA
//! change per second measured on the episode's feed so far; either way the connection misses
//! when the car arrives before the drone can be at rest on the waypoint (per-axis minimum
//! time). Attempts (a CF macro-action followed from its first plan until BOARD, a miss, an
//! abort or a new target) give the realised miss rate and the executed weighted cost.
//!
//! Run: `cargo bench -p dreamr-planner --bench edges` (env: `EDGES_EPISODES`, `EDGES_ALPHA`,
//! `EDGES_BETAS`, comma-separated; `EDGES_COST=value|expected`, the `cf_edge_cost` parameter;
//! `EDGES_BETA_TEST=0` to search without the beta test; the policy cache as the other benches).

use std::cell::RefCell;
use std::collections::HashMap;
use std::rc::Rc;
use std::sync::Arc;

use dreamr_planner::agent::{AgentConfig, LocalLayer, PlanningAgent};
use dreamr_planner::dynamics::{DroneModel, DroneState};
use dreamr_planner::feed::{Epoch, TransitFeed, Vec2};
use dreamr_planner::global::{
    EdgeWeights, Graph, HhpBounds, HhpWeights, MacroKind, Plan, Planner, SearchConfig, VertexId,
};
use dreamr_planner::params::Params;
use dreamr_planner::policy::{CfAction, PolicyCache, PolicySet, RideAction, axis_time_to_rest};
use dreamr_planner::sim::{Action, Agent, Drone, SimRules, StepEvent, StepView, step};
use dreamr_planner::synthetic::{SyntheticConfig, SyntheticFeed};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// One priced CF edge.
#[derive(Debug, Clone, Copy)]
struct Priced {
    rejected: bool,
    p_d: f64,
    p_forecast: f64,
}

#[derive(Debug, Default)]
struct Log {
    priced: Vec<Priced>,
    /// The ETA diffusion q (s^2 per s) the feed has shown so far.
    q: f64,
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
    log: &'a RefCell<Log>,
}

fn normal_cdf(z: f64) -> f64 {
    // Abramowitz-Stegun 7.1.26 through erf.
    let x = z / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.327_591_1 * x.abs());
    let y = 1.0
        - (((((1.061_405_429 * t - 1.453_152_027) * t) + 1.421_413_741) * t - 0.284_496_736) * t
            + 0.254_829_592)
            * t
            * (-x * x).exp();
    0.5 * (1.0 + if x >= 0.0 { y } else { -y })
}

/// P(the car is due before the drone can be at rest on the waypoint), ETA ~ N(tau, sigma).
fn p_miss(p: &Params, from: &DroneState, to: Vec2, tau: f64, sigma: f64) -> f64 {
    let rel = from.relative_to(to);
    let t = |i: usize| axis_time_to_rest(rel.pos[i], rel.vel[i], p.speed_limit, p.accel_limit);
    let need = t(0).max(t(1));
    if sigma <= 0.0 {
        return f64::from(u8::from(need > tau));
    }
    normal_cdf((need - tau) / sigma)
}

impl EdgeWeights for Recording<'_> {
    fn flight(&self, from: &DroneState, to: Vec2, dt: f64, eta_std: Option<f64>) -> f64 {
        let cost = self.inner.flight(from, to, dt, eta_std);
        let p = self.set.params();
        let sigma = eta_std.unwrap_or(p.car_time_std);
        let mut log = self.log.borrow_mut();
        let forecast = (sigma * sigma + log.q * dt).sqrt();
        log.priced.push(Priced {
            rejected: false,
            p_d: p_miss(p, from, to, dt, sigma),
            p_forecast: p_miss(p, from, to, dt, forecast),
        });
        cost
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
    fn rejected(&self, from: &DroneState, to: Vec2, dt: f64, forecast: f64) -> bool {
        let r = self.inner.rejected(from, to, dt, forecast);
        if r {
            let p = self.set.params();
            let mut log = self.log.borrow_mut();
            log.priced.push(Priced {
                rejected: true,
                p_d: p_miss(p, from, to, dt, p.car_time_std),
                p_forecast: p_miss(p, from, to, dt, forecast),
            });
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
        let mut inner = HhpWeights::new(&self.set, &self.bounds);
        inner.beta_test = beta_test;
        let w = Recording {
            inner,
            set: &self.set,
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
#[derive(Debug, Clone)]
struct Attempt {
    predicted_v: f64,
    predicted_expected: f64,
    p_d: f64,
    p_forecast: f64,
    executed: f64,
    outcome: Outcome,
    /// The target's ETA when last seen.
    eta: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Outcome {
    Open,
    Boarded,
    Missed,
    Aborted,
    Switched,
}

#[derive(Debug, Default)]
struct Totals {
    priced: Vec<Priced>,
    attempts: Vec<Attempt>,
    energy: Vec<f64>,
    time: Vec<f64>,
    success: usize,
    episodes: usize,
}

fn run_beta(p: &Params, alpha: f64, beta: f64, episodes: u64, dir: &std::path::Path) -> Totals {
    let set = Arc::new(
        PolicyCache::new(dir)
            .get(p, alpha, beta, &|_| {})
            .unwrap_or_else(|e| panic!("{e}")),
    );
    let bounds = Arc::new(HhpBounds::new(&set));
    let model = DroneModel::new(p);
    let cfg = SyntheticConfig::default();
    let mut tot = Totals::default();
    for i in 0..episodes {
        let log = Rc::new(RefCell::new(Log::default()));
        let probe = Probe {
            set: set.clone(),
            bounds: bounds.clone(),
            log: log.clone(),
        };
        let mut feed = SyntheticFeed::new(&cfg, 5 + i);
        let h = *feed.header();
        let seed = 15 + i;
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
        let mut etas: HashMap<(String, u32), f64> = HashMap::new();
        let (mut sq, mut secs) = (0.0, 0.0);
        let mut learn = |e: &Epoch, dt: f64, log: &RefCell<Log>| {
            for c in &e.cars {
                for w in c.waypoints() {
                    if let Some(old) = etas.insert((c.id.clone(), w.id), w.eta) {
                        sq += (w.eta - old).powi(2);
                        secs += dt;
                    }
                }
            }
            if secs > 0.0 {
                log.borrow_mut().q = sq / secs;
            }
        };
        learn(&prev, 0.0, &log);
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
            // A new target ends the open attempt and may start one.
            if agent.counters().aborts > aborts
                && let Some((.., k)) = current.take()
            {
                attempts[k].outcome = Outcome::Aborted;
            }
            if current.as_ref().map(|c| (c.0.clone(), c.1)) != key {
                if let Some((.., k)) = current.take()
                    && attempts[k].outcome == Outcome::Open
                {
                    // Left after its ETA came due: the connection was missed.
                    attempts[k].outcome = if prev.time > attempts[k].eta - p.timestep {
                        Outcome::Missed
                    } else {
                        Outcome::Switched
                    };
                }
                if let (Some(t), Some(k)) = (&target, &key) {
                    let value = agent
                        .plan()
                        .and_then(|pl| pl.macros.first())
                        .map_or(f64::NAN, |m| m.value);
                    let tau = t.eta - prev.time;
                    let sigma = agent.graph().eta_std(agent.plan().unwrap().macros[0].to);
                    let from = drone.state;
                    let q = log.borrow().q;
                    let s = sigma.unwrap_or(p.car_time_std);
                    attempts.push(Attempt {
                        predicted_v: value,
                        predicted_expected: set.cf_expected_cost(&from, t.pos, tau, sigma),
                        p_d: p_miss(p, &from, t.pos, tau, s),
                        p_forecast: p_miss(p, &from, t.pos, tau, (s * s + q * tau).sqrt()),
                        executed: 0.0,
                        outcome: Outcome::Open,
                        eta: t.eta,
                    });
                    current = Some((k.0.clone(), k.1, attempts.len() - 1));
                }
            }
            if let (Some((.., k)), Some(t)) = (&current, &target) {
                attempts[*k].eta = t.eta;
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
            if let Some((.., k)) = &current {
                attempts[*k].executed += model.step_cost(alpha, out.energy);
                match out.event {
                    StepEvent::Boarded => {
                        attempts[*k].outcome = Outcome::Boarded;
                        current = None;
                    }
                    StepEvent::BoardFailed => {
                        attempts[*k].outcome = Outcome::Missed;
                        current = None;
                    }
                    _ => {}
                }
            }
            if out.at_goal {
                done = true;
                break;
            }
            learn(&cur, cur.time - prev.time, &log);
            agent.observe(&cur);
            prev = cur;
        }
        // A due connection the drone was not at (CfAction::Missed) shows as a target change
        // after its ETA: count those as misses.
        tot.episodes += 1;
        if done {
            tot.success += 1;
            tot.energy.push(energy);
            tot.time.push(f64::from(steps) * p.timestep);
        }
        tot.priced.extend(log.borrow().priced.iter().copied());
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

fn main() {
    let env = |k: &str| std::env::var(k).ok();
    let episodes: u64 = env("EDGES_EPISODES")
        .and_then(|v| v.parse().ok())
        .unwrap_or(40);
    let alpha: f64 = env("EDGES_ALPHA")
        .and_then(|v| v.parse().ok())
        .unwrap_or(0.5);
    let betas: Vec<f64> = env("EDGES_BETAS")
        .map(|v| v.split(',').filter_map(|x| x.parse().ok()).collect())
        .unwrap_or_else(|| vec![0.35, 0.55, 0.75, 0.95]);
    let dir = PolicyCache::dir_from_env(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../.dreamr/policies"),
    );
    let cost = match env("EDGES_COST").as_deref() {
        Some("expected") => dreamr_planner::params::CfEdgeCost::Expected,
        _ => dreamr_planner::params::CfEdgeCost::Value,
    };
    let p = Params {
        cf_edge_cost: cost,
        ..Params::paper()
    };
    println!(
        "alpha {alpha}, {episodes} episodes per beta, cf_edge_cost {cost:?}, beta test {}\n",
        env("EDGES_BETA_TEST").map_or("on", |v| if v == "0" { "off" } else { "on" })
    );
    println!(
        "| beta | priced CF edges | rejected by the beta test | P(miss) under D: mean / share > 0.1 | P(miss) forecast: mean / share > 0.1 / > beta | attempts / episode | boarded | missed | aborted | switched | mean P(miss) forecast of attempts | energy (se) | time s (se) | success |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut all_attempts = Vec::new();
    for &beta in &betas {
        let t = run_beta(&p, alpha, beta, episodes, &dir);
        let n = t.priced.len().max(1) as f64;
        let rej = t.priced.iter().filter(|e| e.rejected).count();
        let share =
            |f: &dyn Fn(&Priced) -> bool| t.priced.iter().filter(|e| f(e)).count() as f64 / n;
        let count = |o: Outcome| t.attempts.iter().filter(|a| a.outcome == o).count();
        let (e, ese, _) = mean(t.energy.iter().copied());
        let (tm, tse, _) = mean(t.time.iter().copied());
        let pa = mean(t.attempts.iter().map(|a| a.p_forecast)).0;
        println!(
            "| {beta} | {} | {rej} | {:.3} / {:.1}% | {:.3} / {:.1}% / {:.1}% | {:.2} | {} | {} | {} | {} | {pa:.3} | {e:.0} ({ese:.0}) | {tm:.0} ({tse:.0}) | {}/{} |",
            t.priced.len(),
            t.priced.iter().map(|e| e.p_d).sum::<f64>() / n,
            100.0 * share(&|e| e.p_d > 0.1),
            t.priced.iter().map(|e| e.p_forecast).sum::<f64>() / n,
            100.0 * share(&|e| e.p_forecast > 0.1),
            100.0 * share(&|e| e.p_forecast > beta),
            t.attempts.len() as f64 / t.episodes.max(1) as f64,
            count(Outcome::Boarded),
            count(Outcome::Missed),
            count(Outcome::Aborted),
            count(Outcome::Switched),
            t.success,
            t.episodes,
        );
        all_attempts.extend(t.attempts.into_iter().map(|a| (beta, a)));
    }
    println!(
        "\nCalibration: attempts that ended (boarded, missed or aborted), by predicted P(miss)"
    );
    println!(
        "| predicted P(miss) | attempts | D: mean predicted | forecast: mean predicted | realised miss or abort rate |"
    );
    println!("|---|---|---|---|---|");
    for (lo, hi) in [
        (0.0, 0.01),
        (0.01, 0.1),
        (0.1, 0.3),
        (0.3, 0.6),
        (0.6, 1.01),
    ] {
        let sel: Vec<&Attempt> = all_attempts
            .iter()
            .map(|(_, a)| a)
            .filter(|a| a.outcome != Outcome::Switched && a.outcome != Outcome::Open)
            .filter(|a| a.p_forecast >= lo && a.p_forecast < hi)
            .collect();
        let failed = sel.iter().filter(|a| a.outcome != Outcome::Boarded).count();
        println!(
            "| forecast {lo}-{hi} | {} | {:.3} | {:.3} | {:.3} |",
            sel.len(),
            mean(sel.iter().map(|a| a.p_d)).0,
            mean(sel.iter().map(|a| a.p_forecast)).0,
            failed as f64 / sel.len().max(1) as f64
        );
    }
    println!(
        "\nPredicted vs executed weighted cost of the attempts that boarded (from the first plan)"
    );
    println!("| beta | boarded | planned edge value (A*'s cost) | cf_expected_cost | executed |");
    println!("|---|---|---|---|---|");
    for &beta in &betas {
        let sel: Vec<&Attempt> = all_attempts
            .iter()
            .filter(|(b, a)| *b == beta && a.outcome == Outcome::Boarded)
            .map(|(_, a)| a)
            .collect();
        let (v, vse, n) = mean(sel.iter().map(|a| a.predicted_v));
        let (x, xse, _) = mean(sel.iter().map(|a| a.predicted_expected));
        let (ex, exse, _) = mean(sel.iter().map(|a| a.executed));
        println!("| {beta} | {n} | {v:.0} ({vse:.0}) | {x:.0} ({xse:.0}) | {ex:.0} ({exse:.0}) |");
    }
}
