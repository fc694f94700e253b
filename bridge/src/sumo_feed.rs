//! The SUMO-backed [`TransitFeed`]: the only place in the bridge that talks to SUMO.
//!
//! Each epoch SUMO advances at its own step length (default 1 s) to the next epoch boundary;
//! every step's vehicle states arrive with the step reply (one all-vehicles context subscription
//! plus a simulation subscription for arrivals and teleports), so a step is one round trip. New or
//! rerouted vehicles cost one batched round trip for their routes, and the epoch one more for the
//! travel times of every edge ahead; requests (cooperative pickup stops, the drone POI) go in one
//! batch before the next step. Everything else is the pure [`Fleet`].
//!
//! With a core each for SUMO and the bridge, the next step of an epoch is sent before a step's
//! observations are fed to the fleet (the routes they may need are fetched first, at that
//! step's state), so SUMO steps on one core while the fleet works on the other; SUMO gets the same commands in the same order as
//! without it, so the outputs are the same (see `SumoFeed::step_to`).
//!
//! The all-vehicles result takes traci-client's typed fast path (`subscribe_all_vehicles_table`):
//! one pass over the reply into columns, ids and route ids left as bytes that the fleet compares
//! with what it knows, so a step validates no string it has seen before.

use crate::fleet::{Fleet, FleetEvent, RawObs, StepEvents};
use crate::frames::Frames;
use crate::net::{EdgeIdx, Network};
use crate::waypoints::WaypointConfig;
use dreamr_planner::feed::{Epoch, FeedError, FeedRequest, TransitFeed, Vec2};
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};
use traci_client::proto::constants as c;
use traci_client::proto::{Color, Column, Pos2D, StrColumn, TableView};
use traci_client::vars::{edge, simulation, vehicle};
use traci_client::{
    Batch, BatchReply, ClientError, Domain, Handle, LaunchOptions, Simulation, StopRequest,
    SubscriptionKey,
};

/// The traffic-light domain (traci-client has no table for it yet).
pub const TRAFFIC_LIGHT: Domain = Domain {
    get: c::CMD_GET_TL_VARIABLE,
    get_response: c::RESPONSE_GET_TL_VARIABLE,
    set: c::CMD_SET_TL_VARIABLE,
    subscribe: c::CMD_SUBSCRIBE_TL_VARIABLE,
    subscribe_response: c::RESPONSE_SUBSCRIBE_TL_VARIABLE,
    context: c::CMD_SUBSCRIBE_TL_CONTEXT,
    context_response: c::RESPONSE_SUBSCRIBE_TL_CONTEXT,
};
/// A light's current phase index.
pub const TL_PHASE: traci_client::Var<i32> =
    traci_client::Var::new(TRAFFIC_LIGHT, c::TL_CURRENT_PHASE);
/// When (SUMO time, s) the light switches next.
pub const TL_NEXT_SWITCH: traci_client::Var<f64> =
    traci_client::Var::new(TRAFFIC_LIGHT, c::TL_NEXT_SWITCH);

/// Vehicle variables subscribed for every vehicle at every step (the fast-path table's columns).
pub fn obs_columns() -> [Column; 7] {
    [
        Column::of(vehicle::POSITION),
        Column::of(vehicle::ANGLE),
        Column::of(vehicle::SPEED),
        Column::of(vehicle::ROAD_ID),
        Column::of(vehicle::LANE_POSITION),
        Column::of(vehicle::ROUTE_INDEX),
        Column::of(vehicle::ROUTE_ID),
    ]
}

/// Simulation variables subscribed at every step: the time, and the step's arrivals and
/// teleports.
pub fn step_event_vars() -> [u8; 3] {
    [
        c::VAR_TIME,
        c::VAR_ARRIVED_VEHICLES_IDS,
        c::VAR_TELEPORT_STARTING_VEHICLES_IDS,
    ]
}

/// How the SUMO feed runs.
#[derive(Debug, Clone)]
pub struct FeedConfig {
    /// Seconds between planner epochs.
    pub epoch_duration: f64,
    /// SUMO seconds simulated before epoch 0, so the network has traffic when the drone starts.
    pub warmup: f64,
    /// The feed ends this many seconds after epoch 0 (traffic or not).
    pub horizon: f64,
    /// Waypoint placement.
    pub waypoints: WaypointConfig,
    /// Cooperative pickups: a car asked to pick the drone up stops this long at the waypoint.
    pub pickup_stop: Option<f64>,
    /// Run `sumo-gui` (with the drone shown, see `drone_poi`).
    pub gui: bool,
    /// Keep a POI named `drone` at the drone's position (sumo-gui shows it; set with `gui`).
    pub drone_poi: bool,
    /// Extra SUMO arguments (its own outputs on request, `--seed`, ...).
    pub sumo_args: Vec<OsString>,
    /// Where SUMO's log goes (default: a temp file).
    pub log_path: Option<PathBuf>,
    /// Pin SUMO to CPU 1 and the thread driving the feed to CPU 0 (Linux, `taskset`; opt-in,
    /// see [`pin_cpus`]).
    pub pin_cpus: bool,
}

impl Default for FeedConfig {
    fn default() -> Self {
        FeedConfig {
            epoch_duration: 5.0,
            warmup: 120.0,
            horizon: 1800.0,
            waypoints: WaypointConfig::default(),
            pickup_stop: None,
            gui: false,
            drone_poi: false,
            sumo_args: Vec::new(),
            log_path: None,
            pin_cpus: false,
        }
    }
}

/// A failure of the SUMO feed.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// SUMO could not be started.
    #[error("cannot start sumo: {0}")]
    Launch(#[from] traci_client::LaunchError),
    /// SUMO died or stopped answering during the run.
    #[error("sumo died at simulation time {time:.0} s ({cause}); last lines of its log {}: {}", log.display(), last_lines.join(" | "))]
    SumoDied {
        /// SUMO time of the last completed step.
        time: f64,
        /// What the client saw.
        cause: ClientError,
        /// SUMO's `Error:` lines, or its last lines.
        last_lines: Vec<String>,
        /// The log file.
        log: PathBuf,
    },
    /// SUMO rejected a command the bridge needs.
    #[error("sumo: {0}")]
    Sumo(String),
}

impl From<BridgeError> for FeedError {
    fn from(e: BridgeError) -> Self {
        FeedError(e.to_string())
    }
}

/// Where the feed's wall time went (for the benchmark).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FeedTimings {
    /// Waiting for `simulationStep` round trips (SUMO stepping and serving the subscriptions,
    /// the reply's bytes on the socket).
    pub sumo_step: Duration,
    /// The bridge's own cost in epochs: the wall time of `next_epoch` minus the time a request
    /// was outstanding at SUMO (`Client::sumo_busy`): the time SUMO waited for the bridge
    /// (decoding the replies, the fleet, the epoch, encoding and decoding the batches), its
    /// work while SUMO steps (see `overlapped`) not counted.
    pub bridge: Duration,
    /// The bridge's work done while SUMO stepped (a step's observations fed after the next
    /// step was sent): `bridge` plus this is the wall time of `next_epoch` minus every wait
    /// on the socket, the whole of the bridge's work.
    pub overlapped: Duration,
    /// Waiting for the other round trips: routes of new vehicles, travel times, requests.
    pub queries: Duration,
    /// The bridge's own cost in the last epoch (as `bridge`).
    pub last_bridge: Duration,
    /// The bridge's whole work in the last epoch (`bridge` plus `overlapped`).
    pub last_work: Duration,
    /// Part of the whole work (`bridge` + `overlapped`): decoding the step replies (the
    /// fast-path table, the event lists).
    pub decode: Duration,
    /// Part of the whole work (`bridge` + `overlapped`): the fleet's per-step update
    /// (`observe_step`, new routes' waypoints).
    pub observe: Duration,
    /// Part of the whole work (`bridge` + `overlapped`): building the epoch (ETAs along
    /// every route, the ETA tracker).
    pub epoch: Duration,
    /// SUMO steps in epochs, and how many of them were sent before the last step's
    /// observations were fed (all but each epoch's last).
    pub steps: u32,
    /// See `steps`.
    pub steps_sent_early: u32,
    /// Routes fetched before sending a step (`Fleet::may_need_routes`), and how many of them
    /// the fleet then asked for.
    pub routes_prefetched: u32,
    /// See `routes_prefetched`.
    pub routes_used: u32,
    /// Cars whose ETAs were computed while SUMO answered the travel-time queries (of
    /// `vehicle_epochs`).
    pub routes_early: u64,
    /// Epochs produced.
    pub epochs: u32,
    /// Sum over epochs of the number of active vehicles.
    pub vehicle_epochs: u64,
}

/// A vehicle's route as fetched: (SUMO id, (edge ids, length) or SUMO's error).
type FetchedRoute = (String, Result<(Vec<String>, f64), String>);

/// The SUMO-backed transit feed.
#[derive(Debug)]
pub struct SumoFeed {
    sim: Simulation,
    /// Whether SUMO gets its next command before a step's observations are fed (see
    /// `step_to`): only with a core for each, since on one core SUMO and the fleet take
    /// turns anyway and the interleaving costs cache misses. Same outputs either way.
    overlap: bool,
    fleet: Fleet,
    cfg: FeedConfig,
    step_length: f64,
    /// SUMO time now, and at epoch 0.
    sumo_time: f64,
    t0: f64,
    /// Before the warm-up step's reply: `t0` is the SUMO time that reply brings, so the
    /// warm-up's observations are at episode time 0 like epoch 0 (they were at the warm-up's
    /// length, after which the first step's time went back to 1 s: passes in that step got
    /// times interpolated between the two, and a car standing then counted negative seconds).
    warming: bool,
    all: SubscriptionKey,
    simsub: SubscriptionKey,
    requests: Vec<FeedRequest>,
    poi: bool,
    started: bool,
    ended: bool,
    events: Vec<(f64, FleetEvent)>,
    /// Events already scanned for renames.
    renames_seen: usize,
    /// Every traffic light's phase and next-switch queries, and their handles.
    lights: Batch,
    light_handles: Vec<(Handle<i32>, Handle<f64>)>,
    /// The lights' queries sent after the epoch's last step, their answers not read yet.
    lights_sent: Option<Batch>,
    /// Per network edge, whether its travel time is being fetched (all false between epochs).
    fetching: Vec<bool>,
    /// The edges ahead (the buffer kept from epoch to epoch).
    ahead: Vec<crate::net::EdgeIdx>,
    timings: FeedTimings,
}

fn client_err(e: ClientError) -> BridgeError {
    BridgeError::Sumo(e.to_string())
}

impl SumoFeed {
    /// Starts SUMO on `sumocfg` (whose network is `net`), subscribes, and warms up.
    pub fn start(
        sumo: &dreamr_networks::sumo::Sumo,
        sumocfg: &Path,
        net: Arc<Network>,
        cfg: FeedConfig,
    ) -> Result<Self, BridgeError> {
        let frames = Frames::new(&net.location).map_err(|e| BridgeError::Sumo(e.to_string()))?;
        let binary = sumo.binary(if cfg.gui { "sumo-gui" } else { "sumo" });
        let mut opts = LaunchOptions::new(binary)
            .env("SUMO_HOME", &sumo.home)
            .config(sumocfg);
        opts.gui = cfg.gui;
        opts.log_path = cfg.log_path.clone();
        opts.args
            .extend(["--no-step-log".into(), "--duration-log.disable".into()]);
        opts.args.extend(cfg.sumo_args.iter().cloned());
        let mut sim = traci_client::launch(&opts)?;
        // Read before pinning (which leaves this thread one core, SUMO the other).
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let overlap = cfg.pin_cpus || cores > 1;
        if cfg.pin_cpus {
            pin_cpus(sim.process.pid());
        }
        let client = sim.client();
        let step_length = client.get(simulation::DELTA_T, "").map_err(client_err)?;
        let all = client
            .subscribe_all_vehicles_table(&obs_columns())
            .map_err(client_err)?;
        let simsub = client
            .subscribe(Domain::SIMULATION, "", &step_event_vars())
            .map_err(client_err)?;
        let mut lights = Batch::new();
        let light_handles = net
            .signals
            .iter()
            .map(|s| {
                (
                    lights.get(TL_PHASE, &s.id),
                    lights.get(TL_NEXT_SWITCH, &s.id),
                )
            })
            .collect();
        let fleet = Fleet::new(net, frames, cfg.waypoints);
        let mut feed = SumoFeed {
            sim,
            overlap,
            fleet,
            cfg,
            step_length,
            sumo_time: 0.0,
            t0: 0.0,
            warming: true,
            all,
            simsub,
            requests: Vec::new(),
            poi: false,
            started: false,
            ended: false,
            events: Vec::new(),
            renames_seen: 0,
            lights,
            light_handles,
            lights_sent: None,
            fetching: Vec::new(),
            ahead: Default::default(),
            timings: FeedTimings::default(),
        };
        let warm = feed.cfg.warmup.max(feed.step_length);
        feed.step_to(false, warm, warm, false)?;
        Ok(feed)
    }

    /// The fleet (ETA tracker, positions, network, frames).
    pub fn fleet(&self) -> &Fleet {
        &self.fleet
    }

    /// Where the wall time went so far.
    pub fn timings(&self) -> FeedTimings {
        self.timings
    }

    /// SUMO's step length (s).
    pub fn step_length(&self) -> f64 {
        self.step_length
    }

    /// Events so far with their episode times.
    pub fn events(&self) -> &[(f64, FleetEvent)] {
        &self.events
    }

    /// The TraCI client, to script a scenario (reroute, remove a vehicle) between epochs.
    pub fn sumo_client(&mut self) -> &mut traci_client::Client {
        self.sim.client()
    }

    /// The SUMO process id (tests kill it to check the error path).
    pub fn sumo_pid(&self) -> u32 {
        self.sim.process.pid()
    }

    /// SUMO's log file.
    pub fn log_path(&self) -> &Path {
        self.sim.process.log_path()
    }

    /// Closes the connection and waits for SUMO to exit (so its outputs are complete).
    pub fn close(self) -> Result<(), BridgeError> {
        self.sim.close().map_err(client_err)
    }

    fn died(&mut self, cause: ClientError) -> BridgeError {
        // Give a dying SUMO a moment to finish writing its log.
        let _ = self
            .sim
            .process
            .wait_or_kill(std::time::Duration::from_millis(500));
        let log = self.sim.process.log_path().to_path_buf();
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        let last_lines = traci_client::launcher::error_lines(&text);
        BridgeError::SumoDied {
            time: self.sumo_time,
            cause,
            last_lines,
            log,
        }
    }

    /// One SUMO step to `target` (0 = one step; its reply only received when `sent`: then
    /// the step before sent it), with the observations fed to the fleet. Before they are fed
    /// (with `overlap`), SUMO gets its next command so that it works while the fleet does: the next step when
    /// another step of the epoch follows (SUMO time short of `epoch_end`), else, when
    /// `lights_after` (the epoch's last step), the traffic lights' queries of
    /// [`Self::times_and_epoch`]. The routes the fleet may ask for are fetched before that, at
    /// this step's state, as always. Returns whether the next step was sent.
    ///
    /// SUMO gets the same commands in the same order either way (only reads come between two
    /// steps, the lights' and the edges' queries in two batches instead of one), and the fleet
    /// the same calls in the same order, so the outputs are the same.
    fn step_to(
        &mut self,
        sent: bool,
        target: f64,
        epoch_end: f64,
        lights_after: bool,
    ) -> Result<bool, BridgeError> {
        let clock = Instant::now();
        let waited = self.sim.client().io_wait();
        let got = if sent {
            self.sim.client().recv_step().map(drop)
        } else {
            self.sim.client().simulation_step(target).map(drop)
        };
        if let Err(e) = got {
            return Err(self.died(e));
        }
        let step_wait = self.sim.client().io_wait() - waited;
        let ev = self.step_events();
        if self.warming {
            self.t0 = self.sumo_time;
            self.warming = false;
        }
        let t = self.sumo_time - self.t0;
        let more = self.sumo_time + 1e-6 < epoch_end;
        let sends_step = self.overlap && more;
        let early = self.overlap && (more || lights_after);
        let mut fetched = Vec::new();
        if early {
            let client: &traci_client::Client = self.sim.client();
            let table = self.all.table(client.results()).and_then(ObsColumns::new);
            let obs = table.iter().flat_map(ObsColumns::rows);
            let ids = self.fleet.may_need_routes(obs, &ev);
            if !ids.is_empty() {
                fetched = self.route_data(&ids)?;
            }
            self.timings.routes_prefetched += ids.len() as u32;
            let res = if sends_step {
                self.timings.steps_sent_early += 1;
                self.sim.client().send_step(0.0)
            } else {
                let mut lights = self.lights.clone();
                let res = self.sim.client().send_batch(&mut lights);
                self.lights_sent = Some(lights);
                res
            };
            if let Err(e) = res {
                return Err(self.died(e));
            }
        }
        let decoded = Instant::now();
        let client: &traci_client::Client = self.sim.client();
        let table = self.all.table(client.results()).and_then(ObsColumns::new);
        let obs = table.iter().flat_map(ObsColumns::rows);
        let needed = self.fleet.observe_step(t, obs, &ev);
        let io = self.sim.client().io_wait() - waited;
        self.timings.sumo_step += step_wait;
        self.timings.decode += (decoded - clock).saturating_sub(io);
        self.timings.observe += decoded.elapsed();
        if !needed.is_empty() {
            let ids: Vec<String> = needed.into_iter().map(|n| n.id).collect();
            if early {
                self.timings.routes_used += ids.len() as u32;
                self.set_fetched(&ids, &mut fetched, t);
            } else {
                let routes = self.route_data(&ids)?;
                self.set_routes(routes, t);
            }
        }
        for e in self.fleet.take_events() {
            self.events.push((t, e));
        }
        Ok(sends_step)
    }

    /// The step's arrivals and teleports from the last reply; sets `sumo_time` from it.
    fn step_events(&mut self) -> StepEvents {
        let mut ev = StepEvents::default();
        let client: &traci_client::Client = self.sim.client();
        if let Some(s) = self.simsub.find(client.results()).and_then(|s| s.object()) {
            self.sumo_time = s
                .get(simulation::TIME)
                .unwrap_or(self.sumo_time + self.step_length);
            ev.arrived = s
                .get(simulation::ARRIVED_IDS)
                .map(|l| l.to_vec())
                .unwrap_or_default();
            ev.teleport_start = s
                .get(simulation::TELEPORT_STARTING_IDS)
                .map(|l| l.to_vec())
                .unwrap_or_default();
        }
        ev
    }

    /// Sets the routes of `ids` (in that order) from those fetched before the next step was
    /// sent; `may_need_routes` fetched a superset, so each is there.
    fn set_fetched(&mut self, ids: &[String], fetched: &mut Vec<FetchedRoute>, t: f64) {
        let mut ordered = Vec::with_capacity(ids.len());
        for id in ids {
            match fetched.iter().position(|f| &f.0 == id) {
                Some(i) => ordered.push(fetched.swap_remove(i)),
                // Not reachable by `may_need_routes`' contract; said loudly should it happen.
                None => tracing::error!("vehicle {id}: route needed but not fetched"),
            }
        }
        self.set_routes(ordered, t);
    }

    /// Hands fetched routes to the fleet, in order; a refused one is logged.
    fn set_routes(&mut self, routes: Vec<FetchedRoute>, t: f64) {
        for (id, route) in routes {
            match route {
                Ok((edges, len)) => {
                    if let Err(e) = self.fleet.set_route(&id, &edges, len, t) {
                        tracing::warn!("{e}");
                    }
                }
                Err(e) => tracing::warn!("vehicle {id}: no route: {e}"),
            }
        }
    }

    /// Routes (edge ids) and lengths of `ids` in one round trip, or SUMO's error for each.
    fn route_data(&mut self, ids: &[String]) -> Result<Vec<FetchedRoute>, BridgeError> {
        let mut b = Batch::new();
        let handles: Vec<_> = ids
            .iter()
            .map(|id| (b.get(vehicle::ROUTE, id), b.get(vehicle::LENGTH, id)))
            .collect();
        let reply = match self.sim.client().execute(&mut b) {
            Ok(r) => r,
            Err(e) => return Err(self.died(e)),
        };
        let routes = ids
            .iter()
            .zip(&handles)
            .map(|(id, (r, l))| {
                let route = match (reply.get(*r), reply.get(*l)) {
                    (Ok(list), Ok(len)) => Ok((list.iter().map(str::to_owned).collect(), len)),
                    (Err(e), _) | (_, Err(e)) => Err(e.to_string()),
                };
                (id.clone(), route)
            })
            .collect();
        Ok(routes)
    }

    /// The epoch at `t`, with fresh travel times: SUMO's current travel times of the edges ahead
    /// that the bridge has not learned yet (learned span times replace them, see
    /// [`crate::travel_times`]) and every traffic light's phase and next switch are fetched
    /// first. With `overlap`, the ETAs of the cars whose routes have none of those edges are
    /// computed while SUMO answers (`Fleet::epoch_begin`): the same epoch.
    fn times_and_epoch(&mut self, t: f64) -> Result<Epoch, BridgeError> {
        let mut ahead = std::mem::take(&mut self.ahead);
        self.fleet
            .edges_ahead_into(&mut ahead, |times, e| !times.is_learned(e));
        let t0 = self.t0;
        // The lights' answers: sent after the epoch's last step (see `step_to`), or now, with
        // the edges' queries. Their queries never change: encoded once, copied per epoch.
        let (mut b, lights_now) = match self.lights_sent.take() {
            Some(lights) => {
                let reply = match self.sim.client().recv_batch(&lights) {
                    Ok(r) => r,
                    Err(e) => return Err(self.died(e)),
                };
                record_lights(&self.light_handles, &reply, t0, self.fleet.times_mut());
                (Batch::new(), false)
            }
            None => (self.lights.clone(), true),
        };
        let net = self.fleet.net();
        let handles: Vec<_> = ahead
            .iter()
            .map(|&e| (e, b.get(edge::CURRENT_TRAVEL_TIME, &net.edge(e).id)))
            .collect();
        let mut draft = None;
        // Only once the lights' phases are in: every car's ETAs read them.
        if self.overlap && !lights_now && !b.is_empty() {
            if let Err(e) = self.sim.client().send_batch(&mut b) {
                return Err(self.died(e));
            }
            let fetching = &mut self.fetching;
            fetching.resize(self.fleet.net().edges.len(), false);
            for &e in &ahead {
                fetching[e.0 as usize] = true;
            }
            let begun = Instant::now();
            let fetching = &self.fetching;
            let pending = |e: EdgeIdx| fetching.get(e.0 as usize).copied().unwrap_or(false);
            // Until SUMO has answered: the rest would make SUMO wait, and be counted as
            // hidden when it is not.
            let client: &traci_client::Client = self.sim.client();
            let d = self
                .fleet
                .epoch_begin(t, pending, || client.reply_arrived());
            self.timings.epoch += begun.elapsed();
            self.timings.routes_early += d.computed() as u64;
            draft = Some(d);
        }
        if !b.is_empty() {
            let reply = match draft {
                Some(_) => self.sim.client().recv_batch(&b),
                None => self.sim.client().execute(&mut b),
            };
            let reply = match reply {
                Ok(r) => r,
                Err(e) => return Err(self.died(e)),
            };
            let times = self.fleet.times_mut();
            for (e, h) in handles {
                if let Ok(t) = reply.get(h) {
                    times.set_current(e, t);
                }
            }
            if lights_now {
                record_lights(&self.light_handles, &reply, t0, times);
            }
        }
        for &e in &ahead {
            if let Some(f) = self.fetching.get_mut(e.0 as usize) {
                *f = false;
            }
        }
        self.ahead = ahead;
        let built = Instant::now();
        let epoch = match draft {
            Some(d) => self.fleet.epoch_finish(d),
            None => self.fleet.epoch(t),
        };
        self.timings.epoch += built.elapsed();
        Ok(epoch)
    }

    /// Sends the queued requests in one batch; SUMO's refusals (a stop too close to brake for)
    /// are logged, not fatal.
    fn apply_requests(&mut self) -> Result<(), BridgeError> {
        if self.requests.is_empty() {
            return Ok(());
        }
        let mut b = Batch::new();
        let mut what = Vec::new();
        for r in std::mem::take(&mut self.requests) {
            match r {
                FeedRequest::Pickup { car, waypoint } => {
                    let (Some(dur), Some((veh, edge, pos, lane))) =
                        (self.cfg.pickup_stop, self.fleet.pickup_stop(&car, waypoint))
                    else {
                        continue;
                    };
                    what.push((
                        b.vehicle_set_stop(&veh, &StopRequest::new(edge, pos, lane, dur)),
                        car,
                    ));
                }
                FeedRequest::DronePosition(p) if self.cfg.drone_poi || self.cfg.gui => {
                    self.drone_poi(&mut b, p)
                }
                FeedRequest::DronePosition(_) => {}
            }
        }
        if b.is_empty() {
            return Ok(());
        }
        let reply = match self.sim.client().execute(&mut b) {
            Ok(r) => r,
            Err(e) => return Err(self.died(e)),
        };
        for (h, car) in what {
            if let Err(e) = reply.status(h) {
                tracing::warn!("pickup stop for {car} refused: {e}");
            }
        }
        Ok(())
    }

    fn drone_poi(&mut self, b: &mut Batch, p: Vec2) {
        let xy = self.fleet.frames().planner_to_sumo(p);
        let pos = Pos2D { x: xy[0], y: xy[1] };
        if self.poi {
            b.poi_set_position("drone", pos);
        } else {
            let red = Color {
                r: 230,
                g: 30,
                b: 30,
                a: 255,
            };
            b.poi_add("drone", pos, red, "drone", 100);
            self.poi = true;
        }
    }
}

/// Pins SUMO (process `sumo_pid`, every thread) to CPU 1 and the calling thread to CPU 0, with
/// util-linux's `taskset`; on failure (not Linux, no `taskset`, fewer than two CPUs, CPUs 0
/// and 1 not allowed) it logs a warning and leaves both unpinned.
///
/// Why: SUMO and the bridge take turns (lockstep over the socket), and on one core each
/// evicts the other's data from that core's L1 and L2: the bridge then pays a cache miss for
/// every car it touches. On their own cores each keeps its caches (see the bridge README).
/// Threads this thread starts afterwards inherit CPU 0 only, so this is opt-in.
pub fn pin_cpus(sumo_pid: u32) {
    if std::thread::available_parallelism().map_or(1, |n| n.get()) < 2 {
        tracing::warn!("pinning CPUs: fewer than 2 CPUs available, not pinned");
        return;
    }
    let taskset = |args: &[&str]| {
        std::process::Command::new("taskset")
            .args(args)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    };
    // `/proc/thread-self` links to `<pid>/task/<tid>`.
    let tid = std::fs::read_link("/proc/thread-self")
        .ok()
        .and_then(|p| p.file_name()?.to_str()?.parse::<u32>().ok());
    let pinned = taskset(&["-a", "-p", "-c", "1", &sumo_pid.to_string()])
        && tid.is_some_and(|t| taskset(&["-p", "-c", "0", &t.to_string()]));
    if !pinned {
        tracing::warn!("pinning CPUs: taskset failed (util-linux, Linux only); not pinned");
    }
}

/// The columns of one step's all-vehicles table (the subscription of [`obs_columns`]).
#[derive(Debug, Clone, Copy)]
pub struct ObsColumns<'r> {
    table: TableView<'r>,
    ids: StrColumn<'r>,
    pos: &'r [Pos2D],
    angle: &'r [f64],
    speed: &'r [f64],
    road: StrColumn<'r>,
    lane_pos: &'r [f64],
    index: &'r [i32],
    route: StrColumn<'r>,
}

impl<'r> ObsColumns<'r> {
    /// The columns of `table`, if it has every one of [`obs_columns`].
    pub fn new(table: TableView<'r>) -> Option<Self> {
        Some(ObsColumns {
            ids: table.ids(),
            pos: table.positions(vehicle::POSITION)?,
            angle: table.doubles(vehicle::ANGLE)?,
            speed: table.doubles(vehicle::SPEED)?,
            road: table.strings(vehicle::ROAD_ID)?,
            lane_pos: table.doubles(vehicle::LANE_POSITION)?,
            index: table.ints(vehicle::ROUTE_INDEX)?,
            route: table.strings(vehicle::ROUTE_ID)?,
            table,
        })
    }

    /// The readable rows as observations; a row SUMO answered with an error is logged.
    pub fn rows(&self) -> impl Iterator<Item = RawObs<'r>> + '_ {
        let cols = self.pos.iter().zip(self.angle).zip(self.speed);
        let more = self.lane_pos.iter().zip(self.index);
        cols.zip(more).enumerate().filter_map(
            move |(k, (((p, &angle), &speed), (&lane_pos, &route_index)))| {
                if let Some(e) = self.table.row_error(k) {
                    let id = String::from_utf8_lossy(self.ids.bytes(k));
                    tracing::warn!("vehicle {id}: {e}");
                    return None;
                }
                Some(RawObs {
                    id: self.ids.bytes(k),
                    route_id: self.route.bytes(k),
                    front: [p.x, p.y],
                    angle,
                    speed,
                    // Internal (junction) edges are the ids starting with ':'.
                    on_internal: self.road.bytes(k).first() == Some(&b':'),
                    lane_pos,
                    route_index,
                })
            },
        )
    }
}

/// Every light's phase and next switch (episode time) from their queries' answers.
fn record_lights(
    handles: &[(Handle<i32>, Handle<f64>)],
    reply: &BatchReply<'_>,
    t0: f64,
    times: &mut crate::waypoints::TravelTimes,
) {
    for (k, &(phase, switch)) in handles.iter().enumerate() {
        let state = match (reply.get(phase), reply.get(switch)) {
            (Ok(p), Ok(s)) if p >= 0 => Some((p as usize, s - t0)),
            _ => None,
        };
        if let Some(slot) = times.signals.get_mut(k) {
            *slot = state;
        }
    }
}

impl TransitFeed for SumoFeed {
    fn epoch_duration(&self) -> f64 {
        self.cfg.epoch_duration
    }

    fn next_epoch(&mut self) -> Result<Option<Epoch>, FeedError> {
        if self.ended {
            return Ok(None);
        }
        let clock = Instant::now();
        let waited = self.sim.client().io_wait();
        let busy = self.sim.client().sumo_busy();
        let stepping = self.timings.sumo_step;
        if self.started {
            self.apply_requests()?;
            let target = self.sumo_time + self.cfg.epoch_duration;
            let mut sent = false;
            while sent || self.sumo_time + 1e-6 < target {
                sent = self.step_to(sent, 0.0, target, true)?;
                self.timings.steps += 1;
            }
        }
        self.started = true;
        let t = self.sumo_time - self.t0;
        // The drone's episode runs to the horizon even after SUMO's demand is done.
        if t + 1e-6 >= self.cfg.horizon {
            self.ended = true;
        }
        let epoch = self.times_and_epoch(t)?;
        let waits = self.sim.client().io_wait() - waited;
        let busy = self.sim.client().sumo_busy() - busy;
        let wall = clock.elapsed();
        let own = wall.saturating_sub(busy);
        let work = wall.saturating_sub(waits);
        // Waits outside the steps are the other round trips (requests, routes, travel times).
        self.timings.queries += waits.saturating_sub(self.timings.sumo_step - stepping);
        self.timings.bridge += own;
        self.timings.overlapped += work.saturating_sub(own);
        self.timings.last_bridge = own;
        self.timings.last_work = work;
        self.timings.epochs += 1;
        self.timings.vehicle_epochs += epoch.cars.len() as u64;
        Ok(Some(epoch))
    }

    fn request(&mut self, request: FeedRequest) {
        self.requests.push(request);
    }
}

impl crate::cosim::CosimFeed for SumoFeed {
    fn take_renames(&mut self) -> Vec<(String, String)> {
        let new = &self.events[self.renames_seen..];
        self.renames_seen = self.events.len();
        new.iter()
            .filter_map(|(_, e)| match e {
                FleetEvent::Rerouted { old, new } => Some((old.clone(), new.clone())),
                _ => None,
            })
            .collect()
    }
}
