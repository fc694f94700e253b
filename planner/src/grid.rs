//! Rectilinear grids with cubic-scale axes and multilinear interpolation.
//!
//! Semantics follow GridInterpolations.jl (hhp-reference.md section 4.1): each axis is a
//! strictly increasing list of cuts; a coordinate outside the axis is clamped to the end cut;
//! an exact hit on a cut collapses that axis to one corner; the first axis varies fastest in
//! the vertex order. Up to four axes are supported (16 corners), which is all the planner's
//! value functions need.
//!
//! ```
//! use dreamr_planner::grid::{Axis, Grid};
//! let g = Grid::new(vec![Axis::new(vec![0.0, 1.0]).unwrap(), Axis::new(vec![0.0, 2.0]).unwrap()]);
//! // f(x, y) = x + y at the 4 vertices (first axis fastest).
//! let values = [0.0, 1.0, 2.0, 3.0];
//! assert_eq!(g.interpolate(&values, &[0.5, 1.0]), 1.5);
//! // Outside the grid the point is clamped to the boundary.
//! assert_eq!(g.interpolate(&values, &[7.0, -3.0]), 1.0);
//! ```

/// The largest number of axes (and so 2^4 = 16 interpolation corners).
pub const MAX_DIMS: usize = 4;
const MAX_CORNERS: usize = 1 << MAX_DIMS;

/// An axis whose cuts are not strictly increasing finite numbers.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("grid axis: {0}")]
pub struct AxisError(String);

/// One grid axis: strictly increasing cuts.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    cuts: Vec<f64>,
    /// Uniform buckets over [first, last] cut: the cell holding each bucket's start, so a
    /// lookup is a table read and a short forward scan instead of a binary search.
    buckets: Vec<u16>,
    scale: f64,
    /// 1 / cell width per cell (a multiply instead of a divide per lookup).
    inv_width: Vec<f64>,
}

/// Buckets per axis; enough that a cubic 19-cut axis has at most two cuts per bucket.
const BUCKETS: usize = 2048;

impl Axis {
    /// An axis from explicit cuts (at least one, finite, strictly increasing).
    pub fn new(cuts: Vec<f64>) -> Result<Self, AxisError> {
        if cuts.is_empty() {
            return Err(AxisError("expected at least one cut, found none".into()));
        }
        if cuts.len() > usize::from(u16::MAX) {
            return Err(AxisError(format!(
                "expected at most 65535 cuts, found {}",
                cuts.len()
            )));
        }
        if let Some(c) = cuts.iter().find(|c| !c.is_finite()) {
            return Err(AxisError(format!("expected finite cuts, found {c}")));
        }
        if let Some(w) = cuts.windows(2).find(|w| w[0] >= w[1]) {
            return Err(AxisError(format!(
                "expected strictly increasing cuts, found {} then {}",
                w[0], w[1]
            )));
        }
        Ok(Self::with_buckets(cuts))
    }

    fn with_buckets(cuts: Vec<f64>) -> Self {
        let n = cuts.len();
        let (lo, hi) = (cuts[0], cuts[n - 1]);
        let scale = if n > 1 {
            BUCKETS as f64 / (hi - lo)
        } else {
            0.0
        };
        let mut buckets = Vec::with_capacity(if n > 1 { BUCKETS } else { 0 });
        if n > 1 {
            let mut cell = 0usize;
            for b in 0..BUCKETS {
                let x = lo + b as f64 / scale;
                while cell + 2 < n && cuts[cell + 1] <= x {
                    cell += 1;
                }
                buckets.push(cell as u16);
            }
        }
        let inv_width = cuts.windows(2).map(|w| 1.0 / (w[1] - w[0])).collect();
        Axis {
            cuts,
            buckets,
            scale,
            inv_width,
        }
    }

    /// The symmetric power scale: `points` (odd) cuts at `limit * sign(i) * (|i| / m)^power`,
    /// i = -m..=m, m = (points - 1) / 2. Power 3 is the paper's cubic scale.
    ///
    /// # Panics
    /// If `points` is even or below 3 or `limit` is not positive (validated in `Params`).
    pub fn power_scale(limit: f64, points: usize, power: u32) -> Self {
        assert!(
            points >= 3 && points % 2 == 1 && limit > 0.0,
            "invalid power scale"
        );
        let m = (points - 1) / 2;
        let cuts = (0..points)
            .map(|k| {
                let i = k as f64 - m as f64;
                let r = (i.abs() / m as f64).powi(power as i32);
                if k == m { 0.0 } else { limit * i.signum() * r }
            })
            .collect();
        Self::with_buckets(cuts)
    }

    /// The cuts.
    pub fn cuts(&self) -> &[f64] {
        &self.cuts
    }

    /// Number of cuts.
    pub fn len(&self) -> usize {
        self.cuts.len()
    }

    /// Always false (an axis has at least one cut); present for clippy's `len` convention.
    pub fn is_empty(&self) -> bool {
        self.cuts.is_empty()
    }

    /// The bracketing cell of `x` (clamped): `(lo, frac)` with the point at
    /// `cuts[lo] + frac (cuts[lo + 1] - cuts[lo])`; `frac == 0` means an exact hit on `lo`.
    #[inline]
    pub fn bracket(&self, x: f64) -> (usize, f64) {
        let c = &self.cuts;
        let n = c.len();
        if n == 1 || x.is_nan() || x <= c[0] {
            return (0, 0.0);
        }
        if x >= c[n - 1] {
            return (n - 1, 0.0);
        }
        // Start at the bucket's cell (never past x's cell) and scan forward.
        let b = (((x - c[0]) * self.scale) as usize).min(BUCKETS - 1);
        let mut lo = usize::from(self.buckets[b]);
        while lo + 2 < n && c[lo + 1] <= x {
            lo += 1;
        }
        // Rounding at a bucket edge can leave the start one cell too far.
        while lo > 0 && c[lo] > x {
            lo -= 1;
        }
        let frac = ((x - c[lo]) * self.inv_width[lo]).clamp(0.0, 1.0);
        (lo, frac)
    }
}

impl Axis {
    /// Like [`Axis::bracket`] but always a proper cell: `lo <= len - 2` and `frac` in [0, 1]
    /// (a point on or past the last cut is `(len - 2, 1.0)`), for fixed-size corner loops.
    /// An axis of one cut gives `(0, 0.0)`.
    #[inline]
    pub fn cell(&self, x: f64) -> (usize, f64) {
        let (lo, frac) = self.bracket(x);
        if lo + 1 >= self.cuts.len() && lo > 0 {
            (lo - 1, 1.0)
        } else {
            (lo, frac)
        }
    }
}

/// The interpolation corners of one point: vertex indices and non-negative weights summing to 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Corners {
    len: usize,
    index: [u32; MAX_CORNERS],
    weight: [f64; MAX_CORNERS],
}

impl Corners {
    /// The (vertex index, weight) pairs, with zero-weight corners left out.
    pub fn iter(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        (0..self.len).map(|k| (self.index[k] as usize, self.weight[k]))
    }

    /// Number of corners (1 to 16).
    pub fn len(&self) -> usize {
        self.len
    }

    /// Always false: a point has at least one corner.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The weighted sum of `values` at the corners.
    pub fn dot(&self, values: &[f64]) -> f64 {
        (0..self.len)
            .map(|k| self.weight[k] * values[self.index[k] as usize])
            .sum()
    }

    /// The weighted sum of `f32` values at the corners.
    pub fn dot_f32(&self, values: &[f32]) -> f64 {
        (0..self.len)
            .map(|k| self.weight[k] * f64::from(values[self.index[k] as usize]))
            .sum()
    }

    /// [`Corners::dot_f32`] of column `col` of vertex-major `values` (vertex v's row at
    /// `v * row_len`): the same numbers, summed in the same order, as `dot_f32` of the
    /// layer-major table's layer `col`, but a few consecutive columns of one corner share a
    /// cache line.
    pub fn dot_f32_column(&self, values: &[f32], row_len: usize, col: usize) -> f64 {
        (0..self.len)
            .map(|k| {
                let i = self.index[k] as usize * row_len + col;
                self.weight[k] * f64::from(values[i])
            })
            .sum()
    }
}

/// A rectilinear grid of up to [`MAX_DIMS`] axes.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    axes: Vec<Axis>,
    strides: Vec<usize>,
    vertices: usize,
}

impl Grid {
    /// A grid from its axes (first axis fastest in the vertex order).
    ///
    /// # Panics
    /// If there are no axes or more than [`MAX_DIMS`].
    pub fn new(axes: Vec<Axis>) -> Self {
        assert!(!axes.is_empty() && axes.len() <= MAX_DIMS, "1 to 4 axes");
        let mut strides = Vec::with_capacity(axes.len());
        let mut n = 1;
        for a in &axes {
            strides.push(n);
            n *= a.len();
        }
        Grid {
            axes,
            strides,
            vertices: n,
        }
    }

    /// The axes.
    pub fn axes(&self) -> &[Axis] {
        &self.axes
    }

    /// Number of axes.
    pub fn dims(&self) -> usize {
        self.axes.len()
    }

    /// Number of vertices (product of the axis lengths).
    pub fn num_vertices(&self) -> usize {
        self.vertices
    }

    /// Per-axis cut indices of a vertex.
    pub fn multi_index(&self, vertex: usize) -> [usize; MAX_DIMS] {
        let mut out = [0; MAX_DIMS];
        for (d, a) in self.axes.iter().enumerate() {
            out[d] = (vertex / self.strides[d]) % a.len();
        }
        out
    }

    /// Coordinates of a vertex (unused trailing entries are 0).
    pub fn vertex(&self, vertex: usize) -> [f64; MAX_DIMS] {
        let m = self.multi_index(vertex);
        let mut out = [0.0; MAX_DIMS];
        for (d, a) in self.axes.iter().enumerate() {
            out[d] = a.cuts[m[d]];
        }
        out
    }

    /// The interpolation corners of a point (`x.len()` must equal [`Grid::dims`]).
    pub fn corners(&self, x: &[f64]) -> Corners {
        debug_assert_eq!(x.len(), self.axes.len());
        let mut c = Corners {
            len: 1,
            index: [0; MAX_CORNERS],
            weight: [0.0; MAX_CORNERS],
        };
        c.weight[0] = 1.0;
        for (d, a) in self.axes.iter().enumerate() {
            let (lo, frac) = a.bracket(x[d]);
            let base = (lo * self.strides[d]) as u32;
            if frac == 0.0 {
                for k in 0..c.len {
                    c.index[k] += base;
                }
                continue;
            }
            let step = self.strides[d] as u32;
            for k in 0..c.len {
                let (i, w) = (c.index[k] + base, c.weight[k]);
                c.index[k] = i;
                c.weight[k] = w * (1.0 - frac);
                c.index[k + c.len] = i + step;
                c.weight[k + c.len] = w * frac;
            }
            c.len *= 2;
        }
        c
    }

    /// Multilinear interpolation of per-vertex `values` at `x`.
    pub fn interpolate(&self, values: &[f64], x: &[f64]) -> f64 {
        self.corners(x).dot(values)
    }
}

/// The planner's 4-D drone grid (x, y, vx, vy), relative position and absolute velocity, on
/// power-scale axes.
pub fn drone_grid(p: &crate::params::Params) -> Grid {
    let pos = Axis::power_scale(p.xy_limit, p.xy_points, p.grid_power);
    let vel = Axis::power_scale(p.speed_limit, p.vel_points, p.grid_power);
    Grid::new(vec![pos.clone(), pos, vel.clone(), vel])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Params;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    #[test]
    fn cubic_cut_lists_are_the_reference_ones() {
        // hhp-reference.md 4.1, in units of 5 km and 5 km/s.
        let pos = [
            0.0, 0.001372, 0.010974, 0.037037, 0.087791, 0.171468, 0.296296, 0.470508, 0.702332,
            1.0,
        ];
        let vel = [0.0, 3.125e-5, 2.5e-4, 8.4375e-4, 0.002];
        let g = drone_grid(&Params::paper());
        let x = g.axes()[0].cuts();
        let v = g.axes()[2].cuts();
        assert_eq!(x.len(), 19);
        assert_eq!(v.len(), 9);
        for (i, want) in pos.iter().enumerate() {
            assert_relative_eq!(x[9 + i] / 5000.0, want, max_relative = 1e-3);
            assert_relative_eq!(x[9 - i] / 5000.0, -want, max_relative = 1e-3);
        }
        for (i, want) in vel.iter().enumerate() {
            assert_relative_eq!(v[4 + i] / 5000.0, want, max_relative = 1e-9);
            assert_relative_eq!(v[4 - i] / 5000.0, -want, max_relative = 1e-9);
        }
        assert_eq!(g.num_vertices(), 29_241);
        assert_eq!(g.num_vertices() * 101, 2_953_341);
    }

    #[test]
    fn axis_errors_are_clear() {
        assert!(Axis::new(vec![]).is_err());
        let e = Axis::new(vec![0.0, 0.0]).unwrap_err();
        assert!(e.to_string().contains("strictly increasing"), "{e}");
        assert!(Axis::new(vec![0.0, f64::NAN]).is_err());
    }

    fn axis_strategy() -> impl Strategy<Value = Axis> {
        prop::collection::vec(0.01f64..3.0, 1..5).prop_flat_map(|gaps| {
            (-5.0f64..5.0).prop_map(move |start| {
                let mut cuts = vec![start];
                for g in &gaps {
                    let last = *cuts.last().unwrap_or(&start);
                    cuts.push(last + g);
                }
                Axis::new(cuts).unwrap()
            })
        })
    }

    fn grid_strategy() -> impl Strategy<Value = Grid> {
        prop::collection::vec(axis_strategy(), 1..=4).prop_map(Grid::new)
    }

    fn point_in(g: &Grid, u: &[f64]) -> Vec<f64> {
        // Maps [0, 1] draws to the axis range widened by 50% on each side (clamping covered).
        g.axes()
            .iter()
            .zip(u)
            .map(|(a, t)| {
                let (lo, hi) = (a.cuts()[0], a.cuts()[a.len() - 1]);
                let span = (hi - lo).max(1.0);
                lo - 0.5 * span + t * 2.0 * span
            })
            .collect()
    }

    proptest! {
        #[test]
        fn vertices_are_reproduced(g in grid_strategy(), seed in 0u64..1000) {
            let values: Vec<f64> = (0..g.num_vertices()).map(|i| ((i as u64 * 7919 + seed) % 101) as f64).collect();
            for v in 0..g.num_vertices() {
                let x = g.vertex(v);
                let c = g.corners(&x[..g.dims()]);
                prop_assert_eq!(c.len(), 1);
                prop_assert_eq!(g.interpolate(&values, &x[..g.dims()]), values[v]);
            }
        }

        #[test]
        fn weights_are_a_convex_combination(g in grid_strategy(), u in prop::collection::vec(0.0f64..1.0, 4)) {
            let x = point_in(&g, &u[..g.dims()]);
            let c = g.corners(&x);
            let total: f64 = c.iter().map(|(_, w)| w).sum();
            prop_assert!((total - 1.0).abs() < 1e-12);
            for (i, w) in c.iter() {
                prop_assert!(w >= 0.0);
                prop_assert!(i < g.num_vertices());
            }
        }

        #[test]
        fn results_lie_within_the_corner_values(g in grid_strategy(), u in prop::collection::vec(0.0f64..1.0, 4)) {
            let values: Vec<f64> = (0..g.num_vertices()).map(|i| ((i * 37) % 11) as f64 - 5.0).collect();
            let x = point_in(&g, &u[..g.dims()]);
            let c = g.corners(&x);
            let lo = c.iter().map(|(i, _)| values[i]).fold(f64::INFINITY, f64::min);
            let hi = c.iter().map(|(i, _)| values[i]).fold(f64::NEG_INFINITY, f64::max);
            let y = g.interpolate(&values, &x);
            prop_assert!(y >= lo - 1e-9 && y <= hi + 1e-9);
        }

        #[test]
        fn bucket_lookup_matches_binary_search(a in axis_strategy(), t in 0.0f64..1.0) {
            let c = a.cuts();
            let x = c[0] - 1.0 + t * (c[c.len() - 1] - c[0] + 2.0);
            let (lo, frac) = a.bracket(x);
            if x <= c[0] {
                prop_assert_eq!((lo, frac), (0, 0.0));
            } else if x >= c[c.len() - 1] {
                prop_assert_eq!((lo, frac), (c.len() - 1, 0.0));
            } else {
                prop_assert_eq!(lo, c.partition_point(|&v| v <= x) - 1);
                prop_assert!((c[lo] + frac * (c[lo + 1] - c[lo]) - x).abs() < 1e-9);
            }
        }

        #[test]
        fn affine_functions_are_exact_inside(g in grid_strategy(), u in prop::collection::vec(0.0f64..1.0, 4), coef in prop::collection::vec(-3.0f64..3.0, 5)) {
            let f = |x: &[f64]| coef[4] + x.iter().zip(&coef).map(|(a, b)| a * b).sum::<f64>();
            let values: Vec<f64> = (0..g.num_vertices()).map(|v| f(&g.vertex(v)[..g.dims()])).collect();
            // Inside the grid (no clamping) multilinear interpolation is exact for affine f.
            let x: Vec<f64> = g.axes().iter().zip(&u).map(|(a, t)| {
                let (lo, hi) = (a.cuts()[0], a.cuts()[a.len() - 1]);
                lo + t * (hi - lo)
            }).collect();
            prop_assert!((g.interpolate(&values, &x) - f(&x)).abs() < 1e-9);
        }
    }
}
