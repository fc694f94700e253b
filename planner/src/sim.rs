//! The episode simulator: drone dynamics, BOARD / ALIGHT / STAY, costs, success and failure, trace and metrics.
//!
//! Cars are not simulated: their positions come from the feed's epochs. The drone is (hhp-reference.md
//! section 8). One step executes one [`Action`] over one epoch interval (prev.time, cur.time]:
//! * `Accel(u)`: the noisy double integrator; energy = the model's step energy;
//! * `Board(car)`: succeeds when the drone is slower than the boarding speed and close enough to the
//!   car. With a feed that gives sub-epoch car positions ([`crate::feed::CarInfo::track`]), the
//!   distance is the smallest over the car's position at the previous epoch and every track point
//!   of the interval; without them it is the reference rule: the smallest over the car's positions
//!   at the previous, current and *next* epoch (the simulator peeks one epoch ahead by buffering
//!   it; the agent never sees it early). On success the drone is at rest on the car's current
//!   position;
//! * `Stay`: while riding, the drone moves with the car; `Alight`: it gets off where the car is.
//!
//! Every step costs the time coefficient x dt; boarding, riding and alighting cost no energy. The
//! episode succeeds when the drone is inside the goal's success set after a step, and fails when
//! the step limit or the feed ends first.
//!
//! The per-step update [`step`] is a pure function of the drone, the action, the epochs around the
//! interval and an RNG; [`run`] is the one episode loop around it, for every feed (the
//! generator, episode files, the SUMO bridge):
//!
//! ```
//! use dreamr_planner::dynamics::{DroneModel, DroneState};
//! use dreamr_planner::feed::{CarInfo, Epoch, TrackPoint};
//! use dreamr_planner::params::Params;
//! use dreamr_planner::sim::{step, Action, Drone, SimRules, StepEvent, StepView};
//! use rand::SeedableRng;
//! let p = Params::paper();
//! let (model, rules) = (DroneModel::new(&p), SimRules::new(&p));
//! let car = |pos, track: Vec<TrackPoint>| CarInfo { id: "c".into(), pos, route: None, track };
//! // The car passes the hovering drone between two epochs: only the track shows it.
//! let prev = Epoch { index: 0, time: 0.0, cars: vec![car([-60.0, 0.0], vec![])] };
//! let track = vec![TrackPoint { time: 2.5, pos: [5.0, 0.0] }, TrackPoint { time: 5.0, pos: [70.0, 0.0] }];
//! let cur = Epoch { index: 1, time: 5.0, cars: vec![car([70.0, 0.0], track)] };
//! let mut drone = Drone::at_rest([0.0, 0.0]);
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
//! let out = step(&mut drone, &Action::Board("c".into()), &StepView { prev: &prev, cur: &cur, next: None }, &model, &rules, &mut rng);
//! assert_eq!(out.event, StepEvent::Boarded);
//! assert_eq!(drone.riding.as_deref(), Some("c"));
//! assert_eq!(drone.state.pos, [70.0, 0.0]);
//! ```

use rand::Rng;

use crate::dynamics::{DroneModel, DroneState, distance};
use crate::feed::{Epoch, FeedError, TransitFeed, Vec2};
use crate::params::{Fidelity, Params};

pub mod run;
pub use run::{
    AttemptCounter, EpisodeEnd, EpisodeLog, EpisodeObserver, EpisodeOutcome, EpisodeSetup,
    INTERRUPTED, LiveSetup, NoObserver, Ride, run_loop,
};

/// One epoch's action of the drone.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Action {
    /// Commanded acceleration (m/s^2 per axis); noise is added.
    Accel(Vec2),
    /// Board the car with this id.
    Board(String),
    /// Stay on the car being ridden.
    Stay,
    /// Get off the car being ridden, where it is now.
    Alight,
}

impl Action {
    /// Zero acceleration (hold: the drone drifts with noise).
    pub const HOLD: Action = Action::Accel([0.0, 0.0]);
}

/// The simulated drone: its kinematic state and the car it rides.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Drone {
    /// Position and velocity (m, m/s).
    pub state: DroneState,
    /// Id of the car ridden, if any.
    pub riding: Option<String>,
}

impl Drone {
    /// Off any car, at rest at `pos`.
    pub fn at_rest(pos: Vec2) -> Self {
        Self {
            state: DroneState::at_rest(pos),
            riding: None,
        }
    }
}

/// Rules of the simulator that differ between the reference code and the corrected mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimRules {
    /// Boarding distance tolerance of the epoch-point rule, as a multiple of the model's
    /// success radius ([`Params::board_radius_mult`]: 1 as v0.2, 2 when corrected).
    pub board_radius_mult: f64,
    /// The same for the track rule (sub-epoch positions): 1 (v0.2 had no tracks; its
    /// tolerance was 1).
    pub track_radius_mult: f64,
    /// A failed BOARD freezes the drone for the step (v0.2 bug, section 14 item 8); when
    /// false the step is a zero-acceleration flight step.
    pub failed_board_freezes: bool,
    /// Where the drone must get to.
    pub goal: Vec2,
}

impl SimRules {
    /// The rules of a parameter set (goal at the origin until [`SimRules::with_goal`]).
    pub fn new(p: &Params) -> Self {
        let v02 = p.fidelity == Fidelity::DreamrV02;
        Self {
            board_radius_mult: p.board_radius_mult(),
            track_radius_mult: 1.0,
            failed_board_freezes: v02,
            goal: [0.0, 0.0],
        }
    }

    /// The same rules with goal `goal`.
    pub fn with_goal(self, goal: Vec2) -> Self {
        Self { goal, ..self }
    }
}

/// The epochs around one step's interval. `next` is only needed for BOARD without track points.
#[derive(Debug, Clone, Copy)]
pub struct StepView<'a> {
    /// The epoch at the start of the interval (what the agent last saw).
    pub prev: &'a Epoch,
    /// The epoch at its end.
    pub cur: &'a Epoch,
    /// The epoch after (the reference rule's one-epoch peek), if any.
    pub next: Option<&'a Epoch>,
}

/// What happened in a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StepEvent {
    /// A flight step.
    Flew,
    /// BOARD succeeded.
    Boarded,
    /// BOARD failed (too far or too fast, or the car is gone).
    BoardFailed,
    /// Rode along.
    Rode,
    /// Got off the car.
    Alighted,
    /// The ridden car left the feed; the drone was put down where it was.
    CarLost,
    /// The action did not apply (BOARD while riding, STAY or ALIGHT while flying); costs time only.
    Invalid,
}

/// Costs and the event of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutcome {
    /// Energy spent (model units: metres flown, plus hover).
    pub energy: f64,
    /// Time cost (time coefficient x dt).
    pub time_cost: f64,
    /// Distance flown off-car (m).
    pub flown: f64,
    /// What happened.
    pub event: StepEvent,
    /// The drone is in the goal's success set after the step.
    pub at_goal: bool,
}

/// Execute one action over one epoch interval (see the module doc for the rules).
pub fn step(
    drone: &mut Drone,
    action: &Action,
    view: &StepView<'_>,
    model: &DroneModel,
    rules: &SimRules,
    rng: &mut impl Rng,
) -> StepOutcome {
    let mut out = StepOutcome {
        energy: 0.0,
        time_cost: model.step_time_cost(),
        flown: 0.0,
        event: StepEvent::Flew,
        at_goal: false,
    };
    match (action, drone.riding.clone()) {
        (Action::Accel(u), None) => fly(drone, *u, model, rng, &mut out),
        (Action::Board(car), None) => {
            let tracked = view.cur.car(car).is_some_and(|c| !c.track.is_empty());
            let mult = if tracked {
                rules.track_radius_mult
            } else {
                rules.board_radius_mult
            };
            if board_distance(drone, car, view).is_some_and(|d| d < mult * model.board_radius)
                && drone.state.speed() < model.board_speed
                && let Some(info) = view.cur.car(car)
            {
                drone.state = DroneState::at_rest(info.pos);
                drone.riding = Some(car.clone());
                out.event = StepEvent::Boarded;
            } else if rules.failed_board_freezes {
                out.event = StepEvent::BoardFailed;
            } else {
                fly(drone, [0.0, 0.0], model, rng, &mut out);
                out.event = StepEvent::BoardFailed;
            }
        }
        (Action::Alight, Some(car)) => {
            if let Some(info) = view.cur.car(&car) {
                drone.state = DroneState::at_rest(info.pos);
            }
            drone.riding = None;
            out.event = StepEvent::Alighted;
        }
        (Action::Stay | Action::Accel(_) | Action::Board(_), Some(car)) => {
            out.event = if matches!(action, Action::Stay) {
                StepEvent::Rode
            } else {
                StepEvent::Invalid
            };
            match view.cur.car(&car) {
                Some(info) => drone.state = DroneState::at_rest(info.pos),
                None => {
                    drone.state.vel = [0.0, 0.0];
                    drone.riding = None;
                    out.event = StepEvent::CarLost;
                }
            }
        }
        (Action::Stay | Action::Alight, None) => out.event = StepEvent::Invalid,
    }
    out.at_goal = model.in_success_set(&drone.state.relative_to(rules.goal));
    out
}

fn fly(drone: &mut Drone, u: Vec2, model: &DroneModel, rng: &mut impl Rng, out: &mut StepOutcome) {
    let next = model.step_noisy(&drone.state, u, rng);
    out.energy = model.step_energy(&drone.state, &next);
    out.flown = distance(drone.state.pos, next.pos);
    drone.state = next;
    out.event = StepEvent::Flew;
}

/// The boarding distance of the module doc, or `None` when the car is not in the current epoch.
pub fn board_distance(drone: &Drone, car: &str, view: &StepView<'_>) -> Option<f64> {
    let cur = view.cur.car(car)?;
    let p = drone.state.pos;
    let prev = view.prev.car(car).map(|c| c.pos);
    let candidates: Vec<Vec2> = if cur.track.is_empty() {
        let next = view.next.and_then(|e| e.car(car)).map(|c| c.pos);
        prev.into_iter().chain([cur.pos]).chain(next).collect()
    } else {
        prev.into_iter()
            .chain(cur.track.iter().map(|t| t.pos))
            .collect()
    };
    candidates
        .into_iter()
        .map(|q| distance(p, q))
        .reduce(f64::min)
}

/// An agent the simulator can run: it sees each epoch once, in order, and acts on the drone.
pub trait Agent {
    /// A new epoch (epoch 0 first, then one after every step).
    fn observe(&mut self, epoch: &Epoch);
    /// The action for the next epoch interval, given the drone now.
    fn act(&mut self, drone: &DroneState, riding: Option<&str>) -> Action;
    /// Counters the agent keeps (replans, aborts); zero by default.
    fn counters(&self) -> AgentCounters {
        AgentCounters::default()
    }
    /// A short name of what the agent is doing (for the trace).
    fn mode(&self) -> &'static str {
        ""
    }
    /// The car and waypoint the agent is flying to board, if it is (a co-simulation may ask
    /// that car to stop there); `None` by default.
    fn boarding_target(&self) -> Option<BoardingTarget> {
        None
    }
    /// The current plan's legs, for visualisation (empty: no plan, or an agent without one).
    fn plan_legs(&self) -> Vec<crate::feed::PlanLeg> {
        Vec::new()
    }
}

/// Where an agent means to board: a car's feed id and one of its waypoint ids.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BoardingTarget {
    /// The car's feed id.
    pub car: String,
    /// The waypoint id on its route.
    pub waypoint: u32,
}

/// Counters an agent reports into the metrics.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct AgentCounters {
    /// Searches run.
    pub replans: u32,
    /// Constrained flights aborted.
    pub aborts: u32,
    /// Flight actions that fell back to a simple control because a solve failed (RHC).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub fallbacks: u32,
}

fn is_zero(n: &u32) -> bool {
    *n == 0
}

/// Per-episode results (one JSON line each).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Metrics {
    /// Reached the goal within the limit.
    pub success: bool,
    /// Steps executed.
    pub steps: u32,
    /// Seconds from start to the goal (or to the end of the run on failure).
    pub time: f64,
    /// Total energy (metres flown plus hover cost).
    pub energy: f64,
    /// Total time cost (time coefficient x seconds).
    pub time_cost: f64,
    /// The reference's cost (= -reward): energy + time cost, not alpha-weighted.
    pub cost: f64,
    /// Metres flown off-car.
    pub distance_flown: f64,
    /// Connections attempted: BOARD actions sent, a BOARD repeated for the same car after one it
    /// did not come for counting once ([`AttemptCounter`]).
    pub hops_attempted: u32,
    /// BOARD actions that succeeded.
    pub hops_successful: u32,
    /// Constrained flights aborted.
    pub aborts: u32,
    /// Searches run by the agent.
    pub replans: u32,
    /// Straight-line start-goal distance (m).
    pub straight_line: f64,
    /// Flight actions that fell back to a simple control because a solve failed (RHC; the
    /// trace's mode says which, e.g. `cf-fallback`).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub fallbacks: u32,
}

/// One epoch of the trace: the drone after the step.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TraceRow {
    /// Epoch index reached by the step.
    pub epoch: u32,
    /// Its time (s).
    pub time: f64,
    /// Drone position (m).
    pub pos: Vec2,
    /// Drone velocity (m/s).
    pub vel: Vec2,
    /// The agent's mode during the step.
    pub mode: String,
    /// Car ridden after the step.
    pub car: Option<String>,
    /// The action executed.
    pub action: Action,
    /// What happened.
    pub event: StepEvent,
}

/// The outcome of an episode.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeResult {
    /// The metrics.
    pub metrics: Metrics,
    /// The trace (empty unless requested).
    pub trace: Vec<TraceRow>,
}

/// Run `agent` on `feed` until success, the step limit or the feed's end (the episode loop
/// of [`run`], with the reference's peek at the next epoch for a BOARD without track points).
pub fn run_episode<A: Agent + ?Sized, F: TransitFeed + ?Sized>(
    agent: &mut A,
    feed: &mut F,
    setup: &EpisodeSetup,
    model: &DroneModel,
    rules: &SimRules,
    rng: &mut impl Rng,
) -> Result<EpisodeResult, FeedError> {
    let live = LiveSetup {
        peek: true,
        ..LiveSetup::default()
    };
    let out = run_loop(
        agent,
        feed,
        setup,
        &live,
        model,
        rules,
        rng,
        &mut NoObserver,
    )
    .map_err(|e| FeedError::Source(Box::new(e)))?;
    match out.ended_by {
        Some(EpisodeEnd::Feed(e)) => Err(e),
        _ => Ok(EpisodeResult {
            metrics: out.log.metrics,
            trace: out.log.trace,
        }),
    }
}

pub(crate) fn trace_row(
    cur: &Epoch,
    drone: &Drone,
    mode: &str,
    action: Action,
    event: StepEvent,
) -> TraceRow {
    TraceRow {
        epoch: cur.index,
        time: cur.time,
        pos: drone.state.pos,
        vel: drone.state.vel,
        mode: mode.to_string(),
        car: drone.riding.clone(),
        action,
        event,
    }
}

#[cfg(test)]
mod tests;
