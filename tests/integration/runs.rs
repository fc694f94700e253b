//! `dreamr run` and `dreamr export-episode` as a user runs them, with the HHP agent on the grid
//! and sf-north: whole episodes, determinism, Ctrl-C, SUMO killed under a run, the export read
//! back by the planner.

use dreamr_networks::sumo::Sumo;
use dreamr_planner::feed::TransitFeed;

fn dreamr_run(sumo: &Sumo, out: &std::path::Path, args: &[&str]) -> std::process::Command {
    let mut cmd = crate::support::dreamr(None);
    cmd.arg("run")
        .arg("--out")
        .arg(out)
        .args(args)
        .env("SUMO_HOME", &sumo.home);
    cmd
}

fn json_file(path: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn check_hhp_episode(network: &str) {
    if !crate::support::osm_data(network) {
        return;
    }
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let run = dreamr_run(&sumo, &out, &["--network", network])
        .output()
        .expect("run dreamr");
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        run.status.success(),
        "dreamr run --network {network}: {stderr}"
    );
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(stdout.contains("reached the goal"), "{stdout}");
    let m = json_file(&out.join("metrics.json"));
    assert_eq!(m["metrics"]["success"], true, "{m}");
    let rides = m["rides"].as_array().unwrap();
    let carried: f64 = rides.iter().map(|r| r["distance"].as_f64().unwrap()).sum();
    assert!(!rides.is_empty() && carried > 500.0, "{rides:?}");
    // Riding pays: the drone spends clearly less energy than flying the straight line would.
    let (energy, straight) = (
        m["metrics"]["energy"].as_f64().unwrap(),
        m["metrics"]["straight_line"].as_f64().unwrap(),
    );
    assert!(
        energy < 0.8 * straight,
        "energy {energy} for a {straight} m straight line"
    );
    let trace = json_file(&out.join("trace.json"));
    assert_eq!(trace["success"], true);
    let svg = std::fs::read_to_string(out.join("map.svg")).unwrap();
    assert!(svg.contains("class=\"ride\""));
    if network.starts_with("sf-") {
        assert!(
            svg.contains("OpenStreetMap contributors"),
            "ODbL attribution on SF maps"
        );
        assert!(m["start_goal_lonlat"][0][0].as_f64().unwrap() < -122.3);
    }
}

#[test]
fn dreamr_run_on_the_grid_rides_and_reaches_the_goal() {
    check_hhp_episode("grid");
}

#[test]
fn dreamr_run_on_sf_north_rides_and_reaches_the_goal() {
    check_hhp_episode("sf-north");
}

#[test]
fn dreamr_run_twice_with_a_seed_writes_the_same_trace_bytes() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let trace = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let args = [&["--seed", "3", "--minutes", "4"][..], extra].concat();
        let run = dreamr_run(&sumo, &out, &args).output().expect("run");
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        out
    };
    let read = |out: std::path::PathBuf| std::fs::read(out.join("trace.json")).unwrap();
    let (a, b) = (read(trace("a", &[])), read(trace("b", &[])));
    assert!(a.len() > 10_000);
    assert!(a == b, "traces of the same seed differ");
    // --compress-trace: the same bytes, gzip-compressed into trace.json.gz.
    let gz = trace("c", &["--compress-trace"]);
    assert!(!gz.join("trace.json").exists());
    let mut c = Vec::new();
    let file = std::fs::File::open(gz.join("trace.json.gz")).unwrap();
    std::io::Read::read_to_end(&mut flate2::read::GzDecoder::new(file), &mut c).unwrap();
    assert!(a == c, "the compressed trace holds other bytes");
}

/// `dreamr run` spawned with its stderr piped, returned once its trace holds `bytes` bytes
/// `dreamr run` spawned with its stderr piped, returned once its trace holds `bytes` bytes
/// (the episode under way); panics after `secs` seconds without.
fn spawn_until_traced(
    sumo: &Sumo,
    out: &std::path::Path,
    args: &[&str],
    bytes: u64,
    secs: u64,
) -> std::process::Child {
    spawn_until_written(
        dreamr_run(sumo, out, args),
        &out.join("trace.json"),
        bytes,
        secs,
    )
}

/// `cmd` spawned with its stderr piped, returned once `file` holds `bytes` bytes; panics after
/// `secs` seconds without.
fn spawn_until_written(
    mut cmd: std::process::Command,
    file: &std::path::Path,
    bytes: u64,
    secs: u64,
) -> std::process::Child {
    let child = cmd
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn dreamr");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(secs);
    while std::fs::metadata(file).map_or(0, |m| m.len()) < bytes {
        assert!(
            std::time::Instant::now() < deadline,
            "no {} after {secs} s",
            file.display()
        );
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    child
}

/// `kill -<signal> <pid>`.
pub(crate) fn send_signal(signal: &str, pid: &str) {
    let sent = std::process::Command::new("kill")
        .args([signal, pid])
        .status()
        .expect("kill");
    assert!(sent.success(), "kill {signal} {pid}");
}

#[test]
fn a_start_or_goal_outside_the_network_is_refused_before_the_solve_and_sumo() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    for args in [
        &["--start", "99999,99999"][..],
        &["--goal", "0,-2600"],
        &["--goal", "2500.5,0", "--agent", "rhc"],
    ] {
        let run = dreamr_run(&sumo, &out, args).output().expect("run dreamr");
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(1), "{args:?}: {stderr}");
        let lines: Vec<&str> = stderr.lines().collect();
        assert!(
            lines.len() == 2
                && lines[0].contains("is outside network grid")
                && lines[0].contains("-2500..2500"),
            "{args:?}: {stderr}"
        );
        assert!(lines[1].starts_with("fix: give --"), "{stderr}");
        // Neither a policy solve nor SUMO: nothing was written.
        assert!(!out.exists(), "{args:?}: {stderr}");
    }
}

#[test]
fn ctrl_c_ends_dreamr_run_with_its_outputs_and_a_failing_exit() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    // Interrupt once the co-simulation is under way (SUMO started, a few epochs traced).
    let child = spawn_until_traced(&sumo, &out, &["--minutes", "60"], 20_000, 300);
    let trace_path = out.join("trace.json");
    send_signal("-INT", &child.id().to_string());
    let run = child.wait_with_output().expect("wait");
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("interrupted"), "{stderr}");
    let trace = json_file(&trace_path);
    assert_eq!(trace["success"], false);
    assert!(trace["error"].as_str().unwrap().contains("interrupted"));
    let m = json_file(&out.join("metrics.json"));
    assert!(m["error"].as_str().unwrap().contains("interrupted"), "{m}");
    assert!(m["metrics"]["steps"].as_u64().unwrap() >= 1, "{m}");
}

/// The pid of the `sumo` process among `pid`'s children.
pub(crate) fn sumo_child(pid: u32) -> Option<String> {
    for t in std::fs::read_dir(format!("/proc/{pid}/task"))
        .ok()?
        .flatten()
    {
        let children = std::fs::read_to_string(t.path().join("children")).unwrap_or_default();
        for c in children.split_whitespace() {
            let comm = std::fs::read_to_string(format!("/proc/{c}/comm")).unwrap_or_default();
            if comm.trim() == "sumo" {
                return Some(c.to_owned());
            }
        }
    }
    None
}

#[test]
fn dreamr_run_with_sumo_killed_exits_non_zero_with_its_log_and_a_partial_trace() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    // Wait until a few epochs are in the trace, then kill SUMO under the running episode.
    let child = spawn_until_traced(&sumo, &out, &["--seed", "5"], 400_000, 120);
    let trace = out.join("trace.json");
    let pid = sumo_child(child.id()).expect("dreamr runs sumo");
    send_signal("-9", &pid);
    let done = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&done.stderr);
    assert!(!done.status.success(), "dreamr must fail: {stderr}");
    assert!(
        stderr.contains("sumo died") && stderr.contains("partial trace kept"),
        "{stderr}"
    );
    // The signal is named, the cause said once, the fix last.
    assert!(stderr.contains("sumo was killed by SIGKILL"), "{stderr}");
    assert_eq!(stderr.matches("sumo died").count(), 1, "{stderr}");
    let last = stderr.lines().last().unwrap_or("");
    assert!(
        last.starts_with("fix: the outputs so far are kept"),
        "{stderr}"
    );
    let t = json_file(&trace);
    assert_eq!(t["success"], false);
    assert!(
        t["num_epochs"].as_u64().unwrap() >= 3,
        "{}",
        t["num_epochs"]
    );
    assert!(t["error"].as_str().unwrap().contains("sumo died"));
}

fn export(sumo: &Sumo, file: &std::path::Path) {
    let out = crate::support::dreamr(None)
        .args([
            "export-episode",
            "--network",
            "sf-north",
            "--minutes",
            "2",
            "--out",
        ])
        .arg(file)
        .env("SUMO_HOME", &sumo.home)
        .output()
        .expect("run dreamr");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The export reads back in the planner, and the same export to a `.gz` name is the same bytes
/// gzip-compressed (the seed fixes the traffic).
#[test]
fn export_episode_writes_sumo_traffic_the_planner_reads() {
    if !crate::support::osm_data("sf-north") {
        return;
    }
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let (file, packed) = (dir.path().join("ep.json"), dir.path().join("ep.json.gz"));
    export(&sumo, &file);
    let mut reader =
        dreamr_planner::episode::EpisodeReader::open(&file).expect("the planner reads it");
    assert_eq!(reader.header().num_epochs, 24);
    let mut n = 0;
    let mut cars = 0;
    while let Some(e) = reader.next_epoch().expect("epoch parses") {
        n += 1;
        cars = cars.max(e.cars.iter().filter(|c| c.route.is_some()).count());
    }
    assert_eq!(n, 25);
    assert!(cars > 50, "{cars} cars with routes");
    export(&sumo, &packed);
    let gz = std::fs::read(&packed).unwrap();
    let mut inner = Vec::new();
    std::io::Read::read_to_end(&mut flate2::read::GzDecoder::new(&gz[..]), &mut inner)
        .expect("a whole gzip stream");
    let plain = std::fs::read(&file).unwrap();
    assert!(
        gz.len() * 2 < plain.len(),
        "{} -> {} bytes",
        plain.len(),
        gz.len()
    );
    assert!(inner == plain, "the .gz export holds the same bytes");
}

/// A Ctrl-C ends `dreamr export-episode` with the epochs so far as a valid episode file (the
/// planner reads every one) and exit status 1.
#[test]
fn ctrl_c_ends_export_episode_with_a_valid_shorter_episode() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("ep.json");
    let mut export = crate::support::dreamr(None);
    export
        .args(["export-episode", "--minutes", "60", "--out"])
        .arg(&file)
        .env("SUMO_HOME", &sumo.home);
    let child = spawn_until_written(export, &file, 2_000_000, 300);
    send_signal("-INT", &child.id().to_string());
    let done = child.wait_with_output().expect("wait");
    let stderr = String::from_utf8_lossy(&done.stderr);
    assert_eq!(done.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("interrupted") && stderr.contains("valid episode"),
        "{stderr}"
    );
    let mut reader = dreamr_planner::episode::EpisodeReader::open(&file).expect("readable");
    assert_eq!(reader.header().num_epochs, 720);
    let mut n = 0;
    while reader.next_epoch().expect("epoch parses").is_some() {
        n += 1;
    }
    assert!((1..721).contains(&n), "{n} epochs");
}

/// `dreamr run --agent rhc`: the RHC baseline co-simulated on the grid network, seeded, reaches
/// the goal and rides, its solver never falling back.
#[test]
fn dreamr_run_with_the_rhc_baseline_reaches_the_goal() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let run = dreamr_run(&sumo, &out, &["--agent", "rhc"])
        .output()
        .expect("run dreamr");
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "dreamr run --agent rhc: {stderr}");
    let m = json_file(&out.join("metrics.json"));
    assert_eq!(m["metrics"]["success"], true, "{m}");
    assert!(
        m["metrics"]["hops_successful"].as_u64().unwrap() >= 1,
        "{m}"
    );
    assert!(m["metrics"].get("fallbacks").is_none(), "{m}");
}

/// `dreamr run` without the network's data: the last line says what to do with the flags and
/// variables there are (`run` has no `--data-dir` or `--download`; `networks build` has).
#[test]
fn run_without_the_data_names_only_what_run_and_networks_build_take() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let (cache, data) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let out = dreamr_run(&sumo, &cache.path().join("out"), &["--network", "sf-north"])
        .env("DREAMR_CACHE_DIR", cache.path())
        .env("DREAMR_OSM_DIR", data.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    let last = stderr.lines().last().unwrap_or("");
    assert!(
        last.contains("sf_northeast_ncst_parking_2019.net.xml.gz"),
        "{last}"
    );
    assert!(last.contains("DREAMR_OSM_DIR"), "{last}");
    assert!(
        last.contains("`dreamr networks build sf-north --data-dir DIR`"),
        "{last}"
    );
    // Every flag named is one of `networks build`, inside its command.
    let flags = last.matches("--").count();
    let of_build = last.matches("--data-dir DIR`").count() + last.matches("`--download`").count();
    assert_eq!(flags, of_build, "{last}");
}

/// The bridge's ETA report agrees with `dreamr eta-check`, which measures every exported ETA
/// against SUMO's own FCD output without the bridge's pass detection: so the report cannot
/// drift from what SUMO's cars did.
#[test]
fn eta_check_on_a_run_agrees_with_the_bridge_report() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let run = dreamr_run(&sumo, &out, &["--minutes", "3", "--sumo-outputs"])
        .output()
        .expect("run dreamr");
    let _log = crate::support::SumoLogOnFailure::new(&out.join("sumo.log"));
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let json = dir.path().join("check.json");
    let check = crate::support::dreamr(None)
        .arg("eta-check")
        .arg(&out)
        .arg("--json")
        .arg(&json)
        .output()
        .expect("run dreamr eta-check");
    let stdout = String::from_utf8_lossy(&check.stdout);
    assert!(
        check.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&check.stderr)
    );
    assert!(stdout.contains("| 30-120s |"), "{stdout}");
    let doc = json_file(&json);
    let (c, b) = (&doc["checker"], &doc["bridge"]);
    assert_eq!(c["unresolved"], b["unresolved"], "{doc}");
    let agree = |what: &str, x: &serde_json::Value, y: &serde_json::Value| {
        assert_eq!(x["count"], y["count"], "{what}: {x} against {y}");
        for k in ["median_abs", "p90_abs", "mean"] {
            let (u, v) = (x[k].as_f64().unwrap(), y[k].as_f64().unwrap());
            assert!((u - v).abs() <= 0.1, "{what} {k}: checker {u}, bridge {v}");
        }
    };
    let buckets = |r: &serde_json::Value, key: &str| r[key].as_array().unwrap().clone();
    let (cl, bl) = (
        buckets(c, "error_by_lookahead"),
        buckets(b, "error_by_lookahead"),
    );
    assert_eq!(cl.len(), 3);
    for (x, y) in cl.iter().zip(&bl) {
        assert_eq!(x[0], y[0]);
        agree(x[0].as_str().unwrap(), &x[1], &y[1]);
    }
    assert!(cl[1][1]["count"].as_u64().unwrap() > 1000, "{cl:?}");
    let (cs, bs) = (buckets(c, "error_by_start"), buckets(b, "error_by_start"));
    let names: Vec<&str> = cs.iter().map(|r| r[0].as_str().unwrap()).collect();
    assert_eq!(names, ["0-2min", "2-4min"]);
    assert_eq!(cs.len(), bs.len());
    for (x, y) in cs.iter().zip(&bs) {
        assert_eq!(x[0], y[0]);
        for (u, v) in x[1]
            .as_array()
            .unwrap()
            .iter()
            .zip(y[1].as_array().unwrap())
        {
            agree(&format!("{} {}", x[0], u[0]), &u[1], &v[1]);
        }
    }
    // Without the FCD, it says what to run.
    std::fs::remove_file(out.join("sumo").join("fcd.xml")).unwrap();
    let check = crate::support::dreamr(None)
        .arg("eta-check")
        .arg(&out)
        .output()
        .expect("run dreamr eta-check");
    let stderr = String::from_utf8_lossy(&check.stderr);
    assert!(
        !check.status.success() && stderr.contains("--sumo-outputs"),
        "{stderr}"
    );
}

/// The ETA prior is made once per network and demand, and a run's results do not depend on
/// whether it made the prior or read it (nor on a damaged file, which is made again).
#[test]
fn the_eta_prior_is_made_once_and_runs_do_not_depend_on_which_came_first() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let cache = tempfile::tempdir().unwrap();
    let priors = cache.path().join("eta-priors");
    // The project's built networks, shared (their builds take turns under their own locks);
    // the priors of this cache alone.
    let networks = dreamr_networks::cache::project_cache_dir().join("networks");
    std::fs::create_dir_all(&networks).unwrap();
    std::os::unix::fs::symlink(&networks, cache.path().join("networks")).unwrap();
    let run = |name: &str, extra: &[&str]| {
        let out = cache.path().join(name);
        let args = [
            &["--agent", "hover", "--seed", "4", "--minutes", "1"][..],
            extra,
        ]
        .concat();
        let done = dreamr_run(&sumo, &out, &args)
            .env("DREAMR_CACHE_DIR", cache.path())
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&done.stderr);
        assert!(done.status.success(), "dreamr run {args:?}: {stderr}");
        let m = json_file(&out.join("metrics.json"));
        (
            m["eta"].to_string(),
            std::fs::read(out.join("trace.json")).unwrap(),
        )
    };
    let files = || -> Vec<std::path::PathBuf> {
        let mut f: Vec<_> = std::fs::read_dir(&priors)
            .map(|d| d.flatten().map(|e| e.path()).collect())
            .unwrap_or_default();
        f.sort();
        f
    };
    let first = run("a", &[]);
    let made = files();
    assert_eq!(made.len(), 1, "one prior file: {made:?}");
    let bytes = std::fs::read(&made[0]).unwrap();
    assert_eq!(
        run("b", &[]),
        first,
        "a run that reads the prior differs from one that made it"
    );
    // Damaged (cut short): made again, to the same bytes, and the run is the same.
    std::fs::write(&made[0], &bytes[..bytes.len() / 2]).unwrap();
    assert_eq!(run("c", &[]), first);
    assert_eq!(files(), made);
    assert!(
        std::fs::read(&made[0]).unwrap() == bytes,
        "the prior was made again differently"
    );
    // Without it the ETAs start from free flow: another report.
    assert_ne!(run("d", &["--no-eta-prior"]).0, first.0);
}
