//! The fleet's work on recorded SUMO traffic, without SUMO: `record` drives SUMO the way the
//! feed does (one warm-up step, then five 1 s steps per 5 s epoch), feeding a [`Fleet`], and
//! writes everything SUMO answered (every step's vehicle rows and event lists, the routes
//! asked for, every edge's current travel time and every light's state at each epoch) to a
//! file; `replay` feeds that file to a fresh [`Fleet`], several times, and times the fleet's
//! work per epoch (the five steps' updates and new routes, the edges ahead, the travel times
//! and lights set, the epoch), with a buffer written between steps, outside the timing,
//! standing in for SUMO's step evicting the caches.
//!
//! Why: the live figure moves by a third from one run to the next on this shared machine
//! (SUMO's timing, other jobs), so a change of 10% in the bridge's work is not visible in it;
//! a replay of the same inputs takes a second, runs many times per process, alternates with
//! another binary, and runs under callgrind and cachegrind (which count deterministically).

use dreamr_bridge::fleet::{Fleet, RawObs, StepEvents};
use dreamr_bridge::frames::Frames;
use dreamr_bridge::net::{Network, read_net};
use dreamr_bridge::sumo_feed::{
    ObsColumns, TL_NEXT_SWITCH, TL_PHASE, obs_columns, step_event_vars,
};
use dreamr_bridge::waypoints::WaypointConfig;
use std::io::{Read, Write};
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;
use traci_client::vars::{edge, simulation, vehicle};
use traci_client::{Batch, Domain, LaunchOptions};

/// One vehicle row of a step.
struct Row {
    id: Vec<u8>,
    route: Vec<u8>,
    front: [f64; 2],
    angle: f64,
    speed: f64,
    on_internal: bool,
    lane_pos: f64,
    route_index: i32,
}

/// One SUMO step as the fleet saw it.
struct Step {
    t: f64,
    rows: Vec<Row>,
    arrived: Vec<String>,
    teleported: Vec<String>,
    /// The routes the fleet asked for after this step: (id, edge ids, length).
    routes: Vec<(String, Vec<String>, f64)>,
}

/// What an epoch read besides the steps.
struct EpochData {
    t: f64,
    /// Per network edge, SUMO's current travel time (NaN for internal edges).
    current: Vec<f64>,
    /// Per light (as `Network::signals`): phase and next switch (episode time).
    lights: Vec<Option<(usize, f64)>>,
}

/// A recording: the warm-up step, then per epoch its steps and its data.
struct Recording {
    warmup: Step,
    epochs: Vec<(Vec<Step>, EpochData)>,
}

fn fleet_for(net: &Arc<Network>) -> Fleet {
    let frames = Frames::new(&net.location).expect("frames");
    Fleet::new(net.clone(), frames, WaypointConfig::default())
}

impl From<&RawObs<'_>> for Row {
    fn from(o: &RawObs<'_>) -> Row {
        Row {
            id: o.id.to_vec(),
            route: o.route_id.to_vec(),
            front: o.front,
            angle: o.angle,
            speed: o.speed,
            on_internal: o.on_internal,
            lane_pos: o.lane_pos,
            route_index: o.route_index,
        }
    }
}

fn raw(r: &Row) -> RawObs<'_> {
    RawObs {
        id: &r.id,
        route_id: &r.route,
        front: r.front,
        angle: r.angle,
        speed: r.speed,
        on_internal: r.on_internal,
        lane_pos: r.lane_pos,
        route_index: r.route_index,
    }
}

/// Records `minutes` of epochs after `warmup` s of SUMO on `cfg` into `out`.
pub fn record(cfg: &Path, net_path: &Path, minutes: f64, warmup: f64, out: &Path) {
    let sumo = dreamr_networks::sumo::locate(&Default::default()).expect("SUMO is installed");
    let net = Arc::new(read_net(net_path).expect("net parses"));
    let mut opts = LaunchOptions::new(sumo.binary("sumo"))
        .env("SUMO_HOME", &sumo.home)
        .config(cfg);
    opts.args
        .extend(["--no-step-log".into(), "--duration-log.disable".into()]);
    let mut sim = traci_client::launch(&opts).expect("sumo starts");
    let client = sim.client();
    let all = client
        .subscribe_all_vehicles_table(&obs_columns())
        .expect("subscribe");
    let simsub = client
        .subscribe(Domain::SIMULATION, "", &step_event_vars())
        .expect("subscribe");
    let mut fleet = fleet_for(&net);
    let t0 = warmup;
    // One step as the feed takes it: SUMO's reply, the fleet fed, the routes it asks for.
    let step = |client: &mut traci_client::Client, target: f64, fleet: &mut Fleet| -> Step {
        let res = client.simulation_step(target).expect("step");
        let s = simsub.find(res).and_then(|s| s.object()).expect("sim sub");
        let sumo_time: f64 = s.get(simulation::TIME).expect("time");
        let arrived: Vec<String> = s.get(simulation::ARRIVED_IDS).expect("ids").to_vec();
        let teleported: Vec<String> = s
            .get(simulation::TELEPORT_STARTING_IDS)
            .expect("ids")
            .to_vec();
        let table = all.table(res).and_then(ObsColumns::new).expect("table");
        let rows: Vec<Row> = table.rows().map(|o| Row::from(&o)).collect();
        let t = sumo_time - t0;
        let ev = StepEvents {
            arrived: arrived.clone(),
            teleport_start: teleported.clone(),
        };
        let needed = fleet.observe_step(t, rows.iter().map(raw), &ev);
        let mut routes = Vec::new();
        if !needed.is_empty() {
            let mut b = Batch::new();
            let hs: Vec<_> = needed
                .iter()
                .map(|n| (b.get(vehicle::ROUTE, &n.id), b.get(vehicle::LENGTH, &n.id)))
                .collect();
            let reply = client.execute(&mut b).expect("routes");
            for (n, (r, l)) in needed.iter().zip(hs) {
                if let (Ok(list), Ok(len)) = (reply.get(r), reply.get(l)) {
                    let edges: Vec<String> = list.iter().map(str::to_owned).collect();
                    routes.push((n.id.clone(), edges, len));
                }
            }
            for (id, edges, len) in &routes {
                fleet.set_route(id, edges, *len, t).expect("route");
            }
        }
        Step {
            t,
            rows,
            arrived,
            teleported,
            routes,
        }
    };
    let warm = step(sim.client(), warmup, &mut fleet);
    let mut epochs = Vec::new();
    let mut buffers = Ahead::default();
    let n_epochs = (minutes * 60.0 / 5.0).round() as usize + 1;
    let normal: Vec<(usize, String)> = net
        .normal_edges()
        .map(|(i, e)| (i.0 as usize, e.id.clone()))
        .collect();
    for k in 0..n_epochs {
        let mut steps = Vec::new();
        if k > 0 {
            for _ in 0..5 {
                steps.push(step(sim.client(), 0.0, &mut fleet));
            }
        }
        let t = steps.last().map_or(warm.t, |s: &Step| s.t);
        let mut b = Batch::new();
        let tt: Vec<_> = normal
            .iter()
            .map(|(i, id)| (*i, b.get(edge::CURRENT_TRAVEL_TIME, id)))
            .collect();
        let lights: Vec<_> = net
            .signals
            .iter()
            .map(|s| (b.get(TL_PHASE, &s.id), b.get(TL_NEXT_SWITCH, &s.id)))
            .collect();
        let reply = sim.client().execute(&mut b).expect("times");
        let mut current = vec![f64::NAN; net.edges.len()];
        for (i, h) in tt {
            if let Ok(v) = reply.get(h) {
                current[i] = v;
            }
        }
        let lights = lights
            .into_iter()
            .map(|(p, s)| match (reply.get(p), reply.get(s)) {
                (Ok(p), Ok(s)) if p >= 0 => Some((p as usize, s - t0)),
                _ => None,
            })
            .collect();
        let data = EpochData { t, current, lights };
        apply_epoch(&mut fleet, &data, &mut buffers);
        epochs.push((steps, data));
    }
    sim.close().expect("sumo closes");
    let rec = Recording {
        warmup: warm,
        epochs,
    };
    let mut w = std::io::BufWriter::new(std::fs::File::create(out).expect("create"));
    write_recording(&mut w, &rec).expect("write");
    w.flush().expect("write");
    let rows: usize = rec
        .epochs
        .iter()
        .flat_map(|e| &e.0)
        .map(|s| s.rows.len())
        .sum();
    println!(
        "recorded {} epochs, {rows} vehicle rows, into {}",
        rec.epochs.len(),
        out.display()
    );
}

/// The edges-ahead buffer, kept from epoch to epoch as the feed keeps it.
type Ahead = Vec<dreamr_bridge::net::EdgeIdx>;

/// The epoch's reads, set as the feed sets them, and the epoch.
fn apply_epoch(fleet: &mut Fleet, data: &EpochData, ahead: &mut Ahead) -> usize {
    fleet.edges_ahead_into(ahead, |times, e| !times.is_learned(e));
    let times = fleet.times_mut();
    for &e in ahead.iter() {
        times.set_current(e, data.current[e.0 as usize]);
    }
    times.signals.clone_from(&data.lights);
    fleet.epoch(data.t).cars.len()
}

fn feed_step(fleet: &mut Fleet, s: &Step) {
    let ev = StepEvents {
        arrived: s.arrived.clone(),
        teleport_start: s.teleported.clone(),
    };
    let needed = fleet.observe_step(s.t, s.rows.iter().map(raw), &ev);
    for n in needed {
        match s.routes.iter().find(|r| r.0 == n.id) {
            Some((id, edges, len)) => fleet.set_route(id, edges, *len, s.t).expect("route"),
            None => panic!("replay: vehicle {} asks for a route not recorded", n.id),
        }
    }
}

/// Replays `file` `rounds` times; prints the fleet's work per epoch in the 450-550 band.
pub fn replay(net_path: &Path, file: &Path, rounds: usize, flush_mb: usize) {
    let net = Arc::new(read_net(net_path).expect("net parses"));
    let mut r = std::io::BufReader::new(std::fs::File::open(file).expect("open recording"));
    let rec = read_recording(&mut r).expect("read recording");
    let mut flush = vec![0u64; flush_mb * (1 << 20) / 8];
    // Per epoch in the band: (steps ms, epoch ms), over all rounds.
    let mut band: Vec<(f64, f64)> = Vec::new();
    let mut round_medians = Vec::new();
    let mut cars_sum = 0usize;
    let mut n_band_round = 0;
    let mut report_ms = Vec::new();
    for _ in 0..rounds {
        let mut fleet = fleet_for(&net);
        let mut buffers = Ahead::default();
        feed_step(&mut fleet, &rec.warmup);
        let mut this_round = Vec::new();
        for (k, (steps, data)) in rec.epochs.iter().enumerate() {
            let mut steps_ms = 0.0;
            for s in steps {
                if !flush.is_empty() {
                    super::evict(&mut flush, k as u64);
                }
                let clock = Instant::now();
                feed_step(&mut fleet, s);
                steps_ms += clock.elapsed().as_secs_f64() * 1e3;
            }
            let clock = Instant::now();
            let cars = apply_epoch(&mut fleet, data, &mut buffers);
            let epoch_ms = clock.elapsed().as_secs_f64() * 1e3;
            if (450..=550).contains(&cars) {
                band.push((steps_ms, epoch_ms));
                this_round.push(steps_ms + epoch_ms);
                cars_sum += cars;
            }
        }
        n_band_round = this_round.len();
        round_medians.push(super::median(this_round));
        let clock = Instant::now();
        std::hint::black_box(fleet.eta().report());
        report_ms.push(clock.elapsed().as_secs_f64() * 1e3);
    }
    let n = band.len();
    if n == 0 {
        let most = rec
            .epochs
            .iter()
            .map(|e| e.0.last().map_or(0, |s| s.rows.len()))
            .max();
        println!(
            "no epoch of {} had 450-550 cars (at most {}): record from later, e.g. a 1500 s warm-up",
            file.display(),
            most.unwrap_or(0)
        );
        return;
    }
    println!(
        "| recording | caches flushed per step | rounds | epochs in 450-550 per round | mean cars | fleet work median ms/epoch | of which steps | of which epoch | min / max of the rounds' medians | ETA report at the end, ms |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let total: Vec<f64> = band.iter().map(|p| p.0 + p.1).collect();
    let lo = round_medians.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = round_medians.iter().copied().fold(0.0, f64::max);
    println!(
        "| {} | {flush_mb} MB | {rounds} | {n_band_round} | {:.0} | {:.3} | {:.3} | {:.3} | {lo:.3} / {hi:.3} | {:.1} |",
        file.file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        cars_sum as f64 / n.max(1) as f64,
        super::median(total),
        super::median(band.iter().map(|p| p.0).collect()),
        super::median(band.iter().map(|p| p.1).collect()),
        super::median(report_ms),
    );
}

// A plain little-endian binary format (the recording is a bench's scratch file).

fn put_f64(w: &mut impl Write, v: f64) -> std::io::Result<()> {
    w.write_all(&v.to_le_bytes())
}
fn put_u32(w: &mut impl Write, v: usize) -> std::io::Result<()> {
    w.write_all(&(v as u32).to_le_bytes())
}
fn put_bytes(w: &mut impl Write, b: &[u8]) -> std::io::Result<()> {
    put_u32(w, b.len())?;
    w.write_all(b)
}
fn put_strs(w: &mut impl Write, v: &[String]) -> std::io::Result<()> {
    put_u32(w, v.len())?;
    v.iter().try_for_each(|s| put_bytes(w, s.as_bytes()))
}

fn write_step(w: &mut impl Write, s: &Step) -> std::io::Result<()> {
    put_f64(w, s.t)?;
    put_u32(w, s.rows.len())?;
    for r in &s.rows {
        put_bytes(w, &r.id)?;
        put_bytes(w, &r.route)?;
        for v in [r.front[0], r.front[1], r.angle, r.speed, r.lane_pos] {
            put_f64(w, v)?;
        }
        w.write_all(&[u8::from(r.on_internal)])?;
        w.write_all(&r.route_index.to_le_bytes())?;
    }
    put_strs(w, &s.arrived)?;
    put_strs(w, &s.teleported)?;
    put_u32(w, s.routes.len())?;
    for (id, edges, len) in &s.routes {
        put_bytes(w, id.as_bytes())?;
        put_strs(w, edges)?;
        put_f64(w, *len)?;
    }
    Ok(())
}

fn write_recording(w: &mut impl Write, rec: &Recording) -> std::io::Result<()> {
    w.write_all(b"DREAMR-REPLAY-1\n")?;
    write_step(w, &rec.warmup)?;
    put_u32(w, rec.epochs.len())?;
    for (steps, data) in &rec.epochs {
        put_u32(w, steps.len())?;
        steps.iter().try_for_each(|s| write_step(w, s))?;
        put_f64(w, data.t)?;
        put_u32(w, data.current.len())?;
        data.current.iter().try_for_each(|&v| put_f64(w, v))?;
        put_u32(w, data.lights.len())?;
        for l in &data.lights {
            let (p, s) = l.map_or((u32::MAX as usize, f64::NAN), |(p, s)| (p, s));
            put_u32(w, p)?;
            put_f64(w, s)?;
        }
    }
    Ok(())
}

fn get_f64(r: &mut impl Read) -> std::io::Result<f64> {
    let mut b = [0; 8];
    r.read_exact(&mut b)?;
    Ok(f64::from_le_bytes(b))
}
fn get_u32(r: &mut impl Read) -> std::io::Result<usize> {
    let mut b = [0; 4];
    r.read_exact(&mut b)?;
    Ok(u32::from_le_bytes(b) as usize)
}
fn get_bytes(r: &mut impl Read) -> std::io::Result<Vec<u8>> {
    let mut v = vec![0; get_u32(r)?];
    r.read_exact(&mut v)?;
    Ok(v)
}
fn get_string(r: &mut impl Read) -> std::io::Result<String> {
    String::from_utf8(get_bytes(r)?).map_err(std::io::Error::other)
}
fn get_strs(r: &mut impl Read) -> std::io::Result<Vec<String>> {
    (0..get_u32(r)?).map(|_| get_string(r)).collect()
}

fn read_step(r: &mut impl Read) -> std::io::Result<Step> {
    let t = get_f64(r)?;
    let rows = (0..get_u32(r)?)
        .map(|_| {
            let id = get_bytes(r)?;
            let route = get_bytes(r)?;
            let (x, y) = (get_f64(r)?, get_f64(r)?);
            let (angle, speed, lane_pos) = (get_f64(r)?, get_f64(r)?, get_f64(r)?);
            let mut b = [0; 5];
            r.read_exact(&mut b)?;
            Ok(Row {
                id,
                route,
                front: [x, y],
                angle,
                speed,
                on_internal: b[0] == 1,
                lane_pos,
                route_index: i32::from_le_bytes([b[1], b[2], b[3], b[4]]),
            })
        })
        .collect::<std::io::Result<Vec<Row>>>()?;
    let arrived = get_strs(r)?;
    let teleported = get_strs(r)?;
    let routes = (0..get_u32(r)?)
        .map(|_| Ok((get_string(r)?, get_strs(r)?, get_f64(r)?)))
        .collect::<std::io::Result<_>>()?;
    Ok(Step {
        t,
        rows,
        arrived,
        teleported,
        routes,
    })
}

fn read_recording(r: &mut impl Read) -> std::io::Result<Recording> {
    let mut magic = [0; 16];
    r.read_exact(&mut magic)?;
    if &magic != b"DREAMR-REPLAY-1\n" {
        return Err(std::io::Error::other("not a replay recording"));
    }
    let warmup = read_step(r)?;
    let epochs = (0..get_u32(r)?)
        .map(|_| {
            let steps = (0..get_u32(r)?)
                .map(|_| read_step(r))
                .collect::<std::io::Result<_>>()?;
            let t = get_f64(r)?;
            let current = (0..get_u32(r)?)
                .map(|_| get_f64(r))
                .collect::<std::io::Result<_>>()?;
            let lights = (0..get_u32(r)?)
                .map(|_| {
                    let (p, s) = (get_u32(r)?, get_f64(r)?);
                    Ok((p != u32::MAX as usize).then_some((p, s)))
                })
                .collect::<std::io::Result<_>>()?;
            Ok((steps, EpochData { t, current, lights }))
        })
        .collect::<std::io::Result<_>>()?;
    Ok(Recording { warmup, epochs })
}
