//! Policy-set tests on the small parameter sets: files, cache, fidelity switches, actions.

use super::*;
use crate::dynamics::DroneState;
use crate::params::Fidelity;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn small() -> Params {
    Params {
        xy_points: 5,
        vel_points: 5,
        horizon: 6,
        mc_samples: 4,
        ..Params::small_test()
    }
}

#[test]
fn file_round_trip_is_exact() {
    let p = small();
    let set = PolicySet::build(&p, 0.5, 0.75, &|_| {}).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.dpol");
    set.save(&path).unwrap();
    let back = PolicySet::load(&path, &p, 0.5, 0.75).unwrap();
    assert_eq!(set.raw_values(), back.raw_values());
    assert_eq!(set.worst(), back.worst());
    assert_eq!(set.phi(), back.phi());
    assert_eq!(back.to_bytes(), set.to_bytes());
}

#[test]
fn files_of_other_parameters_are_refused() {
    let p = small();
    let set = PolicySet::build(&p, 0.5, 0.75, &|_| {}).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.dpol");
    set.save(&path).unwrap();
    let other = Params {
        mc_samples: 3,
        ..p.clone()
    };
    let err = PolicySet::load(&path, &other, 0.5, 0.75).unwrap_err();
    assert!(matches!(err, PolicyError::Mismatch { .. }), "{err}");
    assert!(err.fix().contains("dreamr policies build"), "{}", err.fix());
    let err = PolicySet::load(&path, &p, 0.25, 0.75).unwrap_err();
    assert!(err.to_string().contains("alpha 0.5"), "{err}");
    // Online-only parameters may differ.
    let tuned = Params {
        car_time_std: 1.0,
        ..p.clone()
    };
    PolicySet::load(&path, &tuned, 0.5, 0.75).unwrap();
}

#[test]
fn corrupted_and_foreign_files_are_refused() {
    let p = small();
    let set = PolicySet::build(&p, 0.5, 0.75, &|_| {}).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.dpol");
    let mut bytes = set.to_bytes();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 1;
    std::fs::write(&path, &bytes).unwrap();
    let err = PolicySet::load(&path, &p, 0.5, 0.75).unwrap_err();
    assert!(err.to_string().contains("checksum"), "{err}");
    std::fs::write(&path, &bytes[..100]).unwrap();
    assert!(PolicySet::load(&path, &p, 0.5, 0.75).is_err());
    std::fs::write(&path, b"hello").unwrap();
    let err = PolicySet::load(&path, &p, 0.5, 0.75).unwrap_err();
    assert!(
        err.to_string().contains("not a dreamr policy file"),
        "{err}"
    );
}

#[test]
fn cache_solves_once_and_stores_every_beta() {
    let p = Params {
        betas: vec![0.35, 0.95],
        ..small()
    };
    let dir = tempfile::tempdir().unwrap();
    let cache = PolicyCache::new(dir.path());
    let calls = std::cell::Cell::new(0usize);
    let a = cache
        .get(&p, 0.5, 0.75, &|_| calls.set(calls.get() + 1))
        .unwrap();
    assert!(calls.get() > 0);
    for b in [0.35, 0.75, 0.95] {
        assert!(cache.contains(&p, 0.5, b), "beta {b} not cached");
    }
    calls.set(0);
    let again = cache
        .get(&p, 0.5, 0.95, &|_| calls.set(calls.get() + 1))
        .unwrap();
    assert_eq!(calls.get(), 0, "a cached set must not be solved again");
    assert_eq!(again.beta(), 0.95);
    assert_eq!(
        a.raw_values().1,
        again.raw_values().1,
        "the pre-abort solve is shared"
    );
}

#[test]
fn invalid_weights_are_refused() {
    let err = PolicySet::build(&small(), 1.5, 0.5, &|_| {}).unwrap_err();
    assert!(err.to_string().contains("alpha"), "{err}");
}

#[test]
fn board_missed_and_ride_rules() {
    let p = small();
    let set = PolicySet::build(&p, 0.5, 0.75, &|_| {}).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let on = DroneState::at_rest([100.0, 100.0]);
    assert_eq!(
        set.cf_action(&on, [110.0, 100.0], 3.0, None, &mut rng),
        CfAction::Board
    );
    assert_eq!(
        set.cf_action(&on, [500.0, 100.0], 3.0, None, &mut rng),
        CfAction::Missed
    );
    assert_eq!(set.ride_action(4.0, None, &mut rng), RideAction::Alight);
    assert_eq!(set.ride_action(40.0, None, &mut rng), RideAction::Stay);
    assert_eq!(set.ride_action(1e4, None, &mut rng), RideAction::Stay);
}

#[test]
fn fidelity_changes_the_time_terms_and_feasibility() {
    let c = PolicySet::build(&small(), 0.75, 0.75, &|_| {}).unwrap();
    let r = PolicySet::build(
        &Params {
            fidelity: Fidelity::DreamrV02,
            ..small()
        },
        0.75,
        0.75,
        &|_| {},
    )
    .unwrap();
    assert!((c.ride_edge_cost(100.0) - 25.0).abs() < 1e-9);
    assert!((r.ride_edge_cost(100.0) - 100.0).abs() < 1e-9);
    assert!((c.heuristic(3500.0) - 25.0).abs() < 1e-9);
    assert!((r.heuristic(3500.0) - 100.0).abs() < 1e-9);
    // 1 km along one axis in 115 s: v0.2's 10 m/s x 115 s > 1.1 km passes, the per-axis
    // rest-to-rest time (110 s) x 1.1 does not; 1 km diagonally in 115 s passes both per-axis
    // tests, 105 s neither.
    assert!(r.flight_edge_feasible([0.0, 0.0], 0.0, [1000.0, 0.0], 115.0));
    assert!(!r.flight_edge_feasible([0.0, 0.0], 0.0, [1000.0, 0.0], 105.0));
    assert!(!c.flight_edge_feasible([0.0, 0.0], 0.0, [1000.0, 0.0], 115.0));
    assert!(c.flight_edge_feasible([0.0, 0.0], 0.0, [1000.0, 0.0], 125.0));
    // Both re-solve beta with the finite phi (v0.2's combined script).
    assert!(r.phi_beta().is_finite() && r.phi_beta() == r.phi());
    assert!(c.phi_beta().is_finite());
    let eta = crate::policy::EtaForecast::observed(10.0, None, 2.5);
    assert!(!r.cf_edge_rejected(&DroneState::at_rest([0.0, 0.0]), [4000.0, 0.0], 10.0, &eta));
    assert!(c.cf_edge_rejected(&DroneState::at_rest([0.0, 0.0]), [4000.0, 0.0], 10.0, &eta));
}

#[test]
fn v02_abort_at_horizon_one_and_no_abort_beyond_the_horizon() {
    let p = Params {
        fidelity: Fidelity::DreamrV02,
        ..small()
    };
    let set = PolicySet::build(&p, 0.5, 0.75, &|_| {}).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    // 1 km away with one step left: every control fails and pays phi, more than ABORT's
    // beta |worst(1)|, so ABORT wins.
    let far = DroneState::at_rest([1000.0, 0.0]);
    let q = set.cf_mixture_q(&far, &TimeDist::exact(p.horizon, 1.0, 0.0), &mut rng);
    let abort = q[q.len() - 1];
    assert!(abort.is_finite());
    assert!(q[..q.len() - 1].iter().all(|v| *v < abort));
    assert_eq!(
        set.cf_action(&far, [0.0, 0.0], 5.0, Some(0.0), &mut rng),
        CfAction::Abort
    );
    // With mass beyond the horizon ABORT is impossible in the reference.
    let beyond = TimeDist::exact(p.horizon, p.horizon as f64 - 0.5, 1.0);
    assert!(beyond.beyond() > 0.0);
    let q = set.cf_mixture_q(&far, &beyond, &mut rng);
    assert_eq!(q[q.len() - 1], f64::NEG_INFINITY);
    // Corrected: ABORT beyond the horizon costs as at K.
    let c = PolicySet::build(&small(), 0.5, 0.75, &|_| {}).unwrap();
    assert!(
        c.cf_mixture_q(&far, &beyond, &mut rng)
            .last()
            .is_some_and(|v| v.is_finite())
    );
}

#[test]
fn v02_ride_follows_the_mixture_and_uf_edges_add_the_bonus() {
    let p = Params {
        fidelity: Fidelity::DreamrV02,
        car_time_std: 0.0,
        ..small()
    };
    let set = PolicySet::build(&p, 0.5, 0.75, &|_| {}).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    // One step (5 s) before the alight ETA, the riding MDP hops off; two steps before, it stays;
    // beyond the horizon v0.2's terminal-cost-free values hop off at once (bug 14.4).
    assert_eq!(set.ride_action(5.0, None, &mut rng), RideAction::Alight);
    assert_eq!(set.ride_action(10.0, None, &mut rng), RideAction::Stay);
    assert_eq!(set.ride_action(1e4, None, &mut rng), RideAction::Alight);
    let at_goal = DroneState::at_rest([0.0, 0.0]);
    assert!((set.uf_edge_cost(&at_goal, [0.0, 0.0]) - 10000.0).abs() < 1e-6);
    assert!((set.ride_value(3) + 15.0).abs() < 1e-12);
}

#[test]
fn v02_switches_follow_the_v02_notes() {
    let v02 = Params {
        fidelity: Fidelity::DreamrV02,
        ..small()
    };
    let c = small();
    // Event-only replanning, 1 x the boarding radius, the out-of-horizon solve at alpha 0.5.
    assert_eq!(v02.default_replan_period(), None);
    assert_eq!(c.default_replan_period(), Some(50.0));
    assert_eq!(crate::sim::SimRules::new(&v02).board_radius_mult, 1.0);
    assert_eq!(crate::sim::SimRules::new(&c).board_radius_mult, 2.0);
    assert_eq!(v02.out_of_horizon_alpha(0.9), 0.5);
    assert_eq!(c.out_of_horizon_alpha(0.9), 0.9);
    // UF by LAVI's plain sweeps, capped at v0.2's 100 whatever `uf_max_sweeps` says.
    let p = Params {
        uf_max_sweeps: 500,
        uf_tolerance: 1e-12,
        ..v02
    };
    let set = PolicySet::build(&p, 0.5, 0.75, &|_| {}).unwrap();
    assert!(set.stats().uf_sweeps <= crate::mdp::uf::LAVI_V02_SWEEPS);
}
