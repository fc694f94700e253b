//! The bridge's pure core: what it knows about every SUMO vehicle, updated from one SUMO step's
//! observations at a time, and turned into a planner
//! [`Epoch`](dreamr_planner::feed::Epoch) at each epoch boundary.
//!
//! No IO and no clock: the SUMO shell ([`crate::sumo_feed`]) reads the observations and the
//! travel times and hands them in with the simulation time. Same inputs, same epochs.
//!
//! Events: a departure creates a car; a reroute (the route id changes) or the end of a teleport
//! replaces the car's waypoints by exposing the vehicle under a new feed id (`veh~1`, `veh~2`,
//! ...), the old id finishing (route `None`), so the planner never sees a waypoint move; an
//! arrival or the start of a teleport finishes the car. A finished car is reported once with a
//! `None` route and then dropped from later epochs.

use crate::eta_quality::EtaTracker;
use crate::fast_hash::FastMap;
use crate::frames::Frames;
use crate::net::{EdgeIdx, Network};
use crate::waypoints::{Motion, Obs, RoutePlan, Stop, TravelTimes, WaypointConfig};
use car::{Car, Life};
use dreamr_planner::feed::{CarInfo, TrackPoint, Vec2};
pub use epoch::EpochDraft;
use rows::StepRows;

/// One row of a SUMO step: a vehicle's id and route id as the reply's raw bytes (checked for
/// UTF-8 only when the fleet has not seen them before: a new vehicle, a changed route; every
/// other step compares bytes), and its observation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row<'a> {
    /// SUMO vehicle id (bytes).
    pub id: &'a [u8],
    /// Route id (bytes); a change means the vehicle was rerouted.
    pub route_id: &'a [u8],
    /// What SUMO says of it.
    pub obs: Obs,
}

/// What happened to a vehicle, for the run log and the event tests.
#[derive(Debug, Clone, PartialEq)]
pub enum FleetEvent {
    /// A vehicle entered the network (feed id).
    Departed(String),
    /// A vehicle finished its route (feed id).
    Arrived(String),
    /// A vehicle started teleporting (feed id; it is finished under that id).
    Teleported(String),
    /// A vehicle's route changed: its old feed id finished, it continues under the new one.
    Rerouted {
        /// Feed id before.
        old: String,
        /// Feed id after.
        new: String,
    },
    /// A vehicle came back after a teleport: it continues under a new feed id.
    Reappeared {
        /// Feed id before the teleport.
        old: String,
        /// Feed id after.
        new: String,
    },
    /// A vehicle left the network without arriving (removed, or the run lost it).
    Vanished(String),
}

/// The SUMO step-level events of one step (simulation subscription lists).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StepEvents {
    /// Vehicles that arrived in the step.
    pub arrived: Vec<String>,
    /// Vehicles that started teleporting in the step.
    pub teleport_start: Vec<String>,
}

/// A route the fleet cannot take.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RouteError {
    /// An edge of the route is not in the network the fleet was made for.
    #[error("vehicle {vehicle}: route edge {edge} is not in the network")]
    UnknownEdge {
        /// The SUMO id.
        vehicle: String,
        /// The edge id.
        edge: String,
    },
    /// A route for a vehicle no step has reported.
    #[error("vehicle {vehicle}: route set before any observation")]
    NotObserved {
        /// The SUMO id.
        vehicle: String,
    },
}

/// A vehicle whose route edges and length the shell must fetch.
#[derive(Debug, Clone, PartialEq)]
pub struct RouteNeeded {
    /// SUMO id.
    pub id: String,
    /// Whether the vehicle is new (its class and type are read with its first route).
    pub new: bool,
}

/// The bridge's knowledge of the fleet.
#[derive(Debug)]
pub struct Fleet {
    net: std::sync::Arc<Network>,
    frames: Frames,
    cfg: WaypointConfig,
    /// The cars in creation order, without the parked ones: the live cars nearly contiguous,
    /// so a step, which visits them in SUMO's order (about the creation order), streams
    /// through memory instead of jumping over cars that left.
    cars: Vec<Car>,
    /// Car index by SUMO id bytes (a new or reordered vehicle; see `rows`).
    by_sumo: FastMap<Vec<u8>, usize>,
    /// Cars done with (inactive and reported) moved out of `cars` by SUMO id: one coming back
    /// from a teleport continues with its generation and waypoint ids.
    parked: FastMap<Vec<u8>, Car>,
    /// Cars created so far (the next car's `seq`).
    created: u64,
    /// The epoch's track points, [`TRACK_CAPACITY`] per car at `k * TRACK_CAPACITY`: a step
    /// writes the cars' points in their order, next to each other, where a buffer per car
    /// (allocated at the last epoch, out of the caches since) costs a cache miss per car.
    tracks: Vec<TrackPoint>,
    /// The last step's observations in order: SUMO reports vehicles in the same order every
    /// step, so the next step finds nearly every car here by comparing its id bytes with the
    /// expected row's, without hashing.
    rows: StepRows,
    /// The buffers for the next step's `rows`.
    spare_rows: StepRows,
    /// The cars an epoch must look at: every active car, and cars finished since the last
    /// epoch (its finished ids are reported once), so an epoch does not walk every car that
    /// ever drove. Sorted by index at each epoch (cars activated since are appended).
    live: Vec<usize>,
    eta: EtaTracker,
    times: TravelTimes,
    events: Vec<FleetEvent>,
    epoch_index: u32,
    /// Steps observed so far.
    step: u64,
    /// Number of cars with `active` set (so a step where every one was seen skips the scan
    /// for vanished cars, which would touch every car that ever drove).
    n_active: usize,
    /// A step resolved by [`Fleet::resolve_step`] and not yet advanced: its time, and how many
    /// active cars it saw.
    resolved: Option<(f64, usize)>,
    /// Per network edge, how many cars have it ahead (see `ahead`).
    ahead_count: Vec<u32>,
}

/// Track points kept in the arena per car and epoch (5 steps of 1 s by default, and spares;
/// more go to the car's own vector).
const TRACK_CAPACITY: usize = 8;

/// An arena slot not written yet.
const NO_POINT: TrackPoint = TrackPoint {
    time: f64::NAN,
    pos: [f64::NAN, f64::NAN],
};

/// Below this speed (m/s) a vehicle counts as standing (queued or at a red light).
const STOPPED: f64 = 0.5;

/// SUMO's angle (degrees clockwise from north) as a unit heading vector (SUMO's axes).
fn heading(angle: f64) -> [f64; 2] {
    let a = angle.to_radians();
    [a.sin(), a.cos()]
}

/// Car `k`'s track since the last epoch: its points in the arena, then any beyond.
fn take_track(arena: &mut [TrackPoint], k: usize, car: &mut Car) -> Vec<TrackPoint> {
    let from = k * TRACK_CAPACITY;
    let mine = arena
        .get(from..from + usize::from(car.track_n))
        .unwrap_or(&[]);
    let mut track = Vec::with_capacity(mine.len() + car.track.len());
    track.extend_from_slice(mine);
    track.append(&mut car.track);
    car.track_n = 0;
    track
}

/// Records a track point of car `k` (see `take_track`).
fn push_track(arena: &mut Vec<TrackPoint>, k: usize, car: &mut Car, p: TrackPoint) {
    let n = usize::from(car.track_n);
    if n < TRACK_CAPACITY {
        let at = k * TRACK_CAPACITY + n;
        if arena.len() <= at {
            arena.resize((k + 1) * TRACK_CAPACITY, NO_POINT);
        }
        arena[at] = p;
        car.track_n += 1;
    } else {
        car.track.push(p);
    }
}

impl Fleet {
    /// An empty fleet on `net`.
    pub fn new(net: std::sync::Arc<Network>, frames: Frames, cfg: WaypointConfig) -> Self {
        Fleet {
            times: TravelTimes::free_flow(&net),
            ahead_count: vec![0; net.edges.len()],
            net,
            frames,
            cfg,
            cars: Vec::new(),
            by_sumo: FastMap::default(),
            parked: FastMap::default(),
            created: 0,
            tracks: Vec::new(),
            rows: StepRows::default(),
            spare_rows: StepRows::default(),
            live: Vec::new(),
            eta: EtaTracker::new(),
            events: Vec::new(),
            epoch_index: 0,
            step: 0,
            n_active: 0,
            resolved: None,
        }
    }

    /// The network.
    pub fn net(&self) -> &Network {
        &self.net
    }

    /// The frames.
    pub fn frames(&self) -> &Frames {
        &self.frames
    }

    /// Ends the warm-up: what the fleet learned stays (span times, waypoints, passes); the
    /// sub-step tracks keep only their last point (epoch 0's state), and the cars that
    /// finished before epoch 0, which no epoch showed, are dropped.
    pub fn end_warmup(&mut self) {
        for (k, car) in self.cars.iter_mut().enumerate() {
            let last = take_track(&mut self.tracks, k, car).pop();
            if let Some(p) = last {
                push_track(&mut self.tracks, k, car, p);
            }
            car.cold.finished.clear();
        }
    }

    /// The ETA-quality tracker.
    pub fn eta(&self) -> &EtaTracker {
        &self.eta
    }

    /// The travel times (SUMO's current ones are set by the shell; learned ones by the fleet).
    pub fn times_mut(&mut self) -> &mut TravelTimes {
        &mut self.times
    }

    /// The travel times.
    pub fn times(&self) -> &TravelTimes {
        &self.times
    }

    /// Events since the last call.
    pub fn take_events(&mut self) -> Vec<FleetEvent> {
        std::mem::take(&mut self.events)
    }

    /// Number of vehicles on the network with a route.
    pub fn active_count(&self) -> usize {
        self.cars.iter().filter(|c| c.life == Life::Active).count()
    }

    /// Active vehicles absent from a step left without an arrival event (removed by SUMO or by
    /// another client): they finish as vanished.
    fn vanish_unseen(&mut self, time: f64) {
        let step = self.step;
        let mut gone: Vec<usize> = (0..self.cars.len())
            .filter(|&k| self.cars[k].life == Life::Active && self.cars[k].seen_step != step)
            .collect();
        // In creation order (a car back from the parked ones sits at the end of `cars`).
        gone.sort_unstable_by_key(|&k| self.cars[k].seq);
        for k in gone {
            self.finish(k, time, FleetEvent::Vanished);
        }
    }

    fn finish_id(&mut self, sumo_id: &str, time: f64, event: fn(String) -> FleetEvent) {
        if let Some(&k) = self.by_sumo.get(sumo_id.as_bytes()) {
            self.finish(k, time, event);
        }
    }

    /// Ends car `k` under its current feed id: reported once with a `None` route.
    fn finish(&mut self, k: usize, _time: f64, event: fn(String) -> FleetEvent) {
        let car = &mut self.cars[k];
        if car.life != Life::Active {
            return;
        }
        car.life = Life::Finished;
        self.n_active -= 1;
        self.eta.forget_car(&car.cold.feed_id);
        car.cold.eta_slot = None;
        let info = CarInfo {
            id: car.cold.feed_id.clone(),
            pos: self.frames.sumo_to_planner(car.centre),
            route: None,
            track: take_track(&mut self.tracks, k, car),
        };
        car.cold.finished.push(info);
        self.events.push(event(car.cold.feed_id.clone()));
    }

    /// Marks vehicle `id` as one the drone may not ride (by its class, type or id; see
    /// [`crate::ride`]): it stays traffic but is left out of the epochs. Unknown ids are
    /// ignored.
    pub fn set_rideable(&mut self, id: &str, rideable: bool) {
        if let Some(&k) = self.by_sumo.get(id.as_bytes()) {
            self.cars[k].cold.rideable = rideable;
        }
    }

    /// Answers a [`RouteNeeded`]: the vehicle's route edges (SUMO ids) and length, at `time`.
    pub fn set_route<S: AsRef<str>>(
        &mut self,
        id: &str,
        edges: &[S],
        length: f64,
        time: f64,
    ) -> Result<(), RouteError> {
        self.set_route_with_stops(id, edges, length, &[], None, time)
    }

    /// [`Self::set_route`] with the vehicle's planned stops (SUMO's list at `time`, see
    /// [`crate::waypoints::Stop`]) and, for a new vehicle, how it accelerates and brakes
    /// (`None`: as it was known, else SUMO's passenger-car defaults): the ETAs past a stop
    /// include its dwell.
    pub fn set_route_with_stops<S: AsRef<str>>(
        &mut self,
        id: &str,
        edges: &[S],
        length: f64,
        stops: &[Stop],
        motion: Option<Motion>,
        time: f64,
    ) -> Result<(), RouteError> {
        let idx = edges
            .iter()
            .map(|e| {
                let e = e.as_ref();
                self.net.edge_idx(e).ok_or_else(|| RouteError::UnknownEdge {
                    vehicle: id.to_owned(),
                    edge: e.to_owned(),
                })
            })
            .collect::<Result<Vec<EdgeIdx>, RouteError>>()?;
        let k = match self.by_sumo.get(id.as_bytes()).copied() {
            Some(k) => k,
            None => match self.unpark(id.as_bytes()) {
                Some(k) => k,
                None => self.add_car(id),
            },
        };
        let Some(obs) = self.cars[k].last else {
            return Err(RouteError::NotObserved {
                vehicle: id.to_owned(),
            });
        };
        if self.cars[k].cold.plan.is_some() {
            self.renew_id(k, time);
        }
        // Its old route's edges are no longer ahead of it.
        self.count_ahead(k, None);
        let net = self.net.clone();
        let car = &mut self.cars[k];
        let probe = RoutePlan::bare(&net, idx, length);
        let front = probe.front_dist(&net, &obs);
        if let Some(m) = motion {
            car.cold.motion = m;
        }
        let plan = RoutePlan::with_stops(
            &net,
            probe.edges,
            length,
            front,
            car.cold.next_wp_id,
            &self.cfg,
            stops,
            car.cold.motion,
        );
        car.stops = plan.has_stops();
        car.cold.next_wp_id += plan.waypoints.len() as u32;
        car.cold.plan = Some(plan);
        car.cold.route_id = std::mem::take(&mut car.cold.pending_route_id);
        car.route_same = None;
        // Both were of the old plan.
        car.wp_bounds = None;
        car.seg = None;
        car.length = length;
        self.n_active += usize::from(car.life != Life::Active);
        if !car.life.is_live() {
            self.live.push(k);
        }
        car.life = Life::Active;
        car.last_centre_dist = None;
        car.entered = None;
        car.span_stopped = 0.0;
        // Active with the route id of its row now: its next row needs no route.
        let row = car.row;
        if self.rows.car(row) == Some(k) {
            self.rows.settle(row);
        }
        self.advance(k, time);
        Ok(())
    }

    /// A vehicle that already had a plan gets new waypoints under a new feed id; the old id
    /// finishes (reroute) or has already finished (teleport, then back on the network).
    fn renew_id(&mut self, k: usize, time: f64) {
        let was_active = self.cars[k].life == Life::Active;
        if was_active {
            // The Rerouted event below says what happened; drop finish's own event.
            self.finish(k, time, FleetEvent::Vanished);
            self.events.pop();
        }
        let car = &mut self.cars[k];
        let old = car.cold.feed_id.clone();
        car.cold.generation += 1;
        car.cold.feed_id = format!("{}~{}", car.cold.sumo_id, car.cold.generation);
        let new = car.cold.feed_id.clone();
        self.events.push(if was_active {
            FleetEvent::Rerouted { old, new }
        } else {
            FleetEvent::Reappeared { old, new }
        });
    }

    fn add_car(&mut self, id: &str) -> usize {
        let k = self.cars.len();
        self.cars.push(Car::new(id, self.created));
        self.created += 1;
        self.by_sumo.insert(id.as_bytes().to_vec(), k);
        self.events.push(FleetEvent::Departed(id.to_owned()));
        k
    }

    /// Car `id` back from the parked ones (at the end of `cars`), if it is there.
    fn unpark(&mut self, id: &[u8]) -> Option<usize> {
        let car = self.parked.remove(id)?;
        let k = self.cars.len();
        self.cars.push(car);
        self.by_sumo.insert(id.to_vec(), k);
        Some(k)
    }

    /// Parks the cars done with (neither active nor waiting to be reported) once they are an
    /// eighth of `cars`, keeping the others in their order: without it the live cars end up
    /// spread over every car that ever drove, and each step's visit misses the caches at each.
    fn compact(&mut self) {
        let live = self.live.len();
        let dead = self.cars.len() - live;
        if dead < 32 || dead * 8 < self.cars.len() {
            return;
        }
        let mut new = vec![rows::PARKED; self.cars.len()];
        let mut kept = Vec::with_capacity(live + live / 4);
        for (k, car) in std::mem::take(&mut self.cars).into_iter().enumerate() {
            if car.life.is_live() {
                new[k] = kept.len();
                // Tracks are taken at every epoch; should one remain, it moves with its car
                // (down the arena: no car moves up).
                let n = usize::from(car.track_n);
                let (from, to) = (k * TRACK_CAPACITY, kept.len() * TRACK_CAPACITY);
                if n > 0 && from != to && from + n <= self.tracks.len() {
                    self.tracks.copy_within(from..from + n, to);
                }
                kept.push(car);
            } else {
                self.parked
                    .insert(car.cold.sumo_id.as_bytes().to_vec(), car);
            }
        }
        self.cars = kept;
        self.by_sumo.retain(|_, k| {
            *k = new[*k];
            *k != rows::PARKED
        });
        for k in &mut self.live {
            *k = new[*k];
        }
        self.rows.renumber(&new);
        self.spare_rows.renumber(&new);
    }

    /// Where a stop must go for car `feed_id` to halt with its centre at waypoint `wp`:
    /// (SUMO vehicle id, edge id, front position on the edge, lane index).
    pub fn pickup_stop(&self, feed_id: &str, wp: u32) -> Option<(String, String, f64, u8)> {
        let car = self
            .cars
            .iter()
            .find(|c| c.life == Life::Active && c.cold.feed_id == feed_id)?;
        let plan = car.cold.plan.as_ref()?;
        let w = plan.waypoints.iter().find(|w| w.id == wp)?;
        let edge = self.net.edge(plan.edges[w.route_index]);
        let start = plan.edge_start(w.route_index)?;
        let pos = (w.centre_dist + car.length / 2.0 - start).clamp(0.0, edge.length());
        let lane = edge.boarding_lane()?.index as u8;
        Some((car.cold.sumo_id.clone(), edge.id.clone(), pos, lane))
    }

    /// The line along the roads active car `feed_id` is to drive through its waypoints `wps`
    /// (ids in route order): each waypoint, and between two the ends of the route's edges
    /// (their first lane's shape) in between. `None` when the car or a waypoint is unknown.
    pub fn road_line(&self, feed_id: &str, wps: &[u32]) -> Option<Vec<crate::net::XY>> {
        let car = self
            .cars
            .iter()
            .find(|c| c.life == Life::Active && c.cold.feed_id == feed_id)?;
        let plan = car.cold.plan.as_ref()?;
        let shape = |k: usize| -> Option<&[crate::net::XY]> {
            let e = self.net.edge(*plan.edges.get(k)?);
            Some(&e.lanes.first()?.shape.0)
        };
        let mut line = Vec::new();
        let mut prev: Option<usize> = None;
        for &id in wps {
            let w = plan.waypoints.iter().find(|w| w.id == id)?;
            if let Some(from) = prev {
                for k in from..w.route_index {
                    let s = shape(k)?;
                    if k == from {
                        line.extend(s.last());
                    } else {
                        line.extend_from_slice(s);
                    }
                }
                if w.route_index > from {
                    line.extend(shape(w.route_index)?.first());
                }
            }
            line.push(w.pos);
            prev = Some(w.route_index);
        }
        Some(line)
    }

    /// The SUMO vehicle id of active car `feed_id`.
    pub fn sumo_id(&self, feed_id: &str) -> Option<&str> {
        let car = self
            .cars
            .iter()
            .find(|c| c.life == Life::Active && c.cold.feed_id == feed_id)?;
        Some(&car.cold.sumo_id)
    }

    /// The centre of car `feed_id` at its last observation (planner frame), if it is active.
    pub fn position(&self, feed_id: &str) -> Option<Vec2> {
        let car = self
            .cars
            .iter()
            .find(|c| c.life == Life::Active && c.cold.feed_id == feed_id)?;
        Some(self.frames.sumo_to_planner(car.centre))
    }
}

mod ahead;
mod car;
mod epoch;
mod rows;
mod step;
#[cfg(test)]
mod tests;
