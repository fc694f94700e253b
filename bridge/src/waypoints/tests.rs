//! Data-driven tests of waypoint placement and ETAs: `testdata/etas.txt` in, a table out,
//! compared with `testdata/etas.expected` (rewrite it with `UPDATE_EXPECT=1` after checking).

use super::*;
use crate::net::read_net;
use std::fmt::Write;
use std::path::Path;

fn testdata(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("testdata")
        .join(name)
}

fn line_net() -> Network {
    read_net(&testdata("line-net.xml")).unwrap()
}

fn route(net: &Network) -> Vec<EdgeIdx> {
    ["a", "b", "c"]
        .iter()
        .map(|e| net.edge_idx(e).unwrap())
        .collect()
}

fn plan(net: &Network) -> RoutePlan {
    RoutePlan::new(net, route(net), 4.0, 4.0, 1, &WaypointConfig::default())
}

#[test]
fn placement_is_spaced_capped_and_boardable() {
    let net = line_net();
    let p = plan(&net);
    // Total 1020 m; centre span 2 .. 1010 m, so six waypoints 168 m apart.
    assert_eq!(p.total(), 1020.0);
    assert_eq!(p.waypoints.len(), 6);
    let ids: Vec<u32> = p.waypoints.iter().map(|w| w.id).collect();
    assert_eq!(ids, vec![1, 2, 3, 4, 5, 6]);
    for pair in p.waypoints.windows(2) {
        assert!(pair[1].centre_dist - pair[0].centre_dist >= 150.0 * 0.999);
    }
    for w in &p.waypoints {
        let start = p.edge_start(w.route_index).unwrap();
        let local = w.centre_dist - start;
        let len = net.edge(p.edges[w.route_index]).length();
        assert!(
            local >= 8.0 && local <= len - 8.0,
            "{w:?} off the edge interior"
        );
        assert_eq!(w.pos[1], 0.0);
    }
    let capped = RoutePlan::new(
        &net,
        route(&net),
        4.0,
        4.0,
        7,
        &WaypointConfig {
            min_spacing: 10.0,
            max_waypoints: 5,
            edge_margin: 8.0,
        },
    );
    assert_eq!(capped.waypoints.len(), 5);
    assert_eq!(capped.waypoints[0].id, 7);
}

#[test]
fn a_route_shorter_than_the_spacing_has_no_waypoints() {
    let net = line_net();
    let cfg = WaypointConfig {
        min_spacing: 2000.0,
        ..WaypointConfig::default()
    };
    assert!(
        RoutePlan::new(&net, route(&net), 4.0, 4.0, 1, &cfg)
            .waypoints
            .is_empty()
    );
}

#[test]
fn positions_are_vehicle_centres() {
    // A 10 m vehicle whose front is at 20 m has its centre at 15 m.
    let net = line_net();
    let cfg = WaypointConfig::default();
    let p = RoutePlan::new(&net, route(&net), 10.0, 20.0, 1, &cfg);
    let state = Obs {
        front: XY([0.0, 0.0]),
        angle: 0.0,
        speed: 10.0,
        on_internal: false,
        lane_pos: 20.0,
        route_index: 0,
    };
    assert_eq!(p.front_dist(&net, &state), 20.0);
    let first = p.waypoints[0];
    let eta = p.etas(&net, &state, None, &TravelTimes::free_flow(&net), 0.0)[0].1;
    // The centre travels (first.centre_dist - 15) m at 10 m/s on edge a.
    assert!((eta - (first.centre_dist - 15.0) / 10.0).abs() < 1e-9);
}

#[test]
fn passing_times_are_interpolated() {
    let net = line_net();
    let p = plan(&net);
    let d = p.waypoints[1].centre_dist;
    let got: Vec<_> = p.passed_between(d - 5.0, 10.0, d + 5.0, 11.0).collect();
    assert_eq!(got, vec![(2, 10.5)]);
    assert!(
        p.passed_between(d + 1.0, 10.0, d + 5.0, 11.0)
            .next()
            .is_none()
    );
}

fn parse_state(net: &Network, p: &RoutePlan, s: &str, speed: f64) -> Obs {
    let f: Vec<&str> = s.split(':').collect();
    let e = net.edge_idx(f[0]).unwrap();
    Obs {
        front: XY([0.0, 0.0]),
        angle: 0.0,
        speed,
        on_internal: f[2] == "1",
        lane_pos: f[1].parse().unwrap(),
        route_index: (p.edges.iter().position(|&x| x == e).unwrap()) as i32,
    }
}

fn parse_times(net: &Network, s: &str) -> TravelTimes {
    let mut t = TravelTimes::free_flow(net);
    for kv in s.split_whitespace().filter(|&kv| kv != "-") {
        let (k, v) = kv.split_once('=').unwrap();
        t.set_current(net.edge_idx(k).unwrap(), v.parse().unwrap());
    }
    t
}

fn render_cases() -> String {
    let net = line_net();
    let p = plan(&net);
    let mut out = String::from("# case | front | waypoint:centre_dist:eta ...\n");
    let cases = std::fs::read_to_string(testdata("etas.txt")).unwrap();
    for line in cases
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
    {
        let f: Vec<&str> = line.split('|').map(str::trim).collect();
        let state = parse_state(&net, &p, f[1], f[2].parse().unwrap());
        let times = parse_times(&net, f[3]);
        let etas = p.etas(&net, &state, None, &times, f[4].parse().unwrap());
        write!(out, "{} | {:.1} |", f[0], p.front_dist(&net, &state)).unwrap();
        for (w, eta) in etas {
            write!(out, " {}:{:.1}:{:.2}", w.id, w.centre_dist, eta).unwrap();
        }
        out.push('\n');
    }
    out
}

#[test]
fn eta_table_matches_expected() {
    let got = render_cases();
    let path = testdata("etas.expected");
    if std::env::var("UPDATE_EXPECT").is_ok_and(|v| v == "1") {
        std::fs::write(&path, &got).unwrap();
    }
    let want = std::fs::read_to_string(&path).unwrap();
    assert_eq!(
        got, want,
        "ETA table changed; check it and rerun with UPDATE_EXPECT=1"
    );
}

#[test]
fn etas_are_non_decreasing_and_in_the_future() {
    let net = line_net();
    let p = plan(&net);
    for speed in [0.0, 3.0, 15.0] {
        for pos in [0.0, 50.0, 299.0] {
            let s = Obs {
                front: XY([0.0, 0.0]),
                angle: 0.0,
                speed,
                on_internal: false,
                lane_pos: pos,
                route_index: 0,
            };
            let etas = p.etas(&net, &s, None, &TravelTimes::free_flow(&net), 100.0);
            assert!(etas.windows(2).all(|w| w[0].1 <= w[1].1));
            assert!(etas.iter().all(|(_, t)| *t >= 100.0));
        }
    }
}

#[test]
fn learned_span_times_replace_sumo_times_and_calibrate_unseen_edges() {
    let net = line_net();
    let (a, b, c) = (
        net.edge_idx("a").unwrap(),
        net.edge_idx("b").unwrap(),
        net.edge_idx("c").unwrap(),
    );
    let mut t = TravelTimes::free_flow(&net);
    // Free flow of a + its junction: 30 s + 1 s; a vehicle took 62 s (a red light).
    assert_eq!(t.span_time(&net, a, Some(b)), 31.0);
    t.observe(&net, a, b, 62.0, 30.0);
    assert_eq!(t.span_time(&net, a, Some(b)), 62.0);
    t.observe(&net, a, b, 31.0, 0.0);
    assert!((t.span_time(&net, a, Some(b)) - (0.7 * 62.0 + 0.3 * 31.0)).abs() < 1e-9);
    // b was never observed: free flow (15 s + 2 s) times the mean observed ratio (1.5).
    assert!((t.ratio() - 1.5).abs() < 1e-9);
    assert!((t.span_time(&net, b, Some(c)) - 17.0 * 1.5).abs() < 1e-9);
}

#[test]
fn a_known_red_light_adds_its_exact_wait() {
    let net = line_net();
    let (b, c) = (net.edge_idx("b").unwrap(), net.edge_idx("c").unwrap());
    assert_eq!(net.signal(b, c), Some((0, 0)));
    let p = plan(&net);
    let mut t = TravelTimes::free_flow(&net);
    // Vehicles crossed b -> c in 40 s, 20 of them moving: 20 s moving plus the wait.
    t.observe(&net, b, c, 40.0, 20.0);
    let state = Obs {
        front: XY([0.0, 0.0]),
        angle: 0.0,
        speed: 20.0,
        on_internal: false,
        lane_pos: 0.0,
        route_index: 1,
    };
    let first_on_c = |t: &TravelTimes| {
        let etas = p.etas(&net, &state, Some(0.0), t, 0.0);
        etas.iter()
            .find(|(w, _)| p.edges[w.route_index] == c)
            .map(|(_, eta)| *eta)
            .unwrap()
    };
    let unknown = first_on_c(&t);
    // Green until t = 30: no wait at the arrival after 20 s of moving.
    t.signals[0] = Some((0, 30.0));
    let green = first_on_c(&t);
    // Red until t = 50 (green again from 50): a 30 s wait on arrival at 20 s.
    t.signals[0] = Some((1, 50.0));
    let red = first_on_c(&t);
    assert!(
        (red - green - 30.0).abs() < 1e-9,
        "green {green}, red {red}"
    );
    assert!(green < unknown && unknown < red, "{green} {unknown} {red}");
}

#[test]
fn unseen_spans_take_their_road_class_ratio() {
    let net = line_net();
    let (a, b, c) = (
        net.edge_idx("a").unwrap(),
        net.edge_idx("b").unwrap(),
        net.edge_idx("c").unwrap(),
    );
    let mut t = TravelTimes::free_flow(&net);
    // b -> c (20 m/s, a light) crossed at 3x its free flow (15 s + 2 s).
    t.observe(&net, b, c, 51.0, 30.0);
    // c (10 m/s, no light, 40 s free flow) is unseen, and so is its class: the mean ratio
    // over all spans.
    assert!((t.span_time(&net, c, None) - 40.0 * 3.0).abs() < 1e-9);
    // a -> b (10 m/s, no light: c's class) crossed five times at 2x (30 s + 1 s).
    for _ in 0..5 {
        t.observe(&net, a, b, 62.0, 0.0);
    }
    assert!((t.ratio() - 13.0 / 6.0).abs() < 1e-9);
    assert!((t.span_time(&net, c, None) - 40.0 * 2.0).abs() < 1e-9);
}
