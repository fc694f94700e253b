//! Edge weights of the global graph: the trait the search uses, the search settings derived from
//! the parameters, and the nominal (distance and time) weights of the RHC baseline.
//!
//! Costs use the paper's alpha (the energy weight, eq. 3). HHP's value-function weights live in
//! [`super::hhp`].

use crate::dynamics::DroneState;
use crate::feed::Vec2;
use crate::params::Params;
use crate::policy::EtaForecast;

/// How the search prices its three edge kinds.
///
/// `from` is the drone state the edge encodes: the drone's real state for the search source, at
/// rest at the vertex otherwise (alighting leaves the drone at rest).
pub trait EdgeWeights {
    /// A constrained-flight edge from `from` to the waypoint `to`, due in `dt` s (finite), with
    /// the forecast `eta` of when its car reaches it ([`super::Graph::eta_forecast`]: the spread
    /// of its observed ETAs, the paper's sigma, and the errors the feed has shown).
    fn flight(&self, from: &DroneState, to: Vec2, dt: f64, eta: &EtaForecast) -> f64;
    /// The unconstrained-flight edge from `from` to the goal.
    fn to_goal(&self, from: &DroneState, goal: Vec2) -> f64;
    /// `to_goal` from rest at `pos`, or a lower bound on it (the search's heuristic evaluates
    /// it at every waypoint, so an implementation may take a faster path).
    fn to_goal_at_rest(&self, pos: Vec2, goal: Vec2) -> f64 {
        self.to_goal(&DroneState::at_rest(pos), goal)
    }
    /// A ride edge of `dt` seconds.
    fn ride(&self, dt: f64) -> f64;
    /// A cheap lower bound on `flight` with `dt` s and `eta_std` as for `flight`, over all
    /// states whose larger axis offset to the target is at least `axis_dist`; `rest_offset` is
    /// the offset (from minus target) when the state is at rest. It lets the search skip edges
    /// that cannot improve anything; zero is always valid.
    fn flight_lower_bound(
        &self,
        _rest_offset: Option<Vec2>,
        _axis_dist: f64,
        _dt: f64,
        _eta_std: Option<f64>,
    ) -> f64 {
        0.0
    }
    /// A lower bound on `flight` for any `dt` and `eta_std` (see `flight_lower_bound`); lets the
    /// search skip a whole car. It must not decrease as `axis_dist` grows (the search bounds
    /// all of a car's waypoints by its value at the car's box). Zero is always valid.
    fn flight_lower_bound_any(&self, _axis_dist: f64) -> f64 {
        0.0
    }
    /// Whether the successor function drops this constrained-flight edge outright (the paper's
    /// beta test); never by default. Arguments as for `flight`.
    fn rejected(&self, _from: &DroneState, _to: Vec2, _dt: f64, _eta: &EtaForecast) -> bool {
        false
    }
    /// Steps `(d, b)` of a lower bound on `flight` by distance: every flight whose larger
    /// axis offset is at least `d` costs at least `b`; ascending in both. The search's
    /// heuristic bands distances there. Empty (the default): it bands doubling distances
    /// and takes `flight_lower_bound_any` there.
    fn flight_bound_steps(&self) -> &[(f64, f64)] {
        &[]
    }
}

impl<W: EdgeWeights + ?Sized> EdgeWeights for &W {
    fn flight(&self, from: &DroneState, to: Vec2, dt: f64, eta: &EtaForecast) -> f64 {
        (**self).flight(from, to, dt, eta)
    }
    fn to_goal(&self, from: &DroneState, goal: Vec2) -> f64 {
        (**self).to_goal(from, goal)
    }
    fn to_goal_at_rest(&self, pos: Vec2, goal: Vec2) -> f64 {
        (**self).to_goal_at_rest(pos, goal)
    }
    fn ride(&self, dt: f64) -> f64 {
        (**self).ride(dt)
    }
    fn flight_lower_bound(
        &self,
        rest_offset: Option<Vec2>,
        axis_dist: f64,
        dt: f64,
        eta_std: Option<f64>,
    ) -> f64 {
        (**self).flight_lower_bound(rest_offset, axis_dist, dt, eta_std)
    }
    fn flight_lower_bound_any(&self, axis_dist: f64) -> f64 {
        (**self).flight_lower_bound_any(axis_dist)
    }
    fn rejected(&self, from: &DroneState, to: Vec2, dt: f64, eta: &EtaForecast) -> bool {
        (**self).rejected(from, to, dt, eta)
    }
    fn flight_bound_steps(&self) -> &[(f64, f64)] {
        (**self).flight_bound_steps()
    }
}

/// The temporal feasibility test of a constrained-flight edge (section 7.3, step 5); the same
/// formulas as [`crate::policy::PolicySet::flight_edge_feasible`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Feasibility {
    /// v0.2 (the `dreamrhhp-v0.2` fidelity): `speed * dt > ratio * max(|dx|, |dy|)`, which
    /// suits the per-axis velocity box.
    PerAxis {
        /// Per-axis speed limit, m/s.
        speed: f64,
    },
    /// HEAD (a8c97a7): `speed * dt > ratio * |d|` with the top drone speed; admits some
    /// axis-aligned edges the velocity box cannot fly (bug 14.7). No fidelity uses it.
    Euclidean {
        /// Top drone speed, m/s.
        speed: f64,
    },
    /// Corrected: `dt > ratio * T(max(|dx|, |dy|))`, T the rest-to-rest minimum time of one
    /// axis (accelerate, cruise, brake).
    MinTime {
        /// Per-axis speed limit, m/s.
        speed: f64,
        /// Per-axis acceleration limit, m/s^2.
        accel: f64,
    },
}

/// Rest-to-rest minimum time over `d` metres with speed limit `v` and acceleration limit `a`.
pub fn min_axis_time(d: f64, v: f64, a: f64) -> f64 {
    if d <= v * v / a {
        2.0 * (d / a).sqrt()
    } else {
        d / v + v / a
    }
}

/// Settings of the successor function and heuristic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchConfig {
    /// The flight-edge feasibility filter.
    pub feasibility: Feasibility,
    /// Slack factor of the filter (1.1).
    pub ratio: f64,
    /// Heuristic cost per metre to the goal: time coefficient / max car speed, times (1 - alpha)
    /// when time terms are alpha-scaled.
    pub heuristic_per_metre: f64,
    /// Raise the heuristic to the relaxed cost-to-go of `global/relaxed.rs` (same plans' costs,
    /// far fewer expansions); off, the search uses the time-only heuristic above.
    pub relaxed_heuristic: bool,
    /// The ETA std of a waypoint observed fewer than twice, s (`car_time_std`).
    pub default_eta_std: f64,
}

impl SearchConfig {
    /// The settings of a parameter set and energy weight `alpha` (paper convention).
    pub fn new(p: &Params, alpha: f64) -> Self {
        let feasibility = if p.per_axis_speed_feasibility() {
            Feasibility::PerAxis {
                speed: p.speed_limit,
            }
        } else {
            Feasibility::MinTime {
                speed: p.speed_limit,
                accel: p.accel_limit,
            }
        };
        Self {
            feasibility,
            ratio: p.valid_flight_edge_dist_ratio,
            heuristic_per_metre: time_scale(p, alpha) * p.time_coefficient / p.max_car_speed,
            relaxed_heuristic: true,
            default_eta_std: p.car_time_std,
        }
    }

    /// A lower bound on the `dt` a flight over larger axis offset `axis_dist` needs to pass the
    /// filter (the filter is monotone in the offsets; shaved so that rounding never makes it
    /// exceed the filter's own threshold).
    pub fn min_flight_time(&self, axis_dist: f64) -> f64 {
        let d = axis_dist.max(0.0);
        let t = match self.feasibility {
            Feasibility::PerAxis { speed } | Feasibility::Euclidean { speed } => d / speed,
            Feasibility::MinTime { speed, accel } => min_axis_time(d, speed, accel),
        };
        (self.ratio * t * (1.0 - 1e-9)).max(0.0)
    }

    /// Whether a flight from `from` can reach `to` within `dt` seconds.
    #[inline]
    pub fn feasible(&self, from: Vec2, to: Vec2, dt: f64) -> bool {
        self.feasible_offsets((to[0] - from[0]).abs(), (to[1] - from[1]).abs(), dt)
    }

    /// The filter on axis offsets, written without square roots or divisions (it runs for
    /// every candidate; the ratio, speed and acceleration are positive, so multiplying the
    /// inequalities through by them keeps them).
    #[inline]
    fn feasible_offsets(&self, dx: f64, dy: f64, dt: f64) -> bool {
        if dt <= 0.0 {
            return false;
        }
        let r = self.ratio;
        match self.feasibility {
            Feasibility::PerAxis { speed } => speed * dt > r * greater(dx, dy),
            Feasibility::Euclidean { speed } => (speed * dt).powi(2) > r * r * (dx * dx + dy * dy),
            Feasibility::MinTime { speed, accel } => {
                let d = greater(dx, dy);
                if d * accel <= speed * speed {
                    // dt / r > 2 sqrt(d / a)
                    dt * dt * accel > 4.0 * d * r * r
                } else {
                    // dt / r > d / v + v / a
                    dt * speed * accel > r * (d * accel + speed * speed)
                }
            }
        }
    }

    /// Whether any point of the box `lo..hi` might be reachable from `from` in `dt` seconds
    /// (the filter is monotone in the offsets, so the box's nearest point decides).
    #[cfg(test)]
    pub(crate) fn box_feasible(&self, from: Vec2, lo: Vec2, hi: Vec2, dt: f64) -> bool {
        let gap = |i: usize| greater(greater(lo[i] - from[i], from[i] - hi[i]), 0.0);
        // Shrink the gaps a hair so rounding can never prune a feasible waypoint.
        self.feasible_offsets(gap(0) * (1.0 - 1e-9), gap(1) * (1.0 - 1e-9), dt)
    }

    /// The larger axis gap between a point and a box (0 inside).
    #[inline]
    pub(crate) fn axis_gap(from: Vec2, lo: Vec2, hi: Vec2) -> f64 {
        let gap = |i: usize| greater(greater(lo[i] - from[i], from[i] - hi[i]), 0.0);
        greater(gap(0), gap(1))
    }
}

/// The lesser of two values, one comparison: `f64::min` also handles NaN, which costs several
/// instructions in the search's hot loops (a NaN `b` is ignored, as `f64::min` does; only
/// a NaN `a` differs, and no coordinate, time or cost here is NaN).
#[inline]
pub(crate) fn lesser(a: f64, b: f64) -> f64 {
    if b < a { b } else { a }
}

/// The greater of two values, one comparison (a NaN `b` is ignored, like `f64::max` does).
#[inline]
pub(crate) fn greater(a: f64, b: f64) -> f64 {
    if b > a { b } else { a }
}

/// The factor on time terms outside the MDPs (ride edges, heuristic): 1 - alpha when corrected
/// (the paper's eq. 4-5), 1 in the reference code (hhp-reference.md section 13, items 2-3).
pub fn time_scale(p: &Params, alpha: f64) -> f64 {
    if p.alpha_scaled_time_terms() {
        1.0 - alpha
    } else {
        1.0
    }
}

/// The RHC baseline's nominal weights: alpha x flight distance energy + (1 - alpha) x time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NominalWeights {
    /// Energy weight (paper convention).
    pub alpha: f64,
    /// Energy per metre flown.
    pub flight_coefficient: f64,
    /// Cost per second.
    pub time_coefficient: f64,
    /// Top drone speed (m/s), for the goal edge's time estimate.
    pub max_drone_speed: f64,
    /// Factor on ride-edge time.
    pub ride_scale: f64,
}

impl NominalWeights {
    /// The nominal weights of a parameter set.
    pub fn new(p: &Params, alpha: f64) -> Self {
        Self {
            alpha,
            flight_coefficient: p.flight_coefficient,
            time_coefficient: p.time_coefficient,
            max_drone_speed: p.max_drone_speed,
            ride_scale: time_scale(p, alpha),
        }
    }
}

impl EdgeWeights for NominalWeights {
    fn flight(&self, from: &DroneState, to: Vec2, dt: f64, _eta: &EtaForecast) -> f64 {
        let d = (to[0] - from.pos[0]).hypot(to[1] - from.pos[1]);
        self.alpha * self.flight_coefficient * d + (1.0 - self.alpha) * self.time_coefficient * dt
    }

    fn to_goal(&self, from: &DroneState, goal: Vec2) -> f64 {
        let d = (goal[0] - from.pos[0]).hypot(goal[1] - from.pos[1]);
        let t = 1.25 * d / self.max_drone_speed;
        self.alpha * self.flight_coefficient * d + (1.0 - self.alpha) * self.time_coefficient * t
    }

    fn ride(&self, dt: f64) -> f64 {
        self.ride_scale * self.time_coefficient * dt.max(0.0)
    }

    fn flight_lower_bound(
        &self,
        _rest_offset: Option<Vec2>,
        axis_dist: f64,
        dt: f64,
        _eta_std: Option<f64>,
    ) -> f64 {
        // The Euclidean distance is at least the larger axis offset.
        self.alpha * self.flight_coefficient * axis_dist
            + (1.0 - self.alpha) * self.time_coefficient * dt
    }

    fn flight_lower_bound_any(&self, axis_dist: f64) -> f64 {
        self.alpha * self.flight_coefficient * axis_dist
    }
}
