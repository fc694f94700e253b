//! Plans on hand-made and synthetic graphs: known best plans and structural properties.

use super::*;
use crate::dynamics::DroneState;
use crate::feed::{CarInfo, Epoch, TransitFeed, Waypoint};
use crate::global::NominalWeights;
use crate::params::Params;
use crate::synthetic::{SyntheticConfig, SyntheticFeed};

fn car(id: &str, pts: &[(f64, f64, f64)]) -> CarInfo {
    let route = pts
        .iter()
        .enumerate()
        .map(|(i, &(x, y, eta))| Waypoint {
            id: i as u32 + 1,
            pos: [x, y],
            eta,
        })
        .collect();
    CarInfo {
        id: id.into(),
        pos: [pts[0].0, pts[0].1],
        route: Some(route),
        track: vec![],
    }
}

fn plan_for(epoch: &Epoch, goal: Vec2, alpha: f64) -> Option<Plan> {
    plan_with(&Params::paper(), epoch, goal, alpha)
}

fn plan_with(p: &Params, epoch: &Epoch, goal: Vec2, alpha: f64) -> Option<Plan> {
    let p = p.clone();
    let mut g = Graph::new(goal);
    g.update(epoch);
    let s = g.add_drone_vertex([0.0, 0.0], epoch.time);
    Planner::default().plan(
        &g,
        s,
        [0.0, 0.0],
        &NominalWeights::new(&p, alpha),
        &SearchConfig::new(&p, alpha),
    )
}

#[test]
fn boards_the_first_feasible_useful_waypoint_and_rides_to_the_end() {
    // Waypoint 1 (500 m, due in 20 s) is out of reach; waypoint 2 (1 km, 150 s) is reachable.
    let c = car(
        "a",
        &[
            (500.0, 0.0, 20.0),
            (1000.0, 0.0, 150.0),
            (2000.0, 0.0, 250.0),
            (3000.0, 0.0, 350.0),
        ],
    );
    let epoch = Epoch {
        index: 0,
        time: 0.0,
        cars: vec![c],
    };
    let plan = plan_for(&epoch, [3200.0, 0.0], 1.0).unwrap();
    let g = {
        let mut g = Graph::new([3200.0, 0.0]);
        g.update(&epoch);
        g
    };
    let m = &plan.macros;
    assert_eq!(m.len(), 3, "{m:?}");
    assert_eq!(m[0].kind, MacroKind::ConstrainedFlight);
    assert_eq!(g.waypoint_id(m[0].to), 2);
    assert_eq!(m[1].kind, MacroKind::Ride);
    assert_eq!(g.waypoint_id(m[1].to), 4);
    assert_eq!(m[2].kind, MacroKind::UnconstrainedFlight);
    let total: f64 = m.iter().map(|m| m.value).sum();
    assert!((total - plan.cost).abs() < 1e-9);
}

#[test]
fn no_riding_when_only_time_counts() {
    let c = car(
        "a",
        &[
            (1000.0, 0.0, 120.0),
            (2000.0, 0.0, 400.0),
            (3000.0, 0.0, 700.0),
        ],
    );
    let epoch = Epoch {
        index: 0,
        time: 0.0,
        cars: vec![c],
    };
    let plan = plan_for(&epoch, [3200.0, 0.0], 0.0).unwrap();
    assert_eq!(plan.macros.len(), 1);
    assert_eq!(plan.macros[0].kind, MacroKind::UnconstrainedFlight);
}

#[test]
fn a_car_left_on_the_path_is_never_boarded_again() {
    // Car a crawls through the middle. With the reference's unscaled ride time and energy-only
    // flights, hopping to b for a moment and back onto a would be cheapest, but is forbidden.
    let a = car(
        "a",
        &[
            (1000.0, 0.0, 150.0),
            (1500.0, 0.0, 200.0),
            (2000.0, 0.0, 1200.0),
            (6000.0, 0.0, 1300.0),
        ],
    );
    let b = car(
        "b",
        &[
            (1500.0, 100.0, 260.0),
            (2100.0, 100.0, 300.0),
            (2500.0, 100.0, 340.0),
        ],
    );
    let epoch = Epoch {
        index: 0,
        time: 0.0,
        cars: vec![a, b],
    };
    let reference = Params {
        fidelity: crate::params::Fidelity::DreamrV02,
        ..Params::paper()
    };
    let plan = plan_with(&reference, &epoch, [6000.0, 0.0], 1.0).unwrap();
    let cars: Vec<_> = plan
        .macros
        .iter()
        .filter(|m| m.kind == MacroKind::Ride)
        .map(|m| m.car)
        .collect();
    let distinct: std::collections::HashSet<_> = cars.iter().collect();
    assert_eq!(
        distinct.len(),
        cars.len(),
        "a car ridden twice: {:?}",
        plan.macros
    );
    assert!(!cars.is_empty(), "riding pays here: {:?}", plan.macros);
}

#[test]
fn no_plan_only_when_goal_unreachable_is_impossible() {
    // The goal edge always exists, so an empty graph still gives the direct flight.
    let epoch = Epoch {
        index: 0,
        time: 0.0,
        cars: vec![],
    };
    let plan = plan_for(&epoch, [1000.0, 1000.0], 0.5).unwrap();
    assert_eq!(plan.macros.len(), 1);
}

fn check_plan(g: &Graph, plan: &Plan, cfg: &SearchConfig) {
    let mut ridden = Vec::new();
    for m in &plan.macros {
        match m.kind {
            MacroKind::ConstrainedFlight => {
                let dt = g.time(m.to) - g.time(m.from);
                assert!(
                    cfg.feasible(g.pos(m.from), g.pos(m.to), dt),
                    "infeasible CF {m:?}"
                );
                assert!(g.is_remaining(m.to));
            }
            MacroKind::Ride => {
                assert_eq!(g.car(m.from), g.car(m.to));
                assert!(g.time(m.to) >= g.time(m.from) - 1e-9);
                assert!(!ridden.contains(&m.car), "car ridden twice");
                ridden.push(m.car);
            }
            MacroKind::UnconstrainedFlight => assert_eq!(m.to, g.goal()),
        }
    }
    assert_eq!(
        plan.macros.last().map(|m| m.kind),
        Some(MacroKind::UnconstrainedFlight)
    );
    for pair in plan.macros.windows(2) {
        assert_eq!(pair[0].to, pair[1].from, "macro-actions chain");
        if pair[0].kind == MacroKind::ConstrainedFlight {
            assert_eq!(pair[1].kind, MacroKind::Ride, "boarding forces a ride");
        }
    }
}

#[test]
fn plans_on_synthetic_episodes_are_feasible_and_consistent() {
    let p = Params::paper();
    for seed in 0..6 {
        let cfg = SyntheticConfig {
            min_cars: 150,
            max_cars: 300,
            ..Default::default()
        };
        let mut feed = SyntheticFeed::new(&cfg, seed);
        let goal = feed.header().goal;
        let mut g = Graph::new(goal);
        let mut planner = Planner::default();
        let alpha = [0.25, 0.75, 1.0][seed as usize % 3];
        let (w, sc) = (NominalWeights::new(&p, alpha), SearchConfig::new(&p, alpha));
        for k in 0..40 {
            let e = feed.next_epoch().unwrap().unwrap();
            g.update(&e);
            if k % 10 != 0 {
                continue;
            }
            let s = g.add_drone_vertex([0.0, 0.0], e.time);
            let plan = planner.plan(&g, s, [0.0, 0.0], &w, &sc).unwrap();
            check_plan(&g, &plan, &sc);
            let direct = w.to_goal(&DroneState::at_rest([0.0, 0.0]), goal);
            assert!(
                plan.cost <= direct + 1e-9,
                "never worse than the direct flight"
            );
        }
    }
}

#[test]
fn pruning_does_not_change_the_optimum() {
    // The same search with a zero lower bound (no pruning) finds the same cost.
    struct NoBound(NominalWeights);
    impl EdgeWeights for NoBound {
        fn flight(&self, a: &DroneState, b: Vec2, dt: f64, s: &crate::policy::EtaForecast) -> f64 {
            self.0.flight(a, b, dt, s)
        }
        fn to_goal(&self, a: &DroneState, b: Vec2) -> f64 {
            self.0.to_goal(a, b)
        }
        fn ride(&self, dt: f64) -> f64 {
            self.0.ride(dt)
        }
    }
    let p = Params::paper();
    let cfg = SyntheticConfig {
        min_cars: 300,
        max_cars: 300,
        ..Default::default()
    };
    let mut feed = SyntheticFeed::new(&cfg, 77);
    let mut g = Graph::new(feed.header().goal);
    g.update(&feed.next_epoch().unwrap().unwrap());
    let s = g.add_drone_vertex([0.0, 0.0], 0.0);
    let (w, sc) = (NominalWeights::new(&p, 0.6), SearchConfig::new(&p, 0.6));
    let a = Planner::default().plan(&g, s, [0.0, 0.0], &w, &sc).unwrap();
    let b = Planner::default()
        .plan(&g, s, [0.0, 0.0], &NoBound(w), &sc)
        .unwrap();
    assert!((a.cost - b.cost).abs() < 1e-6);
}
