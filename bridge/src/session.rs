//! One co-simulated run on a SUMO network, start to finish: the SUMO feed, the loop, and the
//! outputs (trace, metrics JSON, SVG map, SUMO's log) in an output directory.
//!
//! The CLI (`dreamr run`) finds SUMO, builds the network, loads the policies and makes the
//! agent; everything after that is here, so tests drive the same code path.

use crate::eta_quality::EtaReport;
use crate::fleet::FleetEvent;
use crate::frames::Frames;
use crate::net::Network;
use crate::sumo_feed::{BridgeError, FeedConfig, SumoFeed};
use crate::svg::{MapContent, PathPoint, render};
use dreamr_planner::dynamics::DroneModel;
use dreamr_planner::feed::{Epoch, Vec2};
use dreamr_planner::sim::{
    Agent, Drone, EpisodeLog, EpisodeObserver, EpisodeSetup, LiveSetup, Metrics, Ride, SimRules,
    run_loop,
};
use dreamr_planner::solver_log::TraceWriter;
use rand::SeedableRng;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// A failure of a run (a SUMO that dies mid-run is not one: see [`SessionReport::error`]).
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// An output could not be written.
    #[error("cannot write {}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// SUMO could not be started.
    #[error(transparent)]
    Bridge(#[from] BridgeError),
}

/// What to run.
#[derive(Debug, Clone)]
pub struct SessionConfig {
    /// Network name, for the report and the map title.
    pub network: String,
    /// Output directory (created).
    pub out_dir: PathBuf,
    /// The feed (SUMO) settings.
    pub feed: FeedConfig,
    /// Drone start and goal (planner frame); `None`: drawn with the seed (see [`default_start_goal`]).
    pub start: Option<Vec2>,
    /// Drone goal.
    pub goal: Option<Vec2>,
    /// Seed of the drone's noise and of the drawn start and goal.
    pub seed: u64,
    /// Ask cars to stop for the drone.
    pub pickup: bool,
    /// Map-data attribution to print on the map (ODbL for OSM networks).
    pub attribution: Option<String>,
    /// Write the trace gzip-compressed, as `trace.json.gz` (the same bytes inside, about 3.5x
    /// smaller).
    pub compress_trace: bool,
    /// Set to end the run early, everything so far kept (see [`LiveSetup::interrupt`]).
    pub interrupt: Option<&'static std::sync::atomic::AtomicBool>,
}

/// Counts of the feed's events.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct EventCounts {
    /// Departures.
    pub departed: usize,
    /// Arrivals.
    pub arrived: usize,
    /// Teleports.
    pub teleported: usize,
    /// Reroutes.
    pub rerouted: usize,
    /// Vehicles that left without arriving.
    pub vanished: usize,
}

/// Where the wall time of the run went (seconds).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct RunTimings {
    /// The whole run, SUMO start to outputs written.
    pub wall: f64,
    /// Waiting for SUMO's stepping round trips.
    pub sumo_steps: f64,
    /// The bridge's own CPU in epochs: their wall time minus every socket wait (decoding, fleet,
    /// epochs, batches).
    pub bridge: f64,
    /// Waiting for the other round trips (routes, travel times, requests).
    pub queries: f64,
    /// Epochs run.
    pub epochs: u32,
}

/// The SUMO side of a run: its scenario and clock (SUMO time at episode time 0, step length).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct SumoRun {
    /// The `.sumocfg` run.
    pub sumocfg: PathBuf,
    /// SUMO's clock against the episode's.
    pub clock: crate::eta_check::SumoClock,
}

/// The run's report, written as `metrics.json`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SessionReport {
    /// Network name.
    pub network: String,
    /// The seed.
    pub seed: u64,
    /// Drone start and goal (planner frame, metres).
    pub start: Vec2,
    /// Goal.
    pub goal: Vec2,
    /// Start and goal as lon/lat, when the network has a projection.
    pub start_goal_lonlat: Option<[[f64; 2]; 2]>,
    /// The episode metrics.
    pub metrics: Metrics,
    /// The drone's rides.
    pub rides: Vec<Ride>,
    /// Ridden cars that vanished under the drone.
    pub cars_lost: u32,
    /// Cooperative pickup stops requested.
    pub pickups_requested: u32,
    /// ETA quality over the whole run.
    pub eta: EtaReport,
    /// What `dreamr eta-check` needs of the run: its `.sumocfg` and SUMO's clock.
    pub sumo: SumoRun,
    /// The feed's events.
    pub events: EventCounts,
    /// Wall-time split.
    pub timings: RunTimings,
    /// Set when the run ended early (SUMO died): what happened, with SUMO's last log lines.
    pub error: Option<String>,
    /// The files written.
    pub outputs: Vec<PathBuf>,
}

/// The paper's set-up on a network: start near the centre, goal near a corner drawn with the
/// seed (planner frame, where the network's centre is the origin).
///
/// ```
/// use dreamr_bridge::session::default_start_goal;
/// let (s, g) = default_start_goal([0.0, 0.0, 5000.0, 5000.0], 7);
/// assert!(s[0].abs() < 250.0 && s[1].abs() < 250.0);
/// assert!(g[0].abs() > 1700.0 && g[1].abs() > 1700.0);
/// assert_eq!((s, g), default_start_goal([0.0, 0.0, 5000.0, 5000.0], 7));
/// ```
pub fn default_start_goal(conv_boundary: [f64; 4], seed: u64) -> (Vec2, Vec2) {
    let half = [
        (conv_boundary[2] - conv_boundary[0]) / 2.0,
        (conv_boundary[3] - conv_boundary[1]) / 2.0,
    ];
    dreamr_planner::episode::draw_start_goal(half, seed)
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> SessionError + '_ {
    move |source| SessionError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Runs one episode on `sumocfg` (network `net`) with `agent`, writing the outputs; `progress`
/// gets the episode time after every epoch.
#[allow(clippy::too_many_arguments)]
pub fn run_session(
    sumo: &dreamr_networks::sumo::Sumo,
    sumocfg: &Path,
    net: Arc<Network>,
    cfg: &SessionConfig,
    agent: &mut dyn Agent,
    model: &DroneModel,
    rules: &SimRules,
    progress: &mut dyn FnMut(f64),
) -> Result<SessionReport, SessionError> {
    let wall = Instant::now();
    std::fs::create_dir_all(&cfg.out_dir).map_err(io(&cfg.out_dir))?;
    let frames = Frames::new(&net.location).map_err(BridgeError::from)?;
    let (s0, g0) = default_start_goal(net.location.conv_boundary, cfg.seed);
    let (start, goal) = (cfg.start.unwrap_or(s0), cfg.goal.unwrap_or(g0));
    let mut feed_cfg = cfg.feed.clone();
    feed_cfg
        .log_path
        .get_or_insert_with(|| cfg.out_dir.join("sumo.log"));
    if cfg.pickup && feed_cfg.pickup_stop.is_none() {
        feed_cfg.pickup_stop = Some(10.0);
    }
    let mut feed = SumoFeed::start(sumo, sumocfg, net.clone(), feed_cfg.clone())?;
    let name = if cfg.compress_trace {
        "trace.json.gz"
    } else {
        "trace.json"
    };
    let trace_path = cfg.out_dir.join(name);
    let file = std::fs::File::create(&trace_path).map_err(io(&trace_path))?;
    let sink = TraceSink::new(BufWriter::new(file), cfg.compress_trace);
    let mut trace =
        TraceWriter::new(sink, start, goal, feed_cfg.epoch_duration).map_err(io(&trace_path))?;
    let setup = EpisodeSetup {
        start,
        max_steps: (feed_cfg.horizon / feed_cfg.epoch_duration).round() as u32,
        trace: false,
    };
    let live = LiveSetup {
        pickup: cfg.pickup,
        show_drone: feed_cfg.gui || feed_cfg.drone_poi,
        interrupt: cfg.interrupt,
        peek: false,
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(cfg.seed);
    let rules = rules.with_goal(goal);
    let mut observer = Observer {
        trace: &mut trace,
        progress,
    };
    let outcome = run_loop(
        agent,
        &mut feed,
        &setup,
        &live,
        model,
        &rules,
        &mut rng,
        &mut observer,
    )
    .map_err(io(&trace_path))?;
    // The whole chain, each cause once: SUMO's end, then what the feed saw.
    let error = outcome.ended_by.as_ref().map(|e| {
        let mut text = e.to_string();
        let mut cause = std::error::Error::source(e);
        while let Some(c) = cause {
            text.push_str(": ");
            text.push_str(&c.to_string());
            cause = c.source();
        }
        text
    });
    let outcome = outcome.log;
    trace
        .finish(outcome.metrics.success, error.as_deref())
        .and_then(TraceSink::close)
        .map_err(io(&trace_path))?;
    let timings = feed.timings();
    let epochs = feed.counts().epochs;
    let eta = feed.fleet().eta().report();
    let sumo_run = SumoRun {
        sumocfg: std::path::absolute(sumocfg).unwrap_or_else(|_| sumocfg.to_path_buf()),
        clock: crate::eta_check::SumoClock {
            start: feed.clock().start().map_or(0.0, |t| t.0),
            step_length: feed.step_length(),
        },
    };
    let events = count_events(feed.events());
    let log = feed.log_path().to_path_buf();
    if error.is_none() {
        // Closing lets SUMO finish its own outputs; a failure here does not void the run.
        if let Err(e) = feed.close() {
            tracing::warn!("closing sumo: {e}");
        }
    }
    let map_path = cfg.out_dir.join("map.svg");
    write_map(&net, &frames, cfg, &outcome, start, goal, &map_path)?;
    let lonlat = |p: Vec2| frames.sumo_to_lonlat(frames.planner_to_sumo(p)).ok();
    let report = SessionReport {
        network: cfg.network.clone(),
        seed: cfg.seed,
        start,
        goal,
        start_goal_lonlat: lonlat(start).zip(lonlat(goal)).map(|(a, b)| [a, b]),
        metrics: outcome.metrics.clone(),
        rides: outcome.rides.clone(),
        cars_lost: outcome.cars_lost,
        pickups_requested: outcome.pickups_requested,
        eta,
        sumo: sumo_run,
        events,
        timings: RunTimings {
            wall: wall.elapsed().as_secs_f64(),
            sumo_steps: timings.sumo_step.as_secs_f64(),
            bridge: (timings.bridge + timings.overlapped).as_secs_f64(),
            queries: timings.queries.as_secs_f64(),
            epochs,
        },
        error,
        outputs: vec![trace_path, cfg.out_dir.join("metrics.json"), map_path, log],
    };
    let metrics_path = cfg.out_dir.join("metrics.json");
    let text = serde_json::to_string_pretty(&report).unwrap_or_default();
    std::fs::write(&metrics_path, text + "\n").map_err(io(&metrics_path))?;
    Ok(report)
}

/// The run's observer: each epoch into the trace, its time to the progress callback.
struct Observer<'a, W: std::io::Write> {
    trace: &'a mut TraceWriter<W>,
    progress: &'a mut dyn FnMut(f64),
}

impl<W: std::io::Write> EpisodeObserver for Observer<'_, W> {
    fn epoch(&mut self, e: &Epoch, drone: &Drone, elapsed: f64) -> std::io::Result<()> {
        (self.progress)(elapsed);
        self.trace
            .epoch(e, drone.state.pos, drone.riding.as_deref())
    }
}

/// Where the trace goes: the file, or a gzip stream into it. Every epoch's flush reaches the
/// file (a gzip sync flush), so a run that dies keeps a readable prefix either way.
enum TraceSink {
    Plain(BufWriter<std::fs::File>),
    Gzip(flate2::write::GzEncoder<BufWriter<std::fs::File>>),
}

impl TraceSink {
    fn new(file: BufWriter<std::fs::File>, gzip: bool) -> Self {
        if gzip {
            TraceSink::Gzip(flate2::write::GzEncoder::new(
                file,
                flate2::Compression::default(),
            ))
        } else {
            TraceSink::Plain(file)
        }
    }

    /// Ends the stream (the gzip trailer) and flushes the file.
    fn close(self) -> std::io::Result<()> {
        use std::io::Write;
        match self {
            TraceSink::Plain(mut f) => f.flush(),
            TraceSink::Gzip(g) => g.finish()?.flush(),
        }
    }
}

impl std::io::Write for TraceSink {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match self {
            TraceSink::Plain(f) => f.write(buf),
            TraceSink::Gzip(g) => g.write(buf),
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        match self {
            TraceSink::Plain(f) => f.flush(),
            TraceSink::Gzip(g) => g.flush(),
        }
    }
}

fn count_events(events: &[(f64, FleetEvent)]) -> EventCounts {
    let mut c = EventCounts::default();
    for (_, e) in events {
        match e {
            FleetEvent::Departed(_) => c.departed += 1,
            FleetEvent::Arrived(_) => c.arrived += 1,
            FleetEvent::Teleported(_) => c.teleported += 1,
            FleetEvent::Rerouted { .. } => c.rerouted += 1,
            FleetEvent::Vanished(_) => c.vanished += 1,
            FleetEvent::Reappeared { .. } => {}
        }
    }
    c
}

fn write_map(
    net: &Network,
    frames: &Frames,
    cfg: &SessionConfig,
    outcome: &EpisodeLog,
    start: Vec2,
    goal: Vec2,
    path: &Path,
) -> Result<(), SessionError> {
    let points: Vec<PathPoint> = outcome
        .path
        .iter()
        .map(|&(_, p, riding)| PathPoint {
            pos: frames.planner_to_sumo(p),
            riding,
        })
        .collect();
    let m = &outcome.metrics;
    let title = format!(
        "dreamr run on {}: {} in {:.0} s, {} ride(s), {:.0} m flown",
        cfg.network,
        if m.success {
            "goal reached"
        } else {
            "goal not reached"
        },
        m.time,
        m.hops_successful,
        m.distance_flown
    );
    let content = MapContent {
        path: &points,
        start: Some(frames.planner_to_sumo(start)),
        goal: Some(frames.planner_to_sumo(goal)),
        title,
        attribution: cfg.attribution.as_deref(),
    };
    std::fs::write(path, render(net, &content)).map_err(io(path))
}
