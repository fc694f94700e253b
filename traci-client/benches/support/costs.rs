//! The cost table: what each kind of request costs SUMO, per variable and per vehicle.
//!
//! `cargo bench -p traci-client --bench compare -- costs [--config X.sumocfg --warmup S]
//! [--sizes 500,2000] [--block N] [--rounds R] [--modes a,b,...]`
//!
//! One SUMO per scenario, stepped to the warm-up time in 10 s `simulationStep`s (nothing asked
//! on the way); then rounds: in each round every mode in turn, right after a block of
//! `alone` (the step and nothing else), subscribes what it reads, takes one step unmeasured
//! (its subscriptions' first results), then `block` measured steps, and unsubscribes. The
//! modes of a round see the same minutes of traffic, and the rounds alternate them, so the
//! machine's load falls on all alike. What counts is SUMO's CPU time over a block (the sum of
//! its threads' `/proc/<pid>/task/*/schedstat`: the time it waits for a core on a loaded
//! machine is not in it) per step, minus that of the `alone` block just before; the table
//! gives medians over the rounds.
//!
//! Modes (`kind:vars`, vars a `+`-list of `pos angle speed road lanepos rindex routeid edges`,
//! or `feed7` for the bridge's seven columns `pos+angle+speed+road+lanepos+rindex+routeid`):
//! - `alone`: the step only.
//! - `ctx:V`: the all-vehicles context subscription (simulation domain, object "", huge range).
//! - `sub:V`: a variable subscription per vehicle (new vehicles subscribed in the step's
//!   message, from the simulation's departed list).
//! - `get:V`: every vehicle's variables as batched GETs after each step (after the id list).
//! - `near:R:V`: a context subscription of the vehicles within R m of a POI at the network's
//!   centre (what a drone's surroundings cost).
//! - `one:V`: one vehicle's variable subscription.
//! - `events`: the simulation's departed, arrived and teleport-start lists (a subscription).
//! - `every:N:V`: a feed that reads every vehicle once in N steps: batched GETs of V after
//!   every N-th step, and at every step the event lists and V of the vehicles within 300 m of
//!   the POI.

use dreamr_networks::sumo::{LocateOptions, Sumo, locate};
use std::path::Path;
use std::time::Instant;
use traci_client::proto::constants as c;
use traci_client::proto::{Color, OwnedValue, Pos2D};
use traci_client::vars::{simulation, vehicle};
use traci_client::{Batch, Client, Domain, LaunchOptions, SubscriptionKey, Var, launch};

type BoxErr = Box<dyn std::error::Error>;

/// The modes of the table, in the order printed.
const DEFAULT_MODES: &[&str] = &[
    "alone",
    "events",
    "ctx:speed",
    "ctx:pos",
    "ctx:road",
    "ctx:routeid",
    "ctx:rindex",
    "ctx:edges",
    "ctx:feed7",
    "sub:speed",
    "sub:feed7",
    "get:speed",
    "get:routeid",
    "get:edges",
    "get:feed7",
    "near:300:feed7",
    "one:feed7",
];

fn var_of(name: &str) -> Result<u8, BoxErr> {
    Ok(match name {
        "pos" => c::VAR_POSITION,
        "angle" => c::VAR_ANGLE,
        "speed" => c::VAR_SPEED,
        "road" => c::VAR_ROAD_ID,
        "lanepos" => c::VAR_LANEPOSITION,
        "rindex" => c::VAR_ROUTE_INDEX,
        "routeid" => c::VAR_ROUTE_ID,
        "edges" => c::VAR_EDGES,
        other => return Err(format!("unknown variable {other}").into()),
    })
}

fn vars_of(list: &str) -> Result<Vec<u8>, BoxErr> {
    if list == "feed7" {
        return vars_of("pos+angle+speed+road+lanepos+rindex+routeid");
    }
    list.split('+').map(var_of).collect()
}

/// `costs ...`: parses the options, measures each scenario, prints its table.
pub fn main(args: &[String]) -> Result<(), BoxErr> {
    let (mut config, mut warmup) = (None::<String>, None::<f64>);
    let (mut sizes, mut block, mut rounds) = (Vec::new(), 5usize, 5usize);
    let mut modes: Vec<String> = DEFAULT_MODES.iter().map(|s| s.to_string()).collect();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut val = || it.next().ok_or_else(|| format!("{a} needs a value"));
        match a.as_str() {
            "--config" => config = Some(val()?.clone()),
            "--warmup" => warmup = Some(val()?.parse()?),
            "--sizes" => {
                sizes = val()?
                    .split(',')
                    .map(str::parse)
                    .collect::<Result<_, _>>()?
            }
            "--block" => block = val()?.parse()?,
            "--rounds" => rounds = val()?.parse()?,
            "--modes" => modes = val()?.split(',').map(str::to_owned).collect(),
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    if !modes.iter().any(|m| m == "alone") {
        modes.insert(0, "alone".into());
    }
    let parsed = modes
        .iter()
        .map(|m| Mode::parse(m))
        .collect::<Result<Vec<_>, _>>()?;
    let sumo = locate(&LocateOptions::default())?;
    let dir = tempfile::tempdir()?;
    if let Some(cfg) = config {
        let warm = warmup.ok_or("--config needs --warmup")?;
        let runs = measure(&sumo, Path::new(&cfg), warm, block, rounds, &parsed)?;
        print_table(Path::new(&cfg), warm, block, &modes, &parsed, &runs);
    }
    for target in sizes {
        let sub = dir.path().join(format!("grid-{target}"));
        std::fs::create_dir_all(&sub)?;
        let files = super::scenario_for(target).generate(&sumo, &sub)?;
        let warm = super::warmup_time(&sumo, &files.config, target)?;
        let runs = measure(&sumo, &files.config, warm, block, rounds, &parsed)?;
        let name = format!("grid for ~{target} vehicles");
        print_table(Path::new(&name), warm, block, &modes, &parsed, &runs);
    }
    Ok(())
}

/// One measured block of a mode.
#[derive(Debug, Clone, Copy, Default)]
struct Run {
    /// SUMO's CPU per step (ms).
    sumo_ms: f64,
    /// This process's CPU per step (ms).
    client_ms: f64,
    /// Wall time per step (ms).
    wall_ms: f64,
    /// Vehicles in the network (mean of before and after).
    vehicles: f64,
    /// Vehicles the mode reported per step (mean).
    reported: f64,
}

/// Per mode its blocks (`.0[mode]`), and per block the `alone` block run just before it
/// (`.1[mode]`; for `alone` itself, its own blocks).
type Measured = (Vec<Vec<Run>>, Vec<Vec<Run>>);

/// Rounds of blocks: per round, every mode's block after an `alone` block.
fn measure(
    sumo: &Sumo,
    cfg: &Path,
    warm: f64,
    block: usize,
    rounds: usize,
    modes: &[Mode],
) -> Result<Measured, BoxErr> {
    eprintln!(
        "== {}: warm-up to {warm} s, {rounds} rounds of {} modes x {block} steps",
        cfg.display(),
        modes.len()
    );
    let opts = LaunchOptions::new(sumo.binary("sumo"))
        .env("SUMO_HOME", &sumo.home)
        .config(cfg)
        .arg("--no-warnings")
        .arg("--no-step-log")
        .arg("--duration-log.disable");
    let mut sim = launch(&opts)?;
    let pid = sim.process.pid();
    let cl = sim.client();
    // In 10 s steps: one long step can outlast the client's timeout on a loaded machine.
    let mut t = cl.get(simulation::TIME, "")?;
    while t + 1e-6 < warm {
        t = (t + 10.0).min(warm);
        cl.simulation_step(t)?;
    }
    let centre = {
        let b = cl.get(simulation::NET_BOUNDARY, "")?;
        let (Some(lo), Some(hi)) = (b.first().copied(), b.last().copied()) else {
            return Err("no network boundary".into());
        };
        Pos2D {
            x: (lo.x + hi.x) / 2.0,
            y: (lo.y + hi.y) / 2.0,
        }
    };
    let red = Color {
        r: 255,
        g: 0,
        b: 0,
        a: 255,
    };
    cl.one_set(|b| b.poi_add("probe", centre, red, "probe", 0))?;
    let alone = modes
        .iter()
        .position(|m| matches!(m, Mode::Alone))
        .unwrap_or(0);
    let mut runs = vec![Vec::with_capacity(rounds); modes.len()];
    let mut paired = vec![Vec::with_capacity(rounds); modes.len()];
    for round in 0..rounds {
        for k in (0..modes.len()).filter(|&k| k != alone) {
            // Each mode's block right after an `alone` block: the load of the moment falls on
            // both, and the difference is what the mode added.
            let base = block_of(cl, pid, &modes[alone], block)?;
            runs[alone].push(base);
            paired[k].push(base);
            runs[k].push(block_of(cl, pid, &modes[k], block)?);
        }
        let t = cl.get(simulation::TIME, "")?;
        eprintln!("round {round} done at {t} s");
    }
    paired[alone] = runs[alone].clone();
    sim.close()?;
    Ok((runs, paired))
}

/// One block of `mode`: subscribe, an unmeasured step, `block` measured steps, unsubscribe.
fn block_of(cl: &mut Client, pid: u32, mode: &Mode, block: usize) -> Result<Run, BoxErr> {
    let mut state = State::setup(cl, mode)?;
    state.step(cl, mode)?;
    let before = cl.get(vehicle::ID_COUNT, "")? as f64;
    let (s0, c0, w0) = (process_run_ns(pid), thread_cpu_ns(), Instant::now());
    let mut reported = 0usize;
    for _ in 0..block {
        reported += state.step(cl, mode)?;
    }
    let (s1, c1, w1) = (process_run_ns(pid), thread_cpu_ns(), w0.elapsed());
    let after = cl.get(vehicle::ID_COUNT, "")? as f64;
    state.teardown(cl, mode)?;
    let n = block.max(1) as f64;
    Ok(Run {
        sumo_ms: s1.saturating_sub(s0) as f64 / 1e6 / n,
        client_ms: c1.saturating_sub(c0) as f64 / 1e6 / n,
        wall_ms: w1.as_secs_f64() * 1e3 / n,
        vehicles: (before + after) / 2.0,
        reported: reported as f64 / n,
    })
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

fn print_table(
    cfg: &Path,
    warm: f64,
    block: usize,
    names: &[String],
    modes: &[Mode],
    (runs, paired): &Measured,
) {
    let alone = modes
        .iter()
        .position(|m| matches!(m, Mode::Alone))
        .unwrap_or(0);
    let base = &runs[alone];
    let veh = median(base.iter().map(|r| r.vehicles).collect());
    let alone_ms = median(base.iter().map(|r| r.sumo_ms).collect());
    println!(
        "\n{} from {warm} s: {veh:.0} vehicles (median), {} rounds x {block} steps per mode, each after a block of `alone`; SUMO alone {alone_ms:.3} ms CPU/step",
        cfg.file_name().map_or("?".into(), |n| n.to_string_lossy()),
        base.len() / (modes.len() - 1).max(1)
    );
    println!(
        "| mode | vehicles read | SUMO CPU ms/step | beyond alone ms/step | x alone | beyond alone us/vehicle | us per vehicle and variable | client CPU ms/step | wall ms/step |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for (k, name) in names.iter().enumerate() {
        let r = &runs[k];
        // Each block against the `alone` block just before it, then the median.
        let extra = median(
            r.iter()
                .zip(&paired[k])
                .map(|(a, b)| a.sumo_ms - b.sumo_ms)
                .collect(),
        );
        let ratio = median(
            r.iter()
                .zip(&paired[k])
                .map(|(a, b)| a.sumo_ms / b.sumo_ms)
                .collect(),
        );
        let sumo_ms = median(r.iter().map(|x| x.sumo_ms).collect());
        let read = median(r.iter().map(|x| x.reported).collect());
        let nvars = modes[k].vars().len();
        let (per_veh, per_var) = if read > 0.0 && k != alone {
            let v = extra * 1e3 / read;
            let var = if nvars > 0 {
                format!("{:.2}", v / nvars as f64)
            } else {
                "-".into()
            };
            (format!("{v:.2}"), var)
        } else {
            ("-".into(), "-".into())
        };
        println!(
            "| {name} | {read:.0} | {sumo_ms:.3} | {extra:.3} | {:.2} | {per_veh} | {per_var} | {:.3} | {:.3} |",
            ratio,
            median(r.iter().map(|x| x.client_ms).collect()),
            median(r.iter().map(|x| x.wall_ms).collect()),
        );
    }
}

/// What a mode asks.
#[derive(Debug, Clone)]
enum Mode {
    Alone,
    Events,
    Ctx(Vec<u8>),
    Sub(Vec<u8>),
    Get(Vec<u8>),
    Near(f64, Vec<u8>),
    One(Vec<u8>),
    Every(usize, Vec<u8>),
}

impl Mode {
    fn parse(s: &str) -> Result<Mode, BoxErr> {
        let mut parts = s.split(':');
        let kind = parts.next().unwrap_or("");
        let rest: Vec<&str> = parts.collect();
        Ok(match (kind, rest.as_slice()) {
            ("alone", []) => Mode::Alone,
            ("events", []) => Mode::Events,
            ("ctx", [v]) => Mode::Ctx(vars_of(v)?),
            ("sub", [v]) => Mode::Sub(vars_of(v)?),
            ("get", [v]) => Mode::Get(vars_of(v)?),
            ("one", [v]) => Mode::One(vars_of(v)?),
            ("near", [r, v]) => Mode::Near(r.parse()?, vars_of(v)?),
            ("every", [n, v]) => Mode::Every(n.parse::<usize>()?.max(1), vars_of(v)?),
            _ => return Err(format!("unknown mode {s}").into()),
        })
    }

    fn vars(&self) -> &[u8] {
        match self {
            Mode::Alone | Mode::Events => &[],
            Mode::Ctx(v)
            | Mode::Sub(v)
            | Mode::Get(v)
            | Mode::Near(_, v)
            | Mode::One(v)
            | Mode::Every(_, v) => v,
        }
    }
}

/// Time the threads of process `pid` have run so far (ns).
fn process_run_ns(pid: u32) -> u64 {
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
        return 0;
    };
    tasks
        .filter_map(|t| std::fs::read_to_string(t.ok()?.path().join("schedstat")).ok())
        .filter_map(|s| s.split_whitespace().next()?.parse::<u64>().ok())
        .sum()
}

/// CPU time this thread has run so far (ns).
fn thread_cpu_ns() -> u64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse().ok())
        .unwrap_or(0)
}

/// A mode's subscriptions while its block runs.
struct State {
    key: Option<SubscriptionKey>,
    batch: Batch,
    /// `sub`: the vehicles subscribed.
    subscribed: std::collections::BTreeSet<String>,
    /// `every`: steps taken.
    steps: usize,
}

impl State {
    fn setup(cl: &mut Client, mode: &Mode) -> Result<State, BoxErr> {
        let mut batch = Batch::new();
        let mut subscribed = std::collections::BTreeSet::new();
        let key = match mode {
            Mode::Alone | Mode::Get(_) => None,
            Mode::Events => {
                let vars = [
                    c::VAR_DEPARTED_VEHICLES_IDS,
                    c::VAR_ARRIVED_VEHICLES_IDS,
                    c::VAR_TELEPORT_STARTING_VEHICLES_IDS,
                ];
                Some(cl.subscribe(Domain::SIMULATION, "", &vars)?)
            }
            Mode::Ctx(v) => Some(cl.subscribe_all_vehicles(v)?),
            Mode::Sub(v) => {
                let vars = [c::VAR_DEPARTED_VEHICLES_IDS, c::VAR_ARRIVED_VEHICLES_IDS];
                cl.subscribe(Domain::SIMULATION, "", &vars)?;
                for id in cl.get(vehicle::ID_LIST, "")? {
                    batch.subscribe(Domain::VEHICLE, &id, v);
                    subscribed.insert(id);
                }
                None
            }
            Mode::Near(range, v) => {
                Some(cl.subscribe_context(Domain::POI, "probe", Domain::VEHICLE, *range, v)?)
            }
            Mode::Every(_, v) => {
                let vars = [
                    c::VAR_DEPARTED_VEHICLES_IDS,
                    c::VAR_ARRIVED_VEHICLES_IDS,
                    c::VAR_TELEPORT_STARTING_VEHICLES_IDS,
                ];
                cl.subscribe(Domain::SIMULATION, "", &vars)?;
                Some(cl.subscribe_context(Domain::POI, "probe", Domain::VEHICLE, 300.0, v)?)
            }
            Mode::One(v) => {
                // The vehicle that departed last: it stays longest.
                let ids = cl.get(vehicle::ID_LIST, "")?;
                let id = ids.last().ok_or("no vehicle")?;
                Some(cl.subscribe(Domain::VEHICLE, id, v)?)
            }
        };
        Ok(State {
            key,
            batch,
            subscribed,
            steps: 0,
        })
    }

    /// Unsubscribes what `setup` subscribed (`sub`: in an unmeasured step's message).
    fn teardown(&mut self, cl: &mut Client, mode: &Mode) -> Result<(), BoxErr> {
        match mode {
            Mode::Alone | Mode::Get(_) => {}
            Mode::Events | Mode::Ctx(_) | Mode::One(_) => {
                if let Some(k) = &self.key {
                    let d = if k.response == Domain::VEHICLE.subscribe_response {
                        Domain::VEHICLE
                    } else {
                        Domain::SIMULATION
                    };
                    if matches!(mode, Mode::Ctx(_)) {
                        cl.subscribe_all_vehicles(&[])?;
                    } else {
                        // A vehicle that arrived meanwhile is unsubscribed already.
                        let _ = cl.subscribe(d, &k.object, &[]);
                    }
                }
            }
            Mode::Near(range, _) => {
                cl.subscribe_context(Domain::POI, "probe", Domain::VEHICLE, *range, &[])?;
            }
            Mode::Every(..) => {
                cl.subscribe(Domain::SIMULATION, "", &[])?;
                cl.subscribe_context(Domain::POI, "probe", Domain::VEHICLE, 300.0, &[])?;
            }
            Mode::Sub(_) => {
                cl.subscribe(Domain::SIMULATION, "", &[])?;
                self.batch.clear();
                for id in std::mem::take(&mut self.subscribed) {
                    self.batch.subscribe(Domain::VEHICLE, &id, &[]);
                }
                cl.step_with(&mut self.batch, 0.0)?;
            }
        }
        Ok(())
    }

    /// One step with the mode's requests; the number of vehicles it reported.
    fn step(&mut self, cl: &mut Client, mode: &Mode) -> Result<usize, BoxErr> {
        match mode {
            Mode::Alone => {
                cl.simulation_step(0.0)?;
                Ok(0)
            }
            Mode::Events | Mode::Ctx(_) | Mode::Near(..) | Mode::One(_) => {
                let res = cl.simulation_step(0.0)?;
                let Some(sub) = self.key.as_ref().and_then(|k| k.find(res)) else {
                    return Ok(0);
                };
                Ok(match mode {
                    Mode::Events => 0,
                    Mode::One(_) => 1,
                    _ => sub.objects().len(),
                })
            }
            Mode::Sub(v) => {
                let reply = cl.step_with(&mut self.batch, 0.0)?;
                let res = reply.results;
                let veh = Domain::VEHICLE.subscribe_response;
                let n = res.iter().filter(|s| s.response() == veh).count();
                let (departed, arrived) = super::departed_arrived(res)?;
                self.batch.clear();
                for id in departed {
                    self.batch.subscribe(Domain::VEHICLE, &id, v);
                    self.subscribed.insert(id);
                }
                for id in arrived {
                    self.subscribed.remove(&id);
                    cl.forget(&SubscriptionKey {
                        response: veh,
                        object: id,
                    });
                }
                Ok(n)
            }
            Mode::Every(n, v) => {
                cl.simulation_step(0.0)?;
                self.steps += 1;
                if self.steps % n != 0 {
                    return Ok(0);
                }
                self.get_all(cl, v)
            }
            Mode::Get(v) => {
                cl.simulation_step(0.0)?;
                self.get_all(cl, v)
            }
        }
    }

    /// Every vehicle's `vars` as batched GETs (after the id list); the number of vehicles.
    fn get_all(&mut self, cl: &mut Client, v: &[u8]) -> Result<usize, BoxErr> {
        let ids = cl.get(vehicle::ID_LIST, "")?;
        self.batch.clear();
        for id in &ids {
            for &var in v {
                self.batch
                    .get(Var::<OwnedValue>::new(Domain::VEHICLE, var), id);
            }
        }
        cl.execute(&mut self.batch)?;
        Ok(ids.len())
    }
}
