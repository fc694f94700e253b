//! Live tests of `traci_client` against the real SUMO: values equal SUMO's own FCD output,
//! two clients with setOrder, per-command errors in a batch, SUMO killed mid-run, start-up
//! errors, several simulations at once, setters taking effect.

use crate::support;
use dreamr_networks::scenario::{GridScenario, ScenarioFiles};
use dreamr_networks::sumo::Sumo;
use std::collections::{BTreeMap, BTreeSet};
use std::time::Duration;
use traci_client::proto::constants as c;
use traci_client::proto::{Color, Domain, Pos2D};
use traci_client::vars::{poi, simulation, vehicle};
use traci_client::{Batch, ClientError, LaunchError, LaunchOptions, StopRequest, launch};

fn scenario(sumo: &Sumo, dir: &std::path::Path, seed: u64) -> ScenarioFiles {
    let s = GridScenario {
        seed,
        ..GridScenario::default()
    };
    s.generate(sumo, dir).expect("generate scenario")
}

/// `(time, id) -> (x, y, speed, angle, lane, lane pos)` from an FCD file.
type Fcd = BTreeMap<(String, String), (f64, f64, f64, f64, String, f64)>;

fn attr<'a>(line: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let start = line.find(&key)? + key.len();
    line[start..].split('"').next()
}

fn num(line: &str, name: &str) -> f64 {
    attr(line, name)
        .and_then(|v| v.parse().ok())
        .unwrap_or(f64::NAN)
}

fn parse_fcd(text: &str) -> Fcd {
    let mut out = Fcd::new();
    let mut time = String::new();
    for line in text.lines() {
        if line.contains("<timestep ") {
            time = attr(line, "time").unwrap_or_default().to_owned();
        } else if line.contains("<vehicle ") {
            let id = attr(line, "id").unwrap_or_default().to_owned();
            let lane = attr(line, "lane").unwrap_or_default().to_owned();
            let v = (
                num(line, "x"),
                num(line, "y"),
                num(line, "speed"),
                num(line, "angle"),
                lane,
                num(line, "pos"),
            );
            out.insert((time.clone(), id), v);
        }
    }
    out
}

#[test]
fn traci_values_equal_sumo_fcd_output() {
    let Some(sumo) = support::sumo() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let files = scenario(&sumo, dir.path(), 11);
    let fcd_path = dir.path().join("fcd.xml");
    let opts = crate::support::launch_options(&sumo, &files.config)
        .arg("--fcd-output")
        .arg(&fcd_path)
        .arg("--precision")
        .arg("6");
    let mut sim = launch(&opts).expect("launch");
    let _log_sim = crate::support::SumoLogOnFailure::new(sim.process.log_path());
    let cl = sim.client();
    let vars = [
        c::VAR_POSITION,
        c::VAR_SPEED,
        c::VAR_ANGLE,
        c::VAR_LANE_ID,
        c::VAR_LANEPOSITION,
    ];
    let all = cl.subscribe_all_vehicles(&vars).expect("subscribe");
    let dt = cl.get(simulation::DELTA_T, "").expect("delta t");
    let mut ours = Fcd::new();
    for step in 0..80 {
        let res = cl.simulation_step(0.0).expect("step");
        let Some(sub) = all.find(res) else { continue };
        let mut ids = Vec::new();
        for o in sub.objects() {
            let p = o.get(vehicle::POSITION).expect("pos");
            let v = (
                p.x,
                p.y,
                o.get(vehicle::SPEED).expect("speed"),
                o.get(vehicle::ANGLE).expect("angle"),
                o.get(vehicle::LANE_ID).expect("lane").to_owned(),
                o.get(vehicle::LANE_POSITION).expect("lanepos"),
            );
            ids.push(o.id().to_owned());
            ours.insert((String::new(), o.id().to_owned()), v);
        }
        // Subscription results (end of step) must equal what FCD wrote for that step, whose
        // time stamp is the step's start.
        let time = cl.get(simulation::TIME, "").expect("time") - dt;
        let stamp = format!("{time:.3}");
        let taken: Vec<_> = ours.keys().filter(|k| k.0.is_empty()).cloned().collect();
        for k in taken {
            let v = ours.remove(&k).expect("entry");
            ours.insert((stamp.clone(), k.1), v);
        }
        if step % 20 == 10 {
            let mut b = Batch::new();
            let handles: Vec<_> = ids
                .iter()
                .map(|id| {
                    let h = (
                        b.get(vehicle::POSITION, id),
                        b.get(vehicle::SPEED, id),
                        b.get(vehicle::ANGLE, id),
                    );
                    (id, h)
                })
                .collect();
            let reply = cl.execute(&mut b).expect("batch");
            for (id, (pos, speed, angle)) in handles {
                let p = reply.get(pos).expect("position");
                let got = (
                    p.x,
                    p.y,
                    reply.get(speed).expect("speed"),
                    reply.get(angle).expect("angle"),
                );
                let o = &ours[&(stamp.clone(), id.clone())];
                assert_eq!(got, (o.0, o.1, o.2, o.3), "batch vs subscription");
            }
        }
    }
    sim.close().expect("close");
    let fcd = parse_fcd(&std::fs::read_to_string(&fcd_path).expect("fcd file"));
    assert!(ours.len() > 500, "too few vehicle samples: {}", ours.len());
    for (key, o) in &ours {
        let f = fcd
            .get(key)
            .unwrap_or_else(|| panic!("{key:?} missing in FCD"));
        for (a, b, what) in [
            (o.0, f.0, "x"),
            (o.1, f.1, "y"),
            (o.2, f.2, "speed"),
            (o.3, f.3, "angle"),
            (o.5, f.5, "pos"),
        ] {
            assert!((a - b).abs() < 1e-5, "{key:?} {what}: traci {a}, fcd {b}");
        }
        assert_eq!(o.4, f.4, "{key:?} lane");
    }
    let steps_seen: BTreeSet<&String> = ours.keys().map(|k| &k.0).collect();
    let fcd_in_range = fcd.keys().filter(|k| steps_seen.contains(&k.0)).count();
    assert_eq!(
        fcd_in_range,
        ours.len(),
        "FCD has vehicles the subscription missed"
    );
}

#[test]
fn two_clients_with_set_order_step_together_and_skip_each_others_results() {
    let Some(sumo) = support::sumo() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let files = scenario(&sumo, dir.path(), 12);
    let opts = LaunchOptions {
        num_clients: 2,
        ..crate::support::launch_options(&sumo, &files.config)
    };
    let sim = launch(&opts).expect("launch");
    let traci_client::Simulation { clients, process } = sim;
    let handles: Vec<_> = clients
        .into_iter()
        .enumerate()
        .map(|(k, mut cl)| {
            std::thread::spawn(move || -> Result<(Vec<f64>, usize, usize), ClientError> {
                // The launcher already gave client k the order k + 1.
                // Only the first client subscribes; the second must skip those results.
                let key = if k == 0 {
                    Some(cl.subscribe_all_vehicles(&[c::VAR_SPEED])?)
                } else {
                    None
                };
                let (mut times, mut own, mut foreign) = (Vec::new(), 0, 0);
                for _ in 0..30 {
                    let res = cl.simulation_step(0.0)?;
                    own += res.iter().count();
                    foreign += res.iter_all().filter(|s| !s.is_own()).count();
                    if let Some(key) = &key {
                        assert!(key.find(res).is_some());
                    }
                    times.push(cl.get(simulation::TIME, "")?);
                }
                cl.close()?;
                Ok((times, own, foreign))
            })
        })
        .collect();
    let results: Vec<_> = handles
        .into_iter()
        .map(|h| h.join().expect("client thread").expect("client"))
        .collect();
    assert_eq!(
        results[0].0, results[1].0,
        "both clients see the same times"
    );
    assert_eq!(results[0].0.last().copied(), Some(30.0));
    assert_eq!(
        (results[0].1, results[0].2),
        (30, 0),
        "client 1 sees only its own results"
    );
    assert_eq!(
        (results[1].1, results[1].2),
        (0, 30),
        "client 2 skips client 1's results"
    );
    drop(process);
}

#[test]
fn an_error_inside_a_batch_leaves_the_others_intact() {
    let Some(sumo) = support::sumo() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let files = scenario(&sumo, dir.path(), 13);
    let mut sim = launch(&crate::support::launch_options(&sumo, &files.config)).expect("launch");
    let _log_sim = crate::support::SumoLogOnFailure::new(sim.process.log_path());
    let cl = sim.client();
    cl.simulation_step(10.0).expect("step");
    let ids = cl.get(vehicle::ID_LIST, "").expect("ids");
    assert!(ids.len() >= 2);
    let mut b = Batch::new();
    let s0 = b.get(vehicle::SPEED, &ids[0]);
    let bad = b.get(vehicle::SPEED, "no-such-vehicle");
    let r1 = b.get(vehicle::ROUTE, &ids[1]);
    let bad_set = b.poi_remove("no-such-poi", 0);
    let t = b.get(simulation::TIME, "");
    let reply = cl.execute(&mut b).expect("batch");
    let (speed, route, time) = (
        reply.get(s0).expect("speed"),
        reply.owned(r1).expect("route"),
        reply.get(t).expect("time"),
    );
    let err = reply.get(bad).expect_err("unknown vehicle");
    assert!(err.to_string().contains("no-such-vehicle"), "{err}");
    assert!(reply.status(bad_set).is_err());
    assert_eq!(speed, cl.get(vehicle::SPEED, &ids[0]).expect("speed"));
    assert_eq!(route, cl.get(vehicle::ROUTE, &ids[1]).expect("route"));
    assert_eq!(time, 10.0);
    // One vehicle that is gone among others: its own error, the others' values intact.
    let mut b = Batch::new();
    let lanes: Vec<_> = [ids[0].as_str(), "gone", ids[1].as_str()]
        .iter()
        .map(|id| b.get(vehicle::LANE_ID, id))
        .collect();
    let reply = cl.execute(&mut b).expect("batch");
    let got: Vec<bool> = lanes.iter().map(|&h| reply.get(h).is_ok()).collect();
    assert_eq!(got, [true, false, true]);
    sim.close().expect("close");
}

#[test]
fn sumo_killed_mid_run_gives_a_clear_error() {
    let Some(sumo) = support::sumo() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let files = scenario(&sumo, dir.path(), 14);
    let mut opts = crate::support::launch_options(&sumo, &files.config);
    opts.client.timeout = Duration::from_secs(10);
    let mut sim = launch(&opts).expect("launch");
    let _log_sim = crate::support::SumoLogOnFailure::new(sim.process.log_path());
    sim.client().simulation_step(5.0).expect("step");
    sim.process.kill().expect("kill sumo");
    match sim.client().simulation_step(0.0) {
        Err(ClientError::Closed) => {}
        Err(ClientError::Io(e)) => panic!("expected Closed, got io error {e}"),
        other => panic!("expected Closed, got {other:?}"),
    }
    assert!(matches!(
        sim.client().get(simulation::TIME, ""),
        Err(ClientError::Broken)
    ));
}

#[test]
fn sumo_start_up_errors_report_sumo_s_own_error_line() {
    let Some(sumo) = support::sumo() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let files = scenario(&sumo, dir.path(), 15);
    let opts = crate::support::launch_options(&sumo, &files.config).arg("--no-such-option");
    match launch(&opts) {
        Err(LaunchError::Exited { errors, .. }) => {
            assert!(
                errors
                    .iter()
                    .any(|l| l.starts_with("Error:") && l.contains("no-such-option")),
                "{errors:?}"
            );
        }
        other => panic!("expected an exit during start-up, got {other:?}"),
    }
    let opts = crate::support::launch_options(&sumo, dir.path().join("missing.sumocfg"));
    let err = launch(&opts).expect_err("missing config");
    assert!(err.to_string().contains("missing.sumocfg"), "{err}");
}

#[test]
fn several_simulations_run_at_once_in_one_process() {
    let Some(sumo) = support::sumo() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let a = scenario(&sumo, &dir.path().join("a").tap_mkdir(), 16);
    let b = scenario(&sumo, &dir.path().join("b").tap_mkdir(), 17);
    let mut sa = launch(&crate::support::launch_options(&sumo, &a.config)).expect("launch a");
    let _log_sa = crate::support::SumoLogOnFailure::new(sa.process.log_path());
    let mut sb = launch(&crate::support::launch_options(&sumo, &b.config)).expect("launch b");
    assert_ne!(sa.process.port(), sb.process.port());
    for _ in 0..20 {
        sa.client().simulation_step(0.0).expect("step a");
        sb.client().simulation_step(0.0).expect("step b");
    }
    let ta = sa.client().get(simulation::TIME, "").expect("time a");
    let tb = sb.client().get(simulation::TIME, "").expect("time b");
    assert_eq!((ta, tb), (20.0, 20.0));
    let ra = sa.client().get(vehicle::ROUTE, "0").expect("route a");
    let rb = sb.client().get(vehicle::ROUTE, "0").expect("route b");
    assert_ne!(ra, rb, "different seeds give different first routes");
    sa.close().expect("close a");
    sb.close().expect("close b");
}

trait TapMkdir {
    fn tap_mkdir(self) -> Self;
}
impl TapMkdir for std::path::PathBuf {
    fn tap_mkdir(self) -> Self {
        std::fs::create_dir_all(&self).expect("mkdir");
        self
    }
}

#[test]
fn departed_and_arrived_lists_track_the_running_vehicles() {
    let Some(sumo) = support::sumo() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let files = scenario(&sumo, dir.path(), 18);
    let mut sim = launch(&crate::support::launch_options(&sumo, &files.config)).expect("launch");
    let _log_sim = crate::support::SumoLogOnFailure::new(sim.process.log_path());
    let cl = sim.client();
    let vars = [
        c::VAR_DEPARTED_VEHICLES_IDS,
        c::VAR_ARRIVED_VEHICLES_IDS,
        c::VAR_TELEPORT_STARTING_VEHICLES_IDS,
    ];
    let key = cl
        .subscribe(Domain::SIMULATION, "", &vars)
        .expect("subscribe");
    let mut running = BTreeSet::new();
    let (mut departed, mut arrived) = (0, 0);
    for _ in 0..400 {
        let res = cl.simulation_step(0.0).expect("step");
        let o = key
            .find(res)
            .and_then(|s| s.object())
            .expect("simulation result");
        for id in o.get(simulation::DEPARTED_IDS).expect("departed").iter() {
            running.insert(id.to_owned());
            departed += 1;
        }
        for id in o.get(simulation::ARRIVED_IDS).expect("arrived").iter() {
            assert!(running.remove(id), "{id} arrived without departing");
            arrived += 1;
        }
        let listed: BTreeSet<String> = cl
            .get(vehicle::ID_LIST, "")
            .expect("ids")
            .into_iter()
            .collect();
        assert_eq!(listed, running);
        if cl.get(simulation::MIN_EXPECTED, "").expect("min expected") == 0 {
            break;
        }
    }
    assert!(
        departed >= 90 && arrived > 0,
        "departed {departed}, arrived {arrived}"
    );
    sim.close().expect("close");
}

#[test]
fn setters_take_effect() {
    let Some(sumo) = support::sumo() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let files = scenario(&sumo, dir.path(), 19);
    let mut sim = launch(&crate::support::launch_options(&sumo, &files.config)).expect("launch");
    let _log_sim = crate::support::SumoLogOnFailure::new(sim.process.log_path());
    let cl = sim.client();
    cl.simulation_step(1.0).expect("step");
    let red = Color {
        r: 255,
        g: 0,
        b: 0,
        a: 255,
    };
    cl.one_set(|b| b.poi_add("drone", Pos2D { x: 10.0, y: 20.0 }, red, "drone", 10))
        .expect("poi add");
    cl.one_set(|b| b.poi_set_position("drone", Pos2D { x: 30.0, y: 40.0 }))
        .expect("poi move");
    assert_eq!(
        cl.get(poi::POSITION, "drone").expect("poi pos"),
        Pos2D { x: 30.0, y: 40.0 }
    );
    cl.one_set(|b| b.poi_remove("drone", 10))
        .expect("poi remove");
    assert!(cl.get(poi::ID_LIST, "").expect("pois").is_empty());

    let id = cl
        .get(vehicle::ID_LIST, "")
        .expect("ids")
        .first()
        .cloned()
        .expect("a vehicle");
    let route = cl.get(vehicle::ROUTE, &id).expect("route");
    let last = route.last().cloned().expect("edge");
    cl.one_set(|b| b.vehicle_set_stop(&id, &StopRequest::new(last.clone(), 30.0, 0, 1000.0)))
        .expect("set stop");
    let mut stopped_steps = 0;
    for _ in 0..300 {
        cl.simulation_step(0.0).expect("step");
        let mut b = Batch::new();
        let (road, speed, lane_pos) = (
            b.get(vehicle::ROAD_ID, &id),
            b.get(vehicle::SPEED, &id),
            b.get(vehicle::LANE_POSITION, &id),
        );
        let reply = cl.execute(&mut b).expect("state");
        let (road, speed) = (
            reply.get(road).expect("road"),
            reply.get(speed).expect("speed"),
        );
        if road == last && speed < 0.01 {
            stopped_steps += 1;
            let at = reply.get(lane_pos).expect("lane position");
            if stopped_steps > 5 {
                assert!((at - 30.0).abs() < 1.0, "stopped at {at}");
                break;
            }
        }
    }
    assert!(stopped_steps > 5, "vehicle {id} never stopped on {last}");
    let stage = cl
        .one(|b| b.find_route(&route[0], &last, "", -1.0, 0))
        .expect("find route");
    assert_eq!(stage.edges.first(), route.first());
    assert_eq!(stage.edges.last(), Some(&last));
    sim.close().expect("close");
}

#[test]
fn step_with_subscribes_departures_in_the_same_round_trip() {
    let Some(sumo) = support::sumo() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let files = scenario(&sumo, dir.path(), 20);
    let mut sim = launch(&crate::support::launch_options(&sumo, &files.config)).expect("launch");
    let _log_sim = crate::support::SumoLogOnFailure::new(sim.process.log_path());
    let cl = sim.client();
    let sim_vars = [c::VAR_DEPARTED_VEHICLES_IDS];
    cl.subscribe(Domain::SIMULATION, "", &sim_vars)
        .expect("subscribe departures");
    let vars = [c::VAR_SPEED, c::VAR_EDGES];
    let mut b = Batch::new();
    let mut checked = 0;
    for _ in 0..60 {
        let reply = cl.step_with(&mut b, 0.0).expect("step");
        for i in 0..reply.batch.len() {
            reply.batch.value(i).expect("subscribe accepted");
        }
        let res = reply.results;
        let mut seen: BTreeMap<String, (f64, Vec<String>)> = BTreeMap::new();
        for s in res
            .iter()
            .filter(|s| s.response() == Domain::VEHICLE.subscribe_response)
        {
            let o = s.object().expect("object");
            let v = (
                o.get(vehicle::SPEED).expect("speed"),
                o.get(vehicle::ROUTE).expect("route").to_vec(),
            );
            seen.insert(o.id().to_owned(), v);
        }
        let departed = res
            .find(Domain::SIMULATION.subscribe_response, "")
            .and_then(|s| s.object())
            .map(|o| o.get(simulation::DEPARTED_IDS).expect("departed").to_vec())
            .expect("simulation result");
        let ids = cl.get(vehicle::ID_LIST, "").expect("ids");
        let expected: BTreeSet<&String> = ids.iter().filter(|i| !departed.contains(i)).collect();
        assert_eq!(
            seen.keys().collect::<BTreeSet<_>>(),
            expected,
            "subscribed vehicles"
        );
        for (id, (speed, route)) in &seen {
            assert_eq!(*speed, cl.get(vehicle::SPEED, id).expect("speed"));
            assert_eq!(route, &cl.get(vehicle::ROUTE, id).expect("route"));
            checked += 1;
        }
        b.clear();
        for id in &departed {
            b.subscribe(Domain::VEHICLE, id, &vars);
        }
    }
    assert!(checked > 300, "only {checked} values checked");
    sim.close().expect("close");
}

#[test]
fn load_restarts_and_move_to_xy_places_a_vehicle() {
    let Some(sumo) = support::sumo() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let files = scenario(&sumo, dir.path(), 21);
    let mut sim = launch(&crate::support::launch_options(&sumo, &files.config)).expect("launch");
    let _log_sim = crate::support::SumoLogOnFailure::new(sim.process.log_path());
    let cl = sim.client();
    cl.simulation_step(20.0).expect("step");
    let id = cl
        .get(vehicle::ID_LIST, "")
        .expect("ids")
        .first()
        .cloned()
        .expect("a vehicle");
    let target = cl
        .one(|b| b.convert_road_to_xy("A1B1", 100.0, 0))
        .expect("convert");
    cl.one_set(|b| {
        b.vehicle_move_to_xy(
            &id,
            "A1B1",
            0,
            target.x,
            target.y,
            c::INVALID_DOUBLE_VALUE,
            2,
        )
    })
    .expect("move");
    cl.simulation_step(0.0).expect("step");
    assert_eq!(cl.get(vehicle::ROAD_ID, &id).expect("road"), "A1B1");
    let p = cl.get(vehicle::POSITION, &id).expect("pos");
    assert!(
        (p.x - target.x).hypot(p.y - target.y) < 20.0,
        "{p:?} vs {target:?}"
    );

    let cfg = files.config.to_string_lossy().into_owned();
    cl.load(&["-c", cfg.as_str()]).expect("load");
    assert_eq!(cl.get(simulation::TIME, "").expect("time"), 0.0);
    cl.simulation_step(5.0).expect("step after load");
    assert_eq!(cl.get(simulation::TIME, "").expect("time"), 5.0);
    sim.close().expect("close");
}

/// `traci_client::proto::constants` is what its generator makes of the installed SUMO's
/// `TraCIConstants.h` (`TRACI_REGENERATE=1` rewrites the committed file instead).
#[test]
fn constants_match_the_installed_sumo_header() {
    let Some(sumo) = support::sumo() else { return };
    let path = sumo.home.join("include/libsumo/TraCIConstants.h");
    let header = std::fs::read_to_string(&path).expect("read TraCIConstants.h");
    assert!(
        header.contains("TRACI_VERSION = 22;"),
        "SUMO at {path:?} is not API 22"
    );
    let rendered = traci_client::constants_gen::render(&header).expect("header parses");
    let committed_path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/traci-client/src/proto/constants.rs"
    );
    if std::env::var("TRACI_REGENERATE").is_ok_and(|v| v == "1") {
        std::fs::write(committed_path, &rendered).expect("write constants.rs");
        return;
    }
    let committed = std::fs::read_to_string(committed_path).expect("read constants.rs");
    assert!(
        committed == rendered,
        "constants.rs differs from {path:?}; run with TRACI_REGENERATE=1"
    );
}
