//! Hand-made one- and two-car episodes with known best plans, run with the full-size policies
//! (solved once into the policy cache, `$DREAMR_POLICY_CACHE`, else `$DREAMR_CACHE_DIR/policies`, else `.dreamr/policies`, as the CLI).

use std::sync::{Arc, Mutex};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::dynamics::{DroneModel, DroneState};
use crate::feed::{CarInfo, Epoch, Vec2, VecFeed, Waypoint};
use crate::params::Params;
use crate::policy::{PolicyCache, PolicySet};
use crate::sim::{EpisodeSetup, Metrics, SimRules, run_episode};

static SETS: Mutex<Vec<(u64, Arc<PolicySet>)>> = Mutex::new(Vec::new());

/// The full-size set for `alpha` (beta 0.75), from the cache or solved into it.
fn policies(alpha: f64) -> Arc<PolicySet> {
    let mut sets = SETS.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((_, s)) = sets.iter().find(|(a, _)| *a == alpha.to_bits()) {
        return s.clone();
    }
    let dir = PolicyCache::dir_from_env(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../.dreamr/policies"),
    );
    let set = Arc::new(
        PolicyCache::new(dir)
            .get(&Params::paper(), alpha, 0.75, &|_| {})
            .unwrap(),
    );
    sets.push((alpha.to_bits(), set.clone()));
    set
}

/// A car driving a polyline at the given ETAs; `eta_shift(t)` is added to every ETA still
/// ahead at epoch time t (a speed-up when negative).
struct Car {
    id: &'static str,
    start: Vec2,
    t0: f64,
    points: Vec<(Vec2, f64)>,
    eta_shift: fn(f64) -> f64,
}

impl Car {
    fn at(&self, t: f64) -> Option<CarInfo> {
        if t < self.t0 {
            return None;
        }
        let pts: Vec<(Vec2, f64)> = self
            .points
            .iter()
            .map(|&(p, eta)| (p, eta + (self.eta_shift)(t)))
            .collect();
        let remaining: Vec<Waypoint> = pts
            .iter()
            .enumerate()
            .filter(|(_, (_, eta))| *eta >= t)
            .map(|(i, &(pos, eta))| Waypoint {
                id: i as u32 + 1,
                pos,
                eta,
            })
            .collect();
        let mut prev = (self.start, self.t0);
        let mut pos = pts.last().map_or(self.start, |p| p.0);
        for &(p, eta) in &pts {
            if eta >= t {
                let f = ((t - prev.1) / (eta - prev.1)).clamp(0.0, 1.0);
                pos = [
                    prev.0[0] + f * (p[0] - prev.0[0]),
                    prev.0[1] + f * (p[1] - prev.0[1]),
                ];
                break;
            }
            prev = (p, eta);
        }
        let route = (!remaining.is_empty()).then_some(remaining);
        Some(CarInfo {
            id: self.id.into(),
            pos,
            route,
            track: vec![],
        })
    }
}

fn episode(cars: &[Car], epochs: u32) -> VecFeed {
    let eps = (0..=epochs)
        .map(|k| {
            let t = 5.0 * k as f64;
            Epoch {
                index: k,
                time: t,
                cars: cars.iter().filter_map(|c| c.at(t)).collect(),
            }
        })
        .collect();
    VecFeed::new(eps, 5.0)
}

/// A car along the x axis from x0 to x1 at `speed`, one waypoint every `step` metres.
fn straight(id: &'static str, x0: f64, x1: f64, y: f64, t0: f64, speed: f64, step: f64) -> Car {
    let n = ((x1 - x0) / step).round() as usize;
    let points = (1..=n)
        .map(|i| ([x0 + step * i as f64, y], t0 + step * i as f64 / speed))
        .collect();
    Car {
        id,
        start: [x0, y],
        t0,
        points,
        eta_shift: |_| 0.0,
    }
}

fn run(agent: &mut dyn crate::sim::Agent, feed: &mut VecFeed, goal: Vec2) -> Metrics {
    let p = Params::paper();
    let (model, rules) = (DroneModel::new(&p), SimRules::new(&p).with_goal(goal));
    let setup = EpisodeSetup {
        start: [0.0, 0.0],
        max_steps: 359,
        trace: false,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    run_episode(agent, feed, &setup, &model, &rules, &mut rng)
        .unwrap()
        .metrics
}

fn hhp(alpha: f64, goal: Vec2) -> HhpAgent {
    HhpAgent::new(policies(alpha), AgentConfig::default(), [0.0, 0.0], goal)
}

/// One car passes 300 m from the start at 8 m/s, after about 200 s, and drives to 200 m short
/// of the goal.
fn one_car() -> (Vec<Car>, Vec2) {
    (
        vec![straight("car-1", -1500.0, 3800.0, 300.0, 0.0, 8.0, 200.0)],
        [4000.0, 300.0],
    )
}

#[test]
fn riding_pays_when_energy_matters() {
    let (cars, goal) = one_car();
    let mut agent = hhp(0.5, goal);
    let m = run(&mut agent, &mut episode(&cars, 360), goal);
    assert!(m.success, "{m:?}");
    assert!(m.hops_successful >= 1, "{m:?}");
    let direct = run(
        &mut DirectAgent::new(policies(0.5), goal, 1),
        &mut episode(&cars, 360),
        goal,
    );
    assert!(direct.success);
    assert!(
        m.energy < 0.5 * direct.energy,
        "hhp {} vs direct {}",
        m.energy,
        direct.energy
    );
}

#[test]
fn never_rides_when_only_time_counts() {
    let (cars, goal) = one_car();
    let mut agent = hhp(0.0, goal);
    let m = run(&mut agent, &mut episode(&cars, 360), goal);
    assert!(m.success, "{m:?}");
    assert_eq!(m.hops_attempted, 0, "{m:?}");
}

#[test]
fn a_car_that_speeds_up_makes_the_agent_abort_and_replan() {
    // The agent heads for the waypoint the car reaches at t = 200 s; at t = 10 s the car gains
    // 170 s, so the connection is due in 20 s, 300 m away: out of reach.
    let (mut cars, goal) = one_car();
    cars[0].eta_shift = |t| if t >= 10.0 { -170.0 } else { 0.0 };
    let p = Params::paper();
    let (model, rules) = (DroneModel::new(&p), SimRules::new(&p).with_goal(goal));
    let setup = EpisodeSetup {
        start: [0.0, 0.0],
        max_steps: 359,
        trace: true,
    };
    let mut agent = hhp(0.5, goal);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let r = run_episode(
        &mut agent,
        &mut episode(&cars, 360),
        &setup,
        &model,
        &rules,
        &mut rng,
    )
    .unwrap();
    let m = r.metrics;
    assert_eq!(r.trace[0].mode, "cf", "the first plan boards the car");
    // The constrained flight ends early (ABORT, or a missed connection) and a new plan flies on.
    let first_cf: Vec<_> = r.trace.iter().take_while(|row| row.mode == "cf").collect();
    assert!(
        first_cf.len() < 12,
        "{} steps of constrained flight",
        first_cf.len()
    );
    assert!(
        first_cf
            .iter()
            .all(|row| !matches!(row.action, crate::sim::Action::Board(_))),
        "no BOARD at the waypoint the car sped past"
    );
    assert!(m.replans >= 2, "{m:?}");
    assert!(m.success, "{m:?}");
    // Without the speed-up the same agent rides.
    let unshifted = run(&mut hhp(0.5, goal), &mut episode(&one_car().0, 360), goal);
    assert!(unshifted.hops_successful >= 1, "{unshifted:?}");
}

#[test]
fn two_cars_the_agent_transfers_when_it_pays() {
    // Car a runs east past the start, car b then runs north to the goal; neither alone gets
    // close to it.
    let a = straight("a", -1500.0, 3000.0, 200.0, 0.0, 8.0, 200.0);
    let mut b = straight("b", 3000.0, 6000.0, 0.0, 0.0, 1.0, 1.0);
    b.start = [3200.0, 0.0];
    b.points = (1..=15)
        .map(|i| ([3200.0, 200.0 * i as f64], 640.0 + 25.0 * i as f64))
        .collect();
    let goal = [3200.0, 3200.0];
    let mut agent = hhp(0.5, goal);
    let m = run(&mut agent, &mut episode(&[a, b], 360), goal);
    assert!(m.success, "{m:?}");
    assert!(m.hops_successful >= 2, "{m:?}");
}

#[test]
fn same_seed_same_metrics() {
    let (cars, goal) = one_car();
    let a = run(&mut hhp(0.5, goal), &mut episode(&cars, 360), goal);
    let b = run(&mut hhp(0.5, goal), &mut episode(&cars, 360), goal);
    assert_eq!(
        serde_json::to_string(&a).unwrap(),
        serde_json::to_string(&b).unwrap()
    );
}

#[test]
fn the_agent_names_the_car_it_flies_to_board() {
    use crate::feed::TransitFeed;
    use crate::sim::Agent;
    let (cars, goal) = one_car();
    let mut feed = episode(&cars, 360);
    let mut agent = hhp(0.5, goal);
    agent.observe(&feed.next_epoch().unwrap().unwrap());
    let _ = agent.act(&DroneState::at_rest([0.0, 0.0]), None);
    let t = agent
        .boarding_target()
        .expect("the first plan boards car-1");
    assert_eq!(t.car, "car-1");
    let target = agent.target().unwrap();
    assert_eq!(target.kind, crate::global::MacroKind::ConstrainedFlight);
    assert_eq!(t.waypoint, target.waypoint);
    // Its plan as drawn: a flight from the drone to that waypoint, a ride on car-1 from it
    // through the waypoints passed, then the flight to the goal.
    let legs = agent.plan_legs();
    assert_eq!(legs.len(), 3, "{legs:?}");
    assert!(
        !legs[0].ride && legs[0].points == [[0.0, 0.0], target.pos],
        "{legs:?}"
    );
    let (car, wps) = legs[1].along.clone().expect("the ride names its car");
    assert!(
        legs[1].ride && car == "car-1" && wps[0] == t.waypoint,
        "{legs:?}"
    );
    assert_eq!(legs[1].points.len(), wps.len(), "{legs:?}");
    assert!(
        !legs[2].ride && legs[2].points.last() == Some(&goal),
        "{legs:?}"
    );
    // Riding, the agent has nothing to board.
    let _ = agent.act(&DroneState::at_rest([0.0, 300.0]), Some("car-1"));
    assert_eq!(agent.boarding_target(), None);
    // The direct baseline never names one.
    assert_eq!(
        DirectAgent::new(policies(0.5), goal, 1).boarding_target(),
        None
    );
}

fn rhc(alpha: f64, goal: Vec2) -> RhcAgent {
    let p = Params::paper();
    RhcAgent::new(&p, alpha, AgentConfig::for_params(&p), [0.0, 0.0], goal)
}

#[test]
fn rhc_boards_the_one_car_when_energy_matters() {
    let (cars, goal) = one_car();
    let mut agent = rhc(0.5, goal);
    let m = run(&mut agent, &mut episode(&cars, 360), goal);
    assert!(m.success, "{m:?}");
    assert!(m.hops_successful >= 1, "{m:?}");
    assert_eq!(m.fallbacks, 0, "{m:?}");
    assert_eq!(agent.last_solver_error(), None);
    // Riding most of the way: far less energy than the 4 km of the direct flight.
    assert!(m.energy < 2500.0, "{m:?}");
    // Only time: straight to the goal.
    let mut agent = rhc(0.0, goal);
    let m = run(&mut agent, &mut episode(&cars, 360), goal);
    assert!(m.success && m.hops_attempted == 0, "{m:?}");
}

#[test]
fn rhc_episodes_are_deterministic() {
    let (cars, goal) = one_car();
    let p = Params::paper();
    let (model, rules) = (DroneModel::new(&p), SimRules::new(&p).with_goal(goal));
    let setup = EpisodeSetup {
        start: [0.0, 0.0],
        max_steps: 359,
        trace: true,
    };
    let bytes = |seed: u64| {
        let mut agent = rhc(0.5, goal);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let r = run_episode(
            &mut agent,
            &mut episode(&cars, 360),
            &setup,
            &model,
            &rules,
            &mut rng,
        )
        .unwrap();
        serde_json::to_string(&(r.metrics, r.trace)).unwrap()
    };
    assert_eq!(bytes(3), bytes(3));
    assert_ne!(bytes(3), bytes(4));
}

#[test]
fn agent_kinds_parse_and_build() {
    for kind in AgentKind::ALL {
        assert_eq!(kind.name().parse::<AgentKind>(), Ok(kind));
    }
    assert!("mpc".parse::<AgentKind>().unwrap_err().contains("rhc"));
    let set = policies(0.5);
    let bounds = Arc::new(crate::global::HhpBounds::new(&set));
    let goal = [3000.0, 0.0];
    for kind in AgentKind::ALL {
        let mut a = build(
            kind,
            &set,
            &bounds,
            AgentConfig::default(),
            [0.0, 0.0],
            goal,
        );
        a.observe(&Epoch {
            index: 0,
            time: 0.0,
            cars: vec![],
        });
        assert!(matches!(
            a.act(&DroneState::at_rest([0.0, 0.0]), None),
            crate::sim::Action::Accel(u) if u[0] > 0.0
        ));
    }
}
