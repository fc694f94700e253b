//! The ETA model's prior: the span times a calibration pass learns by running a network's own
//! demand, made once per network and demand and stored in the project cache.
//!
//! A run that starts from free flow predicts badly until vehicles have crossed the spans ahead
//! of the cars it plans with. The calibration pass runs the feed (no drone) on the network's own
//! scenario for a fixed window from its begin, with a fixed SUMO seed of its own
//! ([`CALIBRATION_SEED`]), and keeps what [`TravelTimes`] learned: each span's entry-to-entry
//! time, each turn's, and the road classes' ratios to free flow. Every run on the same network
//! and demand starts from the same prior, whichever runs came before it (sweeps shard and
//! resume), and no run's own traffic goes into it. The run then learns on top of it as before.
//!
//! The file's name is a key over the network (its build key, or a scenario's checksum), the
//! pass (window, epoch, seed) and the source of the ETA model's learning ([`MODEL_SOURCES`]), so
//! a change to any of them calibrates again instead of reusing a prior the model would not
//! learn today. A file that does not parse, or does not fit the network, is calibrated again.

use crate::net::Network;
use crate::sumo_feed::{BridgeError, FeedConfig, SumoFeed};
use crate::travel_times::{Learned, PriorMismatch, TravelTimes};
use dreamr_planner::feed::{FeedError, TransitFeed as _};
use serde::{Deserialize, Serialize};
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

/// The SUMO seed of every calibration pass: fixed, and far from the small seeds runs use.
pub const CALIBRATION_SEED: u64 = 271_828_182;

/// The sources whose code decides what the ETA model learns (the feed's stepping and reads, the
/// fleet's observations, the stops' dwell kept out of span times, the learning itself): a
/// prior is keyed by their bytes.
pub const MODEL_SOURCES: [&str; 9] = [
    include_str!("travel_times.rs"),
    include_str!("fleet.rs"),
    include_str!("fleet/step.rs"),
    include_str!("fleet/car.rs"),
    include_str!("fleet/rows.rs"),
    include_str!("feed_core.rs"),
    include_str!("feed_core/queries.rs"),
    include_str!("feed_core/stops.rs"),
    include_str!("waypoints/stops.rs"),
];

/// The file format's name and version.
const FORMAT: &str = "dreamr-eta-prior 1";

/// How a calibration pass runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// SUMO seconds from the scenario's begin (cut at its end).
    pub window: f64,
    /// Seconds between the feed's epochs (the run's epoch, so a scenario's step divides it).
    pub epoch: f64,
    /// SUMO's seed.
    pub seed: u64,
}

impl Calibration {
    /// The pass for runs with epochs of `epoch` seconds: 20 minutes, [`CALIBRATION_SEED`].
    pub fn for_epoch(epoch: f64) -> Self {
        Calibration {
            window: 1200.0,
            epoch,
            seed: CALIBRATION_SEED,
        }
    }
}

/// A failure to make or read a prior.
#[derive(Debug, thiserror::Error)]
pub enum PriorError {
    /// The calibration pass failed.
    #[error("the ETA prior's calibration pass on {network}")]
    Calibrate {
        /// The network.
        network: String,
        /// Why (a [`BridgeError`], mostly).
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The cache could not be written or locked.
    #[error("the ETA prior {}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// A prior the pass just made does not load (a bug, not an input).
    #[error("the ETA prior just calibrated")]
    Mismatch(#[from] PriorMismatch),
}

impl PriorError {
    /// What to do about it.
    pub fn fix(&self) -> String {
        match self {
            PriorError::Calibrate { source, .. } => match source.downcast_ref::<BridgeError>() {
                Some(e) => format!("{} (or run without the prior: --no-eta-prior)", e.fix()),
                None => "run without the prior: --no-eta-prior".into(),
            },
            PriorError::Io { path, .. } => format!(
                "check that {} is writable (DREAMR_CACHE_DIR chooses the cache), or run without the prior: --no-eta-prior",
                path.parent().unwrap_or(path).display()
            ),
            PriorError::Mismatch(_) => {
                "run without the prior (--no-eta-prior) and report this".into()
            }
        }
    }
}

/// What the cache file holds.
#[derive(Debug, Serialize, Deserialize)]
struct PriorFile {
    format: String,
    key: String,
    network: String,
    calibration: Calibration,
    learned: Learned,
}

/// The cache key of the prior of the network keyed `network_key` made by `cal`.
pub fn prior_key(network_key: &str, cal: &Calibration) -> String {
    use sha2::{Digest as _, Sha256};
    let mut h = Sha256::new();
    for part in [FORMAT, network_key] {
        h.update(part.as_bytes());
        h.update([0]);
    }
    h.update(cal.window.to_bits().to_le_bytes());
    h.update(cal.epoch.to_bits().to_le_bytes());
    h.update(cal.seed.to_le_bytes());
    for src in MODEL_SOURCES {
        h.update(src.as_bytes());
        h.update([0]);
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// `args` with any `--seed X` replaced by `--seed seed`.
fn with_seed(args: &[OsString], seed: u64) -> Vec<OsString> {
    let mut out = Vec::with_capacity(args.len() + 2);
    let mut it = args.iter();
    while let Some(a) = it.next() {
        if a == "--seed" || a == "-seed" {
            it.next();
        } else if !a.to_string_lossy().starts_with("--seed=") {
            out.push(a.clone());
        }
    }
    out.extend(["--seed".into(), seed.to_string().into()]);
    out
}

/// The feed settings of the pass made by `cal` from a run's `base` settings (its scenario's
/// options and ride filter; the window cut to `left` seconds, what the scenario has after its
/// begin, when it ends).
pub fn calibration_config(base: &FeedConfig, cal: &Calibration, left: Option<f64>) -> FeedConfig {
    let window = left.map_or(cal.window, |l| cal.window.min(l));
    FeedConfig {
        epoch_duration: cal.epoch,
        warmup: 0.0,
        horizon: ((window / cal.epoch).floor() * cal.epoch).max(cal.epoch),
        pickup_stop: None,
        gui: false,
        drone_poi: false,
        sumo_args: with_seed(&base.sumo_args, cal.seed),
        log_path: None,
        record: None,
        prior: None,
        ..base.clone()
    }
}

/// Runs the calibration pass: the feed on `sumocfg` with `cfg` (see [`calibration_config`])
/// to its end, and what it learned.
pub fn calibrate(
    sumo: &dreamr_networks::sumo::Sumo,
    sumocfg: &Path,
    net: Arc<Network>,
    cfg: FeedConfig,
) -> Result<Learned, Box<dyn std::error::Error + Send + Sync>> {
    let mut feed = SumoFeed::start(sumo, sumocfg, net.clone(), cfg)?;
    loop {
        match feed.next_epoch() {
            Ok(Some(_)) => {}
            Ok(None) => break,
            Err(FeedError::Source(e)) => return Err(e),
            Err(e) => return Err(Box::new(e)),
        }
    }
    let learned = feed.fleet().times().learned(&net);
    feed.close()?;
    Ok(learned)
}

/// The prior of `net` (keyed `network_key`, named `network`) made by `cal` with `cfg`, read from
/// `dir` or calibrated there (under a lock, so parallel runs calibrate once); `on_calibrate` is
/// called before a pass starts. The prior is always the parse of the file's bytes, so a run that
/// calibrates and one that reads the file start from the same bits.
#[allow(clippy::too_many_arguments)]
pub fn load_or_calibrate(
    dir: &Path,
    network_key: &str,
    network: &str,
    sumo: &dreamr_networks::sumo::Sumo,
    sumocfg: &Path,
    net: Arc<Network>,
    cal: &Calibration,
    cfg: FeedConfig,
    on_calibrate: &mut dyn FnMut(),
) -> Result<Arc<TravelTimes>, PriorError> {
    let key = prior_key(network_key, cal);
    let path = dir.join(format!("{key}.json"));
    if let Some(t) = read(&path, &key, &net) {
        return Ok(t);
    }
    let io = |source| PriorError::Io {
        path: path.clone(),
        source,
    };
    dreamr_networks::cache::remove_stale_temporaries(dir);
    let _lock = dreamr_networks::lock::FileLock::acquire(
        &dir.join(format!("{key}.lock")),
        Duration::from_secs(3600),
    )
    .map_err(io)?;
    // Another process may have made it while this one waited.
    if let Some(t) = read(&path, &key, &net) {
        return Ok(t);
    }
    on_calibrate();
    tracing::info!(
        "calibrating the ETA prior of {network} ({} s of its demand)",
        cfg.horizon
    );
    let learned =
        calibrate(sumo, sumocfg, net.clone(), cfg).map_err(|source| PriorError::Calibrate {
            network: network.into(),
            source,
        })?;
    let file = PriorFile {
        format: FORMAT.into(),
        key: key.clone(),
        network: network.into(),
        calibration: *cal,
        learned,
    };
    let bytes = serde_json::to_vec(&file).map_err(|e| io(std::io::Error::other(e)))?;
    let tmp = dir.join(format!("{key}.json.tmp{}", std::process::id()));
    std::fs::write(&tmp, &bytes).map_err(io)?;
    std::fs::rename(&tmp, &path).map_err(io)?;
    let file: PriorFile =
        serde_json::from_slice(&bytes).map_err(|e| io(std::io::Error::other(e)))?;
    Ok(Arc::new(TravelTimes::with_prior(&net, &file.learned)?))
}

/// The prior in `path`, if it is there, parses, carries `key` and fits `net` (else it is
/// calibrated again, and a damaged file says so in the log).
fn read(path: &Path, key: &str, net: &Network) -> Option<Arc<TravelTimes>> {
    let bytes = std::fs::read(path).ok()?;
    let file: PriorFile = match serde_json::from_slice(&bytes) {
        Ok(f) => f,
        Err(e) => {
            tracing::warn!(
                "the ETA prior {} is damaged ({e}): calibrating it again",
                path.display()
            );
            return None;
        }
    };
    if file.format != FORMAT || file.key != key {
        tracing::warn!(
            "the ETA prior {} is not the one its name says: calibrating it again",
            path.display()
        );
        return None;
    }
    match TravelTimes::with_prior(net, &file.learned) {
        Ok(t) => Some(Arc::new(t)),
        Err(e) => {
            tracing::warn!(
                "the ETA prior {}: {e}; calibrating it again",
                path.display()
            );
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::read_net;

    fn line_net() -> Network {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("testdata");
        read_net(&dir.join("line-net.xml")).unwrap()
    }

    /// A model that watched `n` crossings of a -> b and one of b -> c.
    fn watched(net: &Network, n: usize) -> TravelTimes {
        let mut t = TravelTimes::free_flow(net);
        let (a, b, c) = (
            net.edge_idx("a").unwrap(),
            net.edge_idx("b").unwrap(),
            net.edge_idx("c").unwrap(),
        );
        for k in 0..n {
            t.observe(net, a, b, 40.0 + k as f64, 5.0);
        }
        t.observe(net, b, c, 90.0, 30.0);
        t
    }

    #[test]
    fn a_prior_loads_to_the_span_times_it_learned() {
        let net = line_net();
        let t = watched(&net, 3);
        let learned = t.learned(&net);
        assert_eq!(learned.edges.len(), 2);
        // Through its file's bytes, as every run reads it.
        let bytes = serde_json::to_vec(&learned).unwrap();
        let back: Learned = serde_json::from_slice(&bytes).unwrap();
        let p = TravelTimes::with_prior(&net, &back).unwrap();
        let (a, b, c) = (
            net.edge_idx("a").unwrap(),
            net.edge_idx("b").unwrap(),
            net.edge_idx("c").unwrap(),
        );
        // The mean of the pass (40, 41, 42 s), not the exponential average of its last ones.
        assert_eq!(p.span_time(&net, a, Some(b)), 41.0);
        assert_ne!(t.span_time(&net, a, Some(b)), 41.0);
        assert_eq!(p.span_time(&net, b, Some(c)), 90.0);
        assert!(p.is_learned(a) && p.is_learned(b) && !p.is_learned(c));
        assert_eq!(p.ratio(), t.ratio());
        // SUMO's live times are not part of a prior.
        let mut live = t.clone();
        live.set_current(c, 500.0);
        assert_eq!(live.learned(&net), learned);
    }

    #[test]
    fn a_long_pass_counts_as_a_bounded_number_of_observations() {
        let net = line_net();
        let t = watched(&net, 500);
        let p = TravelTimes::with_prior(&net, &t.learned(&net)).unwrap();
        // The same mean ratio, weighted as at most 50 observations: a run's own traffic moves it.
        assert!((p.ratio() - t.ratio()).abs() < 1e-12);
        let (a, b) = (net.edge_idx("a").unwrap(), net.edge_idx("b").unwrap());
        let mut run = p.clone();
        for _ in 0..50 {
            run.observe(&net, a, b, 400.0, 350.0);
        }
        let mut long = t.clone();
        for _ in 0..50 {
            long.observe(&net, a, b, 400.0, 350.0);
        }
        assert!(
            run.ratio() > long.ratio() + 0.5,
            "{} vs {}",
            run.ratio(),
            long.ratio()
        );
    }

    #[test]
    fn a_prior_of_another_network_is_refused() {
        let net = line_net();
        let mut learned = watched(&net, 1).learned(&net);
        learned.edges[0].id = "nowhere".into();
        let e = TravelTimes::with_prior(&net, &learned).unwrap_err();
        assert!(e.to_string().contains("edge nowhere"), "{e}");
    }

    #[test]
    fn the_seed_is_replaced_wherever_it_is_given() {
        let args: Vec<OsString> = ["--step-length", "0.5", "--seed", "7", "--seed=8", "-b", "3"]
            .iter()
            .map(Into::into)
            .collect();
        let out = with_seed(&args, 42);
        let out: Vec<_> = out
            .iter()
            .map(|a| a.to_string_lossy().into_owned())
            .collect();
        assert_eq!(out, ["--step-length", "0.5", "-b", "3", "--seed", "42"]);
    }

    #[test]
    fn the_key_changes_with_the_network_and_the_pass() {
        let cal = Calibration::for_epoch(5.0);
        let k = prior_key("net a", &cal);
        assert_eq!(k.len(), 64);
        assert_eq!(k, prior_key("net a", &cal));
        assert_ne!(k, prior_key("net b", &cal));
        assert_ne!(k, prior_key("net a", &Calibration::for_epoch(2.0)));
        let other_seed = Calibration { seed: 1, ..cal };
        assert_ne!(k, prior_key("net a", &other_seed));
    }

    #[test]
    fn the_window_is_cut_at_the_scenarios_end_to_whole_epochs() {
        let cal = Calibration::for_epoch(5.0);
        let base = FeedConfig {
            sumo_args: vec!["--seed".into(), "3".into()],
            ..FeedConfig::default()
        };
        assert_eq!(calibration_config(&base, &cal, None).horizon, 1200.0);
        let cut = calibration_config(&base, &cal, Some(333.0));
        assert_eq!(cut.horizon, 330.0);
        assert_eq!(cut.warmup, 0.0);
        assert_eq!(cut.sumo_args, ["--seed", "271828182"].map(OsString::from));
    }
}
