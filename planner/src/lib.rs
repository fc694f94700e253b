//! HHP planner: drone model, macro-action MDP policies, global time-dependent graph search,
//! agents and the episode simulator. Never depends on SUMO.
//!
//! Frame: metres and seconds throughout (the paper's unit grid is converted at the episode-file
//! boundary, 1 unit = 5 km).

pub mod agent;
pub mod dynamics;
pub mod episode;
pub mod feed;
pub mod global;
pub mod grid;
pub mod mdp;
pub mod params;
pub mod policy;
pub mod rhc;
pub mod sim;
pub mod solver_log;
pub mod synthetic;
