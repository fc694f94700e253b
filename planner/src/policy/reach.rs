//! Analytic reachability for the CF edge cost: the per-axis minimum time to a rest at the
//! waypoint, and the analytic cost of the shortest flight to it.
//!
//! V_h has a cliff of height about phi between the states that can still reach a boardable
//! hover in h steps and those that cannot. The 19-cut grid (600 m cells at 1 km) smears it, and
//! not only at query time: each backup interpolates the next layer across the cliff, so the
//! stored values of reachable vertices already carry a share of phi (at 2.35 km from rest with
//! 315 s left, V = -5677 where the flight costs about 1330). The online policy keeps that
//! caution; the expected edge cost does not want it: it prices the flight analytically and the
//! risk of missing the connection explicitly ([`PolicySet::cf_estimate`]).

use super::PolicySet;
use crate::dynamics::DroneState;

/// Minimum time for one axis of the clamped double integrator to go from offset `x` (metres,
/// relative to the target) with velocity `v` to rest at the target, with speed limit `vmax` and
/// acceleration limit `a` (bang-bang with a cruise phase when the peak speed is capped).
///
/// ```
/// use dreamr_planner::policy::axis_time_to_rest;
/// // From rest 100 m away: accelerate 10 s, brake 10 s.
/// assert!((axis_time_to_rest(-100.0, 0.0, 10.0, 1.0) - 20.0).abs() < 1e-9);
/// // Already there and at rest.
/// assert_eq!(axis_time_to_rest(0.0, 0.0, 10.0, 1.0), 0.0);
/// ```
pub fn axis_time_to_rest(x: f64, v: f64, vmax: f64, a: f64) -> f64 {
    // Mirror so that the target lies ahead (d >= 0).
    let (d, v) = if x <= 0.0 { (-x, v) } else { (x, -v) };
    let v = v.clamp(-vmax, vmax);
    let stop = v * v / (2.0 * a);
    if v < 0.0 {
        // Moving away: brake to rest, then rest to rest over the longer distance.
        return -v / a + rest_to_rest(d + stop, vmax, a);
    }
    if stop > d {
        // Overshoots: brake through the target, then come back from rest.
        return v / a + rest_to_rest(stop - d, vmax, a);
    }
    let peak = ((2.0 * a * d + v * v) / 2.0).sqrt();
    if peak <= vmax {
        (2.0 * peak - v) / a
    } else {
        let accel = (vmax - v) / a;
        let covered = (vmax * vmax - v * v) / (2.0 * a) + vmax * vmax / (2.0 * a);
        accel + vmax / a + (d - covered) / vmax
    }
}

fn rest_to_rest(d: f64, vmax: f64, a: f64) -> f64 {
    super::min_axis_time(d, vmax, a)
}

/// Distance one axis flies on its way to rest at the target: straight on, or braking away
/// (or through the target) and coming back.
fn axis_path(x: f64, v: f64, vmax: f64, a: f64) -> f64 {
    let (d, v) = if x <= 0.0 { (-x, v) } else { (x, -v) };
    let v = v.clamp(-vmax, vmax);
    let stop = v * v / (2.0 * a);
    if v < 0.0 {
        d + 2.0 * stop
    } else if stop > d {
        2.0 * stop - d
    } else {
        d
    }
}

impl PolicySet {
    /// Minimum time (s) from a relative state to rest at the target: the slower axis.
    pub(super) fn time_to_rest(&self, rel: &DroneState) -> f64 {
        let p = &self.params;
        let t = |i: usize| axis_time_to_rest(rel.pos[i], rel.vel[i], p.speed_limit, p.accel_limit);
        t(0).max(t(1))
    }

    /// The weighted cost of a flight from a reachable relative state that boards after
    /// `seconds`: alpha x the shortest path's flight energy, plus (1 - alpha) x the time.
    pub(super) fn reachable_cost(&self, rel: &DroneState, seconds: f64) -> f64 {
        let p = &self.params;
        let l = |i: usize| axis_path(rel.pos[i], rel.vel[i], p.speed_limit, p.accel_limit);
        let path = l(0).hypot(l(1));
        self.alpha * p.flight_coefficient * path
            + (1.0 - self.alpha) * self.model.time_cost(seconds)
    }

    /// A floor under the analytic flight cost (so under the reachable part of
    /// [`PolicySet::cf_expected_cost`]) for a state whose larger axis offset is `axis_dist` and
    /// which boards after `seconds`: the shortest path is at least that offset.
    pub fn reachable_cost_floor(&self, axis_dist: f64, seconds: f64) -> f64 {
        let p = &self.params;
        self.alpha * p.flight_coefficient * axis_dist
            + (1.0 - self.alpha) * self.model.time_cost(seconds)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Params;
    use crate::policy::EtaForecast;
    use proptest::prelude::*;

    #[test]
    fn time_to_rest_phases() {
        let t = |x, v| axis_time_to_rest(x, v, 10.0, 1.0);
        // 100 m ahead at the speed limit: cruise 5 s (50 m), brake 10 s (50 m).
        assert!((t(-100.0, 10.0) - 15.0).abs() < 1e-12);
        // Moving away at 10 m/s: brake 10 s (50 m further), then 150 m rest to rest.
        assert!((t(-100.0, -10.0) - 35.0).abs() < 1e-12);
        // 10 m ahead at 10 m/s overshoots by 40 m: brake 10 s, then 40 m back from rest.
        assert!((t(-10.0, 10.0) - (10.0 + 2.0 * 40f64.sqrt())).abs() < 1e-12);
        // 20 m ahead at 2 m/s: peak sqrt(22) m/s, no cruise.
        assert!((t(-20.0, 2.0) - (2.0 * 22f64.sqrt() - 2.0)).abs() < 1e-12);
        // At rest: the rest-to-rest time of the global feasibility test.
        for d in [5.0, 100.0, 2000.0] {
            assert_eq!(t(-d, 0.0), crate::policy::min_axis_time(d, 10.0, 1.0));
        }
    }

    #[test]
    fn path_lengths() {
        assert_eq!(axis_path(-100.0, 10.0, 10.0, 1.0), 100.0);
        assert_eq!(axis_path(-100.0, -10.0, 10.0, 1.0), 200.0);
        assert_eq!(axis_path(-10.0, 10.0, 10.0, 1.0), 90.0);
        assert_eq!(axis_path(30.0, 0.0, 10.0, 1.0), 30.0);
    }

    proptest! {
        #[test]
        fn time_to_rest_is_bounded_and_mirrored(x in -5000.0..5000.0f64, v in -10.0..10.0f64) {
            let t = axis_time_to_rest(x, v, 10.0, 1.0);
            // Never faster than cruising all the way or than stopping.
            prop_assert!(t >= x.abs() / 10.0 - 1e-9 && t >= v.abs() - 1e-9);
            prop_assert!((t - axis_time_to_rest(-x, -v, 10.0, 1.0)).abs() < 1e-9);
            // Continuous: a metre more or less changes it by a bounded amount.
            let t2 = axis_time_to_rest(x + 1.0, v, 10.0, 1.0);
            prop_assert!((t - t2).abs() < 3.0, "{t} {t2}");
        }
    }

    fn small_set() -> PolicySet {
        let p = Params {
            xy_points: 5,
            vel_points: 5,
            horizon: 6,
            mc_samples: 4,
            ..Params::small_test()
        };
        PolicySet::build(&p, 0.5, 0.75, &|_| {}).unwrap()
    }

    #[test]
    fn reachable_edges_cost_the_flight() {
        let set = small_set();
        // On the waypoint at rest, due in 4 steps: only time, (1 - 0.5) x 20 s.
        let here = DroneState::at_rest([0.0, 0.0]);
        assert!(
            (set.cf_expected_cost(
                &here,
                [0.0, 0.0],
                20.0,
                &EtaForecast::observed(20.0, Some(0.0), 2.5)
            ) - 10.0)
                .abs()
                < 1e-9
        );
        // 200 m away with 30 s (rest to rest needs 28.3 s): 0.5 x 200 m + 0.5 x 30 s.
        let cost = set.cf_expected_cost(
            &here,
            [200.0, 0.0],
            30.0,
            &EtaForecast::observed(30.0, Some(0.0), 2.5),
        );
        assert!((cost - 115.0).abs() < 1e-9, "{cost}");
        assert!(set.reachable_cost_floor(200.0, 30.0) <= cost);
        // A diagonal offset flies the hypotenuse, above the floor of the larger axis.
        let rel = DroneState::at_rest([-150.0, 150.0]);
        assert!(set.reachable_cost(&rel, 30.0) > set.reachable_cost_floor(150.0, 30.0) + 1.0);
    }

    #[test]
    fn a_late_drone_pays_the_flight_and_the_miss() {
        let set = small_set();
        let here = DroneState::at_rest([0.0, 0.0]);
        // 300 m needs 34.6 s, 30 s are left: with an exact ETA the connection is missed for
        // sure, so the cost is the flight until the drone can be there plus phi.
        let target = [300.0, 0.0];
        let need =
            crate::policy::min_axis_time(300.0, set.params().speed_limit, set.params().accel_limit);
        let flight = set.reachable_cost(&here.relative_to(target), need);
        let exact = EtaForecast::observed(30.0, Some(0.0), 2.5);
        let cost = set.cf_expected_cost(&here, target, 30.0, &exact);
        assert!(
            (cost - (flight + set.phi())).abs() < 1e-6 * cost,
            "{cost} {flight}"
        );
        // With a spread of 10 s the car may be late: the miss probability is Phi(4.6 / 10).
        let spread = EtaForecast::observed(30.0, Some(10.0), 2.5);
        let e = set.cf_estimate(&here, target, 30.0, &spread);
        let p = crate::policy::time_dist::normal_cdf((need - 30.0) / 10.0);
        assert!((e.miss - p).abs() < 1e-9, "{} {p}", e.miss);
        assert!((e.flight - flight).abs() < 1e-9);
    }

    #[test]
    fn the_documented_floor_bounds_the_expected_cost() {
        use rand::{Rng, SeedableRng};
        let set = small_set();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for _ in 0..2000 {
            let from = DroneState {
                pos: [rng.random_range(-6e3..6e3), rng.random_range(-6e3..6e3)],
                vel: [rng.random_range(-10.0..10.0), rng.random_range(-10.0..10.0)],
            };
            let to = [rng.random_range(-6e3..6e3), rng.random_range(-6e3..6e3)];
            let tau = rng.random_range(0.0..60.0);
            let axis = (to[0] - from.pos[0]).abs().max((to[1] - from.pos[1]).abs());
            let floor = set.reachable_cost_floor(axis, tau);
            let eta = EtaForecast::observed(tau, Some(rng.random_range(0.0..10.0)), 2.5);
            let cost = set.cf_expected_cost(&from, to, tau, &eta);
            assert!(floor <= cost + 1e-9 * cost.abs(), "{floor} {cost}");
        }
    }
}
