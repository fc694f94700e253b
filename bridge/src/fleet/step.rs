//! The fleet's per-step update on the fast path: each row found in the last step's order
//! ([`Fleet::resolve_step`]), then its car advanced (centre, track, waypoint passes, learned
//! span times; [`Fleet::advance_step`]).
//!
//! This runs for every vehicle at every SUMO step, right after SUMO's own step has evicted the
//! fleet from the caches, so it is written to touch as little as it can: the last step's rows
//! instead of a hash table, the car's inline state instead of its route.

use super::rows::StepRows;
use super::{Fleet, Life, RouteNeeded, Row, STOPPED, StepEvents, heading};
use crate::fleet::FleetEvent;
use crate::net::XY;
use crate::waypoints::Obs;
use dreamr_planner::feed::TrackPoint;

impl Fleet {
    /// Feeds one SUMO step at `time`: every vehicle's row (all vehicles on the network) and the
    /// step's event lists. Returns the vehicles whose route must be fetched (new, rerouted,
    /// back from a teleport), to be answered with [`Fleet::set_route`]. A new id or a changed
    /// route id that is not UTF-8 is logged and its row skipped.
    ///
    /// The same as [`Fleet::resolve_step`] then [`Fleet::advance_step`].
    pub fn observe_step<'a>(
        &mut self,
        time: f64,
        rows: impl IntoIterator<Item = Row<'a>>,
        ev: &StepEvents,
    ) -> Vec<RouteNeeded> {
        let rows: Vec<Row<'a>> = rows.into_iter().collect();
        let keys = rows.iter().enumerate().map(|(k, r)| (k, r.id, r.route_id));
        let needed = self.resolve_step(time, keys, ev);
        self.advance_step(|k| Some(rows[k].obs));
        needed
    }

    /// The first half of a step at `time`: the step's arrivals and teleports finish their
    /// cars, each row (`(key, id, route id)`, in the step's order) is matched with its car (a
    /// new vehicle gets one), and the vehicles whose route must be fetched are returned, as by
    /// [`Fleet::observe_step`]. Nothing is advanced: [`Fleet::advance_step`] does that, reading
    /// each row's observation by its key, once the routes are fetched (or while SUMO steps).
    ///
    /// Why split: the routes must be read at this step's state, and SUMO's next step can only
    /// be sent after that; with the split, the rows are read once and the cars advance while
    /// SUMO works.
    pub fn resolve_step<'a>(
        &mut self,
        time: f64,
        rows: impl IntoIterator<Item = (usize, &'a [u8], &'a [u8])>,
        ev: &StepEvents,
    ) -> Vec<RouteNeeded> {
        self.step += 1;
        for id in &ev.arrived {
            self.finish_id(id, time, FleetEvent::Arrived);
        }
        for id in &ev.teleport_start {
            self.finish_id(id, time, FleetEvent::Teleported);
        }
        let mut needed = Vec::new();
        let mut seen_active = 0;
        let prev = std::mem::take(&mut self.rows);
        let mut next = std::mem::take(&mut self.spare_rows);
        next.clear();
        let mut cursor = 0;
        for (key, id, route_id) in rows {
            let Some((k, prev_row)) = self.car_of(id, &prev, &mut cursor) else {
                continue;
            };
            let car = &mut self.cars[k];
            // The route id bytes equal to the last step's: the comparison with the car's route
            // id is the one made then (unless the route was set since).
            let same_route = match (prev_row, car.route_same) {
                (Some(j), Some(same)) if prev.route(j) == route_id => same,
                _ => car.cold.route_id.as_bytes() == route_id,
            };
            let active = car.life == Life::Active;
            let settled = active && same_route;
            if !settled {
                let Ok(route_id) = std::str::from_utf8(route_id) else {
                    tracing::warn!("vehicle {}: route id is not utf-8", car.cold.sumo_id);
                    continue;
                };
                needed.push(RouteNeeded {
                    id: car.cold.sumo_id.clone(),
                    new: car.life == Life::New,
                });
                route_id.clone_into(&mut car.cold.pending_route_id);
            }
            car.route_same = Some(same_route);
            car.seen_step = self.step;
            car.row = next.push(k, id, route_id, settled, key);
            // Counted once per car: SUMO reports each vehicle once per step.
            seen_active += usize::from(active);
        }
        self.rows = next;
        self.spare_rows = prev;
        self.resolved = Some((time, seen_active));
        needed
    }

    /// The second half of the step [`Fleet::resolve_step`] began: each matched row's car gets
    /// its observation (`obs` of the row's key) and, when it is active on the same route,
    /// advances (centre, track, waypoint passes, learned span times); active cars absent from
    /// the step vanish. A no-op without a resolved step; a row whose key has no observation
    /// is left as it was.
    pub fn advance_step(&mut self, obs: impl Fn(usize) -> Option<Obs>) {
        let Some((time, seen_active)) = self.resolved.take() else {
            return;
        };
        for row in 0..self.rows.len() {
            let (Some(k), Some(o)) = (self.rows.car(row), obs(self.rows.key(row))) else {
                continue;
            };
            self.cars[k].last = Some(o);
            if self.rows.settled(row) {
                self.advance(k, time);
            }
        }
        if seen_active != self.n_active {
            self.vanish_unseen(time);
        }
    }

    /// The car observed as `id`: the one expected at the cursor in the last step's order
    /// (or the one after, when a vehicle left), else by hash, else a new car.
    /// Also returns the car's row in the last step, if it was observed then.
    fn car_of(
        &mut self,
        id: &[u8],
        prev: &StepRows,
        cursor: &mut usize,
    ) -> Option<(usize, Option<usize>)> {
        for j in [*cursor, *cursor + 1] {
            if let Some(k) = prev.car(j)
                && prev.id(j) == id
            {
                *cursor = j + 1;
                return Some((k, Some(j)));
            }
        }
        if let Some(&k) = self.by_sumo.get(id) {
            // Resynchronise the cursor after this car's row of the last step.
            let r = self.cars[k].row;
            if prev.car(r) == Some(k) {
                *cursor = r + 1;
                return Some((k, Some(r)));
            }
            return Some((k, None));
        }
        if let Some(k) = self.unpark(id) {
            return Some((k, None));
        }
        match std::str::from_utf8(id) {
            Ok(s) => Some((self.add_car(s), None)),
            Err(_) => {
                let lossy = String::from_utf8_lossy(id);
                tracing::warn!("vehicle id {lossy:?} is not utf-8; observation skipped");
                None
            }
        }
    }

    /// Updates car `k`'s centre, track and waypoint passes from its last observation.
    pub(super) fn advance(&mut self, k: usize, time: f64) {
        let car = &mut self.cars[k];
        let (Some(o), true) = (car.last, car.life != Life::New) else {
            return;
        };
        // Stopped cars and cars on straight lanes keep their angle from step to step; its sine
        // and cosine were a quarter of this update.
        let h = match car.heading {
            Some((angle, h)) if angle == o.angle.to_bits() => h,
            _ => heading(o.angle),
        };
        car.heading = Some((o.angle.to_bits(), h));
        let half = car.length / 2.0;
        car.centre = XY([o.front[0] - h[0] * half, o.front[1] - h[1] * half]);
        let point = TrackPoint {
            time,
            pos: self.frames.sumo_to_planner(car.centre),
        };
        super::push_track(&mut self.tracks, k, car, point);
        // The car keeps its edge's segment and the waypoints around its centre, so a step
        // that changes neither reads nothing of the route (after SUMO's step the route's
        // arrays are out of the caches; the car is read anyway).
        let ri = o.route_index();
        let plan = || car.cold.plan.as_ref();
        let seg = match car.seg {
            Some(s) if s.route_index == ri => Some(s),
            _ => plan().and_then(|p| p.segment(&self.net, ri)),
        };
        car.seg = seg;
        let c = seg.map_or(0.0, |s| s.front_dist(&o)) - half;
        if let (Some((_, t0)), true) = (car.last_centre_dist, o.speed < STOPPED) {
            car.span_stopped += time - t0;
        }
        if let Some((c0, t0)) = car.last_centre_dist {
            let cached = car.wp_bounds.filter(|b| b.fits(c0));
            if !cached.is_some_and(|b| b.passes_none(c0, c))
                && let Some(plan) = car.cold.plan.as_ref()
            {
                let from = cached.map_or_else(|| plan.first_ahead(c0, car.wp_ahead), |b| b.index);
                let mut passed = 0;
                for (wp, t) in plan.passed_from(from, c0, t0, c, time) {
                    // No slot: nothing was predicted for this feed id yet.
                    if let Some(s) = car.cold.eta_slot {
                        self.eta.passed_at(s, wp, t);
                    }
                    passed += 1;
                }
                car.wp_ahead = from + passed;
                car.wp_bounds = plan.bounds(car.wp_ahead);
            }
        }
        car.last_centre_dist = Some((c, time));
        if car.stops
            && let Some(plan) = car.cold.plan.as_mut()
        {
            plan.observe_stops(c + half, o.speed, time);
        }
        match car.entered {
            Some((ei, et, seen)) if ri > ei => {
                // Time stood at planned stops is the stops', not the span's.
                let stood = if car.stops {
                    car.cold.plan.as_mut().map_or(0.0, |p| p.take_span_dwell())
                } else {
                    0.0
                };
                // A route index past the plan's end (SUMO's route and the fetched one out of
                // step) learns nothing.
                if seen
                    && ri == ei + 1
                    && let Some(plan) = car.cold.plan.as_ref()
                    && let (Some(&from), Some(&to)) = (plan.edges.get(ei), plan.edges.get(ri))
                {
                    let (spent, still) = if stood > 0.0 {
                        (time - et - stood, (car.span_stopped - stood).max(0.0))
                    } else {
                        (time - et, car.span_stopped)
                    };
                    self.times.observe(&self.net, from, to, spent, still);
                }
                car.entered = Some((ri, time, true));
                car.span_stopped = 0.0;
            }
            None => car.entered = Some((ri, time, false)),
            Some(_) => {}
        }
    }
}
