//! The co-simulation loop on scripted feeds: which car a cooperative pickup asks.

use super::*;
use dreamr_planner::dynamics::DroneState;
use dreamr_planner::feed::{CarInfo, FeedError, VecFeed, Waypoint};
use dreamr_planner::params::Params;
use dreamr_planner::sim::BoardingTarget;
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
) -> (CosimOutcome, Vec<FeedRequest>) {
    let p = Params::paper();
    let mut feed = Recording {
        inner: VecFeed::new(epochs, 5.0),
        requests: Vec::new(),
    };
    let setup = CosimSetup {
        start: [0.0, 0.0],
        goal: [2000.0, 0.0],
        max_steps,
        pickup,
        show_drone: false,
        interrupt,
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let (model, rules) = (DroneModel::new(&p), SimRules::new(&p));
    let out = run_cosim(
        &mut Hovering(target),
        &mut feed,
        &setup,
        &model,
        &rules,
        &mut rng,
        None::<&mut TraceWriter<std::io::Sink>>,
        &mut |_| {},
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
    assert_eq!(out.error.as_deref(), Some(INTERRUPTED));
    assert_eq!(out.metrics.steps, 0);
    assert_eq!(out.path.len(), 1, "epoch 0 is kept");
}
