//! The receding-horizon control (RHC) baseline of the paper (section V-A): HHP's graph search
//! with the nominal edge weights, flight legs flown by re-solving the convex program of
//! [`crate::rhc`] every epoch and applying its first control, BOARD when the connection is due
//! and the drone is in the boarding set (else the connection is missed and the agent replans),
//! rides as HHP's rule (stay until the alight ETA is due, then alight).
//!
//! A solve that fails (Clarabel's status, a non-finite state) is not fatal: the agent flies a
//! braking-aware bang-bang control toward the target for that epoch ([`crate::rhc::fallback_control`]),
//! the trace's mode says `cf-fallback` or `uf-fallback`, and the episode's `fallbacks` counts it.
//!
//! ```
//! use dreamr_planner::agent::{AgentConfig, RhcAgent};
//! use dreamr_planner::dynamics::DroneState;
//! use dreamr_planner::feed::Epoch;
//! use dreamr_planner::params::Params;
//! use dreamr_planner::sim::{Action, Agent};
//! let p = Params::paper();
//! let mut agent = RhcAgent::new(&p, 0.5, AgentConfig::for_params(&p), [0.0, 0.0], [3000.0, 0.0]);
//! agent.observe(&Epoch { index: 0, time: 0.0, cars: vec![] });
//! // No cars: fly toward the goal.
//! let Action::Accel(u) = agent.act(&DroneState::at_rest([0.0, 0.0]), None) else { panic!() };
//! assert!(u[0] > 0.5);
//! ```

use rand_chacha::ChaCha8Rng;

use super::AgentConfig;
use super::hhp::{LocalLayer, PlanningAgent};
use crate::dynamics::DroneModel;
use crate::dynamics::DroneState;
use crate::feed::Vec2;
use crate::global::{Graph, NominalWeights, Plan, Planner, SearchConfig, VertexId};
use crate::params::Params;
use crate::policy::{CfAction, RideAction};
use crate::rhc::{Rhc, RhcConfig, RhcError, fallback_control};

/// RHC's local layer: nominal edge weights and the receding-horizon controller.
#[derive(Debug)]
pub struct RhcLocal {
    params: Params,
    alpha: f64,
    weights: NominalWeights,
    model: DroneModel,
    rhc: Rhc,
    fell_back: bool,
    fallbacks: u32,
    last_error: Option<RhcError>,
}

/// The RHC baseline agent.
pub type RhcAgent = PlanningAgent<RhcLocal>;

impl RhcAgent {
    /// An RHC agent from `start` to `goal` for one parameter set and energy weight `alpha`
    /// (`cfg.beta_test` does not apply: nominal weights have no beta).
    pub fn new(params: &Params, alpha: f64, cfg: AgentConfig, start: Vec2, goal: Vec2) -> Self {
        let local = RhcLocal {
            params: params.clone(),
            alpha,
            weights: NominalWeights::new(params, alpha),
            model: DroneModel::new(params),
            rhc: Rhc::new(RhcConfig::new(params, alpha)),
            fell_back: false,
            fallbacks: 0,
            last_error: None,
        };
        PlanningAgent::with_local(local, cfg, start, goal)
    }

    /// The error of the last solve that fell back, if any.
    pub fn last_solver_error(&self) -> Option<&RhcError> {
        self.local().last_error.as_ref()
    }
}

impl RhcLocal {
    /// The controller's acceleration toward `target` (due in `tau` s, or the goal), or the
    /// fallback control when the solve fails.
    fn fly(&mut self, drone: &DroneState, target: Vec2, tau: Option<f64>) -> Vec2 {
        match self.rhc.solve(drone, target, tau) {
            Ok(sol) => {
                self.fell_back = false;
                sol.accel
            }
            Err(e) => {
                tracing::debug!("RHC solve failed, falling back to bang-bang control: {e}");
                self.fell_back = true;
                self.fallbacks += 1;
                self.last_error = Some(e);
                fallback_control(self.rhc.config(), drone, target)
            }
        }
    }
}

impl LocalLayer for RhcLocal {
    fn params(&self) -> &Params {
        &self.params
    }

    fn alpha(&self) -> f64 {
        self.alpha
    }

    fn plan(
        &self,
        planner: &mut Planner,
        graph: &Graph,
        source: VertexId,
        vel: Vec2,
        search: &SearchConfig,
        _beta_test: bool,
    ) -> Option<Plan> {
        planner.plan(graph, source, vel, &self.weights, search)
    }

    fn cf_action(
        &mut self,
        drone: &DroneState,
        target: Vec2,
        tau: f64,
        _eta_std: Option<f64>,
        _rng: &mut ChaCha8Rng,
    ) -> CfAction {
        self.fell_back = false;
        if tau < self.params.timestep {
            return if self.model.in_success_set(&drone.relative_to(target)) {
                CfAction::Board
            } else {
                CfAction::Missed
            };
        }
        CfAction::Accelerate(self.fly(drone, target, Some(tau)))
    }

    fn uf_action(&mut self, drone: &DroneState, goal: Vec2, _rng: &mut ChaCha8Rng) -> Vec2 {
        self.fly(drone, goal, None)
    }

    fn ride_action(
        &mut self,
        tau: f64,
        _eta_std: Option<f64>,
        _rng: &mut ChaCha8Rng,
    ) -> RideAction {
        if tau < self.params.timestep {
            RideAction::Alight
        } else {
            RideAction::Stay
        }
    }

    fn fell_back(&self) -> bool {
        self.fell_back
    }

    fn fallbacks(&self) -> u32 {
        self.fallbacks
    }
}
