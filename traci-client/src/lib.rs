//! TraCI client for SUMO: a sans-IO codec (`proto`), a blocking client, a launcher and SUMO provisioning (`sumo`).
//!
//! Layers, bottom up:
//! - [`proto`]: pure codec (no IO, no clock): framing, typed values, requests, replies,
//!   subscription results; every decoder total on hostile input.
//! - [`vars`]: typed variable descriptors (`vars::vehicle::SPEED: Var<f64>`), one line per variable.
//! - [`Client`]: blocking TCP client (TCP_NODELAY, one write per message, timeouts) with
//!   [`Batch`]es of many commands per round trip and subscriptions.
//! - [`launcher`]: starts `sumo`/`sumo-gui` on a free port and connects, with SUMO's own error
//!   lines when it fails to start.

#![doc = include_str!("../README.md")]

pub mod batch;
pub mod client;
#[cfg(test)]
mod constants_gen;
pub mod launcher;
pub mod proto;
pub mod scenario;
pub mod snapshot;
pub mod sumo;
pub mod vars;

pub use batch::{Batch, BatchReply, Handle, StopRequest};
pub use client::{Client, ClientError, ClientOptions, StepReply, SubscriptionKey};
pub use launcher::{LaunchError, LaunchOptions, Simulation, launch};
pub use proto::{Domain, Var};
pub use snapshot::{VEHICLE_STATE_VARS, VehicleState};

#[cfg(test)]
pub(crate) mod test_support {
    /// SUMO_HOME for tests that compare against SUMO's files, if SUMO is installed.
    pub fn sumo_home() -> Option<std::path::PathBuf> {
        let sumo = crate::sumo::locate(&crate::sumo::LocateOptions::default()).ok()?;
        let header = sumo.home.join("include/libsumo/TraCIConstants.h");
        header.is_file().then_some(sumo.home)
    }
}
