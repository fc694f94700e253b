//! The relaxed heuristic satisfies the Bellman inequality along every search edge (so it is
//! admissible and consistent), and plans keep their cost with it.

use super::*;
use crate::dynamics::DroneState;
use crate::feed::{CarInfo, Epoch, TransitFeed, Waypoint};
use crate::global::hhp::tests::medium;
use crate::global::search::Planner;
use crate::global::{HhpBounds, HhpWeights, NominalWeights};
use crate::params::{Fidelity, Params};
use crate::policy::PolicySet;
use crate::synthetic::{SyntheticConfig, SyntheticFeed};

fn graph(cars: u32, seed: u64, epochs: u32) -> Graph {
    let cfg = SyntheticConfig {
        min_cars: cars,
        max_cars: cars,
        ..Default::default()
    };
    let mut feed = SyntheticFeed::new(&cfg, seed);
    let mut g = Graph::new(feed.header().goal);
    for _ in 0..epochs {
        g.update(&feed.next_epoch().unwrap().unwrap());
    }
    g
}

fn active(g: &Graph) -> Vec<u32> {
    (0..g.cars.len() as u32)
        .filter(|&c| {
            let r = &g.cars[c as usize];
            r.active && r.remaining < r.end
        })
        .collect()
}

/// h(v) <= c(v, w) + h(w) for the goal edge, the ride edge and every flight edge the search
/// could generate from waypoint v (h(goal) = 0), and h(v) <= cap.
fn check_consistent<W: EdgeWeights>(g: &Graph, w: &W, cfg: &SearchConfig, cap: f64) -> usize {
    let act = active(g);
    let mut h = vec![0.0; g.len()];
    Relaxed::default().raise(g, &act, w, cfg, cap, &mut h);
    let goal = g.pos[g.goal().0 as usize];
    let tol = |x: f64| 1e-9 * x.abs().max(1.0);
    let mut raised = 0;
    for &c in &act {
        let r = &g.cars[c as usize];
        for v in r.remaining as usize..r.end as usize {
            let (pv, tv) = (g.pos[v], g.time[v]);
            raised += usize::from(h[v] > 0.0);
            assert!(h[v] <= cap + tol(cap), "above the cap");
            let uf = w.to_goal(&DroneState::at_rest(pv), goal);
            assert!(h[v] <= uf + tol(uf), "goal edge: {} > {uf}", h[v]);
            if v + 1 < r.end as usize {
                let ride = w.ride(g.time[v + 1] - tv) + h[v + 1];
                assert!(h[v] <= ride + tol(ride), "ride edge: {} > {ride}", h[v]);
            }
            for &d in act.iter().filter(|&&d| d != c) {
                let rd = &g.cars[d as usize];
                for u in rd.remaining as usize..rd.end as usize {
                    let (pu, dt) = (g.pos[u], g.time[u] - tv);
                    let from = DroneState::at_rest(pv);
                    let eta = g.eta_forecast(crate::global::VertexId(u as u32), 2.5);
                    if dt <= 0.0 || !cfg.feasible(pv, pu, dt) || w.rejected(&from, pu, dt, &eta) {
                        continue;
                    }
                    let f = w.flight(&from, pu, dt, &eta) + h[u];
                    assert!(h[v] <= f + tol(f), "flight edge: {} > {f}", h[v]);
                }
            }
        }
    }
    raised
}

#[test]
fn consistent_with_nominal_weights() {
    let p = Params::paper();
    for (seed, alpha) in [(1, 0.2), (2, 0.6), (3, 1.0)] {
        let g = graph(60, seed, 3);
        let (w, cfg) = (NominalWeights::new(&p, alpha), SearchConfig::new(&p, alpha));
        let raised = check_consistent(&g, &w, &cfg, 1e6);
        assert!(raised > 0, "the heuristic raised some vertex");
    }
}

#[test]
fn consistent_with_hhp_weights_in_both_fidelities() {
    for fidelity in [Fidelity::Corrected, Fidelity::DreamrV02] {
        let p = medium(fidelity);
        let set = PolicySet::build(&p, 0.6, 0.75, &|_| {}).unwrap();
        let bounds = HhpBounds::new(&set);
        let w = HhpWeights::new(&set, &bounds);
        let cfg = SearchConfig::new(&p, 0.6);
        for seed in 0..3 {
            let g = graph(40, seed, 2);
            let raised = check_consistent(&g, &w, &cfg, f64::INFINITY);
            assert!(raised > 0);
        }
    }
}

#[test]
fn degenerate_graphs_are_handled() {
    let p = Params::paper();
    let (w, cfg) = (NominalWeights::new(&p, 0.5), SearchConfig::new(&p, 0.5));
    let car = |id: &str, pts: &[(f64, f64, f64)]| CarInfo {
        id: id.into(),
        pos: [pts[0].0, pts[0].1],
        route: Some(
            pts.iter()
                .enumerate()
                .map(|(i, &(x, y, eta))| Waypoint {
                    id: i as u32 + 1,
                    pos: [x, y],
                    eta,
                })
                .collect(),
        ),
        track: vec![],
    };
    let cases = [
        // One waypoint.
        vec![car("a", &[(100.0, 0.0, 50.0)])],
        // Everything at the same place and time.
        vec![
            car("a", &[(10.0, 10.0, 30.0), (10.0, 10.0, 30.0)]),
            car("b", &[(10.0, 10.0, 30.0)]),
        ],
        // A huge extent: 200 km apart.
        vec![
            car("a", &[(-1e5, 0.0, 10.0), (-9e4, 0.0, 400.0)]),
            car("b", &[(1e5, 1e5, 600.0), (1e5, 0.0, 9000.0)]),
        ],
        // A wild coordinate.
        vec![
            car("a", &[(0.0, 0.0, 10.0), (1e300, 0.0, 400.0)]),
            car("b", &[(5.0, 5.0, 600.0)]),
        ],
    ];
    for cars in cases {
        let mut g = Graph::new([0.0, 0.0]);
        g.update(&Epoch {
            index: 0,
            time: 0.0,
            cars,
        });
        check_consistent(&g, &w, &cfg, 1e7);
    }
}

#[test]
fn plans_keep_their_cost_and_expand_less() {
    let p = Params::paper();
    let (mut on, mut off) = (0, 0);
    for seed in 0..8 {
        let mut g = graph(120, seed, 1);
        let s = g.add_drone_vertex([0.0, 0.0], g.now());
        let alpha = [0.3, 0.6, 0.9][seed as usize % 3];
        let w = NominalWeights::new(&p, alpha);
        let cfg = SearchConfig::new(&p, alpha);
        let plain = SearchConfig {
            relaxed_heuristic: false,
            ..cfg
        };
        let a = Planner::default()
            .plan(&g, s, [0.0, 0.0], &w, &cfg)
            .unwrap();
        let b = Planner::default()
            .plan(&g, s, [0.0, 0.0], &w, &plain)
            .unwrap();
        assert!(
            (a.cost - b.cost).abs() <= 1e-9 * b.cost.abs().max(1.0),
            "seed {seed}: {} vs {}",
            a.cost,
            b.cost
        );
        on += a.expansions;
        off += b.expansions;
    }
    assert!(on < off, "relaxed {on} expansions, plain {off}");
}

/// The exact relaxation, by brute force in ETA order: flights to every later waypoint at the
/// any-time bound of the axis distance (the larger of `flight_lower_bound_any`, whose table
/// may round a distance down a bucket, and the exact steps), allowed after
/// `min_flight_time` of it.
fn exact_relaxation<W: EdgeWeights>(g: &Graph, w: &W, cfg: &SearchConfig, cap: f64) -> Vec<f64> {
    let act = active(g);
    let mut order: Vec<usize> = act
        .iter()
        .flat_map(|&c| {
            let r = &g.cars[c as usize];
            r.remaining as usize..r.end as usize
        })
        .collect();
    order.sort_by(|&a, &b| g.time[b].total_cmp(&g.time[a]));
    let goal = g.pos[g.goal().0 as usize];
    let mut h = vec![0.0; g.len()];
    let mut done: Vec<usize> = Vec::new();
    for &v in &order {
        let (pv, tv) = (g.pos[v], g.time[v]);
        let mut best = cap.min(w.to_goal_at_rest(pv, goal));
        let end = g.cars[g.car_of[v] as usize].end as usize;
        if v + 1 < end {
            best = best.min(w.ride(g.time[v + 1] - tv) + h[v + 1]);
        }
        for &u in &done {
            let d = (g.pos[u][0] - pv[0]).abs().max((g.pos[u][1] - pv[1]).abs());
            if g.time[u] - cfg.min_flight_time(d) >= tv {
                let steps = w.flight_bound_steps().iter().take_while(|s| s.0 <= d);
                let bound = steps.fold(w.flight_lower_bound_any(d), |b, s| b.max(s.1));
                best = best.min(bound + h[u]);
            }
        }
        h[v] = best;
        done.push(v);
    }
    h
}

/// Sum the banded and the exact values over the waypoints of `g`, asserting that no banded
/// value exceeds the exact one.
fn compare_with_exact<W: EdgeWeights>(g: &Graph, w: &W, cfg: &SearchConfig) -> [f64; 2] {
    let cap = 1e6;
    let exact = exact_relaxation(g, w, cfg, cap);
    let mut h = vec![0.0; g.len()];
    Relaxed::default().raise(g, &active(g), w, cfg, cap, &mut h);
    let mut sum = [0.0; 2];
    for c in active(g) {
        let r = &g.cars[c as usize];
        for v in r.remaining as usize..r.end as usize {
            let tol = 1e-9 * exact[v].abs().max(1.0);
            assert!(
                h[v] <= exact[v] + tol,
                "vertex {v}: {} > {}",
                h[v],
                exact[v]
            );
            sum[0] += h[v];
            sum[1] += exact[v];
        }
    }
    sum
}

/// The banded values never exceed the exact relaxation (each band's cost and time are its
/// inner radius's, and its cells must cover every waypoint within its outer radius). With
/// the HHP weights, whose bands are the value rings, they are close to it; the nominal
/// weights' doubling radii are coarser.
#[test]
fn never_above_the_exact_relaxation() {
    let p = Params::paper();
    for (seed, alpha) in [(4, 0.3), (5, 0.6), (6, 0.9)] {
        let g = graph(80, seed, 2);
        let (w, cfg) = (NominalWeights::new(&p, alpha), SearchConfig::new(&p, alpha));
        let [banded, exact] = compare_with_exact(&g, &w, &cfg);
        assert!(
            banded > 0.3 * exact,
            "nominal: banded {banded} against exact {exact}"
        );
    }
    // -V^beta's bands are the value rings (tight); the expected cost's are floored by the
    // analytic flight cost at one step, which is far below most rings' values.
    for (cost, tight) in [
        (crate::params::CfEdgeCost::Value, 0.8),
        (crate::params::CfEdgeCost::Expected, 0.35),
    ] {
        let p = Params {
            cf_edge_cost: cost,
            ..medium(Fidelity::Corrected)
        };
        let set = PolicySet::build(&p, 0.6, 0.75, &|_| {}).unwrap();
        let bounds = HhpBounds::new(&set);
        let (w, cfg) = (HhpWeights::new(&set, &bounds), SearchConfig::new(&p, 0.6));
        for seed in 7..10 {
            let [banded, exact] = compare_with_exact(&graph(80, seed, 2), &w, &cfg);
            assert!(
                banded > tight * exact,
                "HHP ({cost:?}): banded {banded} against exact {exact}"
            );
        }
    }
}

proptest::proptest! {
    /// The bucket sort orders keys like the library sort, for spreads from a single value to
    /// the whole u64 range, crowded buckets (the fallback) and the small-input path.
    #[test]
    fn bucket_sort_orders_keys(
        keys in proptest::collection::vec((proptest::prelude::any::<u64>(), 0u32..8), 0..300),
        spread in 0u32..64,
    ) {
        let mut keys: Vec<(u64, u32)> = keys.into_iter().map(|(k, v)| (k >> spread, v)).collect();
        let mut want = keys.clone();
        want.sort_by_key(|k| k.0);
        let mut spare = Vec::new();
        sort_descending(&mut keys, &mut spare);
        let got: Vec<u64> = keys.iter().map(|k| k.0).collect();
        let want: Vec<u64> = want.iter().map(|k| k.0).collect();
        proptest::prop_assert_eq!(got, want);
    }
}

/// The heuristic's values to the bit on fixed graphs and weights (a digest): the pass is
/// tuned for speed, and a faster pass must give the same values, hence the same searches.
/// A deliberate change of the heuristic changes the digest, and says so here.
#[test]
fn values_are_stable_to_the_bit() {
    use sha2::{Digest, Sha256};
    let mut digest = Sha256::new();
    let mut hash = |g: &Graph, w: &mut dyn FnMut(&mut [f64])| {
        let mut h: Vec<f64> = g.pos.iter().map(|p| 1e-3 * (p[0] - p[1]).abs()).collect();
        w(&mut h);
        for x in h {
            digest.update(x.to_bits().to_le_bytes());
        }
    };
    let p = Params::paper();
    for (seed, cars, epochs) in [(11, 30, 1), (12, 150, 4), (13, 400, 2)] {
        let g = graph(cars, seed, epochs);
        let act = active(&g);
        for alpha in [0.2, 0.6, 0.95] {
            let (w, cfg) = (NominalWeights::new(&p, alpha), SearchConfig::new(&p, alpha));
            let cap = w.to_goal(&DroneState::at_rest([0.0, 0.0]), g.pos[g.goal().0 as usize]);
            hash(&g, &mut |h| {
                Relaxed::default().raise(&g, &act, &w, &cfg, cap, h)
            });
        }
    }
    for fidelity in [Fidelity::Corrected, Fidelity::DreamrV02] {
        let set = PolicySet::build(&medium(fidelity), 0.6, 0.75, &|_| {}).unwrap();
        let bounds = HhpBounds::new(&set);
        let w = HhpWeights::new(&set, &bounds);
        let cfg = SearchConfig::new(set.params(), 0.6);
        for (seed, cars) in [(21, 80), (22, 300)] {
            let g = graph(cars, seed, 3);
            let act = active(&g);
            let cap = w.to_goal(&DroneState::at_rest([0.0, 0.0]), g.pos[g.goal().0 as usize]);
            let mut relaxed = Relaxed::default();
            // The same scratch twice: nothing of one pass leaks into the next.
            for _ in 0..2 {
                hash(&g, &mut |h| relaxed.raise(&g, &act, &w, &cfg, cap, h));
            }
        }
    }
    let got: String = digest
        .finalize()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(
        got, "627ac8406d88170f11781d62862b7b6151d42e3dc6206261f0ffb676f5d8f460",
        "the heuristic's values changed"
    );
}
