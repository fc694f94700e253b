//! SUMO scenarios with their own demand, run as SUMO runs them: one generated here (flows,
//! vehicle types, a bus line with stops, a person riding the bus, a container, vehicles SUMO
//! cannot insert at once, a 0.25 s step, begin 100 s) and the ones SUMO's wheel ships in
//! `tools/game/` (read from the installed wheel, copied into a temporary directory first
//! because their additionals write outputs next to the configuration).

use dreamr_bridge::fleet::FleetEvent;
use dreamr_bridge::net::read_net;
use dreamr_bridge::ride::RideFilter;
use dreamr_bridge::sumo_feed::{FeedConfig, SumoFeed};
use dreamr_networks::sumo::Sumo;
use dreamr_planner::feed::{Epoch, TransitFeed};
use std::path::{Path, PathBuf};
use std::sync::Arc;

const STOPS: &str = r#"<additional>
    <busStop id="stop_b" lane="B0C0_0" startPos="150" endPos="170"/>
    <busStop id="stop_d" lane="D0E0_0" startPos="150" endPos="170"/>
</additional>
"#;

/// Sorted by departure, as SUMO wants a route file.
const DEMAND: &str = r#"<routes>
    <vType id="car" vClass="passenger" length="4.5" maxSpeed="13.9" sigma="0"/>
    <vType id="bus" vClass="bus" length="12" maxSpeed="11" sigma="0"/>
    <vType id="truck" vClass="truck" length="10" maxSpeed="11" sigma="0"/>
    <route id="corridor" edges="A0B0 B0C0 C0D0 D0E0 E0F0"/>
    <flow id="cars" type="car" route="corridor" begin="100" end="700" period="6"/>
    <flow id="cross" type="car" begin="100" end="700" period="9" from="A5B5" to="E5F5"/>
    <flow id="jam" type="car" begin="100" end="101" number="80" from="A5A4" to="A4A3"/>
    <person id="rider" depart="100">
        <walk from="A0B0" busStop="stop_b"/>
        <ride busStop="stop_d" lines="L1"/>
    </person>
    <container id="crate" depart="100">
        <tranship edges="A1B1 B1C1"/>
    </container>
    <flow id="trucks" type="truck" route="corridor" begin="103" end="700" period="30"/>
    <flow id="bus_L1" type="bus" route="corridor" begin="105" end="700" period="60" line="L1">
        <stop busStop="stop_b" duration="20"/>
        <stop busStop="stop_d" duration="20"/>
    </flow>
</routes>
"#;

const CONFIG: &str = r#"<configuration>
    <input>
        <net-file value="city.net.xml"/>
        <route-files value="demand.rou.xml"/>
        <additional-files value="stops.add.xml"/>
    </input>
    <time>
        <begin value="100"/>
        <end value="900"/>
        <step-length value="0.25"/>
    </time>
</configuration>
"#;

/// The generated scenario: a 6 x 6 grid of 400 m one-lane streets (netgenerate), a corridor
/// along its southern edge with cars, trucks and a bus line stopping twice.
fn fixture(sumo: &Sumo) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let mut ng = sumo.command("netgenerate");
    ng.args(["--grid", "--grid.number=6", "--grid.length=400"])
        .args(["--default.lanenumber=1", "--no-turnarounds=true", "-o"])
        .arg(dir.path().join("city.net.xml"));
    let out = ng.output().expect("netgenerate runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for (name, text) in [
        ("stops.add.xml", STOPS),
        ("demand.rou.xml", DEMAND),
        ("city.sumocfg", CONFIG),
    ] {
        std::fs::write(dir.path().join(name), text).unwrap();
    }
    let cfg = dir.path().join("city.sumocfg");
    (dir, cfg)
}

fn feed(sumo: &Sumo, cfg: &Path, warmup: f64) -> SumoFeed {
    feed_riding(sumo, cfg, warmup, RideFilter::default())
}

fn feed_riding(sumo: &Sumo, cfg: &Path, warmup: f64, ride: RideFilter) -> SumoFeed {
    let c = dreamr_networks::sumocfg::SumoConfig::read(cfg, &[]).expect("config reads");
    let net = Arc::new(read_net(&c.net_file).expect("net parses"));
    let cfg_feed = FeedConfig {
        warmup,
        horizon: 120.0,
        ride,
        ..FeedConfig::default()
    };
    SumoFeed::start(sumo, cfg, net, cfg_feed).expect("sumo starts")
}

fn epochs(feed: &mut SumoFeed, n: usize) -> Vec<Epoch> {
    (0..n)
        .map_while(|_| feed.next_epoch().expect("epoch"))
        .collect()
}

#[test]
fn the_scenarios_own_vehicles_step_and_begin_are_kept() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let (_dir, cfg) = fixture(&sumo);
    let mut feed = feed(&sumo, &cfg, 2.0);
    let _log = crate::support::SumoLogOnFailure::new(feed.log_path());
    assert_eq!(feed.step_length(), 0.25);
    let eps = epochs(&mut feed, 12);
    assert_eq!(eps.len(), 12);
    let mut ids = std::collections::BTreeSet::new();
    for e in &eps {
        assert!(
            (e.time - 5.0 * f64::from(e.index)).abs() < 1e-9,
            "{}",
            e.time
        );
        for c in &e.cars {
            ids.insert(c.id.clone());
        }
    }
    // Only the scenario's vehicles, by their own ids: no person, no container, and (by the
    // default --ride, passenger cars and buses) no truck, though the trucks drive.
    let flows = ["cars.", "cross.", "jam.", "bus_L1."];
    for id in &ids {
        assert!(flows.iter().any(|f| id.starts_with(f)), "{id} in the feed");
    }
    for f in flows {
        assert!(ids.iter().any(|id| id.starts_with(f)), "no {f}* in {ids:?}");
    }
    // 80 vehicles on one 400 m lane within a second: most wait to be inserted, and come
    // into the feed as SUMO inserts them.
    let jam = |e: &Epoch| e.cars.iter().filter(|c| c.id.starts_with("jam.")).count();
    assert!(
        jam(&eps[1]) < 80 && jam(&eps[11]) > jam(&eps[1]),
        "{}",
        jam(&eps[1])
    );
    // Epoch 0 is at the scenario's begin (100 s) plus the warm-up (2 s): the first truck,
    // departing at 103 s, is on the road after the step from 103 s, 1.25 s into the episode.
    let truck = feed
        .events()
        .iter()
        .find(|(_, e)| matches!(e, FleetEvent::Departed(id) if id == "trucks.0"))
        .map(|&(t, _)| t);
    assert_eq!(truck, Some(1.25), "{:?}", &feed.events()[..5]);
    // A car on the road through a whole epoch has a track point at every 0.25 s step.
    let e = &eps[6];
    let tracked = e
        .cars
        .iter()
        .filter(|c| eps[5].car(&c.id).is_some())
        .find(|c| !c.track.is_empty())
        .expect("a car in both epochs");
    assert_eq!(tracked.track.len(), 20, "{:?}", tracked.track);
    for w in tracked.track.windows(2) {
        assert!((w[1].time - w[0].time - 0.25).abs() < 1e-9, "{:?}", w);
    }
    assert!(
        feed.events()
            .iter()
            .any(|(_, e)| matches!(e, FleetEvent::Departed(id) if id.starts_with("trucks."))),
        "the trucks are traffic"
    );
    feed.close().unwrap();
}

#[test]
fn ride_chooses_by_vehicle_type_and_id_pattern() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let (_dir, cfg) = fixture(&sumo);
    let ids = |ride: &str| {
        let mut f = feed_riding(&sumo, &cfg, 2.0, ride.parse().unwrap());
        let _log = crate::support::SumoLogOnFailure::new(f.log_path());
        let eps = epochs(&mut f, 10);
        f.close().unwrap();
        eps.iter()
            .flat_map(|e| e.cars.iter().map(|c| c.id.clone()))
            .collect::<std::collections::BTreeSet<String>>()
    };
    let trucks = ids("vtype:truck");
    assert!(
        !trucks.is_empty() && trucks.iter().all(|i| i.starts_with("trucks.")),
        "{trucks:?}"
    );
    let buses = ids("id:bus_*");
    assert!(
        !buses.is_empty() && buses.iter().all(|i| i.starts_with("bus_L1.")),
        "{buses:?}"
    );
    let classes = ids("bus,truck");
    assert_eq!(classes, &trucks | &buses);
    let all = ids("all");
    assert!(all.is_superset(&classes) && all.iter().any(|i| i.starts_with("cars.")));
}

/// The first time (episode s) the track of car `id` in `eps` has its centre at or past
/// planner x `x` (the corridor runs east along y = const), interpolated between sub-steps.
fn pass_time(eps: &[Epoch], id: &str, x: f64) -> Option<f64> {
    let track = eps
        .iter()
        .filter_map(|e| e.car(id))
        .flat_map(|c| c.track.iter());
    let mut last: Option<(f64, f64)> = None;
    for p in track {
        if p.pos[0] >= x {
            return Some(match last {
                Some((t0, x0)) if p.pos[0] > x0 => t0 + (x - x0) / (p.pos[0] - x0) * (p.time - t0),
                _ => p.time,
            });
        }
        last = Some((p.time, p.pos[0]));
    }
    None
}

/// The ETA epoch `e` gives for car `car`'s waypoint `wp`.
fn eta_of(e: &Epoch, car: &str, wp: u32) -> f64 {
    let route = e
        .car(car)
        .and_then(|c| c.route.as_ref())
        .expect("the car's route");
    route.iter().find(|w| w.id == wp).expect("the waypoint").eta
}

#[test]
fn a_buss_eta_past_a_stop_includes_its_dwell() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let (_dir, cfg) = fixture(&sumo);
    let mut feed = feed(&sumo, &cfg, 2.0);
    let _log = crate::support::SumoLogOnFailure::new(feed.log_path());
    let eps = epochs(&mut feed, 25);
    let net = feed.fleet().net();
    // stop_b: 150-170 m on B0C0 (20 s); the corridor's speed limit.
    let b0c0 = net.edge(net.edge_idx("B0C0").unwrap());
    let stop_end = b0c0.lanes[0].point_at(170.0);
    let stop_x = feed.fleet().frames().sumo_to_planner(stop_end)[0];
    let limit = b0c0.speed();
    let bus = "bus_L1.0";
    // The bus halts there (its centre 6 m behind the stop's end) and stands 20 s.
    let standing: Vec<f64> = eps
        .iter()
        .filter_map(|e| Some((e.time, e.car(bus)?.pos[0])))
        .filter(|&(_, x)| (x - (stop_x - 6.0)).abs() < 1.5)
        .map(|(t, _)| t)
        .collect();
    assert!(
        standing.len() >= 3,
        "the bus does not stand at stop_b: {standing:?}"
    );
    // A waypoint at the stop, where the bus waits.
    let first = eps.iter().find_map(|e| e.car(bus)).unwrap();
    let route = first.route.as_ref().unwrap();
    assert!(
        route
            .iter()
            .any(|w| (w.pos[0] - (stop_x - 7.0)).abs() < 0.5),
        "no waypoint at stop_b ({stop_x}): {route:?}"
    );
    // The predictions made before the bus reaches the stop, and while it stands there, of the
    // first waypoint well past it; against its pass.
    let wp = route.iter().find(|w| w.pos[0] > stop_x + 20.0).unwrap();
    let passed = pass_time(&eps, bus, wp.pos[0]).expect("the bus passes the waypoint");
    let before: Vec<&Epoch> = eps
        .iter()
        .filter(|e| e.car(bus).is_some_and(|c| c.pos[0] < stop_x - 40.0))
        .collect();
    let (last_before, at_stop) = (before.last().unwrap(), standing[1]);
    for e in [
        *last_before,
        eps.iter().find(|e| e.time == at_stop).unwrap(),
    ] {
        let car = e.car(bus).unwrap();
        let eta = eta_of(e, bus, wp.id);
        assert!(
            (eta - passed).abs() < 3.0,
            "at {} s (bus at x {}): eta {eta} s, passed {passed} s",
            e.time,
            car.pos[0]
        );
    }
    let car = last_before.car(bus).unwrap();
    let eta = eta_of(last_before, bus, wp.id);
    let free_flow = (wp.pos[0] - car.pos[0]) / limit;
    assert!(
        eta - last_before.time >= free_flow + 20.0,
        "eta {eta} s at {} s: free flow {free_flow} s + 20 s",
        last_before.time
    );
    feed.close().unwrap();
}

fn run(sumo: &Sumo, cfg: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    crate::support::dreamr(Some(sumo))
        .arg("run")
        .arg("--network")
        .arg(cfg)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .expect("dreamr runs")
}

#[test]
fn a_run_on_the_scenario_rides_and_is_deterministic() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let (dir, cfg) = fixture(&sumo);
    // Start and goal at the two ends of the corridor (the planner frame's origin is the
    // network's centre).
    let args = [
        "--warmup",
        "20",
        "--minutes",
        "6",
        "--start=-1000,-1000",
        "--goal=1000,-1000",
    ];
    let traces: Vec<Vec<u8>> = (0..2)
        .map(|k| {
            let out = dir.path().join(format!("out{k}"));
            let r = run(&sumo, &cfg, &out, &args);
            let stderr = String::from_utf8_lossy(&r.stderr);
            assert!(r.status.success(), "{stderr}");
            let stdout = String::from_utf8_lossy(&r.stdout);
            assert!(!stdout.contains(" 0 ride(s)"), "{stdout}");
            let log = std::fs::read_to_string(out.join("sumo.log")).unwrap();
            assert!(!log.contains("Error"), "{log}");
            std::fs::read(out.join("trace.json")).unwrap()
        })
        .collect();
    assert!(
        traces[0] == traces[1],
        "the same seed gave different traces"
    );
}

#[test]
fn an_epoch_that_is_not_a_whole_number_of_steps_is_refused_with_the_fix() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let (dir, cfg) = fixture(&sumo);
    let r = run(&sumo, &cfg, &dir.path().join("out"), &["--epoch", "5.1"]);
    assert!(!r.status.success());
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert!(
        stderr.contains("not a whole number") && stderr.contains("--epoch 5"),
        "{stderr}"
    );
    // A warm-up past the scenario's end leaves nothing to run.
    let r = run(&sumo, &cfg, &dir.path().join("out"), &["--warmup", "900"]);
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert!(
        !r.status.success() && stderr.contains("shorter --warmup"),
        "{stderr}"
    );
}

/// SUMO's scenario `name` from the installed wheel's `tools/game/`, copied into `dir` with
/// what it loads (its folder and the shared additional), so its outputs land there.
fn game(sumo: &Sumo, name: &str, dir: &Path) -> PathBuf {
    let game = sumo.home.join("tools").join("game");
    let copy = |from: &Path, to: &Path| {
        std::fs::copy(from, to).unwrap_or_else(|e| panic!("{}: {e}", from.display()));
    };
    for f in [format!("{name}.sumocfg"), "input_additional.add.xml".into()] {
        copy(&game.join(&f), &dir.join(&f));
    }
    let sub = game.join(name);
    std::fs::create_dir_all(dir.join(name)).unwrap();
    for e in std::fs::read_dir(&sub).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_file() {
            copy(&e.path(), &dir.join(name).join(e.file_name()));
        }
    }
    dir.join(format!("{name}.sumocfg"))
}

/// The wheel's game scenarios that run headless with SUMO 1.28 (bs3d and bs3Dosm need the 3D
/// GUI's options; the rest of tools/game is covered by these kinds: grid6 a 0.1 s grid with
/// lights, ramp a 0.2 s motorway merge, DRT persons and taxis on an OSM network).
const GAMES: [(&str, f64); 3] = [("grid6", 0.1), ("ramp", 0.2), ("DRT", 0.2)];

#[test]
fn the_wheels_game_scenarios_run_with_their_own_demand_and_step() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    if !sumo.home.join("tools/game/grid6.sumocfg").is_file() {
        crate::support::skipped("this SUMO installation has no tools/game scenarios");
        return;
    }
    for (name, step) in GAMES {
        let dir = tempfile::tempdir().unwrap();
        let cfg = game(&sumo, name, dir.path());
        let mut f = feed(&sumo, &cfg, 10.0);
        let _log = crate::support::SumoLogOnFailure::new(f.log_path());
        assert_eq!(f.step_length(), step, "{name}");
        let eps = epochs(&mut f, 4);
        assert_eq!(eps.len(), 4, "{name}");
        assert!(eps.iter().any(|e| !e.cars.is_empty()), "{name}: no traffic");
        f.close().unwrap();
        let out = dir.path().join("out");
        let r = run(&sumo, &cfg, &out, &["--warmup", "10", "--minutes", "1"]);
        let stderr = String::from_utf8_lossy(&r.stderr);
        assert!(r.status.success(), "{name}: {stderr}");
        assert!(out.join("trace.json").is_file(), "{name}");
    }
}

#[test]
fn export_episode_and_a_sweep_run_the_scenario() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let (dir, cfg) = fixture(&sumo);
    let episode = dir.path().join("city-episode.json");
    let r = crate::support::dreamr(Some(&sumo))
        .arg("export-episode")
        .arg("--network")
        .arg(&cfg)
        .args(["--warmup", "10", "--minutes", "1", "-o"])
        .arg(&episode)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = std::fs::read_to_string(&episode).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let epochs = v["epochs"].as_object().unwrap();
    assert_eq!(epochs.len(), 13);
    assert!(text.contains("\"bus_L1.0\"") && !text.contains("\"trucks.0\""));
    let out = dir.path().join("sweep");
    let r = crate::support::dreamr(Some(&sumo))
        .args(["sweep", "run", "--out"])
        .arg(&out)
        .arg("--network")
        .arg(&cfg)
        .args(["--minutes", "2", "--warmup", "10", "--episodes", "1"])
        .args(["--methods", "direct", "--alphas", "0.5", "-j", "1"])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let results = std::fs::read_to_string(out.join("results.jsonl")).unwrap();
    assert_eq!(results.lines().count(), 1, "{results}");
    // The scenario's epoch check runs when the sweep is prepared.
    let r = crate::support::dreamr(Some(&sumo))
        .args(["sweep", "run", "--out"])
        .arg(dir.path().join("bad"))
        .arg("--network")
        .arg(&cfg)
        .args(["--epoch", "5.1", "--episodes", "1", "--methods", "direct"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert!(
        !r.status.success() && stderr.contains("not a whole number"),
        "{stderr}"
    );
}
