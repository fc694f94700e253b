//! The waypoint index drops no flight candidate: with it, the successor function gives exactly
//! the flight edges of its definition (and of the scan of every car), on random graphs, cell
//! sides, search states and heuristics; and whole searches are the same to the bit.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::feed::{CarInfo, Epoch, TransitFeed, Waypoint};
use crate::global::hhp::tests::medium;
use crate::global::{HhpBounds, HhpWeights, NominalWeights};
use crate::params::{Fidelity, Params};
use crate::policy::PolicySet;
use crate::synthetic::{SyntheticConfig, SyntheticFeed};

/// One car of a random feed: its whole route, and the first waypoint still ahead.
struct RandomCar {
    id: String,
    route: Vec<Waypoint>,
    next: usize,
}

/// A graph fed random epochs: cars clustered at a random scale (tens of metres to tens of
/// kilometres, with a few wild coordinates), routes with non-decreasing ETAs unless
/// `monotone` is false, and epochs in which cars pass waypoints, perturb their ETAs, vanish,
/// finish, come back with earlier waypoints ahead again, or first appear.
fn random_graph(rng: &mut ChaCha8Rng, side: f64, monotone: bool) -> Graph {
    let scale = [30.0, 300.0, 3000.0, 30000.0][rng.random_range(0..4)];
    let goal = [
        rng.random_range(-scale..scale),
        rng.random_range(-scale..scale),
    ];
    let mut g = Graph::with_cell_side(goal, side);
    let mut cars: Vec<RandomCar> = Vec::new();
    let mut time = 0.0;
    let new_car = |rng: &mut ChaCha8Rng, i: usize, time: f64| {
        let mut p = [
            rng.random_range(-scale..scale),
            rng.random_range(-scale..scale),
        ];
        if rng.random_bool(0.02) {
            p = [rng.random_range(-1e9..1e9), 1e8];
        }
        let mut eta = time + rng.random_range(0.0..300.0);
        let route = (0..rng.random_range(1..12))
            .map(|k| {
                p = [
                    p[0] + rng.random_range(-0.3..0.3) * scale,
                    p[1] + rng.random_range(-0.3..0.3) * scale,
                ];
                if !rng.random_bool(0.1) {
                    eta += rng.random_range(0.0..120.0);
                }
                Waypoint {
                    id: 2 * k + 1,
                    pos: p,
                    eta,
                }
            })
            .collect();
        RandomCar {
            id: format!("car-{i}"),
            route,
            next: 0,
        }
    };
    for epoch in 0..rng.random_range(1..6) {
        for _ in 0..rng.random_range(0..40) {
            let i = cars.len();
            cars.push(new_car(rng, i, time));
        }
        let mut infos = Vec::new();
        for c in &mut cars {
            match rng.random_range(0..10) {
                0 => continue,
                1 => c.next += rng.random_range(1..4),
                2 => c.next = c.next.saturating_sub(rng.random_range(1..3)),
                _ => {}
            }
            let from = c.next.min(c.route.len());
            for w in &mut c.route[from..] {
                w.eta += rng.random_range(-10.0..10.0);
            }
            if monotone {
                for k in 1..c.route.len() {
                    c.route[k].eta = c.route[k].eta.max(c.route[k - 1].eta);
                }
            }
            let ahead = &c.route[c.next.min(c.route.len())..];
            let finished = ahead.is_empty() || rng.random_bool(0.03);
            infos.push(CarInfo {
                id: c.id.clone(),
                pos: ahead.first().map_or([0.0, 0.0], |w| w.pos),
                route: (!finished).then(|| ahead.to_vec()),
                track: vec![],
            });
        }
        g.update(&Epoch {
            index: epoch,
            time,
            cars: infos,
        });
        check_index(&g);
        time += 5.0;
    }
    g
}

/// The index holds exactly the remaining waypoints of the active cars.
fn check_index(g: &Graph) {
    let mut filed: Vec<u32> = g.cells.members().collect();
    filed.sort_unstable();
    let mut want: Vec<u32> = g
        .cars
        .iter()
        .filter(|r| r.active)
        .flat_map(|r| r.remaining..r.end)
        .collect();
    want.sort_unstable();
    assert_eq!(filed, want, "the index's waypoints");
}

/// A random search state at vertex `v`: best costs, the exclusions, and (sometimes) random
/// heuristic values instead of the relaxed heuristic's.
struct State {
    v: usize,
    g_cost: Vec<f64>,
    excluded: Vec<u32>,
}

fn random_state(rng: &mut ChaCha8Rng, g: &mut Graph) -> State {
    let n = g.len();
    let v = match rng.random_range(0..3) {
        0 => {
            let p = g.pos(VertexId(rng.random_range(0..n as u32)));
            let at = [p[0] + rng.random_range(-500.0..500.0), p[1]];
            g.add_drone_vertex(at, g.now() + rng.random_range(0.0..60.0))
                .0 as usize
        }
        _ => rng.random_range(0..n),
    };
    let mut g_cost: Vec<f64> = (0..g.len())
        .map(|_| {
            if rng.random_bool(0.5) {
                f64::INFINITY
            } else {
                rng.random_range(0.0..5000.0)
            }
        })
        .collect();
    g_cost[v] = rng.random_range(0.0..2000.0);
    let goal = g.goal().0 as usize;
    g_cost[goal] = if rng.random_bool(0.3) {
        f64::INFINITY
    } else {
        g_cost[v] + rng.random_range(0.0..6000.0)
    };
    let excluded = (0..rng.random_range(0..3))
        .map(|_| rng.random_range(0..g.cars.len().max(1) as u32))
        .collect();
    State {
        v,
        g_cost,
        excluded,
    }
}

/// The flight edges from the state's vertex: by the index, by the scan of every car, and by
/// their definition (every remaining waypoint of an active car, each tested on its own).
fn flight_edges<W: EdgeWeights>(
    g: &Graph,
    w: &W,
    cfg: &SearchConfig,
    st: &State,
    h: Option<&[f64]>,
) -> [Vec<(usize, u64)>; 3] {
    let mut planner = Planner::default();
    let cap = w.to_goal(
        &DroneState::at_rest(g.pos[st.v]),
        g.pos[g.goal().0 as usize],
    );
    planner.scratch.prepare(g, w, cfg, cap);
    let s = &mut planner.scratch;
    if let Some(h) = h {
        s.h.copy_from_slice(h);
        let arena = Arena {
            time: &g.time,
            pos: &g.pos,
            car_of: &g.car_of,
        };
        s.cells.build(&g.cells, arena, &s.h);
    }
    s.excluded = st.excluded.clone();
    let mut space = Space {
        graph: g,
        weights: w,
        cfg,
        s,
        source: usize::MAX,
        source_state: DroneState::at_rest([0.0, 0.0]),
        cap,
    };
    let (pv, tv, own, gv) = (g.pos[st.v], g.time[st.v], g.car_of[st.v], st.g_cost[st.v]);
    let from = DroneState::at_rest(pv);
    let goal = g.goal().0 as usize;
    let bound = st.g_cost[goal].min(gv + w.to_goal(&from, g.pos[goal]));
    let mut run = |scan: bool| {
        space.s.scan = scan;
        let mut out = Successors::default();
        space.flight_edges(st.v, &st.g_cost, &mut out);
        let mut e: Vec<(usize, u64)> = out.coarse().map(|(w, lb)| (w, lb.to_bits())).collect();
        // Every group, enumerated in the same state: none of its edges below its bound.
        for &(f, k) in out.groups() {
            let mut cell = Successors::default();
            space.cell_edges(st.v, k as usize, bound, &st.g_cost, &mut cell);
            for (w, lb) in cell.coarse() {
                assert!(
                    gv + lb + space.s.h[w] >= f,
                    "an edge below its group's bound"
                );
                e.push((w, lb.to_bits()));
            }
        }
        e.sort_unstable();
        e
    };
    let (indexed, scanned) = (run(false), run(true));
    let h = &space.s.h;
    let mut defined = Vec::new();
    for (c, r) in g.cars.iter().enumerate() {
        let c = c as u32;
        if !r.active || c == own || st.excluded.contains(&c) {
            continue;
        }
        // Several arrays are indexed by the vertex, so a range loop is the clear form.
        #[allow(clippy::needless_range_loop)]
        for u in r.remaining as usize..r.end as usize {
            let (pu, dt) = (g.pos[u], g.time[u] - tv);
            let axis = greater((pu[0] - pv[0]).abs(), (pu[1] - pv[1]).abs());
            let lb = gv + w.flight_lower_bound_any(axis);
            if dt > 0.0 && lb + h[u] < bound && lb < st.g_cost[u] && cfg.feasible(pv, pu, dt) {
                defined.push((u, (lb - gv).to_bits()));
            }
        }
    }
    defined.sort_unstable();
    [indexed, scanned, defined]
}

fn check_all<W: EdgeWeights>(
    rng: &mut ChaCha8Rng,
    w: &W,
    cfg: &SearchConfig,
    rounds: usize,
) -> usize {
    let mut found = 0;
    for _ in 0..rounds {
        let side = [1.0, 40.0, 250.0, 2000.0, 1e6][rng.random_range(0..5)];
        // With the relaxed heuristic the view takes its ETA order, without it sorts cells.
        let cfg = &SearchConfig {
            relaxed_heuristic: rng.random_bool(0.7),
            ..*cfg
        };
        let monotone = rng.random_bool(0.7);
        let mut g = random_graph(rng, side, monotone);
        for _ in 0..8 {
            let st = random_state(rng, &mut g);
            let h: Option<Vec<f64>> = rng.random_bool(0.4).then(|| {
                (0..g.len())
                    .map(|_| rng.random_range(0.0..3000.0))
                    .collect()
            });
            let [indexed, scanned, defined] = flight_edges(&g, w, cfg, &st, h.as_deref());
            assert_eq!(indexed, defined, "index vs definition (cells of {side} m)");
            if monotone {
                // The scan's per-car time test assumes the feed's non-decreasing ETAs.
                assert_eq!(scanned, defined, "scan vs definition");
            }
            found += defined.len();
        }
    }
    found
}

#[test]
fn the_index_gives_every_flight_candidate_with_nominal_weights() {
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    let mut found = 0;
    for fidelity in [Fidelity::Corrected, Fidelity::DreamrV02] {
        let p = Params {
            fidelity,
            ..Params::paper()
        };
        for alpha in [0.1, 0.5, 0.9] {
            let (w, cfg) = (NominalWeights::new(&p, alpha), SearchConfig::new(&p, alpha));
            found += check_all(&mut rng, &w, &cfg, 25);
        }
    }
    assert!(
        found > 1000,
        "the states give candidates to compare: {found}"
    );
    eprintln!("nominal: {found}");
}

#[test]
fn the_index_gives_every_flight_candidate_with_hhp_weights() {
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let mut found = 0;
    for fidelity in [Fidelity::Corrected, Fidelity::DreamrV02] {
        let set = PolicySet::build(&medium(fidelity), 0.6, 0.75, &|_| {}).unwrap();
        let bounds = HhpBounds::new(&set);
        let w = HhpWeights::new(&set, &bounds);
        let cfg = SearchConfig::new(set.params(), set.alpha());
        found += check_all(&mut rng, &w, &cfg, 60);
    }
    assert!(
        found > 1000,
        "the states give candidates to compare: {found}"
    );
}

/// Whole searches with the index (edges in groups enumerated when the search gets to them)
/// and with the scan (every edge at once): the same path, cost, expansions, refined and
/// priced edges.
#[test]
fn searches_with_and_without_the_index_are_the_same() {
    let (mut expanded, mut pushed) = (0, 0);
    for fidelity in [Fidelity::Corrected, Fidelity::DreamrV02] {
        let set = PolicySet::build(&medium(fidelity), 0.6, 0.75, &|_| {}).unwrap();
        let bounds = HhpBounds::new(&set);
        let w = HhpWeights::new(&set, &bounds);
        let cfg = SearchConfig::new(set.params(), set.alpha());
        for seed in 0..4 {
            let sc = SyntheticConfig {
                min_cars: 300,
                max_cars: 300,
                ..Default::default()
            };
            let mut feed = SyntheticFeed::new(&sc, seed);
            let mut g = Graph::with_cell_side(
                feed.header().goal,
                [60.0, 250.0, 900.0, 5000.0][seed as usize],
            );
            let (mut indexed, mut scanned) = (Planner::default(), Planner::default());
            scanned.scratch.scan = true;
            for k in 0..40 {
                g.update(&feed.next_epoch().unwrap().unwrap());
                if k % 4 != 0 {
                    continue;
                }
                let s = g.add_drone_vertex([100.0 * k as f64, 0.0], g.now());
                let a = indexed.plan(&g, s, [1.0, -2.0], &w, &cfg).unwrap();
                let b = scanned.plan(&g, s, [1.0, -2.0], &w, &cfg).unwrap();
                // The same search: only the pushes differ (groups never enumerated).
                let same = |p: &Plan| {
                    let c = p.counts;
                    (
                        p.macros.clone(),
                        p.path.clone(),
                        p.cost.to_bits(),
                        p.expansions,
                        c.refined,
                        c.priced,
                    )
                };
                assert_eq!(same(&a), same(&b), "seed {seed}, epoch {k}");
                (expanded, pushed) = (expanded + b.expansions, pushed + b.counts.pushes);
            }
        }
    }
    assert!(
        expanded > 100 && pushed > 1000,
        "{expanded} expansions, {pushed} pushes"
    );
}
