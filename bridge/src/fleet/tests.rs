//! Scripted fleet scenarios on the line fixture: each event in, the epochs out.

use super::*;
use crate::net::XY;
use crate::net::read_net;
use std::sync::Arc;

fn fleet() -> Fleet {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("testdata/line-net.xml");
    let net = read_net(&path).unwrap();
    let frames = Frames::new(&net.location).unwrap();
    Fleet::new(Arc::new(net), frames, WaypointConfig::default())
}

/// A vehicle driving east along a b c at 10 m/s: its observation at front route distance `d`.
fn obs<'a>(id: &'a str, d: f64, route_id: &'a str) -> Row<'a> {
    let (on_internal, route_index, lane_pos) = if d < 300.0 {
        (false, 0, d)
    } else if d < 310.0 {
        (true, 0, d - 300.0)
    } else if d < 610.0 {
        (false, 1, d - 310.0)
    } else {
        (false, 2, d - 620.0)
    };
    Row {
        id: id.as_bytes(),
        route_id: route_id.as_bytes(),
        obs: Obs {
            front: XY([d, 0.0]),
            angle: 90.0,
            speed: 10.0,
            on_internal,
            lane_pos,
            route_index,
        },
    }
}

fn route() -> Vec<String> {
    ["a", "b", "c"].map(String::from).to_vec()
}

/// Steps `f` from `from` to `to` seconds, the vehicle at 10 m/s from front distance 5.
fn drive(f: &mut Fleet, id: &str, from: u32, to: u32, route_id: &str) {
    for t in from..=to {
        let o = obs(id, 5.0 + 10.0 * t as f64, route_id);
        for need in f.observe_step(t as f64, vec![o], &StepEvents::default()) {
            f.set_route(&need.id, &route(), 4.0, t as f64).unwrap();
        }
    }
}

#[test]
fn departure_gives_a_car_with_centre_position_track_and_waypoints() {
    let mut f = fleet();
    drive(&mut f, "v", 0, 5, "r0");
    assert_eq!(f.take_events(), vec![FleetEvent::Departed("v".into())]);
    let e = f.epoch(5.0);
    assert_eq!(e.cars.len(), 1);
    let car = &e.cars[0];
    // Front at 55 m heading east, 4 m long: centre at 53 m; planner origin at x = 510.
    assert!((car.pos[0] - (53.0 - 510.0)).abs() < 1e-9, "{:?}", car.pos);
    assert_eq!(car.track.len(), 6);
    let route = car.route.as_ref().unwrap();
    assert!(route.len() >= 5 && route[0].eta > 5.0);
    // The next epoch's track holds only the new sub-steps.
    drive(&mut f, "v", 6, 10, "r0");
    assert_eq!(f.epoch(10.0).cars[0].track.len(), 5);
}

#[test]
fn passes_resolve_eta_predictions() {
    let mut f = fleet();
    drive(&mut f, "v", 0, 0, "r0");
    f.epoch(0.0);
    drive(&mut f, "v", 1, 40, "r0");
    let r = f.eta().report();
    let resolved: usize = r.error_by_lookahead.iter().map(|(_, s)| s.count).sum();
    assert!(resolved >= 1, "{r:?}");
    // Constant speed on free-flowing edges at the limit on a: the first waypoint is exact.
    assert!(r.error_by_lookahead[0].1.median_abs < 1.0, "{r:?}");
}

#[test]
fn reroute_finishes_the_old_id_and_continues_under_a_new_one() {
    let mut f = fleet();
    drive(&mut f, "v", 0, 5, "r0");
    f.epoch(5.0);
    f.take_events();
    drive(&mut f, "v", 6, 10, "r1");
    let evs = f.take_events();
    assert_eq!(
        evs,
        vec![FleetEvent::Rerouted {
            old: "v".into(),
            new: "v~1".into()
        }]
    );
    let e = f.epoch(10.0);
    let ids: Vec<(&str, bool)> = e
        .cars
        .iter()
        .map(|c| (c.id.as_str(), c.route.is_some()))
        .collect();
    assert_eq!(ids, vec![("v", false), ("v~1", true)]);
    // New waypoint ids continue after the old ones, so no id is ever reused.
    let old_max = 6;
    assert!(e.cars[1].route.as_ref().unwrap()[0].id > old_max);
    let next = f.epoch(15.0);
    assert_eq!(next.cars.len(), 1, "the finished id is reported once");
}

#[test]
fn arrival_is_reported_once_with_no_route() {
    let mut f = fleet();
    drive(&mut f, "v", 0, 3, "r0");
    f.epoch(3.0);
    let ev = StepEvents {
        arrived: vec!["v".into()],
        ..Default::default()
    };
    assert!(f.observe_step(4.0, vec![], &ev).is_empty());
    let e = f.epoch(5.0);
    assert_eq!(e.cars.len(), 1);
    assert!(e.cars[0].route.is_none());
    assert!(f.epoch(10.0).cars.is_empty());
    assert!(f.take_events().contains(&FleetEvent::Arrived("v".into())));
}

#[test]
fn teleport_finishes_and_the_return_is_a_new_id() {
    let mut f = fleet();
    drive(&mut f, "v", 0, 3, "r0");
    let ev = StepEvents {
        teleport_start: vec!["v".into()],
        ..Default::default()
    };
    f.observe_step(4.0, vec![], &ev);
    assert!(f.position("v").is_none());
    drive(&mut f, "v", 30, 31, "r0");
    let evs = f.take_events();
    assert!(evs.contains(&FleetEvent::Teleported("v".into())));
    assert!(evs.contains(&FleetEvent::Reappeared {
        old: "v".into(),
        new: "v~1".into()
    }));
    assert!(f.position("v~1").is_some());
}

#[test]
fn a_vehicle_missing_from_a_step_vanishes() {
    let mut f = fleet();
    drive(&mut f, "v", 0, 2, "r0");
    drive(&mut f, "w", 0, 2, "r0");
    let keep = obs("w", 40.0, "r0");
    f.observe_step(3.0, vec![keep], &StepEvents::default());
    assert!(f.take_events().contains(&FleetEvent::Vanished("v".into())));
    assert_eq!(f.active_count(), 1);
}

#[test]
fn pickup_stop_puts_the_centre_on_the_waypoint() {
    let mut f = fleet();
    drive(&mut f, "v", 0, 1, "r0");
    let e = f.epoch(1.0);
    let w = e.cars[0].route.as_ref().unwrap()[1];
    let (veh, edge, pos, lane) = f.pickup_stop("v", w.id).unwrap();
    let edge_start = if edge == "b" { 310.0 } else { 0.0 };
    // Front 2 m ahead of the centre.
    let centre_x = f.frames().planner_to_sumo(w.pos)[0];
    assert_eq!((veh.as_str(), lane), ("v", 0));
    assert!((edge_start + pos - 2.0 - centre_x).abs() < 1e-6);
    assert!(f.pickup_stop("nobody", 1).is_none());
}

#[test]
fn unknown_route_edges_are_an_error() {
    let mut f = fleet();
    f.observe_step(0.0, vec![obs("v", 5.0, "r0")], &StepEvents::default());
    let err = f.set_route("v", &["a", "zz"], 4.0, 0.0).unwrap_err();
    assert_eq!(
        err,
        RouteError::UnknownEdge {
            vehicle: "v".into(),
            edge: "zz".into()
        }
    );
    assert!(err.to_string().contains("zz"), "{err}");
    assert_eq!(f.edges_ahead(), Vec::<EdgeIdx>::new());
}

#[test]
fn cars_done_with_are_parked_and_one_back_from_a_teleport_keeps_its_ids_and_order() {
    let mut f = fleet();
    let ids: Vec<String> = std::iter::once("v".to_string())
        .chain((0..40).map(|i| format!("w{i}")))
        .collect();
    for t in 0..=3 {
        let d = 5.0 + 10.0 * t as f64;
        let all: Vec<_> = ids.iter().map(|id| obs(id, d, "r0")).collect();
        for need in f.observe_step(t as f64, all, &StepEvents::default()) {
            f.set_route(&need.id, &route(), 4.0, t as f64).unwrap();
        }
    }
    let first = f.epoch(3.0);
    let old_max = first.cars[0].route.as_ref().unwrap().last().unwrap().id;
    // Every car but w0 leaves: v teleports, the others arrive.
    let ev = StepEvents {
        arrived: ids[2..].to_vec(),
        teleport_start: vec!["v".into()],
    };
    f.observe_step(4.0, vec![obs("w0", 45.0, "r0")], &ev);
    assert_eq!(f.epoch(5.0).cars.len(), 41);
    // 40 cars done with out of 41: parked, w0 alone in the array.
    assert_eq!((f.cars.len(), f.parked.len()), (1, 40));
    // An event for a parked car changes nothing.
    let late = StepEvents {
        arrived: vec!["w7".into()],
        ..Default::default()
    };
    for t in 6..=8 {
        let d = 5.0 + 10.0 * t as f64;
        let back = vec![obs("w0", d, "r0"), obs("v", d, "r0")];
        for need in f.observe_step(t as f64, back, &late) {
            f.set_route(&need.id, &route(), 4.0, t as f64).unwrap();
        }
    }
    let e = f.epoch(8.0);
    let order: Vec<&str> = e.cars.iter().map(|c| c.id.as_str()).collect();
    // Listed in creation order although v came back after w0 in the array.
    assert_eq!(order, ["v~1", "w0"]);
    assert!(e.cars[0].route.as_ref().unwrap()[0].id > old_max);
    assert_eq!(e.cars[0].track.len(), 3);
    assert!(f.take_events().contains(&FleetEvent::Reappeared {
        old: "v".into(),
        new: "v~1".into()
    }));
}

/// A seeded script of departures, reroutes, arrivals, removals, teleports and reordered
/// rows, fed to one fleet a step at a time and to another in two halves as the SUMO feed
/// does (the rows matched and the routes named first, their observations read by key after,
/// in another order of keys): the same routes are asked for, none on a step where nothing
/// happened, and every epoch is the same.
#[test]
fn a_step_in_two_halves_is_the_step() {
    use rand::{Rng, SeedableRng};
    struct Veh {
        id: String,
        start: u32,
        route: u32,
        away_until: u32,
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let (mut f, mut halves) = (fleet(), fleet());
    let mut vehs: Vec<Veh> = Vec::new();
    let mut quiet_steps = 0;
    let mut ahead_seen = false;
    for t in 0..400u32 {
        let mut ev = StepEvents::default();
        let mut changed = false;
        if rng.random_bool(0.15) {
            let id = format!("v{t}");
            vehs.push(Veh {
                id,
                start: t,
                route: 0,
                away_until: 0,
            });
            changed = true;
        }
        let here: Vec<usize> = (0..vehs.len())
            .filter(|&i| vehs[i].away_until <= t)
            .collect();
        if let Some(&i) = here.get(rng.random_range(0..here.len().max(1))) {
            match rng.random_range(0..20) {
                0 => {
                    vehs[i].route += 1;
                    changed = true;
                }
                1 => {
                    ev.teleport_start.push(vehs[i].id.clone());
                    vehs[i].away_until = t + 3;
                }
                2 => {
                    ev.arrived.push(vehs[i].id.clone());
                    vehs[i].away_until = u32::MAX;
                }
                3 => vehs[i].away_until = u32::MAX,
                _ => {}
            }
            changed |= !ev.arrived.is_empty() || !ev.teleport_start.is_empty();
        }
        let mut rows: Vec<(String, f64, String)> = vehs
            .iter()
            .filter(|v| v.away_until <= t)
            .map(|v| {
                let d = 5.0 + (10.0 * f64::from(t - v.start)) % 900.0;
                (v.id.clone(), d, format!("r{}", v.route))
            })
            .collect();
        if rows.len() > 2 && rng.random_bool(0.1) {
            let j = rng.random_range(0..rows.len() - 1);
            rows.swap(j, j + 1);
        }
        let obs: Vec<Row> = rows.iter().map(|(id, d, r)| obs(id, *d, r)).collect();
        let n = obs.len();
        let keys = obs
            .iter()
            .enumerate()
            .map(|(k, o)| (n - 1 - k, o.id, o.route_id));
        let named = halves.resolve_step(f64::from(t), keys, &ev);
        halves.advance_step(|key| Some(obs[n - 1 - key].obs));
        let needed = f.observe_step(f64::from(t), obs.iter().copied(), &ev);
        assert_eq!(named, needed, "step {t}");
        for fleet in [&mut f, &mut halves] {
            for n in &needed {
                // Routes of one to three edges, so cars have different edges ahead.
                let v = vehs.iter().find(|v| v.id == n.id).map_or(0, |v| v.route);
                let edges = &route()[..3 - (v as usize + n.id.len()) % 3];
                fleet.set_route(&n.id, edges, 4.0, f64::from(t)).unwrap();
            }
        }
        // Reordered rows are found by id; vehicles given a route last step are settled: most
        // steps need no route (a car back from a teleport is the one unscripted change).
        quiet_steps += usize::from(!changed && needed.is_empty());
        assert_eq!(halves.take_events(), f.take_events(), "step {t}");
        if t % 5 == 4 {
            // The counted edges ahead are the ones a walk of every car's route finds.
            let walked = f.edges_ahead_walked();
            assert_eq!(f.edges_ahead(), walked, "step {t}");
            assert_eq!(halves.edges_ahead(), walked, "step {t}");
            ahead_seen |= !walked.is_empty();
            assert_eq!(
                halves.epoch(f64::from(t)),
                f.epoch(f64::from(t)),
                "step {t}"
            );
        }
    }
    assert!(ahead_seen);
    assert!(quiet_steps > 100, "{quiet_steps}");
}

/// An epoch begun before the pending edges' travel times change and finished after is the
/// epoch computed after the change, with the cars whose routes avoid those edges done early.
#[test]
fn an_epoch_in_two_halves_is_the_epoch() {
    let drive_two = |f: &mut Fleet| {
        for t in 0..=25u32 {
            let t64 = f64::from(t);
            // "u" is 25 s behind "w": at t = 25 "w" is on b, "u" still on a.
            let mut obs_t = vec![obs("w", 5.0 + 10.0 * t64 + 250.0, "r0")];
            obs_t.push(obs("u", 5.0 + 10.0 * t64, "r0"));
            for need in f.observe_step(t64, obs_t, &StepEvents::default()) {
                f.set_route(&need.id, &route(), 4.0, t64).unwrap();
            }
        }
    };
    let (mut split, mut whole) = (fleet(), fleet());
    drive_two(&mut split);
    drive_two(&mut whole);
    let a = whole.net().edge_idx("a").unwrap();
    let mut draft = split.epoch_begin(25.0);
    // Two cars, one chunk of at most 32: nothing left after it.
    assert!(!split.epoch_prefetch(&mut draft, |e| e == a, 32));
    assert_eq!(
        draft.computed(),
        1,
        "only the car past edge a is done early"
    );
    split.times_mut().set_current(a, 90.0);
    whole.times_mut().set_current(a, 90.0);
    let (got, want) = (split.epoch_finish(draft), whole.epoch(25.0));
    assert_eq!(got, want);
    // Edge a's new time is in the ETAs of the car still on it.
    let mut third = fleet();
    drive_two(&mut third);
    assert_ne!(third.epoch(25.0), want);
    // Stopped at once, every car is left to the second half: the same epoch again.
    let (mut split, mut whole) = (fleet(), fleet());
    drive_two(&mut split);
    drive_two(&mut whole);
    let mut draft = split.epoch_begin(25.0);
    assert!(split.epoch_prefetch(&mut draft, |e| e == a, 0));
    assert_eq!(draft.computed(), 0);
    assert_eq!(split.epoch_finish(draft), whole.epoch(25.0));
}

#[test]
fn a_car_the_drone_may_not_ride_drives_but_is_never_in_an_epoch() {
    let mut f = fleet();
    for t in 0..=5u32 {
        let rows = vec![
            obs("car", 5.0 + 10.0 * f64::from(t), "r0"),
            obs("truck", 105.0 + 10.0 * f64::from(t), "r1"),
        ];
        for need in f.observe_step(f64::from(t), rows, &StepEvents::default()) {
            assert_eq!(need.new, t == 0, "{need:?}");
            if need.new {
                f.set_rideable(&need.id, need.id == "car");
            }
            f.set_route(&need.id, &route(), 4.0, f64::from(t)).unwrap();
        }
    }
    let ids =
        |e: &dreamr_planner::feed::Epoch| e.cars.iter().map(|c| c.id.clone()).collect::<Vec<_>>();
    assert_eq!(ids(&f.epoch(5.0)), ["car"]);
    // Its arrival is not reported either: the planner never saw it.
    let ev = StepEvents {
        arrived: vec!["truck".into()],
        ..StepEvents::default()
    };
    f.observe_step(6.0, vec![obs("car", 65.0, "r0")], &ev);
    assert_eq!(ids(&f.epoch(6.0)), ["car"]);
    assert!(
        f.take_events()
            .contains(&FleetEvent::Arrived("truck".into()))
    );
}

#[test]
fn a_stop_is_tracked_from_the_steps_and_its_dwell_kept_out_of_the_learned_span() {
    let mut f = fleet();
    // A 20 s stop halting the front at 120 m on b (route distance 430).
    let stop = crate::waypoints::Stop {
        lane: "b_0".into(),
        start_pos: 100.0,
        end_pos: 120.0,
        duration: 20.0,
        until: None,
        arrived: None,
    };
    let motion = crate::waypoints::Motion {
        accel: 2.0,
        decel: 4.0,
        max_speed: 10.0,
    };
    // 10 m/s to 425 m at 42 s, standing at 430 m from 43 s to 63 s, 10 m/s again from 64 s.
    let front = |t: u32| match t {
        0..=42 => (5.0 + 10.0 * f64::from(t), 10.0),
        43..=63 => (430.0, 0.0),
        _ => (430.0 + 10.0 * f64::from(t - 63), 10.0),
    };
    let mut etas = Vec::new();
    for t in 0..=82 {
        let (d, speed) = front(t);
        let mut o = obs("bus", d, "r0");
        o.obs.speed = speed;
        for need in f.observe_step(f64::from(t), vec![o], &StepEvents::default()) {
            let stops = std::slice::from_ref(&stop);
            f.set_route_with_stops(&need.id, &route(), 4.0, stops, Some(motion), f64::from(t))
                .unwrap();
        }
        if t % 5 == 0 {
            let e = f.epoch(f64::from(t));
            let route = e.cars[0].route.clone().unwrap_or_default();
            if t == 0 {
                // A waypoint where the centre halts, a metre behind (planner x = route
                // distance - 510).
                assert!(
                    route
                        .iter()
                        .any(|w| (w.pos[0] - (427.0 - 510.0)).abs() < 1e-9),
                    "{route:?}"
                );
            }
            // The first waypoint past the stop.
            etas.push((
                t,
                route
                    .iter()
                    .find(|w| w.pos[0] > 430.0 - 510.0)
                    .map(|w| w.eta),
            ));
        }
    }
    let eta = |t: u32| etas.iter().find(|e| e.0 == t).and_then(|e| e.1).unwrap();
    // Standing since 43 s: 13 s left at 50 s, and the start (10 m/s at 2 m/s²: 2.5 s); the
    // prediction holds while the dwell counts down.
    assert!(eta(50) - 50.0 > 13.0 + 2.5, "{etas:?}");
    assert!((eta(55) - eta(50)).abs() < 1e-9, "{etas:?}");
    // b entered at 31 s and c at 81 s (610 m), 21 s of it standing at the stop (seen
    // standing from 43 s, moving at 64 s): b -> c is learned as 29 s.
    let net = f.net();
    let (b, c) = (net.edge_idx("b").unwrap(), net.edge_idx("c").unwrap());
    assert_eq!(f.times().span_time(net, b, Some(c)), 29.0);
}
