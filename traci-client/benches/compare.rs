//! Side-by-side benchmark: per-step time to read position, speed, route edges and route index of
//! every vehicle with Python traci, libsumo and this crate, plus SUMO alone, on seeded grids with
//! about 100, 500 and 2000 running vehicles. Prints a table with medians, ratios and peak memory.
//!
//! Run: `cargo bench -p traci-client --bench compare` (options: `--sizes 100,500 --steps 40
//! --repeat 2`). `cargo bench -p traci-client --bench compare -- costs ...` prints the cost
//! table instead: SUMO's CPU per step for each kind of request and variable (see
//! `support/costs.rs`).
//! Every mode runs in its own process (this binary re-executed with `--child`, or Python) so peak
//! memory is per mode; all modes start from the same warmed-up state of the same scenario.

#[path = "support/costs.rs"]
mod costs;

use dreamr_networks::scenario::GridScenario;
use dreamr_networks::sumo::{LocateOptions, Sumo, locate};
use std::process::Command;
use std::time::{Duration, Instant};
use traci_client::proto::Domain;
use traci_client::proto::constants as c;
use traci_client::proto::{Reader, SubscriptionResults};
use traci_client::vars::{simulation, vehicle};
use traci_client::{Batch, Client, LaunchOptions, launch};

const VARS: [u8; 4] = [
    c::VAR_POSITION,
    c::VAR_SPEED,
    c::VAR_EDGES,
    c::VAR_ROUTE_INDEX,
];
const PY_MODES: [(&str, &str, &str); 5] = [
    ("sumo alone (libsumo, step only)", "libsumo", "step"),
    ("python traci getters", "traci", "getters"),
    ("python traci subscriptions", "traci", "subs"),
    ("libsumo getters", "libsumo", "getters"),
    ("libsumo subscriptions", "libsumo", "subs"),
];
const OUR_MODES: [(&str, &str); 4] = [
    ("ours getters", "getters"),
    ("ours subscriptions", "subs"),
    ("ours vehicle subscriptions, 1 round trip", "varsubs"),
    ("ours batched", "batched"),
];

/// One mode's figures.
#[derive(Debug, Clone)]
struct Figures {
    median_s: f64,
    p90_s: f64,
    vehicles: f64,
    peak_mb: f64,
    checksum: f64,
    decode_us: Option<f64>,
}

type BoxErr = Box<dyn std::error::Error>;

/// Options starting `sumo` of `sumo` on `cfg`.
fn launch_options(sumo: &Sumo, cfg: impl AsRef<std::path::Path>) -> LaunchOptions {
    LaunchOptions::new(sumo.binary("sumo"))
        .env("SUMO_HOME", &sumo.home)
        .config(cfg)
}

fn main() -> Result<(), BoxErr> {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    match args.first().map(String::as_str) {
        Some("--child") => return child(&args[1..]),
        Some("costs") => return costs::main(&args[1..]),
        _ => {}
    }
    let mut sizes = vec![100usize, 500, 2000];
    let mut steps = 40usize;
    let mut repeat = 2usize;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--sizes" => {
                sizes = it
                    .next()
                    .ok_or("--sizes needs a list")?
                    .split(',')
                    .map(str::parse)
                    .collect::<Result<_, _>>()?
            }
            "--steps" => steps = it.next().ok_or("--steps needs a number")?.parse()?,
            "--repeat" => repeat = it.next().ok_or("--repeat needs a number")?.parse()?,
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    let sumo = locate(&LocateOptions::default())?;
    let dir = tempfile::tempdir()?;
    for &target in &sizes {
        bench_size(&sumo, dir.path(), target, steps, repeat)?;
    }
    Ok(())
}

fn scenario_for(target: usize) -> GridScenario {
    // Trips on this grid take ~200 s, so departures every 200/target seconds keep about
    // `target` vehicles running once warmed up.
    GridScenario {
        grid: 16,
        edge_length: 200.0,
        lanes: 2,
        period: 200.0 / target as f64,
        end: 3000.0,
        seed: 7,
    }
}

/// The first time (multiple of 10 s) at which at least `target` vehicles are running.
fn warmup_time(sumo: &Sumo, cfg: &std::path::Path, target: usize) -> Result<f64, BoxErr> {
    let mut sim = launch(&launch_options(sumo, cfg))?;
    let cl = sim.client();
    let mut t = 0.0;
    while t < 2000.0 {
        t += 10.0;
        cl.simulation_step(t)?;
        if cl.get(vehicle::ID_COUNT, "")? as usize >= target {
            break;
        }
    }
    sim.close()?;
    Ok(t)
}

fn bench_size(
    sumo: &Sumo,
    root: &std::path::Path,
    target: usize,
    steps: usize,
    repeat: usize,
) -> Result<(), BoxErr> {
    let dir = root.join(format!("grid-{target}"));
    std::fs::create_dir_all(&dir)?;
    let files = scenario_for(target).generate(sumo, &dir)?;
    let warm = warmup_time(sumo, &files.config, target)?;
    eprintln!("== ~{target} vehicles: warm-up to t={warm} s, then {steps} measured steps");
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/bench_py.py");
    // The machine may be shared: every mode runs `repeat` times, interleaved, and the run with
    // the lowest median counts (the least disturbed one).
    let mut rows: Vec<(&str, Figures)> = Vec::new();
    for _ in 0..repeat.max(1) {
        for (name, backend, mode) in PY_MODES {
            let mut cmd = Command::new(sumo.python());
            cmd.arg(script)
                .arg(backend)
                .arg(mode)
                .arg(sumo.binary("sumo"))
                .arg(&files.config);
            cmd.arg(warm.to_string())
                .arg(steps.to_string())
                .env("SUMO_HOME", &sumo.home);
            cmd.env("PYTHONPATH", sumo.home.join("tools"));
            keep_best(&mut rows, name, run_child(cmd, true)?);
        }
        for (name, mode) in OUR_MODES {
            let mut cmd = Command::new(std::env::current_exe()?);
            cmd.arg("--child")
                .arg(mode)
                .arg(&files.config)
                .arg(warm.to_string())
                .arg(steps.to_string());
            keep_best(&mut rows, name, run_child(cmd, false)?);
        }
    }
    print_table(target, &rows);
    Ok(())
}

fn keep_best<'a>(rows: &mut Vec<(&'a str, Figures)>, name: &'a str, f: Figures) {
    match rows.iter_mut().find(|r| r.0 == name) {
        Some(r) if f.median_s < r.1.median_s => r.1 = f,
        Some(_) => {}
        None => rows.push((name, f)),
    }
}

fn run_child(mut cmd: Command, python: bool) -> Result<Figures, BoxErr> {
    let out = cmd.output()?;
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().last().unwrap_or("");
    let v: serde_json::Value = serde_json::from_str(line).map_err(|e| {
        format!(
            "child failed ({e}): {}",
            String::from_utf8_lossy(&out.stderr)
        )
    })?;
    let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    let peak_kb = if python {
        f("self_kb") + f("child_kb")
    } else {
        f("self_kb") + f("sumo_kb")
    };
    Ok(Figures {
        median_s: f("median_s"),
        p90_s: f("p90_s"),
        vehicles: f("vehicles"),
        peak_mb: peak_kb / 1024.0,
        checksum: f("checksum"),
        decode_us: v["decode_us"].as_f64(),
    })
}

fn print_table(target: usize, rows: &[(&str, Figures)]) {
    let get = |n: &str| {
        rows.iter()
            .find(|r| r.0 == n)
            .map(|r| r.1.median_s)
            .unwrap_or(f64::NAN)
    };
    let libsumo_best = get("libsumo getters").min(get("libsumo subscriptions"));
    let traci_poll = get("python traci getters");
    let sumo_alone = get("sumo alone (libsumo, step only)");
    println!(
        "\n~{target} vehicles (per step: step + read pos, speed, route edges, route index of all)"
    );
    println!(
        "| mode | vehicles | median ms | p90 ms | over sumo alone ms | x libsumo best | speed-up vs traci getters | peak MB (client+sumo) | speed checksum |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for (name, f) in rows {
        println!(
            "| {name} | {:.0} | {:.3} | {:.3} | {:.3} | {:.2} | {:.1} | {:.0} | {:.3} |",
            f.vehicles,
            f.median_s * 1e3,
            f.p90_s * 1e3,
            (f.median_s - sumo_alone) * 1e3,
            f.median_s / libsumo_best,
            traci_poll / f.median_s,
            f.peak_mb,
            f.checksum
        );
    }
    let best = OUR_MODES
        .map(|m| m.0)
        .iter()
        .map(|n| (get(n), *n))
        .fold((f64::INFINITY, ""), |a, b| if b.0 < a.0 { b } else { a });
    println!(
        "best of ours: {} at {:.3} ms = {:.2}x libsumo best, {:.1}x faster than python traci getters",
        best.1,
        best.0 * 1e3,
        best.0 / libsumo_best,
        traci_poll / best.0
    );
    // The same ratios on the time spent beyond SUMO's own step (the client-side cost); with
    // noisy medians a difference can come out negative, which says nothing, so it is not shown.
    let over = |t: f64| t - sumo_alone;
    let (o_best, o_lib, o_py) = (over(best.0), over(libsumo_best), over(traci_poll));
    if o_best > 0.0 && o_lib > 0.0 {
        println!(
            "beyond sumo alone: ours {:.3} ms, libsumo best {:.3} ms ({:.2}x), python traci getters {:.3} ms ({:.1}x ours)",
            o_best * 1e3,
            o_lib * 1e3,
            o_best / o_lib,
            o_py * 1e3,
            o_py / o_best
        );
    } else {
        println!(
            "beyond sumo alone: not meaningful in this run (a median fell below sumo alone: noise)"
        );
    }
    if let Some(d) = rows
        .iter()
        .find(|r| r.0 == "ours subscriptions")
        .and_then(|r| r.1.decode_us)
    {
        println!(
            "decoding one step's subscription results (index + typed reads): {d:.1} us; SUMO's own step: {:.3} ms",
            sumo_alone * 1e3
        );
    }
}

/// Measures one of our modes in this (child) process; prints one JSON line.
fn child(args: &[String]) -> Result<(), BoxErr> {
    let [mode, cfg, warm, steps] = args else {
        return Err("child needs mode cfg warmup steps".into());
    };
    let (warm, steps): (f64, usize) = (warm.parse()?, steps.parse()?);
    let sumo = locate(&LocateOptions::default())?;
    let opts = launch_options(&sumo, cfg).arg("--no-warnings");
    let mut sim = launch(&opts)?;
    sim.client().simulation_step(warm)?;
    let key = if mode == "subs" {
        Some(sim.client().subscribe_all_vehicles(&VARS)?)
    } else {
        None
    };
    let (mut times, mut counts, mut checksum) = (Vec::with_capacity(steps), Vec::new(), 0.0);
    let mut batch = Batch::new();
    if mode == "varsubs" {
        let vars = [c::VAR_DEPARTED_VEHICLES_IDS, c::VAR_ARRIVED_VEHICLES_IDS];
        sim.client().subscribe(Domain::SIMULATION, "", &vars)?;
        for id in sim.client().get(vehicle::ID_LIST, "")? {
            batch.subscribe(Domain::VEHICLE, &id, &VARS);
        }
    }
    for _ in 0..steps {
        let t0 = Instant::now();
        let (n, s) = match mode.as_str() {
            "getters" => step_getters(sim.client())?,
            "batched" => step_batched(sim.client(), &mut batch)?,
            "varsubs" => step_varsubs(sim.client(), &mut batch)?,
            _ => read_subscriptions(sim.client().simulation_step(0.0)?, key.as_ref()),
        };
        times.push(t0.elapsed());
        counts.push(n);
        checksum += s;
    }
    let decode_us = key.as_ref().map(|k| decode_cost(sim.client().results(), k));
    let sumo_kb = vm_hwm_kb(&format!("/proc/{}/status", sim.process.pid()));
    sim.close()?;
    times.sort();
    let secs = |d: Duration| d.as_secs_f64();
    let json = serde_json::json!({
        "median_s": secs(times[times.len() / 2]),
        "p90_s": secs(times[times.len() * 9 / 10]),
        "vehicles": counts.iter().sum::<usize>() as f64 / counts.len().max(1) as f64,
        "self_kb": vm_hwm_kb("/proc/self/status"),
        "sumo_kb": sumo_kb,
        "checksum": checksum,
        "decode_us": decode_us,
    });
    println!("{json}");
    Ok(())
}

fn step_getters(cl: &mut Client) -> Result<(usize, f64), BoxErr> {
    cl.simulation_step(0.0)?;
    let ids = cl.get(vehicle::ID_LIST, "")?;
    let mut sum = 0.0;
    for id in &ids {
        let _pos = cl.get(vehicle::POSITION, id)?;
        sum += cl.get(vehicle::SPEED, id)?;
        let _route = cl.get(vehicle::ROUTE, id)?;
        let _idx = cl.get(vehicle::ROUTE_INDEX, id)?;
    }
    Ok((ids.len(), sum))
}

fn step_batched(cl: &mut Client, b: &mut Batch) -> Result<(usize, f64), BoxErr> {
    cl.simulation_step(0.0)?;
    let ids = cl.get(vehicle::ID_LIST, "")?;
    b.clear();
    let hs: Vec<_> = ids
        .iter()
        .map(|id| {
            (
                b.get(vehicle::POSITION, id),
                b.get(vehicle::SPEED, id),
                b.get(vehicle::ROUTE, id),
                b.get(vehicle::ROUTE_INDEX, id),
            )
        })
        .collect();
    let r = cl.execute(b)?;
    let mut sum = 0.0;
    for (p, s, e, i) in hs {
        let _pos = r.get(p)?;
        sum += r.get(s)?;
        let _edges = r.get(e)?.iter().count();
        let _idx = r.get(i)?;
    }
    Ok((ids.len(), sum))
}

/// The step's departures and arrivals from the simulation subscription in `res` (none when SUMO
/// sent no simulation result).
fn departed_arrived(res: &SubscriptionResults) -> Result<(Vec<String>, Vec<String>), BoxErr> {
    let sim = res
        .find(Domain::SIMULATION.subscribe_response, "")
        .and_then(|s| s.object());
    Ok(match sim {
        Some(o) => (
            o.get(simulation::DEPARTED_IDS)?.to_vec(),
            o.get(simulation::ARRIVED_IDS)?.to_vec(),
        ),
        None => (Vec::new(), Vec::new()),
    })
}

/// One round trip: subscribe last step's departures, step, read every vehicle's result.
fn step_varsubs(cl: &mut Client, b: &mut Batch) -> Result<(usize, f64), BoxErr> {
    let reply = cl.step_with(b, 0.0)?;
    let res = reply.results;
    let (mut n, mut sum) = (0, 0.0);
    for sub in res
        .iter()
        .filter(|s| s.response() == Domain::VEHICLE.subscribe_response)
    {
        if let Some(o) = sub.object() {
            let _pos = o.get(vehicle::POSITION);
            sum += o.get(vehicle::SPEED).unwrap_or(0.0);
            let _edges = o.get(vehicle::ROUTE).map(|l| l.iter().count());
            let _idx = o.get(vehicle::ROUTE_INDEX);
            n += 1;
        }
    }
    let (departed, arrived) = departed_arrived(res)?;
    b.clear();
    for id in &departed {
        b.subscribe(Domain::VEHICLE, id, &VARS);
    }
    for id in arrived {
        cl.forget(&traci_client::SubscriptionKey {
            response: Domain::VEHICLE.subscribe_response,
            object: id,
        });
    }
    Ok((n, sum))
}

fn read_subscriptions(
    res: &SubscriptionResults,
    key: Option<&traci_client::SubscriptionKey>,
) -> (usize, f64) {
    let Some(sub) = key.and_then(|k| k.find(res)) else {
        return (0, 0.0);
    };
    let mut sum = 0.0;
    for o in sub.objects() {
        let _pos = o.get(vehicle::POSITION);
        sum += o.get(vehicle::SPEED).unwrap_or(0.0);
        let _edges = o.get(vehicle::ROUTE).map(|l| l.iter().count());
        let _idx = o.get(vehicle::ROUTE_INDEX);
    }
    (sub.objects().len(), sum)
}

/// Median time to decode the last step's reply again (index + typed reads of every vehicle).
fn decode_cost(last: &SubscriptionResults, key: &traci_client::SubscriptionKey) -> f64 {
    let raw = last.raw().to_vec();
    let mut r = Reader::new(&raw);
    let at = traci_client::proto::response::read_status(&mut r, c::CMD_SIMSTEP)
        .map(|_| r.position())
        .unwrap_or(0);
    let mut res = SubscriptionResults::new();
    res.register(key.response, &key.object);
    let mut buf = raw.clone();
    let mut samples = Vec::new();
    for _ in 0..101 {
        buf.clear();
        buf.extend_from_slice(&raw);
        let t0 = Instant::now();
        let ok = res.decode_step(&mut buf, at).is_ok();
        let _ = std::hint::black_box(read_subscriptions(&res, Some(key)));
        samples.push(t0.elapsed().as_secs_f64() * 1e6);
        if !ok {
            return f64::NAN;
        }
    }
    samples.sort_by(f64::total_cmp);
    samples[samples.len() / 2]
}

fn vm_hwm_kb(path: &str) -> f64 {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    text.lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or(f64::NAN)
}
