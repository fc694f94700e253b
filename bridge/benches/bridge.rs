//! Bridge benchmarks (a program, not timed tests): prints Markdown tables with medians.
//!
//! - `cargo bench -p dreamr-bridge --bench bridge -- net <file.net.xml[.gz]>...`: network parse.
//! - `cargo bench -p dreamr-bridge --bench bridge -- feed <name.sumocfg> <name.net.xml> [minutes]
//!   [warm-up s] [pin]`: a whole episode of the SUMO feed (default 30 minutes after a 120 s warm-up),
//!   no agent: wall time against real time, where it went per epoch, the bridge's own cost per
//!   epoch (wall time of `next_epoch` minus its waits on the socket) by number of vehicles, and
//!   the ETA error table. `pin`: SUMO on CPU 1, the feed on CPU 0 (`FeedConfig::pin_cpus`).
//! - `cargo bench -p dreamr-bridge --bench bridge -- fleet <name.net.xml> [vehicles] [flush MB]`: the bridge's
//!   own cost per epoch (five 1 s steps of observations plus the epoch), no SUMO, at a fixed
//!   number of vehicles (default 500) driving seeded random routes of the network. With a
//!   third argument `flush MB`, a buffer of that size is written and read between two steps
//!   (outside the timing), standing in for SUMO's step that evicts the fleet from the caches.
//! - `... -- record <name.sumocfg> <name.net.xml> <out> [minutes] [warm-up s]` (default 10
//!   minutes from 1500 s: 500 to 600 vehicles) and `... -- replay <name.net.xml> <recording>
//!   [rounds] [flush MB] [warm-up s]` (default 5 rounds, 64 MB, the recording's 1500 s): the
//!   feed core's work per epoch on recorded SUMO traffic, without SUMO (see
//!   `support/replay.rs`).
//! - `... -- ratio <network | scenario.sumocfg> [minutes] [rounds] [dreamr binary]` (default
//!   10 minutes, 3 rounds, `target/release/dreamr`): `dreamr run` and the feed side by side
//!   with SUMO alone on the same configuration, alternated: wall and CPU times and their ratios
//!   (see `support/ratio.rs`).

#[path = "support/ratio.rs"]
mod ratio;
#[path = "support/replay.rs"]
mod replay;

use dreamr_bridge::fleet::{Fleet, Row, StepEvents};
use dreamr_bridge::frames::Frames;
use dreamr_bridge::net::{EdgeIdx, Network, read_net};
use dreamr_bridge::sumo_feed::{FeedConfig, SumoFeed};
use dreamr_bridge::waypoints::{Obs, RoutePlan, WaypointConfig};
use dreamr_planner::feed::TransitFeed;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

fn median(v: Vec<f64>) -> f64 {
    quantile(v, 0.5)
}

/// The `q` quantile (nearest rank) of `v`; NaN when empty.
fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// CPU time this thread has run so far (ns; Linux `/proc/thread-self/schedstat`, 0 elsewhere):
/// time blocked on the socket and time other processes had the core are not in it.
fn thread_cpu_ns() -> u64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse().ok())
        .unwrap_or(0)
}

/// Time the threads of process `pid` have run so far (ns; the sum of each thread's
/// `/proc/<pid>/task/<tid>/schedstat`, 0 elsewhere): time waiting for a core is not in it.
fn process_run_ns(pid: u32) -> u64 {
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
        return 0;
    };
    tasks
        .filter_map(|t| std::fs::read_to_string(t.ok()?.path().join("schedstat")).ok())
        .filter_map(|s| s.split_whitespace().next()?.parse::<u64>().ok())
        .sum()
}

/// One epoch of the feed bench: vehicles, own cost (wall minus the time a request was
/// outstanding at SUMO: SUMO waiting for the bridge, ms), the bridge's whole work (wall minus
/// socket waits, ms), CPU time of the thread in `next_epoch` (ms), and the wall time of `next_epoch` minus the time SUMO ran
/// meanwhile (ms): what the bridge adds to the episode's wall time, its work hidden behind
/// SUMO's steps (the next step sent before a step's observations are fed) not counted.
type EpochCost = (usize, f64, f64, f64, f64);

/// The bridge's own cost per epoch by number of vehicles: per 100-vehicle bin, the 450-550
/// band the goal names, and all epochs.
fn cost_by_vehicles(epochs: &[EpochCost]) {
    println!(
        "| vehicles in the epoch | epochs | own cost median ms | p90 ms | median / 2 ms goal | whole work median ms | thread CPU median ms | p90 ms | wall - SUMO run median ms | p90 ms |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let row = |name: String, lo: usize, hi: usize| {
        let band: Vec<&EpochCost> = epochs.iter().filter(|e| (lo..hi).contains(&e.0)).collect();
        if band.is_empty() {
            return;
        }
        let own: Vec<f64> = band.iter().map(|e| e.1).collect();
        let work: Vec<f64> = band.iter().map(|e| e.2).collect();
        let cpu: Vec<f64> = band.iter().map(|e| e.3).collect();
        let (n, med, p90) = (own.len(), median(own.clone()), quantile(own, 0.9));
        let (cmed, cp90) = (median(cpu.clone()), quantile(cpu, 0.9));
        let added: Vec<f64> = band.iter().map(|e| e.4).collect();
        let (amed, ap90) = (median(added.clone()), quantile(added, 0.9));
        println!(
            "| {name} | {n} | {med:.3} | {p90:.3} | {:.2} | {:.3} | {cmed:.3} | {cp90:.3} | {amed:.3} | {ap90:.3} |",
            med / 2.0,
            median(work)
        );
    };
    let top = epochs.iter().map(|e| e.0).max().unwrap_or(0);
    for lo in (0..=top).step_by(100) {
        row(format!("{lo}-{}", lo + 99), lo, lo + 100);
    }
    row("**450-550**".into(), 450, 551);
    row("all".into(), 0, usize::MAX);
}

/// User + system CPU seconds of process `pid` so far (Linux /proc; 0 elsewhere).
fn cpu_seconds(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    // Fields after the parenthesised command name; utime and stime are the 12th and 13th.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<&str> = rest.split_whitespace().collect();
    let field = |i: usize| f.get(i).and_then(|x| x.parse::<f64>().ok()).unwrap_or(0.0);
    (field(11) + field(12)) / 100.0
}

fn bench_net(path: &Path) {
    let mut times = Vec::new();
    let mut edges = 0;
    for _ in 0..15 {
        let t = Instant::now();
        let net = read_net(path).expect("net parses");
        times.push(t.elapsed().as_secs_f64() * 1e3);
        edges = net.edges.len();
    }
    let size = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    println!("| stage | file | bytes | edges | median ms | min ms |");
    println!("|---|---|---|---|---|---|");
    let min = times.iter().copied().fold(f64::INFINITY, f64::min);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    println!(
        "| net parse | {name} | {size} | {edges} | {:.1} | {min:.1} |",
        median(times)
    );
}

fn bench_feed(cfg: &Path, net: &Path, minutes: f64, warmup: f64, pin_cpus: bool) {
    let sumo = dreamr_networks::sumo::locate(&Default::default()).expect("SUMO is installed");
    let net = Arc::new(read_net(net).expect("net parses"));
    let config = FeedConfig {
        horizon: minutes * 60.0,
        warmup,
        pin_cpus,
        ..FeedConfig::default()
    };
    let wall = Instant::now();
    let mut feed = SumoFeed::start(&sumo, cfg, net, config).expect("sumo starts");
    let warm = wall.elapsed().as_secs_f64();
    let run = Instant::now();
    let mut per_epoch = Vec::new();
    let mut own = Vec::new();
    let mut max_cars = 0;
    let sumo_pid = feed.sumo_pid();
    loop {
        let sumo_ran = process_run_ns(sumo_pid);
        let t = Instant::now();
        let cpu = thread_cpu_ns();
        let Some(e) = feed.next_epoch().expect("epoch") else {
            break;
        };
        let cpu = thread_cpu_ns().saturating_sub(cpu) as f64 / 1e6;
        let took = t.elapsed().as_secs_f64() * 1e3;
        let sumo_ran = process_run_ns(sumo_pid).saturating_sub(sumo_ran) as f64 / 1e6;
        per_epoch.push(took);
        own.push((
            e.cars.len(),
            feed.timings().last_bridge.as_secs_f64() * 1e3,
            feed.timings().last_work.as_secs_f64() * 1e3,
            cpu,
            took - sumo_ran,
        ));
        max_cars = max_cars.max(e.cars.len());
    }
    let episode = run.elapsed().as_secs_f64();
    let (t, counts) = (feed.timings(), feed.counts());
    let n = f64::from(counts.epochs.max(1));
    let mean_cars = counts.vehicle_epochs as f64 / n;
    println!(
        "| network | sim minutes | from s | epochs | mean / max cars | warm-up wall s | episode wall s | x real time | epoch median ms |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    println!(
        "| {} | {minutes} | {warmup} | {} | {mean_cars:.0} / {max_cars} | {warm:.2} | {episode:.2} | {:.0} | {:.2} |",
        cfg.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        counts.epochs,
        minutes * 60.0 / episode,
        median(per_epoch)
    );
    let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3 / n;
    println!();
    println!("| per epoch | ms |");
    println!("|---|---|");
    println!(
        "| waiting for SUMO steps (simulationStep round trips) | {:.3} |",
        ms(t.sumo_step)
    );
    println!(
        "| waiting for the other round trips (routes, travel times, requests) | {:.3} |",
        ms(t.queries)
    );
    println!(
        "| bridge own cost, mean (SUMO waiting for the bridge: decoding, fleet, epoch, batches) | {:.3} |",
        ms(t.bridge)
    );
    println!(
        "| bridge work done while SUMO stepped (not in the own cost) | {:.3} |",
        ms(t.overlapped)
    );
    println!(
        "| - of the whole work (own + while SUMO stepped): decoding the step replies, matching their rows | {:.3} |",
        ms(t.decode)
    );
    println!(
        "| - of which the fleet's step updates | {:.3} |",
        ms(t.observe)
    );
    println!(
        "| - of which building the epoch (ETAs) | {:.3} |",
        ms(t.epoch)
    );
    println!(
        "| - of which the rest (batches' encoding and decoding, edges ahead) | {:.3} |",
        ms((t.bridge + t.overlapped).saturating_sub(t.decode + t.observe + t.epoch))
    );
    println!(
        "| steps sent before the fleet worked on the step before | {} of {} |",
        counts.steps_sent_early, counts.steps
    );
    println!("| routes fetched | {} |", counts.routes);
    println!(
        "| cars whose ETAs were computed while SUMO answered the travel-time queries | {} of {} |",
        counts.routes_early, counts.vehicle_epochs
    );
    let (sumo_cpu, own_cpu) = (
        cpu_seconds(feed.sumo_pid()),
        cpu_seconds(std::process::id()),
    );
    println!(
        "| CPU seconds (contention-free view): SUMO {sumo_cpu:.2}, this process {own_cpu:.2}, sum {:.2} = {:.0}x real time |",
        sumo_cpu + own_cpu,
        minutes * 60.0 / (sumo_cpu + own_cpu)
    );
    println!();
    cost_by_vehicles(&own);
    println!();
    println!("{}", feed.fleet().eta().report().table());
    feed.close().expect("sumo closes");
}

/// Seeded random routes: walks of 40 connected normal edges.
fn random_routes(net: &Network, n: usize) -> Vec<Vec<EdgeIdx>> {
    let mut next: HashMap<EdgeIdx, Vec<EdgeIdx>> = HashMap::new();
    for c in &net.connections {
        next.entry(c.from).or_default().push(c.to);
    }
    let starts: Vec<EdgeIdx> = net
        .normal_edges()
        .map(|(i, _)| i)
        .filter(|i| next.contains_key(i))
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut routes = Vec::with_capacity(n);
    while routes.len() < n {
        let mut r = vec![starts[rng.random_range(0..starts.len())]];
        while r.len() < 40 {
            let Some(nx) = next.get(r.last().unwrap()).filter(|v| !v.is_empty()) else {
                break;
            };
            r.push(nx[rng.random_range(0..nx.len())]);
        }
        if r.len() >= 10 {
            routes.push(r);
        }
    }
    routes
}

/// Writes and reads `buf` end to end: between two steps it stands in for SUMO's own step,
/// which evicts the fleet from the caches (the bench's warm figure is the fleet in cache).
fn evict(buf: &mut [u64], round: u64) {
    for (i, x) in buf.iter_mut().enumerate().step_by(8) {
        *x = x.wrapping_add(round ^ i as u64);
    }
    std::hint::black_box(buf.iter().step_by(8).fold(0u64, |a, &x| a ^ x));
}

fn bench_fleet(path: &Path, vehicles: usize, flush_mb: usize) {
    let mut flush = vec![0u64; flush_mb * (1 << 20) / 8];
    let net = Arc::new(read_net(path).expect("net parses"));
    let frames = Frames::new(&net.location).expect("frames");
    let routes = random_routes(&net, vehicles);
    let plans: Vec<RoutePlan> = routes
        .iter()
        .map(|r| RoutePlan::new(&net, r.clone(), 5.0, 5.0, 1, &WaypointConfig::default()))
        .collect();
    let ids: Vec<String> = (0..vehicles).map(|i| format!("veh{i}")).collect();
    let edge_ids: Vec<Vec<String>> = routes
        .iter()
        .map(|r| r.iter().map(|&e| net.edge(e).id.clone()).collect())
        .collect();
    let mut fleet = Fleet::new(net.clone(), frames, WaypointConfig::default());
    // Per epoch: (steps' updates, the epoch) in ms.
    let mut per_epoch: Vec<(f64, f64)> = Vec::new();
    let mut t = 0.0;
    for epoch in 0..220 {
        let mut steps = 0.0;
        for _ in 0..5 {
            t += 1.0;
            if !flush.is_empty() {
                evict(&mut flush, t as u64);
            }
            // The bench's own generation of observations is not the bridge's cost.
            let obs: Vec<Row> = (0..vehicles)
                .filter_map(|k| observe(&net, &plans[k], &ids[k], t))
                .collect();
            let clock = Instant::now();
            for need in fleet.observe_step(t, obs, &StepEvents::default()) {
                let k: usize = need.id[3..].parse().unwrap();
                fleet.set_route(&need.id, &edge_ids[k], 5.0, t).unwrap();
            }
            steps += clock.elapsed().as_secs_f64() * 1e3;
        }
        let clock = Instant::now();
        let e = fleet.epoch(t);
        let built = clock.elapsed().as_secs_f64() * 1e3;
        if epoch >= 20 {
            per_epoch.push((steps, built));
        }
        std::hint::black_box(e);
    }
    let n = per_epoch.len();
    println!(
        "| vehicles | caches flushed per step | epochs | median ms/epoch | min ms | steps' updates median ms | epoch median ms |"
    );
    println!("|---|---|---|---|---|---|---|");
    let total: Vec<f64> = per_epoch.iter().map(|p| p.0 + p.1).collect();
    let min = total.iter().copied().fold(f64::INFINITY, f64::min);
    println!(
        "| {vehicles} | {flush_mb} MB | {n} | {:.3} | {min:.3} | {:.3} | {:.3} |",
        median(total),
        median(per_epoch.iter().map(|p| p.0).collect()),
        median(per_epoch.iter().map(|p| p.1).collect()),
    );
}

/// Vehicle `k` driving its route at 10 m/s from the start, at time `t` (None once past the end).
fn observe<'a>(net: &Network, plan: &RoutePlan, id: &'a str, t: f64) -> Option<Row<'a>> {
    let d = 5.0 + 10.0 * (t % (plan.total() / 10.0 - 1.0)).max(0.0);
    let i = (0..plan.edges.len())
        .rev()
        .find(|&i| plan.edge_start(i).is_some_and(|s| s <= d))?;
    let edge = net.edge(plan.edges[i]);
    let lane_pos = (d - plan.edge_start(i)?).min(edge.length());
    let front = edge.lanes.first()?.point_at(lane_pos);
    Some(Row {
        id: id.as_bytes(),
        route_id: b"r",
        obs: Obs {
            front,
            angle: 0.0,
            speed: 10.0,
            on_internal: false,
            lane_pos,
            route_index: i as i32,
        },
    })
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    match args.first().map(String::as_str) {
        Some("net") => args[1..].iter().for_each(|p| bench_net(Path::new(p))),
        Some("record") if args.len() >= 4 => {
            let minutes = args.get(4).and_then(|m| m.parse().ok()).unwrap_or(10.0);
            let warmup = args.get(5).and_then(|m| m.parse().ok()).unwrap_or(1500.0);
            replay::record(
                Path::new(&args[1]),
                Path::new(&args[2]),
                minutes,
                warmup,
                Path::new(&args[3]),
            );
        }
        Some("replay") if args.len() >= 3 => {
            let rounds = args.get(3).and_then(|m| m.parse().ok()).unwrap_or(5);
            let flush = args.get(4).and_then(|m| m.parse().ok()).unwrap_or(64);
            let warmup = args.get(5).and_then(|m| m.parse().ok()).unwrap_or(1500.0);
            replay::replay(
                Path::new(&args[1]),
                Path::new(&args[2]),
                rounds,
                flush,
                warmup,
            );
        }
        Some("feed") if args.len() >= 3 => {
            let minutes = args.get(3).and_then(|m| m.parse().ok()).unwrap_or(30.0);
            let warmup = args.get(4).and_then(|m| m.parse().ok()).unwrap_or(120.0);
            let pin = args.get(5).is_some_and(|a| a == "pin");
            bench_feed(
                Path::new(&args[1]),
                Path::new(&args[2]),
                minutes,
                warmup,
                pin,
            );
        }
        Some("ratio") if args.len() >= 2 => {
            let minutes = args.get(2).and_then(|m| m.parse().ok()).unwrap_or(10.0);
            let rounds = args.get(3).and_then(|m| m.parse().ok()).unwrap_or(3);
            ratio::ratio(&args[1], minutes, rounds, args.get(4).map(Path::new));
        }
        Some("fleet") if args.len() >= 2 => {
            let n = args.get(2).and_then(|m| m.parse().ok()).unwrap_or(500);
            let flush = args.get(3).and_then(|m| m.parse().ok()).unwrap_or(0);
            bench_fleet(Path::new(&args[1]), n, flush);
        }
        _ => eprintln!(
            "usage: bridge net <file.net.xml>... | feed <cfg.sumocfg> <net.xml> [minutes] [warm-up s] [pin] | fleet <net.xml> [vehicles] [flush MB] | record <cfg.sumocfg> <net.xml> <out> [minutes] [warm-up s] | replay <net.xml> <recording> [rounds] [flush MB] [warm-up s] | ratio <network | scenario.sumocfg> [minutes] [rounds] [dreamr binary]"
        ),
    }
}
