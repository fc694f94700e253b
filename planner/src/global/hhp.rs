//! HHP's edge weights: negative macro-action value functions from a [`PolicySet`], plus certified
//! lower bounds on them so the search can skip most candidate edges without interpolating.
//!
//! The weights themselves are the policy set's (`cf_edge_cost`, `uf_edge_cost`,
//! `ride_edge_cost`, and in the corrected fidelity the paper's beta test `cf_edge_rejected`).
//! The bounds come from the CF value layers: every interpolated value is a convex combination of
//! grid-vertex values, and a state whose larger axis offset is at least d only uses vertices whose
//! larger |position cut| is at least the largest cut <= d. So, per horizon h and such "ring" j, the
//! least vertex cost of layer h over rings >= j bounds every CF cost of that horizon from below.
//! The bounds are taken over the stored layers, so a policy set that stores shaped values
//! (V plus a non-negative penalty term that `cf_value` subtracts) still gets valid, merely
//! looser, bounds; the tests check them against `cf_edge_cost` itself.

use super::weights::{EdgeWeights, greater, lesser, min_axis_time};
use crate::dynamics::DroneState;
use crate::feed::Vec2;
use crate::params::{CfMissCost, Fidelity};
use crate::policy::{EtaForecast, PolicySet};

/// Per-horizon, per-ring lower bounds on the CF edge cost of one policy set (built once).
#[derive(Debug, Clone)]
pub struct HhpBounds {
    /// Distinct |position cut| values, ascending (rings).
    rings: Vec<f64>,
    /// `ring_start[b]`: the ring of distance `b / ring_scale`, where a lookup starts (it runs
    /// for every candidate edge, so it replaces a binary search by a table and a short scan).
    ring_start: Vec<u16>,
    ring_scale: f64,
    /// `any_floor[b]`: the any-time bound at distance `(b - 1) / ring_scale`, which bounds it
    /// over the whole bucket b since it never decreases (one load per candidate instead of a
    /// lookup).
    any_floor: Vec<f64>,
    /// `ring_min[h * rings + j]`: least -V^beta_h over vertices in rings >= j.
    ring_min: Vec<f64>,
    /// Least of `ring_min` over h >= 1 per ring, with the failure penalty (bin 0 off target),
    /// already shaved.
    any_min: Vec<f64>,
    /// The model's success radius (bin 0 is free within it).
    board_radius: f64,
    /// The any-time bound at every ring beyond the success radius where it rises, exactly
    /// (`flight_lower_bound_any`'s table may round a ring down to the one before).
    steps: Vec<(f64, f64)>,
    horizon: usize,
    /// The UF edge cost from rest at each position cut (offset to the goal), per position cell
    /// `iy * nx + ix`; empty when the grid has no at-rest vertices.
    uf_rest: Vec<f64>,
    /// The at-rest vertex of each position cell `iy * nx + ix` (both velocity cuts zero),
    /// whose horizons are contiguous in the set's vertex-major V^beta (the bound scans a
    /// window of horizons); empty when a velocity axis has no zero cut.
    rest: Vec<u32>,
    axes: [CellAxis; 2],
}

impl HhpBounds {
    /// Scan the CF value layers of `set` (a few milliseconds at full size).
    pub fn new(set: &PolicySet) -> Self {
        let grid = set.grid();
        let (cx, cy) = (grid.axes()[0].cuts(), grid.axes()[1].cuts());
        let mut rings: Vec<f64> = cx.iter().chain(cy).map(|c| c.abs()).collect();
        rings.sort_by(f64::total_cmp);
        rings.dedup();
        let n = grid.num_vertices();
        let ring_of: Vec<usize> = (0..n)
            .map(|v| {
                let m = grid.multi_index(v);
                let r = cx[m[0]].abs().max(cy[m[1]].abs());
                rings.partition_point(|&a| a < r)
            })
            .collect();
        let (k, nr) = (set.horizon(), rings.len());
        let cf = set.raw_values().0;
        let mut ring_min = vec![f64::INFINITY; (k + 1) * nr];
        for h in 0..=k {
            let row = &mut ring_min[h * nr..(h + 1) * nr];
            for (v, &r) in ring_of.iter().enumerate() {
                row[r] = row[r].min(-f64::from(cf[h * n + v]));
            }
            for j in (0..nr.saturating_sub(1)).rev() {
                row[j] = row[j].min(row[j + 1]);
            }
        }
        let phi = set.phi();
        let any_min = (0..nr)
            .map(|j| shave((1..=k).map(|h| ring_min[h * nr + j]).fold(phi, f64::min)))
            .collect();
        let rest = rest_vertices(set);
        let axes = [
            CellAxis::new(grid.axes()[0].cuts()),
            CellAxis::new(grid.axes()[1].cuts()),
        ];
        let (ring_start, ring_scale) = ring_table(&rings);
        let mut bounds = Self {
            rings,
            ring_start,
            ring_scale,
            any_floor: Vec::new(),
            ring_min,
            any_min,
            board_radius: set.model().board_radius,
            steps: Vec::new(),
            uf_rest: Vec::new(),
            horizon: k,
            rest,
            axes,
        };
        let scale = bounds.ring_scale;
        let floor: Vec<f64> = if scale > 0.0 {
            let w = HhpWeights::new(set, &bounds);
            // Each bucket takes the bound at the previous bucket's start, so that rounding in
            // the lookup's `d * scale` can never pick a bucket starting past d (no division
            // per lookup to check); the bound is one bucket (a 512th of the grid) looser.
            (0..RING_BUCKETS)
                .map(|b| w.any_exact(b.saturating_sub(1) as f64 / scale))
                .collect()
        } else {
            Vec::new()
        };
        bounds.any_floor = floor;
        let w = HhpWeights::new(set, &bounds);
        let mut steps: Vec<(f64, f64)> = Vec::new();
        for &r in bounds.rings.iter().filter(|&&r| r > bounds.board_radius) {
            let b = w.any_exact(r);
            if steps.last().is_none_or(|s| b > s.1) {
                steps.push((r, b));
            }
        }
        bounds.steps = steps;
        if !bounds.rest.is_empty() {
            bounds.uf_rest = cy
                .iter()
                .flat_map(|&y| cx.iter().map(move |&x| (x, y)))
                .map(|(x, y)| set.uf_edge_cost(&DroneState::at_rest([x, y]), [0.0, 0.0]))
                .collect();
        }
        bounds
    }

    /// -V^beta_h at rest in a rest-slice cell (h <= K); `values` is the set's vertex-major
    /// V^beta.
    fn rest_at(&self, values: &[f32], h: usize, c: &RestCell) -> f64 {
        let k1 = self.horizon + 1;
        (0..4)
            .map(|j| c.w[j] * -f64::from(values[c.idx[j] * k1 + h]))
            .sum()
    }

    /// -V^beta_h at rest in a rest-slice cell for h = lo, lo + 1, ... into `out` (h <= K).
    fn rest_fill(&self, values: &[f32], c: &RestCell, lo: usize, out: &mut [f64]) {
        let k1 = self.horizon + 1;
        let n = out.len();
        let row = |j: usize| &values[c.idx[j] * k1 + lo..][..n];
        let (r0, r1, r2, r3) = (row(0), row(1), row(2), row(3));
        let [w0, w1, w2, w3] = c.w;
        let v = |r: &[f32], i: usize| -f64::from(r[i]);
        for (i, o) in out.iter_mut().enumerate() {
            *o = w0 * v(r0, i) + w1 * v(r1, i) + w2 * v(r2, i) + w3 * v(r3, i);
        }
    }

    /// The position cell of an offset: its four corners (`iy * nx + ix`) and bilinear weights.
    fn position_cell(&self, rel: Vec2) -> RestCell {
        let (nx, ny) = (self.axes[0].cuts.len(), self.axes[1].cuts.len());
        let (ix, fx) = self.axes[0].cell(rel[0]);
        let (iy, fy) = self.axes[1].cell(rel[1]);
        let (ix1, iy1) = ((ix + 1).min(nx - 1), (iy + 1).min(ny - 1));
        RestCell {
            idx: [iy * nx + ix, iy * nx + ix1, iy1 * nx + ix, iy1 * nx + ix1],
            w: [
                (1.0 - fx) * (1.0 - fy),
                fx * (1.0 - fy),
                (1.0 - fx) * fy,
                fx * fy,
            ],
        }
    }

    /// The rest-slice cell of an offset (corners as at-rest vertices of the 4-D grid),
    /// `None` when the grid has no at-rest vertices.
    fn rest_cell(&self, rel: Vec2) -> Option<RestCell> {
        if self.rest.is_empty() {
            return None;
        }
        let mut c = self.position_cell(rel);
        for i in &mut c.idx {
            *i = self.rest[*i] as usize;
        }
        Some(c)
    }

    /// The largest ring <= `axis_dist` (0 below the first).
    fn ring(&self, axis_dist: f64) -> usize {
        let (r, n) = (&self.rings, self.rings.len());
        // Most candidates are farther than the grid reaches: test that first.
        if n > 1 && axis_dist >= r[n - 1] {
            return n - 1;
        }
        if n <= 1 || axis_dist.is_nan() || axis_dist < r[1] {
            return 0;
        }
        let b = fast_index(axis_dist * self.ring_scale).min(self.ring_start.len() - 1);
        let mut j = usize::from(self.ring_start[b]);
        while j + 1 < n && r[j + 1] <= axis_dist {
            j += 1;
        }
        // Rounding at a bucket edge can leave the start one ring too far.
        while j > 0 && r[j] > axis_dist {
            j -= 1;
        }
        j
    }

    fn at(&self, h: usize, j: usize) -> f64 {
        self.ring_min[h.min(self.horizon) * self.rings.len() + j]
    }
}

/// A position axis for the bounds' at-rest lookups: always a proper cell (`lo + 1` is a cut;
/// offsets beyond the grid clamp to its edge, as the interpolation does), found with one table
/// read and at most one step, which matters because the heuristic looks up every waypoint.
#[derive(Debug, Clone)]
struct CellAxis {
    cuts: Vec<f64>,
    inv_width: Vec<f64>,
    /// The cell of each uniform bucket's start.
    table: Vec<u8>,
    scale: f64,
    /// Every bucket holds at most one cut, so one step finds the cell.
    one_step: bool,
}

/// Buckets of a [`CellAxis`]: fine enough that no bucket holds two cuts (checked at build,
/// else the lookup steps more than once).
const CELL_BUCKETS: usize = 4096;

impl CellAxis {
    fn new(cuts: &[f64]) -> Self {
        let n = cuts.len();
        let (lo, hi) = (cuts[0], cuts[n - 1]);
        let scale = if n > 1 {
            CELL_BUCKETS as f64 / (hi - lo)
        } else {
            0.0
        };
        let last = n.saturating_sub(2);
        let table = (0..CELL_BUCKETS)
            .map(|b| {
                let x = lo + b as f64 / scale;
                let c = cuts
                    .partition_point(|&c| c <= x)
                    .saturating_sub(1)
                    .min(last);
                // A cell past 255 starts the scan at 0 (slow, still right).
                u8::try_from(c).unwrap_or(0)
            })
            .collect();
        let inv_width = cuts.windows(2).map(|w| 1.0 / (w[1] - w[0])).collect();
        let narrowest = cuts
            .windows(2)
            .map(|w| w[1] - w[0])
            .fold(f64::INFINITY, f64::min);
        Self {
            cuts: cuts.to_vec(),
            inv_width,
            table,
            scale,
            one_step: n < 256 && narrowest * scale > 1.0 + 1e-9,
        }
    }

    /// `(lo, frac)`: the point is `cuts[lo] + frac (cuts[lo + 1] - cuts[lo])`, clamped to the
    /// axis. Branch-free (offsets beyond the grid are common and unpredictable): a clamp, a
    /// table read and one conditional step.
    #[inline(always)]
    fn cell(&self, x: f64) -> (usize, f64) {
        let c = &self.cuts;
        let n = c.len();
        if n < 2 {
            return (0, 0.0);
        }
        // Not `f64::clamp`, which also checks its bounds' order (the cuts are sorted); the
        // same value, NaN included.
        let x = greater(lesser(x, c[n - 1]), c[0]);
        let b = fast_index((x - c[0]) * self.scale).min(CELL_BUCKETS - 1);
        let t = usize::from(self.table[b]);
        let mut lo = (t + usize::from(c[t + 1] <= x)).min(n - 2);
        if !self.one_step {
            while lo + 2 < n && c[lo + 1] <= x {
                lo += 1;
            }
        }
        (lo, (x - c[lo]) * self.inv_width[lo])
    }
}

/// The four corners of a rest-slice cell and their bilinear weights.
#[derive(Debug, Clone, Copy)]
struct RestCell {
    idx: [usize; 4],
    w: [f64; 4],
}

/// Buckets of the ring lookup table, over distances 0 to the largest ring.
const RING_BUCKETS: usize = 512;

/// The ring lookup table (see `HhpBounds::ring_start`) and its scale, buckets per metre.
fn ring_table(rings: &[f64]) -> (Vec<u16>, f64) {
    let top = rings.last().copied().unwrap_or(0.0);
    let scale = if top > 0.0 {
        RING_BUCKETS as f64 / top
    } else {
        0.0
    };
    let start = (0..RING_BUCKETS)
        .map(|b| {
            let d = if scale > 0.0 { b as f64 / scale } else { 0.0 };
            let j = rings.partition_point(|&a| a <= d).saturating_sub(1);
            u16::try_from(j).unwrap_or(u16::MAX)
        })
        .collect();
    (start, scale)
}

/// The at-rest vertex of every position cell (`iy * nx + ix`): the one whose velocity cuts
/// are both zero; empty when a velocity axis has no zero cut (then no at-rest bounds).
fn rest_vertices(set: &PolicySet) -> Vec<u32> {
    let grid = set.grid();
    let (nx, ny) = (grid.axes()[0].len(), grid.axes()[1].len());
    let mut out = vec![u32::MAX; nx * ny];
    for v in 0..grid.num_vertices() {
        let m = grid.multi_index(v);
        if (2..grid.dims()).all(|a| grid.axes()[a].cuts()[m[a]] == 0.0) {
            out[m[1] * nx + m[0]] = v as u32;
        }
    }
    if out.contains(&u32::MAX) {
        out.clear();
    }
    out
}

/// floor(x) for x >= 0 and 0 below (NaN: 0), through i64: a float-to-usize cast costs several
/// times more on x86-64, and these run for every candidate edge.
#[inline]
fn fast_index(x: f64) -> usize {
    (x as i64).max(0) as usize
}

/// Shave a bound so rounding in the exact computation can never put it above the true cost.
fn shave(x: f64) -> f64 {
    x - 1e-9 * x.abs() - 1e-9
}

/// The HHP edge weights of one policy set.
#[derive(Debug, Clone, Copy)]
pub struct HhpWeights<'a> {
    set: &'a PolicySet,
    bounds: &'a HhpBounds,
    /// Drop CF edges that fail the paper's beta test (no effect in the v0.2 fidelity).
    pub beta_test: bool,
    /// The goal, for `cf_miss_cost = "goal-flight"` ([`HhpWeights::with_goal`]).
    goal: Option<Vec2>,
}

impl<'a> HhpWeights<'a> {
    /// Weights from `set`; `bounds` must be [`HhpBounds::new`] of the same set.
    pub fn new(set: &'a PolicySet, bounds: &'a HhpBounds) -> Self {
        Self {
            set,
            bounds,
            beta_test: true,
            goal: None,
        }
    }

    /// The same weights for a search to `goal`: with `cf_miss_cost = "goal-flight"` a missed
    /// connection costs the flight from its waypoint to the goal (without a goal, phi).
    pub fn with_goal(self, goal: Vec2) -> Self {
        Self {
            goal: Some(goal),
            ..self
        }
    }

    /// What missing the connection at `to` costs on top of the flight.
    fn miss_cost(&self, to: Vec2) -> f64 {
        match (self.set.params().cf_miss_cost, self.goal) {
            (CfMissCost::GoalFlight, Some(goal)) => self.to_goal_at_rest(to, goal).max(0.0),
            _ => self.set.phi(),
        }
    }

    fn reference(&self) -> bool {
        self.set.params().fidelity == Fidelity::DreamrV02
    }

    /// CF edges priced with the expected cost (`Params::expected_cf_edges`).
    fn expected(&self) -> bool {
        self.set.params().expected_cf_edges()
    }
}

/// Guaranteed masses of D within `SHELLS[i].0` sigma of the mean: erf(a / sqrt 2), less a
/// margin for D's dropped tails, renormalisation and its erfc approximation (error < 1e-6).
const SHELLS: [(f64, f64); 4] = [
    (0.5, 0.382_92 - 1e-5),
    (1.0, 0.682_68 - 1e-5),
    (2.0, 0.954_49 - 1e-5),
    (3.0, 0.997_30 - 1e-5),
];

impl HhpWeights<'_> {
    /// The corrected-fidelity bound: the CF cost is an expectation over D's bins (all within
    /// 9 sigma of the mean, policy::TimeDist::exact) of per-bin costs at least `layer(h)`, bin 0
    /// the failure penalty off target, the beyond-horizon mass at least `layer(K)`. A time u
    /// within a sigma of the mean puts its mass on bins floor(mean - a sigma) to
    /// floor(mean + a sigma) + 1, at least `SHELLS` of it; with nested windows whose least costs
    /// m_1 >= m_2 >= ... >= m_all, the expectation is at least
    /// sum_i q_i (m_i - m_(i+1)) + m_all. Much tighter than the window's least cost alone.
    fn corrected_bound(
        &self,
        fill: impl Fn(usize, &mut [f64]) -> f64,
        axis_dist: f64,
        dt: f64,
        eta_std: Option<f64>,
    ) -> f64 {
        let (p, k) = (self.set.params(), self.bounds.horizon);
        let sigma = eta_std
            .filter(|s| s.is_finite() && *s >= 0.0)
            .unwrap_or(p.car_time_std)
            / p.timestep;
        let mean = dt / p.timestep;
        // Truncation is floor for x >= 0 (and 0 below): f64::floor is a library call without
        // SSE4.1, and this runs for every candidate edge. The upper end of a window rounds up
        // by one whole bin, which only widens it.
        let bin = fast_index;
        let lo = bin(mean - 9.0 * sigma).min(k);
        let hi = (bin(mean + 9.0 * sigma) + 1).min(k);
        if hi - lo >= WINDOW {
            return self.flight_lower_bound_any(axis_dist);
        }
        let mut buf = [f64::INFINITY; WINDOW];
        let cost = &mut buf[..=hi - lo];
        let at_k = fill(lo, cost);
        if lo == 0 {
            cost[0] = if axis_dist > self.bounds.board_radius {
                self.set.phi()
            } else {
                0.0
            };
        }
        // Comparisons rather than f64::min: cheaper, and a NaN corner is skipped all the same.
        let least = |a: usize, z: usize| {
            let mut m = f64::INFINITY;
            for &c in &cost[a - lo..=z - lo] {
                if c < m {
                    m = c;
                }
            }
            m
        };
        let m_all = least(lo, hi).min(at_k);
        let (mut bound, mut prev_q, mut prev_m) = (0.0, 0.0, f64::INFINITY);
        for (a, q) in SHELLS {
            let l = bin(mean - a * sigma).max(lo).min(hi);
            let z = (bin(mean + a * sigma) + 1).max(lo).min(hi);
            // Nested windows: m never rises outward (max and min only keep a NaN corner out).
            let m = least(l, z).max(m_all).min(prev_m);
            bound += (q - prev_q) * m;
            (prev_q, prev_m) = (q, m);
        }
        shave(bound + (1.0 - prev_q) * m_all)
    }
}

/// Widest bin window the shelled bound handles (wider ones fall back to the any-time bound).
const WINDOW: usize = 48;

impl EdgeWeights for HhpWeights<'_> {
    fn flight(&self, from: &DroneState, to: Vec2, dt: f64, eta: &EtaForecast) -> f64 {
        if self.expected() {
            let e = self.set.cf_estimate(from, to, dt, eta);
            e.flight + e.miss * self.miss_cost(to)
        } else {
            self.set.cf_edge_cost(from, to, dt, eta.eta_std)
        }
    }

    fn to_goal(&self, from: &DroneState, goal: Vec2) -> f64 {
        self.set.uf_edge_cost(from, goal)
    }

    /// At rest the UF value is the bilinear interpolation of the at-rest vertices, so this
    /// interpolates their costs (2 brackets and 4 loads instead of the 4-D corners), shaved
    /// so that the different rounding can never put it above `to_goal`.
    #[inline]
    fn to_goal_at_rest(&self, pos: Vec2, goal: Vec2) -> f64 {
        let b = self.bounds;
        if b.uf_rest.is_empty() {
            return self.to_goal(&DroneState::at_rest(pos), goal);
        }
        let nx = b.axes[0].cuts.len();
        if nx < 2 || b.axes[1].cuts.len() < 2 {
            return self.to_goal(&DroneState::at_rest(pos), goal);
        }
        let (ix, fx) = b.axes[0].cell(pos[0] - goal[0]);
        let (iy, fy) = b.axes[1].cell(pos[1] - goal[1]);
        let r = &b.uf_rest[iy * nx + ix..];
        let (v00, v10, v01, v11) = (r[0], r[1], r[nx], r[nx + 1]);
        let (a, c) = (v00 + fx * (v10 - v00), v01 + fx * (v11 - v01));
        shave(a + fy * (c - a))
    }

    fn ride(&self, dt: f64) -> f64 {
        self.set.ride_edge_cost(dt)
    }

    fn flight_lower_bound(
        &self,
        rest_offset: Option<Vec2>,
        axis_dist: f64,
        dt: f64,
        eta_std: Option<f64>,
    ) -> f64 {
        let p = self.set.params();
        let (b, k) = (self.bounds, self.bounds.horizon);
        if self.expected() {
            // The flight's path is at least the larger axis offset and it lasts at least dt;
            // the miss term is not negative.
            return shave(self.set.reachable_cost_floor(axis_dist, dt));
        }
        // At rest the layer values are exact bilinear interpolations of the rest slice;
        // otherwise the ring bounds hold for any velocity.
        let cell = rest_offset.and_then(|rel| b.rest_cell(rel));
        let values = self.set.cf_by_vertex();
        let j = if cell.is_none() { b.ring(axis_dist) } else { 0 };
        if self.reference() {
            let h = (dt / p.timestep).round().max(0.0) as usize;
            let extra = self.set.model().step_time_cost() * h.saturating_sub(k) as f64;
            let layer = match &cell {
                Some(c) => b.rest_at(values, h.min(k), c),
                None => b.at(h, j),
            };
            return shave(layer + extra);
        }
        let fill = |lo: usize, out: &mut [f64]| match &cell {
            Some(c) => {
                b.rest_fill(values, c, lo, out);
                b.rest_at(values, k, c)
            }
            None => {
                for (h, o) in (lo..).zip(out.iter_mut()) {
                    *o = b.at(h, j);
                }
                b.at(k, j)
            }
        };
        self.corrected_bound(fill, axis_dist, dt, eta_std)
    }

    #[inline]
    fn flight_lower_bound_any(&self, axis_dist: f64) -> f64 {
        let b = self.bounds;
        if axis_dist >= 0.0 && b.ring_scale > 0.0 {
            let i = fast_index(axis_dist * b.ring_scale);
            if i < b.any_floor.len() {
                return b.any_floor[i];
            }
        }
        self.any_exact(axis_dist)
    }

    fn rejected(&self, from: &DroneState, to: Vec2, dt: f64, eta: &EtaForecast) -> bool {
        self.beta_test && self.set.cf_edge_rejected(from, to, dt, eta)
    }

    fn flight_bound_steps(&self) -> &[(f64, f64)] {
        &self.bounds.steps
    }
}

impl HhpWeights<'_> {
    /// `flight_lower_bound_any` without the table (which is built from it).
    fn any_exact(&self, axis_dist: f64) -> f64 {
        let j = self.bounds.ring(axis_dist);
        if self.reference() {
            // h = round(dt / step) and a feasible edge has dt > ratio d / the per-axis speed.
            let (p, b) = (self.set.params(), self.bounds);
            let t_min = p.valid_flight_edge_dist_ratio * axis_dist / p.speed_limit;
            let h_min = ((t_min / p.timestep).round() as usize).min(b.horizon);
            return shave(
                (h_min..=b.horizon)
                    .map(|h| b.at(h, j))
                    .fold(f64::INFINITY, f64::min),
            );
        }
        // any_min already folds in the failure penalty of bin 0 off target; on target bin 0
        // is free. The min with ring 0 keeps the bound non-decreasing in the distance, which
        // the search relies on (a car's bound at its box covers all its waypoints).
        if axis_dist <= self.bounds.board_radius {
            return shave(0.0).min(self.bounds.any_min[0]);
        }
        if self.expected() {
            // A flight over at least the ring's offset that the search prices passes the
            // feasibility filter, so it lasts longer than ratio x the rest-to-rest minimum
            // time of the ring (the filter is monotone in the offset).
            let p = self.set.params();
            let ring = self.bounds.rings[j];
            let t = p.valid_flight_edge_dist_ratio
                * min_axis_time(ring, p.speed_limit, p.accel_limit)
                * (1.0 - 1e-9);
            return shave(self.set.reachable_cost_floor(ring, t));
        }
        self.bounds.any_min[j]
    }
}

#[cfg(test)]
pub(crate) mod tests;
