//! Implicit A* over densely numbered nodes: successors come from a callback at expansion time.
//!
//! Graphs.jl-style semantics (hhp-reference.md section 7.6): a min-heap on f = g + h, closed nodes
//! are never reopened, and the search stops when a goal node is popped. The heap uses lazy
//! deletion (a node is pushed again when its g improves and stale entries are skipped), which pops
//! nodes in the same order as decrease-key. Costs are `f64` wrapped in the totally ordered
//! [`Cost`]. The open list keeps only its lowest buckets of f in a binary heap (entries beyond
//! wait unordered, most until the search ends) and pops exactly as one heap would. The scratch
//! arrays are kept between searches, so replanning allocates little.
//!
//! Lazy edge evaluation: a successor may be given with only a lower bound on its cost
//! ([`Successors::push_lazy`]); it enters the heap keyed by that bound and is priced
//! ([`ImplicitGraph::price`]) only when it reaches the top. With valid bounds the goal is popped
//! with the same cost as when every edge is priced up front, while most expensive edges (value
//! function lookups) are never computed.
//!
//! ```
//! use dreamr_planner::global::astar::{AStar, ImplicitGraph, Successors};
//! // A 1-D line 0..10 with unit steps, plus a costly shortcut 0 -> 9.
//! struct Line;
//! impl ImplicitGraph for Line {
//!     fn successors(&mut self, v: usize, _parent: usize, _g: &[f64], out: &mut Successors) {
//!         if v < 9 { out.push(v + 1, 1.0); }
//!         // The shortcut is only bounded (>= 5) and priced if the search gets to it.
//!         if v == 0 { out.push_lazy(9, 5.0); }
//!     }
//!     fn price(&mut self, v: usize, w: usize) -> Option<f64> {
//!         (v == 0 && w == 9).then_some(20.0)
//!     }
//!     fn heuristic(&self, v: usize) -> f64 { (9 - v) as f64 }
//!     fn is_goal(&self, v: usize) -> bool { v == 9 }
//! }
//! let mut astar = AStar::default();
//! let found = astar.search(10, 0, &mut Line).unwrap();
//! assert_eq!(found.cost, 9.0);
//! assert_eq!(astar.path(found.goal), (0..10).collect::<Vec<_>>());
//! ```

use std::cmp::{Ordering, Reverse};
use std::collections::BinaryHeap;

/// A cost with a total order (`f64::total_cmp`), so it can key a heap.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cost(pub f64);

impl Eq for Cost {}

impl PartialOrd for Cost {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Cost {
    fn cmp(&self, other: &Self) -> Ordering {
        self.0.total_cmp(&other.0)
    }
}

/// The successors of one expanded node.
#[derive(Debug, Default, Clone)]
pub struct Successors {
    exact: Vec<(usize, f64)>,
    lazy: Vec<(usize, f64)>,
    /// (node, lower bound, its heuristic or NaN: ask the graph).
    coarse: Vec<(usize, f64, f64)>,
    /// (f lower bound, token) of groups not enumerated yet.
    groups: Vec<(f64, u32)>,
}

impl Successors {
    /// An edge to `w` of cost `cost`.
    pub fn push(&mut self, w: usize, cost: f64) {
        self.exact.push((w, cost));
    }

    /// An edge to `w` whose cost is at least `lower_bound` and is only computed (by
    /// [`ImplicitGraph::price`]) if the search reaches it: lazy edge evaluation, which prices
    /// only the edges whose optimistic f comes to the top of the heap.
    pub fn push_lazy(&mut self, w: usize, lower_bound: f64) {
        self.lazy.push((w, lower_bound));
    }

    /// Like [`Successors::push_lazy`] with a cheaper, looser bound: when the edge reaches the
    /// top of the heap, [`ImplicitGraph::refine`] gives the tighter bound it is pushed again
    /// with, and only when that reaches the top is the edge priced (two-level lazy evaluation:
    /// most edges never need even the tighter bound).
    pub fn push_coarse(&mut self, w: usize, lower_bound: f64) {
        self.coarse.push((w, lower_bound, f64::NAN));
    }

    /// [`Successors::push_coarse`] with `heuristic`, which must be what
    /// [`ImplicitGraph::heuristic`] gives for `w`, from a caller that has it at hand (one
    /// memory read less per edge for the search).
    pub fn push_coarse_with(&mut self, w: usize, lower_bound: f64, heuristic: f64) {
        self.coarse.push((w, lower_bound, heuristic));
    }

    /// A group of successors not enumerated yet, every one of whose entries will have an f
    /// of at least `f_lower_bound`: the search asks for them
    /// ([`ImplicitGraph::expand_group`], with `token`) only if its frontier gets that far,
    /// which it never does for most groups (the goal comes first). The graph must give then
    /// what it would have given now, less edges that can no longer improve anything (their
    /// head closed or already reached as cheaply, or their f no less than the goal's g).
    pub fn push_group(&mut self, f_lower_bound: f64, token: u32) {
        self.groups.push((f_lower_bound, token));
    }

    /// The groups given so far (tests).
    #[cfg(test)]
    pub(crate) fn groups(&self) -> &[(f64, u32)] {
        &self.groups
    }

    /// The coarse edges given so far (tests).
    #[cfg(test)]
    pub(crate) fn coarse(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        self.coarse.iter().map(|&(w, lb, _)| (w, lb))
    }

    fn clear(&mut self) {
        self.exact.clear();
        self.lazy.clear();
        self.coarse.clear();
        self.groups.clear();
    }
}

/// A graph given implicitly by its successor function.
pub trait ImplicitGraph {
    /// Add the successors of `v` (reached from `parent`; the source is its own parent) to `out`.
    /// `g` holds the current best costs of all nodes, so an implementation may skip edges that
    /// cannot improve them.
    fn successors(&mut self, v: usize, parent: usize, g: &[f64], out: &mut Successors);
    /// The cost of a lazy edge `v -> w` (`None`: the edge does not exist after all).
    fn price(&mut self, _v: usize, _w: usize) -> Option<f64> {
        None
    }
    /// The successors of `v` in group `token` ([`Successors::push_group`]), with the current
    /// best costs `g`. The default has none.
    fn expand_group(&mut self, _v: usize, _token: u32, _g: &[f64], _out: &mut Successors) {}
    /// A tighter lower bound on the cost of a coarse edge `v -> w` whose bound was `coarse`
    /// (`None`: the edge cannot help after all). The default keeps the coarse bound.
    fn refine(&mut self, _v: usize, _w: usize, coarse: f64) -> Option<f64> {
        Some(coarse)
    }
    /// An estimate of the cost from `v` to a goal.
    fn heuristic(&self, v: usize) -> f64;
    /// Whether `v` is a goal (the search stops when one is popped).
    fn is_goal(&self, v: usize) -> bool;
    /// About what a path to a goal costs (e.g. a known path's cost), to spread the open list's
    /// buckets; any value, or none (the default), gives the same search, only slower or faster.
    fn cost_scale(&self) -> Option<f64> {
        None
    }
}

/// What a successful search found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Found {
    /// The goal node popped.
    pub goal: usize,
    /// Its cost from the source.
    pub cost: f64,
    /// Number of nodes expanded.
    pub expansions: usize,
    /// Heap pushes, coarse bounds refined and lazy edges priced (where the work went).
    pub counts: Counts,
}

/// Work counters of one search.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Counts {
    /// Entries pushed on the heap.
    pub pushes: usize,
    /// Coarse edges given their tighter bound.
    pub refined: usize,
    /// Lazy edges priced.
    pub priced: usize,
    /// Successor groups enumerated.
    #[serde(default)]
    pub groups: usize,
}

/// Reusable A* scratch space.
#[derive(Debug, Default, Clone)]
pub struct AStar {
    g: Vec<f64>,
    parent: Vec<u32>,
    closed: Vec<bool>,
    open: Open,
    succ: Successors,
    counts: Counts,
}

/// An open-list entry: (f, node, the parent of a lazy edge or `NONE`), totally ordered.
type Entry = Reverse<(Cost, u32, u32)>;

/// Most buckets of the open list (a small search gets fewer: one per four nodes, at least
/// 64, so that clearing them costs next to nothing).
const BINS: usize = 2048;

/// Entries per chunk of a bucket (a chunk is two cache lines).
const CHUNK: usize = 7;

/// A piece of a bucket's list of entries.
#[derive(Debug, Clone, Copy)]
struct Chunk {
    entries: [Entry; CHUNK],
    len: u32,
    next: u32,
}

/// The open list: it pops entries in exactly the order one binary heap of them would (the
/// keys are totally ordered, so the order is the keys' alone), but only the entries of the
/// lowest buckets of f are in a heap. The others wait unordered in their bucket until the
/// search gets there, which most never do: the goal is popped first. Buckets are a monotone
/// function of f, so every entry waiting in a bucket comes after every entry in the heap.
/// A bucket is a list of chunks in one arena, so buckets cost no allocation of their own.
#[derive(Debug, Default, Clone)]
struct Open {
    /// Every entry of the buckets up to `cur` (and any pushed below `cur` since).
    heap: BinaryHeap<Entry>,
    /// First and last chunk of bucket `b > cur` (`NONE`: empty).
    first: Vec<u32>,
    last: Vec<u32>,
    chunks: Vec<Chunk>,
    cur: usize,
    /// One past the highest bucket holding entries.
    used: usize,
    /// Buckets per unit of f (0: one bucket, a plain heap), and the last bucket's number.
    scale: f64,
    last_bin: f64,
}

impl Open {
    /// Empty, with buckets spread over f from 0 to twice `scale`.
    fn reset(&mut self, nodes: usize, scale: Option<f64>) {
        self.heap.clear();
        self.chunks.clear();
        // Room for a few entries per node without doublings on a fresh search (a reserve
        // of untouched memory costs next to nothing).
        self.chunks.reserve(nodes / 4);
        let bins = (nodes / 4).clamp(64, BINS);
        self.first.clear();
        self.first.resize(bins, NONE);
        self.last.clear();
        self.last.resize(bins, NONE);
        (self.cur, self.used) = (0, 0);
        self.last_bin = (bins - 1) as f64;
        let s = scale.map_or(0.0, |c| bins as f64 / (2.0 * c));
        self.scale = if s.is_finite() && s > 0.0 { s } else { 0.0 };
    }

    /// The bucket of `f`, non-decreasing in f's total order (which puts a NaN with the sign
    /// bit set, as x86 arithmetic makes them, below everything, and one without above).
    #[inline]
    fn bucket(&self, f: f64) -> usize {
        let x = f * self.scale;
        if (0.0..self.last_bin).contains(&x) {
            // Truncation through i64, which is cheaper than a saturating cast to usize.
            x as i64 as usize
        } else if x >= self.last_bin || (f.is_nan() && f.is_sign_positive()) {
            self.first.len() - 1
        } else {
            0
        }
    }

    #[inline]
    fn push(&mut self, f: f64, node: u32, from: u32) {
        let e = Reverse((Cost(f), node, from));
        let b = self.bucket(f);
        if b <= self.cur {
            self.heap.push(e);
            return;
        }
        // The bucket's last chunk, if it has room (a missing chunk is `NONE`, out of range).
        if let Some(c) = self.chunks.get_mut(self.last[b] as usize)
            && (c.len as usize) < CHUNK
        {
            c.entries[c.len as usize] = e;
            c.len += 1;
            return;
        }
        self.push_chunk(b, e);
    }

    /// Start a new chunk for bucket `b` with `e`.
    #[inline(never)]
    fn push_chunk(&mut self, b: usize, e: Entry) {
        let new = self.chunks.len() as u32;
        self.chunks.push(Chunk {
            entries: [e; CHUNK],
            len: 1,
            next: NONE,
        });
        match self.last[b] {
            NONE => self.first[b] = new,
            last => self.chunks[last as usize].next = new,
        }
        self.last[b] = new;
        self.used = self.used.max(b + 1);
    }

    /// The least entry that is not stale (see `stale`). Entries of closed nodes may also be
    /// dropped unseen when their bucket comes up (a node never reopens, so the caller would
    /// skip them anyway); most stale entries go that way, without a heap operation.
    #[inline]
    fn pop(&mut self, closed: &[bool]) -> Option<(f64, u32, u32)> {
        loop {
            if let Some(e) = self.heap.pop() {
                if stale(&e, closed) {
                    continue;
                }
                let Reverse((Cost(f), node, from)) = e;
                return Some((f, node, from));
            }
            let next = (self.cur + 1..self.used).find(|&b| self.first[b] != NONE)?;
            self.cur = next;
            // The bucket's open entries become the heap, heapified at once.
            let mut all = std::mem::take(&mut self.heap).into_vec();
            let mut c = self.first[next];
            while c != NONE {
                let chunk = &self.chunks[c as usize];
                let entries = &chunk.entries[..chunk.len as usize];
                all.extend(entries.iter().filter(|e| !stale(e, closed)));
                c = chunk.next;
            }
            (self.first[next], self.last[next]) = (NONE, NONE);
            self.heap = BinaryHeap::from(all);
        }
    }
}

const NONE: u32 = u32::MAX;
/// Marks the parent of a coarse heap entry (node ids are below 2^30).
const COARSE: u32 = 1 << 31;
/// Marks the parent of a group entry, whose node field is the group's token.
const GROUP: u32 = 1 << 30;
const TAGS: u32 = COARSE | GROUP;

/// Whether an entry can be skipped: a node's entry once the node is closed (never a group's).
#[inline]
fn stale(e: &Entry, closed: &[bool]) -> bool {
    let (node, from) = (e.0.1, e.0.2);
    from & TAGS != GROUP && closed[node as usize]
}

impl AStar {
    /// Search from `source` over nodes `0..n`; `None` when no goal is reachable.
    pub fn search<G: ImplicitGraph + ?Sized>(
        &mut self,
        n: usize,
        source: usize,
        graph: &mut G,
    ) -> Option<Found> {
        // Node ids must leave the top two bits free for the entry marks.
        debug_assert!(n < GROUP as usize, "at most 2^30 - 1 nodes");
        self.reset(n, graph.cost_scale());
        self.g[source] = 0.0;
        self.parent[source] = source as u32;
        self.open.push(graph.heuristic(source), source as u32, NONE);
        let mut expansions = 0;
        while let Some((f, v, from)) = self.open.pop(&self.closed) {
            let v = v as usize;
            if from != NONE {
                match from & TAGS {
                    COARSE => self.refine_lazy((from & !COARSE) as usize, v, f, graph),
                    GROUP => {
                        let p = (from & !GROUP) as usize;
                        self.counts.groups += 1;
                        self.succ.clear();
                        graph.expand_group(p, v as u32, &self.g, &mut self.succ);
                        self.take_successors(p, graph);
                    }
                    _ => self.relax_lazy(from as usize, v, f, graph),
                }
                continue;
            }
            self.closed[v] = true;
            if graph.is_goal(v) {
                return Some(Found {
                    goal: v,
                    cost: self.g[v],
                    expansions,
                    counts: self.counts,
                });
            }
            expansions += 1;
            self.succ.clear();
            graph.successors(v, self.parent[v] as usize, &self.g, &mut self.succ);
            self.take_successors(v, graph);
        }
        None
    }

    /// Enter the successors of `v` in `self.succ` into the open list.
    fn take_successors<G: ImplicitGraph + ?Sized>(&mut self, v: usize, graph: &G) {
        let gv = self.g[v];
        for i in 0..self.succ.exact.len() {
            let (w, c) = self.succ.exact[i];
            self.relax(v, w, gv + c, graph);
        }
        for &(w, lb) in &self.succ.lazy {
            if !self.closed[w] && gv + lb < self.g[w] {
                let f = gv + lb + graph.heuristic(w);
                self.open.push(f, w as u32, v as u32);
                self.counts.pushes += 1;
            }
        }
        for &(w, lb, h) in &self.succ.coarse {
            if !self.closed[w] && gv + lb < self.g[w] {
                let h = if h.is_nan() { graph.heuristic(w) } else { h };
                self.open.push(gv + lb + h, w as u32, v as u32 | COARSE);
                self.counts.pushes += 1;
            }
        }
        for &(f, token) in &self.succ.groups {
            // Strictly below every entry the group will give, so it comes out first even
            // against an entry of the same f and a lower node id.
            // (An infinite bound never comes up; a NaN one is no bound at all.)
            let key = match f {
                f if f.is_finite() => f - (1e-9 * f.abs() + 1e-9),
                f64::INFINITY => continue,
                _ => f64::NEG_INFINITY,
            };
            if token < GROUP {
                self.open.push(key, token, v as u32 | GROUP);
                self.counts.pushes += 1;
            }
        }
    }

    fn relax<G: ImplicitGraph + ?Sized>(&mut self, v: usize, w: usize, cand: f64, graph: &G) {
        if !self.closed[w] && cand < self.g[w] {
            self.g[w] = cand;
            self.parent[w] = v as u32;
            self.open.push(cand + graph.heuristic(w), w as u32, NONE);
            self.counts.pushes += 1;
        }
    }

    /// A lazy edge reached the top of the heap: price it and relax its head.
    fn relax_lazy<G: ImplicitGraph + ?Sized>(&mut self, v: usize, w: usize, f: f64, graph: &mut G) {
        // Its optimistic f no longer beats what w already has: no need to price it.
        if f - graph.heuristic(w) >= self.g[w] {
            return;
        }
        self.counts.priced += 1;
        if let Some(c) = graph.price(v, w) {
            let cand = self.g[v] + c;
            self.relax(v, w, cand, graph);
        }
    }

    /// A coarse edge reached the top of the heap: push it again with its tighter bound.
    fn refine_lazy<G: ImplicitGraph + ?Sized>(
        &mut self,
        v: usize,
        w: usize,
        f: f64,
        graph: &mut G,
    ) {
        let gv = self.g[v];
        let coarse = f - graph.heuristic(w) - gv;
        if gv + coarse >= self.g[w] {
            return;
        }
        self.counts.refined += 1;
        if let Some(lb) = graph.refine(v, w, coarse)
            && gv + lb < self.g[w]
        {
            let f = gv + lb + graph.heuristic(w);
            self.open.push(f, w as u32, v as u32);
            self.counts.pushes += 1;
        }
    }

    fn reset(&mut self, n: usize, scale: Option<f64>) {
        self.g.clear();
        self.g.resize(n, f64::INFINITY);
        self.parent.clear();
        self.parent.resize(n, u32::MAX);
        self.closed.clear();
        self.closed.resize(n, false);
        self.open.reset(n, scale);
        self.counts = Counts::default();
    }

    /// The cost of the best path found so far to `v` (infinite if never reached).
    pub fn g(&self, v: usize) -> f64 {
        self.g.get(v).copied().unwrap_or(f64::INFINITY)
    }

    /// The node sequence from the source to `v` (empty if `v` was never reached).
    pub fn path(&self, v: usize) -> Vec<usize> {
        let mut out = Vec::new();
        if self.parent.get(v).is_none_or(|&p| p == u32::MAX) {
            return out;
        }
        let mut cur = v;
        loop {
            out.push(cur);
            let p = self.parent[cur] as usize;
            if p == cur {
                break;
            }
            cur = p;
        }
        out.reverse();
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A random dense digraph; A* with a zero heuristic must match a Dijkstra by relaxation.
    struct Dense {
        w: Vec<Vec<f64>>,
    }

    impl ImplicitGraph for Dense {
        fn successors(&mut self, v: usize, _p: usize, _g: &[f64], out: &mut Successors) {
            for (i, &c) in self.w[v].iter().enumerate().filter(|(_, c)| c.is_finite()) {
                // Exact, lazy with a loose bound, or coarse (an even looser one, refined).
                match (i + v) % 3 {
                    0 => out.push(i, c),
                    1 => out.push_lazy(i, 0.5 * c),
                    _ => out.push_coarse(i, 0.25 * c),
                }
            }
        }
        fn price(&mut self, v: usize, w: usize) -> Option<f64> {
            Some(self.w[v][w])
        }
        fn refine(&mut self, v: usize, w: usize, coarse: f64) -> Option<f64> {
            assert!(coarse <= 0.25 * self.w[v][w] + 1e-9);
            Some(0.5 * self.w[v][w])
        }
        fn heuristic(&self, _v: usize) -> f64 {
            0.0
        }
        fn is_goal(&self, v: usize) -> bool {
            v == self.w.len() - 1
        }
    }

    proptest::proptest! {
        /// The open list pops in the order of one binary heap over the same entries, less
        /// those of closed nodes, for any bucket scale and any keys (ties, negative, infinite,
        /// NaN of either sign), nodes closing as the pops go.
        #[test]
        fn open_list_pops_as_one_heap(seed in 0u64..400) {
            use rand::{Rng, SeedableRng};
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let scale = [None, Some(0.0), Some(f64::NAN), Some(1.0), Some(37.5), Some(1e6)][rng.random_range(0..6)];
            let mut open = Open::default();
            open.reset(64, scale);
            let mut heap = BinaryHeap::new();
            let mut closed = [false; 20];
            let keys = [-1.0, 0.0, -0.0, f64::INFINITY, f64::NAN, -f64::NAN, 1e300];
            let mut last = 0.0;
            let want_pop = |heap: &mut BinaryHeap<Entry>, closed: &[bool]| loop {
                let e = heap.pop();
                if let Some(Reverse((_, a, _))) = e && closed[a as usize] {
                    continue;
                }
                break e.map(|Reverse((Cost(f), a, b))| (f.to_bits(), a, b));
            };
            for _ in 0..rng.random_range(0..600) {
                if rng.random_bool(0.35) {
                    let got = open.pop(&closed);
                    let want = want_pop(&mut heap, &closed);
                    proptest::prop_assert_eq!(got.map(|e| (e.0.to_bits(), e.1, e.2)), want);
                    if let Some(e) = got {
                        last = e.0;
                        if rng.random_bool(0.2) {
                            closed[e.1 as usize] = true;
                        }
                    }
                    continue;
                }
                let f = match rng.random_range(0..10) {
                    0 => keys[rng.random_range(0..keys.len())],
                    1 => last,
                    // Mostly near the last key popped, as A* pushes.
                    _ => last + rng.random_range(-5.0..80.0),
                };
                let (a, b) = (rng.random_range(0..20u32), rng.random_range(0..3u32));
                open.push(f, a, b);
                heap.push(Reverse((Cost(f), a, b)));
            }
            loop {
                let want = want_pop(&mut heap, &closed);
                let got = open.pop(&closed).map(|e| (e.0.to_bits(), e.1, e.2));
                proptest::prop_assert_eq!(got, want);
                if want.is_none() {
                    break;
                }
            }
        }

        #[test]
        fn matches_bellman_ford(seed in 0u64..500) {
            use rand::{Rng, SeedableRng};
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let n = rng.random_range(2..12);
            let w: Vec<Vec<f64>> = (0..n)
                .map(|_| (0..n).map(|_| if rng.random::<f64>() < 0.3 { rng.random_range(0.0..10.0) } else { f64::INFINITY }).collect())
                .collect();
            let mut d = vec![f64::INFINITY; n];
            d[0] = 0.0;
            for _ in 0..n {
                for a in 0..n {
                    for b in 0..n {
                        d[b] = d[b].min(d[a] + w[a][b]);
                    }
                }
            }
            let mut astar = AStar::default();
            let found = astar.search(n, 0, &mut Dense { w: w.clone() });
            match found {
                None => proptest::prop_assert!(d[n - 1].is_infinite()),
                Some(f) => {
                    proptest::prop_assert!((f.cost - d[n - 1]).abs() < 1e-9);
                    let p = astar.path(f.goal);
                    let sum: f64 = p.windows(2).map(|e| w[e[0]][e[1]]).sum();
                    proptest::prop_assert!((sum - f.cost).abs() < 1e-9);
                }
            }
        }
    }
}
