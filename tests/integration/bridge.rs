//! The bridge against a real SUMO: the feed's events on scripted scenarios, a dying SUMO, and
//! whole co-simulated episodes.

use dreamr_bridge::fleet::FleetEvent;
use dreamr_bridge::net::{Network, XY, read_net};
use dreamr_bridge::sumo_feed::{FeedConfig, SumoFeed};
use dreamr_networks::sumo::Sumo;
use dreamr_planner::feed::{Epoch, TransitFeed};
use std::path::PathBuf;
use std::sync::Arc;

/// A 3 x 3 grid of 200 m one-lane edges with hand-written routes, for the event scenarios.
struct Scripted {
    _dir: tempfile::TempDir,
    cfg: PathBuf,
    net: Arc<Network>,
}

fn scripted(sumo: &Sumo, routes: &str, extra_cfg: &str) -> Scripted {
    let dir = tempfile::tempdir().expect("tempdir");
    let files = dreamr_networks::scenario::Scripted {
        netgenerate: ["--grid", "--grid.number=3", "--grid.length=200"]
            .into_iter()
            .chain(["--default.lanenumber=1"])
            .map(String::from)
            .collect(),
        routes: routes.to_owned(),
        processing: extra_cfg.to_owned(),
    }
    .generate(sumo, dir.path(), "s")
    .expect("scenario");
    let net = Arc::new(read_net(&files.net).expect("net parses"));
    Scripted {
        _dir: dir,
        cfg: files.config,
        net,
    }
}

fn start(sumo: &Sumo, s: &Scripted, warmup: f64) -> SumoFeed {
    let cfg = FeedConfig {
        warmup,
        horizon: 600.0,
        ..FeedConfig::default()
    };
    let mut cfg = cfg;
    cfg.waypoints.min_spacing = 60.0;
    SumoFeed::start(sumo, &s.cfg, s.net.clone(), cfg).expect("sumo starts")
}

fn epochs(feed: &mut SumoFeed, n: usize) -> Vec<Epoch> {
    (0..n)
        .map_while(|_| feed.next_epoch().expect("epoch"))
        .collect()
}

const VTYPE: &str = r#"<vType id="car" length="5" maxSpeed="13.9" sigma="0"/>"#;

#[test]
fn departure_and_arrival_on_a_scripted_route() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let routes = format!(
        "{VTYPE}<vehicle id=\"v\" type=\"car\" depart=\"3\"><route edges=\"A0A1 A1A2 A2B2 B2C2\"/></vehicle>"
    );
    let s = scripted(&sumo, &routes, "");
    let mut feed = start(&sumo, &s, 1.0);
    let _log = crate::support::SumoLogOnFailure::new(feed.log_path());
    let eps = epochs(&mut feed, 40);
    let first = eps.iter().find_map(|e| e.car("v")).expect("v appears");
    let route = first.route.as_ref().expect("v has waypoints");
    assert!(route.len() >= 5, "{} waypoints", route.len());
    assert!(
        route
            .windows(2)
            .all(|w| w[0].eta <= w[1].eta && w[0].id < w[1].id)
    );
    assert!(!first.track.is_empty());
    let last = eps.iter().rev().find_map(|e| e.car("v")).unwrap();
    assert!(
        last.route.is_none(),
        "the arrival is reported with no route"
    );
    let evs: Vec<&FleetEvent> = feed.events().iter().map(|(_, e)| e).collect();
    assert!(evs.contains(&&FleetEvent::Departed("v".into())));
    assert!(evs.contains(&&FleetEvent::Arrived("v".into())), "{evs:?}");
    let r = feed.fleet().eta().report();
    let passes: usize = r.error_by_lookahead.iter().map(|(_, s)| s.count).sum();
    assert!(passes > 5, "{r:?}");
    feed.close().unwrap();
}

/// The bridge watches the cars through the warm-up: the span times they took are learned by
/// epoch 0 (and the warm-up's end is epoch 0's time, its tracks and arrivals not reported).
#[test]
fn spans_crossed_during_the_warmup_are_learned_by_epoch_0() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let routes = format!(
        "{VTYPE}<vehicle id=\"w\" type=\"car\" depart=\"0\"><route edges=\"A0A1 A1A2 A2B2\"/></vehicle>\
         <vehicle id=\"v\" type=\"car\" depart=\"20\"><route edges=\"B0B1 B1B2 B2C2 C2C1 C1C0\"/></vehicle>"
    );
    let s = scripted(&sumo, &routes, "");
    let learned = |warmup: f64| {
        let mut feed = start(&sumo, &s, warmup);
        let _log = crate::support::SumoLogOnFailure::new(feed.log_path());
        let e0 = feed.next_epoch().expect("epoch").expect("epoch 0");
        assert_eq!(e0.time, 0.0);
        let w_shown = e0.car("w").is_some();
        if let Some(v) = e0.car("v") {
            assert!(v.track.len() <= 1, "{:?}", v.track);
        }
        let times = feed.fleet().times();
        let edge = |id: &str| s.net.edge_idx(id).unwrap();
        let out = (
            w_shown,
            times.is_learned(edge("A1A2")),
            times.is_learned(edge("B1B2")),
        );
        feed.close().unwrap();
        out
    };
    // After 60 s, w has arrived (not shown), both have crossed their second edge (a car's
    // first edge is learned from no one: it was not seen entering it); after 1 s, neither
    // has (v departs at 20).
    assert_eq!(learned(60.0), (false, true, true));
    assert_eq!(learned(1.0), (true, false, false));
}

fn has_event(feed: &SumoFeed, want: &FleetEvent) -> bool {
    feed.events().iter().any(|(_, e)| e == want)
}

#[test]
fn reroute_replaces_the_waypoints_under_a_new_id() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let routes = format!(
        "{VTYPE}<vehicle id=\"v\" type=\"car\" depart=\"0\"><route edges=\"A0A1 A1A2 A2B2 B2C2\"/></vehicle>"
    );
    let s = scripted(&sumo, &routes, "");
    let mut feed = start(&sumo, &s, 1.0);
    let _log = crate::support::SumoLogOnFailure::new(feed.log_path());
    let before = epochs(&mut feed, 2).pop().unwrap();
    let old: Vec<u32> = before
        .car("v")
        .unwrap()
        .waypoints()
        .iter()
        .map(|w| w.id)
        .collect();
    // Send v east instead of north: a new route from its current edge.
    let mut b = traci_client::Batch::new();
    let h = b.set_raw(
        traci_client::Domain::VEHICLE,
        traci_client::proto::constants::CMD_CHANGETARGET,
        "v",
        |o| traci_client::proto::writer::put_typed_string(o, "C0C1"),
    );
    feed.sumo_client()
        .execute(&mut b)
        .unwrap()
        .status(h)
        .expect("changeTarget accepted");
    let after = epochs(&mut feed, 1).pop().unwrap();
    assert!(has_event(
        &feed,
        &FleetEvent::Rerouted {
            old: "v".into(),
            new: "v~1".into()
        }
    ));
    assert!(
        after.car("v").unwrap().route.is_none(),
        "the old id finishes"
    );
    let new = after.car("v~1").expect("v continues as v~1");
    assert!(
        new.waypoints().iter().all(|w| !old.contains(&w.id)),
        "fresh waypoint ids"
    );
    let last = new.waypoints().last().unwrap();
    // The new route ends on C0C1, at x = 400 in SUMO (the planner frame is centred).
    let end = s.net.edge(s.net.edge_idx("C0C1").unwrap()).lanes[0].shape.0[1];
    let frames = dreamr_bridge::frames::Frames::new(&s.net.location).unwrap();
    let last_xy = frames.planner_to_sumo(last.pos);
    assert!((last_xy[0] - end[0]).abs() < 5.0, "{last_xy:?} vs {end:?}");
    feed.close().unwrap();
}

#[test]
fn teleport_finishes_the_car_and_its_return_is_a_new_id() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    // b is stuck behind a stopping on one lane and is teleported past it after 10 s.
    let routes = format!(
        "{VTYPE}<vehicle id=\"a\" type=\"car\" depart=\"0\"><route edges=\"A0A1 A1A2\"/>\
         <stop lane=\"A0A1_0\" endPos=\"150\" duration=\"300\"/></vehicle>\
         <vehicle id=\"b\" type=\"car\" depart=\"2\"><route edges=\"A0A1 A1A2 A2B2\"/></vehicle>"
    );
    let s = scripted(&sumo, &routes, "<time-to-teleport value=\"10\"/>");
    let mut feed = start(&sumo, &s, 1.0);
    let _log = crate::support::SumoLogOnFailure::new(feed.log_path());
    epochs(&mut feed, 12);
    assert!(
        has_event(&feed, &FleetEvent::Teleported("b".into())),
        "{:?}",
        feed.events()
    );
    assert!(has_event(
        &feed,
        &FleetEvent::Reappeared {
            old: "b".into(),
            new: "b~1".into()
        }
    ));
    feed.close().unwrap();
}

#[test]
fn a_removed_vehicle_vanishes() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let routes = format!(
        "{VTYPE}<vehicle id=\"v\" type=\"car\" depart=\"0\"><route edges=\"A0A1 A1A2 A2B2 B2C2\"/></vehicle>"
    );
    let s = scripted(&sumo, &routes, "");
    let mut feed = start(&sumo, &s, 1.0);
    let _log = crate::support::SumoLogOnFailure::new(feed.log_path());
    epochs(&mut feed, 2);
    let mut b = traci_client::Batch::new();
    let h = b.vehicle_remove("v", traci_client::proto::constants::REMOVE_VAPORIZED);
    feed.sumo_client()
        .execute(&mut b)
        .unwrap()
        .status(h)
        .expect("remove accepted");
    let e = epochs(&mut feed, 1).pop().unwrap();
    assert!(
        has_event(&feed, &FleetEvent::Vanished("v".into())),
        "{:?}",
        feed.events()
    );
    assert!(e.car("v").unwrap().route.is_none());
    feed.close().unwrap();
}

#[test]
fn a_projected_network_runs_with_the_installations_proj_data() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    if sumo.proj_data().is_none() {
        crate::support::skipped("this SUMO installation ships no data/proj/proj.db");
        return;
    }
    let routes = format!(
        "{VTYPE}<vehicle id=\"v\" type=\"car\" depart=\"0\"><route edges=\"A0A1 A1A2\"/></vehicle>"
    );
    let s = scripted(&sumo, &routes, "");
    // A UTM projection, as every network imported from OpenStreetMap has: SUMO's PROJ needs
    // its proj.db for it, and says `Cannot find proj.db` in its log when it has none.
    let net_file = s.cfg.with_file_name("s.net.xml");
    let text = std::fs::read_to_string(&net_file).unwrap();
    let projected = text.replace(
        "projParameter=\"!\"",
        "projParameter=\"+proj=utm +zone=10 +ellps=WGS84 +datum=WGS84 +units=m +no_defs\"",
    );
    assert_ne!(
        text, projected,
        "the generated net has no projection to replace"
    );
    std::fs::write(&net_file, projected).unwrap();
    let net = Arc::new(read_net(&net_file).expect("net parses"));
    let s = Scripted { net, ..s };
    let mut feed = start(&sumo, &s, 1.0);
    let _log = crate::support::SumoLogOnFailure::new(feed.log_path());
    epochs(&mut feed, 1);
    let log = feed.log_path().to_path_buf();
    feed.close().unwrap();
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(!text.contains("proj.db"), "{text}");
}

#[test]
fn a_killed_sumo_is_a_clear_error_with_its_log() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let routes = format!(
        "{VTYPE}<vehicle id=\"v\" type=\"car\" depart=\"0\"><route edges=\"A0A1 A1A2 A2B2 B2C2\"/></vehicle>"
    );
    let s = scripted(&sumo, &routes, "");
    let mut feed = start(&sumo, &s, 1.0);
    let _log = crate::support::SumoLogOnFailure::new(feed.log_path());
    epochs(&mut feed, 1);
    let pid = feed.sumo_pid();
    let killed = std::process::Command::new("kill")
        .arg("-9")
        .arg(pid.to_string())
        .status();
    assert!(killed.is_ok_and(|s| s.success()));
    let err = (0..5)
        .find_map(|_| feed.next_epoch().err())
        .expect("the feed fails");
    let text = err.to_string();
    assert!(text.contains("sumo died"), "{text}");
    assert!(text.contains("log"), "{text}");
}

// ---------------------------------------------------------------------------------------------
// Whole co-simulated episodes with a scripted agent (hover on the car's path, board, ride,
// alight near the goal, fly the rest), so the loop is tested on real SUMO whatever the planner.

use dreamr_bridge::session::{SessionConfig, SessionReport, run_session};
use dreamr_planner::dynamics::{DroneModel, DroneState};
use dreamr_planner::params::Params;
use dreamr_planner::sim::{Action, Agent, SimRules};

/// The scripted agent: boards `car` when it passes, rides until the car is within `alight_at`
/// of the goal (or its route ends), then flies to the goal. `ride: false` flies all the way.
#[derive(Debug)]
struct Hitchhiker {
    car: &'static str,
    goal: [f64; 2],
    alight_at: f64,
    accel: f64,
    speed: f64,
    last: Option<Epoch>,
    done_riding: bool,
    acts: u32,
    /// Kill our SUMO child at this act (the dying-SUMO test).
    kill_at: Option<u32>,
}

impl Hitchhiker {
    fn new(car: &'static str, ride: bool, goal: [f64; 2], p: &Params) -> Self {
        let model = DroneModel::new(p);
        Hitchhiker {
            car,
            goal,
            alight_at: 200.0,
            accel: p.accel_limit,
            speed: model.speed_limit * 0.8,
            last: None,
            done_riding: !ride,
            acts: 0,
            kill_at: None,
        }
    }

    fn fly_to_goal(&self, d: &DroneState) -> Action {
        let dt = 5.0;
        let axis = |k: usize| {
            let want = ((self.goal[k] - d.pos[k]) / 15.0).clamp(-self.speed, self.speed);
            ((want - d.vel[k]) / dt).clamp(-self.accel, self.accel)
        };
        Action::Accel([axis(0), axis(1)])
    }
}

impl Agent for Hitchhiker {
    fn observe(&mut self, epoch: &Epoch) {
        self.last = Some(epoch.clone());
    }

    fn act(&mut self, drone: &DroneState, riding: Option<&str>) -> Action {
        self.acts += 1;
        if self.kill_at == Some(self.acts) {
            kill_our_sumo();
        }
        if let Some(id) = riding {
            let car = self.last.as_ref().and_then(|e| e.car(id));
            let near = car.is_some_and(|c| dist(c.pos, self.goal) < self.alight_at);
            if near || car.is_none_or(|c| c.route.is_none()) {
                self.done_riding = true;
                return Action::Alight;
            }
            return Action::Stay;
        }
        if !self.done_riding {
            return Action::Board(self.car.into());
        }
        self.fly_to_goal(drone)
    }
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Kills the `sumo` child of this test process that runs from a dreamr-bridge-kill directory.
fn kill_our_sumo() {
    let me = std::process::id();
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{me}/task")) else {
        return;
    };
    for t in tasks.flatten() {
        let children = std::fs::read_to_string(t.path().join("children")).unwrap_or_default();
        for pid in children.split_whitespace() {
            let cmd = std::fs::read_to_string(format!("/proc/{pid}/cmdline")).unwrap_or_default();
            if cmd.contains("dreamr-bridge-kill") {
                let _ = std::process::Command::new("kill")
                    .args(["-9", pid])
                    .status();
            }
        }
    }
}

/// A 2 x 8 grid of 400 m edges: a 2.8 km north-south road, and one car driving all of it.
fn highway(sumo: &Sumo, tag: &str) -> (tempfile::TempDir, PathBuf, Arc<Network>) {
    let dir = tempfile::Builder::new()
        .prefix(tag)
        .tempdir()
        .expect("tempdir");
    let edges = (0..7)
        .map(|i| format!("A{i}A{}", i + 1))
        .collect::<Vec<_>>()
        .join(" ");
    let files = dreamr_networks::scenario::Scripted {
        netgenerate: ["--grid", "--grid.x-number=2", "--grid.y-number=8"]
            .into_iter()
            .chain(["--grid.length=400", "--default.lanenumber=1"])
            .map(String::from)
            .collect(),
        routes: format!(
            "{VTYPE}<vehicle id=\"v\" type=\"car\" depart=\"10\"><route edges=\"{edges}\"/></vehicle>"
        ),
        processing: String::new(),
    }
    .generate(sumo, dir.path(), "h")
    .expect("scenario");
    let net = Arc::new(read_net(&files.net).expect("net parses"));
    (dir, files.config, net)
}

fn session(
    sumo: &Sumo,
    tag: &str,
    ride: bool,
    kill_at: Option<u32>,
) -> (tempfile::TempDir, SessionReport) {
    let (dir, cfg, net) = highway(sumo, tag);
    let frames = dreamr_bridge::frames::Frames::new(&net.location).unwrap();
    // Start beside the road 150 m north of A0; goal 100 m east of the road near A7.
    let start = frames.sumo_to_planner(XY([0.0, 150.0]));
    let goal = frames.sumo_to_planner(XY([100.0, 2700.0]));
    let p = Params::paper();
    let mut agent = Hitchhiker::new("v", ride, goal, &p);
    agent.kill_at = kill_at;
    let mut feed = FeedConfig {
        warmup: 1.0,
        horizon: 900.0,
        ..FeedConfig::default()
    };
    feed.waypoints.min_spacing = 100.0;
    let cfg_s = SessionConfig {
        network: "highway".into(),
        out_dir: dir.path().join("out"),
        feed,
        start: Some(start),
        goal: Some(goal),
        seed: 7,
        pickup: false,
        attribution: None,
        compress_trace: false,
        interrupt: None,
    };
    let (model, rules) = (DroneModel::new(&p), SimRules::new(&p));
    let report = run_session(
        sumo,
        &cfg,
        net,
        &cfg_s,
        &mut agent,
        &model,
        &rules,
        &mut |_| {},
    )
    .expect("session runs");
    (dir, report)
}

#[test]
fn a_whole_episode_rides_and_reaches_the_goal_and_riding_pays() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let (dir, rode) = session(&sumo, "dreamr-bridge-ride", true, None);
    assert!(rode.metrics.success, "{:?}", rode.metrics);
    assert_eq!(rode.rides.len(), 1, "{:?}", rode.rides);
    assert!(rode.rides[0].distance > 2000.0, "{:?}", rode.rides[0]);
    let (_d2, flew) = session(&sumo, "dreamr-bridge-fly", false, None);
    assert!(flew.metrics.success, "{:?}", flew.metrics);
    assert!(
        rode.metrics.energy < 0.5 * flew.metrics.energy,
        "riding {} vs flying {}",
        rode.metrics.energy,
        flew.metrics.energy
    );
    let out = dir.path().join("out");
    let svg = std::fs::read_to_string(out.join("map.svg")).unwrap();
    assert!(svg.contains("class=\"ride\""));
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(metrics["metrics"]["success"], true);
    let trace: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("trace.json")).unwrap()).unwrap();
    assert_eq!(trace["success"], true);
    let on_car = trace["epochs"]
        .as_object()
        .unwrap()
        .values()
        .filter(|e| e["drone-info"]["on_car"] == "v");
    assert!(on_car.count() > 20);
}

#[test]
fn the_same_seed_gives_a_byte_identical_trace() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let (a, _) = session(&sumo, "dreamr-bridge-det", true, None);
    let (b, _) = session(&sumo, "dreamr-bridge-det", true, None);
    let read = |d: &tempfile::TempDir| std::fs::read(d.path().join("out/trace.json")).unwrap();
    let (ta, tb) = (read(&a), read(&b));
    assert!(ta.len() > 1000);
    assert!(ta == tb, "traces differ");
}

#[test]
fn sumo_killed_mid_episode_keeps_the_partial_trace_and_reports_its_log() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let (dir, report) = session(&sumo, "dreamr-bridge-kill", true, Some(6));
    let err = report.error.expect("the run reports the dead SUMO");
    assert!(
        err.contains("sumo died") && err.contains("sumo.log"),
        "{err}"
    );
    let trace: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("out/trace.json")).unwrap())
            .unwrap();
    assert_eq!(trace["success"], false);
    assert!(trace["error"].as_str().unwrap().contains("sumo died"));
    assert!(
        trace["num_epochs"].as_u64().unwrap() >= 5,
        "{}",
        trace["num_epochs"]
    );
}

#[test]
fn a_pickup_request_stops_the_car_at_the_waypoint() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let (_dir, cfg, net) = highway(&sumo, "dreamr-bridge-pickup");
    let mut feed_cfg = FeedConfig {
        warmup: 12.0,
        horizon: 300.0,
        pickup_stop: Some(15.0),
        ..FeedConfig::default()
    };
    feed_cfg.waypoints.min_spacing = 100.0;
    let mut feed = SumoFeed::start(&sumo, &cfg, net, feed_cfg).expect("sumo starts");
    let _log = crate::support::SumoLogOnFailure::new(feed.log_path());
    let first = feed.next_epoch().unwrap().unwrap();
    // The warm-up is before epoch 0: epoch 0's state is at episode time 0, the warm-up's
    // steps before it (its events) at negative times, its tracks but the last point not
    // reported.
    assert_eq!(first.time, 0.0);
    let warm_track: Vec<f64> = first
        .cars
        .iter()
        .flat_map(|c| &c.track)
        .map(|p| p.time)
        .collect();
    assert!(
        !warm_track.is_empty() && warm_track.iter().all(|&t| t == 0.0),
        "{warm_track:?}"
    );
    assert!(
        feed.events()
            .iter()
            .all(|&(t, _)| (-12.0..=0.0).contains(&t)),
        "{:?}",
        feed.events()
    );
    let wp = first.car("v").expect("v is driving").waypoints()[3];
    feed.request(dreamr_planner::feed::FeedRequest::Pickup {
        car: "v".into(),
        waypoint: wp.id,
    });
    let mut stopped_near = 0;
    while let Some(e) = feed.next_epoch().unwrap() {
        let Some(car) = e.car("v") else { break };
        for pair in car.track.windows(2) {
            let still = dist(pair[0].pos, pair[1].pos) < 0.01;
            if still && dist(pair[1].pos, wp.pos) < 3.0 {
                stopped_near += 1;
            }
        }
    }
    // 15 s at the waypoint (centre on it), seen at 1 s steps.
    assert!(
        stopped_near >= 10,
        "{stopped_near} still steps at the waypoint"
    );
    feed.close().unwrap();
}

#[test]
fn the_drone_is_a_poi_that_follows_its_position() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let (_dir, cfg, net) = highway(&sumo, "dreamr-bridge-poi");
    let frames = dreamr_bridge::frames::Frames::new(&net.location).unwrap();
    let feed_cfg = FeedConfig {
        warmup: 1.0,
        drone_poi: true,
        ..FeedConfig::default()
    };
    let mut feed = SumoFeed::start(&sumo, &cfg, net, feed_cfg).expect("sumo starts");
    let _log = crate::support::SumoLogOnFailure::new(feed.log_path());
    feed.next_epoch().unwrap();
    for (k, p) in [[0.0, 100.0], [30.0, 250.0]].into_iter().enumerate() {
        feed.request(dreamr_planner::feed::FeedRequest::DronePosition(
            frames.sumo_to_planner(XY(p)),
        ));
        feed.next_epoch().unwrap();
        let at = feed
            .sumo_client()
            .get(traci_client::vars::poi::POSITION, "drone")
            .expect("the POI exists");
        assert!(
            (at.x - p[0]).abs() < 1e-6 && (at.y - p[1]).abs() < 1e-6,
            "update {k}: {at:?}"
        );
    }
    feed.close().unwrap();
}

/// The feed's overlap changes when the bridge works, never what it sends or computes: a live
/// run with the overlap on, recorded, gives the same epochs, events and ETA report as the same
/// recorded replies fed to cores with the overlap off and on (ETAs prefetched for none, some
/// or all cars while SUMO answers), and as a live run with the overlap off.
#[test]
fn the_overlap_gives_the_same_outputs_on_the_same_recorded_replies() {
    use dreamr_bridge::feed_core::recording::{Recording, Replay};
    use dreamr_bridge::feed_core::{FeedCore, Overlap};
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let dir = tempfile::tempdir().expect("tempdir");
    let grid = dreamr_networks::scenario::GridScenario {
        grid: 4,
        period: 0.5,
        end: 300.0,
        seed: 9,
        ..Default::default()
    };
    let files = grid.generate(&sumo, dir.path()).expect("scenario");
    let net = Arc::new(read_net(&files.net).expect("net parses"));
    let live = |overlap: Overlap, record: Option<PathBuf>| {
        let cfg = FeedConfig {
            warmup: 20.0,
            horizon: 150.0,
            overlap,
            record,
            ..FeedConfig::default()
        };
        let mut feed = SumoFeed::start(&sumo, &files.config, net.clone(), cfg).expect("starts");
        let _log = crate::support::SumoLogOnFailure::new(feed.log_path());
        let epochs = epochs(&mut feed, 100);
        let out = (epochs, feed.events().to_vec(), feed.fleet().eta().report());
        feed.close().expect("closes");
        out
    };
    let path = dir.path().join("feed.rec");
    let on = live(Overlap::On, Some(path.clone()));
    assert!(on.0.len() == 31 && on.0.iter().any(|e| e.cars.len() > 20));
    assert!(
        on.1.iter()
            .any(|(_, e)| matches!(e, FleetEvent::Arrived(_)))
    );
    assert_eq!(live(Overlap::Off, None), on, "live, overlap off");
    let rec = Recording::read(&path).expect("recording");
    let frames = dreamr_bridge::frames::Frames::new(&net.location).unwrap();
    for (overlap, prefetch) in [
        (Overlap::Off, 0),
        (Overlap::On, 0),
        (Overlap::On, 1),
        (Overlap::On, usize::MAX),
    ] {
        let cfg = FeedConfig {
            warmup: 20.0,
            horizon: 150.0,
            overlap,
            ..FeedConfig::default()
        };
        let mut core = FeedCore::new(net.clone(), frames.clone(), cfg.core());
        let mut replay = Replay::new(&rec);
        let epochs = replay.run(&mut core, 100, prefetch).expect("replays");
        assert!(replay.done(), "{overlap:?}: every recorded reply used");
        let got = (epochs, core.events().to_vec(), core.fleet().eta().report());
        assert!(got == on, "{overlap:?}, prefetch {prefetch}: other outputs");
    }
}
