//! Macro-action MDPs solved offline: constrained flight, unconstrained flight, riding.
