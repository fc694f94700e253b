//! A TraCI client for SUMO 1.28 (TraCI API 22) in pure Rust.
//!
//! Layers, bottom up:
//! - [`proto`]: the sans-IO codec (no IO, no clock, no threads): framing, typed values,
//!   requests, replies, subscription results, and a typed fast path that decodes the
//!   all-vehicles result straight into columns ([`proto::Table`]). Every decoder is total on
//!   hostile input: malformed bytes are an error naming what was expected, never a panic.
//! - [`vars`]: typed variable descriptors (`vars::vehicle::SPEED: Var<f64>`), one line per
//!   variable; [`proto::constants`] is SUMO's `TraCIConstants.h` (see [`constants_gen`]).
//! - [`Batch`]: any number of commands in one message, answered in one reply, each command with
//!   its own typed result or error (a vehicle that just left does not fail the others).
//! - [`Client`]: the blocking connection (TCP_NODELAY, one write per message, timeouts). After
//!   an IO error or a timeout it refuses every further call ([`ClientError::Broken`]) rather
//!   than read half a message. A step, a batch or any framed message can be sent ahead and its
//!   reply received later, so the caller works while SUMO does.
//! - [`launcher`]: starts a given `sumo` or `sumo-gui` binary on a free port, captures its log,
//!   reports SUMO's own `Error:` lines when it fails to start, and kills it on drop.
//!
//! ```no_run
//! use traci_client::vars::{simulation, vehicle};
//! use traci_client::{Batch, LaunchOptions, launch};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! // `sumo -c scenario.sumocfg --remote-port <free port>`, its output in a log file.
//! let mut sim = launch(&LaunchOptions::new("sumo").config("scenario.sumocfg"))?;
//! let client = sim.client();
//! // Every vehicle's speed with each step, in one all-vehicles subscription.
//! let all = client.subscribe_all_vehicles(&[traci_client::proto::constants::VAR_SPEED])?;
//! let results = client.simulation_step(0.0)?;
//! for v in all.find(results).iter().flat_map(|s| s.objects()) {
//!     println!("{} drives at {} m/s", v.id(), v.get(vehicle::SPEED)?);
//! }
//! // Many reads in one round trip, each with its own result.
//! let ids = client.get(vehicle::ID_LIST, "")?;
//! let mut batch = Batch::new();
//! let routes: Vec<_> = ids.iter().map(|id| batch.get(vehicle::ROUTE, id)).collect();
//! let time = batch.get(simulation::TIME, "");
//! let reply = client.execute(&mut batch)?;
//! for (id, route) in ids.iter().zip(routes) {
//!     println!("{id} at {} s: {} edges", reply.get(time)?, reply.get(route)?.len());
//! }
//! sim.close()?;
//! # Ok(()) }
//! ```

pub mod batch;
pub mod client;
pub mod constants_gen;
pub mod launcher;
pub mod proto;
pub mod vars;

pub use batch::{Batch, BatchReply, Handle, StopRequest};
pub use client::{Client, ClientError, ClientOptions, StepReply, SubscriptionKey};
pub use launcher::{LaunchError, LaunchOptions, Simulation, launch, launch_with};
pub use proto::{Domain, Var};
