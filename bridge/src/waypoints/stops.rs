//! A vehicle's planned stops (bus stops, parking areas, plain lane stops) on its route, and
//! what they add to its ETAs.
//!
//! A vehicle that stops at a stop it has not reached yet stands there for
//! `max(duration, until - arrival)` and loses the time of braking to a halt and accelerating
//! back to speed (`v / 2 * (1 / decel + 1 / accel)` against driving through at `v`); at a stop
//! it has reached, only the rest of its dwell (`max(arrival + duration, until) - now`) and the
//! acceleration's loss remain. Every waypoint past a stop gets what the stop adds, and so does
//! the time the traffic lights further on are predicted at.
//!
//! Which stop is next is tracked from the vehicle's observations (only for vehicles that have
//! stops): it has arrived once it stands within the stop's extent, and left once it moves again
//! or is past the stop's end.

use super::RoutePlan;
use crate::net::Network;

/// One planned stop as SUMO lists it, on the episode clock.
#[derive(Debug, Clone, PartialEq)]
pub struct Stop {
    /// The lane id (`<edge>_<index>`).
    pub lane: String,
    /// Start of the stop's extent on the lane (m).
    pub start_pos: f64,
    /// End of the extent (m): where the front halts on a free stop.
    pub end_pos: f64,
    /// Seconds the vehicle stands there (at least); for a stop already reached, counted from
    /// `arrived`.
    pub duration: f64,
    /// The episode time before which it does not leave.
    pub until: Option<f64>,
    /// The episode time it arrived, if it is at the stop.
    pub arrived: Option<f64>,
}

/// A vehicle's acceleration and deceleration (m/s²) and top speed (m/s): the time it loses at
/// a stop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    /// Maximum acceleration.
    pub accel: f64,
    /// Comfortable deceleration.
    pub decel: f64,
    /// Its top speed.
    pub max_speed: f64,
}

impl Default for Motion {
    /// SUMO's defaults for a passenger car (Krauss: 2.6 and 4.5 m/s², 55.56 m/s).
    fn default() -> Self {
        Motion {
            accel: 2.6,
            decel: 4.5,
            max_speed: 55.56,
        }
    }
}

impl Motion {
    /// Seconds lost braking from `v` to a halt and accelerating back to `v`, against passing at
    /// `v` (each half of the speed change costs `v / 2a`).
    pub fn stop_loss(&self, v: f64) -> f64 {
        self.brake_loss(v) + self.start_loss(v)
    }

    /// Seconds lost braking from `v` to a halt.
    pub fn brake_loss(&self, v: f64) -> f64 {
        let v = v.clamp(0.0, self.max_speed);
        if self.decel > 0.0 {
            v / (2.0 * self.decel)
        } else {
            0.0
        }
    }

    /// Seconds lost accelerating from a halt to `v`.
    pub fn start_loss(&self, v: f64) -> f64 {
        let v = v.clamp(0.0, self.max_speed);
        if self.accel > 0.0 {
            v / (2.0 * self.accel)
        } else {
            0.0
        }
    }
}

/// A stop placed on a route: its extent in route distances (front terms).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RouteStop {
    /// The route edge it is on.
    pub route_index: usize,
    /// Route distance of the front at the start of the extent.
    pub front_start: f64,
    /// Route distance of the front where it halts (the extent's end).
    pub front_end: f64,
    /// See [`Stop::duration`].
    pub duration: f64,
    /// See [`Stop::until`].
    pub until: Option<f64>,
    /// The episode time the vehicle arrived, once it is at the stop.
    pub arrived: Option<f64>,
}

/// How far (m) outside a stop's extent a standing vehicle still counts as at the stop.
const AT_STOP: f64 = 2.0;

/// Below this speed (m/s) a vehicle stands (as the fleet's `STOPPED`).
const STANDING: f64 = 0.5;

impl RouteStop {
    /// Seconds the vehicle stands at the stop when it arrives at `arrival`.
    pub fn dwell(&self, arrival: f64) -> f64 {
        let until = self.until.map_or(0.0, |u| u - arrival);
        self.duration.max(until).max(0.0)
    }

    /// Seconds of its dwell left at `now` for a vehicle at the stop since `arrived`.
    pub fn remaining(&self, arrived: f64, now: f64) -> f64 {
        let end = (arrived + self.duration).max(self.until.unwrap_or(f64::NEG_INFINITY));
        (end - now).max(0.0)
    }
}

/// A route's stops and the vehicle's progress through them.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct RouteStops {
    /// In route order.
    pub(super) stops: Vec<RouteStop>,
    /// The first stop not left yet.
    pub(super) next: usize,
    pub(super) motion: Motion,
    /// Seconds stood at stops on the current span (left out of its learned time).
    pub(super) span_dwell: f64,
}

impl RouteStops {
    /// `stops` placed on `plan`'s edges in order, from the edge of front route distance
    /// `front_now` on (a stop whose lane is not on the rest of the route, or which is a
    /// waypoint passed without halting, is left out).
    pub(super) fn place(
        plan: &RoutePlan,
        net: &Network,
        stops: &[Stop],
        motion: Motion,
        front_now: f64,
    ) -> RouteStops {
        let mut from = plan.edge_at(front_now);
        let mut last_end = f64::NEG_INFINITY;
        let mut placed = Vec::with_capacity(stops.len());
        for s in stops {
            let Some((edge, _)) = s.lane.rsplit_once('_') else {
                continue;
            };
            let Some(e) = net.edge_idx(edge) else {
                continue;
            };
            let len = net.edge(e).length();
            let (start, end) = (s.start_pos.clamp(0.0, len), s.end_pos.clamp(0.0, len));
            // The first occurrence of the edge from the last stop's on, past that stop.
            let Some(i) = (from..plan.edges.len())
                .find(|&i| plan.edges[i] == e && plan.starts[i] + end > last_end)
            else {
                continue;
            };
            let stop = RouteStop {
                route_index: i,
                front_start: plan.starts[i] + start.min(end),
                front_end: plan.starts[i] + end,
                duration: s.duration.max(0.0),
                until: s.until,
                arrived: s.arrived,
            };
            from = i;
            last_end = stop.front_end;
            placed.push(stop);
        }
        RouteStops {
            stops: placed,
            next: 0,
            motion,
            span_dwell: 0.0,
        }
    }

    /// The stops not left yet.
    pub(super) fn ahead(&self) -> &[RouteStop] {
        self.stops.get(self.next..).unwrap_or(&[])
    }

    /// A step's observation of the vehicle at `time`: its front at route distance `front`,
    /// moving at `speed`.
    pub(super) fn observe(&mut self, front: f64, speed: f64, time: f64) {
        while let Some(s) = self.stops.get_mut(self.next) {
            match s.arrived {
                None if front > s.front_end + AT_STOP => {}
                None => {
                    if speed < STANDING && front >= s.front_start - AT_STOP {
                        s.arrived = Some(time);
                    }
                    return;
                }
                Some(_) if speed < STANDING && front <= s.front_end + AT_STOP => return,
                Some(at) => self.span_dwell += (time - at).max(0.0),
            }
            // Left (or passed without halting): the next one.
            self.next += 1;
        }
    }
}

impl RoutePlan {
    /// The planned stops not left yet (route order).
    pub fn stops_ahead(&self) -> &[RouteStop] {
        self.stops.as_ref().map_or(&[], |s| s.ahead())
    }

    /// Whether the route has planned stops (then each step's observation goes to
    /// [`Self::observe_stops`]).
    pub fn has_stops(&self) -> bool {
        self.stops.is_some()
    }

    /// A step's observation at `time` of the vehicle's front at route distance `front`,
    /// moving at `speed`: arrivals at and departures from its stops.
    pub fn observe_stops(&mut self, front: f64, speed: f64, time: f64) {
        if let Some(s) = self.stops.as_mut() {
            s.observe(front, speed, time);
        }
    }

    /// Seconds stood at stops on the span the vehicle is on, reset for the next span (its
    /// learned travel time leaves them out).
    pub fn take_span_dwell(&mut self) -> f64 {
        self.stops
            .as_mut()
            .map_or(0.0, |s| std::mem::take(&mut s.span_dwell))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::{XY, read_net};
    use crate::waypoints::{Obs, TravelTimes, WaypointConfig};

    /// `testdata/line-net.xml`: edges a (300 m), b (300 m), c (400 m) in a line, 10 m
    /// junctions; b starts at route distance 310.
    fn net() -> Network {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("testdata/line-net.xml");
        read_net(&p).unwrap()
    }

    fn edges(net: &Network) -> Vec<crate::net::EdgeIdx> {
        ["a", "b", "c"].map(|e| net.edge_idx(e).unwrap()).to_vec()
    }

    /// A 20 s stop halting the front at 120 m on b (route distance 430).
    fn stop(until: Option<f64>) -> Stop {
        Stop {
            lane: "b_0".into(),
            start_pos: 100.0,
            end_pos: 120.0,
            duration: 20.0,
            until,
            arrived: None,
        }
    }

    /// No time lost braking or accelerating (a top speed of 0).
    const NO_LOSS: Motion = Motion {
        accel: 1.0,
        decel: 1.0,
        max_speed: 0.0,
    };

    fn plan(net: &Network, stops: &[Stop], motion: Motion) -> RoutePlan {
        let cfg = WaypointConfig::default();
        RoutePlan::with_stops(net, edges(net), 4.0, 4.0, 1, &cfg, stops, motion)
    }

    /// A vehicle with its front at route distance `front` on edge `index` starting at `start`.
    fn obs(front: f64, start: f64, index: i32, speed: f64) -> Obs {
        Obs {
            front: XY([front, 0.0]),
            angle: 90.0,
            speed,
            on_internal: false,
            lane_pos: front - start,
            route_index: index,
        }
    }

    /// The ETAs of `p` and of the same plan without its stops, at `now`.
    fn etas_with_and_without(
        net: &Network,
        p: &RoutePlan,
        o: &Obs,
        now: f64,
    ) -> Vec<(f64, f64, f64)> {
        let times = TravelTimes::free_flow(net);
        let mut bare = p.clone();
        bare.stops = None;
        let with = p.etas(net, o, None, &times, now);
        let without = bare.etas(net, o, None, &times, now);
        assert_eq!(with.len(), without.len());
        with.iter()
            .zip(&without)
            .map(|(a, b)| (a.0.centre_dist, a.1, b.1))
            .collect()
    }

    #[test]
    fn the_dwell_is_the_duration_or_the_wait_for_until() {
        let s = |duration, until| RouteStop {
            route_index: 0,
            front_start: 0.0,
            front_end: 10.0,
            duration,
            until,
            arrived: None,
        };
        assert_eq!(s(20.0, None).dwell(100.0), 20.0);
        assert_eq!(s(20.0, Some(130.0)).dwell(100.0), 30.0);
        assert_eq!(s(20.0, Some(110.0)).dwell(100.0), 20.0);
        assert_eq!(s(0.0, Some(90.0)).dwell(100.0), 0.0);
        // At the stop since 100 s: what is left of it.
        assert_eq!(s(20.0, None).remaining(100.0, 105.0), 15.0);
        assert_eq!(s(20.0, Some(130.0)).remaining(100.0, 105.0), 25.0);
        assert_eq!(s(20.0, None).remaining(100.0, 125.0), 0.0);
        // Braking from and accelerating back to 8 m/s at 2 and 4 m/s²; capped by the top speed.
        let m = Motion {
            accel: 2.0,
            decel: 4.0,
            max_speed: 6.0,
        };
        assert_eq!(
            Motion {
                max_speed: 50.0,
                ..m
            }
            .stop_loss(8.0),
            2.0 + 1.0
        );
        assert_eq!(m.stop_loss(8.0), 1.5 + 0.75);
        assert_eq!(m.start_loss(8.0), 1.5);
    }

    #[test]
    fn waypoints_past_a_stop_ahead_include_its_dwell_and_a_waypoint_sits_at_it() {
        let net = net();
        let p = plan(&net, &[stop(None)], NO_LOSS);
        // The centre halts at 430 - 2; the waypoint is a metre behind it.
        assert!(
            p.waypoints.iter().any(|w| w.centre_dist == 427.0),
            "{:?}",
            p.waypoints
        );
        let ids: Vec<u32> = p.waypoints.iter().map(|w| w.id).collect();
        assert_eq!(ids, (1..=ids.len() as u32).collect::<Vec<_>>());
        let o = obs(4.0, 0.0, 0, 10.0);
        for (c, with, without) in etas_with_and_without(&net, &p, &o, 0.0) {
            let extra = if c + 2.0 > 430.0 { 20.0 } else { 0.0 };
            assert!(
                (with - without - extra).abs() < 1e-9,
                "at {c}: {with} vs {without}"
            );
        }
        // With the time lost braking and accelerating, at the model's speed on b (at most
        // the top speed, 10 m/s here).
        let m = Motion {
            accel: 2.0,
            decel: 4.0,
            max_speed: 10.0,
        };
        let p = plan(&net, &[stop(None)], m);
        for (c, with, without) in etas_with_and_without(&net, &p, &o, 0.0) {
            let extra = if c + 2.0 > 430.0 {
                20.0 + 2.5 + 1.25
            } else {
                0.0
            };
            assert!(
                (with - without - extra).abs() < 1e-9,
                "at {c}: {with} vs {without}"
            );
        }
    }

    #[test]
    fn waypoints_at_stops_keep_the_spacing_and_the_cap() {
        let net = net();
        // Stops halting at 430 m (b) and 740 m (c); a third 20 m after the second.
        let on_c = |end: f64| Stop {
            lane: "c_0".into(),
            start_pos: end - 20.0,
            end_pos: end,
            ..stop(None)
        };
        let stops = [stop(None), on_c(120.0), on_c(140.0)];
        for (spacing, cap) in [(150.0, 15), (150.0, 3), (100.0, 2), (20.0, 15)] {
            let cfg = WaypointConfig {
                min_spacing: spacing,
                max_waypoints: cap,
                edge_margin: 8.0,
            };
            let p = RoutePlan::with_stops(&net, edges(&net), 4.0, 4.0, 1, &cfg, &stops, NO_LOSS);
            let w = &p.waypoints;
            assert!(!w.is_empty() && w.len() <= cap, "{spacing} {cap}: {w:?}");
            assert!(w[0].centre_dist - 2.0 >= spacing * 0.999, "{w:?}");
            for pair in w.windows(2) {
                assert!(
                    pair[1].centre_dist - pair[0].centre_dist >= spacing * 0.999,
                    "{w:?}"
                );
                assert_eq!(pair[1].id, pair[0].id + 1);
            }
            // Room for both: at each of the first two stops (the third is 20 m on).
            if cap == 15 && spacing == 150.0 {
                for c in [427.0, 737.0] {
                    assert!(w.iter().any(|w| w.centre_dist == c), "{c}: {w:?}");
                }
                assert!(!w.iter().any(|w| w.centre_dist == 757.0), "{w:?}");
            }
        }
    }

    #[test]
    fn an_until_time_past_the_arrival_sets_the_dwell() {
        let net = net();
        let o = obs(4.0, 0.0, 0, 10.0);
        let p = plan(&net, &[stop(Some(100.0))], NO_LOSS);
        let etas = etas_with_and_without(&net, &p, &o, 0.0);
        // The arrival at the stop is the ETA of the waypoint a metre before it plus that metre.
        let &(_, at_wp, _) = etas.iter().find(|e| e.0 == 427.0).unwrap();
        assert!(at_wp < 80.0, "{at_wp}");
        // It leaves at 100 s (the 20 s duration ends sooner).
        for (c, with, without) in etas {
            if c + 2.0 > 430.0 {
                assert!(
                    with - without > 100.0 - at_wp - 1.0,
                    "at {c}: {with} vs {without}"
                );
            }
        }
        // Exactly: the ETA past the stop is 100 s plus the drive from the stop (the same
        // as from the stop on an unstopped plan started there at 100 s).
        let from_stop = obs(430.0, 310.0, 1, 0.0);
        let mut left = p.clone();
        left.stops = None;
        let times = TravelTimes::free_flow(&net);
        let after: Vec<f64> = left
            .etas(&net, &from_stop, None, &times, 100.0)
            .iter()
            .map(|e| e.1)
            .collect();
        let with: Vec<f64> = p
            .etas(&net, &o, None, &times, 0.0)
            .iter()
            .map(|e| e.1)
            .collect();
        let tail = &with[with.len() - after.len()..];
        for (a, b) in tail.iter().zip(&after) {
            assert!((a - b).abs() < 1e-6, "{tail:?} vs {after:?}");
        }
    }

    #[test]
    fn at_the_stop_only_the_rest_of_the_dwell_counts_and_a_stop_left_counts_nothing() {
        let net = net();
        let m = Motion {
            accel: 2.0,
            decel: 4.0,
            max_speed: 10.0,
        };
        let mut p = plan(&net, &[stop(None)], m);
        // Braking into the stop: not there yet.
        p.observe_stops(425.0, 3.0, 48.0);
        assert_eq!(p.stops_ahead()[0].arrived, None);
        // Standing in it at 50 s.
        p.observe_stops(430.0, 0.0, 50.0);
        assert_eq!(p.stops_ahead()[0].arrived, Some(50.0));
        let o = obs(430.0, 310.0, 1, 0.0);
        for (c, with, without) in etas_with_and_without(&net, &p, &o, 62.0) {
            // 8 s of its 20 left, and the start from the halt.
            assert!(
                (with - without - 8.0 - 1.25 * 2.0).abs() < 1e-9,
                "at {c}: {with} vs {without}"
            );
        }
        // Still standing at 70 s; moving off at 71 s: the stop is left, its 21 s kept out of
        // the span's learned time.
        p.observe_stops(430.0, 0.0, 70.0);
        p.observe_stops(431.0, 1.0, 71.0);
        assert!(p.stops_ahead().is_empty());
        assert_eq!(p.take_span_dwell(), 21.0);
        assert_eq!(p.take_span_dwell(), 0.0);
        let o = obs(431.0, 310.0, 1, 1.0);
        for (c, with, without) in etas_with_and_without(&net, &p, &o, 71.0) {
            assert_eq!(with, without, "at {c}");
        }
    }

    #[test]
    fn a_stop_already_reached_when_read_counts_from_its_arrival() {
        let net = net();
        let reached = Stop {
            arrived: Some(40.0),
            ..stop(None)
        };
        // Read at 45 s with 15 s left: SUMO's duration 15 plus the 5 s since the arrival.
        let read = Stop {
            duration: 20.0,
            ..reached
        };
        let p = RoutePlan::with_stops(
            &net,
            edges(&net),
            4.0,
            430.0,
            1,
            &WaypointConfig::default(),
            &[read],
            NO_LOSS,
        );
        let o = obs(430.0, 310.0, 1, 0.0);
        for (c, with, without) in etas_with_and_without(&net, &p, &o, 45.0) {
            assert!(
                (with - without - 15.0).abs() < 1e-9,
                "at {c}: {with} vs {without}"
            );
        }
        // A stop on an edge the rest of the route does not take is left out.
        let elsewhere = Stop {
            lane: "zz_0".into(),
            ..stop(None)
        };
        assert!(!plan(&net, &[elsewhere], NO_LOSS).has_stops());
    }
}
