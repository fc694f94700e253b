//! Simulator rules: boarding (reference peek and sub-epoch tracks), riding, costs, time.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::feed::{CarInfo, TrackPoint, VecFeed, Waypoint};

fn car_at(id: &str, pos: Vec2) -> CarInfo {
    CarInfo {
        id: id.into(),
        pos,
        route: Some(vec![Waypoint {
            id: 1,
            pos,
            eta: 1e6,
        }]),
        track: vec![],
    }
}

fn epoch(index: u32, cars: Vec<CarInfo>) -> Epoch {
    Epoch {
        index,
        time: 5.0 * index as f64,
        cars,
    }
}

fn setup() -> (DroneModel, SimRules, ChaCha8Rng) {
    let p = Params::paper();
    (
        DroneModel::new(&p),
        SimRules::new(&p).with_goal([1e5, 1e5]),
        ChaCha8Rng::seed_from_u64(3),
    )
}

/// Plays a fixed list of actions, then holds; remembers the epochs it saw.
struct Script {
    actions: Vec<Action>,
    seen: Vec<u32>,
    seen_when_acting: Vec<u32>,
}

impl Agent for Script {
    fn observe(&mut self, epoch: &Epoch) {
        self.seen.push(epoch.index);
    }
    fn act(&mut self, _d: &DroneState, _r: Option<&str>) -> Action {
        self.seen_when_acting.push(*self.seen.last().unwrap());
        if self.actions.is_empty() {
            Action::HOLD
        } else {
            self.actions.remove(0)
        }
    }
}

#[test]
fn reference_rule_peeks_one_epoch_ahead_without_showing_the_agent() {
    let (model, rules, mut rng) = setup();
    // The car is far at epochs 0 and 1 and passes over the drone at epoch 2.
    let eps = vec![
        epoch(0, vec![car_at("c", [-500.0, 0.0])]),
        epoch(1, vec![car_at("c", [-200.0, 0.0])]),
        epoch(2, vec![car_at("c", [10.0, 0.0])]),
        epoch(3, vec![car_at("c", [300.0, 0.0])]),
    ];
    let mut agent = Script {
        actions: vec![Action::Board("c".into()), Action::Stay],
        seen: vec![],
        seen_when_acting: vec![],
    };
    let setup = EpisodeSetup {
        start: [0.0, 0.0],
        max_steps: 3,
        trace: true,
    };
    let res = run_episode(
        &mut agent,
        &mut VecFeed::new(eps, 5.0),
        &setup,
        &model,
        &rules,
        &mut rng,
    )
    .unwrap();
    assert_eq!(res.metrics.hops_attempted, 1);
    assert_eq!(res.metrics.hops_successful, 1);
    assert_eq!(res.trace[0].event, StepEvent::Boarded);
    // Boarded at the car's epoch-1 position, then carried along.
    assert_eq!(res.trace[0].pos, [-200.0, 0.0]);
    assert_eq!(res.trace[1].pos, [10.0, 0.0]);
    assert_eq!(res.trace[1].car.as_deref(), Some("c"));
    // The agent acted on epoch 0, then 1, then 2: never on an epoch the simulator peeked at.
    assert_eq!(agent.seen_when_acting, [0, 1, 2]);
    assert_eq!(
        res.metrics.energy, 0.0,
        "boarding and riding cost no energy"
    );
}

#[test]
fn track_points_decide_boarding_when_present() {
    let (model, rules, mut rng) = setup();
    let prev = epoch(0, vec![car_at("c", [-60.0, 0.0])]);
    let mut c = car_at("c", [60.0, 0.0]);
    // The track passes 40 m away: too far, although the end positions alone are farther still.
    c.track = vec![
        TrackPoint {
            time: 2.5,
            pos: [0.0, 40.0],
        },
        TrackPoint {
            time: 5.0,
            pos: [60.0, 0.0],
        },
    ];
    let cur = Epoch {
        index: 1,
        time: 5.0,
        cars: vec![c.clone()],
    };
    // Without a track the peek at a close next epoch would have allowed it.
    let next = epoch(2, vec![car_at("c", [1.0, 0.0])]);
    let mut d = Drone::at_rest([0.0, 0.0]);
    let v = StepView {
        prev: &prev,
        cur: &cur,
        next: Some(&next),
    };
    assert_eq!(
        step(
            &mut d,
            &Action::Board("c".into()),
            &v,
            &model,
            &rules,
            &mut rng
        )
        .event,
        StepEvent::BoardFailed
    );
    c.track[0].pos = [0.0, 20.0];
    let cur = Epoch {
        index: 1,
        time: 5.0,
        cars: vec![c],
    };
    let v = StepView {
        prev: &prev,
        cur: &cur,
        next: None,
    };
    assert_eq!(
        step(
            &mut d,
            &Action::Board("c".into()),
            &v,
            &model,
            &rules,
            &mut rng
        )
        .event,
        StepEvent::Boarded
    );
}

#[test]
fn boarding_needs_low_speed_and_failure_rules_differ() {
    let p = Params::paper();
    let (model, _, mut rng) = setup();
    let e = epoch(0, vec![car_at("c", [0.0, 0.0])]);
    let v = StepView {
        prev: &e,
        cur: &e,
        next: None,
    };
    let fast = Drone {
        state: DroneState {
            pos: [0.0, 0.0],
            vel: [5.0, 0.0],
        },
        riding: None,
    };
    let reference = SimRules::new(&Params {
        fidelity: Fidelity::DreamrV02,
        ..p.clone()
    });
    let mut d = fast.clone();
    let out = step(
        &mut d,
        &Action::Board("c".into()),
        &v,
        &model,
        &reference,
        &mut rng,
    );
    assert_eq!((out.event, out.energy), (StepEvent::BoardFailed, 0.0));
    assert_eq!(d, fast, "the reference freezes the drone");
    let mut d = fast.clone();
    let out = step(
        &mut d,
        &Action::Board("c".into()),
        &v,
        &model,
        &SimRules::new(&p),
        &mut rng,
    );
    assert_eq!(out.event, StepEvent::BoardFailed);
    assert!(
        out.energy > 0.0 && d.state.pos[0] > 20.0,
        "corrected: the drone keeps flying"
    );
}

#[test]
fn alight_and_invalid_actions() {
    let (model, rules, mut rng) = setup();
    let e = epoch(1, vec![car_at("c", [100.0, 50.0])]);
    let v = StepView {
        prev: &e,
        cur: &e,
        next: None,
    };
    let mut d = Drone {
        state: DroneState::at_rest([90.0, 50.0]),
        riding: Some("c".into()),
    };
    assert_eq!(
        step(&mut d, &Action::Alight, &v, &model, &rules, &mut rng).event,
        StepEvent::Alighted
    );
    assert_eq!(d, Drone::at_rest([100.0, 50.0]));
    let out = step(&mut d, &Action::Stay, &v, &model, &rules, &mut rng);
    assert_eq!(
        (out.event, out.energy, out.time_cost),
        (StepEvent::Invalid, 0.0, 5.0)
    );
    let mut d = Drone {
        state: DroneState::at_rest([0.0, 0.0]),
        riding: Some("gone".into()),
    };
    assert_eq!(
        step(&mut d, &Action::Stay, &v, &model, &rules, &mut rng).event,
        StepEvent::CarLost
    );
    assert_eq!(d.riding, None);
}

proptest::proptest! {
    #[test]
    fn the_simulator_conserves_time_and_costs(seed in 0u64..200, n in 1usize..40) {
        let (model, rules, mut rng) = setup();
        let mut arng = ChaCha8Rng::seed_from_u64(seed);
        let actions: Vec<Action> = (0..n).map(|_| match rand::Rng::random_range(&mut arng, 0..5) {
            0 => Action::Board("c".into()),
            1 => Action::Stay,
            2 => Action::Alight,
            _ => Action::Accel([rand::Rng::random_range(&mut arng, -1.0..1.0), rand::Rng::random_range(&mut arng, -1.0..1.0)]),
        }).collect();
        let eps: Vec<Epoch> = (0..=n as u32 + 1).map(|k| epoch(k, vec![car_at("c", [3.0 * k as f64, 0.0])])).collect();
        let mut agent = Script { actions, seen: vec![], seen_when_acting: vec![] };
        let setup = EpisodeSetup { start: [0.0, 0.0], max_steps: n as u32, trace: true };
        let r = run_episode(&mut agent, &mut VecFeed::new(eps, 5.0), &setup, &model, &rules, &mut rng).unwrap();
        let m = r.metrics;
        proptest::prop_assert_eq!(m.steps as usize, n);
        proptest::prop_assert_eq!(r.trace.len(), n);
        proptest::prop_assert!((m.time - 5.0 * n as f64).abs() < 1e-9);
        proptest::prop_assert!((m.time_cost - 5.0 * n as f64).abs() < 1e-9);
        proptest::prop_assert!((m.cost - m.energy - m.time_cost).abs() < 1e-9);
        proptest::prop_assert!(m.energy + 1e-9 >= m.distance_flown);
        proptest::prop_assert!(m.hops_successful <= m.hops_attempted);
        for (k, row) in r.trace.iter().enumerate() {
            proptest::prop_assert_eq!(row.epoch as usize, k + 1);
        }
    }
}
