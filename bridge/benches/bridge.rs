//! Bridge benchmarks (a program, not timed tests): prints tables with medians.
//!
//! `cargo bench -p dreamr-bridge --bench bridge -- net <file.net.xml[.gz]>` times the network
//! parse. Further stages are listed in bridge/README.md.

use std::path::Path;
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
        let net = dreamr_bridge::net::read_net(path).expect("net parses");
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

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    match args.first().map(String::as_str) {
        Some("net") => {
            for p in &args[1..] {
                bench_net(Path::new(p));
            }
        }
        _ => eprintln!("usage: bridge net <file.net.xml>..."),
    }
}
