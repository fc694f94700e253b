//! Planner parameters: one serde/TOML config with the paper's values in SI units, and the fidelity switch.
//!
//! The reference code works in "units" of 5 km (its grid is [-1, 1]^2 units for 10 km x 10 km).
//! Every value here is converted to metres and seconds; the doc of each field gives the
//! reference TOML key and its value there, so the conversion can be checked
//! (hhp-reference.md section 1).
//!
//! `alpha` (the energy weight of the paper, eq. 3) and `beta` (the abort risk factor, eq. 9) are
//! not fields: they select a policy set and are passed next to the parameters.
//!
//! A TOML file may give any subset of the keys; missing keys keep [`Params::paper`] values and
//! unknown keys are refused, so a typo cannot silently fall back to a default.
//!
//! ```
//! use dreamr_planner::params::{Fidelity, Params};
//! let p = Params::from_toml_str("fidelity = \"dreamrhhp-v0.2\"\nmc_samples = 4\n").unwrap();
//! assert_eq!(p.fidelity, Fidelity::DreamrV02);
//! assert_eq!(p.mc_samples, 4);
//! assert_eq!(p.horizon, 100);
//! assert!(Params::from_toml_str("horizon = 0").is_err());
//! ```

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// Which behaviour to follow where the authors' code diverges from the paper or has a bug.
///
/// `Corrected` follows the paper and fixes the bugs of hhp-reference.md sections 13 and 14.
/// `DreamrV02` (`"dreamrhhp-v0.2"` in TOML) reproduces the DreamrHHP v0.2 tag, the code the
/// paper's figures came from (hhp-reference.md: its v0.2 notes). The individual switches are
/// the `Params::…` predicate methods below, so each divergence is named in one place.
///
/// The name `"reference"` (which followed the later HEAD, a8c97a7) is refused with a message
/// naming the new one: HEAD produced no published result and as committed cannot run
/// (hhp-reference.md section 14, items 12-17), so nothing it computes can be checked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize)]
pub enum Fidelity {
    /// Paper semantics with the reference bugs fixed (the default).
    #[default]
    #[serde(rename = "corrected")]
    Corrected,
    /// Reproduce the DreamrHHP v0.2 code, bugs included.
    #[serde(rename = "dreamrhhp-v0.2")]
    DreamrV02,
}

impl Fidelity {
    /// The TOML / command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Fidelity::Corrected => "corrected",
            Fidelity::DreamrV02 => "dreamrhhp-v0.2",
        }
    }
}

impl std::str::FromStr for Fidelity {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "corrected" => Ok(Fidelity::Corrected),
            "dreamrhhp-v0.2" => Ok(Fidelity::DreamrV02),
            "reference" => Err("fidelity \"reference\" is gone: use \"dreamrhhp-v0.2\" to \
                 reproduce the DreamrHHP v0.2 code the paper's figures came from (\"reference\" \
                 followed the later HEAD, which never ran as committed), or \"corrected\""
                .to_string()),
            other => Err(format!(
                "unknown fidelity \"{other}\": expected \"corrected\" or \"dreamrhhp-v0.2\""
            )),
        }
    }
}

impl<'de> Deserialize<'de> for Fidelity {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

/// How the corrected fidelity prices a constrained-flight edge in the graph search, and what
/// its beta test compares (the v0.2 fidelity always uses `value`, as that code).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CfEdgeCost {
    /// The paper's edge weight, -V^beta over D, and its beta test on V^pre (eq. 9).
    #[default]
    Value,
    /// The expected cost ([`crate::policy::PolicySet::cf_estimate`]): the analytic flight cost
    /// plus the forecast probability of missing the connection times the miss cost
    /// (`cf_miss_cost`); the beta test (eq. 9) on the risk-aware value with that probability
    /// ([`crate::policy::PolicySet::cf_miss_probability`]). Better on the synthetic grid; with
    /// `cf_miss_cost = "phi"` far worse on SUMO traffic, with `"goal-flight"` as good within the
    /// standard errors on small SUMO samples (planner/README.md), so not yet the default.
    Expected,
}

/// What a missed connection costs the search on top of its flight, with
/// `cf_edge_cost = "expected"` (the expected cost is the flight plus the miss probability
/// times this).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CfMissCost {
    /// The CF MDP's failure penalty phi (eq. 8), the cost the policies are solved with.
    #[default]
    Phi,
    /// The unconstrained flight from the waypoint to the goal: what the drone, left at the
    /// waypoint, can always fall back on (an upper bound on what the miss costs it).
    GoalFlight,
}

/// All planner parameters, in metres, seconds and cost units (see the module doc).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    /// Corrected (paper) or DreamrHHP v0.2 (the authors' code) behaviour.
    pub fidelity: Fidelity,
    /// MDP step = simulator epoch, s (MDP_TIMESTEP 5).
    pub timestep: f64,
    /// CF finite horizon K in steps (HORIZON_LIM 100).
    pub horizon: usize,
    /// Per-axis acceleration bound, m/s^2 (ACCELERATION_LIM 2e-4 u/s^2).
    pub accel_limit: f64,
    /// Acceleration values per axis, evenly spaced in [-limit, limit] (ACCELERATION_NUMVALS 7).
    pub accel_values: usize,
    /// Std dev of the Gaussian noise on each acceleration axis, m/s^2 (ACC_NOISE_STD 1e-5 u/s^2).
    pub accel_noise_std: f64,
    /// Per-axis velocity clamp and velocity-grid half-range, m/s (XYDOT_LIM 0.002 u/s).
    pub speed_limit: f64,
    /// Drone top speed used by the Euclidean feasibility filter, m/s (MAX_DRONE_SPEED 0.00285 u/s).
    pub max_drone_speed: f64,
    /// Top car speed used by the A* heuristic, m/s (MAX_CAR_SPEED 0.007 u/s).
    pub max_car_speed: f64,
    /// Boarding / goal radius, m (HOP_DISTANCE_THRESHOLD 0.001 x MDP_TIMESTEP = 0.005 u).
    pub board_radius: f64,
    /// Max speed (Euclidean) for boarding and for the goal, m/s (XYDOT_HOP_THRESH 8e-4 u/s).
    pub board_speed: f64,
    /// Hover test: max displacement in one step, m (reference only; dt x EPSILON = 5e-5 u).
    pub hover_displacement: f64,
    /// Hover test: max speed, m/s (dt x EPSILON = 5e-5 u/s).
    pub hover_speed: f64,
    /// Energy per metre flown (FLIGHT_COEFFICIENT 5000 per unit).
    pub flight_coefficient: f64,
    /// Energy per second of hover (HOVER_COEFFICIENT 100).
    pub hover_coefficient: f64,
    /// Time cost per second (TIME_COEFFICIENT 1).
    pub time_coefficient: f64,
    /// Riding-MDP penalty for missing the alight step (NO_HOPOFF_PENALTY 1000).
    pub no_hopoff_penalty: f64,
    /// UF terminal bonus, v0.2 fidelity only (FLIGHT_REACH_REWARD 10000).
    pub flight_reach_reward: f64,
    /// Slack factor of the flight-edge feasibility filter (VALID_FLIGHT_EDGE_DIST_RATIO 1.1).
    pub valid_flight_edge_dist_ratio: f64,
    /// Half-range of the relative-position grid axes, m (XY_LIM 1 u).
    pub xy_limit: f64,
    /// Cuts per position axis, odd (XY_AXISVALS 19).
    pub xy_points: usize,
    /// Cuts per velocity axis, odd (XYDOT_AXISVALS 9).
    pub vel_points: usize,
    /// Exponent of the symmetric power scale of the grid cuts (3 = the paper's cubic scale).
    pub grid_power: u32,
    /// Monte-Carlo next-state samples per (state, action) offline and online
    /// (MC_GENERATIVE_NUMSAMPLES 20).
    pub mc_samples: usize,
    /// Samples of the termination-time histogram D, v0.2 fidelity (MC_TIME_NUMSAMPLES 20).
    pub time_samples: usize,
    /// Default std dev of a waypoint ETA when none was observed, s (CAR_TIME_STD 2.5).
    pub car_time_std: f64,
    /// UF value iteration stops when the largest change of a sweep is below this.
    pub uf_tolerance: f64,
    /// UF value iteration sweep cap (500 in HEAD).
    pub uf_max_sweeps: usize,
    /// Seed of the offline Monte-Carlo sampling (the reference uses MersenneTwister(5)).
    pub seed: u64,
    /// The beta values solved together whenever a policy set has to be built (the paper's four).
    pub betas: Vec<f64>,
    /// Horizon cap of the RHC baseline's program, steps (the reference's 20).
    pub rhc_horizon: usize,
    /// The CF edge weight and beta test of the corrected fidelity.
    pub cf_edge_cost: CfEdgeCost,
    /// What a missed connection costs the search, with `cf_edge_cost = "expected"`.
    pub cf_miss_cost: CfMissCost,
    /// Board on the forecast of the car's arrival (corrected fidelity only): see
    /// [`Params::boards_on_forecast`]. Off by default: on SUMO traffic it turns nearly every
    /// missed connection into a ride, but on the samples measured so far it changed neither the
    /// rides per episode nor the energy beyond their standard errors (planner/README.md).
    pub board_on_forecast: bool,
}

/// A parameter file that cannot be read, parsed, or holds an invalid value.
#[derive(Debug, thiserror::Error)]
pub enum ParamsError {
    /// The file could not be read.
    #[error("cannot read parameter file {}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The IO error.
        source: std::io::Error,
    },
    /// The text is not valid TOML for [`Params`] (an unknown key, a value of the wrong type).
    #[error("line {line}, column {column}: {message}")]
    Toml {
        /// The file, when read from one.
        path: Option<PathBuf>,
        /// 1-based line of the problem.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What toml says, on one line.
        message: String,
    },
    /// A value is out of its range.
    #[error("parameter `{field}`: {reason}")]
    Invalid {
        /// The key.
        field: &'static str,
        /// What was expected and what was found.
        reason: String,
    },
}

impl ParamsError {
    /// What the user can do about it.
    pub fn fix(&self) -> String {
        match self {
            ParamsError::Io { .. } => "give --params the path of a readable TOML file".into(),
            ParamsError::Toml { line, .. } => format!(
                "correct line {line} of the parameter file (planner/README.md lists every key and its type)"
            ),
            ParamsError::Invalid { field, .. } => {
                format!("set `{field}` within its range in the parameter file")
            }
        }
    }
}

impl Default for Params {
    fn default() -> Self {
        Self::paper()
    }
}

/// Metres in one unit of the reference code.
const UNIT_M: f64 = 5000.0;

impl Params {
    /// The paper's values (reference scale-1, simtime-1 and cost-1 TOML), in SI units.
    pub fn paper() -> Self {
        Params {
            fidelity: Fidelity::Corrected,
            timestep: 5.0,
            horizon: 100,
            accel_limit: 2e-4 * UNIT_M,
            accel_values: 7,
            accel_noise_std: 1e-5 * UNIT_M,
            speed_limit: 0.002 * UNIT_M,
            max_drone_speed: 0.00285 * UNIT_M,
            max_car_speed: 0.007 * UNIT_M,
            board_radius: 0.005 * UNIT_M,
            board_speed: 0.0008 * UNIT_M,
            hover_displacement: 5e-5 * UNIT_M,
            hover_speed: 5e-5 * UNIT_M,
            flight_coefficient: 5000.0 / UNIT_M,
            hover_coefficient: 100.0,
            time_coefficient: 1.0,
            no_hopoff_penalty: 1000.0,
            flight_reach_reward: 10000.0,
            valid_flight_edge_dist_ratio: 1.1,
            xy_limit: UNIT_M,
            xy_points: 19,
            vel_points: 9,
            grid_power: 3,
            mc_samples: 20,
            time_samples: 20,
            car_time_std: 2.5,
            uf_tolerance: 1e-3,
            uf_max_sweeps: 500,
            seed: 5,
            betas: vec![0.35, 0.55, 0.75, 0.95],
            rhc_horizon: 20,
            cf_edge_cost: CfEdgeCost::default(),
            cf_miss_cost: CfMissCost::default(),
            board_on_forecast: false,
        }
    }

    /// The reference "small-test" sizes (3 accelerations, 3x3x3x3 grid, 2 samples, K = 2), for
    /// smoke tests and hand-checkable solves.
    pub fn small_test() -> Self {
        Params {
            accel_values: 3,
            xy_points: 3,
            vel_points: 3,
            mc_samples: 2,
            time_samples: 2,
            horizon: 2,
            ..Self::paper()
        }
    }

    /// Parses TOML (any subset of the keys) and validates it.
    pub fn from_toml_str(text: &str) -> Result<Self, ParamsError> {
        Self::parse(text, None)
    }

    /// Reads and validates a TOML parameter file.
    pub fn load(path: &Path) -> Result<Self, ParamsError> {
        let text = std::fs::read_to_string(path).map_err(|source| ParamsError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, Some(path))
    }

    fn parse(text: &str, path: Option<&Path>) -> Result<Self, ParamsError> {
        let params: Params = toml::from_str(text).map_err(|e| {
            let at = e.span().map_or(0, |s| s.start.min(text.len()));
            let before = &text[..at];
            let line = before.matches('\n').count() + 1;
            let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
            ParamsError::Toml {
                path: path.map(Path::to_path_buf),
                line,
                column,
                message: e.message().trim().replace('\n', " "),
            }
        })?;
        params.validate()?;
        Ok(params)
    }

    /// The parameters as TOML (round-trips through [`Params::from_toml_str`]).
    pub fn to_toml_string(&self) -> String {
        // Serialising a struct of plain numbers, strings and a Vec<f64> cannot fail.
        toml::to_string(self).unwrap_or_default()
    }

    /// Checks every value against its valid range.
    pub fn validate(&self) -> Result<(), ParamsError> {
        let positive = [
            ("timestep", self.timestep),
            ("accel_limit", self.accel_limit),
            ("speed_limit", self.speed_limit),
            ("max_drone_speed", self.max_drone_speed),
            ("max_car_speed", self.max_car_speed),
            ("board_radius", self.board_radius),
            ("board_speed", self.board_speed),
            ("xy_limit", self.xy_limit),
            ("uf_tolerance", self.uf_tolerance),
            (
                "valid_flight_edge_dist_ratio",
                self.valid_flight_edge_dist_ratio,
            ),
        ];
        for (field, v) in positive {
            check(field, v.is_finite() && v > 0.0, || {
                format!("expected a finite value > 0, found {v}")
            })?;
        }
        let non_negative = [
            ("accel_noise_std", self.accel_noise_std),
            ("hover_displacement", self.hover_displacement),
            ("hover_speed", self.hover_speed),
            ("flight_coefficient", self.flight_coefficient),
            ("hover_coefficient", self.hover_coefficient),
            ("time_coefficient", self.time_coefficient),
            ("no_hopoff_penalty", self.no_hopoff_penalty),
            ("flight_reach_reward", self.flight_reach_reward),
            ("car_time_std", self.car_time_std),
        ];
        for (field, v) in non_negative {
            check(field, v.is_finite() && v >= 0.0, || {
                format!("expected a finite value >= 0, found {v}")
            })?;
        }
        self.validate_sizes()?;
        for &b in &self.betas {
            check("betas", (0.0..=1.0).contains(&b), || {
                format!("expected values in [0, 1], found {b}")
            })?;
        }
        Ok(())
    }

    fn validate_sizes(&self) -> Result<(), ParamsError> {
        check("horizon", (1..=10_000).contains(&self.horizon), || {
            format!("expected 1..=10000 steps, found {}", self.horizon)
        })?;
        check("accel_values", self.accel_values >= 2, || {
            format!(
                "expected at least 2 values per axis, found {}",
                self.accel_values
            )
        })?;
        // Odd counts put a cut at 0, which the success set and the rest states need; the
        // vertex index is stored in 16 bits in the transition tables.
        for (field, n) in [
            ("xy_points", self.xy_points),
            ("vel_points", self.vel_points),
        ] {
            check(field, n >= 3 && n % 2 == 1 && n <= 101, || {
                format!("expected an odd count in 3..=101, found {n}")
            })?;
        }
        let vertices = self.xy_points.pow(2) * self.vel_points.pow(2);
        check("xy_points", vertices <= usize::from(u16::MAX) + 1, || {
            format!("the 4-D grid has {vertices} vertices, at most 65536 are supported")
        })?;
        check("grid_power", (1..=6).contains(&self.grid_power), || {
            format!("expected 1..=6, found {}", self.grid_power)
        })?;
        check("mc_samples", (1..=1000).contains(&self.mc_samples), || {
            format!("expected 1..=1000, found {}", self.mc_samples)
        })?;
        check(
            "time_samples",
            (1..=10_000).contains(&self.time_samples),
            || format!("expected 1..=10000, found {}", self.time_samples),
        )?;
        check("uf_max_sweeps", self.uf_max_sweeps >= 1, || {
            "expected at least 1 sweep".to_string()
        })?;
        check("rhc_horizon", (1..=200).contains(&self.rhc_horizon), || {
            format!("expected 1..=200 steps, found {}", self.rhc_horizon)
        })
    }

    /// SHA-256 (hex) of the canonical serialisation; policy files carry it to refuse a file
    /// solved with other parameters.
    pub fn hash_hex(&self) -> String {
        let canonical = serde_json::to_string(self).unwrap_or_default();
        let digest = Sha256::digest(canonical.as_bytes());
        digest.iter().map(|b| format!("{b:02x}")).collect()
    }

    /// SHA-256 (hex) of the parameters that change a solved policy set: the online-only ones
    /// (`max_drone_speed`, `max_car_speed`, `valid_flight_edge_dist_ratio`, `time_samples`,
    /// `car_time_std`, `betas`, `rhc_horizon`, `cf_edge_cost`, `cf_miss_cost`,
    /// `board_on_forecast`) are left out, so tuning them does not force a re-solve.
    pub fn solver_hash_hex(&self) -> String {
        let paper = Params::paper();
        Params {
            max_drone_speed: paper.max_drone_speed,
            max_car_speed: paper.max_car_speed,
            valid_flight_edge_dist_ratio: paper.valid_flight_edge_dist_ratio,
            time_samples: paper.time_samples,
            car_time_std: paper.car_time_std,
            betas: Vec::new(),
            rhc_horizon: paper.rhc_horizon,
            cf_edge_cost: paper.cf_edge_cost,
            cf_miss_cost: paper.cf_miss_cost,
            board_on_forecast: paper.board_on_forecast,
            ..self.clone()
        }
        .hash_hex()
    }

    fn v02(&self) -> bool {
        self.fidelity == Fidelity::DreamrV02
    }

    /// The search prices CF edges with the expected cost and the beta test uses the forecast
    /// miss probability (corrected fidelity with `cf_edge_cost = "expected"`).
    pub fn expected_cf_edges(&self) -> bool {
        !self.v02() && self.cf_edge_cost == CfEdgeCost::Expected
    }

    /// The agent boards on the forecast of the car's arrival and waits for a late car: it sends
    /// BOARD once the drone is at rest on the waypoint and the car may come within the step, and
    /// after a BOARD the car was not there for, it keeps the connection while the car has not
    /// passed the waypoint. The v0.2 code (and the paper) board only when the ETA is due and
    /// replan after any failed BOARD. Set by `board_on_forecast = true` (corrected fidelity).
    pub fn boards_on_forecast(&self) -> bool {
        self.board_on_forecast && !self.v02()
    }

    /// D_k histogram bin weights reversed, as the authors' code (section 4.5, bug 14.1).
    pub fn reversed_time_bins(&self) -> bool {
        self.v02()
    }

    /// The flight-edge feasibility filter of v0.2, `speed_limit` x dt > ratio x the larger axis
    /// offset (section 7.3 step 5); otherwise a per-axis rest-to-rest minimum-time test.
    pub fn per_axis_speed_feasibility(&self) -> bool {
        self.v02()
    }

    /// Ride edges, the out-of-horizon extra time and the heuristic carry the time weight
    /// (1 - alpha) as in the paper (divergences 13.2, 13.3, weakness 14.25).
    pub fn alpha_scaled_time_terms(&self) -> bool {
        self.fidelity == Fidelity::Corrected
    }

    /// The authors' hover test (small displacement and small next speed) whose 500 replaces
    /// the distance term; otherwise the paper's speed test added to it (divergence 13.4).
    pub fn reference_hover_test(&self) -> bool {
        self.v02()
    }

    /// The energy weight of the out-of-horizon CF solve: v0.2 solved it with the code's default
    /// alpha_c = 0.5 whatever the alpha asked (bug 14.3), which is the paper's 0.5 too.
    pub fn out_of_horizon_alpha(&self, alpha: f64) -> f64 {
        if self.v02() { 0.5 } else { alpha }
    }

    /// The riding policy is the argmax of the riding MDP's D-mixture with v0.2's
    /// terminal-cost-free out-of-horizon values, so a ride whose alight ETA is beyond the
    /// horizon hops off at once (section 6, bug 14.4); otherwise the paper's rule (stay until
    /// the ETA is due, then alight).
    pub fn riding_mdp(&self) -> bool {
        self.v02()
    }

    /// The periodic replanning period the fidelity asks for, s: none in v0.2 (event-driven
    /// only, section 7.8), the paper's Delta T (50 s, HEAD's value) otherwise.
    pub fn default_replan_period(&self) -> Option<f64> {
        if self.v02() { None } else { Some(50.0) }
    }

    /// Boarding tolerance of the simulator, as a multiple of the success radius, when the
    /// feed gives only epoch positions: 1 in v0.2; 2 when corrected, because three samples 5 s
    /// apart rarely catch a 20 m/s car within 25 m of its waypoint.
    pub fn board_radius_mult(&self) -> f64 {
        if self.v02() { 1.0 } else { 2.0 }
    }

    /// UF value iteration as the LAVI solver of v0.2 ran it: in-place sweeps in vertex order
    /// from V = 0, at most 100 (section 5), which stop short of convergence; otherwise the
    /// accelerated iteration of `mdp::uf` run to `uf_tolerance` (same fixed point).
    pub fn lavi_uf(&self) -> bool {
        self.v02()
    }

    /// Number of control actions (accelerations), 49 for the paper.
    pub fn num_controls(&self) -> usize {
        self.accel_values * self.accel_values
    }
}

fn check(
    field: &'static str,
    ok: bool,
    reason: impl FnOnce() -> String,
) -> Result<(), ParamsError> {
    if ok {
        Ok(())
    } else {
        Err(ParamsError::Invalid {
            field,
            reason: reason(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn paper_values_in_si() {
        let p = Params::paper();
        assert_relative_eq!(p.accel_limit, 1.0);
        assert_relative_eq!(p.accel_noise_std, 0.05);
        assert_relative_eq!(p.speed_limit, 10.0);
        assert_relative_eq!(p.board_radius, 25.0);
        assert_relative_eq!(p.board_speed, 4.0);
        assert_relative_eq!(p.flight_coefficient, 1.0);
        assert_relative_eq!(p.hover_speed, 0.25);
        assert_relative_eq!(p.max_car_speed, 35.0);
        assert_eq!(p.num_controls(), 49);
        assert_eq!(p.fidelity, Fidelity::Corrected);
        p.validate().unwrap();
        Params::small_test().validate().unwrap();
    }

    #[test]
    fn toml_round_trip_and_hash() {
        let p = Params {
            fidelity: Fidelity::DreamrV02,
            ..Params::paper()
        };
        let q = Params::from_toml_str(&p.to_toml_string()).unwrap();
        assert_eq!(p, q);
        assert_eq!(p.hash_hex(), q.hash_hex());
        assert_ne!(p.hash_hex(), Params::paper().hash_hex());
        assert_eq!(p.hash_hex().len(), 64);
        let tuned = Params {
            car_time_std: 4.0,
            betas: vec![0.5],
            ..p.clone()
        };
        assert_eq!(tuned.solver_hash_hex(), p.solver_hash_hex());
        assert_ne!(tuned.hash_hex(), p.hash_hex());
        let resampled = Params {
            mc_samples: 10,
            ..p.clone()
        };
        assert_ne!(resampled.solver_hash_hex(), p.solver_hash_hex());
    }

    #[test]
    fn invalid_values_are_named() {
        let err = Params::from_toml_str("xy_points = 18").unwrap_err();
        assert!(err.to_string().contains("xy_points"), "{err}");
        let err = Params::from_toml_str("timestep = -1.0").unwrap_err();
        assert!(err.to_string().contains("timestep"), "{err}");
        let err = Params::from_toml_str("betas = [1.5]").unwrap_err();
        assert!(err.to_string().contains("betas"), "{err}");
        let err = Params::from_toml_str("horizn = 3").unwrap_err();
        assert!(err.to_string().contains("horizn"), "{err}");
        let err = Params::from_toml_str("fidelity = \"v02\"").unwrap_err();
        assert!(err.to_string().contains("fidelity"), "{err}");
        // The old name says what to use instead.
        let err = Params::from_toml_str("fidelity = \"reference\"").unwrap_err();
        assert!(err.to_string().contains("dreamrhhp-v0.2"), "{err}");
        let p = Params::from_toml_str("fidelity = \"dreamrhhp-v0.2\"").unwrap();
        assert!(p.to_toml_string().contains("fidelity = \"dreamrhhp-v0.2\""));
        assert_ne!(p.solver_hash_hex(), Params::paper().solver_hash_hex());
    }

    #[test]
    fn load_reports_the_path() {
        let err = Params::load(Path::new("/nonexistent/params.toml")).unwrap_err();
        assert!(
            err.to_string().contains("/nonexistent/params.toml"),
            "{err}"
        );
    }
}
