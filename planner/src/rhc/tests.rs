use super::*;
use crate::dynamics::DroneModel;

fn paper() -> (Params, RhcConfig) {
    let p = Params::paper();
    let c = RhcConfig::new(&p, 0.5);
    (p, c)
}

/// The planned trajectory follows the exact double integrator from the start state and keeps
/// the per-axis control and speed bounds.
fn check_dynamics(c: &RhcConfig, start: &DroneState, sol: &RhcSolution) {
    let model = DroneModel::new(&Params::paper());
    let mut s = *start;
    assert_eq!(sol.controls.len(), sol.steps);
    assert_eq!(sol.states.len(), sol.steps);
    for (u, next) in sol.controls.iter().zip(&sol.states) {
        for i in 0..2 {
            assert!(u[i].abs() <= c.accel_limit + 1e-9, "control {u:?}");
            assert!(next.vel[i].abs() <= c.speed_limit + 1e-4, "speed {next:?}");
        }
        let want = model.step(&s, *u);
        for i in 0..2 {
            // Clarabel's 1e-6 tolerance without iterative refinement: sub-millimetre.
            assert!(
                (want.pos[i] - next.pos[i]).abs() < 1e-3,
                "{want:?} {next:?}"
            );
            assert!(
                (want.vel[i] - next.vel[i]).abs() < 1e-4,
                "{want:?} {next:?}"
            );
        }
        s = *next;
    }
}

#[test]
fn connection_reaches_the_boarding_set_on_time_within_bounds() {
    let (_, c) = paper();
    let mut rhc = Rhc::new(c);
    let start = DroneState {
        pos: [100.0, -50.0],
        vel: [-3.0, 2.0],
    };
    let target = [500.0, 200.0];
    let sol = rhc.solve(&start, target, Some(72.0)).unwrap();
    assert_eq!(sol.steps, 14);
    assert!(!sol.capped);
    check_dynamics(&c, &start, &sol);
    let end = sol.states.last().unwrap();
    let rel = end.relative_to(target);
    assert!(
        rel.pos[0].hypot(rel.pos[1]) <= 0.5 * c.board_radius + 1e-3,
        "{end:?}"
    );
    assert!(end.speed() <= 0.5 * c.board_speed + 1e-3, "{end:?}");
    assert!(sol.terminal_slack.0.max(sol.terminal_slack.1) < 1e-4);
    // Energy: the flight is close to the straight line from the start.
    let flown: f64 = std::iter::once(start)
        .chain(sol.states.iter().copied())
        .collect::<Vec<_>>()
        .windows(2)
        .map(|w| crate::dynamics::distance(w[0].pos, w[1].pos))
        .sum();
    let straight = crate::dynamics::distance(start.pos, target);
    assert!(flown < 1.1 * straight, "{flown} vs {straight}");
}

#[test]
fn an_unreachable_connection_uses_the_slack_not_an_error() {
    let (_, c) = paper();
    let mut rhc = Rhc::new(c);
    let start = DroneState::at_rest([0.0, 0.0]);
    // 2 km in 30 s cannot be flown: the terminal set is violated, reported, and the drone
    // still heads there at full acceleration.
    let sol = rhc.solve(&start, [2000.0, 0.0], Some(30.0)).unwrap();
    check_dynamics(&c, &start, &sol);
    assert!(sol.terminal_slack.0 > 1000.0, "{:?}", sol.terminal_slack);
    assert!(
        (sol.accel[0] - c.accel_limit).abs() < 1e-3,
        "{:?}",
        sol.accel
    );
}

#[test]
fn capped_horizons_keep_the_target_reachable() {
    let (_, c) = paper();
    let mut rhc = Rhc::new(c);
    let start = DroneState::at_rest([0.0, 0.0]);
    // 3 km due in 400 s: 80 steps, capped at 20; after them at most (300 s - 10 s) x 10 m/s
    // may remain per axis.
    let sol = rhc.solve(&start, [3000.0, 0.0], Some(400.0)).unwrap();
    assert!(sol.capped);
    assert_eq!(sol.steps, c.max_steps);
    check_dynamics(&c, &start, &sol);
    let end = sol.states.last().unwrap();
    assert!(3000.0 - end.pos[0] <= 10.0 * 290.0 + 1e-3, "{end:?}");
    assert!(end.pos[0] > 0.0);
    // The goal flight, capped, makes the most progress it can: 20 steps from rest at 1 m/s^2
    // and 10 m/s cover 950 m.
    let sol = rhc.solve(&start, [5000.0, 0.0], None).unwrap();
    assert!(sol.capped);
    check_dynamics(&c, &start, &sol);
    let end = sol.states.last().unwrap();
    assert!(end.pos[0] > 900.0, "{end:?}");
}

#[test]
fn the_goal_flight_ends_at_rest_on_the_goal() {
    let (_, c) = paper();
    let mut rhc = Rhc::new(c);
    let start = DroneState {
        pos: [0.0, 0.0],
        vel: [5.0, 0.0],
    };
    let goal = [150.0, 40.0];
    let sol = rhc.solve(&start, goal, None).unwrap();
    assert!(!sol.capped);
    check_dynamics(&c, &start, &sol);
    let end = sol.states.last().unwrap().relative_to(goal);
    assert!(
        end.pos[0].hypot(end.pos[1]) < 0.5 * c.board_radius + 1e-3,
        "{end:?}"
    );
}

#[test]
fn the_v02_formulation_flies_toward_the_target() {
    let p = Params {
        fidelity: Fidelity::DreamrV02,
        ..Params::paper()
    };
    let c = RhcConfig::new(&p, 0.5);
    assert_eq!(c.formulation, RhcFormulation::DreamrV02);
    let mut rhc = Rhc::new(c);
    let start = DroneState::at_rest([0.0, 0.0]);
    // N = min(20, round(47 / 5)) = 9.
    let sol = rhc.solve(&start, [0.0, -400.0], Some(47.0)).unwrap();
    assert_eq!(sol.steps, 9);
    check_dynamics(&c, &start, &sol);
    assert!(sol.accel[1] < -0.9, "{:?}", sol.accel);
    let sol = rhc.solve(&start, [0.0, -400.0], None).unwrap();
    assert_eq!(sol.steps, 20);
}

#[test]
fn repeated_solves_are_identical() {
    let (_, c) = paper();
    let mut a = Rhc::new(c);
    let mut b = Rhc::new(c);
    let s = DroneState {
        pos: [10.0, 20.0],
        vel: [1.0, -1.0],
    };
    let x = a.solve(&s, [800.0, -300.0], Some(150.0)).unwrap();
    // Another problem in between must leave no trace in the reused structure.
    let _ = a.solve(&s, [-50.0, 70.0], Some(150.0)).unwrap();
    let y = a.solve(&s, [800.0, -300.0], Some(150.0)).unwrap();
    let z = b.solve(&s, [800.0, -300.0], Some(150.0)).unwrap();
    assert_eq!(x, y);
    assert_eq!(x, z);
}

#[test]
fn bad_input_is_an_error_and_the_fallback_brakes() {
    let (_, c) = paper();
    let mut rhc = Rhc::new(c);
    let s = DroneState {
        pos: [f64::NAN, 0.0],
        vel: [0.0, 0.0],
    };
    assert_eq!(
        rhc.solve(&s, [1.0, 1.0], Some(20.0)),
        Err(RhcError::BadInput)
    );
    // Heading at full speed to a target 20 m ahead: brake.
    let fast = DroneState {
        pos: [0.0, 0.0],
        vel: [10.0, 0.0],
    };
    let u = fallback_control(&c, &fast, [20.0, 0.0]);
    assert!(u[0] < -0.5 * c.accel_limit, "{u:?}");
    // Far behind at rest: full acceleration toward it.
    let u = fallback_control(&c, &DroneState::at_rest([0.0, 0.0]), [-900.0, 0.0]);
    assert_eq!(u, [-c.accel_limit, 0.0]);
}
