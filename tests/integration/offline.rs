//! `dreamr grid`, `dreamr simulate` and `dreamr tradeoff` as a user runs them (no SUMO): an
//! episode file written, an agent run on it, and the DreamrHHP solver log checked against both;
//! the trade-off preset's summary against its episodes.

use std::path::Path;

fn dreamr(args: &[&str]) -> std::process::Output {
    let out = crate::support::dreamr(None)
        .args(args)
        .output()
        .expect("run dreamr");
    assert!(
        out.status.success(),
        "dreamr {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Two numbers equal up to the rounding of a unit conversion (false if either is missing).
fn close(a: &serde_json::Value, b: &serde_json::Value) -> bool {
    match (a.as_f64(), b.as_f64()) {
        (Some(a), Some(b)) => (a - b).abs() <= 1e-12 * a.abs().max(1.0),
        _ => false,
    }
}

/// The solver log holds, for every step of the run, the episode file's epoch it reached (the
/// same cars, positions and ETAs) and the drone where the trace has it, with the run's outcome.
#[test]
fn simulate_writes_the_solver_log_of_the_episode_it_ran() {
    let dir = tempfile::tempdir().unwrap();
    let d = |p: &str| dir.path().join(p).to_str().unwrap().to_owned();
    let cars = ["--min-cars", "100", "--max-cars", "200"];
    dreamr(
        &[
            &["grid", "--out", &d("eps"), "--prefix", "small"][..],
            &cars,
        ]
        .concat(),
    );
    let (episode, log) = (d("eps/small-1.json"), d("logs"));
    let (metrics, trace) = (d("m.jsonl"), d("t.jsonl"));
    dreamr(&[
        "simulate",
        "--episode",
        &episode,
        "--solver-log",
        &log,
        "--out",
        &metrics,
        "--trace",
        &trace,
    ]);
    let input = json(Path::new(&episode));
    let output = json(&dir.path().join("logs/small-1-output.json"));
    let m: serde_json::Value =
        serde_json::from_str(std::fs::read_to_string(&metrics).unwrap().trim()).unwrap();
    let rows: Vec<serde_json::Value> = std::fs::read_to_string(&trace)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(output["success"], m["success"]);
    assert_eq!(output["goal_pos"], input["goal_pos"]);
    assert_eq!(output["num_epochs"].as_u64().unwrap() as usize, rows.len());
    // The seeded run rides, so the drone's car is checked too.
    assert!(m["hops_successful"].as_u64().unwrap() > 0, "{m}");
    for row in &rows {
        let k = row["epoch"].to_string();
        let (got, want) = (&output["epochs"][&k], &input["epochs"][&k]);
        assert!(close(&got["time"], &want["time"]), "epoch {k} time");
        let (gc, wc) = (
            got["car-info"].as_object().unwrap(),
            want["car-info"].as_object().unwrap(),
        );
        assert_eq!(gc.len(), wc.len(), "epoch {k}: cars");
        for (id, car) in wc {
            let g = &gc[id];
            assert!(close(&g["pos"][0], &car["pos"][0]), "epoch {k} car {id}");
            match car["route"].as_object() {
                None => assert!(g["route"].is_null(), "epoch {k} car {id}: finished"),
                Some(route) => {
                    for (wp, at) in route {
                        let gw = &g["route"][wp];
                        assert!(
                            close(&gw[0][1], &at[0][1]) && close(&gw[1], &at[1]),
                            "{k} {id} {wp}"
                        );
                    }
                    assert_eq!(g["route"].as_object().unwrap().len(), route.len());
                }
            }
        }
        // The trace is in metres, the log in DreamrHHP units (5 km).
        let drone = &got["drone-info"];
        let x = row["pos"][0].as_f64().unwrap() / 5000.0;
        assert!(
            (drone["pos"][0].as_f64().unwrap() - x).abs() < 1e-12,
            "epoch {k} drone"
        );
        let car = row["car"].as_str().unwrap_or("");
        assert_eq!(drone["on_car"], car, "epoch {k}");
    }
}

/// `dreamr tradeoff`, a preset of `sweep run` and `sweep report`, writes a row per method (HHP
/// per beta, RHC, direct) and alpha whose means are those of its results' lines, the two plots,
/// and the same bytes when run again; rerun into the same directory with other options it is
/// refused, as any sweep.
#[test]
fn tradeoff_summarises_its_episodes_and_is_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let args = |out: &Path, count: &str| {
        vec![
            "tradeoff".to_owned(),
            "--alphas".into(),
            "0.5".into(),
            "--betas".into(),
            "0.75".into(),
            "--count".into(),
            count.into(),
            "--min-cars".into(),
            "100".into(),
            "--max-cars".into(),
            "200".into(),
            "--out".into(),
            out.to_str().unwrap().into(),
        ]
    };
    let run = |out: &str| {
        let out = dir.path().join(out);
        let a = args(&out, "3");
        dreamr(&a.iter().map(String::as_str).collect::<Vec<_>>());
        out
    };
    let (a, b) = (run("a"), run("b"));
    for f in [
        "summary.csv",
        "summary.json",
        "results.jsonl",
        "sweep.json",
        "tradeoff.svg",
        "hops.svg",
    ] {
        let (x, y) = (
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
        );
        assert!(x == y, "{f} differs between two runs");
    }
    let csv = std::fs::read_to_string(a.join("summary.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 3, "{csv}");
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(a.join("results.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 9);
    for row in &rows {
        let mine: Vec<&serde_json::Value> = lines
            .iter()
            .filter(|l| l["method"] == row[col("method")] && l["success"] == true)
            .collect();
        assert_eq!(mine.len().to_string(), row[col("successes")], "{row:?}");
        let mean = mine
            .iter()
            .map(|l| l["energy"].as_f64().unwrap())
            .sum::<f64>()
            / mine.len() as f64;
        let got: f64 = row[col("energy_mean")].parse().unwrap();
        assert!((got - mean).abs() < 1e-9 * mean, "{row:?}: mean {mean}");
    }
    let svg = std::fs::read_to_string(a.join("tradeoff.svg")).unwrap();
    assert_eq!(
        svg.matches("class=\"series\"").count(),
        3,
        "HHP, RHC and direct flight"
    );
    assert!(svg.contains("HHP, β = 0.75") && svg.contains("RHC") && svg.contains("direct flight"));
    let again = crate::support::dreamr(None)
        .args(args(&a, "4"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&again.stderr);
    assert_eq!(again.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("episodes: 3 in the directory, 4 asked"),
        "{stderr}"
    );
}

/// `dreamr simulate --agent rhc` runs the RHC baseline: it rides on a seeded generated episode,
/// names itself in the metrics, writes the same bytes twice, and the old fidelity name gets an
/// error naming the new one.
#[test]
fn simulate_runs_the_rhc_baseline() {
    let dir = tempfile::tempdir().unwrap();
    let out = |f: &str| dir.path().join(f).to_str().unwrap().to_owned();
    let args = |m: &str| {
        [
            "simulate",
            "--agent",
            "rhc",
            "--count",
            "2",
            "--min-cars",
            "100",
            "--max-cars",
            "200",
            "--out",
        ]
        .iter()
        .map(|s| s.to_string())
        .chain([out(m)])
        .collect::<Vec<_>>()
    };
    let run = |m: &str| {
        let a = args(m);
        dreamr(&a.iter().map(String::as_str).collect::<Vec<_>>());
        std::fs::read_to_string(dir.path().join(m)).unwrap()
    };
    let (a, b) = (run("a.jsonl"), run("b.jsonl"));
    assert_eq!(a, b, "same seed, same bytes");
    let lines: Vec<serde_json::Value> = a
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    for m in &lines {
        assert_eq!(m["agent"], "rhc", "{m}");
        assert_eq!(m["success"], true, "{m}");
    }
    let params = dir.path().join("old.toml");
    std::fs::write(&params, "fidelity = \"reference\"\n").unwrap();
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_dreamr"))
        .args(["simulate", "--params"])
        .arg(&params)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("dreamrhhp-v0.2"), "{stderr}");
}
