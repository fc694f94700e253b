//! A spatial index over the remaining waypoints of active cars, so that the successor function
//! visits only the waypoints near enough and late enough to be flight candidates, instead of
//! every car and waypoint at every expansion.
//!
//! Two halves:
//! * [`WaypointCells`], kept by the [`Graph`](super::Graph): square cells of the plane, each
//!   listing the waypoints in it that are still to be visited (a car's range `remaining..end`
//!   while it is active). The lists change with the epoch's updates only where a car appears,
//!   passes a waypoint, finishes or comes back; ETAs are read from the graph, not stored here.
//! * [`CellView`], built by the planner at each search from those lists: each cell's waypoints
//!   packed side by side with what the candidate test reads (ETA, position, heuristic, car),
//!   latest ETA first, and per cell the box of its waypoints and their least heuristic. A query
//!   walks rings of cells outwards from the expanded vertex and stops at the first ring that no
//!   candidate can be in; in a cell it stops at the first waypoint too early to be reached.
//!
//! Nothing is approximated: a cell, a ring or the rest of a cell is skipped only when a bound
//! shows that no waypoint in it passes the successor function's own test, which is applied to
//! every waypoint that is visited (see `Space::flight_edges` in `search.rs`).

use super::weights::{greater, lesser};
use crate::feed::Vec2;

const NONE: u32 = u32::MAX;

/// Cell side (metres) of a new graph's index. Only speed depends on it, never a plan: about
/// the distance a flight covers for the cost of a typical connection on the paper's grid
/// (250, 750 and 1000 m cost 5 to 13% more at |V| = 30,000 than 500). A search merges cells
/// where waypoints are sparse (see `CellView::build`).
pub const DEFAULT_CELL_SIDE: f64 = 500.0;

/// Most cells the window of cell ids covers. Beyond it the window stays as it is and points
/// outside are filed in its border cells (a wild coordinate is slow, never wrong).
const MAX_WINDOW_CELLS: usize = 1 << 20;

/// Positions are clamped to +-10^15 m before finding their cell. With cells of a metre or
/// more, `x / side` is then below 2^50, so its rounding moves a point by less than an eighth
/// of a cell (see [`CellView::ring_gap`]).
const POS_LIMIT: f64 = 1e15;

/// Smallest cell side (metres).
const MIN_SIDE: f64 = 1.0;

/// The cell coordinate of `x` with cells of `side`: floor(x / side), NaN in cell 0.
fn cell_coord(x: f64, side: f64) -> i64 {
    // The comparisons are false for NaN, which stays NaN and casts to 0.
    let q = greater(lesser(x, POS_LIMIT), -POS_LIMIT) / side;
    // |q| < 2^53, so the truncation is exact and one step down makes it the floor
    // (`f64::floor` is a library call without SSE4.1).
    let t = q as i64;
    t - i64::from((t as f64) > q)
}

/// The cells of the remaining waypoints (graph side, updated with every epoch).
///
/// A cell, once made, keeps its id; a dense window of ids over the cell coordinates seen so
/// far finds it, and grows (ids only, no waypoint moves) when a point falls outside.
#[derive(Debug, Clone)]
pub struct WaypointCells {
    side: f64,
    /// Cell coordinates of the window's first cell, and its columns and rows.
    origin: [i64; 2],
    dims: [usize; 2],
    /// The cell id at each window position (`NONE`: no cell yet).
    ids: Vec<u32>,
    /// Set once the window reached its largest size: points outside go to its border.
    pinned: bool,
    /// Per cell: its coordinates, its first member and how many it has. A cell's members
    /// are a list linked through the vertices (`next`, `prev`): filing and taking out are
    /// a few stores, and a cell costs no allocation of its own.
    coords: Vec<[i64; 2]>,
    head: Vec<u32>,
    count: Vec<u32>,
    /// Per vertex: its cell (`NONE` when not filed) and its neighbours in the cell's list.
    cell_of: Vec<u32>,
    next: Vec<u32>,
    prev: Vec<u32>,
    len: usize,
}

impl WaypointCells {
    /// An empty index with cells of `side` metres (at least a metre).
    pub fn new(side: f64) -> Self {
        Self {
            side: if side.is_finite() && side > MIN_SIDE {
                side
            } else {
                MIN_SIDE
            },
            origin: [0, 0],
            dims: [0, 0],
            ids: Vec::new(),
            pinned: false,
            coords: Vec::new(),
            head: Vec::new(),
            count: Vec::new(),
            cell_of: Vec::new(),
            next: Vec::new(),
            prev: Vec::new(),
            len: 0,
        }
    }

    /// Number of waypoints filed.
    pub(crate) fn len(&self) -> usize {
        self.len
    }

    /// Whether vertex `v` is filed.
    pub fn contains(&self, v: u32) -> bool {
        self.cell_of.get(v as usize).is_some_and(|&c| c != NONE)
    }

    /// The cell coordinates of a point, clamped to the window once it is pinned. Clamping
    /// moves two points' cells closer, never apart, so cells `r` apart still hold points at
    /// least `r - 1` cells apart (see [`CellView::ring_gap`]).
    fn coords_of(&self, p: Vec2) -> [i64; 2] {
        let c = [cell_coord(p[0], self.side), cell_coord(p[1], self.side)];
        if !self.pinned {
            return c;
        }
        let last = |i: usize| self.origin[i] + self.dims[i] as i64 - 1;
        [
            c[0].clamp(self.origin[0], last(0)),
            c[1].clamp(self.origin[1], last(1)),
        ]
    }

    fn window_index(&self, c: [i64; 2]) -> Option<usize> {
        let (x, y) = (c[0] - self.origin[0], c[1] - self.origin[1]);
        let (w, h) = (self.dims[0] as i64, self.dims[1] as i64);
        ((0..w).contains(&x) && (0..h).contains(&y)).then(|| (y * w + x) as usize)
    }

    /// File waypoint vertex `v` at `pos[v]`.
    pub(crate) fn insert(&mut self, v: u32, pos: &[Vec2]) {
        debug_assert!(!self.contains(v));
        if self.cell_of.len() < pos.len() {
            self.cell_of.resize(pos.len(), NONE);
            self.next.resize(pos.len(), NONE);
            self.prev.resize(pos.len(), NONE);
        }
        let mut c = self.coords_of(pos[v as usize]);
        if self.window_index(c).is_none() {
            self.grow(c);
            c = self.coords_of(pos[v as usize]);
        }
        let at = self.window_index(c).unwrap_or(0);
        let mut cell = self.ids[at];
        if cell == NONE {
            cell = self.coords.len() as u32;
            self.ids[at] = cell;
            self.coords.push(c);
            self.head.push(NONE);
            self.count.push(0);
        }
        let (c, vi) = (cell as usize, v as usize);
        let first = self.head[c];
        if first != NONE {
            self.prev[first as usize] = v;
        }
        (self.next[vi], self.prev[vi], self.cell_of[vi]) = (first, NONE, cell);
        self.head[c] = v;
        self.count[c] += 1;
        self.len += 1;
    }

    /// Take vertex `v` out of the index (no effect if it is not filed).
    pub(crate) fn remove(&mut self, v: u32) {
        let Some(&cell) = self.cell_of.get(v as usize) else {
            return;
        };
        if cell == NONE {
            return;
        }
        let vi = v as usize;
        let (next, prev) = (self.next[vi], self.prev[vi]);
        match prev {
            NONE => self.head[cell as usize] = next,
            p => self.next[p as usize] = next,
        }
        if next != NONE {
            self.prev[next as usize] = prev;
        }
        (self.next[vi], self.prev[vi], self.cell_of[vi]) = (NONE, NONE, NONE);
        self.count[cell as usize] -= 1;
        self.len -= 1;
    }

    /// Widen the window of ids to cover cell coordinates `c`, with a quarter of the span to
    /// spare on each side (growing moves ids only, never a waypoint), or as far as
    /// `MAX_WINDOW_CELLS` allows, after which it is pinned.
    fn grow(&mut self, c: [i64; 2]) {
        let (mut lo, mut hi) = (c, c);
        if self.dims[0] > 0 {
            for i in 0..2 {
                lo[i] = lo[i].min(self.origin[i]);
                hi[i] = hi[i].max(self.origin[i] + self.dims[i] as i64 - 1);
            }
        }
        let span = |lo: [i64; 2], hi: [i64; 2]| [hi[0] - lo[0] + 1, hi[1] - lo[1] + 1];
        let area = |s: [i64; 2]| s[0].saturating_mul(s[1]);
        let s = span(lo, hi);
        let pad = [(s[0] / 4).clamp(2, 1 << 12), (s[1] / 4).clamp(2, 1 << 12)];
        let (plo, phi) = (
            [lo[0] - pad[0], lo[1] - pad[1]],
            [hi[0] + pad[0], hi[1] + pad[1]],
        );
        let (new_lo, new_hi) = if area(span(plo, phi)) <= MAX_WINDOW_CELLS as i64 {
            (plo, phi)
        } else if self.dims[0] == 0 {
            // A first point: a window around it (further points may be clamped).
            self.pinned = true;
            ([c[0] - 2, c[1] - 2], [c[0] + 2, c[1] + 2])
        } else {
            // Too wide to grow: keep the window, clamp from now on.
            self.pinned = true;
            return;
        };
        let dims = [
            (new_hi[0] - new_lo[0] + 1) as usize,
            (new_hi[1] - new_lo[1] + 1) as usize,
        ];
        let mut ids = vec![NONE; dims[0] * dims[1]];
        for (cell, &cc) in self.coords.iter().enumerate() {
            let (x, y) = ((cc[0] - new_lo[0]) as usize, (cc[1] - new_lo[1]) as usize);
            ids[y * dims[0] + x] = cell as u32;
        }
        (self.origin, self.dims, self.ids) = (new_lo, dims, ids);
    }

    /// The members of cell `c`.
    pub(crate) fn members_of(&self, c: usize) -> impl Iterator<Item = u32> + '_ {
        let mut v = self.head[c];
        std::iter::from_fn(move || {
            (v != NONE).then(|| {
                let here = v;
                v = self.next[v as usize];
                here
            })
        })
    }

    /// The filed vertices, cell by cell.
    #[cfg(test)]
    pub(crate) fn members(&self) -> impl Iterator<Item = u32> + '_ {
        (0..self.coords.len()).flat_map(|c| self.members_of(c))
    }
}

/// One waypoint as a query reads it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Item {
    pub t: f64,
    pub pos: Vec2,
    pub h: f64,
    pub v: u32,
    pub car: u32,
}

/// One cell as a query reads it: the box of its waypoints, their least heuristic, and its
/// range of `items`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Cell {
    pub lo: Vec2,
    pub hi: Vec2,
    pub hmin: f64,
    /// The latest ETA (-infinity when empty).
    pub tmax: f64,
    pub start: u32,
    pub end: u32,
    /// The first of its blocks in `CellView::block_hmin`.
    pub block: u32,
}

/// A square of `SUPER x SUPER` view cells as a query first sees it: the box of their
/// waypoints, their least heuristic and latest ETA.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Super {
    pub lo: Vec2,
    pub hi: Vec2,
    pub hmin: f64,
    pub tmax: f64,
}

/// View cells per side of a super cell.
pub(crate) const SUPER: usize = 2;

/// Waypoints per block of a cell: consecutive in ETA order, with their least heuristic, so
/// a query skips a block whose heuristic is too high as a whole (a cell's least heuristic
/// is often far below most of its waypoints').
pub(crate) const BLOCK: usize = 8;

/// The search's view of the index: every cell's waypoints packed, latest ETA first.
#[derive(Debug, Default)]
pub(crate) struct CellView {
    pub items: Vec<Item>,
    pub cells: Vec<Cell>,
    /// Columns and rows of view cells, each `merge x merge` cells of the index.
    pub dims: [usize; 2],
    /// Index cell coordinates of the view's first cell, divided by `merge`.
    origin: [i64; 2],
    merge: i64,
    side: f64,
    pinned_window: Option<([i64; 2], [i64; 2])>,
    /// The least heuristic over every cell.
    pub hmin: f64,
    /// The least heuristic of each block of `BLOCK` waypoints of each cell.
    pub block_hmin: Vec<f64>,
    /// Per item: the least heuristic of its cell's items up to it (latest ETA first).
    prefix_hmin: Vec<f64>,
    /// Per item: its ETA (the binary searches read only these).
    times: Vec<f64>,
    /// The super cells, row by row, and their columns and rows.
    pub supers: Vec<Super>,
    pub sdims: [usize; 2],
    /// Scratch: the next free item of each view cell.
    next: Vec<u32>,
    /// Scratch: the view cell of each index cell.
    view_of_cell: Vec<u32>,
    /// Waypoints put so far.
    placed: usize,
}

/// The graph's per-vertex arrays a view reads.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Arena<'a> {
    pub time: &'a [f64],
    pub pos: &'a [Vec2],
    pub car_of: &'a [u32],
}

/// A view holds at most this many cells, or one per `VIEW_ITEMS` waypoints if that is more:
/// where waypoints are sparse, index cells are merged `merge x merge` so a query does not walk
/// rings of empty cells.
const VIEW_CELLS: usize = 64;
const VIEW_ITEMS: usize = 32;

impl CellView {
    /// Pack the index's cells with the graph's current ETAs and heuristic `h`, each cell
    /// sorted latest ETA first.
    pub(crate) fn build(&mut self, index: &WaypointCells, arena: Arena<'_>, h: &[f64]) {
        if !self.begin(index) {
            return;
        }
        self.fill_by_cell(index, arena, h);
        self.finish(index, arena, h);
    }

    /// Start packing the index's cells: lay them out (see `lay_out`), to be filled by
    /// `put` (latest ETA first) and then `finish`. False (and an empty view) when no
    /// waypoint is filed.
    pub(crate) fn begin(&mut self, index: &WaypointCells) -> bool {
        self.items.clear();
        self.cells.clear();
        self.side = index.side;
        self.hmin = f64::INFINITY;
        self.placed = 0;
        self.pinned_window = index.pinned.then(|| {
            let last = |i: usize| index.origin[i] + index.dims[i] as i64 - 1;
            (index.origin, [last(0), last(1)])
        });
        if !self.lay_out(index) {
            self.supers.clear();
            self.sdims = [0, 0];
            return false;
        }
        let blank = Item {
            t: 0.0,
            pos: [0.0; 2],
            h: 0.0,
            v: 0,
            car: 0,
        };
        self.items.resize(index.len(), blank);
        true
    }

    /// Put waypoint `v` (ETA `t`, position `pos`, heuristic `h`) in its cell: the heuristic's
    /// pass calls this in its ETA order, latest first, so the cells need no sort.
    #[inline]
    pub(crate) fn put(
        &mut self,
        index: &WaypointCells,
        car_of: &[u32],
        v: u32,
        t: f64,
        pos: Vec2,
        h: f64,
    ) {
        let c = index.cell_of.get(v as usize).copied().unwrap_or(NONE);
        if c == NONE || self.placed >= self.items.len() {
            return;
        }
        let k = self.view_of_cell[c as usize] as usize;
        let cell = &mut self.cells[k];
        cell.lo = [lesser(cell.lo[0], pos[0]), lesser(cell.lo[1], pos[1])];
        cell.hi = [greater(cell.hi[0], pos[0]), greater(cell.hi[1], pos[1])];
        cell.hmin = lesser(cell.hmin, h);
        let at = self.next[k] as usize;
        if at < cell.end as usize {
            self.items[at] = Item {
                t,
                pos,
                h,
                v,
                car: car_of[v as usize],
            };
            self.next[k] += 1;
            self.placed += 1;
        }
    }

    /// Fill every cell from the index's lists and sort it (for a view built without the
    /// heuristic's order, or to mend one whose `put`s did not cover the index).
    fn fill_by_cell(&mut self, index: &WaypointCells, arena: Arena<'_>, h: &[f64]) {
        for (k, cell) in self.cells.iter_mut().enumerate() {
            self.next[k] = cell.start;
            (cell.lo, cell.hi, cell.hmin) =
                ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2], f64::INFINITY);
        }
        self.placed = 0;
        for c in 0..index.coords.len() {
            for v in index.members_of(c) {
                let (t, pos, hv) = (arena.time[v as usize], arena.pos[v as usize], h[v as usize]);
                self.put(index, arena.car_of, v, t, pos, hv);
            }
        }
        for cell in &self.cells {
            sort_latest_first(&mut self.items[cell.start as usize..cell.end as usize]);
        }
    }

    /// Finish packing: per cell its latest ETA, the least heuristic of each block and of
    /// every prefix, and the super cells. A view whose `put`s missed a filed waypoint (the
    /// heuristic's pass covers exactly the index's waypoints, so this would be a bug) is
    /// filled again cell by cell first.
    pub(crate) fn finish(&mut self, index: &WaypointCells, arena: Arena<'_>, h: &[f64]) {
        if self.placed != index.len() {
            debug_assert!(
                false,
                "the view missed {} waypoints",
                index.len() - self.placed
            );
            self.fill_by_cell(index, arena, h);
        }
        self.block_hmin.clear();
        self.block_hmin
            .reserve(self.items.len() / BLOCK + self.cells.len());
        self.prefix_hmin.clear();
        self.prefix_hmin.reserve(self.items.len());
        self.times.clear();
        self.times.extend(self.items.iter().map(|it| it.t));
        for cell in &mut self.cells {
            self.hmin = lesser(self.hmin, cell.hmin);
            cell.block = self.block_hmin.len() as u32;
            let items = &self.items[cell.start as usize..cell.end as usize];
            cell.tmax = items.first().map_or(f64::NEG_INFINITY, |it| it.t);
            self.block_hmin.extend(
                items
                    .chunks(BLOCK)
                    .map(|b| b.iter().fold(f64::INFINITY, |m, it| lesser(m, it.h))),
            );
            let mut m = f64::INFINITY;
            self.prefix_hmin.extend(items.iter().map(|it| {
                m = lesser(m, it.h);
                m
            }));
        }
        self.group_supers();
    }

    /// Aggregate the cells into super cells.
    fn group_supers(&mut self) {
        let [w, h] = self.dims;
        self.sdims = [w.div_ceil(SUPER), h.div_ceil(SUPER)];
        let empty = Super {
            lo: [f64::INFINITY; 2],
            hi: [f64::NEG_INFINITY; 2],
            hmin: f64::INFINITY,
            tmax: f64::NEG_INFINITY,
        };
        self.supers.clear();
        self.supers.resize(self.sdims[0] * self.sdims[1], empty);
        for (k, c) in self.cells.iter().enumerate() {
            if c.start == c.end {
                continue;
            }
            let s = &mut self.supers[(k / w / SUPER) * self.sdims[0] + k % w / SUPER];
            s.lo = [lesser(s.lo[0], c.lo[0]), lesser(s.lo[1], c.lo[1])];
            s.hi = [greater(s.hi[0], c.hi[0]), greater(s.hi[1], c.hi[1])];
            s.hmin = lesser(s.hmin, c.hmin);
            s.tmax = greater(s.tmax, c.tmax);
        }
    }

    /// The view cells of super cell `sk`, row by row.
    #[inline]
    pub(crate) fn cells_of_super(&self, sk: usize) -> impl Iterator<Item = usize> {
        let [w, h] = self.dims;
        let (sx, sy) = (sk % self.sdims[0] * SUPER, sk / self.sdims[0] * SUPER);
        (sy..(sy + SUPER).min(h))
            .flat_map(move |y| (sx..(sx + SUPER).min(w)).map(move |x| y * w + x))
    }

    /// Lay out the view's cells: merge index cells while there would be too many for the
    /// waypoints, find each index cell's view cell, and give each view cell its range of
    /// items (a counting sort by view cell). False when no waypoint is filed.
    fn lay_out(&mut self, index: &WaypointCells) -> bool {
        let (mut lo, mut hi) = ([i64::MAX; 2], [i64::MIN; 2]);
        for (c, &count) in index.coords.iter().zip(&index.count) {
            if count > 0 {
                lo = [lo[0].min(c[0]), lo[1].min(c[1])];
                hi = [hi[0].max(c[0]), hi[1].max(c[1])];
            }
        }
        if lo[0] > hi[0] {
            self.dims = [0, 0];
            return false;
        }
        // Merging 2^k x 2^k cells: a view coordinate is an arithmetic shift (a floor).
        let most = VIEW_CELLS.max(index.len() / VIEW_ITEMS) as i64;
        let side_of = |k: u32, i: usize| (hi[i] >> k) - (lo[i] >> k) + 1;
        let mut k = 0;
        while k < 62 && side_of(k, 0).saturating_mul(side_of(k, 1)) > most {
            k += 1;
        }
        self.merge = 1 << k;
        self.origin = [lo[0] >> k, lo[1] >> k];
        self.dims = [side_of(k, 0) as usize, side_of(k, 1) as usize];
        let n = self.dims[0] * self.dims[1];
        let ([ox, oy], width) = (self.origin, self.dims[0]);
        self.next.clear();
        self.next.resize(n + 1, 0);
        self.view_of_cell.clear();
        self.view_of_cell.reserve(index.coords.len());
        for (c, &count) in index.coords.iter().zip(&index.count) {
            // Every cell with waypoints is in the view; an empty one may not be.
            if count == 0 {
                self.view_of_cell.push(NONE);
                continue;
            }
            let at = ((c[1] >> k) - oy) as usize * width + ((c[0] >> k) - ox) as usize;
            self.view_of_cell.push(at as u32);
            self.next[at + 1] += count;
        }
        for k in 0..n {
            self.next[k + 1] += self.next[k];
        }
        let next = &self.next;
        self.cells.reserve(n);
        self.cells.extend((0..n).map(|k| Cell {
            lo: [f64::INFINITY; 2],
            hi: [f64::NEG_INFINITY; 2],
            hmin: f64::INFINITY,
            tmax: f64::NEG_INFINITY,
            start: next[k],
            end: next[k + 1],
            block: 0,
        }));
        true
    }

    /// The least heuristic of the waypoints of view cell `k` due more than `reach` after
    /// `now` (`None`: none), by the very test a query stops at.
    #[inline]
    pub(crate) fn least_h_after(&self, k: usize, now: f64, reach: f64) -> Option<f64> {
        let cell = &self.cells[k];
        let times = &self.times[cell.start as usize..cell.end as usize];
        let j = times.partition_point(|&t| t - now > reach);
        (j > 0).then(|| self.prefix_hmin[cell.start as usize + j - 1])
    }

    /// The view cell (column, row) of a point, clamped to the view (`None` when empty).
    /// Clamping only moves a point's cell towards the others, never away.
    pub(crate) fn cell_of(&self, p: Vec2) -> Option<[usize; 2]> {
        if self.dims[0] == 0 {
            return None;
        }
        let mut c = [cell_coord(p[0], self.side), cell_coord(p[1], self.side)];
        if let Some((lo, hi)) = self.pinned_window {
            c = [c[0].clamp(lo[0], hi[0]), c[1].clamp(lo[1], hi[1])];
        }
        let at = |i: usize| {
            let q = (c[i] >> self.merge.trailing_zeros()) - self.origin[i];
            q.clamp(0, self.dims[i] as i64 - 1) as usize
        };
        Some([at(0), at(1)])
    }

    /// A lower bound on the larger axis distance from a point to any waypoint in a super
    /// cell `r` rings from the point's: their view cell coordinates differ by at least
    /// `SUPER (r - 1) + 1` on some axis, their index cells by at least
    /// `merge SUPER (r - 1) + 1`, so the points by `merge SUPER (r - 1)` cells less a quarter
    /// of a cell for the rounding of `x / side` at both ends (each under an eighth of a cell).
    pub(crate) fn ring_gap(&self, r: usize) -> f64 {
        let cells = (self.merge as f64) * (SUPER as f64) * (r as f64 - 1.0) - 0.25;
        greater(cells, 0.0) * self.side
    }

    /// The super cell of view cell `c`.
    pub(crate) fn super_of(&self, c: [usize; 2]) -> [usize; 2] {
        [c[0] / SUPER, c[1] / SUPER]
    }

    /// Call `visit` on every super cell index exactly `r` rings from super cell `c`.
    #[inline]
    pub(crate) fn ring(&self, c: [usize; 2], r: usize, mut visit: impl FnMut(usize)) {
        let [w, h] = [self.sdims[0] as i64, self.sdims[1] as i64];
        let (cx, cy, r) = (c[0] as i64, c[1] as i64, r as i64);
        if r == 0 {
            return visit((cy * w + cx) as usize);
        }
        let (x0, x1) = ((cx - r).max(0), (cx + r).min(w - 1));
        for y in [cy - r, cy + r] {
            if (0..h).contains(&y) {
                for x in x0..=x1 {
                    visit((y * w + x) as usize);
                }
            }
        }
        for y in (cy - r + 1).max(0)..=(cy + r - 1).min(h - 1) {
            for x in [cx - r, cx + r] {
                if (0..w).contains(&x) {
                    visit((y * w + x) as usize);
                }
            }
        }
    }

    /// The number of rings around super cell `c` that still meet the view.
    pub(crate) fn rings(&self, c: [usize; 2]) -> usize {
        let [w, h] = self.sdims;
        c[0].max(w - 1 - c[0]).max(c[1]).max(h - 1 - c[1]) + 1
    }
}

/// Sort by ETA, latest first (insertion sort: a cell holds a few dozen waypoints).
fn sort_latest_first(items: &mut [Item]) {
    if items.len() > 48 {
        items.sort_unstable_by(|a, b| b.t.total_cmp(&a.t));
        return;
    }
    for i in 1..items.len() {
        let x = items[i];
        let mut j = i;
        while j > 0 && items[j - 1].t < x.t {
            items[j] = items[j - 1];
            j -= 1;
        }
        items[j] = x;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(cells: &WaypointCells) {
        for (c, &count) in cells.count.iter().enumerate() {
            let members: Vec<u32> = cells.members_of(c).collect();
            assert_eq!(members.len(), count as usize);
            assert!(
                members
                    .iter()
                    .all(|&v| cells.cell_of[v as usize] as usize == c)
            );
        }
        for (cell, &c) in cells.coords.iter().enumerate() {
            let at = cells.window_index(c).expect("a cell is in the window");
            assert_eq!(cells.ids[at] as usize, cell);
        }
    }

    #[test]
    fn files_and_removes_with_growth_and_wild_points() {
        let pos: Vec<Vec2> = vec![
            [0.0, 0.0],
            [10.0, 10.0],
            [-5000.0, 300.0],
            [1e7, -1e7],
            [f64::NAN, 3.0],
            [f64::INFINITY, 0.0],
            [260.0, 260.0],
            [-1e300, 1e300],
        ];
        let mut cells = WaypointCells::new(250.0);
        for v in 0..pos.len() as u32 {
            cells.insert(v, &pos);
            check(&cells);
        }
        assert_eq!(cells.len(), pos.len());
        assert!(cells.pinned, "the wild points pin the window");
        assert!(cells.ids.len() <= MAX_WINDOW_CELLS);
        let mut all: Vec<u32> = cells.members().collect();
        all.sort_unstable();
        assert_eq!(all, (0..pos.len() as u32).collect::<Vec<_>>());
        cells.remove(3);
        cells.remove(3);
        cells.remove(0);
        check(&cells);
        assert_eq!(cells.len(), pos.len() - 2);
        assert!(!cells.contains(3) && !cells.contains(0) && cells.contains(6));
    }
}
