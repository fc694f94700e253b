//! The SUMO road network as the bridge needs it: edges, lanes (length, speed, shape), junctions,
//! connections and the `<location>` element, read from a `.net.xml` (or `.net.xml.gz`) file.
//!
//! Coordinates here are SUMO's network x/y (metres, after `netOffset`); see [`crate::frames`]
//! for the planner frame and lon/lat.

mod parse;

pub use parse::{parse_net_bytes, read_net};

use crate::fast_hash::FastMap;
use std::collections::HashMap;
use std::path::PathBuf;

/// A point in SUMO's network coordinates (metres): a type of its own, so that it cannot be
/// mixed up with a planner-frame point ([`dreamr_planner::feed::Vec2`]);
/// [`crate::frames::Frames`] is the one place converting. Indexed like an array: `p[0]` is x.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct XY(pub [f64; 2]);

impl std::ops::Index<usize> for XY {
    type Output = f64;
    fn index(&self, i: usize) -> &f64 {
        &self.0[i]
    }
}

/// Index of an edge in [`Network::edges`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct EdgeIdx(pub u32);

/// Error reading a network file.
#[derive(Debug, thiserror::Error)]
pub enum NetError {
    /// The file could not be read (or decompressed).
    #[error("net file {}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        source: std::io::Error,
    },
    /// The file is malformed or truncated at a line.
    #[error("net file {path}: line {line}: {message}")]
    Syntax {
        /// The file.
        path: PathBuf,
        /// 1-based line of the offending element (or of the end of a truncated file).
        line: usize,
        /// What was expected and what was found.
        message: String,
    },
}

/// The `<location>` element: how network x/y relate to the original projection.
#[derive(Debug, Clone, PartialEq)]
pub struct Location {
    /// Added to projected coordinates to get network x/y.
    pub net_offset: XY,
    /// Bounding box of the network in network x/y: `[xmin, ymin, xmax, ymax]`.
    pub conv_boundary: [f64; 4],
    /// Bounding box in the original coordinates (lon/lat for OSM imports).
    pub orig_boundary: [f64; 4],
    /// The proj.4 string, or `None` when the network has no projection (`"!"`).
    pub proj_parameter: Option<String>,
}

/// What an edge is for (SUMO's `function` attribute).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EdgeFunction {
    /// An ordinary road.
    Normal,
    /// A lane inside a junction (id starts with `:`).
    Internal,
    /// Anything else (`connector`, `crossing`, `walkingarea`).
    Other,
}

/// A polyline in network x/y.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Polyline(pub Vec<XY>);

impl Polyline {
    /// Geometric length of the polyline.
    pub fn length(&self) -> f64 {
        self.0.windows(2).map(|w| dist(w[0], w[1])).sum()
    }

    /// The point at arc length `s` from the start, clamped to the ends.
    ///
    /// ```
    /// use dreamr_bridge::net::{Polyline, XY};
    /// let p = Polyline(vec![XY([0.0, 0.0]), XY([10.0, 0.0]), XY([10.0, 10.0])]);
    /// assert_eq!(p.point_at(15.0), XY([10.0, 5.0]));
    /// assert_eq!(p.point_at(-1.0), XY([0.0, 0.0]));
    /// ```
    pub fn point_at(&self, s: f64) -> XY {
        let Some(&first) = self.0.first() else {
            return XY([0.0, 0.0]);
        };
        let mut left = s.max(0.0);
        for w in self.0.windows(2) {
            let d = dist(w[0], w[1]);
            if left <= d && d > 0.0 {
                let f = left / d;
                return XY([
                    w[0][0] + f * (w[1][0] - w[0][0]),
                    w[0][1] + f * (w[1][1] - w[0][1]),
                ]);
            }
            left -= d;
        }
        *self.0.last().unwrap_or(&first)
    }
}

/// Euclidean distance between two points.
pub fn dist(a: XY, b: XY) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// One lane of an edge.
#[derive(Debug, Clone, PartialEq)]
pub struct Lane {
    /// SUMO lane id (`<edge>_<index>`).
    pub id: String,
    /// Index within the edge, 0 = rightmost.
    pub index: u32,
    /// Speed limit (m/s).
    pub speed: f64,
    /// Length SUMO uses for positions on this lane (m); may differ from the shape's length.
    pub length: f64,
    /// Centre line.
    pub shape: Polyline,
    /// Whether passenger cars may use it.
    pub allows_passenger: bool,
}

impl Lane {
    /// The point at SUMO lane position `pos` (0..length), scaled onto the shape as SUMO does.
    pub fn point_at(&self, pos: f64) -> XY {
        let geo = self.shape.length();
        let scale = if self.length > 0.0 {
            geo / self.length
        } else {
            1.0
        };
        self.shape.point_at(pos * scale)
    }
}

/// One edge (road segment) with its lanes.
#[derive(Debug, Clone, PartialEq)]
pub struct Edge {
    /// SUMO edge id.
    pub id: String,
    /// Normal, internal or other.
    pub function: EdgeFunction,
    /// Junction the edge leaves (none for internal edges).
    pub from: Option<String>,
    /// Junction the edge enters (none for internal edges).
    pub to: Option<String>,
    /// SUMO edge type (e.g. `highway.primary`), empty if none.
    pub edge_type: String,
    /// Lanes in index order.
    pub lanes: Vec<Lane>,
}

impl Edge {
    /// Edge length: that of its first lane (all lanes of an edge share it in SUMO).
    pub fn length(&self) -> f64 {
        self.lanes.first().map_or(0.0, |l| l.length)
    }

    /// The highest lane speed limit (m/s), used as the free-flow speed.
    pub fn speed(&self) -> f64 {
        self.lanes.iter().map(|l| l.speed).fold(0.0, f64::max)
    }

    /// Free-flow travel time (s): length over speed limit.
    pub fn free_flow_time(&self) -> f64 {
        let v = self.speed();
        if v > 0.0 { self.length() / v } else { 0.0 }
    }

    /// The lane a waypoint is placed on: the rightmost lane that passenger cars may use.
    pub fn boarding_lane(&self) -> Option<&Lane> {
        self.lanes.iter().find(|l| l.allows_passenger)
    }
}

/// A junction (node).
#[derive(Debug, Clone, PartialEq)]
pub struct Junction {
    /// SUMO junction id.
    pub id: String,
    /// SUMO junction type (`priority`, `traffic_light`, `internal`, ...).
    pub kind: String,
    /// Position.
    pub pos: XY,
}

/// A lane-to-lane connection across a junction.
#[derive(Debug, Clone, PartialEq)]
pub struct Connection {
    /// Incoming edge.
    pub from: EdgeIdx,
    /// Outgoing edge.
    pub to: EdgeIdx,
    /// Incoming lane index.
    pub from_lane: u32,
    /// Outgoing lane index.
    pub to_lane: u32,
    /// The internal lane a vehicle drives on through the junction, if any.
    pub via: Option<String>,
    /// The traffic light controlling it, and its index in that light's state string.
    pub signal: Option<(String, u32)>,
}

/// A traffic light's fixed-time program (the `<tlLogic>` of the net file).
#[derive(Debug, Clone, PartialEq)]
pub struct SignalProgram {
    /// Traffic light id.
    pub id: String,
    /// Phases in order: duration (s) and state string (one character per link: `G`/`g` go,
    /// `y` amber, `r` red, `o`/`O` off).
    pub phases: Vec<(f64, String)>,
}

impl SignalProgram {
    /// Seconds a vehicle reaching link `link` at `arrive` waits, when the light is in phase
    /// `phase` until `switch` (both on the same clock); 0 when it is green then.
    ///
    /// ```
    /// use dreamr_bridge::net::SignalProgram;
    /// let p = SignalProgram { id: "J".into(), phases: vec![(30.0, "Gr".into()), (5.0, "yr".into()), (30.0, "rG".into())] };
    /// // Phase 0 (link 0 green) ends at t = 10: link 1 waits for phase 2, from 15 to 45.
    /// assert_eq!(p.wait(0, 10.0, 1, 12.0), 3.0);
    /// assert_eq!(p.wait(0, 10.0, 0, 5.0), 0.0);
    /// assert_eq!(p.wait(0, 10.0, 0, 20.0), 25.0); // the next green of link 0 starts at 45
    /// ```
    pub fn wait(&self, phase: usize, switch: f64, link: u32, arrive: f64) -> f64 {
        let n = self.phases.len();
        let go = |k: usize| link_goes(&self.phases[k % n].1, link);
        wait_walk(n, |k| self.phases[k].0, go, phase, switch, arrive)
    }

    /// The program as phase durations and, per link, a bit set of its green phases (what
    /// [`Self::wait`] reads, in two small arrays instead of a string per phase); `None` for
    /// programs of more than 64 phases.
    pub fn compiled(&self) -> Option<CompiledSignal> {
        let n = self.phases.len();
        if n > 64 {
            return None;
        }
        let links = self.phases.iter().map(|p| p.1.len()).max().unwrap_or(0);
        let green = (0..links as u32)
            .map(|link| {
                (0..n)
                    .filter(|&k| link_goes(&self.phases[k].1, link))
                    .fold(0u64, |m, k| m | 1 << k)
            })
            .collect();
        Some(CompiledSignal {
            durations: self.phases.iter().map(|p| p.0).collect(),
            green,
        })
    }
}

/// Whether `link` may go in a phase with `state` (a missing character counts as go).
fn link_goes(state: &str, link: u32) -> bool {
    matches!(
        state.as_bytes().get(link as usize),
        Some(b'G' | b'g' | b'o' | b'O') | None
    )
}

/// The wait at a light of `n` phases (`duration(k)`, `go(k)` for the link in question) for
/// arrival at `arrive`, in phase `phase` until `switch`.
fn wait_walk(
    n: usize,
    duration: impl Fn(usize) -> f64,
    go: impl Fn(usize) -> bool,
    phase: usize,
    switch: f64,
    arrive: f64,
) -> f64 {
    if n == 0 {
        return 0.0;
    }
    // Walk the phases from the current one (which ends at `switch`) for up to two cycles.
    let (mut k, mut start, mut end) = (phase % n, f64::NEG_INFINITY, switch);
    for _ in 0..2 * n + 1 {
        if end > arrive && go(k) {
            return (start - arrive).max(0.0);
        }
        k = (k + 1) % n;
        start = end;
        end = start + duration(k).max(0.0);
    }
    0.0
}

/// A [`SignalProgram`] compiled for [`SignalProgram::wait`]: the same answers.
#[derive(Debug, Clone, PartialEq)]
pub struct CompiledSignal {
    durations: Vec<f64>,
    /// Per link, bit `k` set when the link may go in phase `k`.
    green: Vec<u64>,
}

impl CompiledSignal {
    /// [`SignalProgram::wait`] of the program this was compiled from.
    pub fn wait(&self, phase: usize, switch: f64, link: u32, arrive: f64) -> f64 {
        let n = self.durations.len();
        // A link beyond every phase's state goes in every phase.
        let mask = self.green.get(link as usize).copied().unwrap_or(u64::MAX);
        let go = |k: usize| mask >> (k % n) & 1 == 1;
        wait_walk(n, |k| self.durations[k], go, phase, switch, arrive)
    }
}

/// A parsed network.
#[derive(Debug, Clone)]
pub struct Network {
    /// The `<location>` element.
    pub location: Location,
    /// All edges, internal ones included, in file order.
    pub edges: Vec<Edge>,
    /// All junctions in file order.
    pub junctions: Vec<Junction>,
    /// All connections in file order (between normal edges; internal-to-internal skipped).
    pub connections: Vec<Connection>,
    /// Traffic light programs in file order.
    pub signals: Vec<SignalProgram>,
    edge_ids: FastMap<String, EdgeIdx>,
    /// (from, to) -> length of the internal lanes a vehicle crosses between the two edges.
    junction_len: FastMap<(EdgeIdx, EdgeIdx), (f64, f64)>,
    /// (from, to) -> (index in `signals`, link index) of the first connection's light.
    signal_of: FastMap<(EdgeIdx, EdgeIdx), (usize, u32)>,
}

impl Network {
    /// Builds the lookup tables from parsed parts.
    fn new(
        location: Location,
        edges: Vec<Edge>,
        junctions: Vec<Junction>,
        connections: Vec<Connection>,
        signals: Vec<SignalProgram>,
    ) -> Self {
        let edge_ids = edges
            .iter()
            .enumerate()
            .map(|(i, e)| (e.id.clone(), EdgeIdx(i as u32)))
            .collect();
        let mut net = Network {
            location,
            edges,
            junctions,
            connections,
            signals,
            edge_ids,
            junction_len: FastMap::default(),
            signal_of: FastMap::default(),
        };
        net.junction_len = net.junction_lengths();
        let ids: HashMap<&str, usize> = net
            .signals
            .iter()
            .enumerate()
            .map(|(i, s)| (s.id.as_str(), i))
            .collect();
        let mut signal_of = FastMap::default();
        for c in &net.connections {
            if let Some((tl, link)) = &c.signal
                && let Some(&i) = ids.get(tl.as_str())
            {
                signal_of.entry((c.from, c.to)).or_insert((i, *link));
            }
        }
        net.signal_of = signal_of;
        net
    }

    /// Length and free-flow time of the internal lane chain of the first connection per pair.
    fn junction_lengths(&self) -> FastMap<(EdgeIdx, EdgeIdx), (f64, f64)> {
        let mut out = FastMap::default();
        for c in &self.connections {
            if out.contains_key(&(c.from, c.to)) {
                continue;
            }
            let mut len = 0.0;
            let mut time = 0.0;
            // A via lane may itself continue through further internal lanes; one hop covers
            // nearly all of the junction and keeps this a table lookup.
            if let Some(lane) = c.via.as_deref().and_then(|v| self.lane(v)) {
                len = lane.length;
                time = if lane.speed > 0.0 {
                    lane.length / lane.speed
                } else {
                    0.0
                };
            }
            out.insert((c.from, c.to), (len, time));
        }
        out
    }

    /// The index of edge `id`.
    pub fn edge_idx(&self, id: &str) -> Option<EdgeIdx> {
        self.edge_ids.get(id).copied()
    }

    /// The edge at `idx`.
    pub fn edge(&self, idx: EdgeIdx) -> &Edge {
        &self.edges[idx.0 as usize]
    }

    /// The lane with SUMO id `id` (`<edge>_<index>`).
    pub fn lane(&self, id: &str) -> Option<&Lane> {
        let (edge, index) = id.rsplit_once('_')?;
        let index: usize = index.parse().ok()?;
        self.edge_idx(edge)
            .and_then(|e| self.edge(e).lanes.get(index))
    }

    /// Length and free-flow time of the junction crossing from `from` to `to` (0 if unknown).
    pub fn junction_crossing(&self, from: EdgeIdx, to: EdgeIdx) -> (f64, f64) {
        self.junction_len
            .get(&(from, to))
            .copied()
            .unwrap_or((0.0, 0.0))
    }

    /// The traffic light (index in `signals`) and link controlling the turn `from -> to`.
    pub fn signal(&self, from: EdgeIdx, to: EdgeIdx) -> Option<(usize, u32)> {
        self.signal_of.get(&(from, to)).copied()
    }

    /// Normal edges only (what routes are made of).
    pub fn normal_edges(&self) -> impl Iterator<Item = (EdgeIdx, &Edge)> {
        self.edges
            .iter()
            .enumerate()
            .filter(|(_, e)| e.function == EdgeFunction::Normal)
            .map(|(i, e)| (EdgeIdx(i as u32), e))
    }

    /// Centre of the network's `convBoundary`.
    pub fn centre(&self) -> XY {
        let b = self.location.conv_boundary;
        XY([(b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0])
    }
}

#[cfg(test)]
mod tests;
