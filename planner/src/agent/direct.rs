//! The direct-flight baseline: fly straight to the goal with the UF policy, never ride.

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
