//! `dreamr sweep` as users and clusters run it, each run a separate process: shards run at
//! once into one directory and into their own, merged to the bytes of an unsharded run;
//! a sweep killed (SIGKILL, SIGTERM) at random points and rerun until done, giving the report
//! of an uninterrupted one; a resume with other options refused; episode files against the
//! generator; and a co-simulation sweep on a SUMO network, sharded and merged.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// A `dreamr` command with no scheduler variables from the test's own environment.
fn dreamr(args: &[&str]) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_dreamr"));
    cmd.args(args);
    for var in [
        "SLURM_ARRAY_TASK_ID",
        "SLURM_ARRAY_TASK_COUNT",
        "SLURM_ARRAY_TASK_MIN",
        "SLURM_ARRAY_TASK_STEP",
        "JOB_COMPLETION_INDEX",
        "DREAMR_SHARD_COUNT",
    ] {
        cmd.env_remove(var);
    }
    cmd
}

fn ok(mut cmd: Command) -> Output {
    let out = cmd.output().expect("run dreamr");
    assert!(
        out.status.success(),
        "{cmd:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn sweep_run(out: &Path, args: &[&str]) -> Command {
    let mut cmd = dreamr(&["sweep", "run", "--out", out.to_str().unwrap()]);
    cmd.args(args);
    cmd
}

fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn lines(path: &Path) -> Vec<serde_json::Value> {
    String::from_utf8(read(path))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// A small synthetic sweep: two HHP betas, RHC and the direct flight at one alpha, small
/// episodes.
const SMALL: &[&str] = &[
    "--methods",
    "hhp,rhc,direct",
    "--betas",
    "0.35,0.75",
    "--alphas",
    "0.5",
    "--min-cars",
    "100",
    "--max-cars",
    "200",
];

/// The report files of `dirs` written into `out`.
fn report(dirs: &[&Path], out: &Path) -> Vec<(String, Vec<u8>)> {
    let mut cmd = dreamr(&["sweep", "report"]);
    cmd.args(dirs).arg("--out").arg(out);
    ok(cmd);
    [
        "summary.csv",
        "summary.json",
        "hops.csv",
        "tradeoff.svg",
        "hops.svg",
    ]
    .iter()
    .map(|f| (f.to_string(), read(&out.join(f))))
    .collect()
}

fn same_files(a: &Path, b: &Path, files: &[&str]) {
    for f in files {
        assert!(
            read(&a.join(f)) == read(&b.join(f)),
            "{f} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

#[test]
fn shards_as_processes_merge_to_the_bytes_of_an_unsharded_run() {
    let dir = tempfile::tempdir().unwrap();
    let d = |p: &str| dir.path().join(p);
    let args = [SMALL, &["--episodes", "5"]].concat();
    ok(sweep_run(&d("whole"), &[&args[..], &["-j", "2"]].concat()));
    // Three shards at once into one directory, one worker each.
    let children: Vec<Child> = (0..3)
        .map(|i| {
            let shard = format!("{i}/3");
            sweep_run(
                &d("shared"),
                &[&args[..], &["--shard", &shard, "-j", "1"]].concat(),
            )
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn a shard")
        })
        .collect();
    for c in children {
        let out = c.wait_with_output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    // Two shards in their own directories, the shard read from Slurm's variables.
    for i in 0..2 {
        let mut cmd = sweep_run(
            &d(&format!("own{i}")),
            &[&args[..], &["--shard", "auto"]].concat(),
        );
        cmd.env("SLURM_ARRAY_TASK_ID", i.to_string())
            .env("SLURM_ARRAY_TASK_COUNT", "2");
        let out = ok(cmd);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(&format!("shard {i}/2")), "{stderr}");
        let log = lines(&d(&format!("own{i}/log/shard-{i}-of-2.jsonl")));
        assert_eq!(log.len(), 10, "every other of the 20 tasks");
        assert!(
            !d(&format!("own{i}/results.jsonl")).exists(),
            "half a sweep"
        );
    }
    let mut m = dreamr(&["sweep", "merge"]);
    m.arg(d("shared")).arg("--out").arg(d("m1"));
    ok(m);
    let mut m = dreamr(&["sweep", "merge"]);
    m.arg(d("own0")).arg(d("own1")).arg("--out").arg(d("m2"));
    ok(m);
    let files = ["results.jsonl", "sweep.json"];
    same_files(&d("whole"), &d("m1"), &files);
    same_files(&d("whole"), &d("m2"), &files);
    // The last shard to finish in the shared directory wrote the results there too.
    same_files(&d("whole"), &d("shared"), &files);
    let rows = lines(&d("whole/results.jsonl"));
    assert_eq!(rows.len(), 20);
    let order: Vec<(String, u64)> = rows
        .iter()
        .map(|r| {
            (
                r["method"].to_string() + &r["beta"].to_string(),
                r["episode"].as_u64().unwrap(),
            )
        })
        .collect();
    let mut sorted = order.clone();
    sorted.sort_by(|a, b| {
        let rank = |s: &str| {
            let order = ["\"hhp\"", "\"rhc\"", "\"direct\""];
            order.iter().position(|m| s.starts_with(m))
        };
        (rank(&a.0), &a.0, a.1).cmp(&(rank(&b.0), &b.0, b.1))
    });
    assert_eq!(
        order, sorted,
        "canonical order: method, beta, alpha, episode"
    );
    assert_eq!(
        report(&[&d("whole")], &d("r1")),
        report(&[&d("m2")], &d("r2")),
        "the reports differ"
    );
    // Two sweeps reported together: a panel each, on the same axes, rows for both labels.
    let mut r = dreamr(&["sweep", "report"]);
    r.arg(format!("one={}", d("whole").display()))
        .arg(format!("two={}", d("m1").display()))
        .arg("--out")
        .arg(d("r3"));
    ok(r);
    let svg = String::from_utf8(read(&d("r3/tradeoff.svg"))).unwrap();
    assert_eq!(svg.matches("class=\"panel\"").count(), 2);
    assert!(svg.contains(">one</text>") && svg.contains(">two</text>"));
    let csv = String::from_utf8(read(&d("r3/summary.csv"))).unwrap();
    assert_eq!(csv.lines().filter(|l| l.starts_with("one,")).count(), 4);
    assert_eq!(csv.lines().filter(|l| l.starts_with("two,")).count(), 4);
    // A merge of an incomplete set of shards is refused and says what is missing.
    let mut m = dreamr(&["sweep", "merge"]);
    m.arg(d("own1")).arg("--out").arg(d("m3"));
    let out = m.output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("holds 10 of the sweep's 20 results"),
        "{stderr}"
    );
}

/// A tiny deterministic generator for the kill times.
fn lcg(state: &mut u64) -> u64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    *state >> 33
}

fn send_signal(signal: &str, pid: u32) {
    crate::runs::send_signal(signal, &pid.to_string());
}

#[test]
fn a_sweep_killed_at_random_points_and_rerun_reports_as_one_run_uninterrupted() {
    let dir = tempfile::tempdir().unwrap();
    let d = |p: &str| dir.path().join(p);
    let args = [SMALL, &["--episodes", "20", "-j", "2"]].concat();
    let t0 = Instant::now();
    ok(sweep_run(&d("whole"), &args));
    let whole = t0.elapsed();
    let log = d("killed/log/shard-0-of-1.jsonl");
    let mut rng = 7u64;
    let (mut kills, mut terms, mut cut) = (0, 0, false);
    for round in 0..40 {
        let before = std::fs::metadata(&log).map_or(0, |m| m.len());
        let mut child = sweep_run(&d("killed"), &args)
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let term = round % 4 == 3;
        if term {
            // Once the sweep is under way (a result more in its log).
            let deadline = Instant::now() + whole * 4;
            while std::fs::metadata(&log).map_or(0, |m| m.len()) <= before
                && child.try_wait().unwrap().is_none()
                && Instant::now() < deadline
            {
                std::thread::sleep(Duration::from_millis(5));
            }
        } else {
            // Anywhere from start-up to a third of an uninterrupted run.
            let ms = lcg(&mut rng) % (whole.as_millis() as u64 / 3 + 1);
            std::thread::sleep(Duration::from_millis(ms));
        }
        if child.try_wait().unwrap().is_some() {
            let out = child.wait_with_output().unwrap();
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
            if d("killed/results.jsonl").exists() {
                break;
            }
            continue;
        }
        if term {
            // SIGTERM, as Slurm and Kubernetes send: the episodes in flight finish, exit 1.
            send_signal("-TERM", child.id());
            let out = child.wait_with_output().unwrap();
            let stderr = String::from_utf8_lossy(&out.stderr);
            if out.status.code() != Some(0) {
                assert_eq!(out.status.code(), Some(1), "{stderr}");
                assert!(
                    stderr.contains("run the same command again to resume"),
                    "{stderr}"
                );
                terms += 1;
            }
        } else {
            child.kill().unwrap();
            child.wait().unwrap();
            kills += 1;
        }
        // Once, a kill in the middle of a line: its last bytes never written.
        let after = std::fs::metadata(&log).map_or(0, |m| m.len());
        if !cut && after > before {
            let mut f = std::fs::OpenOptions::new().append(true).open(&log).unwrap();
            std::io::Write::write_all(&mut f, b"{\"method\":\"hhp\",\"beta\":0.3").unwrap();
            cut = true;
        }
    }
    let out = ok(sweep_run(&d("killed"), &args));
    assert!(kills >= 3 && terms >= 1, "{kills} kills, {terms} terms");
    assert!(cut, "no kill landed after a result was written");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("0 to run") || stderr.contains("sweep complete"),
        "{stderr}"
    );
    eprintln!("{kills} SIGKILLs, {terms} SIGTERMs that interrupted");
    same_files(&d("whole"), &d("killed"), &["results.jsonl", "sweep.json"]);
    assert_eq!(
        report(&[&d("whole")], &d("r1")),
        report(&[&d("killed")], &d("r2")),
        "the reports differ"
    );
}

#[test]
fn a_resume_with_other_options_is_refused_and_says_what_differs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s");
    let args = [SMALL, &["--episodes", "2"]].concat();
    ok(sweep_run(&out, &[&args[..], &["--prepare-only"]].concat()));
    assert!(out.join("sweep.json").is_file() && !out.join("log").exists());
    ok(sweep_run(&out, &args));
    let results = read(&out.join("results.jsonl"));
    let changed: Vec<&str> = args
        .iter()
        .map(|a| if *a == "0.5" { "0.25" } else { a })
        .chain(["--sim-seed", "16"])
        .collect();
    let run = sweep_run(&out, &changed).output().unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("alphas: [0.5] in the directory, [0.25] asked")
            && stderr.contains("sim_seed: 15 in the directory, 16 asked"),
        "{stderr}"
    );
    assert_eq!(read(&out.join("results.jsonl")), results, "nothing touched");
    // A sweep directory's report of an unfinished sweep needs --allow-partial.
    std::fs::remove_file(out.join("results.jsonl")).unwrap();
    let log = out.join("log/shard-0-of-1.jsonl");
    let text = String::from_utf8(read(&log)).unwrap();
    std::fs::write(&log, text.lines().next().unwrap().to_owned() + "\n").unwrap();
    let mut r = dreamr(&["sweep", "report"]);
    r.arg(&out).arg("--out").arg(dir.path().join("r"));
    let run = r.output().unwrap();
    assert_eq!(run.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&run.stderr).contains("--allow-partial"));
    r.arg("--allow-partial");
    ok(r);
}

/// Episode files written by `dreamr grid` are the generator's episodes of the same seeds, so a
/// sweep over them gives the generator sweep's results (up to the files' unit rounding); and a
/// task of the generator sweep replays alone with `dreamr simulate` and its line's seeds.
#[test]
fn a_sweep_over_episode_files_matches_the_generator_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let d = |p: &str| dir.path().join(p);
    let cars = ["--min-cars", "100", "--max-cars", "200"];
    let mut g = dreamr(&["grid", "--count", "11", "--prefix", "ep", "--out"]);
    g.arg(d("eps")).args(cars);
    ok(g);
    let common = ["--methods", "direct", "--alphas", "0.5"];
    let mut files = sweep_run(&d("files"), &common);
    files.arg("--episode-dir").arg(d("eps"));
    ok(files);
    ok(sweep_run(
        &d("gen"),
        &[&common[..], &cars, &["--episodes", "11"]].concat(),
    ));
    let (a, b) = (
        lines(&d("files/results.jsonl")),
        lines(&d("gen/results.jsonl")),
    );
    assert_eq!(a.len(), 11);
    for (i, (x, y)) in a.iter().zip(&b).enumerate() {
        let name = format!("ep-{}.json", i + 1);
        assert_eq!(
            x["episode_file"],
            name.as_str(),
            "natural order: ep-2 before ep-10"
        );
        assert_eq!(x["sim_seed"], y["sim_seed"]);
        assert_eq!(x["success"], y["success"], "{x} {y}");
        let (e, f) = (x["energy"].as_f64().unwrap(), y["energy"].as_f64().unwrap());
        assert!((e - f).abs() < 1e-6 * f, "episode {i}: {e} against {f}");
    }
    // One task replays on its own with `dreamr simulate` and the seeds of its line, to the bit.
    let task = &b[7];
    let sim = ok(dreamr(&[
        "simulate",
        "--seed",
        &task["episode_seed"].to_string(),
        "--sim-seed",
        &task["sim_seed"].to_string(),
        "--agent",
        "direct",
        "--alpha",
        "0.5",
        "--min-cars",
        "100",
        "--max-cars",
        "200",
    ]));
    let line: serde_json::Value = serde_json::from_slice(&sim.stdout).unwrap();
    for k in ["energy", "time", "steps", "success", "distance_flown"] {
        assert_eq!(line[k], task[k], "{k}");
    }
}

/// Co-simulations on the grid network: sharded across two processes (with their outputs
/// kept) and merged, the bytes of one run on two workers; the report reads them.
#[test]
fn a_network_sweep_runs_co_simulations_and_shards_to_the_same_bytes() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let d = |p: &str| dir.path().join(p);
    let args = [
        "--network",
        "grid",
        "--minutes",
        "8",
        "--episodes",
        "2",
        "--methods",
        "hhp,direct",
        "--betas",
        "0.75",
        "--alphas",
        "0.5",
    ];
    let with_sumo = |mut c: Command| {
        c.env("SUMO_HOME", &sumo.home);
        c
    };
    ok(with_sumo(sweep_run(
        &d("whole"),
        &[&args[..], &["-j", "2"]].concat(),
    )));
    let shards: Vec<Child> = (0..2)
        .map(|i| {
            let shard = format!("{i}/2");
            let extra = ["--shard", &shard, "-j", "1", "--keep-runs"];
            with_sumo(sweep_run(&d("shards"), &[&args[..], &extra].concat()))
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    for c in shards {
        let out = c.wait_with_output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    same_files(&d("whole"), &d("shards"), &["results.jsonl", "sweep.json"]);
    let rows = lines(&d("whole/results.jsonl"));
    assert_eq!(rows.len(), 4);
    for r in &rows {
        assert!(
            r["cosim"]["start"].is_array() && r["steps"].as_u64().unwrap() > 0,
            "{r}"
        );
    }
    // The same episode (seed) for both methods: the same start and goal.
    assert_eq!(rows[0]["cosim"]["goal"], rows[2]["cosim"]["goal"]);
    assert_ne!(rows[0]["cosim"]["goal"], rows[1]["cosim"]["goal"]);
    assert!(rows.iter().any(|r| r["success"] == true), "{rows:?}");
    let kept: Vec<PathBuf> = std::fs::read_dir(d("shards/runs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(kept.len(), 4, "{kept:?}");
    assert!(
        kept.iter()
            .all(|k| k.join("metrics.json").is_file() && k.join("trace.json.gz").is_file())
    );
    let files = report(&[&d("whole")], &d("report"));
    let summary: serde_json::Value = serde_json::from_slice(&files[1].1).unwrap();
    assert_eq!(summary["rows"].as_array().unwrap().len(), 2);
    assert_eq!(summary["sweeps"][0]["label"], "grid");
}

/// An episode file the planner cannot read fails its tasks with an error naming it; the
/// other episodes' results are kept (all of them with --keep-going) and the exit status is 1.
#[test]
fn a_bad_episode_file_fails_its_tasks_and_keeps_the_others() {
    let dir = tempfile::tempdir().unwrap();
    let d = |p: &str| dir.path().join(p);
    let mut g = dreamr(&[
        "grid",
        "--count",
        "3",
        "--prefix",
        "ep",
        "--min-cars",
        "100",
    ]);
    g.args(["--max-cars", "200", "--out"]).arg(d("eps"));
    ok(g);
    std::fs::write(d("eps/ep-2.json"), "not an episode").unwrap();
    let mut run = sweep_run(
        &d("s"),
        &["--methods", "direct", "--alphas", "0,0.5", "-j", "1"],
    );
    run.arg("--episode-dir").arg(d("eps")).arg("--keep-going");
    let out = run.output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("ep-2.json") && stderr.contains("episode 1"),
        "{stderr}"
    );
    let kept = lines(&d("s/log/shard-0-of-1.jsonl"));
    assert_eq!(kept.len(), 4, "both alphas of episodes 0 and 2: {kept:?}");
    assert!(kept.iter().all(|l| l["episode_file"] != "ep-2.json"));
    assert!(!d("s/results.jsonl").exists());
}

/// SUMO killed under a network sweep's episode: the sweep fails naming the episode and how to
/// retry; the rerun runs it again. A SIGTERM mid-episode ends the sweep after the episode's
/// epoch, nothing of it recorded; the rerun completes the sweep.
#[test]
fn a_network_sweep_survives_sumo_killed_and_a_sigterm() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s");
    let args = [
        "--network",
        "grid",
        "--episodes",
        "1",
        "--methods",
        "hhp",
        "--betas",
        "0.75",
        "--alphas",
        "0.5",
        "-j",
        "1",
        "--keep-runs",
    ];
    let trace = out.join("runs/hhp-0.75-alpha0.5-episode0/trace.json.gz");
    let spawn_until_traced = || {
        let _ = std::fs::remove_file(&trace);
        let mut cmd = sweep_run(&out, &args);
        cmd.env("SUMO_HOME", &sumo.home).stderr(Stdio::piped());
        let child = cmd.spawn().unwrap();
        let deadline = Instant::now() + Duration::from_secs(300);
        while std::fs::metadata(&trace).map_or(0, |m| m.len()) < 20_000 {
            assert!(Instant::now() < deadline, "no trace after 300 s");
            std::thread::sleep(Duration::from_millis(20));
        }
        child
    };
    let child = spawn_until_traced();
    let pid = crate::runs::sumo_child(child.id()).expect("the sweep runs sumo");
    send_signal("-9", pid.parse().unwrap());
    let done = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&done.stderr);
    assert_eq!(done.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("hhp beta 0.75, alpha 0.5, episode 0")
            && stderr.contains("sumo died")
            && stderr.contains("run the same command again"),
        "{stderr}"
    );
    let log = out.join("log/shard-0-of-1.jsonl");
    assert_eq!(
        std::fs::metadata(&log).unwrap().len(),
        0,
        "no result of a broken run"
    );
    let child = spawn_until_traced();
    send_signal("-TERM", child.id());
    let done = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&done.stderr);
    assert_eq!(done.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("interrupted"), "{stderr}");
    assert_eq!(
        std::fs::metadata(&log).unwrap().len(),
        0,
        "nothing of an interrupted episode"
    );
    let mut cmd = sweep_run(&out, &args);
    cmd.env("SUMO_HOME", &sumo.home);
    ok(cmd);
    assert_eq!(lines(&out.join("results.jsonl")).len(), 1);
}
