//! Agents: the HHP agent (Algorithm 1), the RHC baseline and the direct-flight baseline, and
//! [`AgentKind`] / [`build`], the one place a command line or a sweep makes any of them.
//!
//! Both implement [`crate::sim::Agent`], a step-wise interface that any loop can drive, the
//! episode simulator ([`crate::sim::run_episode`]) or a co-simulation (the SUMO bridge):
//!
//! ```text
//! let mut agent = HhpAgent::new(policies, AgentConfig::default(), start, goal);
//! agent.observe(&epoch0);                       // epoch 0, before the first action
//! loop {
//!     let action = agent.act(&drone.state, drone.riding.as_deref());  // Accel / Board / Stay / Alight
//!     // ... advance the world one epoch, apply the action (sim::step), then:
//!     agent.observe(&next_epoch);
//! }
//! ```
//!
//! `observe` only updates the agent's graph (no edges are stored); `act` replans when Algorithm 1
//! says so (first call, every `replan_period` seconds, and on events: an abort, a due
//! connection, a mode change, a target that disappeared, no plan) and returns the action of the
//! first macro-action of the current plan. [`HhpAgent::plan`] exposes that plan,
//! [`HhpAgent::target`] where its first macro-action leads (car, waypoint, ETA) and
//! [`HhpAgent::searches`] the timing of every search (for the Table 1 benchmark).
//!
//! ```
//! use std::sync::Arc;
//! use dreamr_planner::agent::{AgentConfig, HhpAgent};
//! use dreamr_planner::dynamics::DroneState;
//! use dreamr_planner::feed::Epoch;
//! use dreamr_planner::global::MacroKind;
//! use dreamr_planner::params::Params;
//! use dreamr_planner::policy::PolicySet;
//! use dreamr_planner::sim::{Action, Agent};
//! let set = Arc::new(PolicySet::build(&Params::small_test(), 0.5, 0.75, &|_| {}).unwrap());
//! let mut agent = HhpAgent::new(set, AgentConfig::default(), [0.0, 0.0], [3000.0, 0.0]);
//! agent.observe(&Epoch { index: 0, time: 0.0, cars: vec![] });
//! // No cars: the plan is the direct flight, and the action an acceleration.
//! assert!(matches!(agent.act(&DroneState::at_rest([0.0, 0.0]), None), Action::Accel(_)));
//! assert_eq!(agent.plan().unwrap().macros.len(), 1);
//! assert_eq!(agent.target().unwrap().kind, MacroKind::UnconstrainedFlight);
//! ```

mod direct;
mod hhp;
mod rhc;

pub use direct::{DirectAgent, HoverAgent};
pub use hhp::{AgentConfig, HhpAgent, HhpLocal, LocalLayer, PlanningAgent, SearchRecord, Target};
pub use rhc::{RhcAgent, RhcLocal};

use std::sync::Arc;

use crate::feed::Vec2;
use crate::global::HhpBounds;
use crate::policy::PolicySet;
use crate::sim::Agent;

/// The agents a run can use (`--agent` on the command line).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AgentKind {
    /// Hierarchical hybrid planning (Algorithm 1).
    Hhp,
    /// The receding-horizon control baseline (paper section V-A).
    Rhc,
    /// Fly straight to the goal with the unconstrained-flight policy.
    Direct,
    /// Hold the start for the whole episode (a traffic-only run; not one of the paper's
    /// methods, so not in [`AgentKind::ALL`]).
    Hover,
}

impl AgentKind {
    /// Every kind, in the order of the paper's comparison.
    pub const ALL: [AgentKind; 3] = [AgentKind::Hhp, AgentKind::Rhc, AgentKind::Direct];

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            AgentKind::Hhp => "hhp",
            AgentKind::Rhc => "rhc",
            AgentKind::Direct => "direct",
            AgentKind::Hover => "hover",
        }
    }

    /// Whether the agent flies with the policy set's beta (only HHP does).
    pub fn uses_beta(self) -> bool {
        self == AgentKind::Hhp
    }
}

impl std::fmt::Display for AgentKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for AgentKind {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .chain([AgentKind::Hover])
            .find(|k| k.name() == s)
            .ok_or_else(|| format!("unknown agent \"{s}\": expected hhp, rhc, direct or hover"))
    }
}

/// A fresh agent of `kind` from `start` to `goal`: HHP on the policy set `set` (with its
/// `bounds`), RHC on the set's parameters and alpha (its policies unused), the direct flight on
/// its UF policy; `cfg.seed` seeds the agent's own RNG.
pub fn build(
    kind: AgentKind,
    set: &Arc<PolicySet>,
    bounds: &Arc<HhpBounds>,
    cfg: AgentConfig,
    start: Vec2,
    goal: Vec2,
) -> Box<dyn Agent + Send> {
    match kind {
        AgentKind::Hhp => Box::new(HhpAgent::with_bounds(
            set.clone(),
            bounds.clone(),
            cfg,
            start,
            goal,
        )),
        AgentKind::Rhc => Box::new(RhcAgent::new(set.params(), set.alpha(), cfg, start, goal)),
        AgentKind::Direct => Box::new(DirectAgent::new(set.clone(), goal, cfg.seed)),
        AgentKind::Hover => Box::new(HoverAgent),
    }
}

#[cfg(test)]
mod tests;
