//! The independent ETA checker: every ETA a run exported (its `trace.json`) against the time
//! SUMO's own floating car data (`--fcd-output`) shows the car's centre crossing the
//! waypoint, with none of the bridge's pass detection, so the bridge's ETA report
//! ([`crate::eta_quality`]) can be compared with it.
//!
//! - FCD rows give the **front bumper** and the heading; the centre is half the vehicle's
//!   length (its vType's `length`, or the vClass default) behind it.
//! - FCD labels a step's state with the time *before* the step, one step behind TraCI's time
//!   after it, which is the bridge's clock: a row labelled `t` is the state at `t + step`.
//! - A car passes a waypoint when its centre crosses the line through the waypoint normal to
//!   the car's heading (the signed distance ahead changes sign between two consecutive rows,
//!   the car within [`NEAR`] of it, on the waypoint's edge at one of the rows (the edge whose
//!   lane shape the waypoint lies on; FCD's lane is the front bumper's, so a car crossing a
//!   short edge in one step is never seen on it: then heading along the waypoint's lane at both
//!   rows, within [`ALONG`] of it to the side), interpolated linearly in time between the rows.
//! - A prediction counts from the epoch it was made; the pass must come while the trace still
//!   shows the car under that feed id (a reroute or a teleport gives it a new id and fresh
//!   waypoints; the old id's predictions stay unresolved, as in the bridge).
//!
//! Reading is here (the trace, the FCD, the sumocfg and its route files); [`check`] is a pure
//! function of what was read.

use crate::eta_quality::{Errors, Stats, lookahead_bin, start_bin};
use crate::frames::Frames;
use crate::net::{EdgeFunction, Network, XY};
use quick_xml::Reader;
use quick_xml::events::{BytesStart, Event};
use std::collections::{BTreeMap, HashMap};
use std::io::{BufRead, Read};
use std::path::{Path, PathBuf};

/// How far from a waypoint (m) a centre may be, at either row of a crossing, for the crossing
/// to count (a car at 50 km/h moves 14 m per 1 s step; lanes beside the waypoint's are a few
/// metres off).
pub const NEAR: f64 = 30.0;

/// How far to the side of a waypoint (m) a car heading along its lane (within 30 degrees),
/// seen on none of its edges, may cross it: the lanes of a wide road, not a road beside it.
pub const ALONG: f64 = 8.0;

/// A failure to read a run's files.
#[derive(Debug, thiserror::Error)]
pub enum CheckError {
    /// A file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A file's content is not what was expected.
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong, and where.
        message: String,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> CheckError + '_ {
    move |source| CheckError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn format_error(path: &Path, message: impl Into<String>) -> CheckError {
    CheckError::Format {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// Reads a file, un-gzipping it when it starts with gzip's magic bytes.
pub fn read_maybe_gz(path: &Path) -> Result<Vec<u8>, CheckError> {
    let raw = std::fs::read(path).map_err(io(path))?;
    if !raw.starts_with(&[0x1f, 0x8b]) {
        return Ok(raw);
    }
    let mut out = Vec::with_capacity(raw.len() * 4);
    flate2::read::MultiGzDecoder::new(raw.as_slice())
        .read_to_end(&mut out)
        .map_err(io(path))?;
    Ok(out)
}

/// The files a `.sumocfg` names (relative paths resolved against its directory).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SumoConfigFiles {
    /// `net-file`.
    pub net: Option<PathBuf>,
    /// `route-files` and `additional-files` (where vTypes are defined).
    pub routes: Vec<PathBuf>,
}

/// Reads the input files of a `.sumocfg`.
pub fn read_sumocfg(path: &Path) -> Result<SumoConfigFiles, CheckError> {
    let bytes = std::fs::read(path).map_err(io(path))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut files = SumoConfigFiles::default();
    let mut reader = Reader::from_reader(bytes.as_slice());
    loop {
        let event = reader
            .read_event()
            .map_err(|e| format_error(path, format!("malformed XML: {e}")))?;
        let e = match event {
            Event::Start(e) | Event::Empty(e) => e,
            Event::Eof => break,
            _ => continue,
        };
        let name = e.name();
        let kind = name.as_ref();
        if !matches!(kind, b"net-file" | b"route-files" | b"additional-files") {
            continue;
        }
        let Some(value) = attr(&e, b"value") else {
            continue;
        };
        let paths = value
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(|s| dir.join(s));
        if kind == b"net-file" {
            files.net = paths.into_iter().next();
        } else {
            files.routes.extend(paths);
        }
    }
    Ok(files)
}

fn attr(e: &BytesStart<'_>, key: &[u8]) -> Option<String> {
    e.attributes()
        .flatten()
        .find(|a| a.key.as_ref() == key)
        .and_then(|a| a.unescape_value().ok().map(|v| v.into_owned()))
}

/// SUMO's default vehicle length of a vClass (m; SUMO's vehicle type defaults).
pub fn vclass_length(vclass: &str) -> f64 {
    match vclass {
        "bus" => 12.0,
        "coach" => 14.0,
        "truck" | "army" => 7.1,
        "trailer" => 16.5,
        "delivery" | "emergency" | "authority" => 6.5,
        "motorcycle" => 2.2,
        "moped" => 2.1,
        "bicycle" => 1.6,
        "tram" => 22.0,
        "rail_urban" => 36.5,
        "rail" => 67.5,
        "rail_electric" | "rail_fast" => 25.0,
        "ship" => 17.0,
        _ => 5.0,
    }
}

/// Vehicle lengths by vType id, read from route and additional files; a type not defined there
/// (SUMO's `DEFAULT_VEHTYPE`) is 5 m.
#[derive(Debug, Clone, Default)]
pub struct VTypeLengths(HashMap<String, f64>);

impl VTypeLengths {
    /// Reads every `<vType>` of `files` (plain or gzipped).
    pub fn read(files: &[PathBuf]) -> Result<Self, CheckError> {
        let mut map = HashMap::new();
        for path in files {
            let bytes = read_maybe_gz(path)?;
            let mut reader = Reader::from_reader(bytes.as_slice());
            loop {
                let event = reader
                    .read_event()
                    .map_err(|e| format_error(path, format!("malformed XML: {e}")))?;
                match event {
                    Event::Start(e) | Event::Empty(e) if e.name().as_ref() == b"vType" => {
                        let Some(id) = attr(&e, b"id") else { continue };
                        let length = match attr(&e, b"length") {
                            Some(l) => l.parse::<f64>().map_err(|_| {
                                format_error(path, format!("vType {id}: length {l:?}"))
                            })?,
                            None => vclass_length(attr(&e, b"vClass").as_deref().unwrap_or("")),
                        };
                        map.insert(id, length);
                    }
                    Event::Eof => break,
                    _ => {}
                }
            }
        }
        Ok(VTypeLengths(map))
    }

    /// The length of vType `id`.
    pub fn get(&self, id: &str) -> f64 {
        self.0.get(id).copied().unwrap_or(5.0)
    }
}

/// No edge (an internal lane, or an edge not in the network).
pub const NO_EDGE: u32 = u32::MAX;

/// The normal edges of a network by id, each the index of its edge in the network.
#[derive(Debug, Clone, Default)]
pub struct EdgeNames(HashMap<String, u32>);

impl EdgeNames {
    /// The normal edges of `net`.
    pub fn of(net: &Network) -> Self {
        let ids = net.edges.iter().enumerate();
        EdgeNames(
            ids.filter(|(_, e)| e.function == EdgeFunction::Normal)
                .map(|(i, e)| (e.id.clone(), i as u32))
                .collect(),
        )
    }

    /// The edge of SUMO lane `lane` (`<edge>_<index>`), or [`NO_EDGE`].
    pub fn of_lane(&self, lane: &str) -> u32 {
        let edge = lane.rsplit_once('_').map_or(lane, |(e, _)| e);
        self.0.get(edge).copied().unwrap_or(NO_EDGE)
    }
}

/// The normal edges whose lane shapes pass through a point: a uniform grid over the lanes'
/// segments.
#[derive(Debug, Clone, Default)]
pub struct LaneGrid {
    cells: HashMap<(i64, i64), Vec<LaneSegment>>,
}

/// A segment of a lane's shape, with its edge.
type LaneSegment = (u32, XY, XY);

/// The grid's cell size (m).
const CELL: f64 = 25.0;
/// How far from a lane's centre line a waypoint may be to lie on it (m).
const ON_LANE: f64 = 0.5;

impl LaneGrid {
    /// The grid of `net`'s normal lanes.
    pub fn of(net: &Network) -> Self {
        let mut cells: HashMap<(i64, i64), Vec<LaneSegment>> = HashMap::new();
        for (i, e) in net.edges.iter().enumerate() {
            if e.function != EdgeFunction::Normal {
                continue;
            }
            for lane in &e.lanes {
                for seg in lane.shape.0.windows(2) {
                    let (a, b) = (seg[0], seg[1]);
                    let lo = cell(XY([
                        a.0[0].min(b.0[0]) - ON_LANE,
                        a.0[1].min(b.0[1]) - ON_LANE,
                    ]));
                    let hi = cell(XY([
                        a.0[0].max(b.0[0]) + ON_LANE,
                        a.0[1].max(b.0[1]) + ON_LANE,
                    ]));
                    for cx in lo.0..=hi.0 {
                        for cy in lo.1..=hi.1 {
                            cells.entry((cx, cy)).or_default().push((i as u32, a, b));
                        }
                    }
                }
            }
        }
        LaneGrid { cells }
    }

    /// The direction (a unit vector) of the lane through `p` nearest to it, if any.
    pub fn direction_at(&self, p: XY) -> Option<[f64; 2]> {
        let segs = self.cells.get(&cell(p))?;
        let best = segs
            .iter()
            .map(|&(_, a, b)| (segment_distance(p, a, b), a, b))
            .filter(|(d, _, _)| *d <= ON_LANE)
            .min_by(|x, y| x.0.total_cmp(&y.0))?;
        let (_, a, b) = best;
        let (dx, dy) = (b.0[0] - a.0[0], b.0[1] - a.0[1]);
        let len = (dx * dx + dy * dy).sqrt();
        (len > 0.0).then(|| [dx / len, dy / len])
    }

    /// The edges with a lane through `p` (within 0.5 m of its centre line), sorted.
    pub fn edges_at(&self, p: XY) -> Vec<u32> {
        let mut out: Vec<u32> = self
            .cells
            .get(&cell(p))
            .into_iter()
            .flatten()
            .filter(|(_, a, b)| segment_distance(p, *a, *b) <= ON_LANE)
            .map(|&(e, _, _)| e)
            .collect();
        out.sort_unstable();
        out.dedup();
        out
    }
}

fn cell(p: XY) -> (i64, i64) {
    (
        (p.0[0] / CELL).floor() as i64,
        (p.0[1] / CELL).floor() as i64,
    )
}

fn segment_distance(p: XY, a: XY, b: XY) -> f64 {
    let (dx, dy) = (b.0[0] - a.0[0], b.0[1] - a.0[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p.0[0] - a.0[0]) * dx + (p.0[1] - a.0[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (qx, qy) = (a.0[0] + t * dx - p.0[0], a.0[1] + t * dy - p.0[1]);
    (qx * qx + qy * qy).sqrt()
}

/// A car's centre at one step, on the bridge's (TraCI's) clock as episode time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Episode time (s).
    pub time: f64,
    /// The centre (SUMO x/y).
    pub centre: XY,
    /// Unit heading (x east, y north).
    pub heading: [f64; 2],
    /// The edge it is on ([`EdgeNames`] index, or [`NO_EDGE`]).
    pub edge: u32,
}

/// Every vehicle's centre per step, by SUMO id, in time order.
pub type Tracks = HashMap<String, Vec<Sample>>;

/// How SUMO's clock maps onto the episode's: epoch 0 is SUMO time `start`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SumoClock {
    /// SUMO's time (after the warm-up step) at episode time 0.
    pub start: f64,
    /// SUMO's step length (s).
    pub step_length: f64,
}

/// Reads FCD output: every vehicle's centre at every step (`path` only names it in errors).
pub fn read_fcd(
    input: impl BufRead,
    path: &Path,
    lengths: &VTypeLengths,
    edges: &EdgeNames,
    clock: SumoClock,
) -> Result<Tracks, CheckError> {
    let mut reader = Reader::from_reader(input);
    let mut buf = Vec::new();
    let mut tracks = Tracks::new();
    let mut label: Option<f64> = None;
    loop {
        let at = reader.buffer_position();
        let event = reader
            .read_event_into(&mut buf)
            .map_err(|e| format_error(path, format!("malformed XML near byte {at}: {e}")))?;
        match event {
            Event::Start(e) | Event::Empty(e) => match e.name().as_ref() {
                b"timestep" => {
                    let t = attr(&e, b"time").and_then(|t| t.parse::<f64>().ok());
                    label = Some(t.ok_or_else(|| {
                        format_error(path, format!("<timestep> without a time near byte {at}"))
                    })?);
                }
                b"vehicle" => {
                    let Some(label) = label else {
                        return Err(format_error(
                            path,
                            format!("<vehicle> outside a <timestep> near byte {at}"),
                        ));
                    };
                    let num = |key: &[u8]| {
                        attr(&e, key)
                            .and_then(|v| v.parse::<f64>().ok())
                            .ok_or_else(|| {
                                format_error(
                                    path,
                                    format!(
                                        "<vehicle> near byte {at} lacks a numeric {}",
                                        String::from_utf8_lossy(key)
                                    ),
                                )
                            })
                    };
                    let (x, y, angle) = (num(b"x")?, num(b"y")?, num(b"angle")?);
                    let id = attr(&e, b"id").ok_or_else(|| {
                        format_error(path, format!("<vehicle> without an id near byte {at}"))
                    })?;
                    let half = attr(&e, b"type").map_or(5.0, |t| lengths.get(&t)) / 2.0;
                    let a = angle.to_radians();
                    let heading = [a.sin(), a.cos()];
                    tracks.entry(id).or_default().push(Sample {
                        time: label + clock.step_length - clock.start,
                        centre: XY([x - heading[0] * half, y - heading[1] * half]),
                        heading,
                        edge: attr(&e, b"lane").map_or(NO_EDGE, |l| edges.of_lane(&l)),
                    });
                }
                _ => {}
            },
            Event::Eof => break,
            _ => {}
        }
        buf.clear();
    }
    Ok(tracks)
}

/// The predictions of one waypoint of one feed id.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct WaypointPredictions {
    /// The waypoint (SUMO x/y).
    pub pos: XY,
    /// The edges it lies on (see [`LaneGrid::edges_at`]; empty: any).
    pub edges: Vec<u32>,
    /// The direction of its lane (see [`LaneGrid::direction_at`]).
    pub dir: Option<[f64; 2]>,
    /// `(made at, eta)` per epoch that exported it, in time order.
    pub etas: Vec<(f64, f64)>,
}

/// One feed id of a trace: its waypoints' predictions and when the trace stopped showing it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FeedCar {
    /// Waypoint id to its predictions.
    pub waypoints: BTreeMap<u32, WaypointPredictions>,
    /// The time of the first epoch after the last one that showed it with a route (the last
    /// epoch's if none: the bridge saw no step after it).
    pub until: f64,
}

/// A run's trace as the checker needs it: feed id to car.
pub type TracePredictions = BTreeMap<String, FeedCar>;

#[derive(serde::Deserialize)]
struct TraceFile {
    epochs: HashMap<String, TraceEpoch>,
}

#[derive(serde::Deserialize)]
struct TraceEpoch {
    time: f64,
    #[serde(rename = "car-info")]
    cars: HashMap<String, TraceCar>,
}

#[derive(serde::Deserialize)]
struct TraceCar {
    route: Option<HashMap<String, ([f64; 2], f64)>>,
}

/// Reads the predictions of a trace (`trace.json`, the DreamrHHP solver log the run wrote).
pub fn read_trace(
    bytes: &[u8],
    path: &Path,
    frames: &Frames,
) -> Result<TracePredictions, CheckError> {
    let file: TraceFile = serde_json::from_slice(bytes).map_err(|e| {
        format_error(
            path,
            format!("not a complete trace (a run cut short?): {e}"),
        )
    })?;
    let mut epochs: Vec<TraceEpoch> = file.epochs.into_values().collect();
    epochs.sort_by(|a, b| a.time.total_cmp(&b.time));
    let metres = dreamr_planner::episode::METRES_PER_UNIT;
    let mut cars = TracePredictions::new();
    // Per feed id, whether the last epoch seen showed it with a route.
    let mut open: HashMap<String, bool> = HashMap::new();
    let last = epochs.last().map_or(0.0, |e| e.time);
    for epoch in &epochs {
        for (id, shown) in open.iter_mut() {
            let routed = epoch.cars.get(id).is_some_and(|c| c.route.is_some());
            if *shown && !routed {
                *shown = false;
                if let Some(c) = cars.get_mut(id) {
                    c.until = epoch.time;
                }
            }
        }
        for (id, car) in &epoch.cars {
            let Some(route) = &car.route else { continue };
            let entry = cars.entry(id.clone()).or_insert_with(|| FeedCar {
                until: last,
                ..FeedCar::default()
            });
            if !open.insert(id.clone(), true).unwrap_or(true) {
                entry.until = last;
            }
            for (wp, &(p, eta)) in route {
                let wp: u32 = wp
                    .parse()
                    .map_err(|_| format_error(path, format!("car {id}: waypoint id {wp:?}")))?;
                let w = entry
                    .waypoints
                    .entry(wp)
                    .or_insert_with(|| WaypointPredictions {
                        pos: frames.planner_to_sumo([p[0] * metres, p[1] * metres]),
                        edges: Vec::new(),
                        dir: None,
                        etas: Vec::new(),
                    });
                w.etas.push((epoch.time, eta));
            }
        }
    }
    Ok(cars)
}

/// The SUMO id of a feed id: a vehicle given fresh waypoints is `id~N` in the feed.
fn sumo_id<'a>(feed_id: &'a str, tracks: &Tracks) -> &'a str {
    if tracks.contains_key(feed_id) {
        return feed_id;
    }
    match feed_id.rsplit_once('~') {
        Some((base, n)) if !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()) => base,
        _ => feed_id,
    }
}

/// The first time at or after `from` (and at most `until`) that a centre on `track` crosses
/// the waypoint `w` on one of `edges` (any if empty), or heading along `dir` (see the module
/// doc).
pub fn crossing(
    track: &[Sample],
    w: XY,
    edges: &[u32],
    dir: Option<[f64; 2]>,
    from: f64,
    until: f64,
) -> Option<f64> {
    let first = track.partition_point(|s| s.time < from).saturating_sub(1);
    let ahead = |s: &Sample| {
        (w.0[0] - s.centre.0[0]) * s.heading[0] + (w.0[1] - s.centre.0[1]) * s.heading[1]
    };
    let near = |s: &Sample| {
        let (dx, dy) = (w.0[0] - s.centre.0[0], w.0[1] - s.centre.0[1]);
        dx * dx + dy * dy <= NEAR * NEAR
    };
    for pair in track.get(first..)?.windows(2) {
        let (a, b) = (&pair[0], &pair[1]);
        if a.time > until {
            break;
        }
        let (da, db) = (ahead(a), ahead(b));
        let on = |s: &Sample| edges.is_empty() || edges.contains(&s.edge);
        let along = |s: &Sample| {
            let side =
                (w.0[0] - s.centre.0[0]) * s.heading[1] - (w.0[1] - s.centre.0[1]) * s.heading[0];
            dir.is_some_and(|d| d[0] * s.heading[0] + d[1] * s.heading[1] >= 0.866)
                && side.abs() <= ALONG
        };
        let placed = on(a) || on(b) || (along(a) && along(b));
        if da > 0.0 && db <= 0.0 && near(a) && near(b) && placed {
            let t = a.time + da / (da - db) * (b.time - a.time);
            if t >= from && t <= until {
                return Some(t);
            }
        }
    }
    None
}

/// The checker's report: every prediction's error, as the bridge's [`crate::eta_quality::EtaReport`]
/// gives them.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct CheckReport {
    /// Error (predicted − actual, s) per look-ahead bucket.
    pub error_by_lookahead: Vec<(String, Stats)>,
    /// The same per time since the episode began when the prediction was made.
    pub error_by_start: Vec<(String, Vec<(String, Stats)>)>,
    /// Predictions whose waypoint the FCD never shows the car crossing.
    pub unresolved: usize,
}

/// Every prediction of `trace` against the crossings of `tracks`.
pub fn check(trace: &TracePredictions, tracks: &Tracks) -> CheckReport {
    let mut errors = Errors::default();
    let mut unresolved = 0;
    for (id, car) in trace {
        let track = tracks
            .get(sumo_id(id, tracks))
            .map_or(&[][..], Vec::as_slice);
        for w in car.waypoints.values() {
            let Some(&(first, _)) = w.etas.first() else {
                continue;
            };
            match crossing(track, w.pos, &w.edges, w.dir, first, car.until) {
                Some(actual) => {
                    for &(made, eta) in &w.etas {
                        errors.push(lookahead_bin(made, eta), start_bin(made), eta - actual);
                    }
                }
                None => unresolved += w.etas.len(),
            }
        }
    }
    CheckReport {
        error_by_lookahead: errors.by_lookahead(),
        error_by_start: errors.by_start(),
        unresolved,
    }
}

/// Where a run's files are, and its clock.
#[derive(Debug, Clone)]
pub struct RunFiles {
    /// `trace.json` or `trace.json.gz`.
    pub trace: PathBuf,
    /// SUMO's FCD output.
    pub fcd: PathBuf,
    /// The run's `.sumocfg`.
    pub sumocfg: PathBuf,
    /// SUMO's clock against the episode's.
    pub clock: SumoClock,
}

/// Checks a run from its files.
pub fn check_run(files: &RunFiles) -> Result<CheckReport, CheckError> {
    let cfg = read_sumocfg(&files.sumocfg)?;
    let net_path = cfg
        .net
        .ok_or_else(|| format_error(&files.sumocfg, "no net-file"))?;
    let net =
        crate::net::read_net(&net_path).map_err(|e| format_error(&net_path, e.to_string()))?;
    let frames = Frames::new(&net.location).map_err(|e| format_error(&net_path, e.to_string()))?;
    let lengths = VTypeLengths::read(&cfg.routes)?;
    let mut trace = read_trace(&read_maybe_gz(&files.trace)?, &files.trace, &frames)?;
    let grid = LaneGrid::of(&net);
    for w in trace.values_mut().flat_map(|c| c.waypoints.values_mut()) {
        w.edges = grid.edges_at(w.pos);
        w.dir = grid.direction_at(w.pos);
    }
    let names = EdgeNames::of(&net);
    let fcd = std::fs::File::open(&files.fcd).map_err(io(&files.fcd))?;
    let tracks = read_fcd(
        std::io::BufReader::with_capacity(1 << 20, fcd),
        &files.fcd,
        &lengths,
        &names,
        files.clock,
    )?;
    Ok(check(&trace, &tracks))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(time: f64, x: f64) -> Sample {
        Sample {
            time,
            centre: XY([x, 0.0]),
            heading: [1.0, 0.0],
            edge: if x < 50.0 { 1 } else { 2 },
        }
    }

    #[test]
    fn a_crossing_is_interpolated_between_rows() {
        let track: Vec<Sample> = (0..10)
            .map(|i| sample(f64::from(i), 10.0 * f64::from(i)))
            .collect();
        let inf = f64::INFINITY;
        let w = XY([25.0, 2.0]);
        assert_eq!(crossing(&track, w, &[], None, 0.0, inf), Some(2.5));
        assert_eq!(crossing(&track, w, &[0, 1], None, 0.0, inf), Some(2.5));
        // Not before `from`, not after `until`, not far off to the side, not on another edge
        // (unless heading along the waypoint's lane, close beside it).
        assert_eq!(crossing(&track, w, &[], None, 3.0, inf), None);
        assert_eq!(crossing(&track, w, &[], None, 0.0, 2.0), None);
        assert_eq!(
            crossing(&track, XY([25.0, 40.0]), &[], None, 0.0, inf),
            None
        );
        assert_eq!(crossing(&track, w, &[2], None, 0.0, inf), None);
        assert_eq!(crossing(&track, w, &[2], Some([0.0, 1.0]), 0.0, inf), None);
        assert_eq!(
            crossing(&track, w, &[2], Some([1.0, 0.0]), 0.0, inf),
            Some(2.5)
        );
        let beside = XY([25.0, 12.0]);
        assert_eq!(
            crossing(&track, beside, &[2], Some([1.0, 0.0]), 0.0, inf),
            None
        );
    }

    #[test]
    fn fcd_rows_become_centres_one_step_later() {
        let xml = br#"<fcd-export><timestep time="100.00">
            <vehicle id="a" x="10.00" y="0.00" angle="90.00" type="bus" speed="1" pos="1" lane="e_0"/>
            <vehicle id="b" x="0.00" y="10.00" angle="0.00" type="x" speed="1" pos="1" lane=":j_0_0"/>
            </timestep></fcd-export>"#;
        let lengths = VTypeLengths(HashMap::from([("bus".to_owned(), 12.0)]));
        let names = EdgeNames(HashMap::from([("e".to_owned(), 7)]));
        let clock = SumoClock {
            start: 91.0,
            step_length: 1.0,
        };
        let t = read_fcd(&xml[..], Path::new("fcd.xml"), &lengths, &names, clock).unwrap();
        let a = t["a"][0];
        assert_eq!((a.time, a.edge), (10.0, 7));
        assert!((a.centre.0[0] - 4.0).abs() < 1e-9 && a.centre.0[1].abs() < 1e-9);
        let b = t["b"][0];
        assert!((b.centre.0[1] - 7.5).abs() < 1e-9 && b.edge == NO_EDGE);
        let bad =
            br#"<fcd-export><timestep time="1"><vehicle id="a" x="1"/></timestep></fcd-export>"#;
        let e = read_fcd(&bad[..], Path::new("fcd.xml"), &lengths, &names, clock).unwrap_err();
        assert!(e.to_string().contains("lacks a numeric y"), "{e}");
    }

    #[test]
    fn feed_ids_map_to_sumo_ids() {
        let tracks = Tracks::from([("v".to_owned(), vec![]), ("w~1".to_owned(), vec![])]);
        assert_eq!(sumo_id("v~2", &tracks), "v");
        assert_eq!(sumo_id("w~1", &tracks), "w~1");
        assert_eq!(sumo_id("u~x", &tracks), "u~x");
    }

    #[test]
    fn waypoints_lie_on_the_lanes_through_them() {
        let xml = br#"<net><location netOffset="0,0" convBoundary="0,0,100,100"
          origBoundary="0,0,100,100" projParameter="!"/>
          <edge id="a" from="J0" to="J1"><lane id="a_0" index="0" speed="13.9" length="100"
          shape="0,0 100,0"/><lane id="a_1" index="1" speed="13.9" length="100"
          shape="0,3.2 100,3.2"/></edge>
          <edge id="b" from="J1" to="J0"><lane id="b_0" index="0" speed="13.9" length="100"
          shape="100,9.6 0,9.6"/></edge></net>"#;
        let net = crate::net::parse_net_bytes(xml, "toy.net.xml".as_ref()).unwrap();
        let grid = LaneGrid::of(&net);
        let names = EdgeNames::of(&net);
        assert_eq!(grid.edges_at(XY([40.0, 0.1])), vec![names.of_lane("a_0")]);
        assert_eq!(grid.edges_at(XY([40.0, 9.6])), vec![names.of_lane("b_0")]);
        assert_eq!(grid.direction_at(XY([40.0, 9.6])), Some([-1.0, 0.0]));
        assert_eq!(grid.direction_at(XY([40.0, 6.0])), None);
        assert!(grid.edges_at(XY([40.0, 6.0])).is_empty());
        assert_eq!(names.of_lane(":J1_0_0"), NO_EDGE);
    }
}
