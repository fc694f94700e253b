//! Constrained flight: the partially controlled finite-horizon MDP, by exact backward induction.
//!
//! State (s_c, h): the drone relative to the target waypoint and the steps left to its ETA.
//! A control step costs alpha E + (1 - alpha) T and moves to h - 1; at h = 1 a next state outside
//! the success set also pays the failure penalty phi (terminal cost shaping, paper eq. 8);
//! h = 0 is terminal with value 0. ABORT costs (1 - alpha) T + abort_penalty(h) and ends the
//! episode (hhp-reference.md section 4).
//!
//! All the solves one alpha needs run in lock-step, one value lane each, over the same
//! transition table: lane 0 the pre-abort solve (phi, no ABORT), lane 1 the out-of-horizon
//! solve (no phi, no ABORT), lanes 2.. the beta re-solves (phi or infinity, ABORT at
//! beta |worst(h)|). worst(h) is the minimum of lane 0 over the layer-h vertices, known as soon
//! as the control backups of layer h are done, so the beta lanes of the same layer can apply
//! their ABORT option right after: one pass over the table per layer serves all solves, and
//! layer h only needs layer h - 1 (exact backward induction, the same as the reference's single
//! Gauss-Seidel sweep with the horizon as the slowest axis). Vertices of a layer are
//! independent and solved in parallel.
//!
//! ```
//! use dreamr_planner::dynamics::{controls, DroneModel};
//! use dreamr_planner::grid::drone_grid;
//! use dreamr_planner::mdp::cf::{solve, CfSpec};
//! use dreamr_planner::mdp::transitions::Transitions;
//! use dreamr_planner::params::Params;
//! let p = Params::small_test();
//! let grid = drone_grid(&p);
//! let model = DroneModel::new(&p);
//! let table = Transitions::build(&grid, &model, &controls(&p), p.mc_samples, p.seed, &|_, _| {});
//! let spec = CfSpec { alpha: 0.5, out_of_horizon_alpha: 0.5, time_cost: 5.0, horizon: 2, phi: 1000.0, phi_beta: 1000.0, betas: vec![0.5] };
//! let sol = solve(&table, &spec, &|_, _| {});
//! // Every layer-1 value is at least the abort value and at most 0.
//! let n = grid.num_vertices();
//! let v1 = &sol.beta[0][n..2 * n];
//! assert!(v1.iter().all(|&v| v <= 0.0 && f64::from(v) >= -(2.5 + 0.5 * sol.worst[1].abs()) - 1e-3));
//! ```

use super::transitions::Transitions;
use rayon::prelude::*;

/// Value lanes per vertex: pre-abort, out-of-horizon and up to six betas.
pub const LANES: usize = 8;
/// The most betas one lock-stepped pass solves.
pub const MAX_BETAS: usize = LANES - 2;

/// What to solve.
#[derive(Debug, Clone, PartialEq)]
pub struct CfSpec {
    /// Energy weight.
    pub alpha: f64,
    /// Energy weight of the out-of-horizon lane (v0.2 solved it at 0.5 whatever `alpha`).
    pub out_of_horizon_alpha: f64,
    /// Unweighted time cost of one step (time coefficient x dt).
    pub time_cost: f64,
    /// K.
    pub horizon: usize,
    /// Failure penalty of the pre-abort solve.
    pub phi: f64,
    /// Failure penalty of the beta re-solves (phi in both fidelities; HEAD's separate beta
    /// script ran with infinity).
    pub phi_beta: f64,
    /// Beta values (at most [`MAX_BETAS`]).
    pub betas: Vec<f64>,
}

/// Solution layers, each of length (K + 1) x N with layer h at h N..(h + 1) N; layer 0 is 0.
#[derive(Debug, Clone, PartialEq)]
pub struct CfSolution {
    /// V^pre_h, the pre-abort values.
    pub pre: Vec<f32>,
    /// V^nt_K, the K layer of the out-of-horizon (no terminal cost) solve, length N.
    pub out_of_horizon: Vec<f32>,
    /// V^beta_h per beta.
    pub beta: Vec<Vec<f32>>,
    /// worst(h) = min over vertices of V^pre_h (worst(0) = 0).
    pub worst: Vec<f64>,
    /// The best vertex value per layer of the pre-abort solve (logged by the reference).
    pub best: Vec<f64>,
}

type Lanes = [f32; LANES];

/// Runs the lock-stepped backward induction. `progress(h, K)` is called after each layer.
///
/// # Panics
/// If more than [`MAX_BETAS`] betas are given (the caller splits them).
pub fn solve(table: &Transitions, spec: &CfSpec, progress: &dyn Fn(usize, usize)) -> CfSolution {
    assert!(
        spec.betas.len() <= MAX_BETAS,
        "at most {MAX_BETAS} betas per pass"
    );
    let n = table.num_vertices();
    let k = spec.horizon;
    let costs = step_costs(table, spec.alpha, spec.time_cost);
    // The out-of-horizon lane's own costs only when its alpha differs (v0.2).
    let own = (spec.out_of_horizon_alpha != spec.alpha)
        .then(|| step_costs(table, spec.out_of_horizon_alpha, spec.time_cost));
    let costs = Costs {
        all: &costs,
        out_of_horizon: own.as_deref(),
    };
    let mut layers: Vec<Vec<Lanes>> = Vec::with_capacity(k + 1);
    layers.push(vec![[0.0; LANES]; n]);
    let mut worst = vec![0.0; k + 1];
    let mut best = vec![0.0; k + 1];
    for h in 1..=k {
        let mut layer = vec![[0.0; LANES]; n];
        if h == 1 {
            first_layer(table, spec, costs, &mut layer);
        } else {
            backup_layer(table, costs, &layers[h - 1], &mut layer);
        }
        let (lo, hi) = layer
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), l| {
                (lo.min(f64::from(l[0])), hi.max(f64::from(l[0])))
            });
        // "starting from 0": the reference folds its min from 0.
        worst[h] = lo.min(0.0);
        best[h] = hi;
        apply_abort(spec, worst[h], &mut layer);
        layers.push(layer);
        progress(h, k);
    }
    let lane = |c: usize| -> Vec<f32> {
        layers
            .iter()
            .flat_map(|l| l.iter().map(move |x| x[c]))
            .collect()
    };
    CfSolution {
        pre: lane(0),
        out_of_horizon: layers[k].iter().map(|x| x[1]).collect(),
        beta: (0..spec.betas.len()).map(|j| lane(2 + j)).collect(),
        worst,
        best,
    }
}

/// The weighted mean step cost of every (vertex, control).
fn step_costs(table: &Transitions, alpha: f64, time_cost: f64) -> Vec<f32> {
    let t = ((1.0 - alpha) * time_cost) as f32;
    let a = alpha as f32;
    table.energies().iter().map(|&e| a * e + t).collect()
}

/// The step costs of every lane: `all`, and for lane 1 `out_of_horizon` when it has its own.
#[derive(Clone, Copy)]
struct Costs<'a> {
    all: &'a [f32],
    out_of_horizon: Option<&'a [f32]>,
}

impl Costs<'_> {
    /// The cost of (vertex, control) index `i` in every lane.
    #[inline]
    fn lanes(&self, i: usize) -> Lanes {
        let mut c = [self.all[i]; LANES];
        if let Some(o) = self.out_of_horizon {
            c[1] = o[i];
        }
        c
    }
}

/// Layer 1: the next layer is terminal (value 0), so a control is worth minus its cost minus the
/// failure penalty on its failing samples.
fn first_layer(table: &Transitions, spec: &CfSpec, costs: Costs<'_>, out: &mut [Lanes]) {
    let nc = table.num_controls();
    let mut pen = [0.0f64; LANES];
    pen[0] = spec.phi;
    pen[1] = 0.0;
    for p in pen.iter_mut().skip(2) {
        *p = spec.phi_beta;
    }
    out.par_iter_mut().enumerate().for_each(|(v, o)| {
        let mut best = [f32::NEG_INFINITY; LANES];
        for a in 0..nc {
            let fail = f64::from(table.fail(v, a));
            let c = costs.lanes(v * nc + a);
            for (lane, b) in best.iter_mut().enumerate() {
                // 0 x infinity must stay 0: only failing samples pay.
                let penalty = if fail > 0.0 { pen[lane] * fail } else { 0.0 };
                *b = b.max((-f64::from(c[lane]) - penalty) as f32);
            }
        }
        *o = best;
    });
}

/// Layers h >= 2: the best control per lane from the interpolated layer h - 1.
fn backup_layer(table: &Transitions, costs: Costs<'_>, prev: &[Lanes], out: &mut [Lanes]) {
    let nc = table.num_controls();
    out.par_chunks_mut(64)
        .enumerate()
        .for_each(|(chunk, outs)| {
            for (k, o) in outs.iter_mut().enumerate() {
                let v = chunk * 64 + k;
                let mut best = [f32::NEG_INFINITY; LANES];
                for a in 0..nc {
                    let acc = gather(table.row(v, a), prev);
                    let c = costs.lanes(v * nc + a);
                    for lane in 0..LANES {
                        best[lane] = best[lane].max(acc[lane] - c[lane]);
                    }
                }
                *o = best;
            }
        });
}

/// The weighted sum of the lanes of the row's vertices.
#[inline]
fn gather(row: super::transitions::Row<'_>, prev: &[Lanes]) -> Lanes {
    let mut acc = [0.0f32; LANES];
    for (&i, &w) in row.index.iter().zip(row.weight) {
        let p = &prev[usize::from(i)];
        for lane in 0..LANES {
            acc[lane] += w * p[lane];
        }
    }
    acc
}

/// The ABORT option of the beta lanes at horizon h.
fn apply_abort(spec: &CfSpec, worst: f64, layer: &mut [Lanes]) {
    let t = (1.0 - spec.alpha) * spec.time_cost;
    let mut abort = [f32::NEG_INFINITY; LANES];
    for (j, b) in spec.betas.iter().enumerate() {
        abort[2 + j] = -(t + b * worst.abs()) as f32;
    }
    layer.par_iter_mut().for_each(|l| {
        for lane in 2..LANES {
            l[lane] = l[lane].max(abort[lane]);
        }
    });
}

/// The abort penalty of each horizon for one beta: beta |worst(h)| (index 0 unused, 0).
pub fn abort_penalties(worst: &[f64], beta: f64) -> Vec<f64> {
    worst.iter().map(|w| beta * w.abs()).collect()
}

#[cfg(test)]
mod tests;
