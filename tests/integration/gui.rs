//! `--gui` under a virtual X server (Xvfb): sumo-gui's view follows the drone (its centre read
//! back with `gui.getOffset`), the plan is drawn and the focus car painted and restored, the
//! screenshots change as the drone moves, and a `dreamr run --gui` gives the headless trace.
//! Without `Xvfb` on PATH the tests skip with a message; `REQUIRE_XVFB=1` makes that a failure.

use dreamr_bridge::gui::{FLY, RIDE, VIEW, leg_id};
use dreamr_bridge::net::{XY, read_net};
use dreamr_bridge::sumo_feed::{FeedConfig, GuiOptions, SumoFeed};
use dreamr_planner::feed::{FeedRequest, Focus, PlanLeg, TransitFeed, Vec2};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};
use traci_client::vars::{gui, poi, polygon, vehicle};

/// An Xvfb server on a free display, killed on drop.
struct Xvfb {
    child: Child,
    display: String,
}

impl Xvfb {
    /// A running server, or `None` (the test skips, or fails with `REQUIRE_XVFB=1`).
    fn start() -> Option<Xvfb> {
        let missing = |why: String| {
            if std::env::var("REQUIRE_XVFB").is_ok_and(|v| v == "1") {
                panic!("REQUIRE_XVFB=1 but {why}");
            }
            crate::support::skipped(&format!("{why} (Debian: apt-get install xvfb)"));
            None
        };
        // Displays by process and call, so parallel tests (and test runs) do not collide.
        static CALLS: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let call = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let base = 200 + (std::process::id() % 100) * 20 + call * 5;
        for n in base..base + 400 {
            if Path::new(&format!("/tmp/.X11-unix/X{n}")).exists()
                || Path::new(&format!("/tmp/.X{n}-lock")).exists()
            {
                continue;
            }
            let child = Command::new("Xvfb")
                .args([
                    &format!(":{n}"),
                    "-screen",
                    "0",
                    "1280x1024x24",
                    "-nolisten",
                    "tcp",
                ])
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn();
            let mut child = match child {
                Ok(c) => c,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                    return missing("Xvfb is not installed (not on PATH)".into());
                }
                Err(e) => return missing(format!("Xvfb cannot be started: {e}")),
            };
            let deadline = Instant::now() + Duration::from_secs(10);
            let socket = format!("/tmp/.X11-unix/X{n}");
            while Instant::now() < deadline {
                // Up, and ours: a server that found the display taken exits.
                if Path::new(&socket).exists() && {
                    std::thread::sleep(Duration::from_millis(200));
                    child.try_wait().ok().flatten().is_none()
                } {
                    return Some(Xvfb {
                        child,
                        display: format!(":{n}"),
                    });
                }
                if child.try_wait().ok().flatten().is_some() {
                    break; // display taken by another server: try the next
                }
                std::thread::sleep(Duration::from_millis(50));
            }
            let _ = child.kill();
            let _ = child.wait();
        }
        missing("Xvfb did not come up on any display".into())
    }
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Waits for sumo-gui to have written `path` (it saves a screenshot after the next step).
fn screenshot(path: &Path) -> Vec<u8> {
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut last = 0;
    while Instant::now() < deadline {
        let len = std::fs::metadata(path).map_or(0, |m| m.len());
        if len > 0 && len == last {
            return std::fs::read(path).expect("screenshot readable");
        }
        last = len;
        std::thread::sleep(Duration::from_millis(200));
    }
    panic!("sumo-gui wrote no screenshot {}", path.display());
}

/// Where the screenshots go: kept after the test to look at (`target/gui-test/`).
fn shots_dir() -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/gui-test");
    std::fs::create_dir_all(&dir).expect("screenshot dir");
    dir
}

fn near(a: traci_client::proto::Pos2D, b: XY, tol: f64) -> bool {
    (a.x - b[0]).abs() < tol && (a.y - b[1]).abs() < tol
}

#[test]
fn sumo_gui_follows_the_drone_draws_its_plan_and_paints_its_car() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let Some(x) = Xvfb::start() else {
        return;
    };
    let dir = tempfile::tempdir().expect("tempdir");
    let grid = dreamr_networks::scenario::GridScenario {
        grid: 5,
        period: 0.5,
        end: 400.0,
        seed: 3,
        ..Default::default()
    };
    let files = grid.generate(&sumo, dir.path()).expect("scenario");
    let net = Arc::new(read_net(&files.net).expect("net parses"));
    let frames = dreamr_bridge::frames::Frames::new(&net.location).unwrap();
    let options = GuiOptions {
        delay_ms: 0.0,
        ..GuiOptions::default()
    };
    let cfg = FeedConfig {
        warmup: 60.0,
        horizon: 100.0,
        gui: true,
        gui_options: options,
        sumo_env: vec![("DISPLAY".into(), x.display.clone().into())],
        ..FeedConfig::default()
    };
    let mut feed = SumoFeed::start(&sumo, &files.config, net, cfg).expect("sumo-gui starts");
    let _log = crate::support::SumoLogOnFailure::new(feed.log_path());
    let e0 = feed.next_epoch().unwrap().expect("epoch 0");
    let car = e0
        .cars
        .iter()
        .find(|c| c.waypoints().len() >= 3)
        .expect("a car with waypoints ahead");
    let (id, wps) = (car.id.clone(), car.waypoints().to_vec());
    let own = feed.sumo_client().get(vehicle::COLOR, &id).unwrap();
    // The drone 150 m off the car's first waypoint, flying to it, then riding to the third.
    let p1: Vec2 = [wps[0].pos[0] + 150.0, wps[0].pos[1] + 100.0];
    let legs = vec![
        PlanLeg {
            ride: false,
            points: vec![p1, wps[0].pos],
            along: None,
        },
        PlanLeg {
            ride: true,
            points: wps[..3].iter().map(|w| w.pos).collect(),
            along: Some((id.clone(), wps[..3].iter().map(|w| w.id).collect())),
        },
    ];
    feed.request(FeedRequest::DronePosition(p1));
    feed.request(FeedRequest::Plan(legs));
    feed.request(FeedRequest::Focus(Some(Focus {
        car: id.clone(),
        riding: false,
    })));
    feed.next_epoch().unwrap().expect("epoch 1");
    let c = feed.sumo_client();
    let at = frames.planner_to_sumo(p1);
    let centre = c.get(gui::OFFSET, VIEW).unwrap();
    assert!(
        near(centre, at, 1.0),
        "view centre {centre:?}, drone {at:?}"
    );
    assert!(near(c.get(poi::POSITION, "drone").unwrap(), at, 1e-6));
    assert_eq!(c.get(vehicle::COLOR, &id).unwrap(), FLY, "the car flown to");
    let shapes = c.get(polygon::ID_LIST, "").unwrap();
    assert!(
        shapes.contains(&leg_id(0)) && shapes.contains(&leg_id(1)),
        "{shapes:?}"
    );
    assert_eq!(c.get(polygon::COLOR, &leg_id(1)).unwrap(), RIDE);
    // The ride's line runs along the car's roads: from its first waypoint to its third
    // through the points between (edge ends), never one chord per waypoint pair only.
    let ride = c.get(polygon::SHAPE, &leg_id(1)).unwrap();
    let ends = [wps[0].pos, wps[2].pos].map(|p| frames.planner_to_sumo(p));
    assert!(
        ride.len() >= 3
            && near(ride[0], ends[0], 0.01)
            && near(*ride.last().unwrap(), ends[1], 0.01),
        "ride line {ride:?}, waypoints {ends:?}"
    );
    // The view holds the car: the boundary spans it.
    let b = c.get(gui::BOUNDARY, VIEW).unwrap();
    let car_xy = c.get(vehicle::POSITION, &id).unwrap();
    assert!(
        b[0].x <= car_xy.x && car_xy.x <= b[1].x && b[0].y <= car_xy.y && car_xy.y <= b[1].y,
        "the car {car_xy:?} is outside the view {b:?}"
    );
    let shots = shots_dir();
    let (a, b) = (shots.join("drone-a.png"), shots.join("drone-b.png"));
    for f in [&a, &b] {
        let _ = std::fs::remove_file(f);
    }
    let mut batch = traci_client::Batch::new();
    batch.gui_screenshot(VIEW, a.to_str().unwrap(), -1, -1);
    feed.sumo_client().execute(&mut batch).unwrap();
    feed.next_epoch().unwrap().expect("epoch 2");
    let first = screenshot(&a);
    // The drone moves 400 m and rides the car: the view follows, the car turns orange.
    let p2: Vec2 = [p1[0] - 400.0, p1[1]];
    feed.request(FeedRequest::DronePosition(p2));
    feed.request(FeedRequest::Focus(Some(Focus {
        car: id.clone(),
        riding: true,
    })));
    feed.next_epoch().unwrap().expect("epoch 3");
    let c = feed.sumo_client();
    let centre = c.get(gui::OFFSET, VIEW).unwrap();
    let at2 = frames.planner_to_sumo(p2);
    assert!(
        near(centre, at2, 1.0),
        "view centre {centre:?}, drone {at2:?}"
    );
    assert_eq!(c.get(vehicle::COLOR, &id).unwrap(), RIDE, "the car ridden");
    let mut batch = traci_client::Batch::new();
    batch.gui_screenshot(VIEW, b.to_str().unwrap(), -1, -1);
    c.execute(&mut batch).unwrap();
    feed.next_epoch().unwrap().expect("epoch 4");
    let second = screenshot(&b);
    assert!(
        first.len() > 10_000 && second.len() > 10_000,
        "blank screenshots?"
    );
    assert_ne!(
        first, second,
        "the picture does not change as the drone moves"
    );
    // No focus, no plan: the car gets its own colour back, the plan's lines go.
    feed.request(FeedRequest::Focus(None));
    feed.request(FeedRequest::Plan(Vec::new()));
    feed.request(FeedRequest::DronePosition(p2));
    feed.next_epoch().unwrap().expect("epoch 5");
    let c = feed.sumo_client();
    assert_eq!(c.get(vehicle::COLOR, &id).unwrap(), own, "colour restored");
    let shapes = c.get(polygon::ID_LIST, "").unwrap();
    assert!(
        !shapes.iter().any(|s| s.starts_with("dreamr.plan")),
        "{shapes:?}"
    );
    feed.close().unwrap();
}

/// `dreamr run --gui` end to end: it runs under a display and gives the headless run's trace
/// byte for byte (what is drawn changes nothing simulated).
#[test]
fn a_gui_run_gives_the_headless_trace() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let Some(x) = Xvfb::start() else {
        return;
    };
    let dir = tempfile::tempdir().expect("tempdir");
    let run = |name: &str, gui: bool| {
        let out = dir.path().join(name);
        let mut cmd = crate::support::dreamr(Some(&sumo));
        cmd.args(["run", "--minutes", "2", "--out", out.to_str().unwrap()]);
        if gui {
            cmd.args(["--gui", "--gui-delay", "0"])
                .env("DISPLAY", &x.display);
        }
        let o = cmd.output().expect("dreamr runs");
        assert!(
            o.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        std::fs::read(out.join("trace.json")).expect("trace")
    };
    let headless = run("headless", false);
    let gui = run("gui", true);
    assert!(
        headless == gui,
        "the --gui trace differs from the headless one"
    );
}
