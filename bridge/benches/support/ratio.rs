//! `ratio`: the co-simulation side by side with SUMO alone on the same configuration.
//!
//! `cargo bench -p dreamr-bridge --bench bridge -- ratio <network | scenario.sumocfg>
//! [minutes] [rounds] [dreamr binary]` (default 10 minutes, 3 rounds, `target/release/dreamr`).
//!
//! Three runs per round, in an order rotated from round to round:
//! - `dreamr run --network N --seed 1 --minutes M` (the HHP agent; its own process, its
//!   outputs in a temporary directory), which may end early when the drone reaches its goal;
//! - the feed alone (`SumoFeed`, no agent, in this process) over the same SUMO seconds;
//! - SUMO alone: `sumo -c <the .sumocfg> --begin B --end E --seed 1 --no-step-log
//!   --duration-log.disable`, B the scenario's begin and E the SUMO time the run ended at.
//!
//! Per run: the wall time (start to exit, start-up and outputs included), SUMO's CPU time and
//! the bridge's (the sum of the threads' `/proc/<pid>/task/*/schedstat`, so time spent
//! waiting for a core on a loaded machine is not in it; a child process is sampled every
//! 20 ms until it exits). The table gives medians and, per round, the ratios against the same
//! round's SUMO alone: speed (SUMO alone's wall time over the run's) and SUMO's CPU (the run's
//! over SUMO alone's).

use dreamr_bridge::net::read_net;
use dreamr_bridge::sumo_feed::{FeedConfig, SumoFeed};
use dreamr_networks::sumocfg::SumoConfig;
use dreamr_planner::feed::TransitFeed;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The warm-up `dreamr run` uses by default (s), and its epoch.
const WARMUP: f64 = 120.0;
const EPOCH: f64 = 5.0;
const SEED: &str = "1";

/// One run's figures.
#[derive(Debug, Clone, Copy, Default)]
struct Figures {
    wall: f64,
    sumo_cpu: f64,
    own_cpu: f64,
}

/// The descendants of `pid` whose command is `sumo`.
fn sumo_descendants(pid: u32, out: &mut Vec<u32>) {
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
        return;
    };
    for t in tasks.flatten() {
        let kids = std::fs::read_to_string(t.path().join("children")).unwrap_or_default();
        for k in kids
            .split_whitespace()
            .filter_map(|k| k.parse::<u32>().ok())
        {
            let comm = std::fs::read_to_string(format!("/proc/{k}/comm")).unwrap_or_default();
            if comm.trim() == "sumo" {
                out.push(k);
            }
            sumo_descendants(k, out);
        }
    }
}

/// Runs `cmd` to its end, sampling its CPU and that of its `sumo` descendants every 20 ms
/// (`sumo_is_child`: the child is SUMO itself). Fails when it exits unsuccessfully.
fn sampled(mut cmd: Command, sumo_is_child: bool) -> Result<Figures, String> {
    let t = Instant::now();
    let mut child = cmd
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("{cmd:?}: {e}"))?;
    let pid = child.id();
    let mut stderr = child.stderr.take();
    let drain = std::thread::spawn(move || {
        let mut s = String::new();
        if let Some(e) = stderr.as_mut() {
            let _ = std::io::Read::read_to_string(e, &mut s);
        }
        s
    });
    // Per SUMO pid its last sample (a SUMO that exits keeps its last one).
    let mut sumo: Vec<(u32, u64)> = Vec::new();
    let mut own = 0u64;
    let status = loop {
        if let Some(st) = child.try_wait().map_err(|e| e.to_string())? {
            break st;
        }
        let mut kids = Vec::new();
        if sumo_is_child {
            kids.push(pid);
        } else {
            own = own.max(crate::process_run_ns(pid));
            sumo_descendants(pid, &mut kids);
        }
        for k in kids {
            let ns = crate::process_run_ns(k);
            match sumo.iter_mut().find(|s| s.0 == k) {
                Some(s) => s.1 = s.1.max(ns),
                None => sumo.push((k, ns)),
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let wall = t.elapsed().as_secs_f64();
    let err = drain.join().unwrap_or_default();
    if !status.success() {
        let tail: Vec<&str> = err.lines().rev().take(5).collect();
        return Err(format!("{cmd:?} failed ({status}): {}", tail.join(" | ")));
    }
    Ok(Figures {
        wall,
        sumo_cpu: sumo.iter().map(|s| s.1).sum::<u64>() as f64 / 1e9,
        own_cpu: own as f64 / 1e9,
    })
}

/// What the runs share: the scenario, and how far SUMO runs.
struct Setup {
    sumo: dreamr_networks::sumo::Sumo,
    network: String,
    cfg: PathBuf,
    net: Arc<dreamr_bridge::net::Network>,
    begin: f64,
    minutes: f64,
    dreamr: PathBuf,
    out: tempfile::TempDir,
}

impl Setup {
    /// `dreamr run` on the network; the figures and the SUMO time it ended at.
    fn run(&self, round: usize) -> Result<(Figures, f64), String> {
        let out = self.out.path().join(format!("run-{round}"));
        let mut cmd = Command::new(&self.dreamr);
        cmd.args(["run", "--network", &self.network, "--seed", SEED])
            .args(["--minutes", &self.minutes.to_string()])
            .args(["--warmup", &WARMUP.to_string()])
            .arg("--out")
            .arg(&out);
        let f = sampled(cmd, false)?;
        let text = std::fs::read_to_string(out.join("metrics.json")).map_err(|e| e.to_string())?;
        let m: serde_json::Value = serde_json::from_str(&text).map_err(|e| e.to_string())?;
        let start = m["sumo"]["clock"]["start"].as_f64().ok_or("no clock")?;
        let epochs = m["timings"]["epochs"].as_f64().ok_or("no epochs")?;
        // Epoch 0 is at `start`; SUMO is not stepped after the last epoch.
        Ok((f, start + (epochs - 1.0).max(0.0) * EPOCH))
    }

    /// SUMO alone from the scenario's begin to `end`.
    fn alone(&self, end: f64) -> Result<Figures, String> {
        let mut cmd = Command::new(self.sumo.binary("sumo"));
        for (k, v) in self.sumo.env() {
            cmd.env(k, v);
        }
        cmd.arg("-c")
            .arg(&self.cfg)
            .args([
                "--begin",
                &self.begin.to_string(),
                "--end",
                &end.to_string(),
            ])
            .args(["--seed", SEED, "--no-step-log", "--duration-log.disable"]);
        sampled(cmd, true)
    }

    /// The feed, no agent, to SUMO time `end`.
    fn feed(&self, end: f64) -> Result<Figures, String> {
        let config = FeedConfig {
            warmup: WARMUP,
            horizon: end - self.begin - WARMUP,
            sumo_args: vec!["--seed".into(), SEED.into()],
            ..FeedConfig::default()
        };
        let me = std::process::id();
        let (t, own0) = (Instant::now(), crate::process_run_ns(me));
        let mut feed = SumoFeed::start(&self.sumo, &self.cfg, self.net.clone(), config)
            .map_err(|e| e.to_string())?;
        while feed.next_epoch().map_err(|e| e.to_string())?.is_some() {}
        let sumo = crate::process_run_ns(feed.sumo_pid());
        feed.close().map_err(|e| e.to_string())?;
        Ok(Figures {
            wall: t.elapsed().as_secs_f64(),
            sumo_cpu: sumo as f64 / 1e9,
            own_cpu: crate::process_run_ns(me).saturating_sub(own0) as f64 / 1e9,
        })
    }
}

/// The `ratio` benchmark (see the module doc).
pub fn ratio(network: &str, minutes: f64, rounds: usize, dreamr: Option<&Path>) {
    if let Err(e) = ratio_inner(network, minutes, rounds, dreamr) {
        eprintln!("ratio: {e}");
        std::process::exit(1);
    }
}

fn ratio_inner(
    network: &str,
    minutes: f64,
    rounds: usize,
    dreamr: Option<&Path>,
) -> Result<(), String> {
    let sumo = dreamr_networks::sumo::locate(&Default::default()).map_err(|e| e.to_string())?;
    let cfg = if network.ends_with(".sumocfg") {
        PathBuf::from(network)
    } else {
        let dir = dreamr_networks::cache::project_cache_dir()
            .join("networks")
            .join(network);
        dir.join(format!("{network}.sumocfg"))
    };
    if !cfg.is_file() {
        return Err(format!(
            "{} not found: build the network first (`dreamr networks build {network}`)",
            cfg.display()
        ));
    }
    let sc = SumoConfig::read(&cfg, &[]).map_err(|e| e.to_string())?;
    let net = Arc::new(read_net(&sc.net_file).map_err(|e| e.to_string())?);
    let dreamr = match dreamr {
        Some(p) => p.to_path_buf(),
        None => {
            let exe = std::env::current_exe().map_err(|e| e.to_string())?;
            // target/release/deps/bridge-* -> target/release/dreamr
            let dir = exe.parent().and_then(Path::parent).ok_or("no target dir")?;
            dir.join("dreamr")
        }
    };
    if !dreamr.is_file() {
        return Err(format!(
            "{} not found: `cargo build --release` first, or give the dreamr binary",
            dreamr.display()
        ));
    }
    let s = Setup {
        sumo,
        network: network.to_owned(),
        cfg,
        net,
        begin: sc.begin,
        minutes,
        dreamr,
        out: tempfile::tempdir().map_err(|e| e.to_string())?,
    };
    eprintln!(
        "== {network}: {minutes} minutes after a {WARMUP} s warm-up, {rounds} rounds, load average {}",
        load_average()
    );
    // The network's ETA prior is made (once per network, cached) before anything is timed.
    let prep = Command::new(&s.dreamr)
        .args([
            "run",
            "--network",
            network,
            "--agent",
            "hover",
            "--minutes",
            "0.1",
        ])
        .arg("--out")
        .arg(s.out.path().join("prior"))
        .output()
        .map_err(|e| e.to_string())?;
    if !prep.status.success() {
        return Err(format!(
            "making the ETA prior: {}",
            String::from_utf8_lossy(&prep.stderr)
        ));
    }
    // Round 0 starts with the run, which tells how far SUMO runs (the drone may reach its goal
    // early); the order rotates from round to round.
    let mut end = 0.0;
    let mut rows: [Vec<Figures>; 3] = Default::default();
    for round in 0..rounds.max(1) {
        let mut got = [Figures::default(); 3];
        for k in 0..3 {
            let which = (k + round) % 3;
            got[which] = match which {
                0 => {
                    let (f, e) = s.run(round)?;
                    end = e;
                    f
                }
                1 => s.feed(end)?,
                _ => s.alone(end)?,
            };
        }
        for (which, f) in got.iter().enumerate() {
            eprintln!(
                "round {round} {}: wall {:.2} s, SUMO CPU {:.2} s, own CPU {:.2} s",
                NAMES[which], f.wall, f.sumo_cpu, f.own_cpu
            );
            rows[which].push(*f);
        }
    }
    print_ratio(&s, end, &rows);
    Ok(())
}

const NAMES: [&str; 3] = [
    "dreamr run (HHP agent)",
    "the feed (no agent)",
    "SUMO alone",
];

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "?".into())
}

fn print_ratio(s: &Setup, end: f64, rows: &[Vec<Figures>; 3]) {
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    let list = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:.2}"))
            .collect::<Vec<_>>()
            .join(" / ")
    };
    let alone = &rows[2];
    println!(
        "\n{}: SUMO {} s to {end} s ({:.0} s after the warm-up), {} rounds alternated, load average at the end {}",
        s.network,
        s.begin,
        end - s.begin - WARMUP,
        alone.len(),
        load_average()
    );
    println!(
        "| run | wall s (median) | SUMO CPU s | own CPU s | speed vs SUMO alone (per round) | median | SUMO CPU / alone's (per round) | median |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for (k, r) in rows.iter().enumerate() {
        let speed: Vec<f64> = r.iter().zip(alone).map(|(a, b)| b.wall / a.wall).collect();
        let cpu: Vec<f64> = r
            .iter()
            .zip(alone)
            .map(|(a, b)| a.sumo_cpu / b.sumo_cpu)
            .collect();
        let own = if k == 2 {
            "-".to_owned()
        } else {
            format!("{:.2}", median(r.iter().map(|f| f.own_cpu).collect()))
        };
        println!(
            "| {} | {:.2} | {:.2} | {own} | {} | {:.2}x | {} | {:.2}x |",
            NAMES[k],
            median(r.iter().map(|f| f.wall).collect()),
            median(r.iter().map(|f| f.sumo_cpu).collect()),
            list(&speed),
            median(speed.clone()),
            list(&cpu),
            median(cpu.clone()),
        );
    }
}
