//! Bridge benchmarks (a program, not timed tests): prints Markdown tables with medians.
//!
//! - `cargo bench -p dreamr-bridge --bench bridge -- net <file.net.xml[.gz]>...`: network parse.
//! - `cargo bench -p dreamr-bridge --bench bridge -- feed <name.sumocfg> <name.net.xml> [minutes]`:
//!   a whole episode of the SUMO feed (default 30 minutes after a 120 s warm-up), no agent: wall
//!   time against real time, where it went per epoch, and the ETA error table.

use dreamr_bridge::net::read_net;
use dreamr_bridge::sumo_feed::{FeedConfig, SumoFeed};
use dreamr_planner::feed::TransitFeed;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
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

fn bench_feed(cfg: &Path, net: &Path, minutes: f64) {
    let sumo = traci_client::sumo::locate(&Default::default()).expect("SUMO is installed");
    let net = Arc::new(read_net(net).expect("net parses"));
    let config = FeedConfig {
        horizon: minutes * 60.0,
        ..FeedConfig::default()
    };
    let wall = Instant::now();
    let mut feed = SumoFeed::start(&sumo, cfg, net, config).expect("sumo starts");
    let warm = wall.elapsed().as_secs_f64();
    let run = Instant::now();
    let mut per_epoch = Vec::new();
    let mut max_cars = 0;
    loop {
        let t = Instant::now();
        let Some(e) = feed.next_epoch().expect("epoch") else {
            break;
        };
        per_epoch.push(t.elapsed().as_secs_f64() * 1e3);
        max_cars = max_cars.max(e.cars.len());
    }
    let episode = run.elapsed().as_secs_f64();
    let t = feed.timings();
    let n = f64::from(t.epochs.max(1));
    let mean_cars = t.vehicle_epochs as f64 / n;
    println!(
        "| network | sim minutes | epochs | mean / max cars | warm-up s | episode wall s | x real time | epoch median ms |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    println!(
        "| {} | {minutes} | {} | {mean_cars:.0} / {max_cars} | {warm:.2} | {episode:.2} | {:.0} | {:.2} |",
        cfg.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        t.epochs,
        minutes * 60.0 / episode,
        median(per_epoch)
    );
    let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3 / n;
    println!();
    println!("| per epoch | ms |");
    println!("|---|---|");
    println!(
        "| SUMO steps (simulationStep round trips) | {:.3} |",
        ms(t.sumo_step)
    );
    println!(
        "| bridge CPU (decode + fleet + epoch) | {:.3} |",
        ms(t.bridge)
    );
    println!(
        "| other round trips (routes, travel times, requests) | {:.3} |",
        ms(t.queries)
    );
    println!(
        "| bridge CPU per 500 vehicles | {:.3} |",
        ms(t.bridge) * 500.0 / mean_cars.max(1.0)
    );
    println!();
    println!("{}", feed.fleet().eta().report().table());
    feed.close().expect("sumo closes");
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    match args.first().map(String::as_str) {
        Some("net") => args[1..].iter().for_each(|p| bench_net(Path::new(p))),
        Some("feed") if args.len() >= 3 => {
            let minutes = args.get(3).and_then(|m| m.parse().ok()).unwrap_or(30.0);
            bench_feed(Path::new(&args[1]), Path::new(&args[2]), minutes);
        }
        _ => eprintln!(
            "usage: bridge net <file.net.xml>... | bridge feed <cfg.sumocfg> <net.xml> [minutes]"
        ),
    }
}
