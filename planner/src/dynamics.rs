//! Drone model: the clamped 2-D double integrator with Gaussian acceleration noise, and its energy and time cost.
//!
//! One step of length dt (hhp-reference.md section 2): the commanded acceleration u gets
//! zero-mean Gaussian noise n per axis, the velocity is clamped per axis,
//! v' = clamp(v + (u + n) dt, +-v_max), and the position moves with the effective (clamped)
//! acceleration, p' = p + (v + v')/2 dt, which is exact double-integrator motion.
//!
//! Costs are positive (bad). The energy of a step is λ_d x distance flown plus, when the step
//! counts as a hover, λ_h x dt; the time cost is the time coefficient x dt. The planning cost
//! weights them with alpha, the paper's energy weight: alpha E + (1 - alpha) T (eq. 3).
//!
//! ```
//! use dreamr_planner::dynamics::{DroneModel, DroneState};
//! use dreamr_planner::params::Params;
//! let model = DroneModel::new(&Params::paper());
//! let s = DroneState::at_rest([0.0, 0.0]);
//! // Full acceleration for one 5 s step: 5 m/s after it, 12.5 m flown.
//! let t = model.step_with_noise(&s, [1.0, 0.0], [0.0, 0.0]);
//! assert_eq!(t.vel, [5.0, 0.0]);
//! assert_eq!(t.pos, [12.5, 0.0]);
//! assert_eq!(model.step_energy(&s, &t), 12.5);
//! // The velocity clamp folds into the acceleration: from 8 m/s only 2 m/s are gained.
//! let u = model.step_with_noise(&DroneState { pos: [0.0, 0.0], vel: [8.0, 0.0] }, [1.0, 0.0], [0.0, 0.0]);
//! assert_eq!(u.vel, [10.0, 0.0]);
//! assert_eq!(u.pos, [45.0, 0.0]);
//! ```

use crate::feed::Vec2;
use crate::params::Params;
use rand::Rng;
use rand_distr::StandardNormal;

/// Drone position and velocity (absolute, or relative to a static target: see
/// [`DroneState::relative_to`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct DroneState {
    /// Position, m.
    pub pos: Vec2,
    /// Velocity, m/s.
    pub vel: Vec2,
}

impl DroneState {
    /// The state at rest at `pos`.
    pub fn at_rest(pos: Vec2) -> Self {
        DroneState {
            pos,
            vel: [0.0, 0.0],
        }
    }

    /// The state relative to a static target: position minus the target, velocity unchanged.
    pub fn relative_to(&self, target: Vec2) -> Self {
        DroneState {
            pos: [self.pos[0] - target[0], self.pos[1] - target[1]],
            vel: self.vel,
        }
    }

    /// Speed (Euclidean norm of the velocity), m/s.
    pub fn speed(&self) -> f64 {
        norm(self.vel)
    }

    /// The state as the 4-D grid point (x, y, vx, vy).
    pub fn to_point(&self) -> [f64; 4] {
        [self.pos[0], self.pos[1], self.vel[0], self.vel[1]]
    }
}

/// Euclidean norm of a 2-vector.
pub fn norm(v: Vec2) -> f64 {
    // Plain sqrt: planner magnitudes are far from overflow, and hypot is several times slower
    // in the Monte-Carlo inner loops.
    norm2(v).sqrt()
}

/// Squared Euclidean norm of a 2-vector.
pub fn norm2(v: Vec2) -> f64 {
    v[0] * v[0] + v[1] * v[1]
}

/// Distance between two points.
pub fn distance(a: Vec2, b: Vec2) -> f64 {
    norm([a[0] - b[0], a[1] - b[1]])
}

/// The drone model of one parameter set: dynamics, hover test and step costs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DroneModel {
    /// Step length, s.
    pub dt: f64,
    /// Per-axis velocity clamp, m/s.
    pub speed_limit: f64,
    /// Std dev of the per-axis acceleration noise, m/s^2.
    pub noise_std: f64,
    /// Success (boarding / goal) radius, m.
    pub board_radius: f64,
    /// Success (boarding / goal) speed, m/s.
    pub board_speed: f64,
    hover_displacement: f64,
    hover_speed: f64,
    flight_coefficient: f64,
    hover_coefficient: f64,
    time_coefficient: f64,
    reference_hover: bool,
}

impl DroneModel {
    /// The model of a parameter set.
    pub fn new(p: &Params) -> Self {
        DroneModel {
            dt: p.timestep,
            speed_limit: p.speed_limit,
            noise_std: p.accel_noise_std,
            board_radius: p.board_radius,
            board_speed: p.board_speed,
            hover_displacement: p.hover_displacement,
            hover_speed: p.hover_speed,
            flight_coefficient: p.flight_coefficient,
            hover_coefficient: p.hover_coefficient,
            time_coefficient: p.time_coefficient,
            reference_hover: p.reference_hover_test(),
        }
    }

    /// One step with a given noise sample `noise` (m/s^2 per axis) added to `accel`.
    #[inline]
    pub fn step_with_noise(&self, s: &DroneState, accel: Vec2, noise: Vec2) -> DroneState {
        let mut next = *s;
        for i in 0..2 {
            (next.pos[i], next.vel[i]) = self.step_axis(s.pos[i], s.vel[i], accel[i], noise[i]);
        }
        next
    }

    /// One axis of a step: the axes are independent (the clamp is per axis), so
    /// `step_with_noise` is this on each; returns (position, velocity).
    #[inline]
    pub fn step_axis(&self, pos: f64, vel: f64, accel: f64, noise: f64) -> (f64, f64) {
        let a = accel + noise;
        let v1 = (vel + a * self.dt).clamp(-self.speed_limit, self.speed_limit);
        (pos + 0.5 * (vel + v1) * self.dt, v1)
    }

    /// One noise-free step.
    pub fn step(&self, s: &DroneState, accel: Vec2) -> DroneState {
        self.step_with_noise(s, accel, [0.0, 0.0])
    }

    /// Draws one noise sample (independent per axis).
    pub fn sample_noise(&self, rng: &mut impl Rng) -> Vec2 {
        let nx: f64 = rng.sample(StandardNormal);
        let ny: f64 = rng.sample(StandardNormal);
        [nx * self.noise_std, ny * self.noise_std]
    }

    /// One step with freshly sampled Gaussian noise.
    pub fn step_noisy(&self, s: &DroneState, accel: Vec2, rng: &mut impl Rng) -> DroneState {
        let noise = self.sample_noise(rng);
        self.step_with_noise(s, accel, noise)
    }

    /// Whether the step `from -> to` counts as a hover.
    ///
    /// Reference: displacement below `hover_displacement` and next speed below `hover_speed`.
    /// Corrected (paper, 1[|v| < eps]): the speed stays below `hover_speed` over the whole step
    /// (the speed of a linear velocity path peaks at an end point).
    #[inline]
    pub fn is_hover(&self, from: &DroneState, to: &DroneState) -> bool {
        let h2 = self.hover_speed * self.hover_speed;
        if self.reference_hover {
            distance(from.pos, to.pos) < self.hover_displacement && norm2(to.vel) < h2
        } else {
            norm2(from.vel).max(norm2(to.vel)) < h2
        }
    }

    /// [`DroneModel::step_energy`] from the step's parts: the squared displacement per axis
    /// and the squared speed before and after (the same arithmetic, so the same value).
    #[inline]
    pub fn step_energy_parts(&self, d2: Vec2, from_v2: f64, to_v2: f64) -> f64 {
        let distance = (d2[0] + d2[1]).sqrt();
        let flown = self.flight_coefficient * distance;
        let h2 = self.hover_speed * self.hover_speed;
        let hovers = if self.reference_hover {
            distance < self.hover_displacement && to_v2 < h2
        } else {
            from_v2.max(to_v2) < h2
        };
        match (hovers, self.reference_hover) {
            (false, _) => flown,
            (true, true) => self.hover_coefficient * self.dt,
            (true, false) => flown + self.hover_coefficient * self.dt,
        }
    }

    /// Energy of the step `from -> to`.
    ///
    /// Reference: a hover costs λ_h dt *instead of* the distance term (section 2); corrected
    /// (paper eq. 3): λ_d distance, plus λ_h dt when hovering.
    #[inline]
    pub fn step_energy(&self, from: &DroneState, to: &DroneState) -> f64 {
        let flown = self.flight_coefficient * distance(from.pos, to.pos);
        let hover = self.hover_coefficient * self.dt;
        match (self.is_hover(from, to), self.reference_hover) {
            (false, _) => flown,
            (true, true) => hover,
            (true, false) => flown + hover,
        }
    }

    /// Time cost of one step (time coefficient x dt).
    pub fn step_time_cost(&self) -> f64 {
        self.time_coefficient * self.dt
    }

    /// Time cost of a duration of `seconds`.
    pub fn time_cost(&self, seconds: f64) -> f64 {
        self.time_coefficient * seconds
    }

    /// The planning cost of one step with energy `energy`: alpha E + (1 - alpha) T.
    #[inline]
    pub fn step_cost(&self, alpha: f64, energy: f64) -> f64 {
        weighted_cost(alpha, energy, self.step_time_cost())
    }

    /// Whether a state relative to its target can BOARD (or has reached the goal): within
    /// `board_radius` and slower than `board_speed`.
    #[inline]
    pub fn in_success_set(&self, rel: &DroneState) -> bool {
        norm2(rel.pos) <= self.board_radius * self.board_radius
            && norm2(rel.vel) <= self.board_speed * self.board_speed
    }

    /// An upper bound on the energy of any single step (the largest flight or hover step).
    pub fn max_step_energy(&self) -> f64 {
        let max_flight =
            self.flight_coefficient * std::f64::consts::SQRT_2 * self.speed_limit * self.dt;
        let hover_flight = if self.reference_hover {
            0.0
        } else {
            self.flight_coefficient * self.hover_speed * self.dt
        };
        max_flight.max(self.hover_coefficient * self.dt + hover_flight)
    }
}

/// The paper's weighted cost: alpha x energy + (1 - alpha) x time.
pub fn weighted_cost(alpha: f64, energy: f64, time: f64) -> f64 {
    alpha * energy + (1.0 - alpha) * time
}

/// The control actions: `accel_values` evenly spaced values per axis in
/// [-accel_limit, accel_limit], first axis fastest (index 0 is (-limit, -limit)).
pub fn controls(p: &Params) -> Vec<Vec2> {
    let n = p.accel_values;
    let val = |i: usize| -p.accel_limit + 2.0 * p.accel_limit * i as f64 / (n - 1) as f64;
    (0..n * n).map(|k| [val(k % n), val(k / n)]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Fidelity;
    use approx::assert_relative_eq;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn reference() -> Params {
        Params {
            fidelity: Fidelity::DreamrV02,
            ..Params::paper()
        }
    }

    #[test]
    fn controls_are_the_49_accelerations() {
        let c = controls(&Params::paper());
        assert_eq!(c.len(), 49);
        assert_eq!(c[0], [-1.0, -1.0]);
        assert_eq!(c[24], [0.0, 0.0]);
        assert_eq!(c[48], [1.0, 1.0]);
        assert_relative_eq!(c[1][0], -2.0 / 3.0);
    }

    #[test]
    fn clamp_is_per_axis_and_negative_too() {
        let m = DroneModel::new(&Params::paper());
        let s = DroneState {
            pos: [0.0, 0.0],
            vel: [-9.0, 10.0],
        };
        let t = m.step(&s, [-1.0, 1.0]);
        assert_eq!(t.vel, [-10.0, 10.0]);
        assert_eq!(t.pos, [-47.5, 50.0]);
    }

    #[test]
    fn hover_tests_differ_by_fidelity() {
        let corrected = DroneModel::new(&Params::paper());
        let reference = DroneModel::new(&reference());
        let rest = DroneState::at_rest([0.0, 0.0]);
        let still = DroneState {
            pos: [0.1, 0.0],
            vel: [0.04, 0.0],
        };
        // Reference: 500 replaces the 0.1 m flown; corrected: 500 added to it.
        assert_relative_eq!(reference.step_energy(&rest, &still), 500.0);
        assert_relative_eq!(corrected.step_energy(&rest, &still), 500.1);
        // Leaving at speed is a hover for the reference test only if slow at the end.
        let fast = DroneState {
            pos: [0.0, 0.0],
            vel: [3.0, 0.0],
        };
        let slowed = DroneState {
            pos: [0.2, 0.0],
            vel: [0.0, 0.0],
        };
        assert!(reference.is_hover(&fast, &slowed));
        assert!(!corrected.is_hover(&fast, &slowed));
        assert_relative_eq!(corrected.max_step_energy(), 501.25);
        assert_relative_eq!(reference.max_step_energy(), 500.0);
    }

    #[test]
    fn noise_has_the_configured_spread_and_is_seeded() {
        let m = DroneModel::new(&Params::paper());
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let n = 20_000;
        let samples: Vec<Vec2> = (0..n).map(|_| m.sample_noise(&mut rng)).collect();
        let var = samples.iter().map(|s| s[0] * s[0]).sum::<f64>() / n as f64;
        assert_relative_eq!(var.sqrt(), 0.05, max_relative = 0.03);
        let mut again = ChaCha8Rng::seed_from_u64(1);
        assert_eq!(m.sample_noise(&mut again), samples[0]);
    }

    #[test]
    fn success_set_and_costs() {
        let m = DroneModel::new(&Params::paper());
        assert!(m.in_success_set(&DroneState {
            pos: [20.0, 15.0],
            vel: [2.0, 2.0]
        }));
        assert!(!m.in_success_set(&DroneState {
            pos: [20.0, 16.0],
            vel: [0.0, 0.0]
        }));
        assert!(!m.in_success_set(&DroneState {
            pos: [0.0, 0.0],
            vel: [3.0, 3.0]
        }));
        assert_relative_eq!(m.step_time_cost(), 5.0);
        assert_relative_eq!(m.step_cost(0.25, 100.0), 25.0 + 3.75);
        let abs = DroneState {
            pos: [10.0, 5.0],
            vel: [1.0, 2.0],
        };
        assert_eq!(abs.relative_to([4.0, 1.0]).pos, [6.0, 4.0]);
    }
}
