//! Integration tests against a real SUMO: one binary, one module per area.
//!
//! A missing SUMO is a visible skip locally and a failure with `REQUIRE_SUMO=1` (CI); see
//! [`support::sumo`].

mod bridge;
mod cli;
mod faults;
mod gui;
mod networks;
mod offline;
mod runs;
mod scenarios;
mod support;
mod sweep;
mod tidy;
mod traci;
