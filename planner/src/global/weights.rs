//! Edge weights of the global graph: the trait the search uses, the search settings derived from
//! the parameters, and the nominal (distance and time) weights of the RHC baseline.
//!
//! Costs use the paper's alpha (the energy weight, eq. 3). HHP's value-function weights live in
//! [`super::hhp`].

use crate::feed::Vec2;
use crate::params::Params;

/// How the search prices its three edge kinds.
pub trait EdgeWeights {
    /// A constrained-flight edge: from rest at `from` to the waypoint `to`, due in `dt` s (finite).
    fn flight(&self, from: Vec2, to: Vec2, dt: f64) -> f64;
    /// The unconstrained-flight edge from rest at `from` to the goal.
    fn to_goal(&self, from: Vec2, goal: Vec2) -> f64;
    /// A ride edge of `dt` seconds.
    fn ride(&self, dt: f64) -> f64;
    /// A cheap lower bound on `flight(from, to, dt)` for any `from`, `to` with `dt` s available,
    /// used to skip edges that cannot improve a vertex. Zero is always valid.
    fn flight_lower_bound(&self, _dt: f64) -> f64 {
        0.0
    }
}

impl<W: EdgeWeights + ?Sized> EdgeWeights for &W {
    fn flight(&self, from: Vec2, to: Vec2, dt: f64) -> f64 {
        (**self).flight(from, to, dt)
    }
    fn to_goal(&self, from: Vec2, goal: Vec2) -> f64 {
        (**self).to_goal(from, goal)
    }
    fn ride(&self, dt: f64) -> f64 {
        (**self).ride(dt)
    }
    fn flight_lower_bound(&self, dt: f64) -> f64 {
        (**self).flight_lower_bound(dt)
    }
}

/// The temporal feasibility test of a constrained-flight edge (section 7.3, step 5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Feasibility {
    /// v0.2: `speed * dt > ratio * max(|dx|, |dy|)`, which suits the per-axis velocity box.
    PerAxis {
        /// Per-axis speed limit, m/s.
        speed: f64,
    },
    /// HEAD: `speed * dt > ratio * |d|` (admits some axis-aligned edges the box cannot fly).
    Euclidean {
        /// Top drone speed, m/s.
        speed: f64,
    },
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
}

impl SearchConfig {
    /// The settings of a parameter set and energy weight `alpha` (paper convention).
    pub fn new(p: &Params, alpha: f64) -> Self {
        let feasibility = if p.euclidean_feasibility() {
            Feasibility::Euclidean {
                speed: p.max_drone_speed,
            }
        } else {
            Feasibility::PerAxis {
                speed: p.speed_limit,
            }
        };
        Self {
            feasibility,
            ratio: p.valid_flight_edge_dist_ratio,
            heuristic_per_metre: time_scale(p, alpha) * p.time_coefficient / p.max_car_speed,
        }
    }

    /// Whether a flight from `from` can reach `to` within `dt` seconds.
    #[inline]
    pub fn feasible(&self, from: Vec2, to: Vec2, dt: f64) -> bool {
        let (dx, dy) = ((to[0] - from[0]).abs(), (to[1] - from[1]).abs());
        match self.feasibility {
            Feasibility::PerAxis { speed } => speed * dt > self.ratio * dx.max(dy),
            Feasibility::Euclidean { speed } => speed * dt > self.ratio * dx.hypot(dy),
        }
    }

    /// The distance measure of the filter between a point and a box (for pruning whole cars).
    pub(crate) fn box_feasible(&self, from: Vec2, lo: Vec2, hi: Vec2, dt: f64) -> bool {
        let gap = |i: usize| (lo[i] - from[i]).max(from[i] - hi[i]).max(0.0);
        let (gx, gy) = (gap(0), gap(1));
        match self.feasibility {
            Feasibility::PerAxis { speed } => speed * dt > self.ratio * gx.max(gy),
            Feasibility::Euclidean { speed } => speed * dt > self.ratio * gx.hypot(gy),
        }
    }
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
    fn flight(&self, from: Vec2, to: Vec2, dt: f64) -> f64 {
        let d = (to[0] - from[0]).hypot(to[1] - from[1]);
        self.alpha * self.flight_coefficient * d + (1.0 - self.alpha) * self.time_coefficient * dt
    }

    fn to_goal(&self, from: Vec2, goal: Vec2) -> f64 {
        let d = (goal[0] - from[0]).hypot(goal[1] - from[1]);
        let t = 1.25 * d / self.max_drone_speed;
        self.alpha * self.flight_coefficient * d + (1.0 - self.alpha) * self.time_coefficient * t
    }

    fn ride(&self, dt: f64) -> f64 {
        self.ride_scale * self.time_coefficient * dt.max(0.0)
    }

    fn flight_lower_bound(&self, dt: f64) -> f64 {
        (1.0 - self.alpha) * self.time_coefficient * dt
    }
}
