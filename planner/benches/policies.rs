//! Benchmark program for the local layer: full-size policy build, file load and online actions.
//!
//! Run with `cargo bench -p dreamr-planner --bench policies` (add `-- --quick` for fewer online
//! repetitions). Prints a table of medians next to the goals and the paper's figure.

use dreamr_planner::dynamics::DroneState;
use dreamr_planner::params::Params;
use dreamr_planner::policy::PolicyCache;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Peak resident memory of this process (Linux), in MB.
fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// CPU seconds (user + system) used by this process so far (Linux, 10 ms resolution).
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // Fields after the parenthesised command name; utime and stime are the 12th and 13th.
    let rest = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    let field = |i: usize| f.get(i).and_then(|x| x.parse::<f64>().ok());
    field(11)
        .zip(field(12))
        .map_or(f64::NAN, |(u, s)| (u + s) / 100.0)
}

/// Median wall seconds of `f` over `n` calls, and the mean CPU seconds per call (the machine
/// may be shared: CPU time shows the cost without the waiting).
fn time_each(n: usize, mut f: impl FnMut(usize)) -> (f64, f64) {
    let cpu0 = cpu_seconds();
    let times: Vec<f64> = (0..n)
        .map(|i| {
            let t = Instant::now();
            f(i);
            t.elapsed().as_secs_f64()
        })
        .collect();
    (median(times), (cpu_seconds() - cpu0) / n as f64)
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default()
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let params = Params::paper();
    let alpha = 0.5;
    let threads = rayon::current_num_threads();
    let dir = tempfile::tempdir().expect("temp dir");
    let cache = PolicyCache::new(dir.path());

    let t = Instant::now();
    let cpu0 = cpu_seconds();
    let sets = cache
        .build_and_store(&params, alpha, &params.betas, &|_| {})
        .expect("build");
    let build_s = t.elapsed().as_secs_f64();
    let build_cpu = cpu_seconds() - cpu0;
    let rss = peak_rss_mb().unwrap_or(f64::NAN);
    let stats = sets[0].stats();
    let beta = params.betas[2];
    drop(sets);

    let loads = if quick { 3 } else { 7 };
    let (load_s, _) = time_each(loads, |_| {
        let set = cache
            .get(&params, alpha, beta, &|_| panic!("must be cached"))
            .expect("load");
        std::hint::black_box(set.horizon());
    });
    let set = cache.get(&params, alpha, beta, &|_| {}).expect("load");

    let reps = if quick { 500 } else { 5000 };
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let states: Vec<(DroneState, f64)> = (0..reps)
        .map(|i| {
            let f = i as f64 / reps as f64;
            let s = DroneState {
                pos: [-2500.0 + 4000.0 * f, 1500.0 - 2000.0 * f],
                vel: [3.0 * f, -2.0],
            };
            (s, 60.0 + 300.0 * f)
        })
        .collect();
    let cf = time_each(reps, |i| {
        let (s, tau) = states[i];
        std::hint::black_box(set.cf_action(&s, [0.0, 0.0], tau, Some(2.5), &mut rng));
    });
    let cf_far = time_each(reps, |i| {
        let (s, _) = states[i];
        std::hint::black_box(set.cf_action(&s, [0.0, 0.0], 900.0, None, &mut rng));
    });
    let uf = time_each(reps, |i| {
        std::hint::black_box(set.uf_action(&states[i].0, [0.0, 0.0], &mut rng));
    });
    let ride = time_each(reps, |i| {
        std::hint::black_box(set.ride_action(states[i].1, None, &mut rng));
    });
    let edge = time_each(reps, |i| {
        let (s, tau) = states[i];
        std::hint::black_box(set.cf_edge_cost(&s, [0.0, 0.0], tau, Some(2.5)));
    });
    let expected = time_each(reps, |i| {
        let (s, tau) = states[i];
        let eta = dreamr_planner::policy::EtaForecast::observed(tau, Some(2.5), 2.5);
        std::hint::black_box(set.cf_expected_cost(&s, [0.0, 0.0], tau, &eta));
    });

    println!(
        "local layer benchmark: full-size policies (19x19x9x9 grid, K = 100, 49 controls, 20 samples), alpha {alpha}, {threads} threads, load average {}",
        load_average()
    );
    println!(
        "table entries {} ({:.0} MB), UF sweeps {} (residual {:.2e})",
        stats.table_entries,
        stats.table_entries as f64 * 6.0 / 1e6,
        stats.uf_sweeps,
        stats.uf_residual
    );
    println!(
        "build stages: sampling {:.1} s, CF {:.1} s, UF {:.1} s, saving {:.1} s",
        stats.sampling_seconds,
        stats.cf_seconds,
        stats.uf_seconds,
        build_s - stats.seconds
    );
    println!();
    println!("| what | median (wall) | CPU per call | goal | goal / median | paper |");
    println!("|---|---|---|---|---|---|");
    println!(
        "| build 1 alpha (pre-abort, out-of-horizon, 4 betas, UF), one run | {build_s:.1} s | {build_cpu:.1} s | 60 s | {:.1}x | - |",
        60.0 / build_s
    );
    println!(
        "| peak memory of the build | {rss:.0} MB | - | 2048 MB | {:.1}x | - |",
        2048.0 / rss
    );
    println!(
        "| load one policy set ({loads} runs) | {:.1} ms | - | 1000 ms | {:.0}x | - |",
        load_s * 1e3,
        1.0 / load_s
    );
    for (name, (s, c)) in [
        ("CF action (D-mixture + ABORT)", cf),
        ("CF action, out of horizon", cf_far),
        ("UF action", uf),
        ("ride action", ride),
        ("CF edge cost (-V)", edge),
        ("CF expected cost", expected),
    ] {
        println!(
            "| {name} ({reps} runs) | {:.1} us | {:.1} us | 100 us | {:.1}x | 5 ms: {:.0}x faster |",
            s * 1e6,
            c * 1e6,
            100e-6 / s,
            5e-3 / s
        );
    }
}
