//! Macro-action MDPs solved offline: constrained flight, unconstrained flight, riding.
//!
//! [`transitions`] samples the dynamics once per (grid vertex, control); [`cf`] solves the
//! constrained-flight MDPs by lock-stepped backward induction over that table, [`uf`] the
//! unconstrained-flight MDP by value iteration, and [`ride`] the small riding MDP. The
//! [`crate::policy`] module assembles them into policy sets.

pub mod cf;
pub mod ride;
pub mod transitions;
pub mod uf;
