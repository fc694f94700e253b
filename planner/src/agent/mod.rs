//! Agents: the HHP agent (Algorithm 1) and the direct-flight baseline.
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

pub use direct::DirectAgent;
pub use hhp::{AgentConfig, HhpAgent, SearchRecord, Target};

#[cfg(test)]
mod tests;
