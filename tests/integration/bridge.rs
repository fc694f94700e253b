//! The bridge against a real SUMO: the feed's events on scripted scenarios, a dying SUMO, and
//! whole co-simulated episodes.

use dreamr_bridge::fleet::FleetEvent;
use dreamr_bridge::net::{Network, read_net};
use dreamr_bridge::sumo_feed::{FeedConfig, SumoFeed};
use dreamr_planner::feed::{Epoch, TransitFeed};
use std::path::PathBuf;
use std::sync::Arc;
use traci_client::sumo::Sumo;

/// A 3 x 3 grid of 200 m one-lane edges with hand-written routes, for the event scenarios.
struct Scripted {
    _dir: tempfile::TempDir,
    cfg: PathBuf,
    net: Arc<Network>,
}

fn scripted(sumo: &Sumo, routes: &str, extra_cfg: &str) -> Scripted {
    let dir = tempfile::tempdir().expect("tempdir");
    let net = dir.path().join("s.net.xml");
    let out = sumo
        .command("netgenerate")
        .args(["--grid", "--grid.number=3", "--grid.length=200", "--default.lanenumber=1", "-o"])
        .arg(&net)
        .output()
        .expect("run netgenerate");
    assert!(out.status.success(), "netgenerate: {}", String::from_utf8_lossy(&out.stderr));
    std::fs::write(dir.path().join("s.rou.xml"), format!("<routes>\n{routes}\n</routes>\n")).unwrap();
    let cfg = dir.path().join("s.sumocfg");
    let text = format!(
        "<configuration><input><net-file value=\"s.net.xml\"/><route-files value=\"s.rou.xml\"/></input>\
         <processing>{extra_cfg}</processing></configuration>"
    );
    std::fs::write(&cfg, text).unwrap();
    let net = Arc::new(read_net(&net).expect("net parses"));
    Scripted { _dir: dir, cfg, net }
}

fn start(sumo: &Sumo, s: &Scripted, warmup: f64) -> SumoFeed {
    let cfg = FeedConfig { warmup, horizon: 600.0, ..FeedConfig::default() };
    let mut cfg = cfg;
    cfg.waypoints.min_spacing = 60.0;
    SumoFeed::start(sumo, &s.cfg, s.net.clone(), cfg).expect("sumo starts")
}

fn epochs(feed: &mut SumoFeed, n: usize) -> Vec<Epoch> {
    (0..n).map_while(|_| feed.next_epoch().expect("epoch")).collect()
}

const VTYPE: &str = r#"<vType id="car" length="5" maxSpeed="13.9" sigma="0"/>"#;

#[test]
fn departure_and_arrival_on_a_scripted_route() {
    let Some(sumo) = crate::support::sumo() else { return };
    let routes = format!(
        "{VTYPE}<vehicle id=\"v\" type=\"car\" depart=\"3\"><route edges=\"A0A1 A1A2 A2B2 B2C2\"/></vehicle>"
    );
    let s = scripted(&sumo, &routes, "");
    let mut feed = start(&sumo, &s, 1.0);
    let eps = epochs(&mut feed, 40);
    let first = eps.iter().find_map(|e| e.car("v")).expect("v appears");
    let route = first.route.as_ref().expect("v has waypoints");
    assert!(route.len() >= 5, "{} waypoints", route.len());
    assert!(route.windows(2).all(|w| w[0].eta <= w[1].eta && w[0].id < w[1].id));
    assert!(!first.track.is_empty());
    let last = eps.iter().rev().find_map(|e| e.car("v")).unwrap();
    assert!(last.route.is_none(), "the arrival is reported with no route");
    let evs: Vec<&FleetEvent> = feed.events().iter().map(|(_, e)| e).collect();
    assert!(evs.contains(&&FleetEvent::Departed("v".into())));
    assert!(evs.contains(&&FleetEvent::Arrived("v".into())), "{evs:?}");
    let r = feed.fleet().eta().report();
    let passes: usize = r.error_by_lookahead.iter().map(|(_, s)| s.count).sum();
    assert!(passes > 5, "{r:?}");
    feed.close().unwrap();
}

fn has_event(feed: &SumoFeed, want: &FleetEvent) -> bool {
    feed.events().iter().any(|(_, e)| e == want)
}

#[test]
fn reroute_replaces_the_waypoints_under_a_new_id() {
    let Some(sumo) = crate::support::sumo() else { return };
    let routes = format!(
        "{VTYPE}<vehicle id=\"v\" type=\"car\" depart=\"0\"><route edges=\"A0A1 A1A2 A2B2 B2C2\"/></vehicle>"
    );
    let s = scripted(&sumo, &routes, "");
    let mut feed = start(&sumo, &s, 1.0);
    let before = epochs(&mut feed, 2).pop().unwrap();
    let old: Vec<u32> = before.car("v").unwrap().waypoints().iter().map(|w| w.id).collect();
    // Send v east instead of north: a new route from its current edge.
    let mut b = traci_client::Batch::new();
    let h = b.set_raw(traci_client::Domain::VEHICLE, traci_client::proto::constants::CMD_CHANGETARGET, "v", |o| {
        traci_client::proto::writer::put_typed_string(o, "C0C1")
    });
    feed.sumo_client().execute(&mut b).unwrap().status(h).expect("changeTarget accepted");
    let after = epochs(&mut feed, 1).pop().unwrap();
    assert!(has_event(&feed, &FleetEvent::Rerouted { old: "v".into(), new: "v~1".into() }));
    assert!(after.car("v").unwrap().route.is_none(), "the old id finishes");
    let new = after.car("v~1").expect("v continues as v~1");
    assert!(new.waypoints().iter().all(|w| !old.contains(&w.id)), "fresh waypoint ids");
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
    let Some(sumo) = crate::support::sumo() else { return };
    // b is stuck behind a stopping on one lane and is teleported past it after 10 s.
    let routes = format!(
        "{VTYPE}<vehicle id=\"a\" type=\"car\" depart=\"0\"><route edges=\"A0A1 A1A2\"/>\
         <stop lane=\"A0A1_0\" endPos=\"150\" duration=\"300\"/></vehicle>\
         <vehicle id=\"b\" type=\"car\" depart=\"2\"><route edges=\"A0A1 A1A2 A2B2\"/></vehicle>"
    );
    let s = scripted(&sumo, &routes, "<time-to-teleport value=\"10\"/>");
    let mut feed = start(&sumo, &s, 1.0);
    epochs(&mut feed, 12);
    assert!(has_event(&feed, &FleetEvent::Teleported("b".into())), "{:?}", feed.events());
    assert!(has_event(&feed, &FleetEvent::Reappeared { old: "b".into(), new: "b~1".into() }));
    feed.close().unwrap();
}

#[test]
fn a_removed_vehicle_vanishes() {
    let Some(sumo) = crate::support::sumo() else { return };
    let routes = format!(
        "{VTYPE}<vehicle id=\"v\" type=\"car\" depart=\"0\"><route edges=\"A0A1 A1A2 A2B2 B2C2\"/></vehicle>"
    );
    let s = scripted(&sumo, &routes, "");
    let mut feed = start(&sumo, &s, 1.0);
    epochs(&mut feed, 2);
    let mut b = traci_client::Batch::new();
    let h = b.vehicle_remove("v", traci_client::proto::constants::REMOVE_VAPORIZED);
    feed.sumo_client().execute(&mut b).unwrap().status(h).expect("remove accepted");
    let e = epochs(&mut feed, 1).pop().unwrap();
    assert!(has_event(&feed, &FleetEvent::Vanished("v".into())), "{:?}", feed.events());
    assert!(e.car("v").unwrap().route.is_none());
    feed.close().unwrap();
}

#[test]
fn a_killed_sumo_is_a_clear_error_with_its_log() {
    let Some(sumo) = crate::support::sumo() else { return };
    let routes = format!(
        "{VTYPE}<vehicle id=\"v\" type=\"car\" depart=\"0\"><route edges=\"A0A1 A1A2 A2B2 B2C2\"/></vehicle>"
    );
    let s = scripted(&sumo, &routes, "");
    let mut feed = start(&sumo, &s, 1.0);
    epochs(&mut feed, 1);
    let pid = feed.sumo_pid();
    let killed = std::process::Command::new("kill").arg("-9").arg(pid.to_string()).status();
    assert!(killed.is_ok_and(|s| s.success()));
    let err = (0..5).find_map(|_| feed.next_epoch().err()).expect("the feed fails");
    let text = err.to_string();
    assert!(text.contains("sumo died"), "{text}");
    assert!(text.contains("log"), "{text}");
}
