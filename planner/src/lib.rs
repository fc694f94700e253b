//! HHP planner: drone model, macro-action MDP policies, global time-dependent graph search,
//! agents and the episode simulator. Never depends on SUMO.

pub mod feed;
