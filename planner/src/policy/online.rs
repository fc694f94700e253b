//! Online actions: CF (the paper's eq. 7 with ABORT), UF and riding.
//!
//! Q is never stored: as in the reference, Q_h(s, a) is a one-step Monte-Carlo lookahead on the
//! stored V_{h-1}, with `mc_samples` next states per action. The noise samples are drawn once
//! per call and shared by all actions (common random numbers), and each next state's 16
//! interpolation corners are computed once and reused for every horizon bin of D.

use super::{PolicySet, TimeDist};
use crate::dynamics::DroneState;
use crate::feed::Vec2;
use crate::grid::Corners;
use rand::Rng;

/// What the CF macro-action does this step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CfAction {
    /// Apply this acceleration (m/s^2).
    Accelerate(Vec2),
    /// The ETA is due and the drone can board: send BOARD (and replan after it).
    Board,
    /// The ETA is due and the drone cannot board: apply zero acceleration and replan.
    Missed,
    /// Boarding has become unlikely (beta test): apply zero acceleration and replan.
    Abort,
}

/// What the riding macro-action does this step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RideAction {
    /// Stay on the car.
    Stay,
    /// Alight now.
    Alight,
}

/// Per-control lookahead pieces that do not depend on the horizon.
struct Step {
    cost: f64,
    fail: f64,
}

impl PolicySet {
    /// The CF action for the drone (absolute state) flying to `target`, whose ETA is `tau`
    /// seconds away with observed ETA std `eta_std` (see the module doc).
    pub fn cf_action(
        &self,
        drone: &DroneState,
        target: Vec2,
        tau: f64,
        eta_std: Option<f64>,
        rng: &mut impl Rng,
    ) -> CfAction {
        let p = &self.params;
        let rel = drone.relative_to(target);
        if tau < p.timestep {
            return if self.model.in_success_set(&rel) {
                CfAction::Board
            } else {
                CfAction::Missed
            };
        }
        if tau / p.timestep > (p.horizon + 2) as f64 {
            let q = self.out_of_horizon_q(&rel, rng);
            return CfAction::Accelerate(self.controls[argmax(&q)]);
        }
        let dist = TimeDist::new(p, tau, eta_std, rng);
        let q = self.cf_mixture_q(&rel, &dist, rng);
        let best = argmax(&q);
        if best == self.controls.len() {
            CfAction::Abort
        } else {
            CfAction::Accelerate(self.controls[best])
        }
    }

    /// The D-mixture of Q (paper eq. 7) for a relative state: one entry per control, then ABORT.
    /// Bin 0 is left out (at horizon 0 all actions are equal) and zero-probability terms are
    /// skipped (no 0 x -inf).
    pub fn cf_mixture_q(&self, rel: &DroneState, dist: &TimeDist, rng: &mut impl Rng) -> Vec<f64> {
        let bins: Vec<(usize, f64)> = dist.bins().iter().copied().filter(|b| b.0 >= 1).collect();
        let beyond = dist.beyond();
        let mut sums = vec![0.0; bins.len() + 1];
        let mut q = Vec::with_capacity(self.controls.len() + 1);
        let noise = self.noise(rng);
        let inv = 1.0 / noise.len() as f64;
        for &u in &self.controls {
            sums.iter_mut().for_each(|s| *s = 0.0);
            let step = self.sample_control(rel, u, &noise, |c, _| {
                for (s, &(h, _)) in sums.iter_mut().zip(&bins) {
                    if h >= 2 {
                        *s += c.dot_f32(self.layer(&self.cf, h - 1));
                    }
                }
                if beyond > 0.0 {
                    sums[bins.len()] += c.dot_f32(&self.out_of_horizon);
                }
            });
            let mut total = 0.0;
            for (s, &(h, prob)) in sums.iter().zip(&bins) {
                let penalty = if h == 1 {
                    self.penalty(self.phi_beta, step.fail)
                } else {
                    0.0
                };
                total += prob * (-step.cost - penalty + s * inv);
            }
            if beyond > 0.0 {
                total += beyond * (-step.cost + sums[bins.len()] * inv);
            }
            q.push(total);
        }
        q.push(self.abort_mixture(&bins, beyond));
        q
    }

    /// The mixture value of ABORT: its cost at each horizon bin; beyond the horizon it is
    /// impossible in the reference (Q_K̄(ABORT) = -inf) and costs as at K when corrected.
    fn abort_mixture(&self, bins: &[(usize, f64)], beyond: f64) -> f64 {
        let t = (1.0 - self.alpha) * self.model.step_time_cost();
        let mut total: f64 = bins
            .iter()
            .map(|&(h, prob)| -prob * (t + self.abort_penalty(h)))
            .sum();
        if beyond > 0.0 {
            if self.params.fidelity == crate::params::Fidelity::Reference {
                return f64::NEG_INFINITY;
            }
            total -= beyond * (t + self.abort_penalty(self.params.horizon));
        }
        total
    }

    /// Q_K̄ over the controls: the out-of-horizon policy's one-step lookahead on V^nt_K.
    fn out_of_horizon_q(&self, rel: &DroneState, rng: &mut impl Rng) -> Vec<f64> {
        let noise = self.noise(rng);
        let inv = 1.0 / noise.len() as f64;
        self.controls
            .iter()
            .map(|&u| {
                let mut sum = 0.0;
                let step = self.sample_control(rel, u, &noise, |c, _| {
                    sum += c.dot_f32(&self.out_of_horizon)
                });
                -step.cost + sum * inv
            })
            .collect()
    }

    /// The UF acceleration toward `goal` (greedy one-step lookahead on V_UF).
    pub fn uf_action(&self, drone: &DroneState, goal: Vec2, rng: &mut impl Rng) -> Vec2 {
        self.controls[argmax(&self.uf_q(&drone.relative_to(goal), rng))]
    }

    /// Q_UF over the controls. Reference: the terminal bonus is added and terminal next states
    /// keep their interpolated value (its online lookahead); corrected: like the solve, a next
    /// state in the success set contributes 0.
    pub fn uf_q(&self, rel: &DroneState, rng: &mut impl Rng) -> Vec<f64> {
        let reference = self.params.fidelity == crate::params::Fidelity::Reference;
        let bonus = if reference {
            self.params.flight_reach_reward
        } else {
            0.0
        };
        let noise = self.noise(rng);
        let inv = 1.0 / noise.len() as f64;
        self.controls
            .iter()
            .map(|&u| {
                let mut sum = 0.0;
                let step = self.sample_control(rel, u, &noise, |c, failed| {
                    if failed || reference {
                        sum += c.dot_f32(&self.uf);
                    }
                });
                -step.cost + bonus * (1.0 - step.fail) + sum * inv
            })
            .collect()
    }

    /// The riding action, `tau` seconds before the alight waypoint's ETA.
    ///
    /// Corrected (paper): stay until the ETA is due (tau < dt), then alight. Reference: the
    /// argmax of the D-mixture of the riding MDP's Q (HEAD: out of horizon, STAY at -T (K + 1)
    /// against the penalty).
    pub fn ride_action(&self, tau: f64, eta_std: Option<f64>, rng: &mut impl Rng) -> RideAction {
        let p = &self.params;
        if p.fidelity != crate::params::Fidelity::Reference {
            return if tau < p.timestep {
                RideAction::Alight
            } else {
                RideAction::Stay
            };
        }
        let dist = TimeDist::new(p, tau, eta_std, rng);
        let (mut stay, mut off) = (0.0, 0.0);
        for &(h, prob) in dist.bins().iter().filter(|b| b.0 >= 1) {
            stay += prob * self.ride.q_stay[h];
            off += prob * self.ride.q_hopoff[h];
        }
        if dist.beyond() > 0.0 {
            stay += dist.beyond() * (-self.model.step_time_cost() + self.ride.value[p.horizon]);
            off += dist.beyond() * -p.no_hopoff_penalty;
        }
        if off > stay {
            RideAction::Alight
        } else {
            RideAction::Stay
        }
    }

    /// Draws the shared noise samples of one decision.
    fn noise(&self, rng: &mut impl Rng) -> Vec<Vec2> {
        (0..self.params.mc_samples)
            .map(|_| self.model.sample_noise(rng))
            .collect()
    }

    /// Steps `rel` under control `u` with each noise sample, calling `visit(corners, failed)`
    /// per next state; returns the mean weighted step cost and the failure fraction.
    fn sample_control(
        &self,
        rel: &DroneState,
        u: Vec2,
        noise: &[Vec2],
        mut visit: impl FnMut(&Corners, bool),
    ) -> Step {
        let (mut energy, mut fails) = (0.0, 0usize);
        for &n in noise {
            let next = self.model.step_with_noise(rel, u, n);
            energy += self.model.step_energy(rel, &next);
            let failed = !self.model.in_success_set(&next);
            fails += usize::from(failed);
            visit(&self.grid.corners(&next.to_point()), failed);
        }
        let m = noise.len() as f64;
        Step {
            cost: self.model.step_cost(self.alpha, energy / m),
            fail: fails as f64 / m,
        }
    }

    /// phi x failure fraction, with no penalty (not NaN) when nothing fails and phi = inf.
    fn penalty(&self, phi: f64, fail: f64) -> f64 {
        if fail > 0.0 { phi * fail } else { 0.0 }
    }
}

/// Index of the largest value; the first on ties, and 0 when all are -inf (the reference
/// falls back to action 1, its first).
pub(super) fn argmax(q: &[f64]) -> usize {
    let mut best = 0;
    for (i, &v) in q.iter().enumerate().skip(1) {
        if v > q[best] {
            best = i;
        }
    }
    best
}
