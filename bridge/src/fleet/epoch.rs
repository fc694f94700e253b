//! The epoch in two halves: the routes with ETAs of the cars that do not depend on the travel
//! times being fetched, then the rest and everything else.
//!
//! Why: the SUMO shell fetches SUMO's current travel times of the unlearned edges ahead just
//! before the epoch. A car whose remaining route has none of those edges reads nothing the
//! answer changes (learned times, the lights' phases, already known), so its ETAs can be
//! computed while SUMO answers; the others after. Each car's route is the same function of the
//! same inputs either way, and everything with an order (the tracker's predictions, the list of
//! cars) happens in the second half in the cars' order, so the epoch is the same.

use super::{Car, Fleet, Life, take_track};
use crate::net::EdgeIdx;
use dreamr_planner::feed::{CarInfo, Epoch, Waypoint};

/// An epoch begun by [`Fleet::epoch_begin`], to finish with [`Fleet::epoch_finish`].
#[derive(Debug)]
pub struct EpochDraft {
    time: f64,
    /// The cars to look at, in creation order (`Fleet::live` sorted).
    live: Vec<usize>,
    /// Per car of `live`: its route if computed already.
    routes: Vec<Option<Vec<Waypoint>>>,
    /// The next car of `live` [`Fleet::epoch_prefetch`] looks at.
    next: usize,
}

impl EpochDraft {
    /// How many cars' routes were computed already.
    pub fn computed(&self) -> usize {
        self.routes.iter().filter(|r| r.is_some()).count()
    }
}

impl Fleet {
    /// The epoch at `time`: every active car with its remaining waypoints and ETAs, plus every
    /// feed id that finished since the last epoch (route `None`, reported once). Records the
    /// ETAs in the quality tracker.
    pub fn epoch(&mut self, time: f64) -> Epoch {
        let draft = self.epoch_begin(time);
        self.epoch_finish(draft)
    }

    /// Begins the epoch at `time` (nothing computed yet; see [`Self::epoch_prefetch`]).
    pub fn epoch_begin(&mut self, time: f64) -> EpochDraft {
        // Cars activated since the last epoch were appended; the epoch lists cars in creation
        // order.
        let cars = &self.cars;
        self.live.sort_unstable_by_key(|&k| cars[k].seq);
        let live = std::mem::take(&mut self.live);
        let routes = vec![None; live.len()];
        EpochDraft {
            time,
            live,
            routes,
            next: 0,
        }
    }

    /// Computes the routes of up to `cars` more cars of `draft` ahead of
    /// [`Self::epoch_finish`], skipping those whose remaining route has an edge for which
    /// `pending` holds (edges whose travel time will be set before `epoch_finish`); returns
    /// whether cars are left. Between the two, only travel times of `pending` edges may
    /// change; then the epoch is the one [`Self::epoch`] gives at the end, however many cars
    /// were done ahead.
    pub fn epoch_prefetch(
        &self,
        draft: &mut EpochDraft,
        pending: impl Fn(EdgeIdx) -> bool,
        cars: usize,
    ) -> bool {
        let end = draft.next.saturating_add(cars).min(draft.live.len());
        for n in draft.next..end {
            let car = &self.cars[draft.live[n]];
            let offered = car.life == Life::Active && car.cold.rideable;
            let Some(plan) = car.cold.plan.as_ref().filter(|_| offered) else {
                continue;
            };
            let Some(o) = car.last.as_ref() else {
                continue;
            };
            // From the span the car is on (as the ETAs' clock starts).
            let i = o.route_index().min(plan.edges.len().saturating_sub(1));
            let ahead = plan.edges.get(i..).unwrap_or(&[]);
            if !ahead.iter().any(|&e| pending(e)) {
                draft.routes[n] = self.route_of(car, draft.time);
            }
        }
        draft.next = end;
        end < draft.live.len()
    }

    /// Finishes an epoch begun by [`Self::epoch_begin`].
    pub fn epoch_finish(&mut self, draft: EpochDraft) -> Epoch {
        let EpochDraft {
            time, live, routes, ..
        } = draft;
        let mut keep = Vec::with_capacity(live.len());
        let mut cars = Vec::with_capacity(live.len());
        for (&k, route) in live.iter().zip(routes) {
            let car = &mut self.cars[k];
            if car.cold.rideable {
                cars.append(&mut car.cold.finished);
            } else {
                car.cold.finished.clear();
            }
            if car.life != Life::Active {
                car.life = Life::Done;
                continue;
            }
            keep.push(k);
            if !car.cold.rideable {
                // Traffic only: its sub-step track is dropped, nothing is predicted for it.
                car.track_n = 0;
                car.track.clear();
                continue;
            }
            let Some(route) = route.or_else(|| self.route_of(&self.cars[k], time)) else {
                continue;
            };
            let car = &mut self.cars[k];
            let slot = match car.cold.eta_slot {
                Some(s) => s,
                None => {
                    let s = self.eta.slot(&car.cold.feed_id);
                    car.cold.eta_slot = Some(s);
                    s
                }
            };
            self.eta
                .predict_all_at(slot, time, route.iter().map(|w| (w.id, w.eta)));
            let track = take_track(&mut self.tracks, k, car);
            cars.push(CarInfo {
                id: car.cold.feed_id.clone(),
                pos: self.frames.sumo_to_planner(car.centre),
                route: (!route.is_empty()).then_some(route),
                track,
            });
        }
        self.live = keep;
        self.compact();
        let epoch = Epoch {
            index: self.epoch_index,
            time,
            cars,
        };
        self.epoch_index += 1;
        epoch
    }

    /// Car `car`'s remaining waypoints with their ETAs at `time` (`None`: it has no route or
    /// no observation yet).
    fn route_of(&self, car: &Car, time: f64) -> Option<Vec<Waypoint>> {
        let (Some(o), Some(plan)) = (&car.last, &car.cold.plan) else {
            return None;
        };
        let span_elapsed = match car.entered {
            Some((ri, at, true)) if ri == o.route_index() => Some(time - at),
            _ => None,
        };
        let mut route = Vec::with_capacity(plan.waypoints.len());
        let hint = (car.seg, car.wp_bounds);
        let (net, times) = (&self.net, &self.times);
        plan.for_each_eta_hinted(net, o, span_elapsed, hint, times, time, |w, eta| {
            route.push(Waypoint {
                id: w.id,
                pos: self.frames.sumo_to_planner(w.pos),
                eta,
            });
        });
        Some(route)
    }
}
