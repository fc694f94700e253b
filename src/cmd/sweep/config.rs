//! The sweep's configuration, `DIR/sweep.json`: everything its results depend on, so that a
//! resume, a shard or a merge can check it continues the same sweep, and say what differs
//! when it does not. The shard, the worker count and the output paths are not part of it:
//! they change how a sweep runs, never what it finds.

use std::path::Path;

use anyhow::Context as _;
use dreamr_planner::params::Params;
use dreamr_planner::synthetic::SyntheticConfig;
use serde_json::Value;

use super::method::Method;

/// The version of the files a sweep writes; a sweep of another version is refused.
pub const FORMAT: u32 = 1;

/// The configuration file in a sweep directory.
pub const CONFIG_FILE: &str = "sweep.json";

/// What a sweep runs: methods x alphas x episodes of one scenario source.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepConfig {
    /// Format of the sweep's files ([`FORMAT`]).
    pub format: u32,
    /// The dreamr version that ran it.
    pub dreamr: String,
    /// The methods, in canonical order.
    pub methods: Vec<Method>,
    /// The alphas, ascending.
    pub alphas: Vec<f64>,
    /// Episodes per (method, alpha).
    pub episodes: u32,
    /// Where the episodes come from.
    pub source: Source,
    /// The drone-noise and agent seed of episode 0 (see `tasks::sim_seed`).
    pub sim_seed: u64,
    /// The planning agents' periodic replanning period (s; 0: event-only; `null`: the
    /// fidelity's default, 50 s or event-only in dreamrhhp-v0.2).
    pub replan_period: Option<f64>,
    /// The planner parameters the policies are solved with.
    pub params: Params,
}

/// Where a sweep's episodes come from.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Source {
    /// The paper's synthetic grid: episode i is the generator's episode of seed `seed + i`.
    Synthetic {
        /// Seed of episode 0.
        seed: u64,
        /// The generator's settings.
        generator: SyntheticConfig,
    },
    /// DreamrHHP episode files: episode i is the i-th file, in natural name order.
    Episodes {
        /// The files' names and contents' SHA-256, in episode order.
        files: Vec<EpisodeFile>,
    },
    /// Co-simulations on a SUMO network: episode i runs SUMO with `--seed seed + i`, and the
    /// drone's start and goal are drawn from that seed.
    Network {
        /// The recipe's name.
        network: String,
        /// The built network's key (recipe, SUMO version and input data, hashed).
        build_key: String,
        /// Seed of episode 0.
        seed: u64,
        /// Episode length after the warm-up (minutes).
        minutes: f64,
        /// SUMO seconds simulated before the episode starts.
        warmup: f64,
        /// Planner epoch (s).
        epoch: f64,
        /// Least spacing of a car's waypoints (m).
        waypoint_spacing: f64,
    },
}

/// One episode file of an [`Source::Episodes`] sweep.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpisodeFile {
    /// File name (in the episode directory).
    pub name: String,
    /// SHA-256 of its bytes, hex.
    pub sha256: String,
}

impl Source {
    /// A short label for tables and figures: `synthetic grid`, `sf-north`, `episode files`.
    pub fn label(&self) -> String {
        match self {
            Source::Synthetic { .. } => "synthetic grid".into(),
            Source::Episodes { .. } => "episode files".into(),
            Source::Network { network, .. } => network.clone(),
        }
    }
}

impl SweepConfig {
    /// The file's bytes (pretty JSON, one trailing newline): the same config, the same bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut text = serde_json::to_string_pretty(self).unwrap_or_default();
        text.push('\n');
        text.into_bytes()
    }

    /// The direct flight's policy beta: the first HHP beta of the sweep, else the first of
    /// the parameters' (the flight to the goal is the same in every beta's set).
    pub fn fallback_beta(&self) -> f64 {
        self.methods
            .iter()
            .find_map(|m| m.beta)
            .or_else(|| self.params.betas.first().copied())
            .unwrap_or(0.75)
    }
}

/// The config in `dir`, if there is one.
pub fn read(dir: &Path) -> anyhow::Result<Option<SweepConfig>> {
    let path = dir.join(CONFIG_FILE);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
    };
    let value: Value =
        serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))?;
    let format = value.get("format").and_then(Value::as_u64);
    if format != Some(u64::from(FORMAT)) {
        anyhow::bail!(
            "{} is a sweep of format {} (this dreamr reads format {FORMAT})",
            path.display(),
            format.map_or("unknown".into(), |f| f.to_string())
        );
    }
    serde_json::from_value(value)
        .map(Some)
        .with_context(|| format!("{} is not a sweep configuration", path.display()))
}

/// Writes `cfg` into `dir` (atomically), or checks that the config already there is the same;
/// a different one is refused with what differs.
pub fn write_or_check(dir: &Path, cfg: &SweepConfig) -> anyhow::Result<()> {
    if let Some(found) = read(dir)? {
        return check_same(dir, &found, cfg);
    }
    let path = dir.join(CONFIG_FILE);
    write_atomic(&path, &cfg.to_bytes())?;
    // A shard started at the same moment with other options may have won the race.
    match read(dir)? {
        Some(found) => check_same(dir, &found, cfg),
        None => anyhow::bail!("{} vanished after writing it", path.display()),
    }
}

/// An error unless `found` (the config in `dir`) is `want`, naming what differs.
pub fn check_same(dir: &Path, found: &SweepConfig, want: &SweepConfig) -> anyhow::Result<()> {
    if found == want {
        return Ok(());
    }
    let diffs = differences(found, want);
    anyhow::bail!(
        "{} holds another sweep ({}):\n  {}\nrun it with the same options to resume it, or give another --out",
        dir.display(),
        CONFIG_FILE,
        diffs.join("\n  ")
    )
}

/// What differs between two configs, one line per leaf (at most 12): `alphas: [0.0,0.5] in
/// the directory, [0.5] asked`.
pub fn differences(found: &SweepConfig, want: &SweepConfig) -> Vec<String> {
    let (a, b) = (
        serde_json::to_value(found).unwrap_or(Value::Null),
        serde_json::to_value(want).unwrap_or(Value::Null),
    );
    let mut out = Vec::new();
    diff_values("", &a, &b, &mut out);
    if out.len() > 12 {
        let more = out.len() - 12;
        out.truncate(12);
        out.push(format!("... and {more} more"));
    }
    if out.is_empty() {
        out.push("the same values, differently rounded".into());
    }
    out
}

fn diff_values(path: &str, a: &Value, b: &Value, out: &mut Vec<String>) {
    match (a, b) {
        (Value::Object(x), Value::Object(y))
            if x.get("kind") == y.get("kind") || path.is_empty() =>
        {
            let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                let (va, vb) = (
                    x.get(k).unwrap_or(&Value::Null),
                    y.get(k).unwrap_or(&Value::Null),
                );
                diff_values(&p, va, vb, out);
            }
        }
        _ if a == b => {}
        _ => out.push(format!(
            "{path}: {} in the directory, {} asked",
            short(a),
            short(b)
        )),
    }
}

fn short(v: &Value) -> String {
    let s = v.to_string();
    if s.chars().count() > 120 {
        let cut: String = s.chars().take(117).collect();
        format!("{cut}...")
    } else {
        s
    }
}

/// Writes `bytes` to `path` through a temporary file in the same directory and a rename, so
/// a reader (or a crash) never sees half a file. The file gets the usual permissions (the
/// umask's), so the other jobs of a cluster can read it.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let name = path
        .file_name()
        .map_or_else(|| "file".to_owned(), |n| n.to_string_lossy().into_owned());
    let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let tmp = dir.join(format!(".{name}.tmp-{}-{n}", std::process::id()));
    let written = std::fs::write(&tmp, bytes).and_then(|()| std::fs::rename(&tmp, path));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written.with_context(|| format!("writing {}", path.display()))
}

/// A small synthetic sweep's config for tests: HHP at 0.75 and the direct flight, alphas 0
/// and 0.5, 3 episodes.
#[cfg(test)]
pub(crate) fn sample() -> SweepConfig {
    use super::method::MethodName;
    SweepConfig {
        format: FORMAT,
        dreamr: "0".into(),
        methods: Method::expand(&[MethodName::Hhp, MethodName::Direct], &[0.75]),
        alphas: vec![0.0, 0.5],
        episodes: 3,
        source: Source::Synthetic {
            seed: 5,
            generator: SyntheticConfig::default(),
        },
        sim_seed: 15,
        replan_period: None,
        params: Params::paper(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> SweepConfig {
        sample()
    }

    #[test]
    fn differences_name_each_changed_leaf() {
        let a = config();
        let mut b = config();
        b.alphas = vec![0.5];
        b.params.horizon = 50;
        let d = differences(&a, &b);
        assert_eq!(d.len(), 2, "{d:?}");
        assert!(d[0].starts_with("alphas: [0.0,0.5] in the directory, [0.5] asked"));
        assert!(d[1].starts_with("params.horizon: 100"), "{d:?}");
        b = config();
        b.source = Source::Network {
            network: "grid".into(),
            build_key: "k".into(),
            seed: 1,
            minutes: 30.0,
            warmup: 120.0,
            epoch: 5.0,
            waypoint_spacing: 150.0,
        };
        let d = differences(&a, &b);
        assert_eq!(
            d.len(),
            1,
            "another kind of source is one difference: {d:?}"
        );
        assert!(d[0].starts_with("source: {"), "{d:?}");
    }

    #[test]
    fn a_config_is_written_once_and_another_refused() {
        let dir = tempfile::tempdir().unwrap();
        write_or_check(dir.path(), &config()).unwrap();
        let bytes = std::fs::read(dir.path().join(CONFIG_FILE)).unwrap();
        write_or_check(dir.path(), &config()).unwrap();
        assert_eq!(bytes, std::fs::read(dir.path().join(CONFIG_FILE)).unwrap());
        let mut other = config();
        other.episodes = 4;
        let err = write_or_check(dir.path(), &other).unwrap_err().to_string();
        assert!(
            err.contains("episodes: 3 in the directory, 4 asked"),
            "{err}"
        );
        assert_eq!(read(dir.path()).unwrap(), Some(config()));
    }
}
