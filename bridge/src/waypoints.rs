//! Routes to boardable waypoints with ETAs: a pure function of a vehicle snapshot and the time.
//!
//! Waypoints are placed once per route (at departure, or again after a reroute), at fixed
//! distances along the route, so their positions and ids stay stable from epoch to epoch as the
//! planner's graph assumes; only their ETAs change. Every position is where the vehicle's
//! *centre* will be (SUMO reports the front bumper, so distances are shifted by half a length).
//!
//! Distances along a route ("route distance") are measured from the start of the route's first
//! edge, junction crossings included, in front-bumper terms for the vehicle and in centre terms
//! for waypoints.

use crate::net::{EdgeIdx, Network, XY};
use crate::travel_times::SpanLink;
pub use crate::travel_times::TravelTimes;
use stops::RouteStops;
pub use stops::{Motion, RouteStop, Stop};

mod stops;

/// How waypoints are placed along a route.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WaypointConfig {
    /// Minimum distance between consecutive waypoints along the route (m).
    pub min_spacing: f64,
    /// At most this many waypoints per route (the paper's routes have 5 to 15).
    pub max_waypoints: usize,
    /// Waypoints keep at least this far from an edge's ends (out of junctions) (m).
    pub edge_margin: f64,
}

impl Default for WaypointConfig {
    fn default() -> Self {
        WaypointConfig {
            min_spacing: 150.0,
            max_waypoints: 15,
            edge_margin: 8.0,
        }
    }
}

/// A waypoint fixed on a route.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannedWaypoint {
    /// Id, unique within the vehicle, increasing along the route.
    pub id: u32,
    /// Index of the route edge it lies on.
    pub route_index: usize,
    /// Route distance of the vehicle's centre when it is there (m).
    pub centre_dist: f64,
    /// Where the vehicle centre is then (SUMO x/y).
    pub pos: XY,
}

/// What SUMO says about a vehicle at one step: the bridge's one observation type, decoded
/// from a step's reply, kept by the fleet as a car's last observation and read by the
/// waypoint model. SUMO's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obs {
    /// Front-bumper position (SUMO x/y).
    pub front: XY,
    /// Heading, degrees clockwise from north.
    pub angle: f64,
    /// Speed (m/s).
    pub speed: f64,
    /// Whether the current lane is internal (inside a junction).
    pub on_internal: bool,
    /// Front-bumper position on the current lane (m).
    pub lane_pos: f64,
    /// Index of the current edge in the route, as SUMO reports it (SUMO keeps it on the last
    /// normal edge while the vehicle crosses a junction; negative before departure).
    pub route_index: i32,
}

impl Obs {
    /// The route index as an index (a negative one is the route's first edge).
    pub fn route_index(&self) -> usize {
        self.route_index.max(0) as usize
    }
}

/// One route with its fixed waypoints.
#[derive(Debug, Clone, PartialEq)]
pub struct RoutePlan {
    /// The route's edges (normal edges).
    pub edges: Vec<EdgeIdx>,
    /// Route distance of each edge's start (front terms), plus the total as a last entry.
    starts: Vec<f64>,
    /// Vehicle length (m).
    pub length: f64,
    /// Waypoints in route order.
    pub waypoints: Vec<PlannedWaypoint>,
    /// Per route edge, its span's junction, light and free-flow time (for the ETAs).
    links: Vec<SpanLink>,
    /// Its planned stops (`None`: it has none).
    stops: Option<RouteStops>,
}

impl RoutePlan {
    /// Places waypoints on `edges` for a vehicle of `length` whose front is at route distance
    /// `front_now`; ids start at `first_id`.
    ///
    /// ```
    /// use dreamr_bridge::{net::parse_net_bytes, waypoints::*};
    /// let xml = br#"<net><location netOffset="0,0" convBoundary="0,0,1000,0"
    ///   origBoundary="0,0,1000,0" projParameter="!"/><edge id="a" from="A" to="B">
    ///   <lane id="a_0" index="0" speed="10" length="1000" shape="0,0 1000,0"/></edge></net>"#;
    /// let net = parse_net_bytes(xml, "toy".as_ref()).unwrap();
    /// let cfg = WaypointConfig { min_spacing: 200.0, max_waypoints: 15, edge_margin: 10.0 };
    /// let plan = RoutePlan::new(&net, vec![net.edge_idx("a").unwrap()], 4.0, 4.0, 1, &cfg);
    /// // 1000 m minus the margin and the vehicle: four waypoints about 245 m apart.
    /// assert_eq!(plan.waypoints.len(), 4);
    /// let obs = Obs { front: dreamr_bridge::net::XY([4.0, 0.0]), angle: 90.0, speed: 10.0, on_internal: false, lane_pos: 4.0, route_index: 0 };
    /// let etas = plan.etas(&net, &obs, None, &TravelTimes::free_flow(&net), 0.0);
    /// assert!((etas[0].1 - 24.65).abs() < 0.01);
    /// ```
    pub fn new(
        net: &Network,
        edges: Vec<EdgeIdx>,
        length: f64,
        front_now: f64,
        first_id: u32,
        cfg: &WaypointConfig,
    ) -> Self {
        Self::with_stops(
            net,
            edges,
            length,
            front_now,
            first_id,
            cfg,
            &[],
            Motion::default(),
        )
    }

    /// [`Self::new`] for a vehicle with planned `stops` (SUMO's list, in order; those on the
    /// rest of the route are kept) moving as `motion` says: a waypoint sits at each stop where
    /// the spacing allows, and the ETAs past a stop include its dwell (see [`RouteStop`]).
    #[allow(clippy::too_many_arguments)]
    pub fn with_stops(
        net: &Network,
        edges: Vec<EdgeIdx>,
        length: f64,
        front_now: f64,
        first_id: u32,
        cfg: &WaypointConfig,
        stops: &[Stop],
        motion: Motion,
    ) -> Self {
        let starts = route_starts(net, &edges);
        let links = (0..edges.len())
            .map(|k| SpanLink::new(net, edges[k], edges.get(k + 1).copied()))
            .collect();
        let mut plan = RoutePlan {
            edges,
            starts,
            length,
            waypoints: Vec::new(),
            links,
            stops: None,
        };
        if !stops.is_empty() {
            let placed = RouteStops::place(&plan, net, stops, motion, front_now);
            plan.stops = (!placed.stops.is_empty()).then_some(placed);
        }
        plan.waypoints = plan.place(net, front_now, first_id, cfg);
        plan
    }

    /// A plan of `edges` without waypoints or span links: enough for [`Self::front_dist`]
    /// (where on the route a vehicle is, before its waypoints are placed from there).
    pub fn bare(net: &Network, edges: Vec<EdgeIdx>, length: f64) -> Self {
        RoutePlan {
            starts: route_starts(net, &edges),
            edges,
            length,
            waypoints: Vec::new(),
            links: Vec::new(),
            stops: None,
        }
    }

    /// Total route length (front terms).
    pub fn total(&self) -> f64 {
        self.starts.last().copied().unwrap_or(0.0)
    }

    fn place(
        &self,
        net: &Network,
        front_now: f64,
        first_id: u32,
        cfg: &WaypointConfig,
    ) -> Vec<PlannedWaypoint> {
        let half = self.length / 2.0;
        let c0 = front_now - half;
        let c_end = self.total() - cfg.edge_margin - half;
        if self.stops.is_some() {
            return self.place_with_stops(net, c0, c_end, first_id, cfg);
        }
        let span = c_end - c0;
        let spacing = cfg.min_spacing.max(1.0);
        let n = ((span / spacing).floor().max(0.0) as usize).min(cfg.max_waypoints);
        let mut out: Vec<PlannedWaypoint> = Vec::with_capacity(n);
        let mut last = c0;
        for k in 1..=n {
            let nominal = c0 + span * k as f64 / n as f64;
            let Some((route_index, centre_dist, pos)) = self.boardable(net, nominal, cfg) else {
                continue;
            };
            // Snapping may pull two points together; keep the configured spacing strictly.
            if centre_dist - last < spacing * 0.999 || centre_dist <= c0 {
                continue;
            }
            let id = first_id + out.len() as u32;
            out.push(PlannedWaypoint {
                id,
                route_index,
                centre_dist,
                pos,
            });
            last = centre_dist;
        }
        out
    }

    /// [`Self::place`] on a route with stops: a waypoint at each stop (just behind where the
    /// centre halts: passed as the vehicle arrives, its ETA the arrival) where the spacing
    /// allows, the others spread evenly between them as on a route without stops. Past
    /// `max_waypoints`, the spacing grows until they fit.
    fn place_with_stops(
        &self,
        net: &Network,
        c0: f64,
        c_end: f64,
        first_id: u32,
        cfg: &WaypointConfig,
    ) -> Vec<PlannedWaypoint> {
        /// How far (m) behind the centre's halting point the waypoint sits.
        const BEHIND: f64 = 1.0;
        let half = self.length / 2.0;
        let at_stops: Vec<(usize, f64, XY)> = self
            .stops_ahead()
            .iter()
            .filter_map(|stop| {
                let d = (stop.front_end - half - BEHIND).max(stop.front_start - half);
                let (i, c, pos) = self.boardable(net, d, cfg)?;
                ((c - d).abs() <= BEHIND && c <= c_end).then_some((i, c, pos))
            })
            .collect();
        let mut spacing = cfg.min_spacing.max(1.0);
        loop {
            let out = self.place_between_stops(net, c0, c_end, &at_stops, spacing, cfg);
            if out.len() <= cfg.max_waypoints {
                return out
                    .into_iter()
                    .enumerate()
                    .map(|(n, w)| PlannedWaypoint {
                        id: first_id + n as u32,
                        ..w
                    })
                    .collect();
            }
            spacing *= 1.25;
        }
    }

    /// The waypoints of [`Self::place_with_stops`] at `spacing` (ids not set).
    fn place_between_stops(
        &self,
        net: &Network,
        c0: f64,
        c_end: f64,
        at_stops: &[(usize, f64, XY)],
        spacing: f64,
        cfg: &WaypointConfig,
    ) -> Vec<PlannedWaypoint> {
        let wp = |(route_index, centre_dist, pos): (usize, f64, XY)| PlannedWaypoint {
            id: 0,
            route_index,
            centre_dist,
            pos,
        };
        // The stops' waypoints that keep the spacing from the vehicle and each other.
        let mut anchors: Vec<PlannedWaypoint> = Vec::new();
        for &a in at_stops {
            let behind = anchors.last().map_or(c0, |w| w.centre_dist);
            if a.1 - behind >= spacing * 0.999 {
                anchors.push(wp(a));
            }
        }
        let mut out: Vec<PlannedWaypoint> = Vec::new();
        let mut from = c0;
        for k in 0..=anchors.len() {
            let (to, anchor) = match anchors.get(k) {
                Some(a) => (a.centre_dist, Some(*a)),
                None => (c_end, None),
            };
            let span = to - from;
            let n = (span / spacing).floor().max(0.0) as usize;
            // Up to the anchor (which is the gap's last point), or to the route's end.
            let regular = if anchor.is_some() {
                n.saturating_sub(1)
            } else {
                n
            };
            let mut last = out.last().map_or(c0, |w| w.centre_dist);
            for j in 1..=regular {
                let nominal = from + span * j as f64 / n as f64;
                let Some(p) = self.boardable(net, nominal, cfg) else {
                    continue;
                };
                let clear_ahead = anchor.is_none_or(|a| a.centre_dist - p.1 >= spacing * 0.999);
                if p.1 - last < spacing * 0.999 || p.1 <= c0 || !clear_ahead {
                    continue;
                }
                out.push(wp(p));
                last = p.1;
            }
            out.extend(anchor);
            from = to;
        }
        out
    }

    /// The boardable point nearest to centre route distance `d`: on a normal edge whose
    /// boarding lane allows cars, `edge_margin` away from its ends (or mid-edge if shorter).
    fn boardable(&self, net: &Network, d: f64, cfg: &WaypointConfig) -> Option<(usize, f64, XY)> {
        let i = self.edge_at(d);
        let edge = net.edge(self.edges[i]);
        let lane = edge.boarding_lane()?;
        let len = edge.length();
        let local = if len > 2.0 * cfg.edge_margin {
            (d - self.starts[i]).clamp(cfg.edge_margin, len - cfg.edge_margin)
        } else {
            len / 2.0
        };
        Some((i, self.starts[i] + local, lane.point_at(local)))
    }

    /// The route edge whose span (edge plus the following junction) contains route distance `d`.
    fn edge_at(&self, d: f64) -> usize {
        let n = self.edges.len();
        let i = self.starts[..n].partition_point(|&s| s <= d);
        i.saturating_sub(1).min(n.saturating_sub(1))
    }

    /// The vehicle's front route distance at observation `obs`.
    pub fn front_dist(&self, net: &Network, obs: &Obs) -> f64 {
        self.segment(net, obs.route_index())
            .map_or(0.0, |s| s.front_dist(obs))
    }

    /// Where route edge `route_index` lies on the route (what [`Self::front_dist`] reads), to
    /// keep with a vehicle while it stays on that edge.
    pub fn segment(&self, net: &Network, route_index: usize) -> Option<Segment> {
        let i = route_index.min(self.edges.len().saturating_sub(1));
        let start = *self.starts.get(i)?;
        Some(Segment {
            route_index,
            start,
            end: self.edges.get(i).map(|&e| start + net.edge(e).length()),
            next: self.starts.get(i + 1).copied().unwrap_or(start),
        })
    }

    /// The waypoints not yet passed by a vehicle whose centre is at route distance `centre`.
    pub fn remaining(&self, centre: f64) -> &[PlannedWaypoint] {
        let k = self.waypoints.partition_point(|w| w.centre_dist <= centre);
        &self.waypoints[k..]
    }

    /// Remaining waypoints with their ETAs (seconds, same clock as `now`) for a vehicle at
    /// observation `obs` that entered its current span (edge and following junction)
    /// `span_elapsed` seconds ago, if the bridge saw it enter.
    ///
    /// The vehicle covers the rest of its current span and each span ahead in the span's
    /// travel time (see [`TravelTimes::span_time`]): learned where vehicles were seen crossing
    /// it, else SUMO's current time with a free-flow floor.
    pub fn etas(
        &self,
        net: &Network,
        obs: &Obs,
        span_elapsed: Option<f64>,
        times: &TravelTimes,
        now: f64,
    ) -> Vec<(PlannedWaypoint, f64)> {
        let mut out = Vec::new();
        let f = |w: &PlannedWaypoint, eta| out.push((*w, eta));
        self.for_each_eta_hinted(net, obs, span_elapsed, (None, None), times, now, f);
        out
    }

    /// [`Self::etas`] handed to `f` one by one (no vector in between), given what the vehicle
    /// kept from its last step: its edge's
    /// [`Segment`] and the [`Bounds`] around its centre. Each is used only where it still holds
    /// (the same route index; the centre inside the bounds), so the ETAs are the same; they
    /// spare the epoch the edge's record and the search of the waypoints, cache misses each.
    #[allow(clippy::too_many_arguments)]
    pub fn for_each_eta_hinted(
        &self,
        net: &Network,
        obs: &Obs,
        span_elapsed: Option<f64>,
        hint: (Option<Segment>, Option<Bounds>),
        times: &TravelTimes,
        now: f64,
        mut f: impl FnMut(&PlannedWaypoint, f64),
    ) -> usize {
        let front = match hint.0 {
            Some(seg) if seg.route_index == obs.route_index() => seg.front_dist(obs),
            _ => self.front_dist(net, obs),
        };
        let half = self.length / 2.0;
        let centre = front - half;
        let remaining = match hint.1 {
            Some(b) if b.fits(centre) => self.waypoints.get(b.index..).unwrap_or(&[]),
            _ => self.remaining(centre),
        };
        let mut clock = TimeAlong::new(
            self,
            net,
            obs.route_index(),
            span_elapsed,
            times,
            front,
            now,
        );
        for w in remaining {
            let t = clock.time_to(w.centre_dist + half);
            f(w, now + t);
        }
        remaining.len()
    }

    /// The waypoints whose centre distance the vehicle's centre crossed between two SUMO steps,
    /// with the interpolated crossing time.
    pub fn passed_between(
        &self,
        c0: f64,
        t0: f64,
        c1: f64,
        t1: f64,
    ) -> impl Iterator<Item = (u32, f64)> + '_ {
        self.passed_from(self.first_ahead(c0, usize::MAX), c0, t0, c1, t1)
    }

    /// The index of the first waypoint whose centre distance exceeds `c`; `hint` (e.g. last
    /// step's answer) is checked first, which reads one or two waypoints where the binary
    /// search reads several (this runs for every car at every SUMO step).
    pub fn first_ahead(&self, c: f64, hint: usize) -> usize {
        if self.bounds(hint).is_some_and(|b| b.fits(c)) {
            hint
        } else {
            self.waypoints.partition_point(|w| w.centre_dist <= c)
        }
    }

    /// The centre distances around waypoint index `k` (see [`Bounds`]); `None` past the end.
    pub fn bounds(&self, k: usize) -> Option<Bounds> {
        let w = &self.waypoints;
        (k <= w.len()).then(|| Bounds {
            index: k,
            behind: k.checked_sub(1).map(|j| w[j].centre_dist),
            ahead: w.get(k).map(|w| w.centre_dist),
        })
    }

    /// [`Self::passed_between`] given `from`, the [`Self::first_ahead`] of `c0`.
    pub fn passed_from(
        &self,
        from: usize,
        c0: f64,
        t0: f64,
        c1: f64,
        t1: f64,
    ) -> impl Iterator<Item = (u32, f64)> + '_ {
        // Waypoints are sorted by centre distance: skip those behind c0, stop past c1. An
        // iterator, not a Vec: this runs for every moving car at every SUMO step.
        let from = from.min(self.waypoints.len());
        let ahead = if c1 <= c0 {
            &[][..]
        } else {
            &self.waypoints[from..]
        };
        ahead
            .iter()
            .take_while(move |w| w.centre_dist <= c1)
            .map(move |w| (w.id, t0 + (w.centre_dist - c0) / (c1 - c0) * (t1 - t0)))
    }

    /// Route distance of the start of route edge `i` (front terms).
    pub fn edge_start(&self, i: usize) -> Option<f64> {
        self.starts.get(i).copied()
    }
}

/// The centre distances of the waypoints either side of index `index`: `index` is the first
/// waypoint ahead of a centre distance `c` exactly when `behind <= c < ahead` (a missing side
/// always holds). Kept with a vehicle, it answers most steps without reading the waypoints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// The waypoint index.
    pub index: usize,
    behind: Option<f64>,
    ahead: Option<f64>,
}

impl Bounds {
    /// Whether `index` is the first waypoint ahead of centre distance `c`.
    pub fn fits(&self, c: f64) -> bool {
        self.behind.is_none_or(|b| b <= c) && self.ahead.is_none_or(|a| a > c)
    }

    /// Whether a centre moving from `c0` (where this fits) to `c1` passes no waypoint.
    pub fn passes_none(&self, c0: f64, c1: f64) -> bool {
        c1 <= c0 || self.ahead.is_none_or(|a| a > c1)
    }
}

/// One route edge's place on its route: the route distances of its start, of its end, and of
/// the next edge's start (the junction between them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// The route index it was made for.
    pub route_index: usize,
    start: f64,
    end: Option<f64>,
    next: f64,
}

impl Segment {
    /// The vehicle's front route distance ([`RoutePlan::front_dist`]) on this edge.
    pub fn front_dist(&self, obs: &Obs) -> f64 {
        match (obs.on_internal, self.end) {
            (true, Some(end)) => (end + obs.lane_pos).min(self.next),
            _ => self.start + obs.lane_pos,
        }
    }
}

/// Route distance of each edge start, with the total appended.
fn route_starts(net: &Network, edges: &[EdgeIdx]) -> Vec<f64> {
    let mut starts = Vec::with_capacity(edges.len() + 1);
    let mut d = 0.0;
    for (k, &e) in edges.iter().enumerate() {
        starts.push(d);
        d += net.edge(e).length();
        if let Some(&next) = edges.get(k + 1) {
            d += net.junction_crossing(e, next).0;
        }
    }
    starts.push(d);
    starts
}

/// How far ahead (s) spans use the traffic lights' exact phases rather than learned averages.
const SIGNAL_HORIZON: f64 = 90.0;

/// Accumulates travel time along a route from the vehicle's position, edge by edge: each span
/// (an edge and the junction after it) is covered at the speed its span time implies.
struct TimeAlong<'a> {
    plan: &'a RoutePlan,
    net: &'a Network,
    times: &'a TravelTimes,
    /// The next route edge whose span has not been entered yet.
    next: usize,
    /// Route distance up to which `elapsed` is accounted.
    at: f64,
    elapsed: f64,
    /// Speed on the current span (route distance per second).
    speed: f64,
    /// The clock of `elapsed == 0` (for traffic-light phases).
    now: f64,
    /// The stops ahead not accounted yet, and how the vehicle brakes and accelerates.
    stops: &'a [RouteStop],
    motion: Motion,
}

impl<'a> TimeAlong<'a> {
    fn new(
        plan: &'a RoutePlan,
        net: &'a Network,
        route_index: usize,
        span_elapsed: Option<f64>,
        times: &'a TravelTimes,
        front: f64,
        now: f64,
    ) -> Self {
        let i = route_index.min(plan.edges.len().saturating_sub(1));
        let (stops, motion) = plan
            .stops
            .as_ref()
            .map_or((&[][..], Motion::default()), |s| (s.ahead(), s.motion));
        let mut t = TimeAlong {
            plan,
            net,
            times,
            next: i,
            at: front,
            elapsed: 0.0,
            speed: 1.0,
            now,
            stops,
            motion,
        };
        t.speed = t.span_speed(i);
        t.next = i + 1;
        // At a stop: the rest of its dwell first, then the start. The time stood at stops on
        // this span is not time spent driving it (below).
        let mut stood = plan.stops.as_ref().map_or(0.0, |s| s.span_dwell);
        if let Some((s, at)) = stops.first().and_then(|s| Some((s, s.arrived?))) {
            t.elapsed = s.remaining(at, now) + motion.start_loss(t.speed);
            t.stops = &stops[1..];
            stood += (now - at).max(0.0);
        }
        if t.signal_remainder(i, front) {
            return t;
        }
        // Time already spent on the span tells more than the distance left: a car that queued
        // fast to a red light is near the end but still has to wait.
        if let (Some(spent), Some(&end)) = (span_elapsed, plan.starts.get(i + 1)) {
            let spent = if stood > 0.0 { spent - stood } else { spent };
            let left = (end - front).max(0.0);
            let by_time = t.span_duration(i) - spent;
            if left > 1.0 && by_time > left / t.speed {
                t.speed = left / by_time;
            }
        }
        t
    }

    /// On a span ending at a light with a known phase: the moving time left (pro rata of the
    /// distance) plus the wait for green sets the speed. Returns whether it applied.
    fn signal_remainder(&mut self, i: usize, front: f64) -> bool {
        let (Some(span), Some(&a), Some(&b)) = (
            self.plan.links.get(i),
            self.plan.starts.get(i),
            self.plan.starts.get(i + 1),
        ) else {
            return false;
        };
        let left = (b - front).max(0.0);
        let fraction = if b > a { left / (b - a) } else { 0.0 };
        match self
            .times
            .signal_wait_of(self.net, span, fraction, self.now + self.elapsed)
        {
            Some(t) if left > 1.0 && t > 0.0 => {
                self.speed = left / t;
                true
            }
            _ => false,
        }
    }

    fn span_duration(&self, i: usize) -> f64 {
        match self.plan.links.get(i) {
            Some(span) => self.times.span_time_of(span),
            None => 0.0,
        }
    }

    fn span_speed(&self, i: usize) -> f64 {
        let (Some(span), Some(&a), Some(&b)) = (
            self.plan.links.get(i),
            self.plan.starts.get(i),
            self.plan.starts.get(i + 1),
        ) else {
            return 1.0;
        };
        // Exact signal waits pay off for the next minute or so; further ahead the errors of
        // the moving times compound and the learned averages (waits included) predict better.
        let t = if self.elapsed < SIGNAL_HORIZON {
            self.times
                .span_time_from_of(self.net, span, self.now + self.elapsed)
        } else {
            self.times.span_time_of(span)
        };
        if t > 0.0 {
            (b - a) / t
        } else {
            self.net.edge(span.edge).speed().max(0.5)
        }
    }

    /// Seconds until the front reaches route distance `target` (targets must not decrease),
    /// the dwell at each stop before it included.
    fn time_to(&mut self, target: f64) -> f64 {
        while let Some(&s) = self.stops.first().filter(|s| s.front_end < target) {
            self.stops = &self.stops[1..];
            self.cross_to(s.front_end);
            self.elapsed += (s.front_end - self.at).max(0.0) / self.speed;
            self.at = self.at.max(s.front_end);
            let arrival = self.now + self.elapsed;
            self.elapsed += s.dwell(arrival) + self.motion.stop_loss(self.speed);
        }
        self.cross_to(target);
        self.elapsed + (target - self.at).max(0.0) / self.speed
    }

    /// Accounts the spans entered before route distance `target`.
    fn cross_to(&mut self, target: f64) {
        while self.next < self.plan.edges.len() && self.plan.starts[self.next] <= target {
            let boundary = self.plan.starts[self.next];
            self.elapsed += (boundary - self.at).max(0.0) / self.speed;
            self.at = boundary;
            self.speed = self.span_speed(self.next);
            self.next += 1;
        }
    }
}

#[cfg(test)]
mod tests;
