//! The termination-time distribution D of a CF or ride macro-action (paper D_{0:K}, D_K̄).
//!
//! The ETA of the target waypoint is uncertain: the time to go τ = ETA - now is taken as
//! normal, N(τ, σ), with σ the standard deviation of the ETAs observed so far for that waypoint
//! (paper) or a configured default. D_k is the probability that the macro-action ends in k
//! steps, k = 0..=K, plus the mass beyond the horizon.
//!
//! * Corrected fidelity: D is exact and deterministic. A time u = t / dt in [l, l + 1) is split
//!   linearly between bins l (weight 1 - f) and l + 1 (weight f); u < 0 goes to bin 0, u >= K
//!   beyond the horizon; the expectation of that split under the normal has a closed form in
//!   the normal CDF and density. Masses below 1e-9 are dropped.
//! * v0.2 fidelity: 20 samples from N(τ, CAR_TIME_STD) (the observed σ is ignored), each
//!   split with the *reversed* weights f to bin l and 1 - f to bin l + 1 (bug 14.1), indices
//!   clamped at 0, an exact integer wholly to its bin; then normalised.
//!
//! ```
//! use dreamr_planner::params::Params;
//! use dreamr_planner::policy::TimeDist;
//! let p = Params::paper();
//! // 12.5 s to go with no spread: 2.5 steps, half in bin 2 and half in bin 3.
//! let d = TimeDist::new(&p, 12.5, Some(0.0), &mut rand::rng());
//! assert_eq!(d.bins(), &[(2, 0.5), (3, 0.5)]);
//! assert_eq!(d.beyond(), 0.0);
//! ```

use crate::params::Params;
use rand::Rng;
use rand_distr::StandardNormal;

/// Masses below this are dropped, so that far tails neither cost time nor forbid ABORT.
const MIN_MASS: f64 = 1e-9;

/// A termination-time distribution: non-zero in-horizon bins and the beyond-horizon mass.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeDist {
    bins: Vec<(usize, f64)>,
    beyond: f64,
    horizon: usize,
}

impl TimeDist {
    /// D for `tau` seconds to go with the observed ETA std `eta_std` (None: the configured
    /// default). `rng` is used only by the v0.2 fidelity, which samples.
    pub fn new(p: &Params, tau: f64, eta_std: Option<f64>, rng: &mut impl Rng) -> Self {
        if p.reversed_time_bins() {
            Self::sampled_reversed(p, tau, rng)
        } else {
            let sigma = eta_std
                .filter(|s| s.is_finite() && *s >= 0.0)
                .unwrap_or(p.car_time_std);
            Self::exact(p.horizon, tau / p.timestep, sigma / p.timestep)
        }
    }

    /// The exact D for u ~ N(mean, std) in steps, over horizon `k` (corrected fidelity).
    pub fn exact(k: usize, mean: f64, std: f64) -> Self {
        if std <= 0.0 || !std.is_finite() {
            let mut mass = vec![0.0; k + 1];
            let beyond = point_split(k, mean, &mut mass);
            return Self::from_masses(k, 0, mass, beyond);
        }
        // Only cells within 6 sigma can hold more than MIN_MASS; each cell boundary's CDF and
        // density are computed once (the global layer prices many edges per search).
        let lo = ((mean - 6.0 * std).floor().max(0.0) as usize).min(k);
        let hi = ((mean + 6.0 * std).ceil().max(0.0) as usize).min(k);
        let mut mass = vec![0.0; hi - lo + 1];
        let z = |x: f64| (x - mean) / std;
        let (mut cdf_a, mut pdf_a) = (normal_cdf(z(lo as f64)), normal_pdf(z(lo as f64)));
        if lo == 0 {
            mass[0] = cdf_a;
        }
        for l in lo..hi {
            let b = l as f64 + 1.0;
            let (cdf_b, pdf_b) = (normal_cdf(z(b)), normal_pdf(z(b)));
            let p = (cdf_b - cdf_a).max(0.0);
            // E[(u - l) 1(l <= u < l + 1)], clamped against rounding.
            let m = ((mean - l as f64) * p + std * (pdf_a - pdf_b)).clamp(0.0, p);
            mass[l - lo] += p - m;
            mass[l + 1 - lo] += m;
            (cdf_a, pdf_a) = (cdf_b, pdf_b);
        }
        let beyond = 1.0 - normal_cdf(z(k as f64));
        Self::from_masses(k, lo, mass, beyond)
    }

    fn sampled_reversed(p: &Params, tau: f64, rng: &mut impl Rng) -> Self {
        let k = p.horizon;
        let mut mass = vec![0.0; k + 1];
        let mut beyond = 0.0;
        for _ in 0..p.time_samples {
            let z: f64 = rng.sample(StandardNormal);
            let u = (tau + p.car_time_std * z) / p.timestep;
            if u >= k as f64 {
                beyond += 1.0;
                continue;
            }
            let l = u.floor();
            let f = u - l;
            let bin = |x: f64| x.max(0.0) as usize;
            if f == 0.0 {
                mass[bin(l)] += 1.0;
            } else {
                mass[bin(l)] += f;
                mass[bin(l + 1.0)] += 1.0 - f;
            }
        }
        let total = p.time_samples as f64;
        mass.iter_mut().for_each(|m| *m /= total);
        Self::from_masses(k, 0, mass, beyond / total)
    }

    /// From the masses of bins `offset..offset + mass.len()` and the beyond mass.
    fn from_masses(k: usize, offset: usize, mass: Vec<f64>, beyond: f64) -> Self {
        let bins: Vec<(usize, f64)> = mass
            .into_iter()
            .enumerate()
            .map(|(i, m)| (i + offset, m))
            .filter(|&(_, m)| m >= MIN_MASS)
            .collect();
        let beyond = if beyond >= MIN_MASS { beyond } else { 0.0 };
        let total: f64 = bins.iter().map(|b| b.1).sum::<f64>() + beyond;
        let scale = if total > 0.0 { 1.0 / total } else { 1.0 };
        TimeDist {
            bins: bins.into_iter().map(|(h, m)| (h, m * scale)).collect(),
            beyond: beyond * scale,
            horizon: k,
        }
    }

    /// Non-zero in-horizon bins (horizon h, probability), h ascending.
    pub fn bins(&self) -> &[(usize, f64)] {
        &self.bins
    }

    /// Probability of ending beyond the horizon K.
    pub fn beyond(&self) -> f64 {
        self.beyond
    }

    /// The horizon K this distribution was built for.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// Probability of horizon `h`.
    pub fn prob(&self, h: usize) -> f64 {
        self.bins.iter().find(|b| b.0 == h).map_or(0.0, |b| b.1)
    }
}

/// Splits a point mass at u (in steps) linearly between its two bins; returns the beyond mass.
fn point_split(k: usize, u: f64, mass: &mut [f64]) -> f64 {
    if u.is_nan() || u >= k as f64 {
        return 1.0;
    }
    if u <= 0.0 {
        mass[0] = 1.0;
        return 0.0;
    }
    let l = u.floor() as usize;
    let f = u - l as f64;
    mass[l] += 1.0 - f;
    if f > 0.0 {
        mass[l + 1] += f;
    }
    0.0
}

/// Running statistics of the ETAs observed for one waypoint (Welford), for the paper's σ.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EtaStats {
    n: u64,
    mean: f64,
    m2: f64,
}

impl EtaStats {
    /// Records one observed ETA (seconds).
    pub fn push(&mut self, eta: f64) {
        if !eta.is_finite() {
            return;
        }
        self.n += 1;
        let d = eta - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (eta - self.mean);
    }

    /// Number of observations.
    pub fn count(&self) -> u64 {
        self.n
    }

    /// Sample standard deviation, once at least two ETAs were observed.
    pub fn std(&self) -> Option<f64> {
        (self.n >= 2).then(|| (self.m2 / (self.n - 1) as f64).max(0.0).sqrt())
    }
}

/// Standard normal density.
fn normal_pdf(z: f64) -> f64 {
    (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt()
}

/// Standard normal CDF through erfc.
pub(crate) fn normal_cdf(z: f64) -> f64 {
    0.5 * erfc(-z / std::f64::consts::SQRT_2)
}

/// Complementary error function, fractional error below 1.2e-7 everywhere (Chebyshev fit,
/// Numerical Recipes `erfcc`).
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let r = t * poly.exp();
    if x >= 0.0 { r } else { 2.0 - r }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Fidelity;
    use approx::assert_relative_eq;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn erfc_matches_known_values() {
        assert_relative_eq!(erfc(0.0), 1.0, max_relative = 1e-6);
        assert_relative_eq!(erfc(1.0), 0.157_299_207_050_285_1, max_relative = 1e-6);
        assert_relative_eq!(erfc(-0.5), 1.520_499_877_813_047, max_relative = 1e-6);
        assert_relative_eq!(normal_cdf(1.96), 0.975, epsilon = 1e-4);
    }

    #[test]
    fn exact_matches_monte_carlo_of_the_linear_split() {
        let (k, mean, std) = (10, 4.3, 0.8);
        let d = TimeDist::exact(k, mean, std);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut mc = vec![0.0; k + 1];
        let n = 200_000;
        for _ in 0..n {
            let z: f64 = rng.sample(StandardNormal);
            let _ = point_split(k, mean + std * z, &mut mc);
        }
        for (h, m) in mc.iter().enumerate() {
            assert_relative_eq!(d.prob(h), m / n as f64, epsilon = 3e-3);
        }
        let total: f64 = d.bins().iter().map(|b| b.1).sum::<f64>() + d.beyond();
        assert_relative_eq!(total, 1.0, epsilon = 1e-9);
    }

    #[test]
    fn horizon_edges() {
        let d = TimeDist::exact(100, 99.5, 0.5);
        assert!(d.beyond() > 0.1 && d.beyond() < 0.9);
        let far = TimeDist::exact(100, 300.0, 0.5);
        assert_eq!(far.beyond(), 1.0);
        assert!(far.bins().is_empty());
        let past = TimeDist::exact(100, -3.0, 0.5);
        assert_relative_eq!(past.prob(0), 1.0, epsilon = 1e-9);
    }

    #[test]
    fn reference_bins_are_reversed_and_ignore_the_observed_std() {
        let p = Params {
            fidelity: Fidelity::DreamrV02,
            car_time_std: 0.0,
            ..Params::paper()
        };
        // 12 s = 2.4 steps: the reversed split puts 0.4 in bin 2 and 0.6 in bin 3.
        let d = TimeDist::new(&p, 12.0, Some(100.0), &mut ChaCha8Rng::seed_from_u64(1));
        assert_relative_eq!(d.prob(2), 0.4, epsilon = 1e-12);
        assert_relative_eq!(d.prob(3), 0.6, epsilon = 1e-12);
        let c = TimeDist::new(
            &Params {
                car_time_std: 0.0,
                ..Params::paper()
            },
            12.0,
            None,
            &mut rand::rng(),
        );
        assert_relative_eq!(c.prob(2), 0.6, epsilon = 1e-12);
        // An exact integer goes wholly to its bin.
        let e = TimeDist::new(&p, 15.0, None, &mut ChaCha8Rng::seed_from_u64(1));
        assert_eq!(e.bins(), &[(3, 1.0)]);
    }

    #[test]
    fn eta_stats_std() {
        let mut s = EtaStats::default();
        assert_eq!(s.std(), None);
        for e in [100.0, 102.0, 104.0] {
            s.push(e);
        }
        assert_relative_eq!(s.std().unwrap(), 2.0);
        assert_eq!(s.count(), 3);
    }
}
