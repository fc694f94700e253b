//! SUMO co-simulation bridge: network model, frames, routes to timed waypoints with ETAs, and the co-simulation loop.
