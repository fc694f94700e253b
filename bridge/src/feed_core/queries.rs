//! Everything the feed subscribes to and asks SUMO, in one place: the variables of every
//! vehicle read at each step, the simulation variables of each step, and the batches of an
//! epoch (routes, lights, travel times, requests), with how each answer is read.

use crate::fleet::StepEvents;
use crate::net::{Network, XY};
use crate::travel_times::TravelTimes;
use crate::waypoints::Obs;
use traci_client::client::ALL_RANGE;
use traci_client::proto::constants as c;
use traci_client::proto::response::read_status;
use traci_client::proto::{
    Color, Column, Pos2D, ProtoError, Reader, StrColumn, SubscriptionResults, TableView, frame,
    request,
};
use traci_client::vars::{edge, simulation, vehicle};
use traci_client::{Batch, BatchReply, Domain, Handle, Var};

/// The traffic-light domain (traci-client has no table for it).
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
pub const TL_PHASE: Var<i32> = Var::new(TRAFFIC_LIGHT, c::TL_CURRENT_PHASE);
/// When (SUMO time, s) the light switches next.
pub const TL_NEXT_SWITCH: Var<f64> = Var::new(TRAFFIC_LIGHT, c::TL_NEXT_SWITCH);

/// Vehicle variables subscribed for every vehicle at every step (the fast-path table's
/// columns; [`StepTable`] reads them).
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

/// The set-up: SUMO's step length and time (the scenario's begin), the all-vehicles
/// subscription, the simulation's.
#[derive(Debug)]
pub struct Setup {
    /// The queries.
    pub batch: Batch,
    step_length: Handle<f64>,
    begin: Handle<f64>,
    subscriptions: [Handle<()>; 2],
}

/// What the set-up's reply says of the simulation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SetupInfo {
    /// SUMO's step length (s).
    pub step_length: f64,
    /// SUMO's time before the first step: the scenario's begin (s).
    pub begin: f64,
}

impl Default for Setup {
    fn default() -> Self {
        Self::new()
    }
}

impl Setup {
    /// The set-up queries.
    pub fn new() -> Setup {
        let mut batch = Batch::new();
        let step_length = batch.get(simulation::DELTA_T, "");
        let begin = batch.get(simulation::TIME, "");
        let vars: Vec<u8> = obs_columns().iter().map(|k| k.var).collect();
        let (sim, vehicles) = (Domain::SIMULATION, Domain::VEHICLE);
        let all = batch.subscribe_context(sim, "", vehicles, ALL_RANGE, &vars);
        let events = batch.subscribe(sim, "", &step_event_vars());
        Setup {
            batch,
            step_length,
            begin,
            subscriptions: [all, events],
        }
    }

    /// Reads the answers: the step length and begin; the subscriptions registered in
    /// `results`.
    pub fn read(
        &self,
        reply: &BatchReply<'_>,
        results: &mut SubscriptionResults,
    ) -> Result<SetupInfo, String> {
        let step_length = reply
            .get(self.step_length)
            .map_err(|e| format!("step length: {e}"))?;
        let begin = reply
            .get(self.begin)
            .map_err(|e| format!("simulation time: {e}"))?;
        for &h in &self.subscriptions {
            reply.status(h).map_err(|e| format!("subscription: {e}"))?;
        }
        let sim = Domain::SIMULATION;
        results.register_table(sim.context_response, "", &obs_columns());
        results.register(sim.subscribe_response, "");
        Ok(SetupInfo { step_length, begin })
    }
}

/// `simulationStep(target)` (0: one step) as a message in `out`.
pub fn step(out: &mut Vec<u8>, target: f64) {
    frame::begin_message(out);
    request::simulation_step(out, target);
    frame::finish_message(out);
}

/// Why a step's reply cannot be used.
#[derive(Debug)]
pub enum StepError {
    /// Bytes that do not decode.
    Proto(ProtoError),
    /// SUMO's error for the step.
    Refused(String),
}

/// Decodes a step's reply into `results` (the reply's buffer is swapped in).
pub fn decode_step(
    reply: &mut Vec<u8>,
    results: &mut SubscriptionResults,
) -> Result<(), StepError> {
    let mut r = Reader::new(reply);
    let status = read_status(&mut r, c::CMD_SIMSTEP).map_err(StepError::Proto)?;
    if !status.is_ok() {
        return Err(StepError::Refused(status.description.to_owned()));
    }
    let at = r.position();
    results.decode_step(reply, at).map_err(StepError::Proto)
}

/// The step's arrivals and teleports; sets `now` to the step's time (one step length on when
/// the simulation's result is missing the time).
pub fn step_events(
    results: &SubscriptionResults,
    now: &mut super::SumoTime,
    step: f64,
) -> StepEvents {
    let mut ev = StepEvents::default();
    let sim = Domain::SIMULATION.subscribe_response;
    if let Some(s) = results.find(sim, "").and_then(|s| s.object()) {
        now.0 = s.get(simulation::TIME).unwrap_or(now.0 + step);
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

/// The columns of one step's all-vehicles table (a borrowed view: nothing is copied).
#[derive(Debug, Clone, Copy)]
pub struct StepTable<'r> {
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

impl<'r> StepTable<'r> {
    /// The step's table in `results`, if SUMO sent it with every column of [`obs_columns`].
    pub fn of(results: &'r SubscriptionResults) -> Option<Self> {
        let table = results.table(Domain::SIMULATION.context_response, "")?;
        Some(StepTable {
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

    /// The readable rows as (row, id bytes, route id bytes); a row SUMO answered with an
    /// error is logged and left out.
    pub fn keys(&self) -> impl Iterator<Item = (usize, &'r [u8], &'r [u8])> + '_ {
        (0..self.table.len()).filter_map(move |k| {
            if let Some(e) = self.table.row_error(k) {
                let id = String::from_utf8_lossy(self.ids.bytes(k));
                tracing::warn!("vehicle {id}: {e}");
                return None;
            }
            Some((k, self.ids.bytes(k), self.route.bytes(k)))
        })
    }

    /// Row `k`'s observation (`None` out of range).
    pub fn obs(&self, k: usize) -> Option<Obs> {
        let p = self.pos.get(k)?;
        Some(Obs {
            front: XY([p.x, p.y]),
            angle: *self.angle.get(k)?,
            speed: *self.speed.get(k)?,
            // Internal (junction) edges are the ids starting with ':'.
            on_internal: self.road.bytes(k).first() == Some(&b':'),
            lane_pos: *self.lane_pos.get(k)?,
            route_index: *self.index.get(k)?,
        })
    }
}

/// Queues a vehicle's route and length.
pub fn route(b: &mut Batch, id: &str) -> (Handle<Vec<String>>, Handle<f64>) {
    (b.get(vehicle::ROUTE, id), b.get(vehicle::LENGTH, id))
}

/// Queues a vehicle's class and type id (read once, with its first route).
pub fn kind(b: &mut Batch, id: &str) -> (Handle<String>, Handle<String>) {
    (b.get(vehicle::VEHICLE_CLASS, id), b.get(vehicle::TYPE, id))
}

/// Queues an edge's current travel time.
pub fn travel_time(b: &mut Batch, id: &str) -> Handle<f64> {
    b.get(edge::CURRENT_TRAVEL_TIME, id)
}

/// Every traffic light's phase and next switch: the queries never change, so they are
/// encoded once.
#[derive(Debug)]
pub struct Lights {
    /// The queries.
    pub batch: Batch,
    handles: Vec<(Handle<i32>, Handle<f64>)>,
}

impl Lights {
    /// The queries of every light of `net` (in `Network::signals` order).
    pub fn new(net: &Network) -> Lights {
        let mut batch = Batch::new();
        let handles = net
            .signals
            .iter()
            .map(|s| (batch.get(TL_PHASE, &s.id), batch.get(TL_NEXT_SWITCH, &s.id)))
            .collect();
        Lights { batch, handles }
    }

    /// Every light's phase and next switch (episode time, by `clock`) into `times`.
    pub fn record(&self, reply: &BatchReply<'_>, clock: &super::Clock, times: &mut TravelTimes) {
        for (k, &(phase, switch)) in self.handles.iter().enumerate() {
            let state = match (reply.get(phase), reply.get(switch)) {
                (Ok(p), Ok(s)) if p >= 0 => Some((p as usize, clock.episode(super::SumoTime(s)))),
                _ => None,
            };
            if let Some(slot) = times.signals.get_mut(k) {
                *slot = state;
            }
        }
    }
}

/// Queues the drone's POI at SUMO position `xy`: added the first time (`add`), moved after.
pub fn drone_poi(b: &mut Batch, xy: XY, add: bool) {
    let pos = Pos2D { x: xy[0], y: xy[1] };
    if add {
        let red = Color {
            r: 230,
            g: 30,
            b: 30,
            a: 255,
        };
        b.poi_add("drone", pos, red, "drone", 100);
    } else {
        b.poi_set_position("drone", pos);
    }
}
