//! The sampled transition table shared by the CF and UF solvers.
//!
//! For every vertex of the 4-D drone grid and every control, `mc_samples` next states are
//! sampled once, and their interpolation corners are merged into one sparse row of
//! (vertex, weight) pairs. The sampled transition of (s_c, a) does not depend on the horizon or
//! on alpha, so one table serves all 100 CF layers, all the lock-stepped CF solves and every
//! UF sweep (the reference re-samples for each solve; the distribution is the same).
//!
//! The noise samples of one vertex are shared by all its controls (common random numbers), so
//! comparing two actions is not blurred by independent noise. Each vertex draws from its own
//! ChaCha8 stream (seed, vertex), so the table is the same whatever the thread count.

use crate::dynamics::{DroneModel, DroneState};
use crate::feed::Vec2;
use crate::grid::Grid;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// Sparse next-state rows per (vertex, control), plus their mean energy and failure fraction.
#[derive(Debug, Clone)]
pub struct Transitions {
    num_vertices: usize,
    num_controls: usize,
    offsets: Vec<u32>,
    index: Vec<u16>,
    weight: Vec<f32>,
    energy: Vec<f32>,
    fail: Vec<f32>,
    uf_offsets: Vec<u32>,
    uf_index: Vec<u16>,
    uf_weight: Vec<f32>,
}

/// One (vertex, control) row: the vertex indices and weights (already divided by the sample
/// count).
#[derive(Debug, Clone, Copy)]
pub struct Row<'a> {
    /// Next-state vertex indices.
    pub index: &'a [u16],
    /// Their weights; they sum to the fraction of samples the row covers.
    pub weight: &'a [f32],
}

struct VertexRows {
    rows: Vec<(u16, f32)>,
    lens: Vec<u32>,
    uf_rows: Vec<(u16, f32)>,
    uf_lens: Vec<u32>,
    energy: Vec<f32>,
    fail: Vec<f32>,
}

impl Transitions {
    /// Samples the table for `grid`, `controls` and `samples` next states per pair.
    /// `progress(done, total)` is called from the calling thread between chunks of vertices.
    pub fn build(
        grid: &Grid,
        model: &DroneModel,
        controls: &[Vec2],
        samples: usize,
        seed: u64,
        progress: &dyn Fn(usize, usize),
    ) -> Self {
        let n = grid.num_vertices();
        let chunk = n.div_ceil(50).max(1);
        let mut parts: Vec<VertexRows> = Vec::with_capacity(n);
        for start in (0..n).step_by(chunk) {
            let end = (start + chunk).min(n);
            let mut done: Vec<VertexRows> = (start..end)
                .into_par_iter()
                .map_init(
                    || Scratch::new(n),
                    |scratch, v| sample_vertex(grid, model, controls, samples, seed, v, scratch),
                )
                .collect();
            parts.append(&mut done);
            progress(end, n);
        }
        Self::assemble(n, controls.len(), parts)
    }

    fn assemble(num_vertices: usize, num_controls: usize, parts: Vec<VertexRows>) -> Self {
        let total: usize = parts.iter().map(|p| p.rows.len()).sum();
        let uf_total: usize = parts.iter().map(|p| p.uf_rows.len()).sum();
        let pairs = num_vertices * num_controls;
        let mut t = Transitions {
            num_vertices,
            num_controls,
            offsets: Vec::with_capacity(pairs + 1),
            index: Vec::with_capacity(total),
            weight: Vec::with_capacity(total),
            energy: Vec::with_capacity(pairs),
            fail: Vec::with_capacity(pairs),
            uf_offsets: Vec::with_capacity(pairs + 1),
            uf_index: Vec::with_capacity(uf_total),
            uf_weight: Vec::with_capacity(uf_total),
        };
        t.offsets.push(0);
        t.uf_offsets.push(0);
        let mut at = 0u32;
        let mut uf_at = 0u32;
        for p in parts {
            for (&len, &uf_len) in p.lens.iter().zip(&p.uf_lens) {
                at += len;
                uf_at += uf_len;
                t.offsets.push(at);
                t.uf_offsets.push(uf_at);
            }
            t.index.extend(p.rows.iter().map(|r| r.0));
            t.weight.extend(p.rows.iter().map(|r| r.1));
            t.uf_index.extend(p.uf_rows.iter().map(|r| r.0));
            t.uf_weight.extend(p.uf_rows.iter().map(|r| r.1));
            t.energy.extend(p.energy);
            t.fail.extend(p.fail);
        }
        t
    }

    /// Number of grid vertices.
    pub fn num_vertices(&self) -> usize {
        self.num_vertices
    }

    /// Number of controls.
    pub fn num_controls(&self) -> usize {
        self.num_controls
    }

    /// Total number of stored (vertex, weight) entries (the table size).
    pub fn num_entries(&self) -> usize {
        self.index.len() + self.uf_index.len()
    }

    /// Approximate heap size in bytes.
    pub fn heap_bytes(&self) -> usize {
        self.num_entries() * 6
            + (self.offsets.len() + self.uf_offsets.len()) * 4
            + self.energy.len() * 8
    }

    /// The row of all samples of (vertex, control).
    #[inline]
    pub fn row(&self, vertex: usize, control: usize) -> Row<'_> {
        let k = vertex * self.num_controls + control;
        let (a, b) = (self.offsets[k] as usize, self.offsets[k + 1] as usize);
        Row {
            index: &self.index[a..b],
            weight: &self.weight[a..b],
        }
    }

    /// The row of only the samples outside the success set (for UF, where reaching it ends
    /// the episode and the value there is dropped).
    #[inline]
    pub fn row_unfinished(&self, vertex: usize, control: usize) -> Row<'_> {
        let k = vertex * self.num_controls + control;
        if self.fail[k] >= 1.0 {
            return self.row(vertex, control);
        }
        let (a, b) = (self.uf_offsets[k] as usize, self.uf_offsets[k + 1] as usize);
        Row {
            index: &self.uf_index[a..b],
            weight: &self.uf_weight[a..b],
        }
    }

    /// Mean energy of the samples of (vertex, control).
    #[inline]
    pub fn energy(&self, vertex: usize, control: usize) -> f32 {
        self.energy[vertex * self.num_controls + control]
    }

    /// All mean energies, indexed by vertex * num_controls + control.
    pub fn energies(&self) -> &[f32] {
        &self.energy
    }

    /// Fraction of the samples of (vertex, control) that end outside the success set.
    #[inline]
    pub fn fail(&self, vertex: usize, control: usize) -> f32 {
        self.fail[vertex * self.num_controls + control]
    }
}

/// Dense per-thread accumulators for merging one row's corners without sorting them all.
struct Scratch {
    all: Vec<f64>,
    unfinished: Vec<f64>,
    touched: Vec<usize>,
}

impl Scratch {
    fn new(n: usize) -> Self {
        Scratch {
            all: vec![0.0; n],
            unfinished: vec![0.0; n],
            touched: Vec::with_capacity(256),
        }
    }

    fn add(&mut self, i: usize, w: f64, failed: bool) {
        if self.all[i] == 0.0 && self.unfinished[i] == 0.0 {
            self.touched.push(i);
        }
        self.all[i] += w;
        if failed {
            self.unfinished[i] += w;
        }
    }

    /// Appends the merged rows (vertex order, zero weights dropped) and resets; returns their
    /// lengths.
    fn drain(&mut self, rows: &mut Vec<(u16, f32)>, uf_rows: &mut Vec<(u16, f32)>) -> (u32, u32) {
        self.touched.sort_unstable();
        let (r0, u0) = (rows.len(), uf_rows.len());
        for &i in &self.touched {
            // Vertex counts are validated to fit 16 bits (Params::validate).
            if self.all[i] > 0.0 {
                rows.push((i as u16, self.all[i] as f32));
            }
            if self.unfinished[i] > 0.0 {
                uf_rows.push((i as u16, self.unfinished[i] as f32));
            }
            self.all[i] = 0.0;
            self.unfinished[i] = 0.0;
        }
        self.touched.clear();
        ((rows.len() - r0) as u32, (uf_rows.len() - u0) as u32)
    }
}

fn sample_vertex(
    grid: &Grid,
    model: &DroneModel,
    controls: &[Vec2],
    samples: usize,
    seed: u64,
    v: usize,
    scratch: &mut Scratch,
) -> VertexRows {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(v as u64);
    let x = grid.vertex(v);
    let s = DroneState {
        pos: [x[0], x[1]],
        vel: [x[2], x[3]],
    };
    let noise: Vec<Vec2> = (0..samples).map(|_| model.sample_noise(&mut rng)).collect();
    let mut out = VertexRows {
        rows: Vec::new(),
        lens: Vec::with_capacity(controls.len()),
        uf_rows: Vec::new(),
        uf_lens: Vec::with_capacity(controls.len()),
        energy: Vec::with_capacity(controls.len()),
        fail: Vec::with_capacity(controls.len()),
    };
    let inv = 1.0 / samples as f64;
    let mut uf_rows = Vec::new();
    for &u in controls {
        let (mut energy, mut fails) = (0.0, 0usize);
        for &n in &noise {
            let next = model.step_with_noise(&s, u, n);
            energy += model.step_energy(&s, &next);
            let failed = !model.in_success_set(&next);
            fails += usize::from(failed);
            for (i, w) in grid.corners(&next.to_point()).iter() {
                scratch.add(i, w * inv, failed);
            }
        }
        uf_rows.clear();
        let (len, uf_len) = scratch.drain(&mut out.rows, &mut uf_rows);
        out.lens.push(len);
        // The UF row is only kept when it differs from the full row (some sample arrived).
        if fails == samples {
            out.uf_lens.push(0);
        } else {
            out.uf_lens.push(uf_len);
            out.uf_rows.extend_from_slice(&uf_rows);
        }
        out.energy.push((energy * inv) as f32);
        out.fail.push((fails as f64 * inv) as f32);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::controls;
    use crate::grid::drone_grid;
    use crate::params::Params;

    #[test]
    fn rows_are_distributions_and_deterministic() {
        let p = Params {
            xy_points: 5,
            vel_points: 5,
            ..Params::small_test()
        };
        let g = drone_grid(&p);
        let m = DroneModel::new(&p);
        let c = controls(&p);
        let t = Transitions::build(&g, &m, &c, 4, 7, &|_, _| {});
        let again = Transitions::build(&g, &m, &c, 4, 7, &|_, _| {});
        for v in 0..g.num_vertices() {
            for a in 0..c.len() {
                let r = t.row(v, a);
                let total: f32 = r.weight.iter().sum();
                assert!((total - 1.0).abs() < 1e-5, "row ({v},{a}) sums to {total}");
                assert!(r.index.windows(2).all(|w| w[0] < w[1]));
                let u = t.row_unfinished(v, a);
                let part: f32 = u.weight.iter().sum();
                assert!((part - t.fail(v, a)).abs() < 1e-5);
                assert_eq!(r.index, again.row(v, a).index);
                assert_eq!(t.energy(v, a), again.energy(v, a));
            }
        }
    }
}
