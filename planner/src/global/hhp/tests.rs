//! The lower bounds never exceed the weights, and pruning with them leaves plans unchanged.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::feed::TransitFeed;
use crate::global::{Graph, Planner, SearchConfig};
use crate::params::Params;
use crate::policy::EtaForecast;
use crate::synthetic::{SyntheticConfig, SyntheticFeed};

/// A small but non-trivial parameter set (solves in milliseconds); the relaxed heuristic's
/// tests use it too.
pub(crate) fn medium(fidelity: Fidelity) -> Params {
    Params {
        fidelity,
        horizon: 12,
        xy_points: 7,
        vel_points: 3,
        accel_values: 3,
        mc_samples: 3,
        time_samples: 4,
        uf_max_sweeps: 50,
        ..Params::paper()
    }
}

/// Both fidelities, and the corrected one with either CF edge cost.
fn sets() -> Vec<PolicySet> {
    let value = Params {
        cf_edge_cost: crate::params::CfEdgeCost::Value,
        ..medium(Fidelity::Corrected)
    };
    [
        medium(Fidelity::Corrected),
        value,
        medium(Fidelity::DreamrV02),
    ]
    .into_iter()
    .map(|p| PolicySet::build(&p, 0.6, 0.75, &|_| {}).unwrap())
    .collect()
}

#[test]
fn bounds_never_exceed_edge_costs() {
    for set in sets() {
        let bounds = HhpBounds::new(&set);
        let w = HhpWeights::new(&set, &bounds);
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for _ in 0..3000 {
            let from = DroneState {
                pos: [
                    rng.random_range(-6000.0..6000.0),
                    rng.random_range(-6000.0..6000.0),
                ],
                vel: if rng.random::<bool>() {
                    [0.0, 0.0]
                } else {
                    [rng.random_range(-10.0..10.0), rng.random_range(-10.0..10.0)]
                },
            };
            let to = [
                rng.random_range(-6000.0..6000.0),
                rng.random_range(-6000.0..6000.0),
            ];
            let dt = rng.random_range(0.0..900.0);
            let std = if rng.random::<bool>() {
                None
            } else {
                Some(rng.random_range(0.0..30.0))
            };
            let axis = (to[0] - from.pos[0]).abs().max((to[1] - from.pos[1]).abs());
            let cost = w.flight(&from, to, dt, &EtaForecast::observed(dt, std, 2.5));
            assert!(
                w.flight_lower_bound(None, axis, dt, std) <= cost,
                "{from:?} {to:?} {dt} {std:?}"
            );
            if from.vel == [0.0, 0.0] {
                let rel = [from.pos[0] - to[0], from.pos[1] - to[1]];
                let lb = w.flight_lower_bound(Some(rel), axis, dt, std);
                assert!(
                    lb <= cost && lb >= w.flight_lower_bound(None, axis, dt, std) - 1e-6,
                    "{from:?} {to:?} {dt}"
                );
            }
            let feasible = SearchConfig::new(set.params(), set.alpha()).feasible(from.pos, to, dt);
            if feasible {
                assert!(
                    w.flight_lower_bound_any(axis) <= cost,
                    "{from:?} {to:?} {dt}"
                );
            }
        }
    }
}

/// Near edges with dues close to the flight time, where the shelled expectation bound is
/// tight: at rest (the at-rest slice) and moving (the ring bounds), all kinds of spread.
#[test]
fn shelled_bounds_hold_on_tight_edges() {
    for set in sets() {
        let bounds = HhpBounds::new(&set);
        let w = HhpWeights::new(&set, &bounds);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let k_time = set.horizon() as f64 * set.params().timestep;
        for i in 0..6000 {
            let to = [
                rng.random_range(-500.0..500.0),
                rng.random_range(-500.0..500.0),
            ];
            let span = if i % 3 == 0 { 1500.0 } else { 300.0 };
            let rel = [rng.random_range(-span..span), rng.random_range(-span..span)];
            let vel = if i % 2 == 0 {
                [0.0, 0.0]
            } else {
                [rng.random_range(-8.0..8.0), rng.random_range(-8.0..8.0)]
            };
            let from = DroneState {
                pos: [to[0] + rel[0], to[1] + rel[1]],
                vel,
            };
            let dt = rng.random_range(0.0..1.3 * k_time);
            let std = match i % 4 {
                0 => None,
                1 => Some(0.0),
                2 => Some(rng.random_range(0.0..2.0)),
                _ => Some(rng.random_range(2.0..40.0)),
            };
            let axis = rel[0].abs().max(rel[1].abs());
            let cost = w.flight(&from, to, dt, &EtaForecast::observed(dt, std, 2.5));
            let at_rest = (vel == [0.0, 0.0]).then_some(rel);
            let lb = w.flight_lower_bound(at_rest, axis, dt, std);
            assert!(lb <= cost, "{lb} > {cost}: {from:?} {to:?} {dt} {std:?}");
        }
    }
}

#[test]
fn ring_lookup_matches_a_binary_search_and_bounds_are_monotone() {
    for set in sets() {
        let bounds = HhpBounds::new(&set);
        let w = HhpWeights::new(&set, &bounds);
        let slow = |d: f64| bounds.rings.partition_point(|&a| a <= d).saturating_sub(1);
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let top = bounds.rings.last().copied().unwrap_or(1.0);
        let mut ds: Vec<f64> = (0..5000)
            .map(|_| rng.random_range(-10.0..1.2 * top))
            .collect();
        // Exactly on a ring, and a hair either side, is where a table lookup can go wrong.
        for &r in &bounds.rings {
            ds.extend([r, r.next_up(), r.next_down(), 0.0, top * 2.0]);
        }
        for &d in &ds {
            assert_eq!(bounds.ring(d), slow(d), "{d}");
        }
        ds.sort_by(f64::total_cmp);
        for pair in ds.windows(2) {
            assert!(
                w.flight_lower_bound_any(pair[0]) <= w.flight_lower_bound_any(pair[1]),
                "{pair:?}"
            );
        }
    }
}

#[test]
fn feasibility_matches_the_policy_set() {
    for set in sets() {
        let cfg = SearchConfig::new(set.params(), set.alpha());
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        for _ in 0..5000 {
            let a = [
                rng.random_range(-3000.0..3000.0),
                rng.random_range(-3000.0..3000.0),
            ];
            let b = [
                rng.random_range(-3000.0..3000.0),
                rng.random_range(-3000.0..3000.0),
            ];
            let dt = rng.random_range(-10.0..600.0);
            assert_eq!(
                cfg.feasible(a, b, dt),
                set.flight_edge_feasible(a, 0.0, b, dt),
                "{a:?} {b:?} {dt} {cfg:?} {:?}",
                set.params().fidelity
            );
        }
    }
}

#[test]
fn pruned_and_unpruned_searches_agree() {
    struct Unbounded<'a>(HhpWeights<'a>);
    impl EdgeWeights for Unbounded<'_> {
        fn flight(&self, a: &DroneState, b: Vec2, dt: f64, s: &EtaForecast) -> f64 {
            self.0.flight(a, b, dt, s)
        }
        fn to_goal(&self, a: &DroneState, b: Vec2) -> f64 {
            self.0.to_goal(a, b)
        }
        fn ride(&self, dt: f64) -> f64 {
            self.0.ride(dt)
        }
        fn rejected(&self, a: &DroneState, b: Vec2, dt: f64, s: &EtaForecast) -> bool {
            self.0.rejected(a, b, dt, s)
        }
    }
    for set in sets() {
        let bounds = HhpBounds::new(&set);
        let w = HhpWeights::new(&set, &bounds);
        let cfg = SearchConfig::new(set.params(), set.alpha());
        for seed in 0..3 {
            let mut feed = SyntheticFeed::new(
                &SyntheticConfig {
                    min_cars: 200,
                    max_cars: 200,
                    ..Default::default()
                },
                seed,
            );
            let mut g = Graph::new(feed.header().goal);
            for _ in 0..3 {
                g.update(&feed.next_epoch().unwrap().unwrap());
            }
            let s = g.add_drone_vertex([0.0, 0.0], g.now());
            let a = Planner::default()
                .plan(&g, s, [1.0, -2.0], &w, &cfg)
                .unwrap();
            let b = Planner::default()
                .plan(&g, s, [1.0, -2.0], &Unbounded(w), &cfg)
                .unwrap();
            assert!(
                (a.cost - b.cost).abs() <= 1e-6 * b.cost.abs().max(1.0),
                "{} vs {}",
                a.cost,
                b.cost
            );
        }
    }
}

#[test]
fn goal_edge_at_rest_is_a_tight_lower_bound() {
    for set in sets() {
        let bounds = HhpBounds::new(&set);
        let w = HhpWeights::new(&set, &bounds);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let goal = [120.0, -340.0];
        for i in 0..4000 {
            // Inside the grid, beyond it, and exactly on cuts and the goal.
            let pos = match i % 4 {
                0 => [
                    goal[0] + rng.random_range(-7e3..7e3),
                    goal[1] + rng.random_range(-7e3..7e3),
                ],
                1 => [goal[0] + rng.random_range(-60.0..60.0), goal[1]],
                2 => {
                    let cuts = set.grid().axes()[0].cuts();
                    let c = cuts[rng.random_range(0..cuts.len())];
                    [goal[0] + c, goal[1] - c]
                }
                _ => goal,
            };
            let fast = w.to_goal_at_rest(pos, goal);
            let exact = w.to_goal(&DroneState::at_rest(pos), goal);
            assert!(fast <= exact, "{fast} > {exact} at {pos:?}");
            assert!(
                exact - fast <= 1e-6 * exact.abs().max(1.0),
                "{fast} vs {exact}"
            );
        }
    }
}
