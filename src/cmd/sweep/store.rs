//! A sweep's results on disk.
//!
//! * `DIR/log/shard-I-of-N.jsonl`: the log of one shard's runs, a JSON line appended (one
//!   `write`) as each episode ends. A killed run loses only the episodes in flight; a line cut
//!   short by the kill is dropped when the shard runs again. The file is locked while a run
//!   writes it, so two runs of the same shard cannot interleave their lines.
//! * `DIR/results.jsonl`: every task's line in canonical order, written (atomically) once the
//!   logs hold every task; the same bytes whatever the shards, workers or interruptions.
//!
//! A line is kept as the bytes its run wrote: the results are those bytes sorted, never a
//! re-serialisation.

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{Read as _, Seek as _, SeekFrom, Write as _};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::{Context as _, bail};
use dreamr_planner::feed::Vec2;
use dreamr_planner::sim::Metrics;

use super::config::{SweepConfig, write_atomic};
use super::method::{Method, MethodName};
use super::tasks::{Shard, Task, TaskKey};

/// The canonical results of a complete sweep.
pub const RESULTS_FILE: &str = "results.jsonl";
/// The directory of the shards' logs.
pub const LOG_DIR: &str = "log";

/// One task's result: one JSON line.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Record {
    /// The method.
    pub method: MethodName,
    /// Its beta (`null` for a method without one).
    pub beta: Option<f64>,
    /// The energy weight.
    pub alpha: f64,
    /// The episode index.
    pub episode: u32,
    /// The seed of the episode (generator, or SUMO and start/goal); absent for episode files.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub episode_seed: Option<u64>,
    /// The episode file, for a sweep over episode files.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub episode_file: Option<String>,
    /// The seed of the drone's noise and the agent's RNG.
    pub sim_seed: u64,
    /// The episode's metrics.
    #[serde(flatten)]
    pub metrics: Metrics,
    /// What a co-simulation adds, for a sweep on a SUMO network.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cosim: Option<CosimExtras>,
}

/// The co-simulation's own figures of an episode on a SUMO network.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CosimExtras {
    /// Drone start (planner frame, m).
    pub start: Vec2,
    /// Drone goal.
    pub goal: Vec2,
    /// Rides taken.
    pub rides: u32,
    /// Metres ridden.
    pub ridden_m: f64,
    /// Ridden cars that left the network under the drone.
    pub cars_lost: u32,
}

impl Record {
    /// The task this line is the result of.
    pub fn task(&self) -> Task {
        Task {
            method: Method {
                method: self.method,
                beta: self.beta,
            },
            alpha: self.alpha,
            episode: self.episode,
        }
    }

    /// The line (no newline).
    pub fn to_line(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }
}

/// A shard's log, open for appending and locked against a second writer.
#[derive(Debug)]
pub struct Log {
    path: PathBuf,
    file: Mutex<File>,
}

impl Log {
    /// Opens (creates) the log of `shard` in `dir`, locks it, and drops a last line cut short
    /// by a killed run; returns the log and how many bytes were dropped.
    pub fn open(dir: &Path, shard: Shard) -> anyhow::Result<(Log, usize)> {
        let logs = dir.join(LOG_DIR);
        std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
        let path = logs.join(shard.log_name());
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .with_context(|| format!("opening {}", path.display()))?;
        if !try_lock(&file).with_context(|| format!("locking {}", path.display()))? {
            bail!(
                "another `dreamr sweep run` is writing shard {shard} of {} (it holds the lock \
                 on {}): wait for it to end or stop it",
                dir.display(),
                path.display()
            );
        }
        let mut bytes = Vec::new();
        file.read_to_end(&mut bytes)
            .with_context(|| format!("reading {}", path.display()))?;
        let whole = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        let dropped = bytes.len() - whole;
        if dropped > 0 {
            file.set_len(whole as u64)
                .with_context(|| format!("dropping the cut last line of {}", path.display()))?;
        }
        file.seek(SeekFrom::End(0))
            .with_context(|| format!("seeking in {}", path.display()))?;
        Ok((
            Log {
                path,
                file: Mutex::new(file),
            },
            dropped,
        ))
    }

    /// Appends one line in a single write, so a kill leaves at most one partial line.
    pub fn append(&self, line: &str) -> anyhow::Result<()> {
        let mut buf = Vec::with_capacity(line.len() + 1);
        buf.extend_from_slice(line.as_bytes());
        buf.push(b'\n');
        let mut f = self.file.lock().unwrap_or_else(|e| e.into_inner());
        f.write_all(&buf)
            .and_then(|()| f.flush())
            .with_context(|| format!("appending to {}", self.path.display()))
    }
}

/// Takes an exclusive advisory lock (`flock`) on `file`, held until the file is closed or the
/// process dies, on any host sharing the file system; `false` when another holder has it.
#[cfg(unix)]
fn try_lock(file: &File) -> std::io::Result<bool> {
    use rustix::fs::{FlockOperation, flock};
    match flock(file, FlockOperation::NonBlockingLockExclusive) {
        Ok(()) => Ok(true),
        Err(rustix::io::Errno::WOULDBLOCK) => Ok(false),
        Err(e) => Err(e.into()),
    }
}

/// Without `flock` the log is not locked: two runs of one shard would do the same work twice
/// (their lines are the same bytes, so the results stay right).
#[cfg(not(unix))]
fn try_lock(_: &File) -> std::io::Result<bool> {
    Ok(true)
}

/// The results found in some sweep directories, one line per task, in canonical order.
#[derive(Debug, Default)]
pub struct Collected {
    /// Each task's line and where it was read.
    pub lines: BTreeMap<TaskKey, (String, PathBuf)>,
}

impl Collected {
    /// Reads `dir`'s `results.jsonl` and every log in `dir/log`; each line must be a task of
    /// `cfg`. A last line without its newline (a run killed mid-write, or one writing right
    /// now) is skipped; a malformed whole line, or two different lines for one task, is an
    /// error naming the file and line.
    pub fn read_dir(&mut self, dir: &Path, cfg: &SweepConfig) -> anyhow::Result<()> {
        let mut files = vec![dir.join(RESULTS_FILE)];
        let logs = dir.join(LOG_DIR);
        if logs.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(&logs)
                .with_context(|| format!("listing {}", logs.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "jsonl"))
                .collect();
            found.sort();
            files.extend(found);
        }
        let known: std::collections::BTreeSet<TaskKey> =
            super::tasks::all(cfg).iter().map(Task::key).collect();
        for file in files {
            self.read_file(&file, &known)?;
        }
        Ok(())
    }

    fn read_file(
        &mut self,
        path: &Path,
        known: &std::collections::BTreeSet<TaskKey>,
    ) -> anyhow::Result<()> {
        let text = match std::fs::read(path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
            Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
        };
        let whole = text.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        let text = String::from_utf8_lossy(&text[..whole]);
        for (i, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let at = || format!("{} line {}", path.display(), i + 1);
            let rec: Record = serde_json::from_str(line)
                .with_context(|| format!("{} is not a sweep result", at()))?;
            let task = rec.task();
            if !known.contains(&task.key()) {
                bail!(
                    "{}: {} is not a task of this sweep (its sweep.json)",
                    at(),
                    task.describe()
                );
            }
            match self.lines.get(&task.key()) {
                Some((other, from)) if other != line => bail!(
                    "{} and {} hold different results for {}: the runs did not compute the \
                     same thing (another dreamr build, or files mixed from two sweeps)",
                    at(),
                    from.display(),
                    task.describe()
                ),
                Some(_) => {}
                None => {
                    self.lines
                        .insert(task.key(), (line.to_owned(), path.to_path_buf()));
                }
            }
        }
        Ok(())
    }

    /// Whether `task` has a result.
    pub fn has(&self, task: &Task) -> bool {
        self.lines.contains_key(&task.key())
    }

    /// The tasks of `cfg` without a result.
    pub fn missing(&self, cfg: &SweepConfig) -> Vec<Task> {
        super::tasks::all(cfg)
            .into_iter()
            .filter(|t| !self.has(t))
            .collect()
    }

    /// The records, in canonical order.
    pub fn records(&self) -> anyhow::Result<Vec<Record>> {
        self.lines
            .values()
            .map(|(l, p)| {
                serde_json::from_str(l).with_context(|| format!("a line of {}", p.display()))
            })
            .collect()
    }

    /// Writes the canonical `results.jsonl` into `dir` (atomically).
    pub fn write_results(&self, dir: &Path) -> anyhow::Result<PathBuf> {
        let mut out = String::new();
        for (line, _) in self.lines.values() {
            out.push_str(line);
            out.push('\n');
        }
        let path = dir.join(RESULTS_FILE);
        write_atomic(&path, out.as_bytes())?;
        Ok(path)
    }
}

/// An error naming how many of `cfg`'s tasks `found` lacks, and a few of them.
pub fn incomplete(what: &str, found: &Collected, cfg: &SweepConfig) -> Option<String> {
    let missing = found.missing(cfg);
    if missing.is_empty() {
        return None;
    }
    let total = super::tasks::all(cfg).len();
    let first: Vec<String> = missing.iter().take(3).map(Task::describe).collect();
    Some(format!(
        "{what} holds {} of the sweep's {total} results; missing {} ({}{})",
        total - missing.len(),
        missing.len(),
        first.join("; "),
        if missing.len() > 3 { "; ..." } else { "" }
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One alpha, 2 episodes: 4 tasks.
    fn config() -> SweepConfig {
        SweepConfig {
            alphas: vec![0.5],
            episodes: 2,
            ..crate::cmd::sweep::config::sample()
        }
    }

    fn line(task: &Task, energy: f64) -> String {
        Record {
            method: task.method.method,
            beta: task.method.beta,
            alpha: task.alpha,
            episode: task.episode,
            episode_seed: Some(5),
            episode_file: None,
            sim_seed: 1,
            metrics: Metrics {
                energy,
                ..Metrics::default()
            },
            cosim: None,
        }
        .to_line()
    }

    #[test]
    fn a_cut_last_line_is_dropped_and_whole_lines_kept() {
        let dir = tempfile::tempdir().unwrap();
        let cfg = config();
        let tasks = crate::cmd::sweep::tasks::all(&cfg);
        {
            let (log, dropped) = Log::open(dir.path(), Shard::ALL).unwrap();
            assert_eq!(dropped, 0);
            log.append(&line(&tasks[1], 2.0)).unwrap();
            log.append(&line(&tasks[0], 1.0)).unwrap();
        }
        let path = dir.path().join("log").join(Shard::ALL.log_name());
        let mut f = OpenOptions::new().append(true).open(&path).unwrap();
        f.write_all(b"{\"method\":\"direct\",\"be").unwrap();
        let mut c = Collected::default();
        c.read_dir(dir.path(), &cfg).unwrap();
        assert_eq!(c.lines.len(), 2, "the cut line is not a result");
        let (log, dropped) = Log::open(dir.path(), Shard::ALL).unwrap();
        assert_eq!(dropped, 22);
        log.append(&line(&tasks[2], 3.0)).unwrap();
        drop(log);
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text.lines().count(), 3);
        assert!(text.lines().all(|l| l.ends_with('}')), "{text}");
        let mut c = Collected::default();
        c.read_dir(dir.path(), &cfg).unwrap();
        let order: Vec<f64> = c
            .records()
            .unwrap()
            .iter()
            .map(|r| r.metrics.energy)
            .collect();
        assert_eq!(order, [1.0, 2.0, 3.0], "canonical order");
        assert_eq!(c.missing(&cfg), vec![tasks[3]]);
        assert!(
            incomplete("x", &c, &cfg)
                .unwrap()
                .contains("3 of the sweep's 4")
        );
    }

    #[test]
    fn a_second_writer_of_a_shard_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let _held = Log::open(dir.path(), Shard::ALL).unwrap();
        let e = Log::open(dir.path(), Shard::ALL).unwrap_err().to_string();
        assert!(e.contains("another `dreamr sweep run`"), "{e}");
        Log::open(dir.path(), Shard::new(0, 2).unwrap()).unwrap();
    }

    #[test]
    fn conflicting_and_foreign_lines_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        let cfg = config();
        let tasks = crate::cmd::sweep::tasks::all(&cfg);
        let logs = dir.path().join("log");
        std::fs::create_dir_all(&logs).unwrap();
        std::fs::write(logs.join("a.jsonl"), line(&tasks[0], 1.0) + "\n").unwrap();
        std::fs::write(logs.join("b.jsonl"), line(&tasks[0], 1.0) + "\n").unwrap();
        let mut c = Collected::default();
        c.read_dir(dir.path(), &cfg).unwrap();
        assert_eq!(c.lines.len(), 1, "the same line twice is one result");
        std::fs::write(logs.join("c.jsonl"), line(&tasks[0], 9.0) + "\n").unwrap();
        let e = Collected::default()
            .read_dir(dir.path(), &cfg)
            .unwrap_err()
            .to_string();
        assert!(e.contains("different results"), "{e}");
        let mut foreign = tasks[0];
        foreign.episode = 7;
        std::fs::write(logs.join("c.jsonl"), line(&foreign, 1.0) + "\n").unwrap();
        let e = Collected::default()
            .read_dir(dir.path(), &cfg)
            .unwrap_err()
            .to_string();
        assert!(e.contains("not a task of this sweep"), "{e}");
        std::fs::write(logs.join("c.jsonl"), "garbage\n").unwrap();
        let e = format!(
            "{:#}",
            Collected::default().read_dir(dir.path(), &cfg).unwrap_err()
        );
        assert!(e.contains("c.jsonl line 1 is not a sweep result"), "{e}");
    }
}
