//! The paper's Table 1: global-layer timings on fixed-size synthetic episodes.
//!
//! For |V| = 1000, 2000, 5000, 10000 route waypoints (|V| / 10 cars of 10 waypoints, all present
//! at epoch 0), each run builds the graph from epoch 0 ("setup"), runs the HHP agent's first
//! search, then drives the agent through the first 25% of the episode (90 epochs) in the
//! simulator and times every search it makes. Printed beside the paper's figures (Julia, 6-core
//! 3.7 GHz). Edge weights are HHP's value functions (full-size policies, alpha 0.5, beta 0.75,
//! from the policy cache, solved on first use).
//!
//! Times are this thread's CPU time (Linux schedstat), because the benchmark machine is shared;
//! `TABLE1_WALL=1` uses the wall clock instead.
//!
//! Run: `cargo bench -p dreamr-planner --bench table1` (env: `TABLE1_RUNS`, default 100;
//! `TABLE1_SIZES`, e.g. `1000,10000`; `TABLE1_EPOCHS`, default all of the first 25%; `DREAMR_POLICY_CACHE`, else `$DREAMR_CACHE_DIR/policies`, else `.dreamr/policies`).

use std::sync::Arc;
use std::time::Instant;

use dreamr_planner::agent::{AgentConfig, HhpAgent};
use dreamr_planner::dynamics::DroneModel;
use dreamr_planner::feed::TransitFeed;
use dreamr_planner::global::{Graph, HhpBounds};
use dreamr_planner::params::Params;
use dreamr_planner::policy::{PolicyCache, PolicySet};
use dreamr_planner::sim::{Agent, Drone, SimRules, StepView, step};
use dreamr_planner::synthetic::{SyntheticConfig, SyntheticFeed};
use rand::SeedableRng;

/// The paper's rows: |V|, setup ms, first search ms, 25% searches range ms.
const PAPER: [(u32, f64, f64, &str); 4] = [
    (1000, 0.98, 1.81, "0.3-0.9"),
    (2000, 2.02, 8.19, "1-5"),
    (5000, 4.97, 175.0, "5-25"),
    (10000, 9.61, 610.0, "30-75"),
];

struct Run {
    setup: f64,
    first: f64,
    later: Vec<f64>,
    expansions: usize,
    counts: dreamr_planner::global::astar::Counts,
}

/// This thread's CPU time in seconds (Linux schedstat, nanoseconds), so that a loaded machine
/// (2 cores shared by several jobs) does not count run-queue waits; the wall clock elsewhere.
fn cpu_clock() -> f64 {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").unwrap_or_default();
    match text
        .split_whitespace()
        .next()
        .and_then(|ns| ns.parse::<u64>().ok())
    {
        Some(ns) => ns as f64 * 1e-9,
        None => wall_clock(),
    }
}

fn wall_clock() -> f64 {
    static START: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
    START.get_or_init(Instant::now).elapsed().as_secs_f64()
}

fn use_wall() -> bool {
    std::env::var_os("TABLE1_WALL").is_some()
}

fn clock() -> f64 {
    if use_wall() {
        wall_clock()
    } else {
        cpu_clock()
    }
}

fn env_or<T: std::str::FromStr>(key: &str, default: T) -> T {
    std::env::var(key)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn policies() -> Arc<PolicySet> {
    let dir = PolicyCache::dir_from_env(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../.dreamr/policies"),
    );
    eprintln!(
        "policies: {} (solved on first use, about a minute)",
        dir.display()
    );
    let set = PolicyCache::new(dir).get(&Params::paper(), 0.5, 0.75, &|_| {});
    Arc::new(set.unwrap_or_else(|e| panic!("policy set: {e}")))
}

fn one_run(set: &Arc<PolicySet>, bounds: &Arc<HhpBounds>, size: u32, seed: u64) -> Run {
    let cfg = SyntheticConfig::fixed_size(size / 10, 10);
    let mut feed = SyntheticFeed::new(&cfg, seed);
    let header = *feed.header();
    let mut prev = feed.next_epoch().unwrap().unwrap();
    // Setup as in the reference's setup_graph: the vertex arena from epoch 0.
    let t = clock();
    let mut g = Graph::new(header.goal);
    g.update(&prev);
    let setup = clock() - t;
    std::hint::black_box(&g);
    let mut agent = HhpAgent::with_bounds(
        set.clone(),
        bounds.clone(),
        AgentConfig {
            seed,
            ..Default::default()
        },
        header.start,
        header.goal,
    )
    .with_search_clock(clock);
    agent.observe(&prev);
    let p = set.params();
    let (model, rules) = (DroneModel::new(p), SimRules::new(p).with_goal(header.goal));
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut drone = Drone::at_rest(header.start);
    // TABLE1_EPOCHS caps the epochs driven (1 = first search only, for profiling).
    let quarter = (header.num_epochs / 4).min(env_or("TABLE1_EPOCHS", u32::MAX).max(1));
    for _ in 0..quarter {
        let action = agent.act(&drone.state, drone.riding.as_deref());
        let Some(cur) = feed.next_epoch().unwrap() else {
            break;
        };
        let out = step(
            &mut drone,
            &action,
            &StepView {
                prev: &prev,
                cur: &cur,
                next: None,
            },
            &model,
            &rules,
            &mut rng,
        );
        if out.at_goal {
            break;
        }
        agent.observe(&cur);
        prev = cur;
    }
    let s = agent.searches();
    Run {
        setup,
        first: s[0].seconds,
        later: s[1..].iter().map(|r| r.seconds).collect(),
        expansions: s[0].expansions,
        counts: s[0].counts,
    }
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn main() {
    let runs: u64 = env_or("TABLE1_RUNS", 100);
    let sizes: Vec<u32> = std::env::var("TABLE1_SIZES")
        .ok()
        .map(|s| s.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .unwrap_or_else(|| PAPER.iter().map(|r| r.0).collect());
    let set = policies();
    let bounds = Arc::new(HhpBounds::new(&set));
    let what = if use_wall() {
        "wall clock"
    } else {
        "thread CPU time"
    };
    println!(
        "Table 1, {what} (schedstat CPU time is tick-quantised: read its means, not quantiles)"
    );
    println!(
        "Table 1 (ms, mean of {runs} runs; 25% searches: p10-p90 [median]; ratio = paper / ours)"
    );
    println!(
        "{:>6} {:>7} | {:>7} {:>6} | {:>8} {:>6} {:>6} {:>6} | {:>7} {:>17} {:>8} | {:>6}",
        "|V|",
        "|V|^2",
        "setup",
        "paper",
        "1st",
        "median",
        "paper",
        "ratio",
        "25% mean",
        "p10-p90 [median]",
        "paper",
        "expand"
    );
    for size in sizes {
        let results: Vec<Run> = (0..runs)
            .map(|seed| one_run(&set, &bounds, size, seed))
            .collect();
        let ms =
            |f: &dyn Fn(&Run) -> f64| results.iter().map(f).map(|x| 1e3 * x).collect::<Vec<f64>>();
        let setup = ms(&|r| r.setup);
        let mut first = ms(&|r| r.first);
        let mut later: Vec<f64> = results
            .iter()
            .flat_map(|r| r.later.iter().map(|x| 1e3 * x))
            .collect();
        let paper = PAPER.iter().find(|r| r.0 == size);
        let (pset, pfirst, prange) = paper.map_or((f64::NAN, f64::NAN, "-"), |r| (r.1, r.2, r.3));
        let first_mean = mean(&first);
        println!(
            "{:>6} {:>7.0e} | {:>7.3} {:>6.2} | {:>8.3} {:>6.3} {:>6.1} {:>5.1}x | {:>7.3} {:>7.3}-{:<7.3} [{:.3}] {:>8} | {:>6.0}",
            size,
            (size as f64).powi(2),
            mean(&setup),
            pset,
            first_mean,
            quantile(&mut first, 0.5),
            pfirst,
            pfirst / first_mean,
            mean(&later),
            quantile(&mut later, 0.1),
            quantile(&mut later, 0.9),
            quantile(&mut later, 0.5),
            prange,
            results.iter().map(|r| r.expansions as f64).sum::<f64>() / results.len() as f64,
        );
        if std::env::var_os("TABLE1_COUNTS").is_some() {
            let avg = |f: &dyn Fn(&Run) -> usize| {
                results.iter().map(f).sum::<usize>() as f64 / results.len() as f64
            };
            println!(
                "        first search work: {:.0} pushes, {:.0} groups enumerated, {:.0} refined, {:.0} priced",
                avg(&|r| r.counts.pushes),
                avg(&|r| r.counts.groups),
                avg(&|r| r.counts.refined),
                avg(&|r| r.counts.priced)
            );
        }
    }
}
