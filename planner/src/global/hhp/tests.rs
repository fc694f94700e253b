//! The lower bounds never exceed the weights, and pruning with them leaves plans unchanged.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::feed::TransitFeed;
use crate::global::{Graph, Planner, SearchConfig};
use crate::params::Params;
use crate::synthetic::{SyntheticConfig, SyntheticFeed};

fn medium(fidelity: Fidelity) -> Params {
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

fn sets() -> Vec<PolicySet> {
    [Fidelity::Corrected, Fidelity::Reference]
        .into_iter()
        .map(|f| PolicySet::build(&medium(f), 0.6, 0.75, &|_| {}).unwrap())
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
            let cost = w.flight(&from, to, dt, std);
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
        fn flight(&self, a: &DroneState, b: Vec2, dt: f64, s: Option<f64>) -> f64 {
            self.0.flight(a, b, dt, s)
        }
        fn to_goal(&self, a: &DroneState, b: Vec2) -> f64 {
            self.0.to_goal(a, b)
        }
        fn ride(&self, dt: f64) -> f64 {
            self.0.ride(dt)
        }
        fn rejected(&self, a: &DroneState, b: Vec2, dt: f64) -> bool {
            self.0.rejected(a, b, dt)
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
