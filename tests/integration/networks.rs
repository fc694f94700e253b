//! The networks against the real SUMO: every recipe builds and simulates 600 s of its demand, the
//! same seed gives the same bytes, `--download` works against a local Overpass stand-in, and bad
//! inputs are one clear error and a non-zero exit of the `dreamr` binary.

use std::io::{Read as _, Write as _};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use dreamr_networks::sumo::Sumo;
use dreamr_networks::{BuildOptions, BuiltNetwork, Recipe};

/// The shared OSM data this environment provides (see `../shared/data/osm/README.txt`).
fn shared_data_dir() -> PathBuf {
    dreamr_networks::paths::data_dir(None)
}

fn build(sumo: &Sumo, recipe: &Recipe, cache: &Path) -> BuiltNetwork {
    let opts = BuildOptions {
        cache_dir: Some(cache.to_path_buf()),
        ..BuildOptions::default()
    };
    dreamr_networks::build(sumo, recipe, &opts, &mut |_| {})
        .unwrap_or_else(|e| panic!("building {}: {e}", recipe.name))
}

/// What a short headless run of a built network showed.
#[derive(Debug)]
struct Run {
    inserted: usize,
    max_running: usize,
    running_at_end: usize,
    teleports: usize,
}

/// Runs `sumo` on the network's `.sumocfg` up to `end` seconds; panics with SUMO's log on error.
fn simulate(sumo: &Sumo, net: &BuiltNetwork, end: u32) -> Run {
    let out_dir = tempfile::tempdir().expect("tempdir");
    let stats = out_dir.path().join("stats.xml");
    let summary = out_dir.path().join("summary.xml");
    let out = sumo
        .command("sumo")
        .arg("--configuration-file")
        .arg(&net.sumocfg)
        .args(["--end", &end.to_string(), "--no-step-log"])
        .arg("--statistic-output")
        .arg(&stats)
        .arg("--summary-output")
        .arg(&summary)
        .output()
        .expect("run sumo");
    let stderr = String::from_utf8_lossy(&out.stderr);
    let errors: Vec<&str> = stderr.lines().filter(|l| l.starts_with("Error")).collect();
    assert!(
        out.status.success() && errors.is_empty(),
        "sumo on {} failed: {errors:?}\n{stderr}",
        net.sumocfg.display()
    );
    let stats = std::fs::read_to_string(&stats).expect("statistic output");
    let summary = std::fs::read_to_string(&summary).expect("summary output");
    let running = attr_values(&summary, "step", "running");
    Run {
        inserted: attr_values(&stats, "vehicles", "inserted")[0],
        max_running: running.iter().copied().max().unwrap_or(0),
        running_at_end: running.last().copied().unwrap_or(0),
        teleports: attr_values(&stats, "teleports", "total")[0],
    }
}

/// The integer values of `attr` on every `<tag ...>` of a SUMO output file (test helper: SUMO's
/// own output, one element per line).
fn attr_values(xml: &str, tag: &str, attr: &str) -> Vec<usize> {
    let open = format!("<{tag} ");
    let key = format!(" {attr}=\"");
    let values: Vec<usize> = xml
        .lines()
        .filter(|l| l.trim_start().starts_with(&open))
        .filter_map(|l| {
            let rest = &l[l.find(&key)? + key.len()..];
            rest[..rest.find('"')?].parse().ok()
        })
        .collect();
    assert!(!values.is_empty(), "no <{tag} {attr}=...> in SUMO output");
    values
}

/// Builds a built-in network, simulates 600 s and checks it is busy: hundreds of cars at once.
fn builds_and_simulates(name: &str) -> Option<(BuiltNetwork, Run)> {
    if !crate::support::osm_data(name) {
        return None;
    }
    let sumo = crate::support::sumo()?;
    let recipe = Recipe::builtin(name).expect("built-in recipe");
    let cache = tempfile::tempdir().expect("tempdir");
    let net = build(&sumo, &recipe, cache.path());
    assert!(net.rebuilt);
    assert!(net.stats.vehicles > 1000, "{name}: {}", net.stats);
    let run = simulate(&sumo, &net, 600);
    eprintln!("{name}: {} | 600 s: {run:?}", net.stats);
    assert!(run.inserted > 250, "{name}: {run:?}");
    assert!(
        run.max_running >= 150,
        "{name}: not hundreds at once: {run:?}"
    );
    assert!(run.running_at_end >= 150, "{name}: {run:?}");
    assert!(
        run.teleports * 20 < run.inserted,
        "{name}: gridlock: {run:?}"
    );
    Some((net, run))
}

#[test]
fn grid_builds_and_simulates_600_s() {
    let Some((net, _)) = builds_and_simulates("grid") else {
        return;
    };
    let s = net.stats;
    assert_eq!((s.junctions, s.traffic_lights), (441, 441), "{s}");
    assert!(
        (s.width_m - 5000.0).abs() < 1.0 && (s.height_m - 5000.0).abs() < 1.0,
        "{s}"
    );
}

#[test]
fn sf_north_builds_and_simulates_600_s() {
    let Some((net, _)) = builds_and_simulates("sf-north") else {
        return;
    };
    let s = net.stats;
    assert!((1800..=2100).contains(&s.edges), "{s}");
    assert!(
        (4.6e3..5.2e3).contains(&s.width_m) && (4.5e3..5.1e3).contains(&s.height_m),
        "{s}"
    );
    assert!(s.traffic_lights > 200, "{s}");
}

#[test]
fn sf_fidi_builds_and_simulates_600_s() {
    let Some((net, _)) = builds_and_simulates("sf-fidi") else {
        return;
    };
    let s = net.stats;
    assert!((900..=1100).contains(&s.edges), "{s}");
    assert!(
        (1.8e3..2.4e3).contains(&s.width_m) && (2.0e3..2.6e3).contains(&s.height_m),
        "{s}"
    );
}

/// sf-city: at least 8,000 trips departing over 1.5 hours, the recipe's SUMO options in its
/// `.sumocfg`, and a first 600 s that flows. (Its peak of 2,000+ cars at once, late in the
/// 1.5 hours, is measured in networks/README.md rather than simulated here.)
#[test]
fn sf_city_builds_8000_trips_over_1_5_hours() {
    if !crate::support::osm_data("sf-city") {
        return;
    }
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let recipe = Recipe::builtin("sf-city").expect("built-in recipe");
    let cache = tempfile::tempdir().expect("tempdir");
    let net = build(&sumo, &recipe, cache.path());
    assert!(net.stats.vehicles >= 8000, "{}", net.stats);
    let routes = std::fs::read_to_string(&net.route_file).expect("route file");
    let departs: Vec<f64> = routes
        .lines()
        .filter(|l| l.trim_start().starts_with("<vehicle "))
        .filter_map(|l| {
            let rest = &l[l.find(" depart=\"")? + 9..];
            rest[..rest.find('"')?].parse().ok()
        })
        .collect();
    assert_eq!(departs.len(), net.stats.vehicles);
    let (first, last) = (departs[0], departs[departs.len() - 1]);
    assert!(
        first < 60.0 && (5300.0..5400.0).contains(&last),
        "{first} .. {last}"
    );
    let cfg = std::fs::read_to_string(&net.sumocfg).expect("sumocfg");
    for line in [
        "<end value=\"5400\"/>",
        "<ignore-junction-blocker value=\"15\"/>",
        "<time-to-teleport value=\"180\"/>",
    ] {
        assert!(cfg.contains(line), "{line} missing from:\n{cfg}");
    }
    let run = simulate(&sumo, &net, 600);
    eprintln!("sf-city: {} | 600 s: {run:?}", net.stats);
    assert!(run.inserted > 700 && run.max_running > 500, "{run:?}");
    assert!(run.teleports * 50 < run.inserted, "gridlock: {run:?}");
}

fn files(net: &BuiltNetwork) -> Vec<(String, Vec<u8>)> {
    let names = [&net.net_file, &net.route_file, &net.sumocfg];
    names
        .iter()
        .map(|p| {
            let name = p
                .file_name()
                .unwrap_or_default()
                .to_string_lossy()
                .into_owned();
            (name, std::fs::read(p).expect("read built file"))
        })
        .collect()
}

#[test]
fn same_seed_same_bytes_and_unchanged_recipe_is_not_rebuilt() {
    if !crate::support::osm_data("sf-fidi") {
        return;
    }
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let recipe = Recipe::builtin("sf-fidi").expect("recipe");
    let (a, b) = (
        tempfile::tempdir().expect("tmp"),
        tempfile::tempdir().expect("tmp"),
    );
    let first = build(&sumo, &recipe, a.path());
    let first_files = files(&first);
    let second = build(&sumo, &recipe, b.path());
    assert_eq!(first.key, second.key);
    for ((name, x), (_, y)) in first_files.iter().zip(files(&second).iter()) {
        assert!(
            x == y,
            "{name} differs between two builds with the same seed"
        );
        let text = String::from_utf8_lossy(x);
        assert!(
            !text.contains(&*a.path().to_string_lossy()),
            "{name} holds its build path"
        );
    }
    let again = build(&sumo, &recipe, a.path());
    assert!(!again.rebuilt, "an unchanged recipe was rebuilt");

    let mut reseeded = recipe.clone();
    reseeded.seed += 1;
    let other = build(&sumo, &reseeded, a.path());
    assert!(other.rebuilt && other.key != first.key);
    // Compare past the header comment, which holds the (different) build key anyway.
    let body = |xml: &[u8]| {
        let text = String::from_utf8_lossy(xml).into_owned();
        text.split_once("-->")
            .map(|(_, b)| b.to_string())
            .unwrap_or(text)
    };
    let routes = std::fs::read(&other.route_file).expect("routes");
    assert!(
        body(&routes) != body(&first_files[1].1),
        "another seed gave the same routes"
    );
}

fn dreamr(cache: &Path) -> Command {
    let mut c = crate::support::dreamr(None);
    c.env("DREAMR_CACHE_DIR", cache)
        .env_remove("DREAMR_OSM_DIR");
    c
}

/// `dreamr` with the tested SUMO's home set, so it finds the same SUMO.
fn dreamr_with(sumo: &Sumo, cache: &Path) -> Command {
    let mut c = dreamr(cache);
    c.env("SUMO_HOME", &sumo.home);
    c
}

/// Asserts a failed run: non-zero exit, no panic, one `error:` line containing every needle.
fn assert_clear_failure(out: &Output, needles: &[&str]) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "expected failure, stderr: {stderr}");
    assert!(!stderr.contains("panicked"), "panic: {stderr}");
    assert!(stderr.contains("error:"), "no error line: {stderr}");
    for n in needles {
        assert!(stderr.contains(n), "{n:?} missing from: {stderr}");
    }
}

#[test]
fn unknown_network_name_lists_the_known_ones() {
    let cache = tempfile::tempdir().expect("tmp");
    let out = dreamr(cache.path())
        .args(["networks", "build", "atlantis"])
        .output()
        .expect("run dreamr");
    assert_clear_failure(
        &out,
        &[
            "unknown network \"atlantis\"",
            "grid, sf-north, sf-fidi, sf-city",
        ],
    );
}

#[test]
fn malformed_recipe_names_the_file_and_the_problem() {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("broken.toml");
    let text = Recipe::builtin("grid").expect("grid").canonical();
    std::fs::write(&path, text.replace("period =", "perod =")).expect("write");
    let out = dreamr(dir.path())
        .args(["networks", "build"])
        .arg(&path)
        .output()
        .expect("run dreamr");
    assert_clear_failure(
        &out,
        &["malformed recipe", &path.to_string_lossy(), "perod"],
    );
}

#[test]
fn missing_data_file_names_the_file_the_env_var_and_the_flag() {
    // Checked before SUMO is looked for, so this needs no SUMO.
    let empty = tempfile::tempdir().expect("tmp");
    let by_flag = dreamr(empty.path())
        .args(["networks", "build", "sf-north", "--data-dir"])
        .arg(empty.path())
        .output()
        .expect("run dreamr");
    let file = "sf_northeast_ncst_parking_2019.net.xml.gz";
    assert_clear_failure(&by_flag, &[file, "DREAMR_OSM_DIR", "--data-dir"]);
    let by_env = dreamr(empty.path())
        .args(["networks", "build", "sf-fidi"])
        .env("DREAMR_OSM_DIR", empty.path().join("nowhere"))
        .output()
        .expect("run dreamr");
    assert_clear_failure(
        &by_env,
        &["sf_fidi_northbeach_infocomsim_2026.osm.xml.gz", "nowhere"],
    );
    let no_bbox = dreamr(empty.path())
        .args(["networks", "build", "grid", "--download"])
        .output()
        .expect("run dreamr");
    assert_clear_failure(&no_bbox, &["no bbox to download"]);
}

#[test]
fn netconvert_failure_shows_its_own_error_lines() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let dir = tempfile::tempdir().expect("tmp");
    std::fs::write(dir.path().join("broken.net.xml"), "this is not a net\n").expect("write");
    let mut recipe = Recipe::builtin("sf-north").expect("recipe").canonical();
    recipe = recipe.replace(
        "sf_northeast_ncst_parking_2019.net.xml.gz",
        "broken.net.xml",
    );
    let path = dir.path().join("broken-net.toml");
    std::fs::write(
        &path,
        recipe.replace("name = \"sf-north\"", "name = \"broken\""),
    )
    .expect("write");
    let out = dreamr_with(&sumo, dir.path())
        .args(["networks", "build"])
        .arg(&path)
        .arg("--data-dir")
        .arg(dir.path())
        .output()
        .expect("run dreamr");
    assert_clear_failure(
        &out,
        &[
            "netconvert exited with status",
            "Error: invalid document structure",
            "network.log",
        ],
    );
}

/// A tiny OSM extract written by hand: two residential streets crossing.
const TINY_OSM: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<osm version="0.6" generator="dreamr test">
  <node id="1" lat="37.7900" lon="-122.4010"/>
  <node id="2" lat="37.7900" lon="-122.3990"/>
  <node id="3" lat="37.7900" lon="-122.3970"/>
  <node id="4" lat="37.7890" lon="-122.3990"/>
  <node id="5" lat="37.7910" lon="-122.3990"/>
  <way id="10">
    <nd ref="1"/>
    <nd ref="2"/>
    <nd ref="3"/>
    <tag k="highway" v="residential"/>
  </way>
  <way id="11">
    <nd ref="4"/>
    <nd ref="2"/>
    <nd ref="5"/>
    <tag k="highway" v="residential"/>
  </way>
</osm>
"#;

#[test]
fn truncated_osm_file_ends_stderr_with_the_file_and_the_problem() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let dir = tempfile::tempdir().expect("tmp");
    let osm = dir.path().join("cut.osm");
    // Cut inside the second way: the XML ends before its elements close.
    let cut = TINY_OSM
        .find("<nd ref=\"2\"/>\n    <nd ref=\"5\"")
        .expect("cut point");
    std::fs::write(&osm, &TINY_OSM[..cut]).expect("write");
    let recipe = format!(
        "name = \"cut\"\ndescription = \"truncated OSM\"\nseed = 1\n\n[source]\nkind = \"osm\"\nfile = {:?}\noptions = []\n\n[demand]\nbegin = 0\nend = 60\nperiod = [5.0]\nvehicle_class = \"passenger\"\n\n[simulation]\nbegin = 0\nend = 60\nstep_length = 1\n",
        osm.display().to_string()
    );
    let path = dir.path().join("cut.toml");
    std::fs::write(&path, recipe).expect("write");
    let out = dreamr_with(&sumo, dir.path())
        .args(["networks", "build"])
        .arg(&path)
        .output()
        .expect("run dreamr");
    assert_clear_failure(
        &out,
        &[
            "netconvert exited with status",
            "Error: input ended before all started tags were ended",
            "At line/column",
        ],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    let last = stderr.lines().last().unwrap_or_default();
    let expected = format!(
        "fix: {} ends at line 17, column 5 before its XML does (input ended before all started tags were ended; last tag started is 'way'): the file is cut short; replace it with a complete copy",
        osm.display()
    );
    assert!(
        last.starts_with(&expected),
        "last line {last:?}, stderr:\n{stderr}"
    );
    // SUMO's own lines come above the fix.
    let sumo_line = stderr
        .find("Error: input ended before all started tags")
        .expect("SUMO's line");
    assert!(sumo_line < stderr.rfind("fix: ").expect("fix"), "{stderr}");
}

#[test]
fn cli_build_shows_stages_then_up_to_date_then_force_rebuilds() {
    if !crate::support::osm_data("sf-fidi") {
        return;
    }
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let cache = tempfile::tempdir().expect("tmp");
    let run = |extra: &[&str]| {
        let out = dreamr_with(&sumo, cache.path())
            .args(["networks", "build", "sf-fidi"])
            .args(extra)
            .env("DREAMR_OSM_DIR", shared_data_dir())
            .output()
            .expect("run dreamr");
        let (so, se) = (
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr),
        );
        assert!(out.status.success(), "stdout: {so}\nstderr: {se}");
        (so.into_owned(), se.into_owned())
    };
    let (stdout, stderr) = run(&[]);
    for stage in [
        "[1/4] network (netconvert)",
        "trips (randomTrips.py)",
        "routing (duarouter)",
    ] {
        assert!(stderr.contains(stage), "no {stage:?} in: {stderr}");
    }
    assert!(
        stdout.contains("sf-fidi built") && stdout.contains("ODbL"),
        "{stdout}"
    );
    let (stdout, stderr) = run(&[]);
    assert!(
        stderr.contains("up to date") && !stderr.contains("netconvert"),
        "{stderr}"
    );
    assert!(stdout.contains("sf-fidi up to date"), "{stdout}");
    let (stdout, _) = run(&["--force"]);
    assert!(stdout.contains("sf-fidi built"), "{stdout}");
    let cfg = cache.path().join("networks/sf-fidi/sf-fidi.sumocfg");
    assert!(cfg.is_file(), "no {}", cfg.display());
}

/// A one-shot stand-in for an Overpass server on 127.0.0.1: answers POSTs with `body` (gzip
/// encoded, as Overpass does), reports each request body, and stops by itself after `deadline`.
fn overpass_stub(body: Vec<u8>, deadline: Duration) -> (String, mpsc::Receiver<String>) {
    let listener = TcpListener::bind("127.0.0.1:0").expect("bind");
    let url = format!(
        "http://{}/api/interpreter",
        listener.local_addr().expect("addr")
    );
    listener.set_nonblocking(true).expect("nonblocking");
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let start = Instant::now();
        while start.elapsed() < deadline {
            match listener.accept() {
                Ok((stream, _)) => {
                    if let Some(query) = answer(stream, &body) {
                        let _ = tx.send(query);
                    }
                }
                Err(_) => std::thread::sleep(Duration::from_millis(20)),
            }
        }
    });
    (url, rx)
}

/// Reads one HTTP request (headers, then Content-Length bytes) and answers it; returns its body.
fn answer(mut stream: TcpStream, body: &[u8]) -> Option<String> {
    stream.set_nonblocking(false).ok()?;
    stream
        .set_read_timeout(Some(Duration::from_secs(10)))
        .ok()?;
    let mut req = Vec::new();
    let mut buf = [0u8; 8192];
    let header_end = loop {
        let n = stream.read(&mut buf).ok()?;
        if n == 0 {
            return None;
        }
        req.extend_from_slice(&buf[..n]);
        if let Some(i) = req.windows(4).position(|w| w == b"\r\n\r\n") {
            break i + 4;
        }
    };
    let head = String::from_utf8_lossy(&req[..header_end]).to_lowercase();
    let len: usize = head
        .lines()
        .find_map(|l| l.strip_prefix("content-length:"))
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(0);
    while req.len() < header_end + len {
        let n = stream.read(&mut buf).ok()?;
        if n == 0 {
            break;
        }
        req.extend_from_slice(&buf[..n]);
    }
    let head = format!(
        "HTTP/1.1 200 OK\r\nContent-Type: application/osm3s+xml\r\nContent-Encoding: gzip\r\nContent-Length: {}\r\nConnection: close\r\n\r\n",
        body.len()
    );
    stream.write_all(head.as_bytes()).ok()?;
    stream.write_all(body).ok()?;
    Some(String::from_utf8_lossy(&req[header_end..]).into_owned())
}

#[test]
fn download_fetches_the_bbox_from_the_given_overpass_server() {
    // The stand-in server answers with the real data of the bbox.
    if !crate::support::osm_data("sf-fidi") {
        return;
    }
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let osm = shared_data_dir().join("sf_fidi_northbeach_infocomsim_2026.osm.xml.gz");
    let body = std::fs::read(&osm).unwrap_or_else(|e| panic!("{}: {e}", osm.display()));
    let (url, queries) = overpass_stub(body, Duration::from_secs(120));
    let cache = tempfile::tempdir().expect("tmp");
    let out = dreamr_with(&sumo, cache.path())
        .args([
            "networks",
            "build",
            "sf-fidi",
            "--download",
            "--overpass-url",
            &url,
        ])
        // The local data must not be needed: point the data directory at nothing.
        .env("DREAMR_OSM_DIR", cache.path().join("no-data-here"))
        .output()
        .expect("run dreamr");
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "stdout: {stdout}\nstderr: {stderr}");
    assert!(stderr.contains("[1/5] download (osmGet.py)"), "{stderr}");
    let query = queries
        .recv_timeout(Duration::from_secs(5))
        .expect("osmGet.py asked the stub");
    let bbox = Recipe::builtin("sf-fidi")
        .expect("recipe")
        .bbox()
        .expect("bbox");
    let expected = format!(
        "<bbox-query n=\"{}\" s=\"{}\" w=\"{}\" e=\"{}\"/>",
        bbox.north, bbox.south, bbox.west, bbox.east
    );
    assert!(
        query.contains(&expected),
        "query without {expected}: {query}"
    );
    let net = cache.path().join("networks/sf-fidi/sf-fidi.net.xml");
    let routes = cache.path().join("networks/sf-fidi/sf-fidi.rou.xml");
    let stats = dreamr_networks::stats::read(&net, &routes).expect("built files");
    assert!((900..=1100).contains(&stats.edges), "{stats}");
}
