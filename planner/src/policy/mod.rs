//! Policy sets: build, binary file format, cache, and the online queries the global layer and agent use.
//!
//! A [`PolicySet`] holds everything the local closed-loop layer solved offline for one
//! parameter set, one energy weight `alpha` (paper eq. 3) and one abort risk factor `beta`
//! (paper eq. 9): the CF values V^beta_h (h = 0..=K, with ABORT), the pre-abort values V^pre_h
//! and their worst value per horizon, the out-of-horizon CF values, the UF values and the
//! riding MDP. It answers two kinds of questions: edge weights for the global graph search,
//! and actions for the agent. Everything is in the planner frame (metres, seconds, absolute
//! positions); the set makes states relative to the target itself.
//!
//! # How the global layer uses it
//!
//! 1. **Get the set once per (params, alpha, beta)**, before the episode, and share it (it is
//!    `Send + Sync`; wrap it in an `Arc`):
//!    ```no_run
//!    # use dreamr_planner::{params::Params, policy::{PolicyCache, Progress}};
//!    let params = Params::paper();
//!    let cache = PolicyCache::new("/path/to/cache");
//!    let set = cache.get(&params, 0.5, 0.75, &|p: Progress| eprintln!("{p}"))?;
//!    # Ok::<(), dreamr_planner::policy::PolicyError>(())
//!    ```
//!    A cache miss solves all of `params.betas` plus the asked beta in one go (about a minute
//!    at full size) and stores one file per beta; a hit loads in milliseconds. A file solved
//!    with other parameters is refused by [`PolicySet::load`] with an error naming both hashes;
//!    the cache puts the parameter hash in the file name, so it simply solves again.
//!    [`PolicySet::build`] solves without any file (tests, small parameter sets).
//!
//! 2. **Edge weights** (hhp-reference.md 7.4), recomputed at each expansion, `now` = the graph
//!    time, `u` the expanded vertex, `w` the successor:
//!    * feasibility first: skip a flight edge to a car waypoint unless
//!      [`PolicySet::flight_edge_feasible`]`(u.pos, u.t, w.pos, w.t)`;
//!    * constrained flight (u -> car waypoint w): [`PolicySet::cf_edge_cost`]`(&from, w.pos,
//!      w.t - u.t, eta_std)`, where `from` is the drone's actual state when u is the drone's
//!      current vertex and `DroneState::at_rest(u.pos)` when u is a car waypoint (alighting
//!      leaves the drone at rest); in the v0.2 fidelity the velocity is ignored anyway
//!      (divergence 13.19). `eta_std` is the std of the ETAs observed so far for w (keep an
//!      [`EtaStats`] per waypoint) or `None`. Optionally drop edges for which
//!      [`PolicySet::cf_edge_rejected`] is true (the paper's beta test in the successor
//!      function; always false in the v0.2 fidelity, which has no such test).
//!      [`PolicySet::cf_expected_cost`] takes the same arguments and is accurate (within 10% of
//!      executed successful flights, where -V is 2x to 12x high) but is not a convex
//!      combination of stored values: bound it per bin with
//!      [`PolicySet::reachable_cost_floor`] as its doc says;
//!    * unconstrained flight (u -> goal): [`PolicySet::uf_edge_cost`]`(&from, goal)`;
//!    * ride (u -> w of the same car): [`PolicySet::ride_edge_cost`]`(w.t - u.t)`;
//!    * A* heuristic of a vertex at distance d from the goal: [`PolicySet::heuristic`]`(d)`.
//!
//!    The alpha scaling of the time-only terms and the feasibility test follow
//!    `params.fidelity` inside these calls; the global layer needs no fidelity switch of its own.
//!
//! 3. **Actions**, one per epoch for the first macro-action of the current plan (`tau` =
//!    target ETA - now, the agent's own seeded `rng`):
//!    * CF: [`PolicySet::cf_action`]`(&drone, target.pos, tau, eta_std, rng)` returns a
//!      [`CfAction`]: `Accelerate(u)` to apply; `Board` when the ETA is due (tau < dt) and the
//!      drone is in the success set; `Missed` when it is due and the drone is not (apply zero
//!      acceleration and replan); `Abort` (apply zero acceleration and replan);
//!    * UF: [`PolicySet::uf_action`]`(&drone, goal, rng)` returns the acceleration;
//!    * ride: [`PolicySet::ride_action`]`(tau_alight, eta_std, rng)` returns
//!      [`RideAction::Stay`] or [`RideAction::Alight`].
//!
//! Values are rewards (negative costs): `cf_value`, `uf_value` and `ride_value` return V, the
//! `*_edge_cost` functions return -V (plus the documented extras). Costs are in the planning
//! weighting alpha E + (1 - alpha) T; the simulator's unweighted costs are the dynamics module's.
//!
//! ```
//! use dreamr_planner::dynamics::DroneState;
//! use dreamr_planner::params::Params;
//! use dreamr_planner::policy::{CfAction, PolicySet};
//! use rand::SeedableRng;
//! let p = Params::small_test();
//! let set = PolicySet::build(&p, 0.5, 0.75, &|_| {}).unwrap();
//! let drone = DroneState::at_rest([0.0, 0.0]);
//! // An edge to a waypoint 2 km away, due in 5 steps: more costly than one 10 s away.
//! assert!(set.cf_edge_cost(&drone, [2000.0, 0.0], 25.0, None) > set.cf_edge_cost(&drone, [0.0, 0.0], 10.0, None));
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
//! // Hovering on the waypoint when the car is due: board.
//! assert_eq!(set.cf_action(&drone, [0.0, 0.0], 2.0, None, &mut rng), CfAction::Board);
//! ```

mod build;
mod edges;
mod file;
mod forecast;
mod online;
mod reach;
mod time_dist;

pub use build::{Cached, PolicyCache};
pub use edges::{CfEstimate, min_axis_time};
pub use forecast::{EtaErrors, EtaForecast, GivenEtas};
pub use online::{CfAction, RideAction};
pub use reach::axis_time_to_rest;
pub use time_dist::{EtaStats, TimeDist};

use crate::dynamics::DroneModel;
use crate::feed::Vec2;
use crate::grid::Grid;
use crate::mdp::ride::RideValues;
use crate::params::{Params, ParamsError};
use std::path::PathBuf;

/// Version of the binary policy file layout.
pub const FORMAT_VERSION: u32 = 1;

/// A policy set could not be built, read or used.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    /// Invalid parameters.
    #[error(transparent)]
    Params(#[from] ParamsError),
    /// alpha or beta outside [0, 1].
    #[error("{name} must be in [0, 1], found {value}")]
    Weight {
        /// "alpha" or "beta".
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// A file could not be read or written.
    #[error("policy file {}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The IO error.
        source: std::io::Error,
    },
    /// A file is not a policy file, is truncated or corrupted.
    #[error("policy file {path}: {reason}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A valid file solved for other parameters, alpha or beta.
    #[error("policy file {path} was solved for {found}, expected {expected}")]
    Mismatch {
        /// The file.
        path: PathBuf,
        /// What the file holds.
        found: String,
        /// What the caller asked for.
        expected: String,
    },
}

impl PolicyError {
    /// What the user can do about it.
    pub fn fix(&self) -> String {
        match self {
            PolicyError::Params(e) => e.fix(),
            PolicyError::Weight { name, .. } => format!("give {name} a value in [0, 1]"),
            PolicyError::Io { .. } => "check that the policy cache directory can be written (--cache-dir or DREAMR_CACHE_DIR selects another)".into(),
            PolicyError::Format { path, .. } => format!(
                "remove {} or solve it again with `dreamr policies build --force`",
                path.display()
            ),
            PolicyError::Mismatch { .. } => "solve it again with `dreamr policies build`".into(),
        }
    }
}

/// An error and its sources on one line (`a: b: c`), for log lines.
pub(crate) fn chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        text.push_str(": ");
        text.push_str(&c.to_string());
        cause = c.source();
    }
    text
}

/// Build stages reported through [`Progress`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Sampling the transition table.
    Sampling,
    /// CF backward induction (all lock-stepped solves), one step per layer.
    ConstrainedFlight,
    /// UF value iteration, one step per sweep.
    UnconstrainedFlight,
    /// Writing files.
    Saving,
}

/// Build progress: the stage, its own counter and the overall fraction done (0 to 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Current stage.
    pub stage: Stage,
    /// Steps of this stage done.
    pub done: usize,
    /// Steps of this stage in all (UF: the sweep cap; it usually stops early).
    pub total: usize,
    /// Overall fraction of the build done.
    pub overall: f64,
}

impl std::fmt::Display for Progress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let name = match self.stage {
            Stage::Sampling => "sampling transitions",
            Stage::ConstrainedFlight => "constrained flight layers",
            Stage::UnconstrainedFlight => "unconstrained flight sweeps",
            Stage::Saving => "saving",
        };
        write!(
            f,
            "{name} {}/{} ({:.0}%)",
            self.done,
            self.total,
            100.0 * self.overall
        )
    }
}

/// How a build went (for logs and the benchmark).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BuildStats {
    /// UF sweeps run.
    pub uf_sweeps: usize,
    /// UF residual of the last sweep.
    pub uf_residual: f64,
    /// Entries of the sampled transition table.
    pub table_entries: usize,
    /// Wall-clock seconds of the whole build (0 for a loaded set).
    pub seconds: f64,
    /// Seconds spent sampling the transition table.
    pub sampling_seconds: f64,
    /// Seconds spent in CF backward induction (all lock-stepped solves).
    pub cf_seconds: f64,
    /// Seconds spent in UF value iteration.
    pub uf_seconds: f64,
}

/// The solved macro-action policies for one (params, alpha, beta). See the module doc.
#[derive(Debug, Clone)]
pub struct PolicySet {
    params: Params,
    alpha: f64,
    beta: f64,
    grid: Grid,
    model: DroneModel,
    controls: Vec<Vec2>,
    n: usize,
    /// V^beta_h, layer h at h n..(h + 1) n.
    cf: Vec<f32>,
    /// V^beta transposed, vertex v's horizons 0..=K at v (K + 1)..: the online D-mixture reads
    /// a few consecutive horizons of each corner vertex, one cache line instead of several.
    cf_by_vertex: Vec<f32>,
    /// V^pre_h, same layout.
    pre: Vec<f32>,
    /// V^nt_K.
    out_of_horizon: Vec<f32>,
    uf: Vec<f32>,
    worst: Vec<f64>,
    phi: f64,
    phi_beta: f64,
    ride: RideValues,
    stats: BuildStats,
}

impl PolicySet {
    /// The parameters this set answers with.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// Energy weight alpha.
    pub fn alpha(&self) -> f64 {
        self.alpha
    }

    /// Abort risk factor beta.
    pub fn beta(&self) -> f64 {
        self.beta
    }

    /// The 4-D value grid (relative position, velocity).
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The drone model of the parameters.
    pub fn model(&self) -> &DroneModel {
        &self.model
    }

    /// The control actions (accelerations), in action-index order.
    pub fn controls(&self) -> &[Vec2] {
        &self.controls
    }

    /// The CF horizon K.
    pub fn horizon(&self) -> usize {
        self.params.horizon
    }

    /// The failure penalty phi of the pre-abort solve.
    pub fn phi(&self) -> f64 {
        self.phi
    }

    /// The failure penalty of the beta solve (phi in both fidelities).
    pub fn phi_beta(&self) -> f64 {
        self.phi_beta
    }

    /// worst(h) = min over states of V^pre_h, h = 0..=K (worst(0) = 0).
    pub fn worst(&self) -> &[f64] {
        &self.worst
    }

    /// The ABORT penalty at horizon h: beta |worst(h)|.
    pub fn abort_penalty(&self, h: usize) -> f64 {
        self.beta * self.worst[h.min(self.params.horizon)].abs()
    }

    /// The riding MDP values.
    pub fn ride_values(&self) -> &RideValues {
        &self.ride
    }

    /// How the set was built.
    pub fn stats(&self) -> BuildStats {
        self.stats
    }

    /// Raw value layers (V^beta, V^pre, V^nt_K, V_UF), for tests and diagnostics.
    pub fn raw_values(&self) -> (&[f32], &[f32], &[f32], &[f32]) {
        (&self.cf, &self.pre, &self.out_of_horizon, &self.uf)
    }

    /// V^beta vertex-major: vertex v's horizons 0..=K at `v * (K + 1)..`.
    pub fn cf_by_vertex(&self) -> &[f32] {
        &self.cf_by_vertex
    }

    fn layer<'a>(&self, values: &'a [f32], h: usize) -> &'a [f32] {
        &values[h * self.n..(h + 1) * self.n]
    }
}

/// Layer-major (K + 1) x n values to vertex-major.
fn transpose(values: &[f32], n: usize) -> Vec<f32> {
    let layers = values.len() / n.max(1);
    let mut out = vec![0.0; values.len()];
    for (h, layer) in values.chunks_exact(n).enumerate() {
        for (v, &x) in layer.iter().enumerate() {
            out[v * layers + h] = x;
        }
    }
    out
}

fn check_weight(name: &'static str, value: f64) -> Result<(), PolicyError> {
    if (0.0..=1.0).contains(&value) {
        Ok(())
    } else {
        Err(PolicyError::Weight { name, value })
    }
}

#[cfg(test)]
mod full_tests;
#[cfg(test)]
mod tests;
