//! `dreamr run` and `dreamr export-episode`: the HHP co-simulation on a SUMO network, and the
//! network's traffic written as a DreamrHHP episode file.
//!
//! `dreamr run` with no arguments is the README's main job: SUMO found (or installed), the
//! default network built, the policies loaded (or solved and cached), one episode run, a short
//! summary printed, each long stage with its progress on stderr.
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use anyhow::{Context as _, bail};
use clap::Args;
use dreamr_bridge::net::{Network, read_net};
use dreamr_bridge::session::{SessionConfig, SessionReport, default_start_goal, run_session};
use dreamr_bridge::sumo_feed::{FeedConfig, SumoFeed};
use dreamr_networks::sumocfg::Scenario;
use dreamr_networks::{BuildOptions, BuiltNetwork, Progress, Recipe};
use dreamr_planner::agent::{AgentConfig, AgentKind, HhpAgent, RhcAgent};
use dreamr_planner::episode::{EpisodeHeader, EpisodeWriter};
use dreamr_planner::feed::{TransitFeed, Vec2};
use dreamr_planner::params::Params;
use dreamr_planner::sim::Agent;
use indicatif::{ProgressBar, ProgressStyle};

use crate::cmd::sumo::VersionArgs;
use crate::interrupt::INTERRUPTED;

/// What a Ctrl-C prints once the co-simulation or the export is under way.
const ON_SIGNAL: &str =
    "interrupted: finishing the current epoch and writing the outputs (again to quit)";

/// Traffic settings shared by `run` and `export-episode`.
#[derive(Debug, Args)]
pub struct TrafficArgs {
    /// A built-in network (`dreamr networks list`), a recipe .toml, or a SUMO scenario's
    /// .sumocfg (run with its own demand, begin, end and step length).
    #[arg(long, default_value = dreamr_networks::DEFAULT_NETWORK)]
    network: String,
    /// Seed: SUMO's, the drone's noise, and the drawn start and goal [default: 1; a SUMO
    /// scenario keeps its configuration's own SUMO seed unless this is given].
    #[arg(long)]
    seed: Option<u64>,
    /// Episode length after the warm-up, minutes (the paper: 30).
    #[arg(long, default_value_t = 30.0, value_parser = super::minutes)]
    minutes: f64,
    /// SUMO seconds simulated before the episode starts, so there is traffic (from the
    /// scenario's begin: episode time 0 is begin + warm-up).
    #[arg(long, default_value_t = 120.0, value_parser = super::seconds)]
    warmup: f64,
    /// Planner epoch, seconds (the paper: 5).
    #[arg(long, default_value_t = 5.0, value_parser = super::positive_seconds)]
    epoch: f64,
    /// What the drone may ride: vehicle classes, `vtype:TYPE` and `id:PATTERN` (glob),
    /// comma-separated, or `all` (e.g. `passenger,bus`, `vtype:taxi`, `id:bus_*`). The others
    /// are traffic only, never offered to the planner.
    #[arg(long, default_value = "passenger,bus", value_name = "WHAT")]
    ride: dreamr_bridge::ride::RideFilter,
    /// Minimum spacing of a car's waypoints along its route, metres.
    #[arg(long, default_value_t = 150.0, value_parser = super::metres)]
    waypoint_spacing: f64,
    /// Drone start "x,y" in the planner frame (metres from the network centre) [default: near the centre].
    #[arg(long, value_parser = parse_xy)]
    start: Option<Vec2>,
    /// Drone goal "x,y" in the planner frame [default: near a corner, drawn with the seed].
    #[arg(long, value_parser = parse_xy)]
    goal: Option<Vec2>,
    /// Pin SUMO to CPU 1 and this process's main thread to CPU 0 (Linux, needs `taskset`):
    /// less bridge cost per epoch; threads started later share CPU 0 (see bridge/README.md).
    #[arg(long)]
    pin_cpus: bool,
    /// Start the ETA model from free flow instead of the network's calibrated prior (20
    /// minutes of its own demand with a seed of its own, made once per network and cached).
    #[arg(long)]
    no_eta_prior: bool,
    #[command(flatten)]
    version: VersionArgs,
}

/// Arguments of `dreamr run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    #[command(flatten)]
    traffic: TrafficArgs,
    /// The agent: hhp, rhc (the receding-horizon control baseline), direct, or hover (the
    /// drone holds its start for the whole episode: a traffic-only run, e.g. to measure ETAs
    /// with `--sumo-outputs` and `dreamr eta-check`).
    #[arg(long, default_value = "hhp")]
    agent: AgentKind,
    /// Energy weight alpha of the cost (paper eq. 3).
    #[arg(long, value_parser = super::unit_interval, default_value_t = 0.5)]
    alpha: f64,
    /// Abort risk factor beta, in [0, 1] (paper eq. 9; solved with the parameters' `betas`).
    #[arg(long, value_parser = super::unit_interval, default_value_t = 0.75)]
    beta: f64,
    /// Planner parameters (TOML) [default: the paper's].
    #[arg(long, value_name = "FILE")]
    params: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Write the trace gzip-compressed as <out>/trace.json.gz (the same bytes inside; about
    /// 3.5x smaller: 11 MB instead of 38 MB for the main job).
    #[arg(long)]
    compress_trace: bool,
    /// Also write SUMO's own outputs (FCD, trip info, vehicle routes) into <out>/sumo/.
    #[arg(long)]
    sumo_outputs: bool,
    /// Cooperative pickups: a car the drone waits for stops this many seconds at the waypoint.
    #[arg(long, value_name = "SECONDS", value_parser = super::positive_seconds)]
    pickup_stop: Option<f64>,
    /// Watch the run in sumo-gui: the view follows the drone (a red disc), its planned path
    /// drawn (flights blue, rides orange, as in map.svg) and the car it flies to or rides
    /// painted in the same colours. Needs a display (DISPLAY, or `xvfb-run`).
    #[arg(long)]
    gui: bool,
    /// With --gui: wall milliseconds per SUMO step (sumo-gui's --delay) [default: the step
    /// length, i.e. real time; 0: as fast as it can].
    #[arg(long, value_name = "MS", value_parser = super::millis, requires = "gui")]
    gui_delay: Option<f64>,
    /// With --gui: move and zoom the view to the drone every epoch (the default).
    #[arg(long, overrides_with = "no_gui_follow")]
    gui_follow: bool,
    /// With --gui: leave the view where the user puts it.
    #[arg(long, overrides_with = "gui_follow")]
    no_gui_follow: bool,
    /// With --gui: save the view every epoch as DIR/epoch-NNNNN.png (frames for a video).
    #[arg(long, value_name = "DIR", requires = "gui")]
    gui_screenshots: Option<PathBuf>,
}

/// Arguments of `dreamr export-episode`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    #[command(flatten)]
    traffic: TrafficArgs,
    /// Output file [default: out/<network>-episode.json]; a name ending in .gz is written
    /// gzip-compressed (the planner and `dreamr simulate --episode` read either).
    #[arg(long, short)]
    out: Option<PathBuf>,
}

impl TrafficArgs {
    /// The seed (1 unless given).
    fn seed(&self) -> u64 {
        self.seed.unwrap_or(1)
    }
}

/// The farthest a start or goal can be from the network's centre before it is absurd (the
/// bounds check against the network comes after the build; this one is at parse time).
const MAX_XY: f64 = 1.0e6;

/// `"x,y"` in metres: two finite numbers within [`MAX_XY`].
fn parse_xy(s: &str) -> Result<Vec2, String> {
    let (x, y) = s
        .split_once(',')
        .ok_or_else(|| format!("expected \"x,y\", found \"{s}\""))?;
    let num = |v: &str| match v.trim().parse::<f64>() {
        Ok(n) if n.is_finite() && n.abs() <= MAX_XY => Ok(n),
        Ok(n) => Err(format!(
            "\"{}\" is {n}, expected a finite number of metres within +-{MAX_XY}",
            v.trim()
        )),
        Err(_) => Err(format!("\"{}\" is not a number", v.trim())),
    };
    Ok([num(x)?, num(y)?])
}

/// The start and goal (the flags', else drawn with the seed), checked to lie inside the
/// network's bounds (its `convBoundary`, centred: the planner frame).
fn start_goal(t: &TrafficArgs, net: &Network, name: &str) -> anyhow::Result<(Vec2, Vec2)> {
    let b = net.location.conv_boundary;
    let (s0, g0) = default_start_goal(b, t.seed());
    let half = [(b[2] - b[0]) / 2.0, (b[3] - b[1]) / 2.0];
    for (flag, p) in [("--start", t.start), ("--goal", t.goal)] {
        let Some(p) = p else { continue };
        if p[0].abs() > half[0] || p[1].abs() > half[1] {
            return crate::fix::invalid(
                format!(
                    "{flag} {},{} is outside network {name}, which spans x {:.0}..{:.0} m and y {:.0}..{:.0} m in the planner frame (metres from the network's centre)",
                    p[0], p[1], -half[0], half[0], -half[1], half[1]
                ),
                format!("give {flag} inside those bounds, or leave it out for the default"),
            );
        }
    }
    Ok((t.start.unwrap_or(s0), t.goal.unwrap_or(g0)))
}

fn spinner(msg: String) -> ProgressBar {
    let bar = ProgressBar::new_spinner();
    bar.set_style(
        ProgressStyle::with_template("{spinner} {msg} {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
    );
    bar.set_message(msg);
    bar.enable_steady_tick(Duration::from_millis(120));
    bar
}

fn epoch_bar(total: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(total);
    let template = format!("{what} [{{bar:30}}] {{pos}}/{{len}} s simulated {{elapsed}}");
    bar.set_style(
        ProgressStyle::with_template(&template).unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// SUMO, the network (built if needed) or the user's scenario, and the parsed road network.
pub(crate) struct World {
    pub(crate) sumo: dreamr_networks::sumo::Sumo,
    /// The network's or scenario's name.
    pub(crate) name: String,
    /// What identifies the inputs: the network's build key, or for a scenario a hash of its
    /// configuration's path and bytes.
    pub(crate) key: String,
    /// The configuration SUMO runs.
    pub(crate) sumocfg: PathBuf,
    pub(crate) attribution: Option<String>,
    /// Set for a user's SUMO scenario (a .sumocfg, or a recipe of kind sumocfg).
    pub(crate) scenario: Option<Scenario>,
    pub(crate) net: Arc<Network>,
    /// The travel times every run on it starts from (see [`eta_prior`]); `None`: free flow.
    pub(crate) eta_prior: Option<Arc<dreamr_bridge::travel_times::TravelTimes>>,
}

/// Whether `--network` names a file rather than a built-in network.
fn is_path(network: &str) -> bool {
    network.contains('/')
        || [".toml", ".sumocfg", ".xml"]
            .iter()
            .any(|e| network.to_ascii_lowercase().ends_with(e))
}

/// The world of `t`, with its ETA prior unless `--no-eta-prior`.
fn world_with_prior(t: &TrafficArgs) -> anyhow::Result<World> {
    let mut w = world_of(&t.network, &t.version)?;
    if !t.no_eta_prior {
        w.eta_prior = Some(eta_prior(&w, t.epoch)?);
    }
    Ok(w)
}

/// SUMO found (or installed) and `network` (a built-in name, a recipe .toml, or a SUMO
/// scenario's .sumocfg) built (if a recipe) and read.
pub(crate) fn world_of(network: &str, version: &VersionArgs) -> anyhow::Result<World> {
    // A scenario's configuration is read before SUMO is looked for: its mistakes come first.
    let scenario = if is_path(network) {
        Scenario::load(std::path::Path::new(network))
            .with_context(|| format!("network {network}"))?
    } else {
        None
    };
    crate::interrupt::stage("locating SUMO");
    let bar = spinner("locating SUMO (installing it into .dreamr/ if missing)".into());
    let sumo = dreamr_networks::sumo::locate_or_install(&version.options());
    bar.finish_and_clear();
    let sumo = sumo.context("finding SUMO (try `dreamr sumo install`)")?;
    if let Some(s) = scenario {
        let c = &s.config;
        let net = read_net(&c.net_file).with_context(|| {
            format!(
                "reading the road network {} of {}",
                c.net_file.display(),
                c.file.display()
            )
        })?;
        let key = scenario_key(&s)?;
        return Ok(World {
            sumo,
            name: s.name.clone(),
            key,
            sumocfg: c.file.clone(),
            attribution: s.attribution.clone(),
            net: Arc::new(net),
            scenario: Some(s),
            eta_prior: None,
        });
    }
    let recipe = Recipe::load(network).with_context(|| format!("network {network}"))?;
    crate::interrupt::stage("building the network");
    let bar = spinner(format!("network {}", recipe.name));
    let built = dreamr_networks::build(&sumo, &recipe, &BuildOptions::default(), &mut |p| {
        if let Progress::Started {
            stage,
            index,
            total,
            ..
        } = p
        {
            bar.set_message(format!(
                "network {}: [{index}/{total}] {stage}",
                recipe.name
            ));
        }
    });
    bar.finish_and_clear();
    let built: BuiltNetwork = built.map_err(|e| match e {
        // `networks build`'s hint names its own flags; `run` has neither.
        dreamr_networks::NetworkError::MissingData { path, dir } => anyhow::anyhow!(
            "building network {}: data file {} not found (data directory {}); set DREAMR_OSM_DIR to the directory holding it, or build the network first with `dreamr networks build {} --data-dir DIR` (or `--download` for a recipe with a bbox)",
            recipe.name,
            path.display(),
            dir.display(),
            recipe.name
        ),
        e => anyhow::Error::new(e).context(format!("building network {}", recipe.name)),
    })?;
    let net = read_net(&built.net_file).context("reading the network")?;
    Ok(World {
        sumo,
        name: built.recipe.name.clone(),
        key: built.key.clone(),
        sumocfg: built.sumocfg.clone(),
        attribution: built.recipe.attribution.clone(),
        scenario: None,
        net: Arc::new(net),
        eta_prior: None,
    })
}

/// The ETA prior of `w`'s network and demand for runs with epochs of `epoch` seconds, read
/// from the project cache or made there by a calibration pass (see
/// `dreamr_bridge::eta_prior`): 20 minutes of the scenario's own demand from its begin, with
/// a SUMO seed of its own, every vehicle watched.
pub(crate) fn eta_prior(
    w: &World,
    epoch: f64,
) -> anyhow::Result<Arc<dreamr_bridge::travel_times::TravelTimes>> {
    use dreamr_bridge::eta_prior::{Calibration, calibration_config, load_or_calibrate};
    let cal = Calibration::for_epoch(epoch);
    let mut base = FeedConfig {
        epoch_duration: epoch,
        warmup: 0.0,
        horizon: cal.window,
        ride: "all".parse().map_err(|e| anyhow::anyhow!("{e}"))?,
        ..FeedConfig::default()
    };
    let mut left = None;
    if let Some(s) = &w.scenario {
        if let Some(end) = s.config.end {
            let l = end - s.config.begin;
            base.horizon = base.horizon.min(l);
            left = Some(l);
        }
        apply_scenario(s, (epoch, 0.0), Some(cal.seed), &mut base)?;
    }
    let cfg = calibration_config(&base, &cal, left);
    crate::interrupt::stage("calibrating the ETA prior");
    let dir = dreamr_networks::cache::project_cache_dir().join("eta-priors");
    let bar = std::cell::OnceCell::new();
    let prior = load_or_calibrate(
        &dir,
        &w.key,
        &w.name,
        &w.sumo,
        &w.sumocfg,
        w.net.clone(),
        &cal,
        cfg,
        &mut || {
            bar.get_or_init(|| {
                spinner(format!(
                    "calibrating the ETA prior of {} ({:.0} min of its own demand, once per network)",
                    w.name,
                    cal.window / 60.0
                ))
            });
        },
    );
    if let Some(b) = bar.get() {
        b.finish_and_clear();
    }
    let prior = prior.map_err(|e| {
        let fix = e.fix();
        anyhow::Error::new(e)
            .context(format!("the ETA prior of {}", w.name))
            .context(fix)
    })?;
    Ok(prior)
}

/// A scenario's key: SHA-256 over its options and the bytes of its configuration, net, route
/// and additional files (a sweep refuses to resume on other inputs).
fn scenario_key(s: &Scenario) -> anyhow::Result<String> {
    use sha2::{Digest as _, Sha256};
    let c = &s.config;
    let mut h = Sha256::new();
    h.update(s.options.join("\0").as_bytes());
    let files = [&c.file, &c.net_file]
        .into_iter()
        .chain(&c.route_files)
        .chain(&c.additional_files);
    for f in files {
        let mut file = std::fs::File::open(f)
            .with_context(|| format!("opening {} of the scenario", f.display()))?;
        std::io::copy(&mut file, &mut h).with_context(|| format!("reading {}", f.display()))?;
    }
    let hex: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
    Ok(format!("sumocfg {hex}"))
}

fn feed_config(t: &TrafficArgs, w: &World) -> anyhow::Result<FeedConfig> {
    if !(t.minutes > 0.0 && t.epoch > 0.0 && t.warmup >= 0.0 && t.waypoint_spacing > 0.0) {
        bail!(
            "--minutes, --epoch and --waypoint-spacing must be positive and --warmup not negative"
        );
    }
    let mut cfg = FeedConfig {
        epoch_duration: t.epoch,
        warmup: t.warmup,
        horizon: t.minutes * 60.0,
        ..FeedConfig::default()
    };
    cfg.waypoints.min_spacing = t.waypoint_spacing;
    cfg.pin_cpus = t.pin_cpus;
    cfg.ride = t.ride.clone();
    cfg.prior = w.eta_prior.clone();
    match &w.scenario {
        None => cfg.sumo_args = vec!["--seed".into(), t.seed().to_string().into()],
        Some(s) => apply_scenario(s, (t.epoch, t.warmup), t.seed, &mut cfg)?,
    }
    Ok(cfg)
}

/// A user's scenario in `cfg`: its options and what dreamr sets over them (`--seed` when
/// `seed` is given), the epoch checked against its step length, the episode cut to its end.
pub(crate) fn apply_scenario(
    s: &Scenario,
    (epoch, warmup): (f64, f64),
    seed: Option<u64>,
    cfg: &mut FeedConfig,
) -> anyhow::Result<()> {
    let c = &s.config;
    let step = c.step_length;
    let steps = epoch / step;
    if !(steps >= 1.0 - 1e-9 && (steps - steps.round()).abs() < 1e-6) {
        let fit = (steps.round().max(1.0) * step * 1e6).round() / 1e6;
        bail!(
            "--epoch {} s is not a whole number of the scenario's steps ({step} s, {}): give --epoch a multiple of the step length, e.g. --epoch {fit}",
            epoch,
            c.file.display()
        );
    }
    if !(0.1 - 1e-9..=1.0 + 1e-9).contains(&step) {
        tracing::warn!(
            "the scenario's step length is {step} s; dreamr is tested with 0.1 to 1 s (more steps per epoch cost more bridge work, longer ones see less of a passing car)"
        );
    }
    if let Some(end) = c.end {
        let left = end - c.begin - warmup;
        if left < epoch {
            bail!(
                "the scenario ends at {end} s, {} s after its begin ({} s): a warm-up of {} s leaves no epoch; give a shorter --warmup",
                end - c.begin,
                c.begin,
                warmup
            );
        }
        if left + 1e-6 < cfg.horizon {
            let cut = (left / epoch).floor() * epoch;
            tracing::warn!(
                "the scenario ends at {end} s: the episode is cut to {cut} s after the warm-up (--minutes asked for {} s)",
                cfg.horizon
            );
            cfg.horizon = cut;
        }
    }
    // SUMO loads the configuration itself (-c); the recipe's options follow it, then what
    // dreamr must own.
    cfg.sumo_args = s.options.iter().map(Into::into).collect();
    let mut owned: Vec<(&str, String)> = vec![
        ("remote-port", "(a free port)".into()),
        ("no-step-log", "true".into()),
        ("duration-log.disable", "true".into()),
    ];
    if let Some(seed) = seed {
        cfg.sumo_args
            .extend(["--seed".into(), seed.to_string().into()]);
        owned.push(("seed", seed.to_string()));
    }
    for (name, ours) in owned {
        match c.option(name) {
            Some(theirs) => tracing::info!(
                "dreamr sets --{name} {ours} on SUMO's command line, over the scenario's {theirs}"
            ),
            None => tracing::info!("dreamr sets --{name} {ours} on SUMO's command line"),
        }
    }
    for (name, _) in &c.gui_only {
        tracing::debug!("the scenario's gui-only option {name} applies only with --gui");
    }
    tracing::info!(
        "scenario {}: net {}, begin {} s, step {step} s ({} steps per epoch), episode time 0 at SUMO time {} s",
        c.file.display(),
        c.net_file.display(),
        c.begin,
        steps.round(),
        c.begin + warmup
    );
    Ok(())
}

/// Runs `dreamr run`.
pub fn run(args: RunArgs) -> anyhow::Result<()> {
    let t = &args.traffic;
    // Every input is checked before SUMO is located, the network built or a policy solved;
    // start and goal need the network's bounds, so they are checked after its build (a
    // no-op on a cached network) and before the policy solve and SUMO's start.
    let params = super::load_params(args.params.as_deref())?;
    super::check_out_dir("--out", &args.out)?;
    if args.gui {
        super::check_display()?;
    }
    if let Some(dir) = &args.gui_screenshots {
        super::check_out_dir("--gui-screenshots", dir)?;
    }
    let w = world_with_prior(t)?;
    let mut feed = feed_config(t, &w)?;
    let (start, goal) = start_goal(t, &w.net, &w.name)?;
    let mut agent = make_agent(
        args.agent,
        &params,
        (args.alpha, args.beta),
        t.seed(),
        start,
        goal,
    )?;
    let model = dreamr_planner::dynamics::DroneModel::new(&params);
    let rules = dreamr_planner::sim::SimRules::new(&params);
    feed.gui = args.gui;
    if args.gui {
        let step = w.scenario.as_ref().map_or(1.0, |s| s.config.step_length);
        feed.gui_options.delay_ms = args.gui_delay.unwrap_or(step * 1000.0);
        feed.gui_options.view.follow = !args.no_gui_follow;
        if let Some(dir) = &args.gui_screenshots {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
            // sumo-gui resolves a relative name against its own working directory.
            let dir = std::path::absolute(dir).unwrap_or_else(|_| dir.clone());
            feed.gui_options.view.screenshots = Some(dir);
        }
    }
    feed.pickup_stop = args.pickup_stop;
    if args.sumo_outputs {
        let dir = args.out.join("sumo");
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        for (flag, file) in [
            ("--fcd-output", "fcd.xml"),
            ("--tripinfo-output", "tripinfo.xml"),
            ("--vehroute-output", "vehroutes.xml"),
        ] {
            feed.sumo_args
                .extend([flag.into(), dir.join(file).into_os_string()]);
        }
    }
    let horizon = feed.horizon;
    let cfg = SessionConfig {
        network: w.name.clone(),
        out_dir: args.out.clone(),
        feed,
        start: Some(start),
        goal: Some(goal),
        seed: t.seed(),
        pickup: args.pickup_stop.is_some(),
        attribution: w.attribution.clone(),
        compress_trace: args.compress_trace,
        interrupt: Some(&INTERRUPTED),
    };
    // From here on a Ctrl-C ends the run cleanly; before it (network build, policy solve)
    // there is nothing partial to keep, so it stops the process as usual.
    crate::interrupt::cooperate(ON_SIGNAL);
    let bar = epoch_bar(horizon as u64, "co-simulating");
    let report = run_session(
        &w.sumo,
        &w.sumocfg,
        w.net.clone(),
        &cfg,
        agent.as_mut(),
        &model,
        &rules,
        &mut |s| bar.set_position(s as u64),
    );
    bar.finish_and_clear();
    let report = report.context("running the co-simulation")?;
    summary(&report, &args.out);
    if let Some(e) = &report.error {
        let trace = report.outputs.first().cloned().unwrap_or_default();
        let fix = if e.starts_with(dreamr_planner::sim::INTERRUPTED) {
            "none needed: the outputs up to the interrupt are kept; run again for a whole episode"
                .to_string()
        } else {
            format!(
                "the outputs so far are kept in {}; SUMO's log, named above, says why it stopped; run again",
                args.out.display()
            )
        };
        return crate::fix::invalid(
            format!(
                "the run ended early (partial trace kept in {}): {e}",
                trace.display()
            ),
            fix,
        );
    }
    Ok(())
}

fn summary(r: &SessionReport, out: &std::path::Path) {
    let m = &r.metrics;
    let outcome = if m.success {
        "reached the goal"
    } else {
        "did not reach the goal"
    };
    println!(
        "{}: the drone {outcome} in {:.0} s ({} epochs), {} ride(s) of {:.0} m in all, {:.0} m flown, cost {:.1}",
        r.network,
        m.time,
        m.steps,
        r.rides.len(),
        // fold from +0.0: an empty f64 sum is -0.0 and would print "-0 m"
        r.rides.iter().fold(0.0, |a, x| a + x.distance),
        m.distance_flown,
        m.cost
    );
    let e = &r.events;
    println!(
        "traffic: {} departures, {} arrivals, {} teleports, {} reroutes, {} vanished",
        e.departed, e.arrived, e.teleported, e.rerouted, e.vanished
    );
    if let Some(line) = eta_line(&r.eta) {
        println!("{line}");
    }
    let names: Vec<String> = r
        .outputs
        .iter()
        .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .collect();
    println!("outputs in {} ({})", out.display(), names.join(", "));
}

/// The summary's ETA line: the 30-120 s bucket's median error, or, when no car passed a
/// waypoint predicted that far ahead (a short run, an empty network), that there is nothing to
/// measure rather than a median of nothing.
fn eta_line(eta: &dreamr_bridge::eta_quality::EtaReport) -> Option<String> {
    let (_, s) = eta.error_by_lookahead.get(1)?;
    Some(match s.count {
        0 => "ETA error 30-120 s ahead: not measured (no car passed a waypoint predicted 30-120 s ahead; a longer run gives passes)".into(),
        1 => format!("ETA error 30-120 s ahead: {:.1} s over 1 pass", s.median_abs),
        n => format!(
            "ETA error 30-120 s ahead: median {:.1} s over {n} passes",
            s.median_abs
        ),
    })
}

/// Runs `dreamr export-episode`.
pub fn run_export(args: ExportArgs) -> anyhow::Result<()> {
    let t = &args.traffic;
    if let Some(out) = &args.out {
        super::check_out_file("--out", out)?;
    }
    let w = world_with_prior(t)?;
    let cfg = feed_config(t, &w)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(format!("{}-episode.json", w.name)));
    super::check_out_file("--out", &out)?;
    let (start, goal) = start_goal(t, &w.net, &w.name)?;
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let horizon = cfg.horizon;
    let header = EpisodeHeader {
        num_epochs: (cfg.horizon / cfg.epoch_duration).round() as u32,
        start,
        goal,
        epoch_duration: cfg.epoch_duration,
    };
    let mut feed =
        SumoFeed::start(&w.sumo, &w.sumocfg, w.net.clone(), cfg).context("starting SUMO")?;
    let file =
        std::fs::File::create(&out).with_context(|| format!("creating {}", out.display()))?;
    let file = std::io::BufWriter::new(file);
    // A name ending in .gz gets a gzip stream (the planner reads either).
    let gzip = out
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("gz"));
    let bar = epoch_bar(horizon as u64, "exporting");
    let (epochs, failure) = if gzip {
        let gz = flate2::write::GzEncoder::new(file, flate2::Compression::default());
        let (gz, epochs, failure) = export_epochs(&mut feed, &header, gz, &bar)?;
        gz.finish()
            .and_then(|mut f| f.flush())
            .context("writing the episode")?;
        (epochs, failure)
    } else {
        let (mut f, epochs, failure) = export_epochs(&mut feed, &header, file, &bar)?;
        f.flush().context("writing the episode")?;
        (epochs, failure)
    };
    bar.finish_and_clear();
    if let Some(err) = failure {
        return Err(err.context(format!(
            "export cut short: {} holds the {epochs} epochs before, as a valid episode",
            out.display()
        )));
    }
    feed.close().context("closing SUMO")?;
    println!(
        "{}: {epochs} epochs of SUMO traffic written to {}",
        w.name,
        out.display()
    );
    if let Some(a) = &w.attribution {
        println!("{a}");
    }
    Ok(())
}

/// The feed's epochs into an episode written to `out`, until the feed ends, a Ctrl-C, or an
/// error; returns the stream after the episode's closing bytes (still to be flushed), the
/// epochs written, and what cut the export short, if anything.
fn export_epochs<W: Write>(
    feed: &mut SumoFeed,
    header: &EpisodeHeader,
    out: W,
    bar: &ProgressBar,
) -> anyhow::Result<(W, u32, Option<anyhow::Error>)> {
    let mut writer = EpisodeWriter::new(out, header).context("writing the episode")?;
    // A Ctrl-C, or SUMO failing, ends the export with the epochs so far as a valid (shorter)
    // episode file and a failing exit, as `run` keeps its partial trace.
    crate::interrupt::cooperate(ON_SIGNAL);
    let mut epochs = 0;
    let failure = loop {
        if INTERRUPTED.load(Ordering::SeqCst) {
            break Some(anyhow::anyhow!("interrupted (Ctrl-C)"));
        }
        match feed.next_epoch() {
            Ok(Some(e)) => {
                bar.set_position(e.time as u64);
                if let Err(err) = writer.write_epoch(&e) {
                    break Some(anyhow::Error::new(err).context("writing the episode"));
                }
                epochs += 1;
            }
            Ok(None) => break None,
            Err(err) => break Some(anyhow::Error::new(err).context("running SUMO")),
        }
    };
    let out = writer.finish().context("writing the episode")?;
    Ok((out, epochs, failure))
}

/// The agent of `kind`: RHC on the parameters alone, HHP and the direct flight on the cached
/// policies of (params, alpha, beta), solved first if needed.
fn make_agent(
    kind: AgentKind,
    params: &Params,
    (alpha, beta): (f64, f64),
    seed: u64,
    start: Vec2,
    goal: Vec2,
) -> anyhow::Result<Box<dyn Agent + Send>> {
    let config = AgentConfig {
        seed,
        ..AgentConfig::for_params(params)
    };
    match kind {
        AgentKind::Rhc => return Ok(Box::new(RhcAgent::new(params, alpha, config, start, goal))),
        AgentKind::Hover => return Ok(Box::new(dreamr_planner::agent::HoverAgent)),
        AgentKind::Hhp | AgentKind::Direct => {}
    }
    crate::interrupt::stage("solving or loading the policies");
    let cache = super::policy_cache(super::policy_cache_dir());
    // Only the progress display depends on this; `get` checks every byte of a cached file.
    let cached = cache.path(params, alpha, beta).is_file();
    let bar = if cached {
        spinner(format!("loading policies (alpha {alpha}, beta {beta})"))
    } else {
        let bar = ProgressBar::new(1000);
        let style =
            ProgressStyle::with_template("solving policies [{bar:30}] {percent}% {msg} {elapsed}")
                .unwrap_or_else(|_| ProgressStyle::default_bar());
        bar.set_style(style);
        bar
    };
    let set = cache.get(params, alpha, beta, &|p| {
        bar.set_position((p.overall * 1000.0) as u64);
        bar.set_message(p.to_string());
    });
    bar.finish_and_clear();
    let set = Arc::new(set.context("solving the policies (`dreamr policies build` caches them)")?);
    // RHC and hover returned above: the agents that fly with the policies.
    Ok(if kind == AgentKind::Direct {
        Box::new(dreamr_planner::agent::DirectAgent::new(set, goal, seed))
    } else {
        Box::new(HhpAgent::new(set, config, start, goal))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use dreamr_bridge::eta_quality::{EtaReport, Stats};

    fn report(values: &[f64]) -> EtaReport {
        let bucket = |n: &str, s| (n.to_string(), s);
        EtaReport {
            error_by_lookahead: vec![
                bucket("<30s", Stats::of(&[1.0])),
                bucket("30-120s", Stats::of(values)),
                bucket(">120s", Stats::default()),
            ],
            ..EtaReport::default()
        }
    }

    #[test]
    fn an_empty_eta_sample_says_so() {
        let line = eta_line(&report(&[])).unwrap();
        assert!(
            line.contains("not measured") && !line.contains("0.0"),
            "{line}"
        );
        let line = eta_line(&report(&[4.0])).unwrap();
        assert_eq!(line, "ETA error 30-120 s ahead: 4.0 s over 1 pass");
        let line = eta_line(&report(&[-2.0, 3.0, 8.0])).unwrap();
        assert_eq!(line, "ETA error 30-120 s ahead: median 3.0 s over 3 passes");
        assert_eq!(eta_line(&EtaReport::default()), None);
    }
}
