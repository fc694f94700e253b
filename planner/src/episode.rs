//! DreamrHHP episode JSON: streaming reader and writer.
//!
//! The format (hhp-reference.md section 9.5) is one JSON object:
//! `{"num_epochs": 360, "start_pos": [x, y], "goal_pos": [x, y], "epochs": {"0": E, ..., "360": E}}`
//! where an epoch `E` is `{"time": t, "car-info": {"car-1": {"pos": [x, y], "route": R}, ...}}` and
//! `R` is `null` (finished) or a map from numeric waypoint id to `[[x, y], eta]`. Positions are on
//! the unit grid `[-1, 1]^2` with 1 unit = 5 km; this module converts to and from planner metres,
//! so nothing else ever sees units.
//!
//! Two optional extensions are written and read (older readers ignore unknown keys):
//! `"epoch_duration"` at the top level and `"track": [[t, [x, y]], ...]` per car (sub-epoch car
//! positions from a finer simulator, see [`crate::feed::CarInfo::track`]).
//!
//! Streaming: [`EpisodeWriter`] writes one epoch at a time; [`EpisodeReader`] first scans the file
//! once without parsing to find where each epoch's text starts (JSON objects have no key order, and
//! Julia writes its dictionaries in hash order), then parses one epoch per `next_epoch` call. So
//! only one epoch is ever held in memory, never the whole episode. A gzip-compressed file is
//! read through a temporary file ([`EpisodeReader::open`]); write one by handing
//! [`EpisodeWriter`] a `flate2` encoder.

use std::collections::HashMap;
use std::io::{BufRead, BufReader, Read, Seek, SeekFrom, Write};

use serde::Deserialize;

use crate::feed::{CarInfo, Epoch, FeedError, TrackPoint, TransitFeed, Vec2, Waypoint};

/// Metres per DreamrHHP grid unit.
pub const METRES_PER_UNIT: f64 = 5000.0;

/// The epoch length DreamrHHP files use when they do not say (seconds).
pub const DEFAULT_EPOCH_DURATION: f64 = 5.0;

/// Error reading or writing an episode file.
#[derive(Debug, thiserror::Error)]
pub enum EpisodeError {
    /// The underlying reader or writer failed.
    #[error("cannot read or write the episode")]
    Io(#[from] std::io::Error),
    /// The bytes are not a DreamrHHP episode.
    #[error("byte {offset}: {message}")]
    Format {
        /// Byte offset where the problem was found.
        offset: u64,
        /// What was expected and what was found.
        message: String,
    },
    /// A JSON value did not have the expected shape.
    #[error("{context}")]
    Json {
        /// Which value was being parsed.
        context: String,
        /// The parse error.
        #[source]
        source: serde_json::Error,
    },
    /// A value that parses but cannot be used: a non-finite or absurd coordinate, ETAs that
    /// decrease along a route, a non-positive epoch length.
    #[error("{}{}{problem}", epoch.map(|e| format!("epoch {e}, ")).unwrap_or_default(), car.as_ref().map(|c| format!("car {c}: ")).unwrap_or_default())]
    Invalid {
        /// The epoch (`None`: the header).
        epoch: Option<u32>,
        /// The car, when the problem is one car's.
        car: Option<String>,
        /// What is wrong, with the values.
        problem: String,
    },
    /// Any of the above in the named file.
    #[error("episode file {}", path.display())]
    InFile {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong in it.
        #[source]
        source: Box<EpisodeError>,
    },
}

impl EpisodeError {
    /// The error as found in the file `path` (unchanged if it already names one).
    pub fn in_file(self, path: &std::path::Path) -> EpisodeError {
        match self {
            e @ EpisodeError::InFile { .. } => e,
            e => EpisodeError::InFile {
                path: path.to_path_buf(),
                source: Box::new(e),
            },
        }
    }

    /// What the user can do about it.
    pub fn fix(&self) -> String {
        match self {
            EpisodeError::InFile { source, .. } => source.fix(),
            EpisodeError::Io(_) => "check the path of the episode file and that it can be read (or, when writing, that its directory can be written)".into(),
            EpisodeError::Format { .. } | EpisodeError::Json { .. } => "give a DreamrHHP episode file (`dreamr grid` or `dreamr export-episode` writes one)".into(),
            EpisodeError::Invalid { .. } => "correct the value named above, or write the episode again (`dreamr grid` or `dreamr export-episode`)".into(),
        }
    }
}

/// The largest coordinate accepted in an episode file, in grid units (500 km): anything
/// farther is a broken file, and would overflow the planner's distances.
pub const MAX_ABS_UNITS: f64 = 100.0;

fn check_pos(what: &str, p: Vec2) -> Result<(), String> {
    if p.iter().all(|v| v.is_finite() && v.abs() <= MAX_ABS_UNITS) {
        Ok(())
    } else {
        Err(format!(
            "{what} [{}, {}] is not a position (expected finite coordinates within +-{MAX_ABS_UNITS} units)",
            short(p[0]),
            short(p[1])
        ))
    }
}

/// A number as written, in exponent form when huge (`1e300`, not 301 digits).
fn short(v: f64) -> String {
    if v.is_finite() && v.abs() >= 1e6 {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// The episode's fixed facts: where the drone starts and must go, and how many epochs follow.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeHeader {
    /// Number of epochs after epoch 0 (the file holds epochs 0..=num_epochs).
    pub num_epochs: u32,
    /// Drone start (planner frame, metres).
    pub start: Vec2,
    /// Drone goal (planner frame, metres).
    pub goal: Vec2,
    /// Seconds between epochs.
    pub epoch_duration: f64,
}

/// A start and goal as the paper sets them up on a map whose centre is the origin and whose
/// half-extents are `half` (metres): the start within a tenth of the half-extent of the centre,
/// the goal near a corner drawn with `seed` (70% to 90% of the half-extent on each axis).
/// The same seed gives the same pair.
///
/// ```
/// use dreamr_planner::episode::draw_start_goal;
/// let (s, g) = draw_start_goal([2500.0, 2500.0], 7);
/// assert!(s[0].abs() < 250.0 && s[1].abs() < 250.0);
/// assert!(g[0].abs() > 1700.0 && g[1].abs() > 1700.0);
/// assert_eq!((s, g), draw_start_goal([2500.0, 2500.0], 7));
/// ```
pub fn draw_start_goal(half: Vec2, seed: u64) -> (Vec2, Vec2) {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let start = [
        half[0] * rng.random_range(-0.1..0.1),
        half[1] * rng.random_range(-0.1..0.1),
    ];
    let corner: u8 = rng.random_range(0..4);
    let (sx, sy) = (
        if corner & 1 == 0 { -1.0 } else { 1.0 },
        if corner & 2 == 0 { -1.0 } else { 1.0 },
    );
    let goal = [
        sx * half[0] * rng.random_range(0.7..0.9),
        sy * half[1] * rng.random_range(0.7..0.9),
    ];
    (start, goal)
}

/// The half-extents (metres, per axis) of the traffic in an epoch: the largest |x| and |y| of
/// its cars' positions and waypoints (the planner frame's origin is the map's centre), for
/// drawing more start and goal pairs on an episode with [`draw_start_goal`]. Zero when empty.
pub fn traffic_half_extent(epoch: &Epoch) -> Vec2 {
    let mut half = [0.0f64; 2];
    for c in &epoch.cars {
        for p in std::iter::once(c.pos).chain(c.waypoints().iter().map(|w| w.pos)) {
            half = [half[0].max(p[0].abs()), half[1].max(p[1].abs())];
        }
    }
    half
}

fn to_units(p: Vec2) -> Vec2 {
    [p[0] / METRES_PER_UNIT, p[1] / METRES_PER_UNIT]
}

fn to_metres(p: Vec2) -> Vec2 {
    [p[0] * METRES_PER_UNIT, p[1] * METRES_PER_UNIT]
}

/// Writes a DreamrHHP episode one epoch at a time.
#[derive(Debug)]
pub struct EpisodeWriter<W: Write> {
    out: W,
    written: u32,
}

impl<W: Write> EpisodeWriter<W> {
    /// Start a file: writes the header and opens the `"epochs"` map.
    pub fn new(mut out: W, header: &EpisodeHeader) -> Result<Self, EpisodeError> {
        write!(out, "{{\"num_epochs\":{},\"start_pos\":", header.num_epochs)?;
        write_json(&mut out, &to_units(header.start))?;
        out.write_all(b",\"goal_pos\":")?;
        write_json(&mut out, &to_units(header.goal))?;
        out.write_all(b",\"epoch_duration\":")?;
        write_json(&mut out, &header.epoch_duration)?;
        out.write_all(b",\"epochs\":{")?;
        Ok(Self { out, written: 0 })
    }

    /// Append one epoch (keyed by its index), one line per epoch.
    pub fn write_epoch(&mut self, epoch: &Epoch) -> Result<(), EpisodeError> {
        let out = &mut self.out;
        if self.written > 0 {
            out.write_all(b",")?;
        }
        write!(out, "\n\"{}\":{{\"time\":", epoch.index)?;
        write_json(out, &epoch.time)?;
        out.write_all(b",\"car-info\":{")?;
        for (i, car) in epoch.cars.iter().enumerate() {
            if i > 0 {
                out.write_all(b",")?;
            }
            write_car(out, car)?;
        }
        out.write_all(b"}}")?;
        self.written += 1;
        Ok(())
    }

    /// Close the maps and return the writer (flushed).
    pub fn finish(mut self) -> Result<W, EpisodeError> {
        self.out.write_all(b"\n}}\n")?;
        self.out.flush()?;
        Ok(self.out)
    }
}

fn write_json<W: Write, T: serde::Serialize + ?Sized>(
    out: &mut W,
    v: &T,
) -> Result<(), EpisodeError> {
    serde_json::to_writer(out, v).map_err(|source| EpisodeError::Json {
        context: "writing".into(),
        source,
    })
}

fn write_car<W: Write>(out: &mut W, car: &CarInfo) -> Result<(), EpisodeError> {
    write_json(out, car.id.as_str())?;
    out.write_all(b":{\"pos\":")?;
    write_json(out, &to_units(car.pos))?;
    out.write_all(b",\"route\":")?;
    match &car.route {
        None => out.write_all(b"null")?,
        Some(route) => {
            out.write_all(b"{")?;
            for (i, w) in route.iter().enumerate() {
                if i > 0 {
                    out.write_all(b",")?;
                }
                write!(out, "\"{}\":[", w.id)?;
                write_json(out, &to_units(w.pos))?;
                out.write_all(b",")?;
                write_json(out, &w.eta)?;
                out.write_all(b"]")?;
            }
            out.write_all(b"}")?;
        }
    }
    if !car.track.is_empty() {
        out.write_all(b",\"track\":[")?;
        for (i, t) in car.track.iter().enumerate() {
            if i > 0 {
                out.write_all(b",")?;
            }
            out.write_all(b"[")?;
            write_json(out, &t.time)?;
            out.write_all(b",")?;
            write_json(out, &to_units(t.pos))?;
            out.write_all(b"]")?;
        }
        out.write_all(b"]")?;
    }
    out.write_all(b"}")?;
    Ok(())
}

/// Write a whole episode from a feed, streaming (epochs are written as they are produced).
pub fn write_feed<W: Write, F: TransitFeed + ?Sized>(
    out: W,
    header: &EpisodeHeader,
    feed: &mut F,
) -> Result<W, EpisodeError> {
    let mut w = EpisodeWriter::new(out, header)?;
    while let Some(epoch) = feed.next_epoch().map_err(|e| EpisodeError::Format {
        offset: 0,
        message: e.to_string(),
    })? {
        w.write_epoch(&epoch)?;
    }
    w.finish()
}

/// A JSON object read into a vector of (key, value) pairs in file order.
#[derive(Debug)]
struct OrderedMap<T>(Vec<(String, T)>);

impl<'de, T: Deserialize<'de>> Deserialize<'de> for OrderedMap<T> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V<T>(std::marker::PhantomData<T>);
        impl<'de, T: Deserialize<'de>> serde::de::Visitor<'de> for V<T> {
            type Value = OrderedMap<T>;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a JSON object")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut m: A,
            ) -> Result<Self::Value, A::Error> {
                let mut v = Vec::with_capacity(m.size_hint().unwrap_or(0));
                while let Some(kv) = m.next_entry()? {
                    v.push(kv);
                }
                Ok(OrderedMap(v))
            }
        }
        d.deserialize_map(V(std::marker::PhantomData))
    }
}

#[derive(Debug, Deserialize)]
struct RawCar {
    pos: Vec2,
    route: Option<OrderedMap<(Vec2, f64)>>,
    #[serde(default)]
    track: Vec<(f64, Vec2)>,
}

#[derive(Debug, Deserialize)]
struct RawEpoch {
    time: f64,
    #[serde(rename = "car-info")]
    car_info: OrderedMap<RawCar>,
}

/// Reads a DreamrHHP episode file epoch by epoch; implements [`TransitFeed`].
#[derive(Debug)]
pub struct EpisodeReader<R: Read + Seek> {
    scan: Scanner<R>,
    header: EpisodeHeader,
    /// Byte offset of each epoch's value, by index.
    offsets: Vec<u64>,
    next: usize,
    /// First-seen rank of every car id, so cars come out in a stable order.
    rank: HashMap<String, usize>,
    buf: Vec<u8>,
    /// The file, when opened from one: errors name it.
    path: Option<std::path::PathBuf>,
}

impl EpisodeReader<std::fs::File> {
    /// Open an episode file, plain or gzip-compressed (told by its first bytes, whatever the
    /// name). A compressed file is first inflated into an anonymous temporary file, since
    /// the reader seeks to each epoch; so a large episode costs disk, never memory.
    pub fn open(path: &std::path::Path) -> Result<Self, EpisodeError> {
        let mut reader = Self::open_unnamed(path).map_err(|e| e.in_file(path))?;
        reader.path = Some(path.to_path_buf());
        Ok(reader)
    }

    fn open_unnamed(path: &std::path::Path) -> Result<Self, EpisodeError> {
        let at = EpisodeError::Io;
        let mut f = std::fs::File::open(path).map_err(at)?;
        let mut magic = [0u8; 2];
        let gzip = f.read(&mut magic).map_err(at)? == 2 && magic == [0x1f, 0x8b];
        f.seek(SeekFrom::Start(0)).map_err(at)?;
        if !gzip {
            return Self::new(f);
        }
        let mut plain = tempfile::tempfile().map_err(|e| EpisodeError::Format {
            offset: 0,
            message: format!("no temporary file to inflate into: {e}"),
        })?;
        let mut gz = flate2::read::MultiGzDecoder::new(BufReader::new(f));
        std::io::copy(&mut gz, &mut plain).map_err(|e| EpisodeError::Format {
            offset: 0,
            message: format!("not a whole gzip stream (truncated or corrupt?): {e}"),
        })?;
        plain.seek(SeekFrom::Start(0)).map_err(at)?;
        Self::new(plain)
    }
}

impl<R: Read + Seek> EpisodeReader<R> {
    /// Scan the file's structure (no epoch is parsed yet).
    pub fn new(inner: R) -> Result<Self, EpisodeError> {
        let mut scan = Scanner::new(inner);
        let mut num_epochs = None;
        let (mut start, mut goal, mut dt) = (None, None, None);
        let mut offsets: Vec<(u32, u64)> = Vec::new();
        let mut buf = Vec::new();
        scan.expect(b'{')?;
        while let Some(key) = scan.next_key()? {
            match key.as_str() {
                "epochs" => offsets = scan_epochs(&mut scan)?,
                "num_epochs" => num_epochs = Some(scan.parse::<u32>(&mut buf, "num_epochs")?),
                "start_pos" => start = Some(scan.parse::<Vec2>(&mut buf, "start_pos")?),
                "goal_pos" => goal = Some(scan.parse::<Vec2>(&mut buf, "goal_pos")?),
                "epoch_duration" => dt = Some(scan.parse::<f64>(&mut buf, "epoch_duration")?),
                _ => scan.skip_value()?,
            }
        }
        let missing = |k: &str| EpisodeError::Format {
            offset: 0,
            message: format!("no \"{k}\" at the top level"),
        };
        offsets.sort_by_key(|&(i, _)| i);
        check_epoch_keys(&offsets)?;
        let (start, goal) = (
            start.ok_or_else(|| missing("start_pos"))?,
            goal.ok_or_else(|| missing("goal_pos"))?,
        );
        let invalid = |problem: String| EpisodeError::Invalid {
            epoch: None,
            car: None,
            problem,
        };
        check_pos("start_pos", start).map_err(invalid)?;
        check_pos("goal_pos", goal).map_err(invalid)?;
        let epoch_duration = dt.unwrap_or(DEFAULT_EPOCH_DURATION);
        if !(epoch_duration.is_finite() && epoch_duration > 0.0) {
            return Err(invalid(format!(
                "epoch_duration {epoch_duration} is not a positive number of seconds"
            )));
        }
        let header = EpisodeHeader {
            num_epochs: num_epochs.ok_or_else(|| missing("num_epochs"))?,
            start: to_metres(start),
            goal: to_metres(goal),
            epoch_duration,
        };
        let offsets = offsets.into_iter().map(|(_, o)| o).collect();
        Ok(Self {
            scan,
            header,
            offsets,
            next: 0,
            rank: HashMap::new(),
            buf,
            path: None,
        })
    }

    /// Reads every epoch once, checking each (the whole file is valid when this returns
    /// `Ok`), then rewinds to epoch 0. Costs one parse of the file; memory stays one epoch.
    pub fn validate(&mut self) -> Result<(), EpisodeError> {
        for i in 0..self.offsets.len() {
            self.read_epoch(i).map_err(|e| self.named(e))?;
        }
        self.next = 0;
        self.rank.clear();
        Ok(())
    }

    fn named(&self, e: EpisodeError) -> EpisodeError {
        match &self.path {
            Some(p) => e.in_file(p),
            None => e,
        }
    }

    /// The episode header (start, goal, epoch count).
    pub fn header(&self) -> &EpisodeHeader {
        &self.header
    }

    /// Number of epochs in the file (usually `num_epochs + 1`).
    pub fn len(&self) -> usize {
        self.offsets.len()
    }

    /// True when the file holds no epoch.
    pub fn is_empty(&self) -> bool {
        self.offsets.is_empty()
    }

    fn read_epoch(&mut self, index: usize) -> Result<Epoch, EpisodeError> {
        let offset = self.offsets[index];
        self.scan.seek(offset)?;
        self.buf.clear();
        self.scan.capture_value(&mut self.buf)?;
        let raw: RawEpoch =
            serde_json::from_slice(&self.buf).map_err(|source| EpisodeError::Json {
                context: format!("epoch {index}"),
                source,
            })?;
        let epoch = index as u32;
        if !raw.time.is_finite() {
            return Err(EpisodeError::Invalid {
                epoch: Some(epoch),
                car: None,
                problem: format!("time {} is not a number of seconds", raw.time),
            });
        }
        let mut cars = Vec::with_capacity(raw.car_info.0.len());
        for (id, rc) in raw.car_info.0 {
            let car = convert_car(&id, rc).map_err(|problem| EpisodeError::Invalid {
                epoch: Some(epoch),
                car: Some(id.clone()),
                problem,
            })?;
            cars.push(car);
        }
        for car in &cars {
            let n = self.rank.len();
            self.rank.entry(car.id.clone()).or_insert(n);
        }
        cars.sort_by_key(|c| self.rank[&c.id]);
        Ok(Epoch {
            index: index as u32,
            time: raw.time,
            cars,
        })
    }
}

/// One car of an epoch, checked: finite positions within the file's range, finite ETAs that
/// never decrease along the route (in waypoint id order), finite track times.
fn convert_car(id: &str, rc: RawCar) -> Result<CarInfo, String> {
    check_pos("position", rc.pos)?;
    let route = match rc.route {
        None => None,
        Some(map) => {
            let mut wps = Vec::with_capacity(map.0.len());
            for (key, (pos, eta)) in map.0 {
                let wid: u32 = key
                    .trim()
                    .parse()
                    .map_err(|_| format!("waypoint id {key:?} is not a number"))?;
                check_pos(&format!("waypoint {wid}"), pos)?;
                if !eta.is_finite() {
                    return Err(format!("waypoint {wid}: ETA {eta} is not a time"));
                }
                wps.push(Waypoint {
                    id: wid,
                    pos: to_metres(pos),
                    eta,
                });
            }
            // Numeric order: lexicographic order is wrong for ids >= 10.
            wps.sort_by_key(|w| w.id);
            for pair in wps.windows(2) {
                if pair[1].eta < pair[0].eta {
                    return Err(format!(
                        "ETAs decrease along the route: waypoint {} at {} s comes after waypoint {} at {} s (a car reaches its waypoints in id order)",
                        pair[1].id, pair[1].eta, pair[0].id, pair[0].eta
                    ));
                }
            }
            Some(wps)
        }
    };
    let mut track = Vec::with_capacity(rc.track.len());
    for (time, pos) in rc.track {
        if !time.is_finite() {
            return Err(format!("track time {time} is not a time"));
        }
        check_pos("track point", pos)?;
        track.push(TrackPoint {
            time,
            pos: to_metres(pos),
        });
    }
    Ok(CarInfo {
        id: id.to_string(),
        pos: to_metres(rc.pos),
        route,
        track,
    })
}

/// The epochs' keys (sorted) must count up from 0, as DreamrHHP writes them, or from 1, as
/// some of the authors' scripts do (Julia's 1-based loops): epoch `k` is the `k`-th key either
/// way, and the times inside say when. Anything else (a gap, a duplicate, another first key)
/// could be a lost epoch as well as another numbering, so it is refused with what to fix.
fn check_epoch_keys(offsets: &[(u32, u64)]) -> Result<(), EpisodeError> {
    let first = offsets.first().map_or(0, |&(i, _)| i);
    let bad = |message: String| EpisodeError::Format { offset: 0, message };
    if first > 1 {
        return Err(bad(format!(
            "the epochs are numbered from {first}; expected them from 0 (or 1): renumber the keys of \"epochs\" 0, 1, 2, ..."
        )));
    }
    for (k, w) in offsets.windows(2).enumerate() {
        let (a, b) = (w[0].0, w[1].0);
        if b != a + 1 {
            let what = if b == a {
                format!("epoch {a} appears twice")
            } else {
                format!("epoch {} is missing (found {b} after {a})", a + 1)
            };
            return Err(bad(format!(
                "{what}: the keys of \"epochs\" must count up by one from {first} (epoch {} of the file); renumber them or restore the epoch",
                k + 1
            )));
        }
    }
    Ok(())
}

fn scan_epochs<R: Read + Seek>(scan: &mut Scanner<R>) -> Result<Vec<(u32, u64)>, EpisodeError> {
    let mut offsets = Vec::new();
    scan.expect(b'{')?;
    while let Some(key) = scan.next_key()? {
        let offset = scan.offset;
        let index: u32 = key.trim().parse().map_err(|_| EpisodeError::Format {
            offset,
            message: format!("epoch key {key:?} is not a number"),
        })?;
        scan.skip_ws()?;
        offsets.push((index, scan.offset));
        scan.skip_value()?;
    }
    Ok(offsets)
}

impl<R: Read + Seek> TransitFeed for EpisodeReader<R> {
    fn epoch_duration(&self) -> f64 {
        self.header.epoch_duration
    }

    fn next_epoch(&mut self) -> Result<Option<Epoch>, FeedError> {
        if self.next >= self.offsets.len() {
            return Ok(None);
        }
        let e = self.read_epoch(self.next).map_err(|e| self.named(e))?;
        self.next += 1;
        Ok(Some(e))
    }
}

/// A byte-level JSON structure scanner: finds keys and value extents without building values.
#[derive(Debug)]
struct Scanner<R: Read + Seek> {
    r: BufReader<R>,
    offset: u64,
    /// Whether the next entry of the innermost open object is its first (no comma expected).
    first: Vec<bool>,
}

impl<R: Read + Seek> Scanner<R> {
    fn new(inner: R) -> Self {
        Self {
            r: BufReader::with_capacity(1 << 16, inner),
            offset: 0,
            first: Vec::new(),
        }
    }

    fn err<T>(&self, message: String) -> Result<T, EpisodeError> {
        Err(EpisodeError::Format {
            offset: self.offset,
            message,
        })
    }

    fn peek(&mut self) -> Result<Option<u8>, EpisodeError> {
        Ok(self.r.fill_buf()?.first().copied())
    }

    fn bump(&mut self) -> Result<u8, EpisodeError> {
        match self.peek()? {
            Some(b) => {
                self.r.consume(1);
                self.offset += 1;
                Ok(b)
            }
            None => self.err("unexpected end of file".into()),
        }
    }

    fn seek(&mut self, offset: u64) -> Result<(), EpisodeError> {
        self.r.seek(SeekFrom::Start(offset))?;
        self.offset = offset;
        Ok(())
    }

    fn skip_ws(&mut self) -> Result<(), EpisodeError> {
        while let Some(b) = self.peek()? {
            if !b.is_ascii_whitespace() {
                break;
            }
            self.bump()?;
        }
        Ok(())
    }

    fn expect(&mut self, want: u8) -> Result<(), EpisodeError> {
        self.skip_ws()?;
        let got = self.bump()?;
        if got != want {
            return self.err(format!(
                "expected '{}', found '{}'",
                want as char, got as char
            ));
        }
        if want == b'{' {
            self.first.push(true);
        }
        Ok(())
    }

    /// The next key of the innermost open object, or `None` (consuming the `}`) at its end.
    fn next_key(&mut self) -> Result<Option<String>, EpisodeError> {
        self.skip_ws()?;
        if self.peek()? == Some(b'}') {
            self.bump()?;
            self.first.pop();
            return Ok(None);
        }
        if !self.first.last().copied().unwrap_or(true) {
            self.expect(b',')?;
            self.skip_ws()?;
        }
        if let Some(f) = self.first.last_mut() {
            *f = false;
        }
        let mut raw = Vec::new();
        self.capture_value(&mut raw)?;
        let key: String = serde_json::from_slice(&raw).map_err(|source| EpisodeError::Json {
            context: format!("object key at byte {}", self.offset),
            source,
        })?;
        self.expect(b':')?;
        Ok(Some(key))
    }

    fn skip_value(&mut self) -> Result<(), EpisodeError> {
        self.walk_value(None)
    }

    fn capture_value(&mut self, out: &mut Vec<u8>) -> Result<(), EpisodeError> {
        self.walk_value(Some(out))
    }

    fn parse<T: serde::de::DeserializeOwned>(
        &mut self,
        buf: &mut Vec<u8>,
        what: &str,
    ) -> Result<T, EpisodeError> {
        buf.clear();
        self.capture_value(buf)?;
        serde_json::from_slice(buf).map_err(|source| EpisodeError::Json {
            context: what.into(),
            source,
        })
    }

    /// Walk one JSON value (string-aware bracket matching), optionally copying its bytes.
    fn walk_value(&mut self, mut out: Option<&mut Vec<u8>>) -> Result<(), EpisodeError> {
        self.skip_ws()?;
        let mut depth = 0usize;
        let (mut in_str, mut esc) = (false, false);
        loop {
            let Some(b) = self.peek()? else {
                if depth == 0 && !in_str {
                    return Ok(());
                }
                return self.err("unexpected end of file inside a value".into());
            };
            if !in_str && depth == 0 && matches!(b, b',' | b'}' | b']') {
                return Ok(());
            }
            self.bump()?;
            if let Some(o) = out.as_deref_mut() {
                o.push(b);
            }
            if in_str {
                match (esc, b) {
                    (true, _) => esc = false,
                    (false, b'\\') => esc = true,
                    (false, b'"') => in_str = false,
                    _ => {}
                }
                if !in_str && depth == 0 {
                    return Ok(());
                }
                continue;
            }
            match b {
                b'"' => in_str = true,
                b'{' | b'[' => depth += 1,
                b'}' | b']' => {
                    depth -= 1;
                    if depth == 0 {
                        return Ok(());
                    }
                }
                _ => {}
            }
        }
    }
}

#[cfg(test)]
mod tests;
