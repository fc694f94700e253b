//! A sweep's tasks (one episode of one method at one alpha), their canonical order, their
//! seeds and their split into shards.
//!
//! Every seed of a task is a function of the sweep's seeds and the task's own indices, never of
//! the order in which workers or shards ran it, so a task gives the same result in any run,
//! shard or worker; each task makes its own RNGs from them.

use std::cmp::Ordering;
use std::str::FromStr;

use super::config::{Source, SweepConfig};
use super::method::Method;

/// One episode of one method at one alpha.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Task {
    /// The method.
    pub method: Method,
    /// The energy weight.
    pub alpha: f64,
    /// The episode index, from 0.
    pub episode: u32,
}

impl Task {
    /// The canonical order: method, then alpha, then episode.
    pub fn cmp_canonical(&self, other: &Task) -> Ordering {
        self.method
            .cmp_canonical(&other.method)
            .then_with(|| self.alpha.total_cmp(&other.alpha))
            .then_with(|| self.episode.cmp(&other.episode))
    }

    /// A totally ordered key of the task (the canonical order).
    pub fn key(&self) -> TaskKey {
        TaskKey(*self)
    }

    /// `hhp beta 0.75, alpha 0.5, episode 3`, for messages.
    pub fn describe(&self) -> String {
        let m = match self.method.beta {
            Some(b) => format!("{} beta {b}", self.method.method.spec().name),
            None => self.method.method.spec().name.to_owned(),
        };
        format!("{m}, alpha {}, episode {}", self.alpha, self.episode)
    }
}

/// A [`Task`] ordered canonically (for sorted maps).
#[derive(Debug, Clone, Copy)]
pub struct TaskKey(pub Task);

impl PartialEq for TaskKey {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for TaskKey {}
impl PartialOrd for TaskKey {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for TaskKey {
    fn cmp(&self, other: &Self) -> Ordering {
        self.0.cmp_canonical(&other.0)
    }
}

/// Every task of the sweep, in canonical order.
pub fn all(cfg: &SweepConfig) -> Vec<Task> {
    let mut out = Vec::new();
    for &method in &cfg.methods {
        for &alpha in &cfg.alphas {
            out.extend((0..cfg.episodes).map(|episode| Task {
                method,
                alpha,
                episode,
            }));
        }
    }
    out.sort_by(Task::cmp_canonical);
    out
}

/// The seed of episode `i` of a seeded source (the generator's, or SUMO's and the drawn
/// start and goal's): `seed + i`, as `dreamr grid` / `dreamr simulate` number their episodes.
pub fn episode_seed(source: &Source, episode: u32) -> Option<u64> {
    match source {
        Source::Synthetic { seed, .. } | Source::Network { seed, .. } => {
            Some(seed.wrapping_add(u64::from(episode)))
        }
        Source::Episodes { .. } => None,
    }
}

/// The seed of a task's own drone-noise and agent RNGs: `base + episode`, so every method and
/// alpha of an episode flies it with the same random numbers (common random numbers: their
/// differences are the methods', not the noise's), as `dreamr simulate` numbers its episodes;
/// a task's result is still a function of its own indices alone.
pub fn sim_seed(base: u64, task: &Task) -> u64 {
    base.wrapping_add(u64::from(task.episode))
}

/// One shard of a sweep: the tasks whose canonical index is `index` modulo `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// From 0.
    pub index: u32,
    /// Shards in all.
    pub count: u32,
}

impl Shard {
    /// The whole sweep.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// A shard, checked.
    pub fn new(index: u32, count: u32) -> Result<Shard, String> {
        if count == 0 {
            return Err("a sweep has at least one shard (N >= 1)".into());
        }
        if index >= count {
            return Err(format!(
                "shard {index} of {count} does not exist: shards are numbered from 0 to {} \
                 (0-based, like JOB_COMPLETION_INDEX and SLURM_ARRAY_TASK_ID with --array=0-{})",
                count - 1,
                count - 1
            ));
        }
        Ok(Shard { index, count })
    }

    /// Whether the task at canonical index `k` is this shard's.
    pub fn owns(&self, k: usize) -> bool {
        k % self.count as usize == self.index as usize
    }

    /// The file name of its results log.
    pub fn log_name(&self) -> String {
        format!("shard-{}-of-{}.jsonl", self.index, self.count)
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// `--shard`: `I/N`, or `auto` to read it from the job scheduler's environment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShardArg {
    /// `I/N`.
    Fixed(Shard),
    /// From `SLURM_ARRAY_TASK_ID` / `JOB_COMPLETION_INDEX` (see [`shard_from_env`]).
    Auto,
}

impl FromStr for ShardArg {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        if s.trim() == "auto" {
            return Ok(ShardArg::Auto);
        }
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("expected I/N (e.g. 0/4) or auto, found {s:?}"))?;
        let num = |v: &str| {
            v.trim()
                .parse::<u32>()
                .map_err(|_| format!("expected I/N with whole numbers, found {s:?}"))
        };
        Shard::new(num(i)?, num(n)?).map(ShardArg::Fixed)
    }
}

/// The variable that gives the shard count to a Kubernetes Indexed Job (Kubernetes sets only
/// `JOB_COMPLETION_INDEX`; the Job sets this one to its `completions`).
pub const SHARD_COUNT_VAR: &str = "DREAMR_SHARD_COUNT";

/// The shard of `--shard auto`, from the environment `var` reads:
/// * Slurm job arrays: `SLURM_ARRAY_TASK_ID`, `SLURM_ARRAY_TASK_COUNT`, and
///   `SLURM_ARRAY_TASK_MIN` / `SLURM_ARRAY_TASK_STEP` when set (so `--array=1-8` and
///   `--array=0-14:2` work too);
/// * Kubernetes Indexed Jobs: `JOB_COMPLETION_INDEX` and [`SHARD_COUNT_VAR`].
pub fn shard_from_env(var: &dyn Fn(&str) -> Option<String>) -> Result<Shard, String> {
    let num = |name: &str| -> Result<Option<u64>, String> {
        match var(name) {
            None => Ok(None),
            Some(v) => v
                .trim()
                .parse::<u64>()
                .map(Some)
                .map_err(|_| format!("{name}={v:?} is not a whole number")),
        }
    };
    let small = |v: u64, what: &str| {
        u32::try_from(v).map_err(|_| format!("{what} {v} is too large for a shard number"))
    };
    if let Some(id) = num("SLURM_ARRAY_TASK_ID")? {
        let count = num("SLURM_ARRAY_TASK_COUNT")?.ok_or(
            "SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not (Slurm sets both for \
             a job array; give --shard I/N otherwise)",
        )?;
        let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
        let step = num("SLURM_ARRAY_TASK_STEP")?.unwrap_or(1).max(1);
        let offset = id
            .checked_sub(min)
            .filter(|o| o % step == 0)
            .ok_or(format!(
                "SLURM_ARRAY_TASK_ID {id} is not in the array starting at {min} with step {step}"
            ))?;
        return Shard::new(
            small(offset / step, "the array index")?,
            small(count, "count")?,
        )
        .map_err(|e| format!("from Slurm's variables: {e}"));
    }
    if let Some(index) = num("JOB_COMPLETION_INDEX")? {
        let count = num(SHARD_COUNT_VAR)?.ok_or(format!(
            "JOB_COMPLETION_INDEX is set but {SHARD_COUNT_VAR} is not: set it to the Job's \
             `completions` (see docs/cluster/sweep-job.yaml)"
        ))?;
        return Shard::new(
            small(index, "JOB_COMPLETION_INDEX")?,
            small(count, "count")?,
        )
        .map_err(|e| format!("from JOB_COMPLETION_INDEX and {SHARD_COUNT_VAR}: {e}"));
    }
    Err(format!(
        "--shard auto found no shard in the environment: it reads SLURM_ARRAY_TASK_ID and \
         SLURM_ARRAY_TASK_COUNT (a Slurm job array) or JOB_COMPLETION_INDEX and \
         {SHARD_COUNT_VAR} (a Kubernetes Indexed Job); give --shard I/N otherwise"
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cmd::sweep::method::MethodName;

    fn task(beta: Option<f64>, alpha: f64, episode: u32) -> Task {
        let method = match beta {
            Some(_) => MethodName::Hhp,
            None => MethodName::Direct,
        };
        Task {
            method: Method { method, beta },
            alpha,
            episode,
        }
    }

    #[test]
    fn sim_seeds_are_the_episodes_and_shared_by_its_methods_and_alphas() {
        let t = task(Some(0.75), 0.5, 3);
        assert_eq!(sim_seed(15, &t), 18, "as dreamr simulate: seed + i");
        for o in [
            task(Some(0.95), 0.5, 3),
            task(None, 0.5, 3),
            task(Some(0.75), 1.0, 3),
        ] {
            assert_eq!(sim_seed(15, &t), sim_seed(15, &o), "{o:?}");
        }
        assert_ne!(sim_seed(15, &t), sim_seed(15, &task(Some(0.75), 0.5, 4)));
        assert_eq!(sim_seed(u64::MAX, &t), 2, "wraps");
    }

    #[test]
    fn shards_partition_the_tasks() {
        for count in 1..6 {
            let mut seen = vec![0; 23];
            for index in 0..count {
                let s = Shard::new(index, count).unwrap();
                for (k, n) in seen.iter_mut().enumerate() {
                    if s.owns(k) {
                        *n += 1;
                    }
                }
            }
            assert!(seen.iter().all(|&n| n == 1), "{count}: {seen:?}");
        }
    }

    #[test]
    fn shard_arguments_parse_and_say_what_is_wrong() {
        assert_eq!(
            "2/4".parse::<ShardArg>(),
            Ok(ShardArg::Fixed(Shard { index: 2, count: 4 }))
        );
        assert_eq!("auto".parse::<ShardArg>(), Ok(ShardArg::Auto));
        let e = "4/4".parse::<ShardArg>().unwrap_err();
        assert!(e.contains("numbered from 0 to 3"), "{e}");
        assert!("x".parse::<ShardArg>().is_err() && "1/0".parse::<ShardArg>().is_err());
    }

    #[test]
    fn shard_auto_reads_slurm_and_kubernetes() {
        let env = |pairs: &'static [(&'static str, &'static str)]| {
            move |k: &str| {
                pairs
                    .iter()
                    .find(|(n, _)| *n == k)
                    .map(|(_, v)| v.to_string())
            }
        };
        let slurm = env(&[
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_COUNT", "8"),
        ]);
        assert_eq!(shard_from_env(&slurm), Ok(Shard { index: 3, count: 8 }));
        let from_one = env(&[
            ("SLURM_ARRAY_TASK_ID", "8"),
            ("SLURM_ARRAY_TASK_COUNT", "8"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
        ]);
        assert_eq!(shard_from_env(&from_one), Ok(Shard { index: 7, count: 8 }));
        let stepped = env(&[
            ("SLURM_ARRAY_TASK_ID", "4"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_STEP", "2"),
        ]);
        assert_eq!(shard_from_env(&stepped), Ok(Shard { index: 2, count: 4 }));
        let k8s = env(&[("JOB_COMPLETION_INDEX", "0"), ("DREAMR_SHARD_COUNT", "5")]);
        assert_eq!(shard_from_env(&k8s), Ok(Shard { index: 0, count: 5 }));
        let e = shard_from_env(&env(&[("JOB_COMPLETION_INDEX", "0")])).unwrap_err();
        assert!(e.contains("DREAMR_SHARD_COUNT"), "{e}");
        let e = shard_from_env(&env(&[])).unwrap_err();
        assert!(
            e.contains("SLURM_ARRAY_TASK_ID") && e.contains("--shard I/N"),
            "{e}"
        );
    }
}
