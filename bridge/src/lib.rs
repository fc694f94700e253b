//! SUMO co-simulation bridge: network model, frames, routes to timed waypoints with ETAs, and
//! the co-simulation loop.
//!
//! Pure parts (no SUMO): [`net`] (the `.net.xml` model), [`frames`] (SUMO x/y, planner frame,
//! lon/lat). The planner never sees SUMO; this crate is the only place that does.

pub mod eta_check;
pub mod eta_prior;
pub mod eta_quality;
pub mod fast_hash;
pub mod feed_core;
pub mod fleet;
pub mod frames;
pub mod gui;
pub mod net;
pub mod ride;
pub mod session;
pub mod sumo_feed;
pub mod svg;
pub mod travel_times;
pub mod waypoints;
