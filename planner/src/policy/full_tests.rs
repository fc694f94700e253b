//! Behaviour of the full-size policies (paper parameters, alpha 0.5) in closed loop.
//!
//! The policy sets are solved once per test binary and cached in the system temp directory
//! (keyed by the parameter hash, so later runs only load them). Trials are seeded: a drone at
//! rest flies to a waypoint 1 to 3 km away in a random direction, with the ETA a multiple
//! `slack` of the per-axis rest-to-rest minimum time; each step applies the CF action.

use super::*;
use crate::dynamics::DroneState;
use crate::policy::EtaForecast;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::OnceLock;

const ALPHA: f64 = 0.5;

fn set(beta: f64) -> PolicySet {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    let dir = DIR.get_or_init(|| {
        let dir = std::env::temp_dir().join("dreamr-planner-test-policies");
        let cache = PolicyCache::new(&dir);
        // Solve every beta of the paper once (one lock-stepped build), then only load.
        cache
            .get(&Params::paper(), ALPHA, 0.75, &|_| {})
            .expect("full-size build");
        dir
    });
    PolicyCache::new(dir)
        .get(&Params::paper(), ALPHA, beta, &|_| {})
        .expect("cached set")
}

struct Outcome {
    action: CfAction,
    predicted: f64,
    /// -V, `cf_edge_cost`.
    plain: f64,
    executed: f64,
}

fn trial(set: &PolicySet, dist: f64, slack: f64, seed: u64) -> Outcome {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let angle = rng.random::<f64>() * std::f64::consts::TAU;
    let target = [dist * angle.cos(), dist * angle.sin()];
    let p = set.params();
    let far_axis = target[0].abs().max(target[1].abs());
    let mut tau = slack * min_axis_time(far_axis, p.speed_limit, p.accel_limit);
    let mut drone = DroneState::at_rest([0.0, 0.0]);
    let predicted =
        set.cf_expected_cost(&drone, target, tau, &EtaForecast::observed(tau, None, 2.5));
    let plain = set.cf_edge_cost(&drone, target, tau, None);
    let m = *set.model();
    let mut executed = 0.0;
    loop {
        match set.cf_action(&drone, target, tau, None, &mut rng) {
            CfAction::Accelerate(u) => {
                let next = m.step_noisy(&drone, u, &mut rng);
                executed += m.step_cost(ALPHA, m.step_energy(&drone, &next));
                drone = next;
                tau -= p.timestep;
            }
            action => {
                return Outcome {
                    action,
                    predicted,
                    plain,
                    executed,
                };
            }
        }
    }
}

fn count(set: &PolicySet, dist: f64, slack: f64, action: CfAction) -> usize {
    (0..100)
        .filter(|&s| trial(set, dist, slack, s).action == action)
        .count()
}

#[test]
fn feasible_etas_end_in_a_boardable_hover() {
    let set = set(0.75);
    let boarded = (0..100)
        .filter(|&s| {
            let dist = 1000.0 + 20.0 * s as f64;
            trial(&set, dist, 1.5, s).action == CfAction::Board
        })
        .count();
    assert!(boarded >= 95, "only {boarded} of 100 trials boarded");
}

#[test]
fn aborts_grow_as_the_eta_becomes_infeasible() {
    let set = set(0.75);
    let aborts: Vec<usize> = [0.85, 0.95, 1.0, 1.5]
        .iter()
        .map(|&s| count(&set, 2000.0, s, CfAction::Abort))
        .collect();
    eprintln!("aborts per 100 at slack 0.85, 0.95, 1.0, 1.5: {aborts:?}");
    assert!(aborts.windows(2).all(|w| w[0] >= w[1]), "{aborts:?}");
    assert!(aborts[0] > aborts[3] + 50, "{aborts:?}");
}

#[test]
fn aborts_grow_as_beta_falls() {
    for dist in [1000.0, 2000.0] {
        let aborts: Vec<usize> = [0.35, 0.75, 0.95]
            .iter()
            .map(|&b| count(&set(b), dist, 0.95, CfAction::Abort))
            .collect();
        eprintln!("aborts per 100 at {dist} m, slack 0.95, beta 0.35, 0.75, 0.95: {aborts:?}");
        assert!(aborts.windows(2).all(|w| w[0] >= w[1]), "{aborts:?}");
        assert!(aborts[0] > aborts[2], "{aborts:?}");
    }
}

#[test]
fn predicted_cf_cost_matches_the_executed_cost() {
    // Issue 4: the expected edge cost is within 10% of what successful flights cost, 1 to 3 km away,
    // from a tight (1.2x the minimum time) to a loose (2x) ETA.
    let set = set(0.75);
    for dist in [1000.0, 2000.0, 3000.0] {
        for slack in [1.2, 1.5, 2.0] {
            let ok: Vec<Outcome> = (0..40)
                .map(|s| trial(&set, dist, slack, s))
                .filter(|o| o.action == CfAction::Board)
                .collect();
            assert!(
                ok.len() >= 38,
                "{dist} m, slack {slack}: {} boarded",
                ok.len()
            );
            let pred = ok.iter().map(|o| o.predicted).sum::<f64>() / ok.len() as f64;
            let exec = ok.iter().map(|o| o.executed).sum::<f64>() / ok.len() as f64;
            let plain = ok.iter().map(|o| o.plain).sum::<f64>() / ok.len() as f64;
            let worst = ok
                .iter()
                .map(|o| (o.predicted / o.executed - 1.0).abs())
                .fold(0.0, f64::max);
            eprintln!(
                "{dist} m, slack {slack}: predicted {pred:.0} (-V {plain:.0}), executed {exec:.0} ({:+.1}%), \
                 worst trial {:.1}% over {} successes",
                100.0 * (pred / exec - 1.0),
                100.0 * worst,
                ok.len()
            );
            assert!(
                (pred - exec).abs() <= 0.1 * exec,
                "{dist} m, slack {slack}: predicted {pred} executed {exec}"
            );
        }
    }
}

#[test]
fn predicted_uf_cost_matches_the_executed_cost() {
    let set = set(0.75);
    let m = *set.model();
    let (mut pred, mut exec) = (0.0, 0.0);
    for seed in 0..20u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let angle = rng.random::<f64>() * std::f64::consts::TAU;
        let dist = 1000.0 + 100.0 * seed as f64;
        let goal = [dist * angle.cos(), dist * angle.sin()];
        let mut drone = DroneState::at_rest([0.0, 0.0]);
        pred += set.uf_edge_cost(&drone, goal);
        for _ in 0..400 {
            if m.in_success_set(&drone.relative_to(goal)) {
                break;
            }
            let u = set.uf_action(&drone, goal, &mut rng);
            let next = m.step_noisy(&drone, u, &mut rng);
            exec += m.step_cost(ALPHA, m.step_energy(&drone, &next));
            drone = next;
        }
        assert!(
            m.in_success_set(&drone.relative_to(goal)),
            "seed {seed}: goal not reached"
        );
    }
    eprintln!("UF predicted {pred:.0}, executed {exec:.0}");
    assert!(
        (pred - exec).abs() <= 0.1 * exec,
        "predicted {pred} executed {exec}"
    );
}
