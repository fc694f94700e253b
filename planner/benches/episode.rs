//! Whole-episode benchmark: one HHP episode of 360 epochs starting with 500 cars (growing to
//! about 1000), agent plus simulator, with the epochs generated beforehand (and timed apart).
//! Goal: at most 2 s per episode.
//!
//! Run: `cargo bench -p dreamr-planner --bench episode` (env: `EPISODE_RUNS`, default 10;
//! `DREAMR_POLICY_CACHE`, else `$DREAMR_CACHE_DIR/policies`, else `.dreamr/policies`).

use std::sync::Arc;
use std::time::Instant;

use dreamr_planner::agent::{AgentConfig, HhpAgent};
use dreamr_planner::dynamics::DroneModel;
use dreamr_planner::feed::{TransitFeed, VecFeed};
use dreamr_planner::global::HhpBounds;
use dreamr_planner::params::Params;
use dreamr_planner::policy::PolicyCache;
use dreamr_planner::sim::{EpisodeSetup, SimRules, run_episode};
use dreamr_planner::synthetic::{SyntheticConfig, SyntheticFeed};
use rand::SeedableRng;

fn main() {
    let runs: u64 = std::env::var("EPISODE_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10);
    let dir = PolicyCache::dir_from_env(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../.dreamr/policies"),
    );
    let set = Arc::new(
        PolicyCache::new(dir)
            .get(&Params::paper(), 0.5, 0.75, &|_| {})
            .unwrap_or_else(|e| panic!("{e}")),
    );
    let bounds = Arc::new(HhpBounds::new(&set));
    let p = set.params().clone();
    let model = DroneModel::new(&p);
    let cfg = SyntheticConfig {
        min_cars: 1000,
        max_cars: 1000,
        ..Default::default()
    };
    let (mut gen_t, mut ep_t, mut steps, mut searches, mut search_t) =
        (Vec::new(), Vec::new(), 0u64, 0usize, 0.0);
    let mut successes = 0;
    for seed in 0..runs {
        let t = Instant::now();
        let mut feed = SyntheticFeed::new(&cfg, seed);
        let header = *feed.header();
        let epochs: Vec<_> = std::iter::from_fn(|| feed.next_epoch().unwrap()).collect();
        gen_t.push(t.elapsed().as_secs_f64());
        let mut feed = VecFeed::new(epochs, header.epoch_duration);
        let rules = SimRules::new(&p).with_goal(header.goal);
        let mut agent = HhpAgent::with_bounds(
            set.clone(),
            bounds.clone(),
            AgentConfig {
                seed,
                ..Default::default()
            },
            header.start,
            header.goal,
        );
        let setup = EpisodeSetup {
            start: header.start,
            max_steps: header.num_epochs,
            trace: false,
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let t = Instant::now();
        let r = run_episode(&mut agent, &mut feed, &setup, &model, &rules, &mut rng).unwrap();
        ep_t.push(t.elapsed().as_secs_f64());
        steps += r.metrics.steps as u64;
        successes += r.metrics.success as u32;
        searches += agent.searches().len();
        search_t += agent.searches().iter().map(|s| s.seconds).sum::<f64>();
    }
    let med = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let worst = ep_t.iter().copied().fold(0.0, f64::max);
    println!("whole HHP episode (500 initial cars, up to 360 epochs), {runs} runs");
    println!(
        "  episode (agent + simulator): median {:.3} s, max {:.3} s (goal <= 2 s)",
        med(&mut ep_t),
        worst
    );
    println!(
        "  generating the epochs:       median {:.3} s",
        med(&mut gen_t)
    );
    println!(
        "  steps per episode {:.0}, successes {successes}/{runs}",
        steps as f64 / runs as f64
    );
    println!(
        "  searches per episode {:.1}, mean search {:.3} ms",
        searches as f64 / runs as f64,
        1e3 * search_t / searches.max(1) as f64
    );
    println!(
        "  per step {:.3} ms",
        1e3 * ep_t.iter().sum::<f64>() / steps.max(1) as f64
    );
}
