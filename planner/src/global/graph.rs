//! The time-dependent graph: an append-only vertex arena updated every epoch, with no stored edges.
//!
//! Every car waypoint is a vertex (position, current ETA), appended when the car is first seen, in
//! waypoint-id order, so one car's vertices are contiguous. Per car, `remaining..end` is the range
//! of vertices not yet passed. Drone vertices (the goal at t = infinity, and a source appended at
//! each plan) live in the same arena. Edges are generated on the fly by the successor function
//! (hhp-reference.md section 7.1-7.2).
//!
//! The remaining waypoints of the active cars are also filed by position in a
//! `WaypointCells` index, kept up to date by the same updates, for the successor function.

use std::collections::HashMap;

use super::index::{DEFAULT_CELL_SIDE, WaypointCells};
use crate::feed::{Epoch, Vec2};
use crate::policy::{EtaErrors, EtaForecast, EtaStats, GivenEtas};

/// Index of a vertex in the arena.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub struct VertexId(pub u32);

/// Index of a car in the graph (dense, in order of first appearance).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct CarIdx(pub u32);

/// Marks a drone vertex in [`Graph::car_of`].
pub(crate) const NO_CAR: u32 = u32::MAX;

/// One car's route in the arena.
#[derive(Debug, Clone)]
pub struct CarRoute {
    /// The car's feed id.
    pub id: String,
    /// First vertex of the route.
    pub first: u32,
    /// One past the last vertex.
    pub end: u32,
    /// First vertex not yet passed (== `end` when none remain).
    pub remaining: u32,
    /// False once the route has finished or the car left the feed.
    pub active: bool,
    /// The car's position at the latest epoch.
    pub pos: Vec2,
}

/// The vertex arena plus per-car route ranges.
#[derive(Debug, Clone)]
pub struct Graph {
    pub(crate) pos: Vec<Vec2>,
    pub(crate) time: Vec<f64>,
    pub(crate) last_time: Vec<f64>,
    pub(crate) car_of: Vec<u32>,
    pub(crate) wp_id: Vec<u32>,
    /// Running statistics of every ETA observed per vertex (the paper's sigma for D).
    pub(crate) eta_stats: Vec<EtaStats>,
    /// Per vertex, the ETAs its pass will be compared with (see [`EtaErrors`]).
    given: Vec<GivenEtas>,
    pub(crate) cars: Vec<CarRoute>,
    /// The remaining waypoints of the active cars, by position.
    pub(crate) cells: WaypointCells,
    car_index: HashMap<String, u32>,
    goal: VertexId,
    now: f64,
    /// The feed's ETA errors as seen so far: its drift rate and its arrival errors by
    /// look-ahead, learnt from ETA revisions and passes.
    errors: EtaErrors,
}

impl Graph {
    /// A graph holding only the goal vertex (at t = infinity).
    pub fn new(goal: Vec2) -> Self {
        Self::with_cell_side(goal, DEFAULT_CELL_SIDE)
    }

    /// As [`Graph::new`], with the waypoint index's cells `side` metres wide (speed only: the
    /// plans are the same for any side).
    pub fn with_cell_side(goal: Vec2, side: f64) -> Self {
        let mut g = Self {
            pos: Vec::new(),
            time: Vec::new(),
            last_time: Vec::new(),
            car_of: Vec::new(),
            wp_id: Vec::new(),
            eta_stats: Vec::new(),
            given: Vec::new(),
            cars: Vec::new(),
            errors: EtaErrors::default(),
            cells: WaypointCells::new(side),
            car_index: HashMap::new(),
            goal: VertexId(0),
            now: 0.0,
        };
        g.goal = g.push(goal, f64::INFINITY, NO_CAR, 0);
        g
    }

    fn push(&mut self, pos: Vec2, time: f64, car: u32, wp: u32) -> VertexId {
        let id = VertexId(self.pos.len() as u32);
        self.pos.push(pos);
        self.time.push(time);
        self.last_time.push(time);
        self.car_of.push(car);
        self.wp_id.push(wp);
        let mut stats = EtaStats::default();
        let mut given = GivenEtas::default();
        if car != NO_CAR {
            stats.push(time);
            given.note(self.now, time);
        }
        self.eta_stats.push(stats);
        self.given.push(given);
        id
    }

    /// Update vertex times and car ranges from an epoch (section 7.2); appends new cars.
    pub fn update(&mut self, epoch: &Epoch) {
        let before = self.now;
        self.now = epoch.time;
        let mut seen = vec![false; self.cars.len()];
        for info in &epoch.cars {
            let Some(route) = info.route.as_deref() else {
                if let Some(&c) = self.car_index.get(&info.id) {
                    let was = self.filed_from(c);
                    // The route is over: whatever was left of it has been passed.
                    let car = &self.cars[c as usize];
                    let (from, end) = (car.remaining, car.end);
                    if car.active {
                        self.passed(from..end, before);
                    }
                    let car = &mut self.cars[c as usize];
                    car.active = false;
                    car.pos = info.pos;
                    self.refile(c, was);
                }
                continue;
            };
            match self.car_index.get(&info.id).copied() {
                Some(c) => {
                    seen[c as usize] = true;
                    self.update_car(c, info.pos, route, before);
                }
                None if !route.is_empty() => self.add_car(&info.id, info.pos, route),
                None => {}
            }
        }
        // A car that left the feed without a final epoch can no longer be boarded.
        for (c, s) in seen.into_iter().enumerate() {
            if !s && self.cars[c].active {
                let was = self.filed_from(c as u32);
                self.cars[c].active = false;
                self.refile(c as u32, was);
            }
        }
        self.errors.refresh();
    }

    /// Vertices `range` were passed between the update at `before` and now: each at its last
    /// ETA, clamped to that interval.
    fn passed(&mut self, range: std::ops::Range<u32>, before: f64) {
        for v in range {
            let v = v as usize;
            let at = self.time[v].clamp(before.min(self.now), self.now);
            self.given[v].resolve(at, &mut self.errors);
        }
    }

    /// The first vertex of car `c` that the index holds (`end` when none): its remaining
    /// waypoints while it is active.
    fn filed_from(&self, c: u32) -> u32 {
        let r = &self.cars[c as usize];
        if r.active { r.remaining } else { r.end }
    }

    /// Bring car `c`'s waypoints in the index from `was..end` to `filed_from(c)..end`.
    fn refile(&mut self, c: u32, was: u32) {
        let now = self.filed_from(c);
        for v in was..now {
            self.cells.remove(v);
        }
        for v in now..was {
            self.cells.insert(v, &self.pos);
        }
    }

    fn add_car(&mut self, id: &str, pos: Vec2, route: &[crate::feed::Waypoint]) {
        let c = self.cars.len() as u32;
        let first = self.pos.len() as u32;
        for w in route {
            self.push(w.pos, w.eta, c, w.id);
        }
        let end = self.pos.len() as u32;
        self.cars.push(CarRoute {
            id: id.to_string(),
            first,
            end,
            remaining: first,
            active: true,
            pos,
        });
        self.car_index.insert(id.to_string(), c);
        self.refile(c, end);
    }

    fn update_car(&mut self, c: u32, pos: Vec2, route: &[crate::feed::Waypoint], before: f64) {
        let was = self.filed_from(c);
        let elapsed = self.now - before;
        let car = &mut self.cars[c as usize];
        let (was_active, old_remaining) = (car.active, car.remaining);
        car.pos = pos;
        car.active = !route.is_empty();
        let (first, end) = (car.first as usize, car.end as usize);
        let mut v = car.remaining as usize;
        let mut new_remaining = None;
        for w in route {
            // Route ids increase along the arena range, so one forward scan finds them all.
            while v < end && self.wp_id[v] < w.id {
                v += 1;
            }
            if v >= end || self.wp_id[v] != w.id {
                tracing::debug!(car = %self.cars[c as usize].id, wp = w.id, "waypoint not in the route first seen");
                continue;
            }
            new_remaining.get_or_insert(v);
            if elapsed > 0.0 && self.eta_stats[v].count() > 0 && w.eta.is_finite() {
                self.errors.record_revision(w.eta - self.time[v], elapsed);
            }
            self.last_time[v] = self.time[v];
            self.time[v] = w.eta;
            self.eta_stats[v].push(w.eta);
            self.given[v].note(self.now, w.eta);
        }
        let car = &mut self.cars[c as usize];
        car.remaining = new_remaining
            .map_or(car.end, |v| v as u32)
            .max(first as u32);
        if car.remaining == car.end {
            car.active = false;
        }
        let new_remaining = car.remaining;
        if was_active && new_remaining > old_remaining {
            self.passed(old_remaining..new_remaining, before);
        }
        self.refile(c, was);
    }

    /// Append a drone vertex (a search source) at `pos`, time `time`.
    pub fn add_drone_vertex(&mut self, pos: Vec2, time: f64) -> VertexId {
        self.push(pos, time, NO_CAR, 0)
    }

    /// Append a source vertex for a drone riding car `car`: at the car's position now, attached
    /// to the car so its only successor is the car's next remaining waypoint.
    pub fn add_ride_source(&mut self, car: CarIdx, pos: Vec2, time: f64) -> VertexId {
        self.push(pos, time, car.0, 0)
    }

    /// The goal vertex.
    pub fn goal(&self) -> VertexId {
        self.goal
    }

    /// Time of the latest epoch.
    pub fn now(&self) -> f64 {
        self.now
    }

    /// Number of vertices.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// True when only the goal exists.
    pub fn is_empty(&self) -> bool {
        self.pos.len() <= 1
    }

    /// Number of remaining waypoint vertices of active cars (the searchable |V|).
    pub fn num_remaining(&self) -> usize {
        self.cars
            .iter()
            .filter(|c| c.active)
            .map(|c| (c.end - c.remaining) as usize)
            .sum()
    }

    /// Position of a vertex.
    pub fn pos(&self, v: VertexId) -> Vec2 {
        self.pos[v.0 as usize]
    }

    /// Current time stamp (ETA) of a vertex.
    pub fn time(&self, v: VertexId) -> f64 {
        self.time[v.0 as usize]
    }

    /// Standard deviation of the ETAs observed so far for a waypoint vertex (two or more seen).
    pub fn eta_std(&self, v: VertexId) -> Option<f64> {
        self.eta_stats[v.0 as usize].std()
    }

    /// The feed's ETA drift rate, s^2 per s: the mean squared change of a waypoint's ETA per
    /// second between two observations, over all waypoints seen so far (`None` before the
    /// second epoch). The ETAs of a random walk of changes spread by its square root.
    pub fn eta_drift_rate(&self) -> Option<f64> {
        self.errors.drift_rate()
    }

    /// The feed's ETA errors learnt so far ([`EtaErrors`]).
    pub fn eta_errors(&self) -> &EtaErrors {
        &self.errors
    }

    /// The forecast of when the car reaches waypoint `v`, relative to its current ETA, from
    /// the errors the feed has shown so far ([`EtaForecast`]); `default_std` is the spread of a
    /// waypoint observed fewer than twice. The planner's D (the paper's) takes the spread of the
    /// ETAs observed for `v` so far; the arrival the drone meets is what this forecasts.
    pub fn eta_forecast(&self, v: VertexId, default_std: f64) -> EtaForecast<'_> {
        let ahead = self.time(v) - self.now;
        EtaForecast::learnt(&self.errors, ahead, self.eta_std(v), default_std)
    }

    /// The ETA of a vertex at the previous update.
    pub fn last_time(&self, v: VertexId) -> f64 {
        self.last_time[v.0 as usize]
    }

    /// The car a vertex belongs to (`None` for drone vertices).
    pub fn car(&self, v: VertexId) -> Option<CarIdx> {
        let c = self.car_of[v.0 as usize];
        (c != NO_CAR).then_some(CarIdx(c))
    }

    /// The waypoint id of a car vertex (0 for drone vertices).
    pub fn waypoint_id(&self, v: VertexId) -> u32 {
        self.wp_id[v.0 as usize]
    }

    /// True for a car's waypoint vertex (not a drone or ride-source vertex).
    pub fn is_waypoint(&self, v: VertexId) -> bool {
        let c = self.car_of[v.0 as usize];
        c != NO_CAR && (self.cars[c as usize].first..self.cars[c as usize].end).contains(&v.0)
    }

    /// Number of cars seen so far (car indices are `0..cars_len()`).
    pub fn cars_len(&self) -> usize {
        self.cars.len()
    }

    /// The route of a car.
    pub fn car_route(&self, c: CarIdx) -> &CarRoute {
        &self.cars[c.0 as usize]
    }

    /// The index of the car with feed id `id`.
    pub fn car_by_id(&self, id: &str) -> Option<CarIdx> {
        self.car_index.get(id).map(|&c| CarIdx(c))
    }

    /// The vertex of waypoint `wp` of car `car`.
    pub fn waypoint_vertex(&self, car: CarIdx, wp: u32) -> Option<VertexId> {
        let r = &self.cars[car.0 as usize];
        let ids = &self.wp_id[r.first as usize..r.end as usize];
        ids.binary_search(&wp)
            .ok()
            .map(|i| VertexId(r.first + i as u32))
    }

    /// True while vertex `v` (a waypoint) is not yet passed and its car is active.
    pub fn is_remaining(&self, v: VertexId) -> bool {
        match self.car(v) {
            Some(c) => {
                let r = &self.cars[c.0 as usize];
                r.active && (r.remaining..r.end).contains(&v.0)
            }
            None => false,
        }
    }
}
