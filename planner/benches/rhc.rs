//! RHC epoch-solve benchmark: the receding-horizon program of `dreamr_planner::rhc` solved at
//! every epoch of seeded constrained and unconstrained flights (the drone stepped with the
//! planned first control and the model's noise), against the goal of at most 1 ms median per
//! solve (N = 20: about 140 variables, 22 cones), next to a fresh setup of the same program per
//! solve (what the cached structure saves).
//!
//! Run: `cargo bench -p dreamr-planner --bench rhc` (env: `RHC_FLIGHTS`, default 200).

use std::time::Instant;

use dreamr_planner::dynamics::{DroneModel, DroneState};
use dreamr_planner::params::{Fidelity, Params};
use dreamr_planner::rhc::{Rhc, RhcConfig};
use rand::{Rng, SeedableRng};

/// This thread's CPU time in seconds (Linux schedstat), so that the other jobs of a shared
/// machine do not count; the wall clock where it is missing.
fn cpu_clock() -> f64 {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").unwrap_or_default();
    match text
        .split_whitespace()
        .next()
        .and_then(|ns| ns.parse::<u64>().ok())
    {
        Some(ns) => ns as f64 * 1e-9,
        None => f64::NAN,
    }
}

fn percentile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// Solve times (s) of every epoch of `flights` seeded flights; `fresh`: a new controller per
/// solve (setup included).
fn run(p: &Params, flights: u64, fresh: bool) -> (Vec<f64>, Vec<u32>, usize, f64) {
    let cpu0 = cpu_clock();
    let model = DroneModel::new(p);
    let mut rhc = Rhc::new(RhcConfig::new(p, 0.5));
    let (mut times, mut iters, mut failures) = (Vec::new(), Vec::new(), 0);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for f in 0..flights {
        let angle: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        let dist: f64 = rng.random_range(300.0..3000.0);
        let target = [dist * angle.cos(), dist * angle.sin()];
        // Half connections (ETA 1.3 to 2.5 x the straight cruise time), half goal flights.
        let mut tau = (f % 2 == 0).then(|| rng.random_range(1.3..2.5) * (dist / 10.0 + 10.0));
        let mut s = DroneState::at_rest([0.0, 0.0]);
        for _ in 0..400 {
            if tau.is_some_and(|t| t < p.timestep) {
                break;
            }
            let rel = s.relative_to(target);
            if tau.is_none() && model.in_success_set(&rel) {
                break;
            }
            if fresh {
                rhc = Rhc::new(RhcConfig::new(p, 0.5));
            }
            let t = Instant::now();
            let sol = rhc.solve(&s, target, tau);
            times.push(t.elapsed().as_secs_f64());
            let u = match sol {
                Ok(sol) => {
                    iters.push(sol.iterations);
                    sol.accel
                }
                Err(_) => {
                    failures += 1;
                    [0.0, 0.0]
                }
            };
            s = model.step_noisy(&s, u, &mut rng);
            tau = tau.map(|t| t - p.timestep);
        }
    }
    let cpu = (cpu_clock() - cpu0) / times.len().max(1) as f64;
    (times, iters, failures, cpu)
}

fn main() {
    let flights: u64 = std::env::var("RHC_FLIGHTS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(200);
    let goal_ms = 1.0;
    println!(
        "| formulation | setup | solves | median ms | p90 ms | max ms | CPU ms per epoch (mean, incl. stepping) | iterations (median) | failed | goal / median |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (name, fidelity) in [
        ("paper (corrected)", Fidelity::Corrected),
        ("dreamrhhp-v0.2", Fidelity::DreamrV02),
    ] {
        let p = Params {
            fidelity,
            ..Params::paper()
        };
        let mut medians = Vec::new();
        // Alternate cached and fresh runs, so both see the same machine load.
        for fresh in [false, true, false, true] {
            let n = if fresh { flights / 4 } else { flights };
            let (mut t, mut it, failed, cpu) = run(&p, n.max(1), fresh);
            let solves = t.len();
            let med = percentile(&mut t, 0.5) * 1e3;
            let p90 = percentile(&mut t, 0.9) * 1e3;
            let max = percentile(&mut t, 1.0) * 1e3;
            let it_med = {
                it.sort_unstable();
                it.get(it.len() / 2).copied().unwrap_or(0)
            };
            println!(
                "| {name} | {} | {solves} | {med:.3} | {p90:.3} | {max:.3} | {:.3} | {it_med} | {failed} | {:.1}x |",
                if fresh { "fresh per solve" } else { "cached" },
                cpu * 1e3,
                goal_ms / med
            );
            medians.push((fresh, med));
        }
        let cached: Vec<f64> = medians.iter().filter(|m| !m.0).map(|m| m.1).collect();
        let fresh: Vec<f64> = medians.iter().filter(|m| m.0).map(|m| m.1).collect();
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        println!(
            "| {name} | fresh / cached | | {:.2}x | | | | | | |",
            mean(&fresh) / mean(&cached)
        );
    }
}
