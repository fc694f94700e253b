//! The successor function, the planner (implicit A* on the graph) and the path cut into
//! macro-actions (hhp-reference.md sections 7.3-7.7).
//!
//! Successors of a popped vertex `v` reached from `u`:
//! * a car waypoint gets its ride continuation (the same car's next waypoint); if it was reached
//!   by flight, or is the source and not its car's last waypoint, that is all (after boarding at
//!   least one ride edge is forced);
//! * otherwise (a drone vertex, or a waypoint reached by riding): constrained-flight edges to every
//!   remaining waypoint of every other active car that passes the temporal feasibility filter and
//!   whose car was not already left on this path, and the unconstrained-flight edge to the goal.
//!   The waypoints are found through the graph's spatial index (`index.rs`): rings of cells
//!   around the vertex, latest ETA first in a cell, stopping where a bound shows that nothing
//!   further can pass the test each visited waypoint gets.
//!
//! A ride source (see [`Graph::add_ride_source`]) has only its ride continuation, to the car's
//! first remaining waypoint, which counts as reached by riding: the drone may alight there. This
//! is v0.2's behaviour; HEAD planned from that waypoint itself and so could never alight at it
//! (hhp-reference.md section 14, item 6).

use super::astar::{AStar, Counts, ImplicitGraph, Successors};
use super::graph::{CarIdx, Graph, NO_CAR, VertexId};
use super::index::{Arena, BLOCK, CellView};
use super::relaxed::Relaxed;
#[cfg(test)]
use super::weights::lesser;
use super::weights::{EdgeWeights, SearchConfig, greater};
use crate::dynamics::{DroneState, distance};
use crate::feed::Vec2;

/// The kind of a macro-action (an edge, or a run of ride edges, of the planned path).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MacroKind {
    /// Fly to a car waypoint and BOARD there before the car's ETA.
    ConstrainedFlight,
    /// Ride a car from one vertex to a later waypoint, then ALIGHT.
    Ride,
    /// Fly to the goal.
    UnconstrainedFlight,
}

/// One macro-action of a plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MacroAction {
    /// What to do.
    pub kind: MacroKind,
    /// Start vertex.
    pub from: VertexId,
    /// End vertex (a waypoint, or the goal).
    pub to: VertexId,
    /// The car boarded (constrained flight) or ridden (ride); `None` for the goal flight.
    pub car: Option<CarIdx>,
    /// The planned cost of this macro-action (the g difference between its endpoints).
    pub value: f64,
}

/// A planned path as macro-actions.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The macro-actions in execution order; the last is the flight to the goal.
    pub macros: Vec<MacroAction>,
    /// The vertex path from the source to the goal.
    pub path: Vec<VertexId>,
    /// Total planned cost.
    pub cost: f64,
    /// Vertices expanded by the search.
    pub expansions: usize,
    /// The search's heap pushes, refined bounds and priced edges.
    pub counts: Counts,
}

/// A reusable planner (keeps the search's scratch memory between calls).
#[derive(Debug, Default)]
pub struct Planner {
    astar: AStar,
    scratch: Scratch,
}

#[derive(Debug, Default)]
struct Scratch {
    excl_head: Vec<u32>,
    excl_nodes: Vec<(u32, u32)>,
    /// The active cars with remaining waypoints.
    active: Vec<u32>,
    /// The waypoint index's cells packed for this search (see `index.rs`).
    cells: CellView,
    excluded: Vec<u32>,
    /// Heuristic of every vertex.
    h: Vec<f64>,
    /// The goal edge's cost from every vertex expanded with flight edges.
    to_goal: Vec<f64>,
    relaxed: Relaxed,
    /// Tests: enumerate flight candidates by the scan of every car instead of the index.
    #[cfg(test)]
    scan: bool,
}

impl Planner {
    /// Plan from `source`, where the drone flies with velocity `source_vel`, to the graph's goal;
    /// `None` when the goal is unreachable.
    // Never inlined: it runs once per search, and profiles (callgrind's
    // `--toggle-collect='*Planner*plan*'`) find the search by its name.
    #[inline(never)]
    pub fn plan<W: EdgeWeights>(
        &mut self,
        graph: &Graph,
        source: VertexId,
        source_vel: Vec2,
        weights: &W,
        cfg: &SearchConfig,
    ) -> Option<Plan> {
        let source_state = DroneState {
            pos: graph.pos(source),
            vel: source_vel,
        };
        // The direct flight is a path, so no vertex needs a heuristic above its cost.
        let cap = weights.to_goal(&source_state, graph.pos(graph.goal()));
        self.scratch.prepare(graph, weights, cfg, cap);
        let mut space = Space {
            graph,
            weights,
            cfg,
            s: &mut self.scratch,
            source: source.0 as usize,
            source_state,
            cap,
        };
        let found = self
            .astar
            .search(graph.len(), source.0 as usize, &mut space)?;
        let path: Vec<VertexId> = self
            .astar
            .path(found.goal)
            .into_iter()
            .map(|v| VertexId(v as u32))
            .collect();
        let macros = decompose(graph, &path, |v| self.astar.g(v.0 as usize));
        Some(Plan {
            macros,
            path,
            cost: found.cost,
            expansions: found.expansions,
            counts: found.counts,
        })
    }
}

impl Scratch {
    fn prepare<W: EdgeWeights>(
        &mut self,
        graph: &Graph,
        weights: &W,
        cfg: &SearchConfig,
        cap: f64,
    ) {
        let n = graph.len();
        let goal = graph.pos(graph.goal());
        self.h.clear();
        self.h.extend(
            graph
                .pos
                .iter()
                .map(|p| cfg.heuristic_per_metre * distance(*p, goal)),
        );
        self.excl_head.clear();
        self.excl_head.resize(n, u32::MAX);
        self.to_goal.clear();
        self.to_goal.resize(n, f64::INFINITY);
        self.excl_nodes.clear();
        self.active.clear();
        let cars = graph.cars.iter().enumerate();
        self.active.extend(
            cars.filter(|(_, r)| r.active && r.remaining < r.end)
                .map(|(c, _)| c as u32),
        );
        let arena = Arena {
            time: &graph.time,
            pos: &graph.pos,
            car_of: &graph.car_of,
        };
        if !cfg.relaxed_heuristic {
            self.cells.build(&graph.cells, arena, &self.h);
            return;
        }
        // The heuristic's pass values the waypoints latest ETA first, which is the order the
        // index's cells want: each goes in its cell as soon as it is valued.
        let open = self.cells.begin(&graph.cells);
        let cells = &mut self.cells;
        self.relaxed.raise_then(
            graph,
            &self.active,
            weights,
            cfg,
            cap,
            &mut self.h,
            |v, t, p, h| {
                if open {
                    cells.put(&graph.cells, &graph.car_of, v, t, p, h);
                }
            },
        );
        if open {
            self.cells.finish(&graph.cells, arena, &self.h);
        }
    }
}

struct Space<'a, W> {
    graph: &'a Graph,
    weights: &'a W,
    cfg: &'a SearchConfig,
    s: &'a mut Scratch,
    source: usize,
    source_state: DroneState,
    /// The direct flight's cost (the goal's cost is at most this).
    cap: f64,
}

impl<W: EdgeWeights> Space<'_, W> {
    /// Set `v`'s excluded-car list from its parent's, and collect it into `s.excluded`.
    fn inherit_exclusions(&mut self, v: usize, u: usize) {
        let g = self.graph;
        let mut head = if u == v {
            u32::MAX
        } else {
            self.s.excl_head[u]
        };
        let (cu, cv) = (g.car_of[u], g.car_of[v]);
        if u != v && cu != NO_CAR && cu != cv {
            self.s.excl_nodes.push((cu, head));
            head = (self.s.excl_nodes.len() - 1) as u32;
        }
        self.s.excl_head[v] = head;
        self.collect_exclusions(v);
    }

    /// Collect `v`'s excluded-car list (set when `v` was expanded) into `s.excluded`.
    fn collect_exclusions(&mut self, v: usize) {
        let mut head = self.s.excl_head[v];
        self.s.excluded.clear();
        while head != u32::MAX {
            let (car, next) = self.s.excl_nodes[head as usize];
            self.s.excluded.push(car);
            head = next;
        }
    }

    /// The ride continuation of car vertex `v`, or `None` at the route's end.
    fn ride_next(&self, v: usize) -> Option<usize> {
        let g = self.graph;
        let route = &g.cars[g.car_of[v] as usize];
        let in_route = (route.first as usize..route.end as usize).contains(&v);
        let next = if in_route {
            v + 1
        } else {
            route.remaining as usize
        };
        (next < route.end as usize && route.active).then_some(next)
    }

    /// The flight edges of `v`: the goal edge, and a group per cell of the index that may
    /// hold a candidate, enumerated (`cell_edges`) only if the search gets to its bound.
    fn flight_edges(&mut self, v: usize, g_cost: &[f64], out: &mut Successors) {
        let g = self.graph;
        let (pv, tv) = (g.pos[v], g.time[v]);
        let from = if v == self.source {
            self.source_state
        } else {
            DroneState::at_rest(pv)
        };
        let gv = g_cost[v];
        let goal = g.goal().0 as usize;
        let to_goal = self.weights.to_goal(&from, g.pos[goal]);
        out.push(goal, to_goal);
        self.s.to_goal[v] = to_goal;
        // Nothing reached through an edge whose f exceeds the goal's best g is ever popped
        // before the goal, so such edges need no pricing (the result is unchanged).
        let bound = g_cost[goal].min(gv + to_goal);
        #[cfg(test)]
        if self.s.scan {
            return self.scan_flight_edges(v, g_cost, bound, out);
        }
        let cells = &self.s.cells;
        let Some(centre) = cells.cell_of(pv) else {
            return;
        };
        let centre = cells.super_of(centre);
        let any = |d: f64| self.weights.flight_lower_bound_any(d);
        // A square of cells (and then a cell) is passed over when no waypoint in it can pass
        // the successor function's test: too costly by the bound (monotone in the distance,
        // and the box's gap is the least) plus its least heuristic, or too early to reach.
        let promising = |lo: Vec2, hi: Vec2, hmin: f64, tmax: f64| {
            let gap = SearchConfig::axis_gap(pv, lo, hi);
            let lb = gv + any(gap);
            if lb + hmin >= bound {
                return None;
            }
            // With a margin far above the rounding of the filter.
            let reach = self.cfg.min_flight_time(gap) * (1.0 - 1e-6);
            (tmax - tv > reach).then_some((lb, reach))
        };
        for r in 0..cells.rings(centre) {
            // Every waypoint in this ring and beyond is at least ring_gap(r) away on an axis,
            // and the bound never decreases with the distance.
            if gv + any(cells.ring_gap(r)) + cells.hmin >= bound {
                break;
            }
            cells.ring(centre, r, |sk| {
                let s = &cells.supers[sk];
                if promising(s.lo, s.hi, s.hmin, s.tmax).is_none() {
                    return;
                }
                for k in cells.cells_of_super(sk) {
                    let cell = &cells.cells[k];
                    if cell.start == cell.end {
                        continue;
                    }
                    let Some((cell_lb, reach)) = promising(cell.lo, cell.hi, cell.hmin, cell.tmax)
                    else {
                        continue;
                    };
                    // The least heuristic of the waypoints late enough to be reached.
                    let Some(hmin) = cells.least_h_after(k, tv, reach) else {
                        continue;
                    };
                    if cell_lb + hmin >= bound {
                        continue;
                    }
                    // Every edge the cell gives has f = gv + (lb - gv) + h with lb >= cell_lb
                    // and h >= hmin, so at least this (each step rounds monotonically).
                    out.push_group(gv + (cell_lb - gv) + hmin, k as u32);
                }
            });
        }
    }

    /// The flight edges from `v` (expanded with cost `gv`, goal bound `bound`) to the
    /// waypoints of view cell `k`. Each waypoint gets the successor function's own test; the
    /// cell's bound, its ETA order and its blocks only skip waypoints that would fail it.
    fn cell_edges(&self, v: usize, k: usize, bound: f64, g_cost: &[f64], out: &mut Successors) {
        let g = self.graph;
        let (pv, tv, own, gv) = (g.pos[v], g.time[v], g.car_of[v], g_cost[v]);
        let cells = &self.s.cells;
        let any = |d: f64| self.weights.flight_lower_bound_any(d);
        let cell = &cells.cells[k];
        let gap = SearchConfig::axis_gap(pv, cell.lo, cell.hi);
        let cell_lb = gv + any(gap);
        // No waypoint of the cell can be reached in `reach` seconds or less (with a margin far
        // above the rounding of the filter), and they come latest first.
        let reach = self.cfg.min_flight_time(gap) * (1.0 - 1e-6);
        let items = &cells.items[cell.start as usize..cell.end as usize];
        let blocks = items
            .chunks(BLOCK)
            .zip(&cells.block_hmin[cell.block as usize..]);
        for (block, &block_hmin) in blocks {
            // The cell's bound holds for each of its waypoints (it is monotone in the distance
            // and the cell's gap is the least), so it goes first: it is cheap.
            if cell_lb + block_hmin >= bound {
                if block[0].t - tv <= reach {
                    return;
                }
                continue;
            }
            for it in block {
                let dt = it.t - tv;
                if dt <= reach {
                    return;
                }
                if cell_lb + it.h >= bound || it.car == own || self.s.excluded.contains(&it.car) {
                    continue;
                }
                let (pw, w) = (it.pos, it.v as usize);
                let axis = greater((pw[0] - pv[0]).abs(), (pw[1] - pv[1]).abs());
                let lb = gv + any(axis);
                if lb + it.h >= bound || lb >= g_cost[w] || !self.cfg.feasible(pv, pw, dt) {
                    continue;
                }
                // Bounded tighter (`refine`), then priced, only if the search reaches it.
                out.push_coarse_with(w, lb - gv, it.h);
            }
        }
    }

    /// The flight candidates by a scan of every active car (tests: the index must give the
    /// same): per car the box of its remaining waypoints and their least heuristic first.
    #[cfg(test)]
    fn scan_flight_edges(&mut self, v: usize, g_cost: &[f64], bound: f64, out: &mut Successors) {
        let g = self.graph;
        let (pv, tv, own) = (g.pos[v], g.time[v], g.car_of[v]);
        let gv = g_cost[v];
        for &c in &self.s.active {
            let r = &g.cars[c as usize];
            if c == own || self.s.excluded.contains(&c) {
                continue;
            }
            let span = r.remaining as usize..r.end as usize;
            let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
            for p in &g.pos[span.clone()] {
                lo = [lesser(lo[0], p[0]), lesser(lo[1], p[1])];
                hi = [greater(hi[0], p[0]), greater(hi[1], p[1])];
            }
            let hmin = self.s.h[span.clone()]
                .iter()
                .fold(f64::INFINITY, |m, &h| lesser(m, h));
            let last_eta = g.time[r.end as usize - 1];
            let gap = SearchConfig::axis_gap(pv, lo, hi);
            let car_lb = gv + self.weights.flight_lower_bound_any(gap);
            if car_lb + hmin >= bound || !self.cfg.box_feasible(pv, lo, hi, last_eta - tv) {
                continue;
            }
            for w in span {
                let (pw, dt) = (g.pos[w], g.time[w] - tv);
                if dt <= 0.0 || car_lb + self.s.h[w] >= bound {
                    continue;
                }
                let axis = greater((pw[0] - pv[0]).abs(), (pw[1] - pv[1]).abs());
                let lb = gv + self.weights.flight_lower_bound_any(axis);
                if lb + self.s.h[w] >= bound || lb >= g_cost[w] || !self.cfg.feasible(pv, pw, dt) {
                    continue;
                }
                out.push_coarse(w, lb - gv);
            }
        }
    }
}

impl<W: EdgeWeights> ImplicitGraph for Space<'_, W> {
    fn successors(&mut self, v: usize, u: usize, g_cost: &[f64], out: &mut Successors) {
        self.inherit_exclusions(v, u);
        let g = self.graph;
        let cv = g.car_of[v];
        if cv != NO_CAR {
            let next = self.ride_next(v);
            if let Some(w) = next {
                out.push(w, self.weights.ride(g.time[w] - g.time[v]));
            }
            let route = &g.cars[cv as usize];
            let is_waypoint = (route.first as usize..route.end as usize).contains(&v);
            let by_flight = u != v && g.car_of[u] != cv;
            let source_mid_route = u == v && next.is_some();
            if !is_waypoint || by_flight || source_mid_route {
                return;
            }
        }
        self.flight_edges(v, g_cost, out);
    }

    fn price(&mut self, v: usize, w: usize) -> Option<f64> {
        let g = self.graph;
        let from = if v == self.source {
            self.source_state
        } else {
            DroneState::at_rest(g.pos[v])
        };
        let (pw, dt) = (g.pos[w], g.time[w] - g.time[v]);
        let eta = g.eta_forecast(VertexId(w as u32), self.cfg.default_eta_std);
        if self.weights.rejected(&from, pw, dt, &eta) {
            return None;
        }
        Some(self.weights.flight(&from, pw, dt, &eta))
    }

    /// A cell's flight edges, when the search's frontier reaches the cell's bound: with the
    /// bound and best costs of now, which only drops edges that can no longer improve
    /// anything (the goal's g, like `w`'s, has only come down since `v` was expanded).
    fn expand_group(&mut self, v: usize, k: u32, g_cost: &[f64], out: &mut Successors) {
        self.collect_exclusions(v);
        let goal = self.graph.goal().0 as usize;
        let bound = g_cost[goal].min(g_cost[v] + self.s.to_goal[v]);
        self.cell_edges(v, k as usize, bound, g_cost, out);
    }

    fn refine(&mut self, v: usize, w: usize, _coarse: f64) -> Option<f64> {
        let g = self.graph;
        let (pv, pw) = (g.pos[v], g.pos[w]);
        let at_rest = v != self.source || self.source_state.vel == [0.0, 0.0];
        let axis = greater((pw[0] - pv[0]).abs(), (pw[1] - pv[1]).abs());
        let rel = at_rest.then(|| [pv[0] - pw[0], pv[1] - pw[1]]);
        let (dt, std) = (g.time[w] - g.time[v], g.eta_stats[w].std());
        Some(self.weights.flight_lower_bound(rel, axis, dt, std))
    }

    fn heuristic(&self, v: usize) -> f64 {
        self.s.h[v]
    }

    fn is_goal(&self, v: usize) -> bool {
        v == self.graph.goal().0 as usize
    }

    fn cost_scale(&self) -> Option<f64> {
        Some(self.cap)
    }
}

/// Cut a vertex path into macro-actions (section 7.7): a flight edge ends at every change
/// between drone and car or between cars, a ride at the last vertex of a same-car run, and the
/// final edge to the goal is always a flight.
pub fn decompose(
    graph: &Graph,
    path: &[VertexId],
    g: impl Fn(VertexId) -> f64,
) -> Vec<MacroAction> {
    let mut out: Vec<MacroAction> = Vec::new();
    for pair in path.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        let (ca, cb) = (graph.car(a), graph.car(b));
        let kind = if b == graph.goal() {
            MacroKind::UnconstrainedFlight
        } else if ca.is_some() && ca == cb {
            MacroKind::Ride
        } else {
            MacroKind::ConstrainedFlight
        };
        let value = g(b) - g(a);
        if let Some(last) = out.last_mut()
            && kind == MacroKind::Ride
            && last.kind == MacroKind::Ride
            && last.car == ca
        {
            last.to = b;
            last.value += value;
            continue;
        }
        let car = if kind == MacroKind::UnconstrainedFlight {
            None
        } else {
            cb
        };
        out.push(MacroAction {
            kind,
            from: a,
            to: b,
            car,
            value,
        });
    }
    out
}

#[cfg(test)]
mod index_tests;
#[cfg(test)]
mod tests;
