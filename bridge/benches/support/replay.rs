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

/// One epoch's cost (ms): the core's whole work, of which the step replies (decoding them,
/// matching their rows), the fleet's step work (advancing the cars, new routes), the batches
/// (building the lights' and travel times' queries, decoding their replies), the epoch (ETAs,
/// the tracker); and the cars.
#[derive(Debug, Clone, Copy, Default)]
struct EpochCost {
    total: f64,
    steps: f64,
    work: f64,
    batches: f64,
    epoch: f64,
    cars: usize,
}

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
    let (mut c, mut round) = (EpochCost::default(), 0u64);
    let ms = |t: Instant| t.elapsed().as_secs_f64() * 1e3;
    loop {
        let clock = Instant::now();
        let next = core.poll();
        let polled = ms(clock);
        match next {
            Next::Send(q, bytes) => {
                replay
                    .send(bytes)
                    .expect("the core sends what was recorded");
                // Building a batch (the travel times' also lists the edges ahead).
                if q != Query::Step {
                    c.batches += polled;
                }
            }
            Next::Recv(q) => {
                replay.recv(&mut reply).expect("a recorded reply");
                if q == Query::Step && !flush.is_empty() {
                    round += 1;
                    super::evict(flush, round);
                }
                let clock = Instant::now();
                core.handle(&mut reply).expect("the core takes the reply");
                match q {
                    Query::Step => c.steps += ms(clock),
                    _ => c.batches += ms(clock),
                }
            }
            Next::Work => {
                let clock = Instant::now();
                core.work();
                c.work += ms(clock);
            }
            Next::Prefetch => {
                let clock = Instant::now();
                while core.prefetch() {}
                c.epoch += ms(clock);
            }
            Next::Epoch(e) => {
                c.epoch += polled;
                c.cars = e.cars.len();
                c.total = c.steps + c.work + c.batches + c.epoch;
                out.push(c);
                c = EpochCost::default();
            }
            Next::Idle => {
                if replay.done() || !core.begin_epoch() {
                    break;
                }
                // The warm-up is not an epoch's work.
                if out.is_empty() {
                    c = EpochCost::default();
                }
            }
        }
    }
    std::hint::black_box(core.fleet().eta().report());
    out
}

/// Replays `file` (recorded after a `warmup` s warm-up) `rounds` times; prints the core's
/// work per epoch in the 450-550 band.
pub fn replay(net_path: &Path, file: &Path, rounds: usize, flush_mb: usize, warmup: f64) {
    let rec = Recording::read(file).expect("read recording");
    let mut flush = vec![0u64; flush_mb * (1 << 20) / 8];
    let (mut band, mut round_medians, mut cars_sum, mut n_band_round) =
        (Vec::new(), Vec::new(), 0usize, 0);
    for _ in 0..rounds {
        let costs = replay_once(net_path, &rec, &mut flush, warmup);
        let this: Vec<EpochCost> = costs
            .into_iter()
            .filter(|c| (450..=550).contains(&c.cars))
            .collect();
        n_band_round = this.len();
        cars_sum += this.iter().map(|c| c.cars).sum::<usize>();
        round_medians.push(super::median(this.iter().map(|c| c.total).collect()));
        band.extend(this);
    }
    if band.is_empty() {
        println!(
            "no epoch of {} had 450-550 cars: record from later, e.g. a 1500 s warm-up",
            file.display()
        );
        return;
    }
    println!(
        "| recording | caches flushed per step | rounds | epochs in 450-550 per round | mean cars | core work median ms/epoch | step replies (decoding, matching rows) | fleet's step work | batches (lights, travel times) | epoch | min / max of the rounds' medians |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    let med = |f: fn(&EpochCost) -> f64| super::median(band.iter().map(f).collect());
    let lo = round_medians.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = round_medians.iter().copied().fold(0.0, f64::max);
    println!(
        "| {} | {flush_mb} MB | {rounds} | {n_band_round} | {:.0} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {lo:.3} / {hi:.3} |",
        file.file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        cars_sum as f64 / band.len() as f64,
        med(|c| c.total),
        med(|c| c.steps),
        med(|c| c.work),
        med(|c| c.batches),
        med(|c| c.epoch),
    );
}
