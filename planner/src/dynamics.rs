//! Drone model: the clamped 2-D double integrator with Gaussian acceleration noise, and its energy and time cost.
