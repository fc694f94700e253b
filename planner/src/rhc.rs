//! The receding-horizon control (RHC) baseline's flight controller: every epoch a convex
//! second-order cone program over the next N steps, solved with Clarabel, of which the first
//! control is applied (paper section V-A, eq. 10; hhp-reference.md section 10).
//!
//! Variables: the controls u_0..u_{N-1} and the states x_1..x_N of the exact (noise-free,
//! unclamped) double integrator, positions relative to the drone's current position, so the
//! current state x_0 enters the right-hand side only.
//!
//! [`RhcFormulation::Paper`] (the corrected fidelity) is eq. 10 made convex:
//! * dynamics as equalities, |u_k| <= accel limit and |v_k| <= speed limit per axis;
//! * energy: alpha lambda_d sum_k d_k with d_k >= |p_{k+1} - p_k| (one second-order cone per
//!   step; the hover indicator of eq. 10 has no useful convex form and is left out, as in the
//!   authors' code, whose gradient-based solver could not see it either);
//! * the terminal set chi_F as two cones, |p_N - w| <= r + s_p and |v_N| <= v + s_v, with half the
//!   boarding radius and speed as margin for the noise and a large price on the slacks, so the
//!   program is always feasible and a violated set is reported, not an error;
//! * time: eq. 10's (1 - alpha) 1[x_{k+1} not in chi_F] counts the steps before the terminal set.
//!   A connection's time is fixed by the car's ETA (N = the steps until it is due), and the goal
//!   flight takes the least N that can reach the goal (the per-axis minimum time to rest plus one
//!   step), so the time term is minimised by the choice of N and the program minimises energy;
//! * where N is capped (`max_steps`, 20 as the reference), the terminal set is out of reach
//!   and becomes the cost to go: |p_N - w| <= s_p priced at the remaining flight's energy (plus,
//!   for the goal, its time at the nominal speed of the RHC's graph weights), and for a
//!   connection a box |p_N - w|_inf <= R + s_r keeping the waypoint reachable in the ETA's
//!   remaining time (R = v_max (remaining time - v_max / a_max), cruise then brake), its slack
//!   priced like the terminal set's.
//!
//! [`RhcFormulation::DreamrV02`] is what the authors' `mpc_solver.jl` optimised: the sum over the
//! horizon of lambda_d |p_k - w| (distance to the target), no terminal constraint (its terminal
//! velocity constraint compared a squared velocity with a speed and was vacuous), no alpha,
//! N = min(20, round(tau / dt)) for a connection and 20 for the goal.
//!
//! A tiny quadratic control penalty (1e-3 per (m/s^2)^2) makes the optimum unique (an energy of
//! distances alone is indifferent to the speed profile along a straight path).
//!
//! The sparse structure of each horizon length N is built once (lazily) and kept with its
//! solver; an epoch only rewrites the right-hand side b (the current velocity, the target, the
//! radii) and the cost vector q in place ([`DefaultSolver::update_b`] / `update_q`), so a
//! solve allocates nothing beyond the solver's own work. `cargo bench -p dreamr-planner
//! --bench rhc` measures it (planner/README.md).
//!
//! ```
//! use dreamr_planner::dynamics::DroneState;
//! use dreamr_planner::params::Params;
//! use dreamr_planner::rhc::{Rhc, RhcConfig};
//! let mut rhc = Rhc::new(RhcConfig::new(&Params::paper(), 0.5));
//! // A connection 300 m east, due in 60 s: accelerate east.
//! let sol = rhc.solve(&DroneState::at_rest([0.0, 0.0]), [300.0, 0.0], Some(60.0)).unwrap();
//! assert!(sol.accel[0] > 0.0 && sol.accel[1].abs() < 1e-3);
//! assert_eq!(sol.steps, 12);
//! ```

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
    SupportedConeT::{NonnegativeConeT, SecondOrderConeT, ZeroConeT},
};

use crate::dynamics::DroneState;
use crate::feed::Vec2;
use crate::params::{Fidelity, Params};
use crate::policy::axis_time_to_rest;

/// What the program optimises (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RhcFormulation {
    /// Eq. 10 made convex: distance flown, terminal set, capped-horizon cost to go.
    Paper,
    /// The authors' v0.2 `mpc_solver.jl`: summed distance to the target, no terminal set.
    DreamrV02,
}

/// Settings of the controller (SI units, the paper's alpha).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RhcConfig {
    /// The objective.
    pub formulation: RhcFormulation,
    /// The horizon cap N_max (20 as the reference).
    pub max_steps: usize,
    /// Energy weight alpha.
    pub alpha: f64,
    /// Step, s.
    pub dt: f64,
    /// Per-axis acceleration bound, m/s^2.
    pub accel_limit: f64,
    /// Per-axis speed bound, m/s.
    pub speed_limit: f64,
    /// Energy per metre.
    pub flight_coefficient: f64,
    /// Cost per second.
    pub time_coefficient: f64,
    /// Top drone speed of the nominal weights (m/s): the goal's time to go is 1.25 d / it.
    pub max_drone_speed: f64,
    /// Boarding radius, m.
    pub board_radius: f64,
    /// Boarding speed, m/s.
    pub board_speed: f64,
}

impl RhcConfig {
    /// The controller of a parameter set: the fidelity picks the formulation.
    pub fn new(p: &Params, alpha: f64) -> Self {
        Self {
            formulation: match p.fidelity {
                Fidelity::Corrected => RhcFormulation::Paper,
                Fidelity::DreamrV02 => RhcFormulation::DreamrV02,
            },
            max_steps: p.rhc_horizon,
            alpha,
            dt: p.timestep,
            accel_limit: p.accel_limit,
            speed_limit: p.speed_limit,
            flight_coefficient: p.flight_coefficient,
            time_coefficient: p.time_coefficient,
            max_drone_speed: p.max_drone_speed,
            board_radius: p.board_radius,
            board_speed: p.board_speed,
        }
    }
}

/// A solve that did not produce a usable control.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RhcError {
    /// Clarabel refused the problem data.
    #[error("RHC problem setup failed: {0}")]
    Setup(String),
    /// Clarabel ended without a solution (infeasible, iteration limit, numerical trouble).
    #[error("RHC solve ended with status {0}")]
    Status(String),
    /// A non-finite input state or target.
    #[error("RHC input is not finite")]
    BadInput,
}

/// One solve's result, in the planner frame.
#[derive(Debug, Clone, PartialEq)]
pub struct RhcSolution {
    /// The first control (the one to apply), within the bounds.
    pub accel: Vec2,
    /// The horizon N solved.
    pub steps: usize,
    /// Whether N was capped below the steps the target needs.
    pub capped: bool,
    /// The planned controls u_0..u_{N-1}.
    pub controls: Vec<Vec2>,
    /// The planned states x_1..x_N (absolute positions).
    pub states: Vec<DroneState>,
    /// Terminal-set violation (m of position slack and m/s of speed slack; 0 when met).
    pub terminal_slack: (f64, f64),
    /// Interior-point iterations.
    pub iterations: u32,
}

/// Penalty per unit of terminal slack: far above any energy or time term.
const SLACK_PRICE: f64 = 1e4;
/// The floor of every linear cost, so no epigraph variable is left unbounded above.
const MIN_PRICE: f64 = 1e-4;
/// The quadratic tie-breaker on the controls.
const CONTROL_PRICE: f64 = 1e-3;
/// The terminal set's margin: half the boarding radius and speed.
const MARGIN: f64 = 0.5;
/// Clarabel's gap and feasibility tolerances (its defaults are 1e-8), with its iterative
/// refinement off (39% of the instructions of a solve, callgrind): the dynamics then hold to
/// well below a millimetre, far under the noise of one step (about a metre), in 13 iterations.
const TOLERANCE: f64 = 1e-6;
/// A box radius that never binds (m).
const FAR: f64 = 1e5;

/// The receding-horizon controller: one cached solver per horizon length.
#[derive(Debug)]
pub struct Rhc {
    cfg: RhcConfig,
    shapes: Vec<Option<Shape>>,
}

/// The problem of one horizon length: its solver and its b and q, rewritten in place.
struct Shape {
    solver: DefaultSolver<f64>,
    b: Vec<f64>,
    q: Vec<f64>,
    n: usize,
}

impl std::fmt::Debug for Shape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Shape").field("n", &self.n).finish()
    }
}

/// Variable indices of a horizon N (see [`Rhc`]'s module doc).
#[derive(Debug, Clone, Copy)]
struct Layout {
    n: usize,
    v02: bool,
}

impl Layout {
    fn u(&self, k: usize, i: usize) -> usize {
        2 * k + i
    }
    /// State k (1..=N), component j: px, py, vx, vy.
    fn x(&self, k: usize, j: usize) -> usize {
        2 * self.n + 4 * (k - 1) + j
    }
    /// The distance epigraph of step k (paper: k = 0..N-1 the step's length; v0.2: k = 1..=N
    /// the distance of state k to the target).
    fn d(&self, k: usize) -> usize {
        6 * self.n + if self.v02 { k - 1 } else { k }
    }
    fn sp(&self) -> usize {
        7 * self.n
    }
    fn sv(&self) -> usize {
        7 * self.n + 1
    }
    fn sr(&self) -> usize {
        7 * self.n + 2
    }
    fn vars(&self) -> usize {
        if self.v02 { 7 * self.n } else { 7 * self.n + 3 }
    }
}

/// Rows of A (triplets), b and the cones, appended in cone order.
#[derive(Default)]
struct Rows {
    i: Vec<usize>,
    j: Vec<usize>,
    v: Vec<f64>,
    b: Vec<f64>,
}

impl Rows {
    fn row(&mut self, entries: &[(usize, f64)], b: f64) {
        let r = self.b.len();
        for &(j, v) in entries {
            self.i.push(r);
            self.j.push(j);
            self.v.push(v);
        }
        self.b.push(b);
    }
}

// Row offsets of the right-hand side entries an epoch rewrites.
impl Layout {
    /// Zero-cone rows: 4 per step (px, py, vx, vy).
    fn dyn_row(&self, k: usize, j: usize) -> usize {
        4 * k + j
    }
    /// First nonnegative row.
    fn nonneg_start(&self) -> usize {
        4 * self.n
    }
    /// The 4 box rows (paper only), after the 8N bound rows and 3 slack rows.
    fn box_row(&self, r: usize) -> usize {
        self.nonneg_start() + 8 * self.n + 3 + r
    }
    fn soc_start(&self) -> usize {
        self.nonneg_start() + 8 * self.n + if self.v02 { 0 } else { 7 }
    }
    /// First row of the terminal position cone (paper only).
    fn term_pos(&self) -> usize {
        self.soc_start() + 3 * self.n
    }
    fn term_vel(&self) -> usize {
        self.term_pos() + 3
    }
}

impl Rhc {
    /// A controller; solvers are set up on first use of each horizon length.
    pub fn new(cfg: RhcConfig) -> Self {
        let shapes = (0..=cfg.max_steps.max(1)).map(|_| None).collect();
        Self { cfg, shapes }
    }

    /// The settings.
    pub fn config(&self) -> &RhcConfig {
        &self.cfg
    }

    /// Solves the program from `drone` to `target`, a connection due in `tau` seconds
    /// (`Some`, at least one step away) or the goal (`None`).
    pub fn solve(
        &mut self,
        drone: &DroneState,
        target: Vec2,
        tau: Option<f64>,
    ) -> Result<RhcSolution, RhcError> {
        let finite = drone
            .pos
            .iter()
            .chain(&drone.vel)
            .chain(&target)
            .all(|x| x.is_finite())
            && tau.is_none_or(f64::is_finite);
        if !finite {
            return Err(RhcError::BadInput);
        }
        let c = self.cfg;
        let cap = c.max_steps.max(1);
        let rel = drone.relative_to(target);
        let needed = match (c.formulation, tau) {
            (RhcFormulation::Paper, Some(t)) => (t / c.dt).floor().max(1.0) as usize,
            (RhcFormulation::DreamrV02, Some(t)) => (t / c.dt).round().max(1.0) as usize,
            (RhcFormulation::Paper, None) => {
                let axis = |i: usize| {
                    axis_time_to_rest(rel.pos[i], rel.vel[i], c.speed_limit, c.accel_limit)
                };
                (axis(0).max(axis(1)) / c.dt).ceil() as usize + 1
            }
            (RhcFormulation::DreamrV02, None) => usize::MAX,
        };
        let n = needed.min(cap);
        let capped = needed > cap;
        let shape = match &mut self.shapes[n] {
            Some(s) => s,
            slot => slot.insert(Shape::new(&c, n)?),
        };
        shape.fill(&c, drone, target, tau, capped);
        let s = &mut shape.solver;
        s.update_b(&shape.b)
            .and_then(|()| s.update_q(&shape.q))
            .map_err(|e| RhcError::Setup(e.to_string()))?;
        s.solve();
        let sol = &s.solution;
        if !matches!(
            sol.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        ) {
            return Err(RhcError::Status(format!("{:?}", sol.status)));
        }
        let l = Layout {
            n,
            v02: c.formulation == RhcFormulation::DreamrV02,
        };
        let x = &sol.x;
        let clamp = |a: f64| a.clamp(-c.accel_limit, c.accel_limit);
        let controls: Vec<Vec2> = (0..n)
            .map(|k| [clamp(x[l.u(k, 0)]), clamp(x[l.u(k, 1)])])
            .collect();
        let states = (1..=n)
            .map(|k| DroneState {
                pos: [drone.pos[0] + x[l.x(k, 0)], drone.pos[1] + x[l.x(k, 1)]],
                vel: [x[l.x(k, 2)], x[l.x(k, 3)]],
            })
            .collect();
        let terminal_slack = if l.v02 || capped {
            (0.0, 0.0)
        } else {
            (x[l.sp()].max(0.0), x[l.sv()].max(0.0))
        };
        if !controls[0].iter().all(|a| a.is_finite()) {
            return Err(RhcError::Status("non-finite control".into()));
        }
        Ok(RhcSolution {
            accel: controls[0],
            steps: n,
            capped,
            controls,
            states,
            terminal_slack,
            iterations: sol.iterations,
        })
    }
}

impl Shape {
    /// The sparse structure of horizon `n`, with placeholder right-hand side and costs.
    fn new(c: &RhcConfig, n: usize) -> Result<Self, RhcError> {
        let l = Layout {
            n,
            v02: c.formulation == RhcFormulation::DreamrV02,
        };
        let (dt, h2) = (c.dt, 0.5 * c.dt * c.dt);
        let mut r = Rows::default();
        let mut cones: Vec<SupportedConeT<f64>> = Vec::new();
        // Dynamics: p_{k+1} - p_k - dt v_k - dt^2/2 u_k = 0, v_{k+1} - v_k - dt u_k = 0; x_0
        // is in b.
        for k in 0..n {
            for i in 0..2 {
                let mut e = vec![(l.x(k + 1, i), 1.0), (l.u(k, i), -h2)];
                if k > 0 {
                    e.extend([(l.x(k, i), -1.0), (l.x(k, 2 + i), -dt)]);
                }
                r.row(&e, 0.0);
            }
            for i in 0..2 {
                let mut e = vec![(l.x(k + 1, 2 + i), 1.0), (l.u(k, i), -dt)];
                if k > 0 {
                    e.push((l.x(k, 2 + i), -1.0));
                }
                r.row(&e, 0.0);
            }
        }
        cones.push(ZeroConeT(4 * n));
        // Bounds (b - A z >= 0).
        let mut nonneg = 0;
        for k in 0..n {
            for i in 0..2 {
                r.row(&[(l.u(k, i), 1.0)], c.accel_limit);
                r.row(&[(l.u(k, i), -1.0)], c.accel_limit);
                nonneg += 2;
            }
        }
        for k in 1..=n {
            for i in 0..2 {
                r.row(&[(l.x(k, 2 + i), 1.0)], c.speed_limit);
                r.row(&[(l.x(k, 2 + i), -1.0)], c.speed_limit);
                nonneg += 2;
            }
        }
        if !l.v02 {
            for s in [l.sp(), l.sv(), l.sr()] {
                r.row(&[(s, -1.0)], 0.0);
            }
            for i in 0..2 {
                r.row(&[(l.x(n, i), 1.0), (l.sr(), -1.0)], 0.0);
                r.row(&[(l.x(n, i), -1.0), (l.sr(), -1.0)], 0.0);
            }
            nonneg += 7;
        }
        cones.push(NonnegativeConeT(nonneg));
        if l.v02 {
            // (e_k; p_k - w) for k = 1..=N.
            for k in 1..=n {
                r.row(&[(l.d(k), -1.0)], 0.0);
                r.row(&[(l.x(k, 0), -1.0)], 0.0);
                r.row(&[(l.x(k, 1), -1.0)], 0.0);
                cones.push(SecondOrderConeT(3));
            }
        } else {
            // (d_k; p_{k+1} - p_k) for k = 0..N-1 (p_0 = 0 in the relative frame).
            for k in 0..n {
                r.row(&[(l.d(k), -1.0)], 0.0);
                for i in 0..2 {
                    let mut e = vec![(l.x(k + 1, i), -1.0)];
                    if k > 0 {
                        e.push((l.x(k, i), 1.0));
                    }
                    r.row(&e, 0.0);
                }
                cones.push(SecondOrderConeT(3));
            }
            // (r + s_p; p_N - w) and (v + s_v; v_N).
            r.row(&[(l.sp(), -1.0)], 0.0);
            r.row(&[(l.x(n, 0), -1.0)], 0.0);
            r.row(&[(l.x(n, 1), -1.0)], 0.0);
            cones.push(SecondOrderConeT(3));
            r.row(&[(l.sv(), -1.0)], 0.0);
            r.row(&[(l.x(n, 2), -1.0)], 0.0);
            r.row(&[(l.x(n, 3), -1.0)], 0.0);
            cones.push(SecondOrderConeT(3));
        }
        let vars = l.vars();
        let m = r.b.len();
        let a = CscMatrix::new_from_triplets(m, vars, r.i, r.j, r.v);
        let diag: Vec<usize> = (0..2 * n).collect();
        let p = CscMatrix::new_from_triplets(
            vars,
            vars,
            diag.clone(),
            diag,
            vec![2.0 * CONTROL_PRICE; 2 * n],
        );
        // Placeholder costs (updated every solve), positive so the setup sees a bounded problem.
        let q = vec![1.0; vars];
        let settings = DefaultSettings {
            verbose: false,
            presolve_enable: false,
            input_sparse_dropzeros: false,
            max_iter: 100,
            tol_gap_abs: TOLERANCE,
            tol_gap_rel: TOLERANCE,
            tol_feas: TOLERANCE,
            iterative_refinement_enable: false,
            ..DefaultSettings::default()
        };
        let solver = DefaultSolver::new(&p, &q, &a, &r.b, &cones, settings)
            .map_err(|e| RhcError::Setup(format!("{e:?}")))?;
        Ok(Self {
            solver,
            b: r.b,
            q,
            n,
        })
    }

    /// Writes this epoch's b and q: the current velocity, the target relative to the drone,
    /// the radii and the prices of the terminal terms.
    fn fill(
        &mut self,
        c: &RhcConfig,
        drone: &DroneState,
        target: Vec2,
        tau: Option<f64>,
        capped: bool,
    ) {
        let n = self.n;
        let l = Layout {
            n,
            v02: c.formulation == RhcFormulation::DreamrV02,
        };
        let w = [target[0] - drone.pos[0], target[1] - drone.pos[1]];
        let v0 = drone.vel;
        // Step 0's dynamics: p_1 - dt^2/2 u_0 = dt v_0, v_1 - dt u_0 = v_0.
        for (i, &v) in v0.iter().enumerate() {
            self.b[l.dyn_row(0, i)] = c.dt * v;
            self.b[l.dyn_row(0, 2 + i)] = v;
        }
        let q = &mut self.q;
        q.iter_mut().for_each(|x| *x = 0.0);
        if l.v02 {
            for k in 1..=n {
                let row = l.soc_start() + 3 * (k - 1);
                self.b[row + 1] = -w[0];
                self.b[row + 2] = -w[1];
                q[l.d(k)] = c.flight_coefficient.max(MIN_PRICE);
            }
            return;
        }
        let energy = (c.alpha * c.flight_coefficient).max(MIN_PRICE);
        for k in 0..n {
            q[l.d(k)] = energy;
        }
        // Terminal set (radii, prices) and the reachability box.
        let (radius, speed, price_p, price_v, box_r) = match (capped, tau) {
            (false, _) => (
                MARGIN * c.board_radius,
                MARGIN * c.board_speed,
                SLACK_PRICE,
                SLACK_PRICE,
                FAR,
            ),
            (true, Some(t)) => {
                let left = t - n as f64 * c.dt;
                let reach = c.speed_limit * (left - c.speed_limit / c.accel_limit);
                (0.0, 0.0, energy, MIN_PRICE, reach.max(0.0))
            }
            (true, None) => {
                let time = (1.0 - c.alpha) * c.time_coefficient * 1.25 / c.max_drone_speed;
                (0.0, 0.0, energy + time, MIN_PRICE, FAR)
            }
        };
        q[l.sp()] = price_p;
        q[l.sv()] = price_v;
        q[l.sr()] = SLACK_PRICE;
        let tp = l.term_pos();
        self.b[tp] = radius;
        self.b[tp + 1] = -w[0];
        self.b[tp + 2] = -w[1];
        self.b[l.term_vel()] = speed;
        for (i, &wi) in w.iter().enumerate() {
            self.b[l.box_row(2 * i)] = wi + box_r;
            self.b[l.box_row(2 * i + 1)] = box_r - wi;
        }
    }
}

/// A braking-aware bang-bang control toward `target` (the fallback when a solve fails): per
/// axis, toward the speed that can still stop on the target, sqrt(2 a d) capped at the speed
/// limit, as fast as the acceleration limit allows.
pub fn fallback_control(cfg: &RhcConfig, drone: &DroneState, target: Vec2) -> Vec2 {
    let mut u = [0.0; 2];
    for (i, ui) in u.iter_mut().enumerate() {
        let d = target[i] - drone.pos[i];
        let want = d.signum()
            * (2.0 * cfg.accel_limit * d.abs())
                .sqrt()
                .min(cfg.speed_limit);
        let a = (want - drone.vel[i]) / cfg.dt;
        *ui = if a.is_finite() {
            a.clamp(-cfg.accel_limit, cfg.accel_limit)
        } else {
            0.0
        };
    }
    u
}

#[cfg(test)]
mod tests;
