//! Unconstrained flight: the infinite-horizon (undiscounted) MDP to the goal, by value iteration.
//!
//! State: the drone relative to the goal on the 4-D grid. A control step costs
//! alpha E + (1 - alpha) T; a sampled next state in the success set ends the episode (its value
//! is dropped) and, in the v0.2 fidelity, earns the FLIGHT_REACH_REWARD bonus. Grid vertices
//! inside the success set are terminal, value 0 (hhp-reference.md section 5).
//!
//! Gauss-Seidel sweeps update values in place. Four choices make it converge in tens of sweeps
//! rather than thousands, without changing the fixed point:
//! * the values start below V* (a pessimistic cost), not at 0: from 0 each sweep lowers the
//!   values only by the cost of the cheapest cycle;
//! * between two full sweeps, a few sweeps evaluate the current greedy actions only
//!   (modified policy iteration), 49 times cheaper each;
//! * vertices are swept from the goal outwards (by position ring), the direction values flow;
//! * the self-transition weight w of a row is solved out: V = max_a (r_a + sum_{j != v} w_j V_j)
//!   / (1 - w_a) has the same fixed point as V = max_a (r_a + w_a V + ...), but does not crawl
//!   across the large outer cells one small step per sweep.
//!
//! ```
//! use dreamr_planner::dynamics::{controls, DroneModel};
//! use dreamr_planner::grid::drone_grid;
//! use dreamr_planner::mdp::transitions::Transitions;
//! use dreamr_planner::mdp::uf::{solve, UfSpec};
//! use dreamr_planner::params::Params;
//! let p = Params::small_test();
//! let grid = drone_grid(&p);
//! let model = DroneModel::new(&p);
//! let table = Transitions::build(&grid, &model, &controls(&p), p.mc_samples, p.seed, &|_, _| {});
//! let spec = UfSpec { alpha: 0.5, time_cost: 5.0, reach_bonus: 0.0, tolerance: 1e-3, max_sweeps: 500, lavi: false };
//! let sol = solve(&grid, &model, &table, &spec, &|_, _| {});
//! assert!(sol.residual < 1e-3);
//! // The goal vertex (at rest on the goal) is terminal: value 0.
//! assert_eq!(sol.values[grid.num_vertices() / 2], 0.0);
//! assert!(sol.values.iter().all(|&v| v <= 0.0));
//! ```

use super::transitions::Transitions;
use crate::dynamics::{DroneModel, DroneState};
use crate::grid::Grid;

/// What to solve.
#[derive(Debug, Clone, PartialEq)]
pub struct UfSpec {
    /// Energy weight.
    pub alpha: f64,
    /// Unweighted time cost of one step.
    pub time_cost: f64,
    /// Bonus per sampled arrival (10000 in the v0.2 fidelity, 0 corrected).
    pub reach_bonus: f64,
    /// Stop when the largest change of a sweep is below this.
    pub tolerance: f64,
    /// Sweep cap.
    pub max_sweeps: usize,
    /// Plain in-place sweeps in vertex order from V = 0, as LAVI ran them in v0.2 (which
    /// stops at its sweep cap short of convergence), instead of the accelerated iteration.
    pub lavi: bool,
}

/// The sweep cap of v0.2's UF solve.
pub const LAVI_V02_SWEEPS: usize = 100;

/// The UF value function and how the iteration ended.
#[derive(Debug, Clone, PartialEq)]
pub struct UfSolution {
    /// V_UF per vertex.
    pub values: Vec<f32>,
    /// Sweeps run.
    pub sweeps: usize,
    /// Largest change in the last sweep.
    pub residual: f64,
}

/// Policy-evaluation sweeps between two improvement sweeps (modified policy iteration).
const EVALUATION_SWEEPS: usize = 10;

/// Runs value iteration; `progress(sweep, max_sweeps)` is called after each sweep.
pub fn solve(
    grid: &Grid,
    model: &DroneModel,
    table: &Transitions,
    spec: &UfSpec,
    progress: &dyn Fn(usize, usize),
) -> UfSolution {
    if spec.lavi {
        return lavi(grid, model, table, spec, progress);
    }
    let order = sweep_order(grid, model);
    // Pessimistic start: from V = 0 the iteration would crawl, each sweep lowering values by
    // the cost of the cheapest cycle; from a value below V* the improvements spread from
    // the goal outwards with the sweep order, and undiscounted value iteration converges from
    // any start here because every cycle has positive cost.
    let floor = -pessimistic_cost(grid, model, spec);
    let mut values: Vec<f64> = (0..grid.num_vertices()).map(|_| floor).collect();
    for v in terminal_vertices(grid, model) {
        values[v] = 0.0;
    }
    let nc = table.num_controls();
    let t = (1.0 - spec.alpha) * spec.time_cost;
    let reward = |v: usize, a: usize| {
        let arrived = 1.0 - f64::from(table.fail(v, a));
        -(spec.alpha * f64::from(table.energy(v, a)) + t) + spec.reach_bonus * arrived
    };
    let mut policy = vec![0usize; grid.num_vertices()];
    let (mut sweeps, mut residual) = (0, f64::INFINITY);
    while sweeps < spec.max_sweeps && residual >= spec.tolerance {
        residual = 0.0;
        for &v in &order {
            let (best, new) = (0..nc)
                .map(|a| {
                    (
                        a,
                        backup(table.row_unfinished(v, a), v, reward(v, a), &values),
                    )
                })
                .fold((0, f64::NEG_INFINITY), |b, q| if q.1 > b.1 { q } else { b });
            residual = residual.max((new - values[v]).abs());
            values[v] = new;
            policy[v] = best;
        }
        sweeps += 1;
        progress(sweeps, spec.max_sweeps);
        if residual < spec.tolerance {
            break;
        }
        // Modified policy iteration: cheap sweeps with the greedy actions fixed carry the
        // values along the current policy's paths; the fixed point is unchanged.
        for _ in 0..EVALUATION_SWEEPS {
            for &v in &order {
                let a = policy[v];
                values[v] = backup(table.row_unfinished(v, a), v, reward(v, a), &values);
            }
        }
    }
    UfSolution {
        values: values.iter().map(|&v| v as f32).collect(),
        sweeps,
        residual,
    }
}

/// v0.2's UF solve: LAVI's in-place Gauss-Seidel sweeps in vertex order, from V = 0 with the
/// terminal vertices at 0, each backup the best mean of reward plus interpolated next value
/// (terminal next states dropped), until the largest change is below the tolerance or the
/// sweep cap (hhp-reference.md section 5).
fn lavi(
    grid: &Grid,
    model: &DroneModel,
    table: &Transitions,
    spec: &UfSpec,
    progress: &dyn Fn(usize, usize),
) -> UfSolution {
    let n = grid.num_vertices();
    let mut terminal = vec![false; n];
    for v in terminal_vertices(grid, model) {
        terminal[v] = true;
    }
    let mut values = vec![0.0f64; n];
    let nc = table.num_controls();
    let t = (1.0 - spec.alpha) * spec.time_cost;
    let (mut sweeps, mut residual) = (0, f64::INFINITY);
    while sweeps < spec.max_sweeps && residual >= spec.tolerance {
        residual = 0.0;
        for v in (0..n).filter(|&v| !terminal[v]) {
            let best = (0..nc)
                .map(|a| {
                    let arrived = 1.0 - f64::from(table.fail(v, a));
                    let reward = -(spec.alpha * f64::from(table.energy(v, a)) + t)
                        + spec.reach_bonus * arrived;
                    let row = table.row_unfinished(v, a);
                    let next: f64 = row
                        .index
                        .iter()
                        .zip(row.weight)
                        .map(|(&i, &w)| f64::from(w) * values[usize::from(i)])
                        .sum();
                    reward + next
                })
                .fold(f64::NEG_INFINITY, f64::max);
            residual = residual.max((best - values[v]).abs());
            values[v] = best;
        }
        sweeps += 1;
        progress(sweeps, spec.max_sweeps);
    }
    UfSolution {
        values: values.iter().map(|&v| v as f32).collect(),
        sweeps,
        residual,
    }
}

/// One action's value with its self-transition solved out.
#[inline]
fn backup(row: super::transitions::Row<'_>, v: usize, reward: f64, values: &[f64]) -> f64 {
    let mut own = 0.0f64;
    let mut rest = 0.0f64;
    for (&i, &w) in row.index.iter().zip(row.weight) {
        let i = usize::from(i);
        if i == v {
            own += f64::from(w);
        } else {
            rest += f64::from(w) * values[i];
        }
    }
    if own >= 1.0 - 1e-9 {
        // The action never leaves the vertex: an endless, costly loop.
        return f64::NEG_INFINITY;
    }
    (reward + rest) / (1.0 - own)
}

/// A cost above that of any sensible flight on the grid: crossing the grid diagonal 4 times at
/// 1 m/s with the largest step energy throughout.
fn pessimistic_cost(grid: &Grid, model: &DroneModel, spec: &UfSpec) -> f64 {
    let half = |d: usize| grid.axes()[d].cuts().last().map_or(1.0, |c| c.abs());
    let diagonal = 2.0 * half(0).hypot(half(1));
    let steps = 4.0 * diagonal / (1.0 * model.dt);
    steps * (spec.alpha * model.max_step_energy() + (1.0 - spec.alpha) * spec.time_cost)
        + spec.reach_bonus
}

fn terminal_vertices<'a>(
    grid: &'a Grid,
    model: &'a DroneModel,
) -> impl Iterator<Item = usize> + 'a {
    (0..grid.num_vertices()).filter(|&v| {
        let x = grid.vertex(v);
        model.in_success_set(&DroneState {
            pos: [x[0], x[1]],
            vel: [x[2], x[3]],
        })
    })
}

/// The non-terminal vertices ordered by position ring around the goal (then vertex order).
fn sweep_order(grid: &Grid, model: &DroneModel) -> Vec<usize> {
    let mid = |d: usize| (grid.axes()[d].len() - 1) / 2;
    let mut order: Vec<(usize, usize)> = (0..grid.num_vertices())
        .filter(|&v| {
            let x = grid.vertex(v);
            !model.in_success_set(&DroneState {
                pos: [x[0], x[1]],
                vel: [x[2], x[3]],
            })
        })
        .map(|v| {
            let m = grid.multi_index(v);
            let ring = m[0].abs_diff(mid(0)).max(m[1].abs_diff(mid(1)));
            (ring, v)
        })
        .collect();
    order.sort_unstable();
    order.into_iter().map(|(_, v)| v).collect()
}
