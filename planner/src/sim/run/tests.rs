//! The episode loop's live settings on scripted feeds: which car a cooperative pickup asks,
//! an interrupt, a ridden car renamed.

use super::*;
use crate::dynamics::DroneState;
use crate::feed::{CarInfo, VecFeed, Waypoint};
use crate::params::Params;
use crate::sim::BoardingTarget;
use rand::SeedableRng;

/// A feed that keeps every request it is sent.
struct Recording {
    inner: VecFeed,
    requests: Vec<FeedRequest>,
}

impl TransitFeed for Recording {
    fn epoch_duration(&self) -> f64 {
        self.inner.epoch_duration()
    }
    fn next_epoch(&mut self) -> Result<Option<Epoch>, FeedError> {
        self.inner.next_epoch()
    }
    fn request(&mut self, request: FeedRequest) {
        self.requests.push(request);
    }
}

/// Hovers in place and names a fixed boarding target.
struct Hovering(Option<BoardingTarget>);

impl Agent for Hovering {
    fn observe(&mut self, _epoch: &Epoch) {}
    fn act(&mut self, _drone: &DroneState, _riding: Option<&str>) -> Action {
        Action::Accel([0.0, 0.0])
    }
    fn boarding_target(&self) -> Option<BoardingTarget> {
        self.0.clone()
    }
}

/// Two cars whose next waypoint (id 1) is 5 m from the drone, due in 7 s, then one further on.
fn two_cars(time: f64) -> Epoch {
    let car = |id: &str, y: f64| CarInfo {
        id: id.into(),
        pos: [-100.0, y],
        route: Some(vec![
            Waypoint {
                id: 1,
                pos: [5.0, y],
                eta: 7.0,
            },
            Waypoint {
                id: 2,
                pos: [300.0, y],
                eta: 40.0,
            },
        ]),
        track: vec![],
    };
    Epoch {
        index: (time / 5.0) as u32,
        time,
        cars: vec![car("a", 0.0), car("b", 3.0)],
    }
}

/// Runs the loop for at most `max_steps` epochs with a hovering agent naming `target`; the
/// outcome and the requests the feed received.
fn run(
    epochs: Vec<Epoch>,
    target: Option<BoardingTarget>,
    max_steps: u32,
    pickup: bool,
    interrupt: Option<&'static AtomicBool>,
) -> (EpisodeOutcome, Vec<FeedRequest>) {
    let p = Params::paper();
    let mut feed = Recording {
        inner: VecFeed::new(epochs, 5.0),
        requests: Vec::new(),
    };
    let setup = EpisodeSetup {
        start: [0.0, 0.0],
        max_steps,
        trace: false,
    };
    let live = LiveSetup {
        pickup,
        interrupt,
        ..LiveSetup::default()
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let (model, rules) = (DroneModel::new(&p), SimRules::new(&p));
    let rules = rules.with_goal([2000.0, 0.0]);
    let out = run_loop(
        &mut Hovering(target),
        &mut feed,
        &setup,
        &live,
        &model,
        &rules,
        &mut rng,
        &mut NoObserver,
    )
    .unwrap();
    (out, feed.requests)
}

fn pickups(target: Option<BoardingTarget>) -> Vec<FeedRequest> {
    run(vec![two_cars(0.0), two_cars(5.0)], target, 1, true, None).1
}

fn pickup(car: &str, waypoint: u32) -> FeedRequest {
    FeedRequest::Pickup {
        car: car.into(),
        waypoint,
    }
}

#[test]
fn the_pickup_asks_the_car_the_agent_means_to_board() {
    let target = BoardingTarget {
        car: "b".into(),
        waypoint: 1,
    };
    assert_eq!(pickups(Some(target)), [pickup("b", 1)]);
}

#[test]
fn no_pickup_for_a_target_out_of_reach() {
    // The agent means to board b at its far waypoint: nothing is due where the drone hovers.
    let target = BoardingTarget {
        car: "b".into(),
        waypoint: 2,
    };
    assert_eq!(pickups(Some(target)), []);
}

#[test]
fn without_a_target_every_car_due_here_is_asked() {
    assert_eq!(pickups(None), [pickup("a", 1), pickup("b", 1)]);
}

#[test]
fn an_interrupt_ends_the_run_with_its_error_and_what_was_done() {
    static STOP: AtomicBool = AtomicBool::new(true);
    let epochs = vec![two_cars(0.0), two_cars(5.0), two_cars(10.0)];
    let (out, _) = run(epochs, None, 2, false, Some(&STOP));
    assert!(matches!(out.ended_by, Some(EpisodeEnd::Interrupted)));
    assert_eq!(
        out.ended_by.map(|e| e.to_string()).as_deref(),
        Some(INTERRUPTED)
    );
    assert_eq!(out.log.metrics.steps, 0);
    assert_eq!(out.log.path.len(), 1, "epoch 0 is kept");
}

/// A feed whose car "a" continues as "a~1" after epoch 1 (a reroute), reporting the rename.
struct Renaming {
    inner: VecFeed,
    served: u32,
}

impl TransitFeed for Renaming {
    fn epoch_duration(&self) -> f64 {
        5.0
    }
    fn next_epoch(&mut self) -> Result<Option<Epoch>, FeedError> {
        self.served += 1;
        self.inner.next_epoch()
    }
    fn take_renames(&mut self) -> Vec<(String, String)> {
        if self.served == 3 {
            vec![("a".into(), "a~1".into())]
        } else {
            Vec::new()
        }
    }
}

/// Boards "a" at once, then stays.
#[derive(Debug)]
struct Rider;

impl Agent for Rider {
    fn observe(&mut self, _epoch: &Epoch) {}
    fn act(&mut self, _drone: &DroneState, riding: Option<&str>) -> Action {
        match riding {
            Some(_) => Action::Stay,
            None => Action::Board("a".into()),
        }
    }
}

#[test]
fn a_ridden_car_renamed_by_the_feed_keeps_its_drone() {
    let at = |id: &str, x: f64, t: f64| Epoch {
        index: (t / 5.0) as u32,
        time: t,
        cars: vec![CarInfo {
            id: id.into(),
            pos: [x, 0.0],
            route: None,
            track: vec![crate::feed::TrackPoint {
                time: t,
                pos: [x, 0.0],
            }],
        }],
    };
    let epochs = vec![
        at("a", 0.0, 0.0),
        at("a", 0.0, 5.0),
        at("a~1", 50.0, 10.0),
        at("a~1", 100.0, 15.0),
    ];
    let mut feed = Renaming {
        inner: VecFeed::new(epochs, 5.0),
        served: 0,
    };
    let p = Params::paper();
    let (model, rules) = (DroneModel::new(&p), SimRules::new(&p));
    let setup = EpisodeSetup {
        start: [0.0, 0.0],
        max_steps: 3,
        trace: true,
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let out = run_loop(
        &mut Rider,
        &mut feed,
        &setup,
        &LiveSetup::default(),
        &model,
        &rules.with_goal([5000.0, 0.0]),
        &mut rng,
        &mut NoObserver,
    )
    .unwrap();
    let log = out.log;
    assert_eq!(log.cars_lost, 0, "{:?}", log.trace);
    assert_eq!(log.rides.len(), 1);
    assert_eq!(log.rides[0].distance, 100.0);
    assert_eq!(log.trace.last().and_then(|r| r.car.as_deref()), Some("a~1"));
}

/// Replans every second step and flies to board car `a`, then `b` from the third step.
struct Replanning(u32);

impl Agent for Replanning {
    fn observe(&mut self, _epoch: &Epoch) {}
    fn act(&mut self, _drone: &DroneState, _riding: Option<&str>) -> Action {
        self.0 += 1;
        Action::Accel([0.0, 0.0])
    }
    fn counters(&self) -> crate::sim::AgentCounters {
        crate::sim::AgentCounters {
            replans: self.0.div_ceil(2),
            ..Default::default()
        }
    }
    fn plan_legs(&self) -> Vec<crate::feed::PlanLeg> {
        let x = f64::from(self.counters().replans);
        vec![crate::feed::PlanLeg {
            ride: false,
            points: vec![[0.0, 0.0], [x, 0.0]],
            along: None,
        }]
    }
    fn boarding_target(&self) -> Option<BoardingTarget> {
        let car = if self.0 < 3 { "a" } else { "b" };
        Some(BoardingTarget {
            car: car.into(),
            waypoint: 2,
        })
    }
}

#[test]
fn a_shown_drone_sends_its_position_every_epoch_and_its_plan_and_focus_when_they_change() {
    let p = Params::paper();
    let epochs = (0..6).map(|k| two_cars(5.0 * f64::from(k))).collect();
    let mut feed = Recording {
        inner: VecFeed::new(epochs, 5.0),
        requests: Vec::new(),
    };
    let setup = EpisodeSetup {
        start: [0.0, 0.0],
        max_steps: 4,
        trace: false,
    };
    let live = LiveSetup {
        show_drone: true,
        ..LiveSetup::default()
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let (model, rules) = (DroneModel::new(&p), SimRules::new(&p));
    let rules = rules.with_goal([2000.0, 0.0]);
    let mut agent = Replanning(0);
    run_loop(
        &mut agent,
        &mut feed,
        &setup,
        &live,
        &model,
        &rules,
        &mut rng,
        &mut NoObserver,
    )
    .unwrap();
    let plan = |x: f64| {
        FeedRequest::Plan(vec![crate::feed::PlanLeg {
            ride: false,
            points: vec![[0.0, 0.0], [x, 0.0]],
            along: None,
        }])
    };
    let focus = |car: &str| {
        FeedRequest::Focus(Some(crate::feed::Focus {
            car: car.into(),
            riding: false,
        }))
    };
    let here = FeedRequest::DronePosition([0.0, 0.0]);
    // Steps 1..4 have replan counts 1, 1, 2, 2 and targets a, a, b, b.
    let expected = [
        here.clone(),
        plan(1.0),
        focus("a"),
        here.clone(),
        here.clone(),
        plan(2.0),
        focus("b"),
        here,
    ];
    // The drone drifts with the noise: its positions are compared by kind only.
    let got: Vec<FeedRequest> = feed
        .requests
        .into_iter()
        .map(|r| match r {
            FeedRequest::DronePosition(_) => FeedRequest::DronePosition([0.0, 0.0]),
            r => r,
        })
        .collect();
    assert_eq!(got, expected);
}
