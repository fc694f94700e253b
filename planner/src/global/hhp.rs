//! HHP's edge weights: negative macro-action value functions from a [`PolicySet`], plus certified
//! lower bounds on them so the search can skip most candidate edges without interpolating.
//!
//! The weights themselves are the policy set's (`cf_edge_cost`, `uf_edge_cost`,
//! `ride_edge_cost`, and in the corrected fidelity the paper's beta test `cf_edge_rejected`).
//! The bounds come from the CF value layers: every interpolated value is a convex combination of
//! grid-vertex values, and a state whose larger axis offset is at least d only uses vertices whose
//! larger |position cut| is at least the largest cut <= d. So, per horizon h and such "ring" j, the
//! least vertex cost of layer h over rings >= j bounds every CF cost of that horizon from below.
//! The bounds are taken over the stored layers, so a policy set that stores shaped values
//! (V plus a non-negative penalty term that `cf_value` subtracts) still gets valid, merely
//! looser, bounds; the tests check them against `cf_edge_cost` itself.

use super::weights::EdgeWeights;
use crate::dynamics::DroneState;
use crate::feed::Vec2;
use crate::params::Fidelity;
use crate::policy::PolicySet;

/// Per-horizon, per-ring lower bounds on the CF edge cost of one policy set (built once).
#[derive(Debug, Clone)]
pub struct HhpBounds {
    /// Distinct |position cut| values, ascending (rings).
    rings: Vec<f64>,
    /// `ring_min[h * rings + j]`: least -V^beta_h over vertices in rings >= j.
    ring_min: Vec<f64>,
    /// Least of `ring_min` over h >= 1 per ring, with the failure penalty (bin 0 off target),
    /// already shaved.
    any_min: Vec<f64>,
    /// The model's success radius (bin 0 is free within it).
    board_radius: f64,
    horizon: usize,
    /// -V^beta_h on the at-rest position slice: `rest[h * nx * ny + iy * nx + ix]`.
    rest: Vec<f64>,
    axes: [crate::grid::Axis; 2],
}

impl HhpBounds {
    /// Scan the CF value layers of `set` (a few milliseconds at full size).
    pub fn new(set: &PolicySet) -> Self {
        let grid = set.grid();
        let (cx, cy) = (grid.axes()[0].cuts(), grid.axes()[1].cuts());
        let mut rings: Vec<f64> = cx.iter().chain(cy).map(|c| c.abs()).collect();
        rings.sort_by(f64::total_cmp);
        rings.dedup();
        let n = grid.num_vertices();
        let ring_of: Vec<usize> = (0..n)
            .map(|v| {
                let m = grid.multi_index(v);
                let r = cx[m[0]].abs().max(cy[m[1]].abs());
                rings.partition_point(|&a| a < r)
            })
            .collect();
        let (k, nr) = (set.horizon(), rings.len());
        let cf = set.raw_values().0;
        let mut ring_min = vec![f64::INFINITY; (k + 1) * nr];
        for h in 0..=k {
            let row = &mut ring_min[h * nr..(h + 1) * nr];
            for (v, &r) in ring_of.iter().enumerate() {
                row[r] = row[r].min(-f64::from(cf[h * n + v]));
            }
            for j in (0..nr.saturating_sub(1)).rev() {
                row[j] = row[j].min(row[j + 1]);
            }
        }
        let phi = set.phi();
        let any_min = (0..nr)
            .map(|j| shave((1..=k).map(|h| ring_min[h * nr + j]).fold(phi, f64::min)))
            .collect();
        let rest = rest_slice(set);
        let axes = [grid.axes()[0].clone(), grid.axes()[1].clone()];
        Self {
            rings,
            ring_min,
            any_min,
            board_radius: set.model().board_radius,
            horizon: k,
            rest,
            axes,
        }
    }

    /// -V^beta_h at rest in a rest-slice cell (the 4-D interpolation at zero velocity).
    fn rest_cost(&self, h: usize, c: &RestCell) -> f64 {
        let nxy = self.axes[0].len() * self.axes[1].len();
        let row = &self.rest[h.min(self.horizon) * nxy..];
        c.idx.iter().zip(c.w).map(|(&i, w)| w * row[i]).sum()
    }

    fn rest_cell(&self, rel: Vec2) -> RestCell {
        let (nx, ny) = (self.axes[0].len(), self.axes[1].len());
        let (ix, fx) = self.axes[0].bracket(rel[0]);
        let (iy, fy) = self.axes[1].bracket(rel[1]);
        let (ix1, iy1) = ((ix + 1).min(nx - 1), (iy + 1).min(ny - 1));
        RestCell {
            idx: [iy * nx + ix, iy * nx + ix1, iy1 * nx + ix, iy1 * nx + ix1],
            w: [
                (1.0 - fx) * (1.0 - fy),
                fx * (1.0 - fy),
                (1.0 - fx) * fy,
                fx * fy,
            ],
        }
    }

    fn ring(&self, axis_dist: f64) -> usize {
        self.rings
            .partition_point(|&a| a <= axis_dist)
            .saturating_sub(1)
    }

    fn at(&self, h: usize, j: usize) -> f64 {
        self.ring_min[h.min(self.horizon) * self.rings.len() + j]
    }
}

/// The four corners of a rest-slice cell and their bilinear weights.
#[derive(Debug, Clone, Copy)]
struct RestCell {
    idx: [usize; 4],
    w: [f64; 4],
}

/// The at-rest slice of the CF layers: vertices whose velocity cuts are both zero.
fn rest_slice(set: &PolicySet) -> Vec<f64> {
    let grid = set.grid();
    let (nx, ny) = (grid.axes()[0].len(), grid.axes()[1].len());
    let n = grid.num_vertices();
    let cf = set.raw_values().0;
    let k = set.horizon();
    let mut out = vec![f64::INFINITY; (k + 1) * nx * ny];
    for v in 0..n {
        let m = grid.multi_index(v);
        let vel = (2..grid.dims()).all(|a| grid.axes()[a].cuts()[m[a]] == 0.0);
        if vel {
            for h in 0..=k {
                out[h * nx * ny + m[1] * nx + m[0]] = -f64::from(cf[h * n + v]);
            }
        }
    }
    out
}

/// Shave a bound so rounding in the exact computation can never put it above the true cost.
fn shave(x: f64) -> f64 {
    x - 1e-9 * x.abs() - 1e-9
}

/// The HHP edge weights of one policy set.
#[derive(Debug, Clone, Copy)]
pub struct HhpWeights<'a> {
    set: &'a PolicySet,
    bounds: &'a HhpBounds,
    /// Drop CF edges that fail the paper's beta test (no effect in the reference fidelity).
    pub beta_test: bool,
}

impl<'a> HhpWeights<'a> {
    /// Weights from `set`; `bounds` must be [`HhpBounds::new`] of the same set.
    pub fn new(set: &'a PolicySet, bounds: &'a HhpBounds) -> Self {
        Self {
            set,
            bounds,
            beta_test: true,
        }
    }

    fn reference(&self) -> bool {
        self.set.params().fidelity == Fidelity::Reference
    }
}

impl EdgeWeights for HhpWeights<'_> {
    fn flight(&self, from: &DroneState, to: Vec2, dt: f64, eta_std: Option<f64>) -> f64 {
        self.set.cf_edge_cost(from, to, dt, eta_std)
    }

    fn to_goal(&self, from: &DroneState, goal: Vec2) -> f64 {
        self.set.uf_edge_cost(from, goal)
    }

    fn ride(&self, dt: f64) -> f64 {
        self.set.ride_edge_cost(dt)
    }

    fn flight_lower_bound(
        &self,
        rest_offset: Option<Vec2>,
        axis_dist: f64,
        dt: f64,
        eta_std: Option<f64>,
    ) -> f64 {
        let p = self.set.params();
        let (b, j, k) = (
            self.bounds,
            self.bounds.ring(axis_dist),
            self.bounds.horizon,
        );
        // At rest the layer values are exact bilinear interpolations of the rest slice;
        // otherwise the ring bounds hold for any velocity.
        let cell = rest_offset.map(|rel| b.rest_cell(rel));
        let layer = |h: usize| {
            cell.as_ref()
                .map_or_else(|| b.at(h, j), |c| b.rest_cost(h, c))
        };
        if self.reference() {
            let h = (dt / p.timestep).round().max(0.0) as usize;
            let extra = self.set.model().step_time_cost() * h.saturating_sub(k) as f64;
            return shave(layer(h) + extra);
        }
        // Corrected: an expectation over D's bins, which lie within 9 sigma of the mean
        // (policy::TimeDist::exact); bin 0 costs the failure penalty off target, and the
        // beyond-horizon mass at least the layer-K cost.
        let sigma = eta_std
            .filter(|s| s.is_finite() && *s >= 0.0)
            .unwrap_or(p.car_time_std)
            / p.timestep;
        let mean = dt / p.timestep;
        let lo = ((mean - 9.0 * sigma).floor().max(0.0) as usize).min(k);
        let hi = ((mean + 9.0 * sigma).ceil().max(0.0) as usize).min(k);
        if hi - lo > 64 {
            return self.flight_lower_bound_any(axis_dist);
        }
        let mut m = (lo.max(1)..=hi.max(1)).map(layer).fold(layer(k), f64::min);
        if lo == 0 {
            let bin0 = if axis_dist > self.set.model().board_radius {
                self.set.phi()
            } else {
                0.0
            };
            m = m.min(bin0);
        }
        shave(m)
    }

    fn flight_lower_bound_any(&self, axis_dist: f64) -> f64 {
        let j = self.bounds.ring(axis_dist);
        if self.reference() {
            // h = round(dt / step) and a feasible edge has dt > ratio d / top speed.
            let (p, b) = (self.set.params(), self.bounds);
            let t_min = p.valid_flight_edge_dist_ratio * axis_dist / p.max_drone_speed;
            let h_min = ((t_min / p.timestep).round() as usize).min(b.horizon);
            return shave(
                (h_min..=b.horizon)
                    .map(|h| b.at(h, j))
                    .fold(f64::INFINITY, f64::min),
            );
        }
        // any_min already folds in the failure penalty of bin 0 off target; on target bin 0
        // is free.
        if axis_dist > self.bounds.board_radius {
            self.bounds.any_min[j]
        } else {
            shave(0.0)
        }
    }

    fn rejected(&self, from: &DroneState, to: Vec2, dt: f64) -> bool {
        self.beta_test && self.set.cf_edge_rejected(from, to, dt)
    }
}

#[cfg(test)]
mod tests;
