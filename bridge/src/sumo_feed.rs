//! The SUMO-backed [`TransitFeed`]: the driver of [`FeedCore`], and the only place in the
//! bridge that talks to SUMO. It starts SUMO, sends what the core asks, hands the core SUMO's
//! replies, and measures where the time goes; everything else is the core's.

use crate::feed_core::recording::{Recorder, RecordingError};
use crate::feed_core::{CoreConfig, CoreError, FeedCore, FeedCounts, Next, Overlap, Query};
use crate::fleet::{Fleet, FleetEvent};
use crate::frames::{FrameError, Frames};
use crate::net::Network;
use crate::waypoints::WaypointConfig;
use dreamr_networks::process::Watchdog;
use dreamr_planner::feed::{Epoch, FeedError, FeedRequest, TransitFeed};
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};
use traci_client::{ClientError, LaunchOptions, Simulation};

/// How the SUMO feed runs.
#[derive(Debug, Clone)]
pub struct FeedConfig {
    /// Seconds between planner epochs.
    pub epoch_duration: f64,
    /// SUMO seconds simulated before epoch 0, so the network has traffic when the drone starts.
    pub warmup: f64,
    /// The feed ends this many seconds after epoch 0 (traffic or not).
    pub horizon: f64,
    /// Waypoint placement.
    pub waypoints: WaypointConfig,
    /// Cooperative pickups: a car asked to pick the drone up stops this long at the waypoint.
    pub pickup_stop: Option<f64>,
    /// Run `sumo-gui` (with the drone shown, see `drone_poi`).
    pub gui: bool,
    /// Keep a POI named `drone` at the drone's position (sumo-gui shows it; set with `gui`).
    pub drone_poi: bool,
    /// How `gui` drives sumo-gui: the view, the pace, the window.
    pub gui_options: GuiOptions,
    /// Extra environment for SUMO (e.g. `DISPLAY` for a sumo-gui on a given X server).
    pub sumo_env: Vec<(OsString, OsString)>,
    /// Extra SUMO arguments (its own outputs on request, `--seed`, ...).
    pub sumo_args: Vec<OsString>,
    /// Where SUMO's log goes (default: a temp file).
    pub log_path: Option<PathBuf>,
    /// Pin SUMO to CPU 1 and the thread driving the feed to CPU 0 (see [`pin_cpus`]).
    pub pin_cpus: bool,
    /// Whether SUMO works while the bridge does (see [`Overlap`]; the outputs are the same;
    /// default [`Overlap::for_this_machine`]).
    pub overlap: Overlap,
    /// Record the feed's TraCI traffic into this file (see [`crate::feed_core::recording`]).
    pub record: Option<PathBuf>,
    /// The vehicles the drone may ride (default: passenger cars and buses).
    pub ride: crate::ride::RideFilter,
    /// The travel times the run starts from (see [`crate::eta_prior`]); `None`: free flow.
    pub prior: Option<Arc<crate::travel_times::TravelTimes>>,
}

impl Default for FeedConfig {
    fn default() -> Self {
        FeedConfig {
            epoch_duration: 5.0,
            warmup: 120.0,
            horizon: 1800.0,
            waypoints: WaypointConfig::default(),
            pickup_stop: None,
            gui: false,
            drone_poi: false,
            gui_options: GuiOptions::default(),
            sumo_env: Vec::new(),
            sumo_args: Vec::new(),
            log_path: None,
            pin_cpus: false,
            overlap: Overlap::for_this_machine(),
            record: None,
            ride: crate::ride::RideFilter::default(),
            prior: None,
        }
    }
}

impl FeedConfig {
    /// The core's part.
    pub fn core(&self) -> CoreConfig {
        CoreConfig {
            epoch_duration: self.epoch_duration,
            warmup: self.warmup,
            horizon: self.horizon,
            waypoints: self.waypoints,
            pickup_stop: self.pickup_stop,
            show_drone: self.drone_poi || self.gui,
            overlap: self.overlap,
            ride: self.ride.clone(),
            prior: self.prior.clone(),
            gui: self.gui.then(|| self.gui_options.view.clone()),
        }
    }
}

/// How sumo-gui runs with [`FeedConfig::gui`].
#[derive(Debug, Clone, PartialEq)]
pub struct GuiOptions {
    /// The view (follow the drone or not).
    pub view: crate::gui::GuiConfig,
    /// sumo-gui's `--delay`: wall milliseconds per simulation step (the step length in ms
    /// is real time; 0 as fast as it can).
    pub delay_ms: f64,
    /// sumo-gui's `--window-size` (pixels).
    pub window: [u32; 2],
}

impl Default for GuiOptions {
    fn default() -> Self {
        GuiOptions {
            view: crate::gui::GuiConfig::default(),
            delay_ms: 1000.0,
            window: [1280, 960],
        }
    }
}

/// A failure of the SUMO feed.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// SUMO could not be started.
    #[error("cannot start sumo")]
    Launch(#[from] traci_client::LaunchError),
    /// The network's projection is not understood.
    #[error("the network's frames")]
    Frames(#[from] FrameError),
    /// SUMO died or stopped answering during the run, or answered what the feed cannot use.
    #[error("sumo died at simulation time {time:.0} s{}{}", exit.as_ref().map(|e| format!(" (sumo {e})")).unwrap_or_default(), quoted(last_lines, log))]
    SumoDied {
        /// SUMO time of the last completed step.
        time: f64,
        /// How SUMO ended, in words (`was killed by SIGKILL`), when it has.
        exit: Option<Box<str>>,
        /// What the feed saw.
        #[source]
        cause: FeedCause,
        /// SUMO's `Error:` lines, or its last lines.
        last_lines: Vec<String>,
        /// The log file.
        log: PathBuf,
    },
    /// The recording could not be written.
    #[error(transparent)]
    Record(#[from] RecordingError),
    /// Closing the connection failed.
    #[error("closing sumo")]
    Close(ClientError),
}

/// What ended a run early.
#[derive(Debug, thiserror::Error)]
pub enum FeedCause {
    /// The connection failed.
    #[error(transparent)]
    Client(#[from] ClientError),
    /// A reply the core cannot use.
    #[error(transparent)]
    Core(#[from] CoreError),
}

/// `"; its log X ends: a | b"`, or `"; its log X is empty"` when SUMO wrote nothing.
fn quoted(lines: &[String], log: &Path) -> String {
    if lines.is_empty() {
        format!("; its log {} holds nothing", log.display())
    } else {
        format!("; its log {} ends: {}", log.display(), lines.join(" | "))
    }
}

impl BridgeError {
    /// What the user can do about it.
    pub fn fix(&self) -> String {
        match self {
            BridgeError::Launch(_) => "check that SUMO runs (`dreamr sumo locate`) and that the network builds (`dreamr networks build NAME --force`)".into(),
            BridgeError::Frames(_) => "rebuild the network (`dreamr networks build NAME --force`); its <location> projection cannot be read".into(),
            BridgeError::SumoDied { log, .. } => format!(
                "the outputs so far are kept; see SUMO's log {} for why it stopped, then run again",
                log.display()
            ),
            BridgeError::Record(_) => "check that the recording's directory can be written".into(),
            BridgeError::Close(_) => "none needed: the run's outputs are complete; SUMO's own outputs may be cut short".into(),
        }
    }
}

impl From<BridgeError> for FeedError {
    fn from(e: BridgeError) -> Self {
        FeedError::Source(Box::new(e))
    }
}

/// Where the feed's wall time went (for the benchmark).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FeedTimings {
    /// Waiting for the steps' round trips (SUMO stepping, the reply's bytes on the socket).
    pub sumo_step: Duration,
    /// Waiting for the other round trips: routes, lights, travel times, requests.
    pub queries: Duration,
    /// The bridge's own cost in epochs: the wall time of `next_epoch` minus the time a message
    /// was outstanding at SUMO (`Client::sumo_busy`), i.e. the time SUMO waited for the bridge.
    pub bridge: Duration,
    /// The bridge's work done while SUMO worked: `bridge` plus this is the wall time of
    /// `next_epoch` minus every wait on the socket, the whole of the bridge's work.
    pub overlapped: Duration,
    /// `bridge` in the last epoch.
    pub last_bridge: Duration,
    /// The whole work (`bridge` + `overlapped`) in the last epoch.
    pub last_work: Duration,
    /// Part of the whole work: decoding the step replies and matching their rows.
    pub decode: Duration,
    /// Part of the whole work: the fleet's per-step update and new routes.
    pub observe: Duration,
    /// Part of the whole work: building the epoch (ETAs, the ETA tracker).
    pub epoch: Duration,
}

/// The SUMO-backed transit feed.
#[derive(Debug)]
pub struct SumoFeed {
    sim: Simulation,
    /// Leads SUMO's process group; dropped after `sim` (fields drop in order), killing
    /// whatever is left of the group.
    _watchdog: Watchdog,
    core: FeedCore,
    reply: Vec<u8>,
    record: Option<Recorder>,
    timings: FeedTimings,
}

impl SumoFeed {
    /// Starts SUMO on `sumocfg` (whose network is `net`), subscribes, and warms up.
    pub fn start(
        sumo: &dreamr_networks::sumo::Sumo,
        sumocfg: &Path,
        net: Arc<Network>,
        cfg: FeedConfig,
    ) -> Result<Self, BridgeError> {
        let frames = Frames::new(&net.location)?;
        let binary = sumo.binary(if cfg.gui { "sumo-gui" } else { "sumo" });
        let mut opts = LaunchOptions::new(binary);
        for (k, v) in sumo.env() {
            opts = opts.env(k, v);
        }
        let mut opts = opts
            .config(sumocfg)
            .arg("--no-step-log")
            .arg("--duration-log.disable");
        for (k, v) in &cfg.sumo_env {
            opts = opts.env(k, v);
        }
        opts.gui = cfg.gui;
        if cfg.gui {
            let g = &cfg.gui_options;
            opts = opts
                .arg("--delay")
                .arg(format!("{}", g.delay_ms))
                .arg("--window-size")
                .arg(format!("{},{}", g.window[0], g.window[1]));
            // Next to SUMO's log (the run's output directory), else in the temp directory.
            let settings = match &cfg.log_path {
                Some(log) => log.with_file_name("sumo-gui-settings.xml"),
                None => std::env::temp_dir()
                    .join(format!("dreamr-gui-settings-{}.xml", std::process::id())),
            };
            match std::fs::write(&settings, crate::gui::SETTINGS) {
                Ok(()) => opts = opts.arg("--gui-settings-file").arg(&settings),
                Err(e) => tracing::warn!(
                    "cannot write {}: {e}; sumo-gui uses its own view settings",
                    settings.display()
                ),
            }
        }
        opts.log_path = cfg.log_path.clone();
        opts.args.extend(cfg.sumo_args.iter().cloned());
        // SUMO in a process group of its own, killed with this process however it ends (see
        // dreamr_networks::process); the terminal's Ctrl-C reaches only this process, which
        // ends the run cleanly.
        let watchdog = Watchdog::start().map_err(|source| {
            BridgeError::Launch(traci_client::LaunchError::Spawn {
                program: "/bin/sh (the watchdog of sumo's process group)".into(),
                source,
            })
        })?;
        let sim = traci_client::launch_with(
            || {
                let mut c = std::process::Command::new(&opts.program);
                c.envs(opts.env.iter().map(|(k, v)| (k, v)));
                watchdog.adopt(&mut c);
                c
            },
            &opts,
        )?;
        if cfg.pin_cpus {
            pin_cpus(sim.process.pid());
        }
        let record = cfg.record.as_deref().map(Recorder::create).transpose()?;
        let core = FeedCore::new(net, frames, cfg.core());
        let mut feed = SumoFeed {
            sim,
            _watchdog: watchdog,
            core,
            reply: Vec::new(),
            record,
            timings: FeedTimings::default(),
        };
        feed.drive()?;
        Ok(feed)
    }

    /// Does what the core asks until it has an epoch (or nothing to do).
    fn drive(&mut self) -> Result<Option<Epoch>, BridgeError> {
        loop {
            let clock = Instant::now();
            let mut waited = self.sim.client().io_wait();
            match self.core.poll() {
                Next::Send(q, bytes) => {
                    let sent = self.sim.clients[0].send_message(bytes);
                    if let Some(r) = self.record.as_mut() {
                        r.put(bytes)?;
                    }
                    sent.map_err(|e| self.died(e.into()))?;
                    waited = self.charge_wait(q, waited);
                }
                Next::Recv(q) => {
                    let got = self.sim.client().recv_reply(&mut self.reply);
                    got.map_err(|e| self.died(e.into()))?;
                    if let Some(r) = self.record.as_mut() {
                        r.put(&self.reply)?;
                    }
                    waited = self.charge_wait(q, waited);
                    let handled = Instant::now();
                    let res = self.core.handle(&mut self.reply);
                    res.map_err(|e| self.died(e.into()))?;
                    if q == Query::Step {
                        self.timings.decode += handled.elapsed();
                    }
                }
                Next::Work => {
                    self.core.work();
                    self.timings.observe += clock.elapsed();
                }
                Next::Prefetch => {
                    let client: &traci_client::Client = &self.sim.clients[0];
                    while !client.reply_arrived() && self.core.prefetch() {}
                    self.timings.epoch += clock.elapsed();
                }
                Next::Epoch(e) => {
                    self.timings.epoch += clock.elapsed();
                    return Ok(Some(e));
                }
                Next::Idle => return Ok(None),
            }
            let _ = waited;
        }
    }

    /// Adds the socket time since `from` to the wait of `q`'s kind; the socket time now.
    fn charge_wait(&mut self, q: Query, from: Duration) -> Duration {
        let now = self.sim.client().io_wait();
        let waited = now.saturating_sub(from);
        match q {
            Query::Step => self.timings.sumo_step += waited,
            _ => self.timings.queries += waited,
        }
        now
    }

    /// The fleet (ETA tracker, positions, network, frames).
    pub fn fleet(&self) -> &Fleet {
        self.core.fleet()
    }

    /// Where the wall time went so far.
    pub fn timings(&self) -> FeedTimings {
        self.timings
    }

    /// The core's counts so far.
    pub fn counts(&self) -> FeedCounts {
        self.core.counts()
    }

    /// SUMO's step length (s).
    pub fn step_length(&self) -> f64 {
        self.core.step_length()
    }

    /// SUMO's clock.
    pub fn clock(&self) -> crate::feed_core::Clock {
        self.core.clock()
    }

    /// Events so far with their episode times.
    pub fn events(&self) -> &[(f64, FleetEvent)] {
        self.core.events()
    }

    /// The TraCI client, to script a scenario (reroute, remove a vehicle) between epochs.
    pub fn sumo_client(&mut self) -> &mut traci_client::Client {
        self.sim.client()
    }

    /// The SUMO process id (tests kill it to check the error path).
    pub fn sumo_pid(&self) -> u32 {
        self.sim.process.pid()
    }

    /// SUMO's log file.
    pub fn log_path(&self) -> &Path {
        self.sim.process.log_path()
    }

    /// Closes the connection and waits for SUMO to exit (so its outputs are complete).
    pub fn close(mut self) -> Result<(), BridgeError> {
        if let Some(r) = self.record.as_mut() {
            r.flush()?;
        }
        self.sim.close().map_err(BridgeError::Close)
    }

    fn died(&mut self, cause: FeedCause) -> BridgeError {
        // Give a dying SUMO a moment to finish writing its log (and be reaped, to say how it
        // ended); one still running after that was killed here, which says nothing about it.
        let exited = self.sim.process.try_wait().ok().flatten().or_else(|| {
            std::thread::sleep(Duration::from_millis(500));
            self.sim.process.try_wait().ok().flatten()
        });
        if exited.is_none() {
            let _ = self.sim.process.kill();
        }
        let log = self.sim.process.log_path().to_path_buf();
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        BridgeError::SumoDied {
            time: self.core.clock().now.0,
            exit: exited.map(|s| dreamr_networks::process::describe_exit(s).into_boxed_str()),
            cause,
            last_lines: traci_client::launcher::error_lines(&text),
            log,
        }
    }
}

impl TransitFeed for SumoFeed {
    fn epoch_duration(&self) -> f64 {
        self.core.epoch_duration()
    }

    fn next_epoch(&mut self) -> Result<Option<Epoch>, FeedError> {
        if !self.core.begin_epoch() {
            return Ok(None);
        }
        let clock = Instant::now();
        let waited = self.sim.client().io_wait();
        let busy = self.sim.client().sumo_busy();
        let epoch = self.drive()?;
        let waits = self.sim.client().io_wait() - waited;
        let busy = self.sim.client().sumo_busy() - busy;
        let wall = clock.elapsed();
        let own = wall.saturating_sub(busy);
        let work = wall.saturating_sub(waits);
        self.timings.bridge += own;
        self.timings.overlapped += work.saturating_sub(own);
        self.timings.last_bridge = own;
        self.timings.last_work = work;
        Ok(epoch)
    }

    fn request(&mut self, request: FeedRequest) {
        self.core.request(request);
    }

    fn take_renames(&mut self) -> Vec<(String, String)> {
        self.core.take_renames()
    }
}

/// Pins SUMO (process `sumo_pid`, every thread) to CPU 1 and the calling thread to CPU 0, with
/// util-linux's `taskset`; on failure (not Linux, no `taskset`, fewer than two CPUs, CPUs 0
/// and 1 not allowed) it logs a warning and leaves both unpinned.
///
/// Why: SUMO and the bridge take turns (lockstep over the socket), and on one core each
/// evicts the other's data from that core's L1 and L2: the bridge then pays a cache miss for
/// every car it touches. On their own cores each keeps its caches (see the bridge README).
/// Threads this thread starts afterwards inherit CPU 0 only, so this is opt-in.
pub fn pin_cpus(sumo_pid: u32) {
    if std::thread::available_parallelism().map_or(1, |n| n.get()) < 2 {
        tracing::warn!("pinning CPUs: fewer than 2 CPUs available, not pinned");
        return;
    }
    let taskset = |args: &[&str]| {
        std::process::Command::new("taskset")
            .args(args)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    };
    // `/proc/thread-self` links to `<pid>/task/<tid>`.
    let tid = std::fs::read_link("/proc/thread-self")
        .ok()
        .and_then(|p| p.file_name()?.to_str()?.parse::<u32>().ok());
    let pinned = taskset(&["-a", "-p", "-c", "1", &sumo_pid.to_string()])
        && tid.is_some_and(|t| taskset(&["-p", "-c", "0", &t.to_string()]));
    if !pinned {
        tracing::warn!("pinning CPUs: taskset failed (util-linux, Linux only); not pinned");
    }
}
