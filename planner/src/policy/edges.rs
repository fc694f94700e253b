//! Edge weights, feasibility and heuristic for the global layer (hhp-reference.md 7.3 to 7.5).
//!
//! Flight edges weigh the negative value of the state they encode; ride edges and the
//! heuristic are time only. Each function applies the fidelity differences itself.

use super::{EtaForecast, PolicySet, TimeDist};
use crate::dynamics::DroneState;
use crate::feed::Vec2;
use crate::grid::Corners;
use crate::params::Fidelity;

/// A constrained-flight edge as [`PolicySet::cf_estimate`] sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CfEstimate {
    /// The weighted cost of flying it (success or miss).
    pub flight: f64,
    /// The probability of missing the connection.
    pub miss: f64,
}

impl PolicySet {
    fn reference(&self) -> bool {
        self.params.fidelity == Fidelity::DreamrV02
    }

    /// The state an edge from `from` encodes, relative to `target`: the reference always uses
    /// the state at rest (divergence 13.19), corrected keeps the velocity.
    fn edge_state(&self, from: &DroneState, target: Vec2) -> DroneState {
        let s = if self.reference() {
            DroneState::at_rest(from.pos)
        } else {
            *from
        };
        s.relative_to(target)
    }

    /// V^beta_h at a relative state (h clamped to K).
    pub fn cf_value(&self, rel: &DroneState, h: usize) -> f64 {
        let h = h.min(self.params.horizon);
        self.grid
            .corners(&rel.to_point())
            .dot_f32(self.layer(&self.cf, h))
    }

    /// V^pre_h (the pre-abort solve) at a relative state (h clamped to K).
    pub fn cf_pre_abort_value(&self, rel: &DroneState, h: usize) -> f64 {
        let h = h.min(self.params.horizon);
        self.grid
            .corners(&rel.to_point())
            .dot_f32(self.layer(&self.pre, h))
    }

    /// V_UF at a state relative to the goal.
    pub fn uf_value(&self, rel: &DroneState) -> f64 {
        self.grid.corners(&rel.to_point()).dot_f32(&self.uf)
    }

    /// V of the riding MDP h steps before the alight ETA (h clamped to K): -T h.
    pub fn ride_value(&self, h: usize) -> f64 {
        self.ride.value[h.min(self.params.horizon)]
    }

    /// Cost of a CF edge from `from` (absolute) to the waypoint at `target` with ETA `tau`
    /// seconds after the edge's start; `eta_std` as for [`PolicySet::cf_action`].
    ///
    /// Reference: h = round(tau / dt); -V^beta_h, and beyond K, -V^beta_K + T (h - K)
    /// unweighted. Corrected: the expectation over the exact D of tau: -V^beta_h per bin, the
    /// failure penalty phi in bin 0 unless the state is already boardable, and beyond the
    /// horizon -V^beta_K + (1 - alpha) T for the time past K. This over-estimates successful
    /// flights 2x to 12x (planner/README.md); [`PolicySet::cf_expected_cost`] does not.
    pub fn cf_edge_cost(
        &self,
        from: &DroneState,
        target: Vec2,
        tau: f64,
        eta_std: Option<f64>,
    ) -> f64 {
        // The vertex-major copy holds the same values as the layers; a flight's bins are a
        // few consecutive horizons of each corner, so it reads a cache line per corner
        // instead of one per corner and bin (searches run with the tables mostly out of cache).
        let (values, k1) = (&self.cf_by_vertex, self.params.horizon + 1);
        self.cf_mixture(
            from,
            target,
            tau,
            eta_std,
            |_, corners, h| -corners.dot_f32_column(values, k1, h),
            |_, corners, past_k| {
                let extra = (1.0 - self.alpha) * self.model.time_cost(past_k);
                -corners.dot_f32_column(values, k1, self.params.horizon) + extra
            },
        )
    }

    /// The expected cost of a CF edge from `from` (absolute) to the waypoint at `target` due in
    /// `tau` s, whose car's arrival is forecast by `eta`, a missed connection costing phi on top
    /// of the flight: [`PolicySet::cf_estimate`]'s flight cost plus its miss probability times
    /// phi (the search may price the miss otherwise: `Params::cf_miss_cost`). Accurate where -V
    /// is pessimistic: within 10% of executed successful flights (planner/README.md).
    pub fn cf_expected_cost(
        &self,
        from: &DroneState,
        target: Vec2,
        tau: f64,
        eta: &EtaForecast,
    ) -> f64 {
        let e = self.cf_estimate(from, target, tau, eta);
        e.flight + e.miss * self.phi
    }

    /// A CF edge as the expected cost sees it: the weighted cost of flying it, alpha x the
    /// energy of the shortest path to rest on the waypoint plus (1 - alpha) x the time until
    /// the later of the ETA and the time that path needs (per-axis minimum time), which a miss
    /// costs as well; and the probability of missing the connection
    /// ([`PolicySet::cf_miss_probability`]). The analytic flight cost replaces -V because the
    /// 19-cut grid smears V's phi cliff into the stored values themselves (planner/README.md),
    /// which the online policy keeps using unchanged. Both fidelities (the v0.2 one never
    /// prices edges with it).
    pub fn cf_estimate(
        &self,
        from: &DroneState,
        target: Vec2,
        tau: f64,
        eta: &EtaForecast,
    ) -> CfEstimate {
        let rel = self.edge_state(from, target);
        let need = self.time_to_rest(&rel);
        CfEstimate {
            flight: self.reachable_cost(&rel, tau.max(need)),
            miss: eta.arrival_cdf(need - tau),
        }
    }

    /// The skeleton both CF edge costs share: in the v0.2 fidelity -V^beta at
    /// h = round(tau / dt) (beyond K: -V^beta_K + T (h - K), unweighted); corrected, the
    /// expectation over the exact D of tau with phi in bin 0 unless the state is already
    /// boardable, `bin(rel, corners, h)` for each bin h >= 1 and `beyond(rel, corners, s)` for
    /// the mass past the horizon, `s` the seconds of tau past K.
    fn cf_mixture(
        &self,
        from: &DroneState,
        target: Vec2,
        tau: f64,
        eta_std: Option<f64>,
        bin: impl Fn(&DroneState, &Corners, usize) -> f64,
        beyond: impl Fn(&DroneState, &Corners, f64) -> f64,
    ) -> f64 {
        let rel = self.edge_state(from, target);
        let p = &self.params;
        let k = p.horizon;
        if self.reference() {
            let h = (tau / p.timestep).round().max(0.0) as usize;
            return if h <= k {
                -self.cf_value(&rel, h)
            } else {
                -self.cf_value(&rel, k) + self.model.step_time_cost() * (h - k) as f64
            };
        }
        let sigma = eta_std
            .filter(|s| s.is_finite() && *s >= 0.0)
            .unwrap_or(p.car_time_std);
        let dist = TimeDist::exact(k, tau / p.timestep, sigma / p.timestep);
        let corners = self.grid.corners(&rel.to_point());
        let mut cost = 0.0;
        for &(h, prob) in dist.bins() {
            cost += prob
                * if h == 0 {
                    if self.model.in_success_set(&rel) {
                        0.0
                    } else {
                        self.phi
                    }
                } else {
                    bin(&rel, &corners, h)
                };
        }
        if dist.beyond() > 0.0 {
            let past_k = (tau - k as f64 * p.timestep).max(0.0);
            cost += dist.beyond() * beyond(&rel, &corners, past_k);
        }
        cost
    }

    /// The probability that a CF edge misses its connection: that the car reaches the
    /// waypoint before the drone can be at rest on it (per-axis minimum time from the state
    /// the edge encodes), under the forecast `eta` of the car's arrival relative to its ETA,
    /// `tau` s after the edge starts.
    pub fn cf_miss_probability(
        &self,
        from: &DroneState,
        target: Vec2,
        tau: f64,
        eta: &EtaForecast,
    ) -> f64 {
        let rel = self.edge_state(from, target);
        let need = self.time_to_rest(&rel);
        eta.arrival_cdf(need - tau)
    }

    /// The paper's successor-function test (eq. 9), V < beta worst(h) with h = round(tau / dt)
    /// clamped to 1..=K: the edge is dropped when its value is below beta times the worst
    /// value of horizon h. Always false in the v0.2 fidelity, which has no such test
    /// (divergence 13.7).
    ///
    /// With `cf_edge_cost = "value"`, V is the pre-abort value V^pre of the edge's state. It
    /// cannot change a plan: V^pre < beta worst(h) means a cost above beta (phi + ...), at
    /// least a third of phi (8,900 at alpha 0.5), where no plan A* keeps costs more than the
    /// direct flight (planner/README.md). With `"expected"`, V is the risk-aware
    /// value -((1 - P) c + P phi), c the flight's cost and P the forecast probability of
    /// missing the connection ([`PolicySet::cf_estimate`]), so the test drops edges whose
    /// chance of missing exceeds about beta.
    pub fn cf_edge_rejected(
        &self,
        from: &DroneState,
        target: Vec2,
        tau: f64,
        eta: &EtaForecast,
    ) -> bool {
        if self.reference() {
            return false;
        }
        let p = &self.params;
        let h = ((tau / p.timestep).round().max(1.0) as usize).min(p.horizon);
        let rel = self.edge_state(from, target);
        if !p.expected_cf_edges() {
            return self.cf_pre_abort_value(&rel, h) < self.beta * self.worst[h];
        }
        let e = self.cf_estimate(from, target, tau, eta);
        let risk = (1.0 - e.miss) * e.flight + e.miss * self.phi;
        -risk < self.beta * self.worst[h]
    }

    /// Cost of the UF edge from `from` (absolute) to the goal: -V_UF (reference: plus the
    /// terminal bonus, which the reference adds back).
    pub fn uf_edge_cost(&self, from: &DroneState, goal: Vec2) -> f64 {
        let rel = self.edge_state(from, goal);
        let bonus = if self.reference() {
            self.params.flight_reach_reward
        } else {
            0.0
        };
        -self.uf_value(&rel) + bonus
    }

    /// Cost of riding for `duration` seconds: T duration, weighted by (1 - alpha) when
    /// corrected (paper eq. 5), unweighted in the reference.
    pub fn ride_edge_cost(&self, duration: f64) -> f64 {
        self.time_term(self.model.time_cost(duration.max(0.0)))
    }

    /// The A* heuristic of a vertex `dist` metres from the goal: the riding time at the top car
    /// speed, weighted by (1 - alpha) when corrected (paper eq. 4).
    pub fn heuristic(&self, dist: f64) -> f64 {
        self.time_term(self.model.time_cost(dist / self.params.max_car_speed))
    }

    fn time_term(&self, t: f64) -> f64 {
        if self.params.alpha_scaled_time_terms() {
            (1.0 - self.alpha) * t
        } else {
            t
        }
    }

    /// Whether a CF edge from (`from`, time `from_t`) to a waypoint (`to`, ETA `to_t`) can be
    /// flown in time.
    ///
    /// v0.2: `speed_limit` x dt > ratio x the larger axis offset. Corrected: dt > ratio x the
    /// rest-to-rest minimum time of the per-axis double integrator over the larger axis offset
    /// (accelerate at the limit, cruise at the speed limit, brake).
    pub fn flight_edge_feasible(&self, from: Vec2, from_t: f64, to: Vec2, to_t: f64) -> bool {
        let p = &self.params;
        let dt = to_t - from_t;
        let d = (to[0] - from[0]).abs().max((to[1] - from[1]).abs());
        if self.reference() {
            return p.speed_limit * dt > p.valid_flight_edge_dist_ratio * d;
        }
        dt > p.valid_flight_edge_dist_ratio * min_axis_time(d, p.speed_limit, p.accel_limit)
    }
}

/// Minimum time to move `d` metres from rest to rest with speed limit `v` and acceleration
/// limit `a` (bang-bang, with a cruise phase when long enough).
pub fn min_axis_time(d: f64, v: f64, a: f64) -> f64 {
    if d <= v * v / a {
        2.0 * (d / a).sqrt()
    } else {
        d / v + v / a
    }
}

#[cfg(test)]
mod tests {
    use super::min_axis_time;

    #[test]
    fn min_time_phases() {
        // 100 m at 10 m/s and 1 m/s^2: accelerate 10 s, brake 10 s, exactly no cruise.
        assert!((min_axis_time(100.0, 10.0, 1.0) - 20.0).abs() < 1e-12);
        assert!((min_axis_time(1100.0, 10.0, 1.0) - 120.0).abs() < 1e-12);
        assert!((min_axis_time(25.0, 10.0, 1.0) - 10.0).abs() < 1e-12);
    }
}
