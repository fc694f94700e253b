//! Small CF solves checked against hand-computed values and a naive recursive evaluator.

use super::*;
use crate::dynamics::{DroneModel, DroneState, controls};
use crate::grid::{Grid, drone_grid};
use crate::params::Params;
use approx::assert_relative_eq;

/// The reference small-test sizes without noise, so one sample is exact.
fn noiseless() -> Params {
    Params {
        accel_noise_std: 0.0,
        mc_samples: 1,
        horizon: 3,
        ..Params::small_test()
    }
}

fn spec(p: &Params, alpha: f64, betas: Vec<f64>) -> CfSpec {
    CfSpec {
        out_of_horizon_alpha: alpha,
        alpha,
        time_cost: p.time_coefficient * p.timestep,
        horizon: p.horizon,
        phi: 1000.0,
        phi_beta: 1000.0,
        betas,
    }
}

fn solve_small(p: &Params, s: &CfSpec) -> (Grid, CfSolution) {
    let g = drone_grid(p);
    let m = DroneModel::new(p);
    let t = Transitions::build(&g, &m, &controls(p), p.mc_samples, p.seed, &|_, _| {});
    (g, solve(&t, s, &|_, _| {}))
}

#[test]
fn origin_values_by_hand() {
    // At rest on the target with alpha = 1/2: staying is a hover (0 m flown, 500 energy in the
    // corrected model), 0.5 x 500 + 0.5 x 5 = 252.5 per step and always succeeds; any
    // acceleration leaves at 5 m/s > 4 m/s and fails (1000) at h = 1.
    let p = noiseless();
    let (g, sol) = solve_small(&p, &spec(&p, 0.5, vec![]));
    let n = g.num_vertices();
    let origin = n / 2;
    assert_eq!(g.vertex(origin), [0.0; 4]);
    assert_relative_eq!(f64::from(sol.pre[n + origin]), -252.5, epsilon = 1e-3);
    // h = 2: staying twice costs 505; leaving costs at least 8.75 + 1000 later.
    assert_relative_eq!(f64::from(sol.pre[2 * n + origin]), -505.0, epsilon = 1e-3);
    // Layer 0 is terminal.
    assert!(sol.pre[..n].iter().all(|&v| v == 0.0));
}

/// V_h(s) by direct recursion on the model (no transition table), for the noiseless case.
fn naive(
    p: &Params,
    g: &Grid,
    alpha: f64,
    phi: f64,
    h: usize,
    s: &DroneState,
    memo: &mut Vec<Vec<f64>>,
) -> f64 {
    if h == 0 {
        return 0.0;
    }
    let m = DroneModel::new(p);
    let mut best = f64::NEG_INFINITY;
    for u in controls(p) {
        let next = m.step(s, u);
        let mut q = -(alpha * m.step_energy(s, &next) + (1.0 - alpha) * m.step_time_cost());
        if h == 1 {
            if !m.in_success_set(&next) {
                q -= phi;
            }
        } else {
            if memo[h - 1].is_empty() {
                memo[h - 1] = (0..g.num_vertices())
                    .map(|v| {
                        let x = g.vertex(v);
                        naive(
                            p,
                            g,
                            alpha,
                            phi,
                            h - 1,
                            &DroneState {
                                pos: [x[0], x[1]],
                                vel: [x[2], x[3]],
                            },
                            memo,
                        )
                    })
                    .collect();
            }
            q += g.interpolate(&memo[h - 1], &next.to_point());
        }
        best = best.max(q);
    }
    best
}

#[test]
fn matches_naive_recursion_on_every_vertex() {
    let p = noiseless();
    for alpha in [0.0, 0.3, 1.0] {
        let (g, sol) = solve_small(&p, &spec(&p, alpha, vec![0.5]));
        let n = g.num_vertices();
        let mut memo = vec![Vec::new(); p.horizon + 1];
        for h in 1..=p.horizon {
            for v in 0..n {
                let x = g.vertex(v);
                let s = DroneState {
                    pos: [x[0], x[1]],
                    vel: [x[2], x[3]],
                };
                let want = naive(&p, &g, alpha, 1000.0, h, &s, &mut memo);
                let got = f64::from(sol.pre[h * n + v]);
                assert_relative_eq!(got, want, epsilon = 1e-2, max_relative = 1e-5);
            }
        }
    }
}

#[test]
fn abort_caps_the_beta_values_and_worst_is_the_layer_min() {
    let p = noiseless();
    let (g, sol) = solve_small(&p, &spec(&p, 0.5, vec![0.2, 0.9]));
    let n = g.num_vertices();
    for h in 1..=p.horizon {
        let layer = &sol.pre[h * n..(h + 1) * n];
        let min = layer.iter().map(|&v| f64::from(v)).fold(0.0, f64::min);
        assert_relative_eq!(sol.worst[h], min);
        for (j, beta) in [0.2, 0.9].iter().enumerate() {
            let abort = -(2.5 + beta * sol.worst[h].abs());
            for (v, &pre) in layer.iter().enumerate() {
                let b = f64::from(sol.beta[j][h * n + v]);
                // The beta value is the best of abort and the controls; at h = 1 the controls
                // are exactly the pre-abort ones.
                assert!(b >= abort - 1e-3);
                if h == 1 {
                    assert_relative_eq!(b, abort.max(f64::from(pre)), epsilon = 1e-3);
                }
            }
        }
    }
    // A smaller beta aborts earlier, so its values are never below the larger beta's at h = 1.
    for v in 0..n {
        assert!(sol.beta[0][n + v] >= sol.beta[1][n + v] - 1e-3);
    }
}

#[test]
fn out_of_horizon_has_no_failure_penalty() {
    let p = noiseless();
    let (g, sol) = solve_small(&p, &spec(&p, 0.5, vec![]));
    let n = g.num_vertices();
    let k = p.horizon;
    // Without terminal costs every K-step value is at least -K x (max step cost).
    let m = DroneModel::new(&p);
    let bound = -(k as f64) * (0.5 * m.max_step_energy() + 2.5) - 1e-3;
    assert!(sol.out_of_horizon.iter().all(|&v| f64::from(v) >= bound));
    assert!(
        sol.out_of_horizon
            .iter()
            .zip(&sol.pre[k * n..])
            .all(|(o, p)| o >= p)
    );
}

#[test]
fn infinite_phi_forces_sure_success_or_abort_at_horizon_one() {
    let p = Params {
        mc_samples: 4,
        ..Params::small_test()
    };
    let mut s = spec(&p, 0.5, vec![0.75]);
    s.phi_beta = f64::INFINITY;
    let (g, sol) = solve_small(&p, &s);
    let n = g.num_vertices();
    let abort = -(2.5 + 0.75 * sol.worst[1].abs()) as f32;
    // Far vertices cannot succeed in one step: they take ABORT.
    let corner = 0;
    assert_eq!(sol.beta[0][n + corner], abort);
    assert!(sol.beta[0].iter().all(|v| v.is_finite()));
}

#[test]
fn the_out_of_horizon_lane_can_have_its_own_alpha() {
    // v0.2 solved the out-of-horizon MDP at alpha 0.5 whatever the alpha asked: lane 1 of a
    // solve at alpha 0.2 with out_of_horizon_alpha 0.5 is lane 1 of a solve at 0.5, and the
    // other lanes are those of the solve at 0.2.
    let p = noiseless();
    let mixed = CfSpec {
        out_of_horizon_alpha: 0.5,
        ..spec(&p, 0.2, vec![0.75])
    };
    let (_, sol) = solve_small(&p, &mixed);
    let (_, at_half) = solve_small(&p, &spec(&p, 0.5, vec![0.75]));
    let (_, at_low) = solve_small(&p, &spec(&p, 0.2, vec![0.75]));
    assert_eq!(sol.out_of_horizon, at_half.out_of_horizon);
    assert_ne!(sol.out_of_horizon, at_low.out_of_horizon);
    assert_eq!(sol.pre, at_low.pre);
    assert_eq!(sol.beta, at_low.beta);
}
