//! `dreamr sweep`: methods x alphas x episodes on the synthetic grid, on episode files or on a
//! SUMO network, resumable and shardable; the pieces the commands are built from.

pub mod config;
pub mod method;
pub mod store;
pub mod tasks;
