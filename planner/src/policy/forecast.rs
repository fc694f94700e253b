//! Forecasts of when a car reaches a waypoint, learnt from the feed itself.
//!
//! The planner never knows how good a feed's ETAs are: the synthetic grid's drift by a few
//! seconds, SUMO's miss by minutes at long look-ahead, and an unseen city's feed by anything.
//! [`EtaErrors`] learns it while the episode runs, from what the feed shows: every time a car
//! passes a waypoint, the ETAs that were given for it earlier are compared with the time it
//! was passed, per look-ahead band (the ETA minus the time it was given). Until a band has seen
//! enough passes, a Gaussian random-walk prior fills in: the ETA's spread grows as the square
//! root of the look-ahead at the drift rate the feed's ETA revisions show (the mean squared
//! change of a waypoint's ETA per second).
//!
//! An [`EtaForecast`] is that model applied to one waypoint at one time: the distribution of
//! the arrival error (actual minus current ETA) at the waypoint's look-ahead, which gives the
//! probability that a connection misses because the car comes early
//! ([`crate::policy::PolicySet::cf_miss_probability`]).
//!
//! ```
//! use dreamr_planner::policy::{EtaErrors, EtaForecast};
//! let mut errors = EtaErrors::default();
//! // A feed whose cars come 30 s early at half a minute to two minutes' look-ahead, once in
//! // every three passes.
//! for i in 0..900 {
//!     let ahead = [30.0, 60.0, 120.0][i % 3];
//!     errors.record(ahead, if i % 9 < 3 { -30.0 } else { 0.0 });
//! }
//! errors.refresh();
//! let f = EtaForecast::learnt(&errors, 60.0, None, 2.5);
//! assert!((f.arrival_cdf(-20.0) - 1.0 / 3.0).abs() < 0.05);
//! assert!(f.arrival_cdf(-40.0) < 0.05);
//! ```

use super::time_dist::normal_cdf;

/// Upper ends of the look-ahead bands, seconds (the last band is unbounded).
const BANDS: [f64; 8] = [5.0, 10.0, 20.0, 40.0, 80.0, 160.0, 320.0, 640.0];
/// Number of look-ahead bands.
const NB: usize = BANDS.len() + 1;
/// Width of an error bin, seconds.
const BIN: f64 = 2.0;
/// Error bins each side of zero: errors within +-`BIN * HALF` s are binned, the rest
/// counted as tails.
const HALF: usize = 400;
/// Passes a band needs to count as much as its prior (the prior's weight, in passes).
const PRIOR_WEIGHT: f64 = 20.0;

/// The band of a look-ahead.
fn band(ahead: f64) -> usize {
    BANDS.iter().position(|&b| ahead < b).unwrap_or(BANDS.len())
}

/// A representative look-ahead of each band (its geometric centre; 2.5 s and 900 s at the ends),
/// between which forecasts interpolate.
fn centre(b: usize) -> f64 {
    match b {
        0 => BANDS[0] / 2.0,
        b if b == BANDS.len() => 1.4 * BANDS[BANDS.len() - 1],
        b => (BANDS[b - 1] * BANDS[b]).sqrt(),
    }
}

/// The feed's ETA errors as the planner has seen them: the drift rate of ETA revisions and,
/// per look-ahead band, a histogram of arrival errors (actual minus predicted, s; negative when
/// the car came early). See the module doc.
#[derive(Debug, Clone)]
pub struct EtaErrors {
    /// Sum of squared ETA changes of re-observed waypoints, and the seconds they span.
    drift: (f64, f64),
    /// Per band: counts of errors below the binned range, per bin, above it.
    counts: Vec<[u32; 2 * HALF + 2]>,
    /// Per band: the number of errors recorded, the sum of the look-aheads they were given at,
    /// and the fraction below each bin edge (`2 * HALF + 1` edges), rebuilt by `refresh`.
    totals: [u32; NB],
    ahead_sum: [f64; NB],
    cdf: Vec<Vec<f32>>,
    dirty: bool,
}

impl Default for EtaErrors {
    fn default() -> Self {
        Self {
            drift: (0.0, 0.0),
            counts: vec![[0; 2 * HALF + 2]; NB],
            totals: [0; NB],
            ahead_sum: [0.0; NB],
            cdf: vec![Vec::new(); NB],
            dirty: false,
        }
    }
}

impl EtaErrors {
    /// A waypoint's ETA changed by `change` s over `elapsed` s between two observations.
    pub fn record_revision(&mut self, change: f64, elapsed: f64) {
        if change.is_finite() && elapsed > 0.0 {
            self.drift.0 += change * change;
            self.drift.1 += elapsed;
        }
    }

    /// The feed's ETA drift rate, s^2 per s: the mean squared change of a waypoint's ETA per
    /// second between two observations (`None` before any revision).
    pub fn drift_rate(&self) -> Option<f64> {
        (self.drift.1 > 0.0).then(|| self.drift.0 / self.drift.1)
    }

    /// A car passed a waypoint `error` s after an ETA given `ahead` s before that ETA.
    pub fn record(&mut self, ahead: f64, error: f64) {
        if !(ahead.is_finite() && error.is_finite()) {
            return;
        }
        let b = band(ahead.max(0.0));
        let x = error / BIN + HALF as f64;
        let i = if x < 0.0 {
            0
        } else if x >= (2 * HALF) as f64 {
            2 * HALF + 1
        } else {
            x as usize + 1
        };
        self.counts[b][i] += 1;
        self.totals[b] += 1;
        self.ahead_sum[b] += ahead.max(0.0);
        self.dirty = true;
    }

    /// The look-ahead a band's errors stand for: the mean look-ahead their ETAs were given at
    /// (the band's geometric centre before any). A waypoint's ETA is noted the first time it
    /// falls in a band, near the band's upper end for a car seen from afar, so the centre
    /// would pair long look-ahead errors with shorter look-aheads and over-predict misses.
    fn abscissa(&self, b: usize) -> f64 {
        if self.totals[b] == 0 {
            centre(b)
        } else {
            self.ahead_sum[b] / f64::from(self.totals[b])
        }
    }

    /// Passes recorded in the band of look-ahead `ahead`.
    pub fn passes(&self, ahead: f64) -> u32 {
        self.totals[band(ahead.max(0.0))]
    }

    /// Rebuild the cumulative tables after `record`s (the graph does it once per epoch).
    pub fn refresh(&mut self) {
        if !self.dirty {
            return;
        }
        for b in 0..NB {
            let n = f64::from(self.totals[b]);
            let cdf = &mut self.cdf[b];
            cdf.clear();
            if n == 0.0 {
                continue;
            }
            let mut below = f64::from(self.counts[b][0]);
            cdf.push((below / n) as f32);
            for &c in &self.counts[b][1..=2 * HALF] {
                below += f64::from(c);
                cdf.push((below / n) as f32);
            }
        }
        self.dirty = false;
    }

    /// The learnt fraction of band `b`'s errors below `x` s (linear within bins; the tails
    /// beyond the binned range are put at its ends), and the band's weight against the prior.
    fn band_cdf(&self, b: usize, x: f64) -> (f64, f64) {
        let cdf = &self.cdf[b];
        if cdf.is_empty() {
            return (0.0, 0.0);
        }
        let n = f64::from(self.totals[b]);
        let w = n / (n + PRIOR_WEIGHT);
        let u = x / BIN + HALF as f64;
        if u <= 0.0 {
            return (0.0, w);
        }
        if u >= (2 * HALF) as f64 {
            return (1.0, w);
        }
        let i = u as usize;
        let f = u - i as f64;
        let (a, c) = (f64::from(cdf[i]), f64::from(cdf[i + 1]));
        (a + f * (c - a), w)
    }
}

/// The ETAs given for one waypoint that its pass is compared with: the first given in each
/// look-ahead band (one per band, so that every waypoint counts once per band).
#[derive(Debug, Clone, Copy)]
pub struct GivenEtas([(f32, f32); NB]);

impl Default for GivenEtas {
    fn default() -> Self {
        Self([(f32::NAN, f32::NAN); NB])
    }
}

impl GivenEtas {
    /// The feed gave ETA `eta` at time `now`.
    pub fn note(&mut self, now: f64, eta: f64) {
        if !eta.is_finite() {
            return;
        }
        let ahead = (eta - now).max(0.0);
        let slot = &mut self.0[band(ahead)];
        if slot.0.is_nan() {
            *slot = (eta as f32, ahead as f32);
        }
    }

    /// The car passed the waypoint at `actual`, the ETAs were given at look-aheads in their
    /// bands: record each error into `errors` (at the look-ahead it was given at) and forget
    /// them.
    pub fn resolve(&mut self, actual: f64, errors: &mut EtaErrors) {
        for (eta, ahead) in &mut self.0 {
            if !eta.is_nan() {
                errors.record(f64::from(*ahead), actual - f64::from(*eta));
                (*eta, *ahead) = (f32::NAN, f32::NAN);
            }
        }
    }
}

/// The forecast of one waypoint's arrival error (actual minus current ETA, s) at one time.
#[derive(Debug, Clone, Copy)]
pub struct EtaForecast<'a> {
    /// Seconds from now to the waypoint's current ETA.
    pub ahead: f64,
    /// Standard deviation of the ETAs observed for the waypoint so far (the paper's sigma for
    /// D), once two were seen.
    pub eta_std: Option<f64>,
    /// The spread of a waypoint observed fewer than twice, s.
    pub default_std: f64,
    errors: Option<&'a EtaErrors>,
}

impl EtaForecast<'static> {
    /// A forecast from the waypoint's own observed spread alone: the error ~ N(0, `eta_std`
    /// or `default_std`), what the paper's D assumes (tests, callers without a feed history).
    pub fn observed(ahead: f64, eta_std: Option<f64>, default_std: f64) -> Self {
        Self {
            ahead,
            eta_std,
            default_std,
            errors: None,
        }
    }
}

impl<'a> EtaForecast<'a> {
    /// A forecast with the errors learnt from the feed (see the module doc).
    pub fn learnt(
        errors: &'a EtaErrors,
        ahead: f64,
        eta_std: Option<f64>,
        default_std: f64,
    ) -> Self {
        Self {
            ahead,
            eta_std,
            default_std,
            errors: Some(errors),
        }
    }

    /// The spread D uses: the observed ETAs' std, or the default.
    pub fn d_std(&self) -> f64 {
        self.eta_std
            .filter(|s| s.is_finite() && *s >= 0.0)
            .unwrap_or(self.default_std)
    }

    /// The prior's spread: the observed spread and the drift rate over the look-ahead,
    /// sqrt(sigma^2 + q ahead).
    pub fn prior_std(&self) -> f64 {
        let s = self.d_std();
        let q = self.errors.and_then(EtaErrors::drift_rate).unwrap_or(0.0);
        (s * s + q * self.ahead.max(0.0)).sqrt()
    }

    /// The probability that the car reaches the waypoint before its current ETA plus `x` s
    /// (x < 0: that early).
    pub fn arrival_cdf(&self, x: f64) -> f64 {
        let s = self.prior_std();
        let prior = if s > 0.0 {
            normal_cdf(x / s)
        } else {
            f64::from(u8::from(x > 0.0))
        };
        let Some(e) = self.errors else {
            return prior;
        };
        // Interpolate between the two bands whose look-aheads bracket the look-ahead.
        let a = self.ahead.max(0.0);
        let x_of = |b: usize| e.abscissa(b);
        let hi = (0..NB).find(|&b| x_of(b) >= a).unwrap_or(NB - 1);
        let lo = hi.saturating_sub(1);
        let f = if hi == lo || a >= x_of(hi) {
            1.0
        } else {
            ((a - x_of(lo)) / (x_of(hi) - x_of(lo))).clamp(0.0, 1.0)
        };
        // A band without passes borrows its neighbour's errors (weighted as that band).
        let (cl, wl) = e.band_cdf(lo, x);
        let (ch, wh) = e.band_cdf(hi, x);
        let (c, w) = if wl == 0.0 {
            (ch, wh)
        } else if wh == 0.0 {
            (cl, wl)
        } else {
            ((1.0 - f) * cl + f * ch, (1.0 - f) * wl + f * wh)
        };
        w * c + (1.0 - w) * prior
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bands_and_centres() {
        assert_eq!(band(0.0), 0);
        assert_eq!(band(4.9), 0);
        assert_eq!(band(5.0), 1);
        assert_eq!(band(100.0), 5);
        assert_eq!(band(1e6), NB - 1);
        for b in 0..NB {
            assert_eq!(band(centre(b)), b, "band {b}");
        }
    }

    #[test]
    fn without_passes_the_prior_is_the_drift_random_walk() {
        let mut e = EtaErrors::default();
        // 100 revisions of 5 s over 5 s each: q = 5 s^2/s.
        for _ in 0..100 {
            e.record_revision(5.0, 5.0);
        }
        e.refresh();
        let f = EtaForecast::learnt(&e, 80.0, Some(3.0), 2.5);
        let s = (9.0f64 + 5.0 * 80.0).sqrt();
        assert!((f.prior_std() - s).abs() < 1e-9);
        assert!((f.arrival_cdf(-s) - normal_cdf(-1.0)).abs() < 1e-9);
        let o = EtaForecast::observed(80.0, None, 2.5);
        assert!((o.arrival_cdf(-2.5) - normal_cdf(-1.0)).abs() < 1e-9);
    }

    #[test]
    fn passes_outweigh_the_prior_and_interpolate_between_bands() {
        let mut e = EtaErrors::default();
        // Band 40-80 s: always exactly 10 s early; band 80-160 s: always on time.
        for _ in 0..2000 {
            e.record(60.0, -10.0);
            e.record(100.0, 0.0);
        }
        e.refresh();
        let at = |ahead: f64, x: f64| EtaForecast::learnt(&e, ahead, Some(0.0), 0.0).arrival_cdf(x);
        // At 60 s, where the 40-80 s band's ETAs were given, the cars come 10 s early (spread
        // over the 2 s bin from -10 s).
        assert!(at(60.0, -7.0) > 0.98);
        assert!(at(60.0, -11.0) < 0.02);
        // Halfway to the next band's look-ahead (100 s) the two mix.
        let mid = 80.0;
        let p = at(mid, -5.0);
        assert!((p - 0.5).abs() < 0.05, "{p}");
        // Errors beyond the binned range count at its ends.
        let mut t = EtaErrors::default();
        for _ in 0..1000 {
            t.record(30.0, -5000.0);
        }
        t.refresh();
        let f = EtaForecast::learnt(&t, 30.0, Some(0.0), 0.0);
        assert!(f.arrival_cdf(-100.0) > 0.97);
    }

    #[test]
    fn errors_count_at_the_look_ahead_they_were_given_at() {
        // Cars seen from afar: each waypoint's ETA first falls in the 40-80 s band at 78 s.
        let mut e = EtaErrors::default();
        for _ in 0..500 {
            let mut g = GivenEtas::default();
            g.note(0.0, 78.0);
            g.resolve(78.0 - 10.0, &mut e);
        }
        e.refresh();
        assert!((e.abscissa(4) - 78.0).abs() < 1e-3);
        assert_eq!(e.abscissa(5), centre(5));
        let f = EtaForecast::learnt(&e, 78.0, Some(0.0), 0.0);
        assert!(f.arrival_cdf(-7.0) > 0.95);
    }
}
