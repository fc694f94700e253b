//! The SUMO feed's core: a state machine that builds every message the feed sends SUMO and
//! takes SUMO's replies as bytes, with no IO and no clock (quinn's `proto`/`endpoint` split;
//! the driver that owns the socket is [`crate::sumo_feed`]).
//!
//! The driver asks [`FeedCore::poll`] what to do next and does it: send a message
//! ([`Next::Send`], with [`Query`] saying what it is), receive the reply and hand it to
//! [`FeedCore::handle`] ([`Next::Recv`]), run the fleet's work ([`Next::Work`], or the
//! optional [`Next::Prefetch`] while SUMO answers), or take the epoch ([`Next::Epoch`]).
//! Each epoch: the queued requests (pickup stops, the drone's POI), then every SUMO step to the
//! epoch boundary (one round trip each: every vehicle's state and the step's arrivals and
//! teleports come as subscription results), the routes of the vehicles that appeared or
//! changed route, with their planned stops (at that step's state, before the next step), the traffic lights' phases and
//! the travel times of the unlearned edges ahead; then the epoch (the pure [`Fleet`]).
//!
//! [`Overlap`] decides only *when* the work is done, never what is sent: with it on, SUMO gets
//! its next message (the next step, the lights' queries) before the fleet works on a step, and
//! the ETAs that need no fetched travel time are computed while SUMO answers those queries; off,
//! the work comes first. The messages are the same bytes in the same order either way, and so
//! are the fleet's calls, so the epochs are the same (`tests/integration/bridge.rs` replays one
//! recording through both modes).
//!
//! What is subscribed and asked lives in the `queries` module: changing the variables read
//! per step or the queries per epoch is a change there.

mod queries;
pub mod recording;
mod stops;

use crate::fleet::{Fleet, FleetEvent, RouteNeeded};
use crate::frames::Frames;
use crate::net::{EdgeIdx, Network};
use crate::ride::RideFilter;
use crate::waypoints::WaypointConfig;
use dreamr_planner::feed::{Epoch, FeedRequest, Vec2};
use queries::{Lights, Setup, StepTable};
use std::sync::Arc;
use traci_client::batch::Entry;
use traci_client::proto::{ProtoError, SubscriptionResults};
use traci_client::{Batch, Handle, StopRequest};

/// A time on SUMO's clock (s since SUMO's begin). Episode times (s since epoch 0, what the
/// fleet and the planner see) are plain `f64`; [`Clock`] is the one place converting.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Default)]
pub struct SumoTime(pub f64);

/// SUMO's clock against the episode's: epoch 0 is at the end of the warm-up, `warmup`
/// seconds after SUMO's begin.
#[derive(Debug, Clone, Copy, Default)]
pub struct Clock {
    /// SUMO's time after the last step.
    pub now: SumoTime,
    /// SUMO's time at epoch 0 (`None` before the warm-up's first reply).
    t0: Option<SumoTime>,
}

impl Clock {
    /// The episode time of SUMO time `t` (0 before the warm-up's reply).
    pub fn episode(&self, t: SumoTime) -> f64 {
        t.0 - self.t0.map_or(t.0, |t0| t0.0)
    }

    /// SUMO's time at epoch 0 (`None` before the warm-up step's reply).
    pub fn start(&self) -> Option<SumoTime> {
        self.t0
    }
}

/// Whether SUMO works while the bridge does (see the module doc). Same outputs either way.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Overlap {
    /// SUMO gets its next message before the fleet's work on the last reply.
    #[default]
    On,
    /// The fleet works first, then SUMO gets its next message.
    Off,
}

impl Overlap {
    /// `On` with a core each for SUMO and the bridge, `Off` on one core, where the two take
    /// turns anyway and interleaving them only costs cache misses.
    pub fn for_this_machine() -> Self {
        if std::thread::available_parallelism().map_or(1, |n| n.get()) > 1 {
            Overlap::On
        } else {
            Overlap::Off
        }
    }
}

/// What the core needs to know of a run.
#[derive(Debug, Clone)]
pub struct CoreConfig {
    /// Seconds between planner epochs.
    pub epoch_duration: f64,
    /// SUMO seconds simulated before epoch 0.
    pub warmup: f64,
    /// The feed ends this many seconds after epoch 0.
    pub horizon: f64,
    /// Waypoint placement.
    pub waypoints: WaypointConfig,
    /// Cooperative pickups: a car asked to pick the drone up stops this long.
    pub pickup_stop: Option<f64>,
    /// Keep a POI named `drone` at the drone's position.
    pub show_drone: bool,
    /// See [`Overlap`].
    pub overlap: Overlap,
    /// The vehicles the drone may ride (the others are traffic only).
    pub ride: RideFilter,
    /// The travel times the run starts from (see [`crate::eta_prior`]); `None`: free flow.
    pub prior: Option<Arc<crate::travel_times::TravelTimes>>,
    /// Drive sumo-gui's view (the drone, its plan, its car; see [`crate::gui`]); `None`
    /// headless.
    pub gui: Option<crate::gui::GuiConfig>,
}

/// What a message the core asks the driver to send is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Query {
    /// The subscriptions and SUMO's step length, first of all.
    Setup,
    /// A `simulationStep` (the warm-up's, or one of an epoch's).
    Step,
    /// The routes of vehicles that appeared or changed route in the last step.
    Routes,
    /// Every traffic light's phase and next switch.
    Lights,
    /// SUMO's current travel times of the unlearned edges ahead.
    TravelTimes,
    /// The agent's requests (pickup stops, the drone's POI).
    Requests,
}

/// What the driver does next.
#[derive(Debug)]
pub enum Next<'a> {
    /// Send these bytes (one framed message); its reply is next to [`FeedCore::handle`].
    Send(Query, &'a [u8]),
    /// Receive the reply to the message in flight and hand it to [`FeedCore::handle`].
    Recv(Query),
    /// Call [`FeedCore::work`] (the fleet's work on the last step).
    Work,
    /// Optional: call [`FeedCore::prefetch`] while it returns `true`, as long as SUMO has not
    /// answered (ETAs computed ahead; whatever is not is done with the epoch), then receive.
    Prefetch,
    /// The epoch is ready.
    Epoch(Epoch),
    /// Nothing to do until [`FeedCore::begin_epoch`].
    Idle,
}

/// A reply the core cannot use: the feed cannot go on.
#[derive(Debug, thiserror::Error)]
pub enum CoreError {
    /// The reply's bytes do not decode.
    #[error("sumo's reply to the {query:?} query")]
    Proto {
        /// What was asked.
        query: Query,
        /// The decoding error.
        source: ProtoError,
    },
    /// SUMO refused a command the feed cannot do without.
    #[error("sumo refused the {query:?} query: {message}")]
    Refused {
        /// What was asked.
        query: Query,
        /// SUMO's message.
        message: String,
    },
    /// The epoch is not a whole number of SUMO steps (the planner's epochs would drift
    /// against SUMO's clock).
    #[error(
        "the epoch ({epoch} s) is not a whole number of SUMO steps ({step} s): give --epoch a multiple of the step length (e.g. {} s)",
        (epoch / step).round().max(1.0) * step
    )]
    EpochNotWholeSteps {
        /// The epoch duration (s).
        epoch: f64,
        /// SUMO's step length (s).
        step: f64,
    },
    /// A reply came with nothing asked (a driver out of step with [`FeedCore::poll`]).
    #[error("a reply with no query in flight")]
    Unexpected,
}

/// Counts of the feed's work, for the benchmark.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FeedCounts {
    /// SUMO steps in epochs.
    pub steps: u32,
    /// Steps sent before the fleet worked on the step before (with [`Overlap::On`]).
    pub steps_sent_early: u32,
    /// Routes fetched.
    pub routes: u32,
    /// Cars whose ETAs were computed ahead, while SUMO answered the travel-time queries.
    pub routes_early: u64,
    /// Epochs produced.
    pub epochs: u32,
    /// Sum over epochs of the number of cars in the epoch.
    pub vehicle_epochs: u64,
}

/// What comes next when nothing is in flight.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Setup,
    Warmup,
    Requests,
    Step,
    Routes,
    Lights,
    TravelTimes,
    Epoch,
    Idle,
    Ended,
}

/// A vehicle's route as fetched: (SUMO id, (edge ids, length) or SUMO's error, whether the
/// drone may ride it when it is new, its planned stops and motion).
type FetchedRoute = (
    String,
    Result<(Vec<String>, f64), String>,
    Option<bool>,
    (
        Vec<crate::waypoints::Stop>,
        Option<crate::waypoints::Motion>,
    ),
);

/// The core (see the module doc).
#[derive(Debug)]
pub struct FeedCore {
    fleet: Fleet,
    cfg: CoreConfig,
    step_length: f64,
    /// SUMO's time before the first step (the scenario's begin).
    begin: f64,
    clock: Clock,
    phase: Phase,
    /// The message in flight.
    awaiting: Option<Query>,
    /// The last step's fleet work is due (its routes are in).
    work_due: bool,
    /// Prefetch offered for the travel-time query in flight.
    prefetched: bool,
    started: bool,
    ended: bool,
    /// The end of the current epoch on SUMO's clock.
    target: SumoTime,
    /// The end of the warm-up on SUMO's clock (known from the first step's reply).
    warm_end: Option<SumoTime>,
    /// The episode time of the last step.
    step_time: f64,
    /// The message to send.
    out: Vec<u8>,
    results: SubscriptionResults,
    setup: Setup,
    lights: Lights,
    routes: Batch,
    route_ids: Vec<RouteNeeded>,
    route_handles: Vec<(Handle<Vec<String>>, Handle<f64>)>,
    /// Per route asked: the class and type queries of a new vehicle.
    kind_handles: Vec<Option<(Handle<String>, Handle<String>)>>,
    /// Per route asked: the planned stops (and a new vehicle's motion).
    stop_queries: stops::StopQueries,
    fetched: Vec<FetchedRoute>,
    times: Batch,
    time_handles: Vec<(EdgeIdx, Handle<f64>)>,
    /// The edges ahead (kept from epoch to epoch), and per edge whether its time is in flight.
    ahead: Vec<EdgeIdx>,
    fetching: Vec<bool>,
    draft: Option<crate::fleet::EpochDraft>,
    requests: Vec<FeedRequest>,
    request_batch: Batch,
    pickups: Vec<(Handle<()>, String)>,
    poi: bool,
    gui: Option<crate::gui::GuiView>,
    events: Vec<(f64, FleetEvent)>,
    renames_seen: usize,
    entries: Vec<Entry>,
    counts: FeedCounts,
}

/// Cars per [`FeedCore::prefetch`] call (a few microseconds of work between two looks at the
/// socket).
const PREFETCH_CARS: usize = 32;

impl FeedCore {
    /// A core for a run on `net` (whose frames are `frames`).
    pub fn new(net: Arc<Network>, frames: Frames, cfg: CoreConfig) -> Self {
        let lights = Lights::new(&net);
        let mut fleet = Fleet::new(net, frames, cfg.waypoints);
        if let Some(prior) = &cfg.prior {
            fleet.times_mut().clone_from(prior);
        }
        let gui = cfg.gui.clone().map(crate::gui::GuiView::new);
        FeedCore {
            fleet,
            cfg,
            step_length: 1.0,
            begin: 0.0,
            clock: Clock::default(),
            phase: Phase::Setup,
            awaiting: None,
            work_due: false,
            prefetched: false,
            started: false,
            ended: false,
            target: SumoTime(0.0),
            warm_end: None,
            step_time: 0.0,
            out: Vec::new(),
            results: SubscriptionResults::new(),
            setup: Setup::new(),
            lights,
            routes: Batch::new(),
            route_ids: Vec::new(),
            route_handles: Vec::new(),
            kind_handles: Vec::new(),
            stop_queries: stops::StopQueries::default(),
            fetched: Vec::new(),
            times: Batch::new(),
            time_handles: Vec::new(),
            ahead: Vec::new(),
            fetching: Vec::new(),
            draft: None,
            requests: Vec::new(),
            request_batch: Batch::new(),
            pickups: Vec::new(),
            poi: false,
            gui,
            events: Vec::new(),
            renames_seen: 0,
            entries: Vec::new(),
            counts: FeedCounts::default(),
        }
    }

    /// The fleet (ETA tracker, positions, network, frames).
    pub fn fleet(&self) -> &Fleet {
        &self.fleet
    }

    /// SUMO's step length (s), once the set-up's reply is in.
    pub fn step_length(&self) -> f64 {
        self.step_length
    }

    /// SUMO's time before the first step (the scenario's begin), once the set-up's reply is in.
    pub fn begin(&self) -> f64 {
        self.begin
    }

    /// SUMO's clock.
    pub fn clock(&self) -> Clock {
        self.clock
    }

    /// Events so far with their episode times.
    pub fn events(&self) -> &[(f64, FleetEvent)] {
        &self.events
    }

    /// The counts so far.
    pub fn counts(&self) -> FeedCounts {
        self.counts
    }

    /// The epoch duration (s).
    pub fn epoch_duration(&self) -> f64 {
        self.cfg.epoch_duration
    }

    /// Queues a request for the next epoch's requests message.
    pub fn request(&mut self, r: FeedRequest) {
        self.requests.push(r);
    }

    /// (old id, new id) pairs of vehicles renamed since the last call (a reroute).
    pub fn take_renames(&mut self) -> Vec<(String, String)> {
        let new = &self.events[self.renames_seen..];
        self.renames_seen = self.events.len();
        new.iter()
            .filter_map(|(_, e)| match e {
                FleetEvent::Rerouted { old, new } => Some((old.clone(), new.clone())),
                _ => None,
            })
            .collect()
    }

    /// Starts the next epoch (after [`Next::Idle`]); `false` once the feed has ended.
    pub fn begin_epoch(&mut self) -> bool {
        if self.ended {
            self.phase = Phase::Ended;
            return false;
        }
        if self.phase != Phase::Idle {
            return true;
        }
        if !self.started {
            // Epoch 0 is the warm-up's state; requests made before it wait for epoch 1.
            self.started = true;
            self.fleet.end_warmup();
            self.phase = Phase::Lights;
            return true;
        }
        self.target = SumoTime(self.clock.now.0 + self.cfg.epoch_duration);
        self.phase = Phase::Requests;
        true
    }

    /// What the driver does next (see [`Next`]).
    pub fn poll(&mut self) -> Next<'_> {
        loop {
            if let Some(q) = self.awaiting {
                if self.work_due {
                    return Next::Work;
                }
                if q == Query::TravelTimes && self.draft.is_some() && !self.prefetched {
                    self.prefetched = true;
                    return Next::Prefetch;
                }
                return Next::Recv(q);
            }
            let sends_next = matches!(self.phase, Phase::Step | Phase::Lights);
            if self.work_due && !(self.cfg.overlap == Overlap::On && sends_next) {
                return Next::Work;
            }
            match self.phase {
                Phase::Setup => return self.send(Query::Setup),
                // The warm-up steps one step at a time, the fleet watching every car from its
                // departure on: the span times it learns are there at epoch 0.
                Phase::Warmup => {
                    // The warm-up runs from the scenario's begin, one step at a time: epoch 0 is
                    // at begin + warm-up (see `handle_step`).
                    queries::step(&mut self.out, 0.0);
                    return self.send(Query::Step);
                }
                Phase::Requests => {
                    if self.build_requests() {
                        return self.send(Query::Requests);
                    }
                    self.phase = self.after_step();
                }
                Phase::Step => {
                    self.counts.steps += 1;
                    self.counts.steps_sent_early += u32::from(self.work_due);
                    queries::step(&mut self.out, 0.0);
                    return self.send(Query::Step);
                }
                Phase::Routes => return self.send(Query::Routes),
                // A network without lights has nothing to ask (an empty message gets no reply).
                Phase::Lights if self.lights.batch.is_empty() => self.phase = Phase::TravelTimes,
                Phase::Lights => return self.send(Query::Lights),
                Phase::TravelTimes => {
                    if self.build_times() {
                        return self.send(Query::TravelTimes);
                    }
                    self.phase = Phase::Epoch;
                }
                Phase::Epoch => return Next::Epoch(self.build_epoch()),
                Phase::Idle | Phase::Ended => return Next::Idle,
            }
        }
    }

    /// Marks `q` in flight and returns its bytes to send.
    fn send(&mut self, q: Query) -> Next<'_> {
        self.awaiting = Some(q);
        self.prefetched = false;
        let bytes: &[u8] = match q {
            Query::Setup => self.setup.batch.message(),
            Query::Step => &self.out,
            Query::Routes => self.routes.message(),
            Query::Lights => self.lights.batch.message(),
            Query::TravelTimes => self.times.message(),
            Query::Requests => self.request_batch.message(),
        };
        Next::Send(q, bytes)
    }

    /// What follows a step once its routes are in: another step, the lights after the
    /// epoch's last, the warm-up's next step, nothing after the warm-up's last.
    fn after_step(&self) -> Phase {
        if !self.started {
            match self.warm_end {
                Some(end) if self.clock.now.0 + 1e-6 < end.0 => Phase::Warmup,
                _ => Phase::Idle,
            }
        } else if self.clock.now.0 + 1e-6 < self.target.0 {
            Phase::Step
        } else {
            Phase::Lights
        }
    }

    /// Takes SUMO's reply (its payload, the bytes after the length prefix) to the message in
    /// flight. `reply` is swapped with a buffer of the core's (no copy).
    pub fn handle(&mut self, reply: &mut Vec<u8>) -> Result<(), CoreError> {
        let q = self.awaiting.take().ok_or(CoreError::Unexpected)?;
        let proto = |source| CoreError::Proto { query: q, source };
        match q {
            Query::Setup => {
                let setup = &self.setup;
                let reply = setup
                    .batch
                    .decode(reply, &mut self.entries)
                    .map_err(proto)?;
                let info = setup
                    .read(&reply, &mut self.results)
                    .map_err(|message| CoreError::Refused { query: q, message })?;
                (self.step_length, self.begin) = (info.step_length, info.begin);
                let (epoch, step) = (self.cfg.epoch_duration, info.step_length);
                let steps = epoch / step;
                if !(steps >= 1.0 - 1e-9 && (steps - steps.round()).abs() < 1e-6) {
                    return Err(CoreError::EpochNotWholeSteps { epoch, step });
                }
                self.phase = Phase::Warmup;
            }
            Query::Step => self.handle_step(reply)?,
            Query::Routes => {
                let reply = self
                    .routes
                    .decode(reply, &mut self.entries)
                    .map_err(proto)?;
                let ids = std::mem::take(&mut self.route_ids);
                let (ride, clock) = (&self.cfg.ride, &self.clock);
                self.fetched = ids
                    .into_iter()
                    .zip(&self.route_handles)
                    .zip(&self.kind_handles)
                    .enumerate()
                    .map(|(k, ((n, &(r, l)), kind))| {
                        let route = match (reply.get(r), reply.get(l)) {
                            (Ok(list), Ok(len)) => {
                                Ok((list.iter().map(str::to_owned).collect(), len))
                            }
                            (Err(e), _) | (_, Err(e)) => Err(e.to_string()),
                        };
                        let rideable = n.new.then(|| match kind {
                            Some((c, t)) => {
                                let (c, t) = (reply.get(*c).ok(), reply.get(*t).ok());
                                ride.matches(&n.id, c, t)
                            }
                            None => ride.matches(&n.id, None, None),
                        });
                        let stops = self.stop_queries.read(&reply, k, &n.id, clock);
                        (n.id, route, rideable, stops)
                    })
                    .collect();
                self.work_due = true;
                self.phase = self.after_step();
            }
            Query::Lights => {
                let reply = self.lights.batch.decode(reply, &mut self.entries);
                let reply = reply.map_err(proto)?;
                self.lights
                    .record(&reply, &self.clock, self.fleet.times_mut());
                self.phase = Phase::TravelTimes;
            }
            Query::TravelTimes => {
                let reply = self.times.decode(reply, &mut self.entries).map_err(proto)?;
                let times = self.fleet.times_mut();
                for &(e, h) in &self.time_handles {
                    if let Ok(t) = reply.get(h) {
                        times.set_current(e, t);
                    }
                }
                for &e in &self.ahead {
                    if let Some(f) = self.fetching.get_mut(e.0 as usize) {
                        *f = false;
                    }
                }
                self.phase = Phase::Epoch;
            }
            Query::Requests => {
                let reply = self.request_batch.decode(reply, &mut self.entries);
                let reply = reply.map_err(proto)?;
                for (h, car) in self.pickups.drain(..) {
                    if let Err(e) = reply.status(h) {
                        tracing::warn!("pickup stop for {car} refused: {e}");
                    }
                }
                if let Some(g) = self.gui.as_mut() {
                    g.reply(&reply);
                }
                self.phase = self.after_step();
            }
        }
        Ok(())
    }

    /// A step's reply: SUMO's time, the step's arrivals and teleports, every vehicle's row
    /// matched with its car; the routes to fetch, or the work due.
    fn handle_step(&mut self, reply: &mut Vec<u8>) -> Result<(), CoreError> {
        let q = Query::Step;
        queries::decode_step(reply, &mut self.results).map_err(|e| match e {
            queries::StepError::Proto(source) => CoreError::Proto { query: q, source },
            queries::StepError::Refused(message) => CoreError::Refused { query: q, message },
        })?;
        let ev = queries::step_events(&self.results, &mut self.clock.now, self.step_length);
        if self.clock.t0.is_none() {
            // Epoch 0 is `warmup` seconds after SUMO's begin (at least one step): the
            // warm-up's steps have negative episode times.
            let end = SumoTime(self.begin + self.cfg.warmup.max(self.step_length));
            self.warm_end = Some(end);
            self.clock.t0 = Some(end);
        }
        let t = self.clock.episode(self.clock.now);
        self.step_time = t;
        let table = StepTable::of(&self.results);
        let needed = self
            .fleet
            .resolve_step(t, table.iter().flat_map(|t| t.keys()), &ev);
        if needed.is_empty() {
            self.fetched.clear();
            self.work_due = true;
            self.phase = self.after_step();
        } else {
            self.counts.routes += needed.len() as u32;
            self.routes.clear();
            let b = &mut self.routes;
            self.route_handles = needed.iter().map(|n| queries::route(b, &n.id)).collect();
            // A new vehicle's class and type, once, when the filter looks at them.
            let kinds = self.cfg.ride.needs_kind();
            self.kind_handles = needed
                .iter()
                .map(|n| (n.new && kinds).then(|| queries::kind(b, &n.id)))
                .collect();
            self.stop_queries.queue(b, &needed);
            self.route_ids = needed;
            self.phase = Phase::Routes;
        }
        Ok(())
    }

    /// The fleet's work on the last step: its cars advanced, the fetched routes set (in the
    /// order the fleet asked for them; a refused one is logged), the step's events kept.
    pub fn work(&mut self) {
        if !self.work_due {
            return;
        }
        self.work_due = false;
        let table = StepTable::of(&self.results);
        self.fleet
            .advance_step(|k| table.as_ref().and_then(|t| t.obs(k)));
        let t = self.step_time;
        for (id, route, rideable, (stops, motion)) in std::mem::take(&mut self.fetched) {
            if let Some(r) = rideable {
                self.fleet.set_rideable(&id, r);
            }
            match route {
                Ok((edges, len)) => {
                    let fleet = &mut self.fleet;
                    if let Err(e) = fleet.set_route_with_stops(&id, &edges, len, &stops, motion, t)
                    {
                        tracing::warn!("{e}");
                    }
                }
                Err(e) => tracing::warn!("vehicle {id}: no route: {e}"),
            }
        }
        for e in self.fleet.take_events() {
            self.events.push((t, e));
        }
    }

    /// Computes the ETAs of a few more cars whose routes need none of the travel times in
    /// flight (see [`Next::Prefetch`]); `false` when none are left.
    pub fn prefetch(&mut self) -> bool {
        let Some(draft) = self.draft.as_mut() else {
            return false;
        };
        let fetching = &self.fetching;
        let pending = |e: EdgeIdx| fetching.get(e.0 as usize).copied().unwrap_or(false);
        self.fleet.epoch_prefetch(draft, pending, PREFETCH_CARS)
    }

    /// The travel-time queries of the unlearned edges ahead (learned span times replace
    /// SUMO's, see [`crate::travel_times`]); `false` when there are none. With overlap, the
    /// epoch is begun for [`Self::prefetch`].
    fn build_times(&mut self) -> bool {
        let mut ahead = std::mem::take(&mut self.ahead);
        self.fleet
            .edges_ahead_into(&mut ahead, |times, e| !times.is_learned(e));
        self.times.clear();
        let (net, b) = (self.fleet.net(), &mut self.times);
        self.time_handles = ahead
            .iter()
            .map(|&e| (e, queries::travel_time(b, &net.edge(e).id)))
            .collect();
        if !ahead.is_empty() && self.cfg.overlap == Overlap::On {
            self.fetching.resize(self.fleet.net().edges.len(), false);
            for &e in &ahead {
                self.fetching[e.0 as usize] = true;
            }
            let t = self.clock.episode(self.clock.now);
            self.draft = Some(self.fleet.epoch_begin(t));
        }
        self.ahead = ahead;
        !self.times.is_empty()
    }

    /// The epoch at SUMO's time now; the feed ends with it once the horizon is reached.
    fn build_epoch(&mut self) -> Epoch {
        let t = self.clock.episode(self.clock.now);
        // The drone's episode runs to the horizon even after SUMO's demand is done.
        if t + 1e-6 >= self.cfg.horizon {
            self.ended = true;
        }
        let epoch = match self.draft.take() {
            Some(d) => {
                self.counts.routes_early += d.computed() as u64;
                self.fleet.epoch_finish(d)
            }
            None => self.fleet.epoch(t),
        };
        self.counts.epochs += 1;
        self.counts.vehicle_epochs += epoch.cars.len() as u64;
        self.phase = Phase::Idle;
        epoch
    }

    /// The queued requests as one batch; `false` when nothing is to be sent. SUMO's refusals
    /// (a stop too close to brake for) are logged when the reply comes, not fatal.
    fn build_requests(&mut self) -> bool {
        self.request_batch.clear();
        self.pickups.clear();
        for r in std::mem::take(&mut self.requests) {
            let r = match self.gui.as_mut() {
                Some(g) => match g.note(r) {
                    Some(r) => r,
                    None => continue,
                },
                None => r,
            };
            match r {
                FeedRequest::Pickup { car, waypoint } => {
                    let (Some(dur), Some((veh, edge, pos, lane))) =
                        (self.cfg.pickup_stop, self.fleet.pickup_stop(&car, waypoint))
                    else {
                        continue;
                    };
                    let stop = StopRequest::new(edge, pos, lane, dur);
                    let h = self.request_batch.vehicle_set_stop(&veh, &stop);
                    self.pickups.push((h, car));
                }
                FeedRequest::DronePosition(p) if self.cfg.show_drone => self.drone_poi(p),
                FeedRequest::DronePosition(_) | FeedRequest::Plan(_) | FeedRequest::Focus(_) => {}
            }
        }
        if let Some(g) = self.gui.as_mut() {
            g.commands(&self.fleet, &mut self.request_batch);
        }
        !self.request_batch.is_empty()
    }

    fn drone_poi(&mut self, p: Vec2) {
        let xy = self.fleet.frames().planner_to_sumo(p);
        queries::drone_poi(&mut self.request_batch, xy, !self.poi);
        self.poi = true;
    }
}
