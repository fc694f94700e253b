//! Faults as a user or an operator meets them: a damaged cache heals itself, a signal during a
//! long stage ends it with a message, child tools die with dreamr, and SIGKILL at seeded
//! random points of `networks build`, `policies build` and `run` leaves a cache from which a
//! rerun succeeds with the outputs of a clean run (bounded: a few kills of each, on the small
//! grid and a small policy set, so the suite stays within a minute or two).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use dreamr_networks::sumo::Sumo;
use rand::{Rng as _, SeedableRng as _};

/// `dreamr` on the cache `cache` with the tested SUMO.
fn dreamr(sumo: &Sumo, cache: &Path) -> Command {
    let mut c = crate::support::dreamr(Some(sumo));
    c.env("DREAMR_CACHE_DIR", cache);
    c
}

fn output(mut cmd: Command) -> (bool, String, String) {
    let out = cmd.output().expect("run dreamr");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The processes whose command line mentions `needle` (a test's own temporary directory).
fn processes_mentioning(needle: &str) -> Vec<String> {
    let mut found = Vec::new();
    for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if !name.bytes().all(|b| b.is_ascii_digit()) {
            continue;
        }
        let cmdline = std::fs::read(e.path().join("cmdline")).unwrap_or_default();
        let stat = std::fs::read_to_string(e.path().join("stat")).unwrap_or_default();
        let zombie = stat
            .rsplit(')')
            .next()
            .unwrap_or("")
            .trim_start()
            .starts_with('Z');
        let text = String::from_utf8_lossy(&cmdline).replace('\0', " ");
        if !zombie && text.contains(needle) {
            found.push(format!("{name}: {text}"));
        }
    }
    found
}

/// Asserts that no process works on `dir` any more (waiting up to 5 s for the kernel).
fn assert_no_process_left(dir: &Path) {
    let needle = dir.to_string_lossy().into_owned();
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let left = processes_mentioning(&needle);
        if left.is_empty() {
            return;
        }
        assert!(Instant::now() < deadline, "left running: {left:#?}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Starts `cmd`, waits `after`, sends `signal` and returns the exit status and stderr.
fn signal_after(mut cmd: Command, after: Duration, signal: &str) -> (Option<i32>, String) {
    let child = cmd
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn dreamr");
    std::thread::sleep(after);
    let _ = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status();
    let out = child.wait_with_output().expect("wait");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn grid_files(cache: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let dir = cache.join("networks/grid");
    ["grid.net.xml", "grid.rou.xml", "grid.sumocfg"]
        .iter()
        .map(|f| {
            let p = dir.join(f);
            let bytes = std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            (p, bytes)
        })
        .collect()
}

#[test]
fn a_damaged_network_cache_is_built_again_with_a_warning() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let cache = tempfile::tempdir().expect("tmp");
    let build = || {
        let mut c = dreamr(&sumo, cache.path());
        c.args(["networks", "build", "grid"]);
        output(c)
    };
    let (ok, _, stderr) = build();
    assert!(ok, "{stderr}");
    let clean = grid_files(cache.path());
    // Truncated: never "up to date"; built again, with the reason.
    let net = &clean[0].0;
    std::fs::write(net, &clean[0].1[..clean[0].1.len() / 2]).expect("truncate");
    let (ok, stdout, stderr) = build();
    assert!(ok, "{stderr}");
    assert!(
        stderr.contains("damaged") && stderr.contains("grid.net.xml has"),
        "{stderr}"
    );
    assert!(
        stdout.contains("grid built") && !stdout.contains("up to date"),
        "{stdout}"
    );
    assert_eq!(
        grid_files(cache.path()),
        clean,
        "the rebuild differs from the clean build"
    );
    // Edited in place (same size) and then `dreamr run`: healed before the run, which succeeds.
    let mut bytes = clean[1].1.clone();
    let at = bytes.len() / 2;
    bytes[at] ^= 1;
    std::fs::write(&clean[1].0, &bytes).expect("flip");
    let mut c = dreamr(&sumo, cache.path());
    c.args(["run", "--agent", "rhc", "--minutes", "0.5", "--out"])
        .arg(cache.path().join("out"));
    let (ok, _, stderr) = output(c);
    assert!(ok, "{stderr}");
    assert!(stderr.contains("checksum mismatch"), "{stderr}");
    assert_eq!(grid_files(cache.path()), clean);
}

/// Small policy sets: a solve takes well under a second.
const SMALL_PARAMS: &str = "xy_points = 7\nvel_points = 5\nmc_samples = 20\nbetas = [0.75]\n";

fn policies_build(params: &Path, dir: &Path) -> Command {
    let mut c = crate::support::dreamr(None);
    c.args([
        "policies", "build", "--alpha", "0.5", "--beta", "0.75", "--params",
    ])
    .arg(params)
    .arg("--cache-dir")
    .arg(dir);
    c
}

fn policy_files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .expect("policy dir")
        .flatten()
        .map(|e| {
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).expect("read"),
            )
        })
        .collect();
    files.sort();
    files
}

#[test]
fn policies_build_checks_what_it_calls_cached_and_cleans_up_after_a_kill() {
    let dir = tempfile::tempdir().expect("tmp");
    let params = dir.path().join("small.toml");
    std::fs::write(&params, SMALL_PARAMS).expect("params");
    let cache = dir.path().join("policies");
    let (ok, stdout, stderr) = output(policies_build(&params, &cache));
    assert!(ok && stdout.contains("solved"), "{stdout}{stderr}");
    let clean = policy_files(&cache);
    assert_eq!(clean.len(), 1, "{clean:?}");
    let file = cache.join(&clean[0].0);
    // An empty file and a truncated one are solved again, never reported as cached.
    for bytes in [&[][..], &clean[0].1[..clean[0].1.len() - 9]] {
        std::fs::write(&file, bytes).expect("damage");
        let (ok, stdout, stderr) = output(policies_build(&params, &cache));
        assert!(ok, "{stderr}");
        assert!(
            stdout.contains(": solved") && !stdout.contains("cached"),
            "{stdout}"
        );
        assert!(stderr.contains("solving it again"), "{stderr}");
        assert_eq!(policy_files(&cache), clean);
    }
    // A temporary left by a killed save (its PID gone) is removed on the next run.
    let leftover = cache.join(format!(
        "{}.tmp{}",
        clean[0].0.trim_end_matches(".dpol"),
        u32::MAX - 7
    ));
    std::fs::write(&leftover, b"partial").expect("leftover");
    let (ok, stdout, _) = output(policies_build(&params, &cache));
    assert!(ok && stdout.contains("cached"), "{stdout}");
    assert!(!leftover.exists());
    assert_eq!(policy_files(&cache), clean);
}

#[test]
fn sigterm_during_a_long_stage_ends_it_with_a_message_and_exit_1() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let dir = tempfile::tempdir().expect("tmp");
    // The policy solve (full size: seconds).
    let (code, stderr) = signal_after(
        policies_build(Path::new("/dev/null"), &dir.path().join("policies")),
        Duration::from_millis(1500),
        "-TERM",
    );
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("error: interrupted (Ctrl-C or SIGTERM) while solving the policies"),
        "{stderr}"
    );
    assert!(
        stderr
            .trim_end()
            .lines()
            .last()
            .unwrap_or("")
            .starts_with("fix: "),
        "{stderr}"
    );
    // The network build: its tools die with it.
    let cache = dir.path().join("cache");
    let mut c = dreamr(&sumo, &cache);
    c.args(["networks", "build", "grid"]);
    let (code, stderr) = signal_after(c, Duration::from_millis(2500), "-TERM");
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("while building the network"), "{stderr}");
    assert_no_process_left(&cache);
}

/// SIGKILL at `kills` seeded random points within `span` of `cmd`'s run, each followed by
/// the check that no child is left; then the command must succeed.
fn kill_at_random_points(
    make: &dyn Fn() -> Command,
    span: Duration,
    kills: usize,
    seed: u64,
    dir: &Path,
) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    for _ in 0..kills {
        let at = span.mul_f64(rng.random_range(0.05..0.95));
        let (code, stderr) = signal_after(make(), at, "-KILL");
        // Killed, or done before the kill came: never a panic.
        assert!(code.is_none() || code == Some(0), "{code:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert_no_process_left(dir);
    }
    let (ok, _, stderr) = output(make());
    assert!(ok, "the rerun after the kills failed: {stderr}");
}

#[test]
fn sigkill_at_random_points_of_networks_build_then_a_rerun_gives_a_clean_builds_files() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    let clean = tempfile::tempdir().expect("tmp");
    let started = Instant::now();
    let mut c = dreamr(&sumo, clean.path());
    c.args(["networks", "build", "grid"]);
    let (ok, _, stderr) = output(c);
    assert!(ok, "{stderr}");
    let span = started.elapsed();
    let want = grid_files(clean.path());
    let killed = tempfile::tempdir().expect("tmp");
    let make = || {
        let mut c = dreamr(&sumo, killed.path());
        c.args(["networks", "build", "grid"]);
        c
    };
    kill_at_random_points(&make, span, 2, 16, killed.path());
    let got: Vec<Vec<u8>> = grid_files(killed.path()).into_iter().map(|f| f.1).collect();
    let want: Vec<Vec<u8>> = want.into_iter().map(|f| f.1).collect();
    assert!(
        got == want,
        "the rebuilt network differs from a clean build"
    );
}

#[test]
fn sigkill_at_random_points_of_policies_build_then_a_rerun_gives_a_clean_solves_file() {
    let dir = tempfile::tempdir().expect("tmp");
    let params = dir.path().join("small.toml");
    std::fs::write(&params, SMALL_PARAMS).expect("params");
    let clean = dir.path().join("clean");
    let started = Instant::now();
    let (ok, _, stderr) = output(policies_build(&params, &clean));
    assert!(ok, "{stderr}");
    let span = started.elapsed();
    let killed = dir.path().join("killed");
    kill_at_random_points(&|| policies_build(&params, &killed), span, 4, 17, &killed);
    assert_eq!(policy_files(&killed), policy_files(&clean));
}

#[test]
fn sigkill_at_random_points_of_run_then_a_rerun_gives_a_clean_runs_trace() {
    let Some(sumo) = crate::support::sumo() else {
        return;
    };
    // The project cache (its grid and policies, built once by the suite): a kill must leave it
    // usable for every other test too.
    let dir = tempfile::tempdir().expect("tmp");
    let run = |out: &Path| {
        let mut c = crate::support::dreamr(Some(&sumo));
        // --sumo-outputs puts the output directory on SUMO's command line, so a SUMO left
        // running would be found.
        c.args([
            "run",
            "--minutes",
            "2",
            "--seed",
            "3",
            "--sumo-outputs",
            "--out",
        ])
        .arg(out);
        c
    };
    let clean = dir.path().join("clean");
    let started = Instant::now();
    let (ok, _, stderr) = output(run(&clean));
    assert!(ok, "{stderr}");
    let span = started.elapsed();
    let killed = dir.path().join("killed");
    kill_at_random_points(&|| run(&killed), span, 3, 18, &killed);
    let read = |d: &Path| std::fs::read(d.join("trace.json")).expect("trace");
    assert!(
        read(&killed) == read(&clean),
        "the rerun's trace differs from a clean run's"
    );
}
