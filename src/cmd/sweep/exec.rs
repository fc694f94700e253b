//! `dreamr sweep run`: the configuration resolved and checked, the policies solved, and the
//! shard's pending tasks run on every worker (see `worker.rs`), each result appended to the
//! shard's log as its episode ends.
//!
//! Workers pull tasks alpha by alpha from one counter (a rayon pool of `--jobs` threads);
//! the policy sets of the alphas in flight are loaded once and shared.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::{Context as _, bail};
use dreamr_planner::params::Params;
use dreamr_planner::policy::PolicyCache;
use dreamr_planner::synthetic::SyntheticConfig;
use indicatif::{ProgressBar, ProgressStyle};
use sha2::{Digest as _, Sha256};

use super::config::{self, EpisodeFile, Source, SweepConfig};
use super::method::{Method, MethodName};
use super::store::{Collected, Log, incomplete};
use super::tasks::{self, Shard, ShardArg, Task};
use super::worker::{Exec, PolicyStore, RunsDir};
use crate::cmd::sumo::VersionArgs;

/// A sweep to run, as the command line (or `dreamr tradeoff`) gives it.
#[derive(Debug)]
pub struct RunSpec {
    /// Methods by name (per-beta ones expanded with `betas`).
    pub methods: Vec<MethodName>,
    /// Betas of the per-beta methods; empty: the parameters' `betas`.
    pub betas: Vec<f64>,
    /// Alphas; empty: 9 evenly spaced on [0, 1].
    pub alphas: Vec<f64>,
    /// Episodes per (method, alpha); `None`: every file of an episode directory.
    pub episodes: Option<u32>,
    /// Where the episodes come from.
    pub source: SourceSpec,
    /// Planner parameters (TOML) [default: the paper's].
    pub params: Option<PathBuf>,
    /// Policy cache [default: the project cache].
    pub cache_dir: Option<PathBuf>,
    /// The periodic replanning period (s; 0: event-only; `None`: the fidelity's default).
    pub replan_period: Option<f64>,
    /// The drone-noise and agent seed of episode 0.
    pub sim_seed: u64,
    /// The shard to run [default: the whole sweep].
    pub shard: Option<ShardArg>,
    /// Workers [default: the cores this process may use].
    pub jobs: Option<usize>,
    /// Run the remaining tasks after one fails.
    pub keep_going: bool,
    /// Keep each co-simulation's outputs in `DIR/runs/`.
    pub keep_runs: bool,
    /// Solve the policies and build the network, write the config, and stop.
    pub prepare_only: bool,
    /// The sweep directory.
    pub out: PathBuf,
}

/// Where the episodes come from, before it is resolved.
#[derive(Debug)]
pub enum SourceSpec {
    /// The synthetic grid generator; episode i has seed `seed + i`.
    Synthetic {
        /// Generator settings.
        generator: SyntheticConfig,
        /// Seed of episode 0.
        seed: u64,
    },
    /// DreamrHHP episode files (.json, .json.gz) in a directory.
    Episodes {
        /// The directory.
        dir: PathBuf,
    },
    /// A SUMO network, as `dreamr run --network` takes it.
    Network {
        /// Built-in name or recipe .toml.
        network: String,
        /// Seed of episode 0.
        seed: u64,
        /// Episode length (minutes).
        minutes: f64,
        /// Warm-up (s).
        warmup: f64,
        /// Planner epoch (s).
        epoch: f64,
        /// Waypoint spacing (m).
        waypoint_spacing: f64,
        /// The SUMO version override.
        version: VersionArgs,
    },
}

/// What a run did.
#[derive(Debug)]
pub struct Outcome {
    /// The sweep directory holds every task's result (and `results.jsonl`).
    pub complete: bool,
}

/// The resolved source: what the tasks read their episodes from.
pub(super) enum World {
    Synthetic(SyntheticConfig),
    Episodes(Vec<PathBuf>),
    Network(Box<crate::cmd::run::World>),
}

/// Set by Ctrl-C or SIGTERM: no task starts after it, and co-simulations in flight end after
/// their epoch (their results are dropped; the rerun runs them again).
pub(super) use crate::interrupt::INTERRUPTED;

fn catch_interrupts() {
    crate::interrupt::cooperate(
        "interrupted: finishing the episodes in flight (again to quit at once)",
    );
}

/// Runs (or resumes) a sweep's shard; see the module doc.
pub fn run(spec: &RunSpec) -> anyhow::Result<Outcome> {
    let params = crate::cmd::load_params(spec.params.as_deref())?;
    let shard = match spec.shard {
        None => Shard::ALL,
        Some(ShardArg::Fixed(s)) => s,
        Some(ShardArg::Auto) => {
            tasks::shard_from_env(&|k| std::env::var(k).ok()).map_err(anyhow::Error::msg)?
        }
    };
    let jobs = spec.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    });
    let (cfg, world) = resolve(spec, params)?;
    std::fs::create_dir_all(&spec.out)
        .with_context(|| format!("creating {}", spec.out.display()))?;
    config::write_or_check(&spec.out, &cfg)?;
    let all = tasks::all(&cfg);
    if spec.prepare_only {
        let pool = pool(jobs)?;
        prepare_policies(spec, &cfg, &all, &pool)?;
        eprintln!(
            "prepared {}: {} tasks; the policies are solved",
            spec.out.display(),
            all.len()
        );
        return Ok(Outcome { complete: false });
    }
    let (log, dropped) = Log::open(&spec.out, shard)?;
    if dropped > 0 {
        eprintln!(
            "dropped the last line of the shard's log, cut short by a killed run ({dropped} bytes)"
        );
    }
    let mut found = Collected::default();
    found.read_dir(&spec.out, &cfg)?;
    let mine: Vec<Task> = (all.iter().enumerate())
        .filter(|(k, _)| shard.owns(*k))
        .map(|(_, t)| *t)
        .collect();
    let mut pending: Vec<Task> = mine.iter().filter(|t| !found.has(t)).copied().collect();
    // Run alpha by alpha, so each alpha's policy sets are loaded once (results are sorted
    // canonically whatever the order they end in).
    pending.sort_by(|a, b| a.alpha.total_cmp(&b.alpha).then_with(|| a.cmp_canonical(b)));
    eprintln!(
        "sweep {}: {} tasks ({} methods x {} alphas x {} episodes); shard {shard}: {} tasks, {} done, {} to run on {jobs} worker(s)",
        spec.out.display(),
        all.len(),
        cfg.methods.len(),
        cfg.alphas.len(),
        cfg.episodes,
        mine.len(),
        mine.len() - pending.len(),
        pending.len()
    );
    if !pending.is_empty() {
        let pool = pool(jobs)?;
        prepare_policies(spec, &cfg, &pending, &pool)?;
        execute(spec, &cfg, &world, &log, &pending, &pool, jobs)?;
    }
    drop(log);
    let mut found = Collected::default();
    found.read_dir(&spec.out, &cfg)?;
    let complete = match incomplete("the sweep directory", &found, &cfg) {
        None => {
            let path = found.write_results(&spec.out)?;
            eprintln!(
                "sweep complete: {} results in {} (`dreamr sweep report {} --out DIR` for the \
                 tables and figures)",
                all.len(),
                path.display(),
                spec.out.display()
            );
            true
        }
        Some(why) => {
            eprintln!(
                "shard {shard} done; {why}; the rest are other shards' (`dreamr sweep merge` \
                 once they are done)"
            );
            false
        }
    };
    Ok(Outcome { complete })
}

fn pool(jobs: usize) -> anyhow::Result<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .thread_name(|i| format!("sweep-{i}"))
        .build()
        .context("starting the worker threads")
}

/// The configuration of `spec`, and what its tasks read (SUMO found and the network built
/// for a network source; the files listed and hashed for an episode directory).
fn resolve(spec: &RunSpec, params: Params) -> anyhow::Result<(SweepConfig, World)> {
    let methods = if spec.methods.is_empty() {
        vec![MethodName::Hhp, MethodName::Rhc, MethodName::Direct]
    } else {
        spec.methods.clone()
    };
    let betas = if spec.betas.is_empty() {
        params.betas.clone()
    } else {
        spec.betas.clone()
    };
    let mut alphas = if spec.alphas.is_empty() {
        (0..9).map(|k| f64::from(k) / 8.0).collect()
    } else {
        spec.alphas.clone()
    };
    alphas.sort_by(f64::total_cmp);
    alphas.dedup();
    if let Some(p) = spec.replan_period.filter(|p| !(*p >= 0.0 && p.is_finite())) {
        bail!("--replan-period must be 0 or positive, found {p}");
    }
    let (source, world, episodes) = resolve_source(&spec.source, spec.episodes)?;
    if episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    let cfg = SweepConfig {
        format: config::FORMAT,
        dreamr: env!("CARGO_PKG_VERSION").into(),
        methods: Method::expand(&methods, &betas),
        alphas,
        episodes,
        source,
        sim_seed: spec.sim_seed,
        replan_period: spec.replan_period,
        params,
    };
    Ok((cfg, world))
}

fn resolve_source(
    spec: &SourceSpec,
    episodes: Option<u32>,
) -> anyhow::Result<(Source, World, u32)> {
    let need = |what: &str| {
        episodes.ok_or_else(|| anyhow::anyhow!("--episodes N is needed for a sweep on {what}"))
    };
    Ok(match spec {
        SourceSpec::Synthetic { generator, seed } => (
            Source::Synthetic {
                seed: *seed,
                generator: generator.clone(),
            },
            World::Synthetic(generator.clone()),
            need("the synthetic grid")?,
        ),
        SourceSpec::Episodes { dir } => {
            let mut paths = episode_files(dir)?;
            if let Some(n) = episodes {
                if n as usize > paths.len() {
                    bail!(
                        "--episodes {n}, but {} holds {} episode files",
                        dir.display(),
                        paths.len()
                    );
                }
                paths.truncate(n as usize);
            }
            let files = paths
                .iter()
                .map(|p| hash_file(p))
                .collect::<anyhow::Result<Vec<_>>>()?;
            let n = files.len() as u32;
            (Source::Episodes { files }, World::Episodes(paths), n)
        }
        SourceSpec::Network {
            network,
            seed,
            minutes,
            warmup,
            epoch,
            waypoint_spacing,
            version,
        } => {
            let n = need(&format!("the network {network}"))?;
            if !(*minutes > 0.0 && *epoch > 0.0 && *warmup >= 0.0 && *waypoint_spacing > 0.0) {
                bail!(
                    "--minutes, --epoch and --waypoint-spacing must be positive and --warmup not negative"
                );
            }
            let mut w = crate::cmd::run::world_of(network, version)?;
            if let Some(s) = &w.scenario {
                // Checked once here (the epoch against the step, the warm-up against the end)
                // rather than failing every task.
                let mut probe = dreamr_bridge::sumo_feed::FeedConfig {
                    horizon: minutes * 60.0,
                    ..Default::default()
                };
                crate::cmd::run::apply_scenario(s, (*epoch, *warmup), Some(*seed), &mut probe)?;
            }
            // Made once, before the workers start: every episode starts from the same prior.
            w.eta_prior = Some(crate::cmd::run::eta_prior(&w, *epoch)?);
            let source = Source::Network {
                network: w.name.clone(),
                build_key: w.key.clone(),
                seed: *seed,
                minutes: *minutes,
                warmup: *warmup,
                epoch: *epoch,
                waypoint_spacing: *waypoint_spacing,
            };
            (source, World::Network(Box::new(w)), n)
        }
    })
}

/// The episode files (`*.json`, `*.json.gz`, not solver logs `*-output.json`) of `dir`, in
/// natural name order (`ep-2` before `ep-10`).
fn episode_files(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading the episode directory {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let name = p.file_name().map(|n| n.to_string_lossy().into_owned());
            p.is_file()
                && name.is_some_and(|n| {
                    (n.ends_with(".json") || n.ends_with(".json.gz"))
                        && !n.ends_with("-output.json")
                })
        })
        .collect();
    files.sort_by(|a, b| natural_cmp(&file_name(a), &file_name(b)));
    if files.is_empty() {
        bail!(
            "{} holds no episode files (*.json or *.json.gz)",
            dir.display()
        );
    }
    Ok(files)
}

pub(super) fn file_name(p: &Path) -> String {
    p.file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned())
}

/// Names compared with their digit runs as numbers.
fn natural_cmp(a: &str, b: &str) -> std::cmp::Ordering {
    fn chunks(s: &str) -> Vec<(bool, &str)> {
        let mut out = Vec::new();
        let mut start = 0;
        let bytes = s.as_bytes();
        for i in 1..=bytes.len() {
            if i == bytes.len() || bytes[i].is_ascii_digit() != bytes[start].is_ascii_digit() {
                out.push((bytes[start].is_ascii_digit(), &s[start..i]));
                start = i;
            }
        }
        out
    }
    let (ca, cb) = (chunks(a), chunks(b));
    for (x, y) in ca.iter().zip(&cb) {
        let ord = match (x, y) {
            ((true, p), (true, q)) => {
                let (p, q) = (p.trim_start_matches('0'), q.trim_start_matches('0'));
                p.len().cmp(&q.len()).then_with(|| p.cmp(q))
            }
            ((_, p), (_, q)) => p.cmp(q),
        };
        if ord != std::cmp::Ordering::Equal {
            return ord;
        }
    }
    ca.len().cmp(&cb.len()).then_with(|| a.cmp(b))
}

fn hash_file(path: &Path) -> anyhow::Result<EpisodeFile> {
    let mut f = std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let mut h = Sha256::new();
    std::io::copy(&mut f, &mut h).with_context(|| format!("reading {}", path.display()))?;
    let sha256 = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
    Ok(EpisodeFile {
        name: file_name(path),
        sha256,
    })
}

/// The (alpha, beta) policy sets `tasks` fly with, by alpha.
fn needed_sets(cfg: &SweepConfig, tasks: &[Task]) -> BTreeMap<u64, (f64, Vec<f64>)> {
    let fallback = cfg.fallback_beta();
    let mut out: BTreeMap<u64, (f64, Vec<f64>)> = BTreeMap::new();
    for t in tasks {
        let beta = t.method.policy_beta(fallback);
        let e = out
            .entry(t.alpha.to_bits())
            .or_insert((t.alpha, Vec::new()));
        if !e.1.contains(&beta) {
            e.1.push(beta);
        }
    }
    out
}

fn policy_cache(spec: &RunSpec) -> PolicyCache {
    let dir = spec
        .cache_dir
        .clone()
        .unwrap_or_else(crate::cmd::policy_cache_dir);
    PolicyCache::new(dir)
}

/// Solves (and caches) the policy sets `tasks` need that the cache lacks, one alpha at a
/// time (its betas together), on the worker pool.
fn prepare_policies(
    spec: &RunSpec,
    cfg: &SweepConfig,
    tasks: &[Task],
    pool: &rayon::ThreadPool,
) -> anyhow::Result<()> {
    let cache = policy_cache(spec);
    for (alpha, betas) in needed_sets(cfg, tasks).into_values() {
        let missing: Vec<f64> = (betas.iter())
            .filter(|&&b| !cache.contains(&cfg.params, alpha, b))
            .copied()
            .collect();
        if missing.is_empty() {
            continue;
        }
        let bar = ProgressBar::new(1000);
        bar.set_style(
            ProgressStyle::with_template(&format!(
                "solving policies alpha {alpha} [{{bar:30}}] {{percent}}% {{msg}} {{elapsed}}"
            ))
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        let solved = pool.install(|| {
            cache.build_and_store(&cfg.params, alpha, &missing, &|p| {
                bar.set_position((p.overall * 1000.0) as u64);
                bar.set_message(p.to_string());
            })
        });
        bar.finish_and_clear();
        solved.with_context(|| {
            format!(
                "solving the policies of alpha {alpha}, betas {missing:?} into {}",
                cache.dir().display()
            )
        })?;
    }
    Ok(())
}

fn execute(
    spec: &RunSpec,
    cfg: &SweepConfig,
    world: &World,
    log: &Log,
    pending: &[Task],
    pool: &rayon::ThreadPool,
    jobs: usize,
) -> anyhow::Result<()> {
    let runs = if spec.keep_runs {
        RunsDir::Keep(spec.out.join("runs"))
    } else {
        RunsDir::Scratch(
            tempfile::Builder::new()
                .prefix("dreamr-sweep-")
                .tempdir()
                .context("creating a scratch directory for the co-simulations' outputs")?,
        )
    };
    let exec = Exec {
        cfg,
        world,
        store: PolicyStore {
            cache: policy_cache(spec),
            params: cfg.params.clone(),
            needed: needed_sets(cfg, pending),
            loaded: Mutex::new(Vec::new()),
        },
        log,
        runs,
        keep_going: spec.keep_going,
        halt: AtomicBool::new(false),
    };
    let bar = ProgressBar::new(pending.len() as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:30} {pos}/{len} episodes {elapsed_precise} (ETA {eta}) {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.enable_steady_tick(std::time::Duration::from_millis(500));
    catch_interrupts();
    let next = AtomicUsize::new(0);
    let ran = AtomicUsize::new(0);
    let failures: Mutex<Vec<(Task, anyhow::Error)>> = Mutex::new(Vec::new());
    let started = Instant::now();
    pool.scope(|s| {
        for w in 0..jobs {
            let (exec, next, ran, failures, bar) = (&exec, &next, &ran, &failures, &bar);
            s.spawn(move |_| exec.worker(w, pending, (next, ran), failures, bar));
        }
    });
    bar.finish_and_clear();
    let ran = ran.into_inner();
    let secs = started.elapsed().as_secs_f64();
    if ran > 0 {
        eprintln!(
            "ran {ran} episode(s) in {secs:.1} s on {jobs} worker(s): {:.0} episodes/h, {:.2} s per episode per worker",
            ran as f64 * 3600.0 / secs,
            secs * jobs as f64 / ran as f64
        );
    }
    let failures = failures.into_inner().unwrap_or_else(|e| e.into_inner());
    if INTERRUPTED.load(Ordering::SeqCst) {
        bail!(
            "interrupted: {ran} episode(s) of this run are kept in {}; run the same command again to resume",
            spec.out.join(super::store::LOG_DIR).display()
        );
    }
    if let Some((task, first)) = failures.into_iter().next() {
        let rest = pending.len() - ran;
        return Err(first.context(format!(
            "{}: the sweep stopped with {rest} of this run's {} episode(s) not done ({} kept); \
             run the same command again to retry them{}",
            task.describe(),
            pending.len(),
            ran,
            if spec.keep_going {
                ""
            } else {
                ", or add --keep-going to run the others past a failure"
            }
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::natural_cmp;

    #[test]
    fn natural_order_compares_numbers_as_numbers() {
        let mut v = vec![
            "ep-10.json",
            "ep-2.json",
            "ep-1.json",
            "ep-02.json",
            "a.json",
        ];
        v.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(
            v,
            [
                "a.json",
                "ep-1.json",
                "ep-02.json",
                "ep-2.json",
                "ep-10.json"
            ]
        );
    }
}
