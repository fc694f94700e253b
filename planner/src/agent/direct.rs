//! The direct-flight baseline (fly straight to the goal with the UF policy, never ride), and
//! the hover agent of traffic-only runs.

use std::sync::Arc;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::dynamics::DroneState;
use crate::feed::{Epoch, Vec2};
use crate::policy::PolicySet;
use crate::sim::{Action, Agent, AgentCounters};

/// Flies to the goal with the unconstrained-flight policy (the paper's top-left point).
#[derive(Debug)]
pub struct DirectAgent {
    set: Arc<PolicySet>,
    goal: Vec2,
    rng: ChaCha8Rng,
}

impl DirectAgent {
    /// A baseline agent to `goal`, its RNG seeded with `seed`.
    pub fn new(policies: Arc<PolicySet>, goal: Vec2, seed: u64) -> Self {
        Self {
            set: policies,
            goal,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }
}

impl Agent for DirectAgent {
    fn observe(&mut self, _epoch: &Epoch) {}

    fn act(&mut self, drone: &DroneState, riding: Option<&str>) -> Action {
        if riding.is_some() {
            return Action::Alight;
        }
        Action::Accel(self.set.uf_action(drone, self.goal, &mut self.rng))
    }

    fn counters(&self) -> AgentCounters {
        AgentCounters::default()
    }

    fn mode(&self) -> &'static str {
        "uf"
    }
}

/// Holds its start (zero commanded acceleration: the drone drifts with the dynamics' noise),
/// never rides: a traffic-only run, whose episode lasts its whole horizon, for measuring what
/// the co-simulation does without a drone's plans (ETAs, the bridge's cost).
#[derive(Debug, Default)]
pub struct HoverAgent;

impl Agent for HoverAgent {
    fn observe(&mut self, _epoch: &Epoch) {}

    fn act(&mut self, _drone: &DroneState, riding: Option<&str>) -> Action {
        if riding.is_some() {
            return Action::Alight;
        }
        Action::HOLD
    }

    fn mode(&self) -> &'static str {
        "hover"
    }
}
