//! The A* heuristic: the exact cost-to-go of a relaxed graph, computed backwards in time.
//!
//! The relaxed graph has the search graph's vertices (the remaining waypoints of active cars)
//! and edges, with the temporal feasibility of flights kept and their costs lowered:
//! * the flight to the goal from a waypoint costs what the search pays for it (the drone is at
//!   rest after alighting);
//! * the ride to the car's next waypoint costs what the search pays for it;
//! * a flight to a later waypoint of any car costs `flight_lower_bound_any` of the axis distance,
//!   and is allowed whenever that waypoint is late enough to be reached at all.
//!
//! Every edge of the search graph is an edge of the relaxed one at no more cost, so the relaxed
//! cost-to-go is admissible, and it is consistent: it satisfies the relaxed Bellman inequalities
//! along every search edge, which are at least as costly. It is much stronger than the time-only
//! heuristic of the paper because it knows that a far or late connection is expensive and
//! that a car only helps if it comes by in time; on the Table 1 scenarios A* expands a quarter
//! (|V| = 1000) to a sixth (|V| = 10000) as many vertices, for the same plans
//! (planner/README.md).
//!
//! Every flight edge goes forward in time, so the values follow in one pass in decreasing ETA
//! order. The flight term of a waypoint, min over later waypoints u of
//! `bound(axis distance) + h(u)`, would take O(V^2); instead the axis distance is cut into bands
//! at the steps of the (non-decreasing) bound, and band k keeps a grid of the least `h` of
//! every waypoint already valued that is late enough for a flight of the band's inner radius,
//! in cells about two thirds of the band's outer radius wide, so the 4 x 4 cells from the
//! first that the box of the outer radius around a waypoint meets cover every waypoint of the
//! band (see [`Band`]). Counting a waypoint in a farther band than its own, or in a cell
//! beyond the band, only adds terms with costs at least its own band's, so the minimum is
//! still a lower bound: the result is a (slightly weaker) lower bound of the relaxed
//! cost-to-go, consistent by the same argument. O(V x bands) after sorting by ETA.
//! Coordinates are quantised once per waypoint, so that finding a cell in a band is a
//! multiplication and a shift.
//!
//! Values are capped by a constant (the cost of the direct flight from the source): a vertex
//! whose cost-to-go exceeds the cost of a known path is never expanded, and the minimum of a
//! consistent heuristic and a constant is consistent.

use super::graph::Graph;
use super::weights::{EdgeWeights, SearchConfig, greater, lesser};
use crate::feed::Vec2;

/// The mark of a key's vertex that has a ride edge (see `raise`).
const RIDES: u32 = 1 << 31;

/// Waypoints valued per block (see `raise`).
const BLOCK: usize = 16;

/// Most grid cells of one band; finer bands are merged into the next (with the lower bound
/// of the two), so the scratch memory stays small on any network extent.
const MAX_CELLS: usize = 1 << 14;

/// Coordinates are quantised to whole units, `UNITS` across the bounding box's larger side,
/// so that a waypoint's cell in every band is integer arithmetic on two numbers computed
/// once (float-to-integer conversions are several instructions each in Rust, which
/// saturates them, and there were four per waypoint and band).
const UNITS: f64 = 65535.0;
/// The largest quantised coordinate (`UNITS`, plus one for rounding).
const Q_MAX: u64 = 65536;
/// Cells are found by a multiplication by `ceil(2^SHIFT / width)` and a shift, exact for
/// the quantised range (see `Band::cell`).
const SHIFT: u32 = 40;
/// Cells of border on the low side of a band's grid (see `Band::query`).
const PAD: usize = 2;

/// One distance band: waypoints at axis distance in `inner..outer` cost at least `cost` to
/// fly to and need at least `tau` seconds.
///
/// Geometry, in quantised units: a query must see every waypoint in the box
/// `q - h ..= q + h` around it on each axis, `h = ceil(outer) + 1` (the quantisation moves a
/// coordinate by less than one unit). Cells are `w = ceil(2 h / 3)` wide, so the box meets at
/// most four cells per axis, and the grid keeps per entry (i, j) the least value of the
/// 2 x 2 cells from cell (i, j): a query reads the four entries that tile the 4 x 4 cells
/// from the box's first, and an insertion updates the four entries holding its cell. Four
/// cells of ~2/3 of the radius reach at most ~1.7 radii from the waypoint, which keeps the
/// values close to the exact relaxation; two cells twice the radius wide, one read each,
/// cost about as much per query but reach three radii, and A* then expanded nearly twice as
/// many vertices (38 against 20 per first search at |V| = 1000).
#[derive(Debug, Default, Clone)]
struct Band {
    cost: f64,
    tau: f64,
    /// `ceil(2^SHIFT / w)` (0 for the last band: one cell).
    magic: u64,
    /// `PAD w - h`: added to a coordinate, it gives the box's first cell with the border.
    offset: u64,
    /// Entries per side: the cells covering the bounding box, the border of `PAD` below and
    /// two above (room for the last query's entries).
    stride: usize,
    /// Least value of the waypoints inserted so far, per entry of 2 x 2 cells.
    least: Vec<f64>,
    /// Position in the ETA order of the next waypoint to insert.
    next: usize,
    /// Filled once per block of waypoints (see `raise`).
    batched: bool,
}

impl Band {
    /// `(w, h)` of the geometry above for a band of outer radius `outer` metres, a unit
    /// being `1 / per_metre` metres; `None` when the box is wider than the whole grid (one
    /// cell).
    fn width(outer: f64, per_metre: f64) -> Option<(u64, u64)> {
        let r = outer * per_metre;
        // Comparisons are false for NaN, which therefore means one cell too.
        (r < Q_MAX as f64).then(|| {
            let h = r.ceil() as u64 + 1;
            ((2 * h).div_ceil(3), h)
        })
    }

    /// Cells per side without the border.
    fn side(width: Option<(u64, u64)>) -> usize {
        width.map_or(1, |(w, _)| (Q_MAX / w) as usize + 1)
    }

    /// Insert the waypoints from `next` up to (not including) position `limit` whose ETA is
    /// at least `t + tau`.
    #[inline]
    fn advance(&mut self, nodes: &[Node], limit: usize, t: f64) {
        while self.next < limit {
            let u = nodes[self.next];
            if u.t - self.tau < t {
                break;
            }
            // Every waypoint, even one that could only offer the cap or more (40% of them at
            // |V| = 1000): leaving those out saves instructions there but costs a branch or
            // a list per waypoint, and more than it saves at |V| = 30,000.
            self.insert(u.qx, u.qy, u.value);
            self.next += 1;
        }
    }

    /// The cell of quantised coordinate `q`, floor(q / w), exactly: with
    /// `magic = (2^SHIFT + e) / w`, `0 <= e < w`, the product overshoots q / w by
    /// `q e / (w 2^SHIFT)`, and q, e < 2^18 make that less than 2^-4 / w, short of the next
    /// multiple of 1 / w.
    #[inline]
    fn cell(&self, q: u64) -> usize {
        ((q * self.magic) >> SHIFT) as usize
    }

    /// Lower the entries holding the cell of (qx, qy) to `h`: the cell is at
    /// `cell + PAD <= side - 1 + PAD` with the border, in the entries from one before it.
    #[inline]
    fn insert(&mut self, qx: u32, qy: u32, h: f64) {
        let (cx, cy) = (self.cell(u64::from(qx)), self.cell(u64::from(qy)));
        let r0 = (cy + PAD - 1) * self.stride + cx + PAD - 1;
        for r in [r0, r0 + self.stride] {
            let e = &mut self.least[r..r + 2];
            e[0] = lesser(e[0], h);
            e[1] = lesser(e[1], h);
        }
    }

    /// The least value over the box around (qx, qy): its first cell with the border is
    /// `floor((q - h) / w) + PAD = floor((q + offset) / w)` (non-negative, as PAD w >= h),
    /// and the entries there and two further tile four cells per axis. The last entry read
    /// is at most `side - 1 + PAD + 2 = stride - 1`.
    #[inline]
    fn query(&self, qx: u32, qy: u32) -> f64 {
        let ax = self.cell(u64::from(qx) + self.offset);
        let ay = self.cell(u64::from(qy) + self.offset);
        let r0 = ay * self.stride + ax;
        let r1 = r0 + 2 * self.stride;
        let e = &self.least;
        lesser(lesser(e[r0], e[r0 + 2]), lesser(e[r1], e[r1 + 2]))
    }
}

/// One waypoint in ETA order: quantised coordinates in the bounding box, ETA, value.
#[derive(Debug, Clone, Copy)]
struct Node {
    qx: u32,
    qy: u32,
    t: f64,
    value: f64,
}

/// Reusable scratch space of the relaxed heuristic.
#[derive(Debug, Default)]
pub(crate) struct Relaxed {
    /// (ETA key, vertex) of the waypoints, sorted so the latest ETA comes first.
    keys: Vec<(u64, u32)>,
    /// Scratch for the sort.
    spare: Vec<(u64, u32)>,
    /// The waypoints in that order.
    nodes: Vec<Node>,
    /// Per waypoint in that order: its capped goal flight, its next waypoint's ETA and its
    /// position.
    extra: Vec<(f64, f64, Vec2)>,
    bands: Vec<Band>,
    /// Band inner radii and flight bounds of the last set-up (kept to reuse the allocation).
    radii: Vec<(f64, f64)>,
}

/// A key that sorts ascending as `t` descends (the order-preserving map of f64 to u64,
/// complemented).
fn descending(t: f64) -> u64 {
    let b = t.to_bits();
    let ascending = if b >> 63 == 1 { !b } else { b | (1 << 63) };
    !ascending
}

/// Sort keys ascending (latest ETA first): a bucket pass by the key's value, then an insertion
/// pass, which only has to order the few keys sharing a bucket (ETAs spread over minutes).
/// A quicksort of a thousand keys costs several times more, mostly in mispredicted branches.
/// Falls back to the library sort when a bucket is crowded.
fn sort_descending(keys: &mut Vec<(u64, u32)>, spare: &mut Vec<(u64, u32)>) {
    let n = keys.len();
    let (lo, hi) = keys
        .iter()
        .fold((u64::MAX, 0), |(a, b), k| (a.min(k.0), b.max(k.0)));
    if n < 64 || hi == lo {
        keys.sort_unstable_by_key(|k| k.0);
        return;
    }
    // Bucket (k - lo) n / (hi - lo + 1), by a multiplication (a 64-bit division per key
    // costs more than the rest of the pass): order preserving, and below n.
    let scale = ((n as u128) << 64) / (u128::from(hi - lo) + 1);
    let bucket = |k: u64| ((u128::from(k - lo) * scale) >> 64) as usize;
    let mut start = vec![0u32; n + 1];
    for k in keys.iter() {
        start[bucket(k.0) + 1] += 1;
    }
    if start.iter().any(|&c| c > 32) {
        keys.sort_unstable_by_key(|k| k.0);
        return;
    }
    for b in 0..n {
        start[b + 1] += start[b];
    }
    spare.clear();
    spare.resize(n, (0, 0));
    for &k in keys.iter() {
        let b = bucket(k.0);
        spare[start[b] as usize] = k;
        start[b] += 1;
    }
    for i in 1..n {
        let k = spare[i];
        let mut j = i;
        while j > 0 && spare[j - 1].0 > k.0 {
            spare[j] = spare[j - 1];
            j -= 1;
        }
        spare[j] = k;
    }
    std::mem::swap(keys, spare);
}

impl Relaxed {
    /// Raise `h[v]` to the relaxed cost-to-go (capped at `cap`) for every remaining waypoint
    /// of the cars in `active`; other entries are left as they are.
    #[cfg(test)]
    pub(crate) fn raise<W: EdgeWeights>(
        &mut self,
        graph: &Graph,
        active: &[u32],
        weights: &W,
        cfg: &SearchConfig,
        cap: f64,
        h: &mut [f64],
    ) {
        self.raise_then(graph, active, weights, cfg, cap, h, |_, _, _, _| {});
    }

    /// `raise`, calling `valued(v, eta, position, h[v])` for each waypoint as soon as its
    /// value is final, latest ETA first (the search's index view is filled so, without a
    /// pass of its own over the arena).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn raise_then<W: EdgeWeights>(
        &mut self,
        graph: &Graph,
        active: &[u32],
        weights: &W,
        cfg: &SearchConfig,
        cap: f64,
        h: &mut [f64],
        mut valued: impl FnMut(u32, f64, Vec2, f64),
    ) {
        self.keys.clear();
        let cars = active.iter().map(|&c| &graph.cars[c as usize]);
        self.keys
            .reserve(cars.map(|r| (r.end - r.remaining) as usize).sum());
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for &c in active {
            let r = &graph.cars[c as usize];
            let times = &graph.time[r.remaining as usize..r.end as usize];
            // The box of the waypoints, in vertex order (the same min and max as in any).
            for p in &graph.pos[r.remaining as usize..r.end as usize] {
                lo = [lesser(lo[0], p[0]), lesser(lo[1], p[1])];
                hi = [greater(hi[0], p[0]), greater(hi[1], p[1])];
            }
            // The last waypoint has no ride edge: marked in the vertex's top bit, so that the
            // pass in ETA order need not look the car up (vertex ids are below 2^31).
            self.keys.extend(
                (r.remaining..r.end)
                    .zip(times)
                    .map(|(v, &t)| (descending(t), v | (u32::from(v + 1 < r.end) << 31))),
            );
        }
        if self.keys.is_empty() {
            return;
        }
        // Ties need no order: a flight needs a later ETA, and a ride to a next waypoint of the
        // same ETA not yet valued uses its current (lower, admissible) heuristic.
        sort_descending(&mut self.keys, &mut self.spare);
        let goal = graph.pos[graph.goal().0 as usize];
        let (extent, per_metre) = self.lay_out(graph, h, [lo, hi], |p| {
            lesser(cap, weights.to_goal_at_rest(p, goal))
        });
        self.set_up_bands(weights, cfg, extent, per_metre, cap);
        let Self {
            keys,
            nodes,
            bands,
            extra,
            ..
        } = self;
        let n = keys.len();
        for b in (0..n).step_by(BLOCK) {
            let e = (b + BLOCK).min(n);
            // A band whose flights take longer than the block spans gets, once for the whole
            // block, every earlier waypoint late enough for the block's earliest ETA: a
            // superset of what each of its waypoints may see (no waypoint of the block can be
            // late enough for another), without a data-dependent loop per waypoint.
            let (t_hi, t_lo) = (nodes[b].t, nodes[e - 1].t);
            for band in bands.iter_mut() {
                band.batched = t_hi - band.tau < t_lo;
                if band.batched {
                    band.advance(nodes, b, t_lo);
                }
            }
            for i in b..e {
                let (v, ride) = ((keys[i].1 & !RIDES) as usize, keys[i].1 & RIDES != 0);
                let Node { qx, qy, t, value } = nodes[i];
                let (mut best, next_t, pos) = extra[i];
                if ride {
                    best = lesser(best, weights.ride(next_t - t) + h[v + 1]);
                }
                for band in bands.iter_mut() {
                    if band.cost >= best {
                        break;
                    }
                    // Otherwise a band is filled when asked, up to the waypoints late enough.
                    if !band.batched {
                        band.advance(nodes, i, t);
                    }
                    best = lesser(best, band.cost + band.query(qx, qy));
                }
                // `value` is still h[v] (written only here), so it need not be read again.
                if best > value {
                    h[v] = best;
                    nodes[i].value = best;
                }
                valued(v as u32, t, pos, nodes[i].value);
            }
        }
    }

    /// Fill `nodes` and `extra` in key order, the waypoints' box being `lo..hi` (with
    /// `goal_cost` of each position: the capped goal flight); returns the box's larger side
    /// (metres) and the units per metre of the quantised coordinates. Each waypoint's
    /// position, time and heuristic are read here once (in ETA order, so from all over the
    /// arena), and the pass that values them reads only these arrays in order.
    fn lay_out(
        &mut self,
        graph: &Graph,
        h: &[f64],
        [lo, hi]: [Vec2; 2],
        goal_cost: impl Fn(Vec2) -> f64,
    ) -> (f64, f64) {
        let extent = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(0.0);
        // A degenerate box (one point, or a wild coordinate) gets one unit: every band
        // then merges into the last, one cell, which is right for any coordinates.
        let per_metre = if extent > 0.0 && extent.is_finite() {
            UNITS / extent
        } else {
            0.0
        };
        self.nodes.clear();
        self.extra.clear();
        // One allocation each, not a dozen doublings on a fresh planner.
        self.nodes.reserve(self.keys.len());
        self.extra.reserve(self.keys.len());
        for &(_, v) in &self.keys {
            let (ride, v) = (v & RIDES != 0, (v & !RIDES) as usize);
            let p = graph.pos[v];
            // Non-negative (p >= lo), so the saturating cast is the floor, at most UNITS
            // plus rounding.
            self.nodes.push(Node {
                qx: ((p[0] - lo[0]) * per_metre) as u32,
                qy: ((p[1] - lo[1]) * per_metre) as u32,
                t: graph.time[v],
                value: h[v],
            });
            let next_t = if ride { graph.time[v + 1] } else { f64::NAN };
            self.extra.push((goal_cost(p), next_t, p));
        }
        (extent, per_metre)
    }

    /// Bands at the steps of the weights' flight bound (doubling radii if it has none), the
    /// finest merged until their grid fits in `MAX_CELLS`.
    fn set_up_bands<W: EdgeWeights>(
        &mut self,
        weights: &W,
        cfg: &SearchConfig,
        extent: f64,
        per_metre: f64,
        cap: f64,
    ) {
        self.radii.clear();
        self.radii
            .push((0.0, weights.flight_lower_bound_any(0.0).max(0.0)));
        let steps = weights.flight_bound_steps();
        if steps.is_empty() {
            let mut r = (extent / 64.0).max(1.0);
            while r < extent {
                self.radii.push((r, weights.flight_lower_bound_any(r)));
                r *= 2.0;
            }
        } else {
            let inside = steps.iter().filter(|s| s.0 > 0.0 && s.0 < extent);
            self.radii.extend(inside.copied());
        }
        // A flight costing the cap or more never lowers a value: such bands are left out.
        while self.radii.len() > 1 && self.radii.last().is_some_and(|r| r.1 >= cap) {
            self.radii.pop();
        }
        // Merge the finest bands (drop the outer boundary of the first, which keeps the first
        // band's lower bound) while their grid is too big.
        let side = |outer: f64| Band::side(Band::width(outer, per_metre));
        while self.radii.len() > 1 && side(self.radii[1].0).pow(2) > MAX_CELLS {
            self.radii.remove(1);
        }
        self.bands.resize_with(self.radii.len(), Band::default);
        for (k, band) in self.bands.iter_mut().enumerate() {
            let (inner, cost) = self.radii[k];
            let outer = self.radii.get(k + 1).map_or(f64::INFINITY, |r| r.0);
            band.cost = cost;
            band.tau = cfg.min_flight_time(inner);
            let width = Band::width(outer, per_metre);
            let n = Band::side(width);
            (band.magic, band.offset) = width.map_or((0, 0), |(w, h)| {
                ((1u64 << SHIFT).div_ceil(w), PAD as u64 * w - h)
            });
            band.stride = n + PAD + 2;
            band.least.clear();
            band.least.resize(band.stride * band.stride, f64::INFINITY);
            band.next = 0;
        }
    }
}

#[cfg(test)]
mod tests;
