//! The feed's work on recorded SUMO traffic, without SUMO: `record` runs the SUMO feed (its
//! driver, as `dreamr run` does) with `FeedConfig::record`, which writes every message the
//! core sent and SUMO's reply; `replay` feeds those replies to fresh cores, several times,
//! and times the core's work per epoch (decoding the replies, the fleet's steps, new routes,
//! the lights, the travel times, the epoch), with a buffer written before each step's reply,
//! outside the timing, standing in for SUMO's step evicting the caches.
//!
//! Why: the live figure moves by a third from one run to the next on a shared machine
//! (SUMO's timing, other jobs), so a change of 10% in the bridge's work is not visible in it;
//! a replay of the same inputs takes a second, runs many times per process, alternates with
//! another binary, and runs under callgrind and cachegrind (which count deterministically).

use dreamr_bridge::feed_core::recording::{Recording, Replay};
use dreamr_bridge::feed_core::{FeedCore, Next, Query};
use dreamr_bridge::frames::Frames;
use dreamr_bridge::net::read_net;
use dreamr_bridge::sumo_feed::{FeedConfig, SumoFeed};
use dreamr_planner::feed::TransitFeed;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;
use traci_client::proto::SubscriptionResults;

/// Records `minutes` of epochs after `warmup` s of SUMO on `cfg` into `out`.
pub fn record(cfg: &Path, net_path: &Path, minutes: f64, warmup: f64, out: &Path) {
    let sumo = dreamr_networks::sumo::locate(&Default::default()).expect("SUMO is installed");
    let net = Arc::new(read_net(net_path).expect("net parses"));
    let config = FeedConfig {
        horizon: minutes * 60.0,
        warmup,
        record: Some(out.to_path_buf()),
        ..FeedConfig::default()
    };
    let mut feed = SumoFeed::start(&sumo, cfg, net, config).expect("sumo starts");
    let mut epochs = 0;
    while feed.next_epoch().expect("epoch").is_some() {
        epochs += 1;
    }
    feed.close().expect("sumo closes");
    let size = std::fs::metadata(out).map_or(0, |m| m.len());
    println!(
        "recorded {epochs} epochs ({size} bytes of TraCI traffic) into {}",
        out.display()
    );
}

/// One epoch's cost: (core work ms, of which handling step replies, cars).
type EpochCost = (f64, f64, usize);

/// Replays `rec` once into a fresh core; per epoch its cost. `flush` is written before each
/// step's reply is handled.
fn replay_once(net_path: &Path, rec: &Recording, flush: &mut [u64], warmup: f64) -> Vec<EpochCost> {
    let net = Arc::new(read_net(net_path).expect("net parses"));
    let frames = Frames::new(&net.location).expect("frames");
    let cfg = FeedConfig {
        warmup,
        ..FeedConfig::default()
    };
    let mut core = FeedCore::new(net, frames, cfg.core());
    let mut replay = Replay::new(rec);
    let (mut reply, mut out) = (Vec::new(), Vec::new());
    let (mut work, mut steps, mut round) = (0.0, 0.0, 0u64);
    loop {
        let clock = Instant::now();
        let next = core.poll();
        let polled = clock.elapsed().as_secs_f64() * 1e3;
        match next {
            Next::Send(_, bytes) => {
                replay
                    .send(bytes)
                    .expect("the core sends what was recorded");
                work += polled;
            }
            Next::Recv(q) => {
                replay.recv(&mut reply).expect("a recorded reply");
                if q == Query::Step && !flush.is_empty() {
                    round += 1;
                    super::evict(flush, round);
                }
                let clock = Instant::now();
                core.handle(&mut reply).expect("the core takes the reply");
                let took = clock.elapsed().as_secs_f64() * 1e3;
                work += polled + took;
                if q == Query::Step {
                    steps += took;
                }
            }
            Next::Work => {
                let clock = Instant::now();
                core.work();
                work += polled + clock.elapsed().as_secs_f64() * 1e3;
            }
            Next::Prefetch => {
                let clock = Instant::now();
                while core.prefetch() {}
                work += polled + clock.elapsed().as_secs_f64() * 1e3;
            }
            Next::Epoch(e) => {
                work += polled;
                out.push((work, steps, e.cars.len()));
                (work, steps) = (0.0, 0.0);
            }
            Next::Idle => {
                if replay.done() || !core.begin_epoch() {
                    break;
                }
                // The warm-up is not an epoch's work.
                if out.is_empty() {
                    (work, steps) = (0.0, 0.0);
                }
            }
        }
    }
    std::hint::black_box(core.fleet().eta().report());
    out
}

/// The time to decode every step reply of `rec` alone (ms per epoch of `epochs`), for the
/// share of the core's work that is the codec's.
fn decode_only(rec: &Recording, epochs: usize) -> f64 {
    let mut results = SubscriptionResults::new();
    let columns = dreamr_bridge::feed_core::queries::obs_columns();
    let sim = traci_client::Domain::SIMULATION;
    results.register_table(sim.context_response, "", &columns);
    results.register(sim.subscribe_response, "");
    let mut buf = Vec::new();
    let clock = Instant::now();
    for (sent, reply) in &rec.exchanges {
        // A step message: 4 bytes length, then the command's length, id and target.
        if sent.get(5) != Some(&traci_client::proto::constants::CMD_SIMSTEP) {
            continue;
        }
        buf.clear();
        buf.extend_from_slice(reply);
        let _ = dreamr_bridge::feed_core::queries::decode_step(&mut buf, &mut results);
    }
    clock.elapsed().as_secs_f64() * 1e3 / epochs.max(1) as f64
}

/// Replays `file` (recorded after a `warmup` s warm-up) `rounds` times; prints the core's
/// work per epoch in the 450-550 band.
pub fn replay(net_path: &Path, file: &Path, rounds: usize, flush_mb: usize, warmup: f64) {
    let rec = Recording::read(file).expect("read recording");
    let mut flush = vec![0u64; flush_mb * (1 << 20) / 8];
    let (mut band, mut round_medians, mut cars_sum, mut n_band_round) =
        (Vec::new(), Vec::new(), 0usize, 0);
    let mut epochs = 0;
    for _ in 0..rounds {
        let costs = replay_once(net_path, &rec, &mut flush, warmup);
        epochs = costs.len();
        let this: Vec<EpochCost> = costs
            .into_iter()
            .filter(|c| (450..=550).contains(&c.2))
            .collect();
        n_band_round = this.len();
        cars_sum += this.iter().map(|c| c.2).sum::<usize>();
        round_medians.push(super::median(this.iter().map(|c| c.0).collect()));
        band.extend(this);
    }
    if band.is_empty() {
        println!(
            "no epoch of {} had 450-550 cars: record from later, e.g. a 1500 s warm-up",
            file.display()
        );
        return;
    }
    let decode = decode_only(&rec, epochs);
    println!(
        "| recording | caches flushed per step | rounds | epochs in 450-550 per round | mean cars | core work median ms/epoch | of which step replies (decode + match) | of which decoding alone | min / max of the rounds' medians |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    let lo = round_medians.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = round_medians.iter().copied().fold(0.0, f64::max);
    println!(
        "| {} | {flush_mb} MB | {rounds} | {n_band_round} | {:.0} | {:.3} | {:.3} | {decode:.3} | {lo:.3} / {hi:.3} |",
        file.file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        cars_sum as f64 / band.len() as f64,
        super::median(band.iter().map(|c| c.0).collect()),
        super::median(band.iter().map(|c| c.1).collect()),
    );
}
