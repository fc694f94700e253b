//! Online actions: CF (the paper's eq. 7 with ABORT), UF and riding.
//!
//! Q is never stored: as in the reference, Q_h(s, a) is a one-step Monte-Carlo lookahead on the
//! stored V_{h-1}, with `mc_samples` next states per action. The noise samples are drawn once
//! per call and shared by all actions (common random numbers), and each next state's 16
//! interpolation corners are computed once and reused for every horizon bin of D.

use super::{PolicySet, TimeDist};
use crate::dynamics::{DroneState, norm2};
use crate::feed::Vec2;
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
    ///
    /// The value part is linear in V, so sum_h D_h mean_m V_{h-1}(s'_m) is the mean of one
    /// mixed value function M = sum_h D_h V_{h-1} (+ D_beyond V^nt_K), evaluated lazily at the
    /// corner vertices the samples touch; the cost and failure terms are per action.
    pub fn cf_mixture_q(&self, rel: &DroneState, dist: &TimeDist, rng: &mut impl Rng) -> Vec<f64> {
        let bins: Vec<(usize, f64)> = dist.bins().iter().copied().filter(|b| b.0 >= 1).collect();
        let beyond = dist.beyond();
        let in_horizon: f64 = bins.iter().map(|b| b.1).sum();
        let first = bins.iter().find(|b| b.0 == 1).map_or(0.0, |b| b.1);
        let (first_layer, weights) = layer_weights(&bins);
        let k1 = self.params.horizon + 1;
        let mixed = |v: usize| {
            let base = v * k1 + first_layer;
            let layers = &self.cf_by_vertex[base..base + weights.len()];
            let m: f64 = layers
                .iter()
                .zip(&weights)
                .map(|(&x, &w)| w * f64::from(x))
                .sum();
            if beyond > 0.0 {
                m + beyond * f64::from(self.out_of_horizon[v])
            } else {
                m
            }
        };
        let noise = self.noise(rng);
        let mut q: Vec<f64> = self
            .lookahead(rel, &noise, mixed, false)
            .into_iter()
            .map(|(step, value)| {
                let penalty = if first > 0.0 {
                    first * self.penalty(self.phi_beta, step.fail)
                } else {
                    0.0
                };
                -(in_horizon + beyond) * step.cost - penalty + value
            })
            .collect();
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
            if self.params.fidelity == crate::params::Fidelity::DreamrV02 {
                return f64::NEG_INFINITY;
            }
            total -= beyond * (t + self.abort_penalty(self.params.horizon));
        }
        total
    }

    /// Q_K̄ over the controls: the out-of-horizon policy's one-step lookahead on V^nt_K.
    fn out_of_horizon_q(&self, rel: &DroneState, rng: &mut impl Rng) -> Vec<f64> {
        let noise = self.noise(rng);
        let values = |v: usize| f64::from(self.out_of_horizon[v]);
        self.lookahead(rel, &noise, values, false)
            .into_iter()
            .map(|(step, value)| -step.cost + value)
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
        let reference = self.params.fidelity == crate::params::Fidelity::DreamrV02;
        let bonus = if reference {
            self.params.flight_reach_reward
        } else {
            0.0
        };
        let noise = self.noise(rng);
        let values = |v: usize| f64::from(self.uf[v]);
        self.lookahead(rel, &noise, values, !reference)
            .into_iter()
            .map(|(step, value)| -step.cost + bonus * (1.0 - step.fail) + value)
            .collect()
    }

    /// The riding action, `tau` seconds before the alight waypoint's ETA.
    ///
    /// Corrected (paper): stay until the ETA is due (tau < dt), then alight. v0.2: the argmax
    /// of the D-mixture of the riding MDP's Q, whose out-of-horizon values come from a
    /// terminal-cost-free solve, Q(STAY) = -2T and Q(HOPOFF) = -T (hhp-reference.md section 6):
    /// a ride whose alight ETA is all beyond the horizon hops off at once.
    pub fn ride_action(&self, tau: f64, eta_std: Option<f64>, rng: &mut impl Rng) -> RideAction {
        let p = &self.params;
        if !p.riding_mdp() {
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
            let t = self.model.step_time_cost();
            stay += dist.beyond() * -2.0 * t;
            off += dist.beyond() * -t;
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

    /// For every control: steps `rel` with each noise sample and returns the mean weighted
    /// step cost, the failure fraction and the mean interpolated `value` of the next states
    /// (next states in the success set count 0 when `drop_arrived`).
    ///
    /// All next states of one decision lie in a small box of grid cells, computed exactly
    /// from the control and noise extremes; `value` is evaluated once per box vertex into a
    /// dense local array, and each sample then interpolates from it with a fixed 16-corner
    /// loop. The axes step independently and the controls are a grid of per-axis values, so
    /// each axis' half of a next state (its cells, squares) is computed once per axis value
    /// and sample, not once per control: a seventh of the work for the paper's 7 x 7.
    fn lookahead(
        &self,
        rel: &DroneState,
        noise: &[Vec2],
        value: impl Fn(usize) -> f64,
        drop_arrived: bool,
    ) -> Vec<(Step, f64)> {
        let local = LocalBox::new(self, rel, noise);
        let values = local.fill(self, value);
        let Some(axes) = ControlAxes::of(&self.controls) else {
            return self.lookahead_each(rel, noise, &local, &values, drop_arrived);
        };
        let m = noise.len() as f64;
        let half = |i: usize| -> Vec<AxisStep> {
            axes.values[i]
                .iter()
                .flat_map(|&u| noise.iter().map(move |n| (u, n[i])))
                .map(|(u, n)| local.axis_step(self, rel, i, u, n))
                .collect()
        };
        let (xs, ys) = (half(0), half(1));
        let from_v2 = norm2(rel.vel);
        let (r2, s2) = (
            self.model.board_radius * self.model.board_radius,
            self.model.board_speed * self.model.board_speed,
        );
        let k = noise.len();
        (0..self.controls.len())
            .map(|c| {
                let (ax, ay) = (c % axes.n, c / axes.n);
                let (mut energy, mut fails, mut sum) = (0.0, 0usize, 0.0);
                for (x, y) in xs[ax * k..(ax + 1) * k]
                    .iter()
                    .zip(&ys[ay * k..(ay + 1) * k])
                {
                    energy += self
                        .model
                        .step_energy_parts([x.d2, y.d2], from_v2, x.v2 + y.v2);
                    // `in_success_set` of the next state, from its squares.
                    let failed = !(x.p2 + y.p2 <= r2 && x.v2 + y.v2 <= s2);
                    fails += usize::from(failed);
                    if failed || !drop_arrived {
                        sum += local.interpolate_at(&values, x.at + y.at, [x.fp, y.fp, x.fv, y.fv]);
                    }
                }
                let step = Step {
                    cost: self.model.step_cost(self.alpha, energy / m),
                    fail: fails as f64 / m,
                };
                (step, sum / m)
            })
            .collect()
    }

    /// `lookahead` one control and sample at a time, for a control set that is not a grid.
    fn lookahead_each(
        &self,
        rel: &DroneState,
        noise: &[Vec2],
        local: &LocalBox,
        values: &[f64],
        drop_arrived: bool,
    ) -> Vec<(Step, f64)> {
        let m = noise.len() as f64;
        self.controls
            .iter()
            .map(|&u| {
                let (mut energy, mut fails, mut sum) = (0.0, 0usize, 0.0);
                for &n in noise {
                    let next = self.model.step_with_noise(rel, u, n);
                    energy += self.model.step_energy(rel, &next);
                    let failed = !self.model.in_success_set(&next);
                    fails += usize::from(failed);
                    if failed || !drop_arrived {
                        sum += local.interpolate(self, values, &next.to_point());
                    }
                }
                let step = Step {
                    cost: self.model.step_cost(self.alpha, energy / m),
                    fail: fails as f64 / m,
                };
                (step, sum / m)
            })
            .collect()
    }

    /// phi x failure fraction, with no penalty (not NaN) when nothing fails and phi = inf.
    fn penalty(&self, phi: f64, fail: f64) -> f64 {
        if fail > 0.0 { phi * fail } else { 0.0 }
    }
}

/// The layers (from h - 1 of the first bin h >= 2) and weights of the bins h >= 2.
fn layer_weights(bins: &[(usize, f64)]) -> (usize, Vec<f64>) {
    let later: Vec<(usize, f64)> = bins.iter().copied().filter(|b| b.0 >= 2).collect();
    let (Some(lo), Some(hi)) = (later.first(), later.last()) else {
        return (0, Vec::new());
    };
    let first = lo.0 - 1;
    let mut weights = vec![0.0; hi.0 - lo.0 + 1];
    for (h, p) in later {
        weights[h - 1 - first] += p;
    }
    (first, weights)
}

/// The controls as a grid of per-axis values: control `c` is
/// `[values[0][c % n], values[1][c / n]]` (`dynamics::controls`).
struct ControlAxes {
    n: usize,
    values: [Vec<f64>; 2],
}

impl ControlAxes {
    /// `None` unless the controls are exactly such a grid.
    fn of(controls: &[Vec2]) -> Option<Self> {
        let n = (1..=controls.len()).find(|n| n * n >= controls.len())?;
        if n * n != controls.len() {
            return None;
        }
        let values = [
            (0..n).map(|a| controls[a][0]).collect::<Vec<_>>(),
            (0..n).map(|a| controls[a * n][1]).collect::<Vec<_>>(),
        ];
        let grid = controls.iter().enumerate().all(|(c, u)| {
            u[0].to_bits() == values[0][c % n].to_bits()
                && u[1].to_bits() == values[1][c / n].to_bits()
        });
        grid.then_some(Self { n, values })
    }
}

/// One axis' half of a next state: its offset in the local box (position and velocity cells),
/// the fractions within those cells, and the squares of its displacement, position and
/// velocity.
#[derive(Debug, Clone, Copy)]
struct AxisStep {
    at: usize,
    fp: f64,
    fv: f64,
    d2: f64,
    p2: f64,
    v2: f64,
}

/// The index box of grid cells that every next state of one decision falls in.
struct LocalBox {
    lo: [usize; 4],
    len: [usize; 4],
    stride: [usize; 4],
}

impl LocalBox {
    fn new(set: &PolicySet, rel: &DroneState, noise: &[Vec2]) -> Self {
        let (mut lo, mut len) = ([0; 4], [1; 4]);
        for i in 0..2 {
            let u_lo = set
                .controls
                .iter()
                .map(|c| c[i])
                .fold(f64::INFINITY, f64::min);
            let u_hi = set
                .controls
                .iter()
                .map(|c| c[i])
                .fold(f64::NEG_INFINITY, f64::max);
            let n_lo = noise.iter().map(|n| n[i]).fold(f64::INFINITY, f64::min);
            let n_hi = noise.iter().map(|n| n[i]).fold(f64::NEG_INFINITY, f64::max);
            // The step is monotone in the acceleration, so the extremes bound every sample.
            let mut ends = [[0.0; 4]; 2];
            for (e, a) in [[u_lo, n_lo], [u_hi, n_hi]].iter().enumerate() {
                let mut s = *rel;
                s.vel[i] = rel.vel[i];
                let mut acc = [0.0, 0.0];
                acc[i] = a[0];
                let mut nz = [0.0, 0.0];
                nz[i] = a[1];
                let next = set.model.step_with_noise(&s, acc, nz);
                ends[e] = next.to_point();
            }
            for d in [i, i + 2] {
                let axis = &set.grid.axes()[d];
                let a = axis.cell(ends[0][d]).0;
                let b = (axis.cell(ends[1][d]).0 + 1).min(axis.len() - 1);
                lo[d] = a;
                len[d] = b - a + 1;
            }
        }
        let stride = [1, len[0], len[0] * len[1], len[0] * len[1] * len[2]];
        LocalBox { lo, len, stride }
    }

    /// `value` at every box vertex, in local order.
    fn fill(&self, set: &PolicySet, value: impl Fn(usize) -> f64) -> Vec<f64> {
        let g = [1, set.grid.axes()[0].len(), 0, 0];
        let g = [
            g[0],
            g[1],
            g[1] * set.grid.axes()[1].len(),
            g[1] * set.grid.axes()[1].len() * set.grid.axes()[2].len(),
        ];
        let mut out = Vec::with_capacity(self.len.iter().product());
        for c in 0..self.len[3] {
            for b in 0..self.len[2] {
                for a in 0..self.len[1] {
                    let base =
                        (self.lo[1] + a) * g[1] + (self.lo[2] + b) * g[2] + (self.lo[3] + c) * g[3];
                    out.extend((0..self.len[0]).map(|x| value(base + self.lo[0] + x)));
                }
            }
        }
        out
    }

    /// Axis `i`'s half of the next state from `rel` under acceleration `u` and noise `n`.
    #[inline]
    fn axis_step(&self, set: &PolicySet, rel: &DroneState, i: usize, u: f64, n: f64) -> AxisStep {
        let (p, v) = set.model.step_axis(rel.pos[i], rel.vel[i], u, n);
        let (lp, fp) = set.grid.axes()[i].cell(p);
        let (lv, fv) = set.grid.axes()[i + 2].cell(v);
        // The box holds every cell (see new), so both are inside it.
        let at = (lp - self.lo[i]) * self.stride[i] + (lv - self.lo[i + 2]) * self.stride[i + 2];
        let d = rel.pos[i] - p;
        AxisStep {
            at,
            fp,
            fv,
            d2: d * d,
            p2: p * p,
            v2: v * v,
        }
    }

    /// Multilinear interpolation of the local values at a point inside the box.
    #[inline]
    fn interpolate(&self, set: &PolicySet, values: &[f64], x: &[f64; 4]) -> f64 {
        let mut base = 0;
        let mut f = [0.0; 4];
        for d in 0..4 {
            let (l, frac) = set.grid.axes()[d].cell(x[d]);
            // The box holds every cell (see new), so l is inside it.
            base += (l - self.lo[d]) * self.stride[d];
            f[d] = frac;
        }
        self.interpolate_at(values, base, f)
    }

    /// Multilinear interpolation of the local values in the cell at local offset `base`
    /// with fractions `f` along (x, y, vx, vy).
    #[inline]
    fn interpolate_at(&self, values: &[f64], base: usize, f: [f64; 4]) -> f64 {
        let step: [usize; 4] =
            std::array::from_fn(|d| if self.len[d] > 1 { self.stride[d] } else { 0 });
        let lerp = |a: f64, b: f64, t: f64| a + (b - a) * t;
        let mut acc = [0.0; 8];
        for (k, slot) in acc.iter_mut().enumerate() {
            let i = base + (k & 1) * step[1] + ((k >> 1) & 1) * step[2] + (k >> 2) * step[3];
            *slot = lerp(values[i], values[i + step[0]], f[0]);
        }
        let y: [f64; 4] = std::array::from_fn(|k| lerp(acc[2 * k], acc[2 * k + 1], f[1]));
        lerp(lerp(y[0], y[1], f[2]), lerp(y[2], y[3], f[2]), f[3])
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Params;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn local_box_interpolation_matches_the_grid() {
        let p = Params {
            xy_points: 7,
            vel_points: 5,
            horizon: 3,
            ..Params::small_test()
        };
        let set = PolicySet::build(&p, 0.5, 0.75, &|_| {}).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let values: Vec<f64> = (0..set.n).map(|v| ((v * 7919) % 1000) as f64).collect();
        for k in 0..200 {
            let f = k as f64 / 200.0;
            let rel = DroneState {
                pos: [-6000.0 + 12000.0 * f, 300.0 - 40.0 * f],
                vel: [-11.0 + 22.0 * f, 0.3],
            };
            let noise: Vec<Vec2> = (0..5).map(|_| set.model.sample_noise(&mut rng)).collect();
            let local = LocalBox::new(&set, &rel, &noise);
            let filled = local.fill(&set, |v| values[v]);
            for &u in &set.controls {
                for &n in &noise {
                    let next = set.model.step_with_noise(&rel, u, n).to_point();
                    let want = set.grid.interpolate(&values, &next);
                    let got = local.interpolate(&set, &filled, &next);
                    assert!((want - got).abs() < 1e-9, "{want} vs {got} at {next:?}");
                }
            }
        }
    }

    /// The per-axis lookahead is the per-control one to the bit (both fidelities, near the
    /// success set and far, with and without arrivals dropped).
    #[test]
    fn axis_lookahead_is_the_per_control_one() {
        use crate::params::Fidelity;
        for fidelity in [Fidelity::Corrected, Fidelity::DreamrV02] {
            let p = Params {
                xy_points: 7,
                vel_points: 5,
                horizon: 3,
                fidelity,
                ..Params::small_test()
            };
            let set = PolicySet::build(&p, 0.5, 0.75, &|_| {}).unwrap();
            assert!(ControlAxes::of(&set.controls).is_some());
            let mut rng = ChaCha8Rng::seed_from_u64(5);
            let values: Vec<f64> = (0..set.n).map(|v| ((v * 7919) % 1000) as f64).collect();
            for k in 0..300 {
                let scale = [30.0, 300.0, 6000.0][k % 3];
                let rel = DroneState {
                    pos: [
                        rng.random_range(-scale..scale),
                        rng.random_range(-scale..scale),
                    ],
                    vel: [
                        rng.random_range(-12.0..12.0),
                        rng.random_range(-1.0..1.0) * (k % 2) as f64,
                    ],
                };
                let noise: Vec<Vec2> = (0..4).map(|_| set.model.sample_noise(&mut rng)).collect();
                for drop in [false, true] {
                    let fast = set.lookahead(&rel, &noise, |v| values[v], drop);
                    let local = LocalBox::new(&set, &rel, &noise);
                    let filled = local.fill(&set, |v| values[v]);
                    let each = set.lookahead_each(&rel, &noise, &local, &filled, drop);
                    let bits = |q: &[(Step, f64)]| {
                        q.iter()
                            .map(|(s, v)| (s.cost.to_bits(), s.fail.to_bits(), v.to_bits()))
                            .collect::<Vec<_>>()
                    };
                    assert_eq!(bits(&fast), bits(&each), "{fidelity:?} at {rel:?}");
                }
            }
        }
    }

    #[test]
    fn layer_weights_cover_later_bins() {
        let (first, w) = layer_weights(&[(1, 0.1), (3, 0.5), (5, 0.4)]);
        assert_eq!(first, 2);
        assert_eq!(w, vec![0.5, 0.0, 0.4]);
        assert_eq!(layer_weights(&[(1, 1.0)]), (0, vec![]));
    }

    #[test]
    fn argmax_prefers_the_first_and_falls_back_to_zero() {
        assert_eq!(argmax(&[1.0, 3.0, 3.0]), 1);
        assert_eq!(argmax(&[f64::NEG_INFINITY, f64::NEG_INFINITY]), 0);
    }
}
