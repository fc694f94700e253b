//! The episode loop, one for every feed: the simulator's (`dreamr simulate`, the figures) and
//! the SUMO co-simulation's (`dreamr run`). Each epoch the agent acts, the feed advances,
//! [`step`] moves the drone, and [`EpisodeLog`] keeps the episode's metrics and events (rides,
//! cars lost, the path, the trace rows).
//!
//! What only a live world needs is a setting: a ridden car that continues under a new feed id
//! (a reroute, [`TransitFeed::take_renames`]) keeps its drone; cooperative pickups ask the car
//! the drone waits for to stop ([`LiveSetup::pickup`]); the drone's position goes to the
//! feed for a GUI; a feed failure or an interrupt ends the run with everything so far kept.
//! The reference boarding rule's peek at the next epoch ([`LiveSetup::peek`]) is the
//! simulator's only: a live feed must not produce an epoch before the agent acted.

use super::{Action, Agent, Drone, Metrics, SimRules, StepEvent, StepOutcome, StepView, TraceRow};
use super::{step, trace_row};
use crate::dynamics::{DroneModel, distance};
use crate::feed::{Epoch, FeedError, FeedRequest, Focus, TransitFeed, Vec2};
use rand::Rng;
use std::collections::HashSet;
use std::sync::atomic::{AtomicBool, Ordering};

/// How to run an episode.
#[derive(Debug, Clone, Copy)]
pub struct EpisodeSetup {
    /// Drone start (m).
    pub start: Vec2,
    /// Most steps before the episode fails (the reference runs 359 for a 360-epoch file).
    pub max_steps: u32,
    /// Keep a per-epoch trace ([`TraceRow`]s).
    pub trace: bool,
}

/// What a live run adds to an [`EpisodeSetup`].
#[derive(Debug, Clone, Copy, Default)]
pub struct LiveSetup {
    /// Ask cars to stop for the drone (cooperative pickup).
    pub pickup: bool,
    /// Send the drone's position to the feed every epoch (a GUI's marker).
    pub show_drone: bool,
    /// Set (by a Ctrl-C handler) to end the run after the current epoch, everything so far
    /// kept and the outcome's error saying so.
    pub interrupt: Option<&'static AtomicBool>,
    /// Peek at the next epoch for a BOARD on a car without sub-epoch track points (the
    /// reference rule); only for feeds that hold their epochs already (files, the generator).
    pub peek: bool,
}

/// The outcome's error when the run was interrupted.
pub const INTERRUPTED: &str = "interrupted (Ctrl-C)";

/// One ride of the drone.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Ride {
    /// Feed id of the car at boarding.
    pub car: String,
    /// Episode time of boarding.
    pub board_time: f64,
    /// Episode time of alighting (`None`: still riding at the end).
    pub alight_time: Option<f64>,
    /// Where the drone boarded (planner frame).
    pub board_pos: Vec2,
    /// Where the drone alighted.
    pub alight_pos: Option<Vec2>,
    /// Distance carried (sum of epoch-to-epoch moves), metres.
    pub distance: f64,
}

/// An episode's metrics and events, kept step by step.
#[derive(Debug, Clone, Default)]
pub struct EpisodeLog {
    /// The metrics.
    pub metrics: Metrics,
    /// Rides in order.
    pub rides: Vec<Ride>,
    /// The drone after each epoch: (episode time, position, riding).
    pub path: Vec<(f64, Vec2, bool)>,
    /// Number of times a ridden car left the feed under the drone.
    pub cars_lost: u32,
    /// Pickup stops requested.
    pub pickups_requested: u32,
    /// The trace (empty unless asked for).
    pub trace: Vec<TraceRow>,
    /// Counts the connections attempted.
    attempts: AttemptCounter,
}

/// Counts connections attempted: a BOARD is a new attempt unless the last BOARD, of the same car,
/// failed (an agent waiting at the waypoint for a late car boards again).
#[derive(Debug, Clone, Default)]
pub struct AttemptCounter {
    failed: Option<String>,
}

impl AttemptCounter {
    /// One step's action and event; true when it starts a new attempt.
    pub fn step(&mut self, action: &Action, event: StepEvent) -> bool {
        let Action::Board(car) = action else {
            return false;
        };
        let new = self.failed.as_deref() != Some(car.as_str());
        self.failed = (event == StepEvent::BoardFailed).then(|| car.clone());
        new
    }
}

impl EpisodeLog {
    /// An empty log of an episode from `start` to `goal`.
    pub fn new(start: Vec2, goal: Vec2) -> Self {
        EpisodeLog {
            metrics: Metrics {
                straight_line: distance(start, goal),
                ..Metrics::default()
            },
            ..Default::default()
        }
    }

    /// One step to the epoch at `elapsed` s: `action`'s outcome `out`, the drone now, the car
    /// it rode before the step (`was`).
    pub fn record(
        &mut self,
        action: &Action,
        out: &StepOutcome,
        elapsed: f64,
        was: Option<&str>,
        drone: &Drone,
    ) {
        let m = &mut self.metrics;
        m.steps += 1;
        m.time = elapsed;
        m.energy += out.energy;
        m.time_cost += out.time_cost;
        m.cost = m.energy + m.time_cost;
        m.distance_flown += out.flown;
        if self.attempts.step(action, out.event) {
            m.hops_attempted += 1;
        }
        if out.event == StepEvent::Boarded {
            m.hops_successful += 1;
        }
        let pos = drone.state.pos;
        match out.event {
            StepEvent::Boarded => self.rides.push(Ride {
                car: drone.riding.clone().unwrap_or_default(),
                board_time: elapsed,
                alight_time: None,
                board_pos: pos,
                alight_pos: None,
                distance: 0.0,
            }),
            StepEvent::Alighted | StepEvent::CarLost => {
                self.cars_lost += u32::from(out.event == StepEvent::CarLost);
                if let Some(r) = self.rides.last_mut() {
                    r.alight_time = Some(elapsed);
                    r.alight_pos = Some(pos);
                }
            }
            _ => {}
        }
        // A ride step (Stay, and the Alight that ends it) carries the drone with the car.
        if was.is_some()
            && let (Some(r), Some(&(_, last, _))) = (self.rides.last_mut(), self.path.last())
        {
            r.distance += distance(last, pos);
        }
    }
}

/// What watches an episode epoch by epoch (the solver log, a progress bar).
pub trait EpisodeObserver {
    /// Epoch `e` and the drone after the step that reached it (for epoch 0: at its start).
    fn epoch(&mut self, e: &Epoch, drone: &Drone, elapsed: f64) -> std::io::Result<()>;
}

/// An observer that watches nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoObserver;

impl EpisodeObserver for NoObserver {
    fn epoch(&mut self, _: &Epoch, _: &Drone, _: f64) -> std::io::Result<()> {
        Ok(())
    }
}

/// What ended an episode early.
#[derive(Debug, thiserror::Error)]
pub enum EpisodeEnd {
    /// The feed failed (a file cut short, SUMO died).
    #[error(transparent)]
    Feed(#[from] FeedError),
    /// The run was interrupted.
    #[error("{INTERRUPTED}")]
    Interrupted,
}

/// An episode's log and what ended it early, if anything.
#[derive(Debug)]
pub struct EpisodeOutcome {
    /// The metrics and events.
    pub log: EpisodeLog,
    /// The failure or interrupt that ended it before success, the step limit or the feed's end.
    pub ended_by: Option<EpisodeEnd>,
}

/// Runs `agent` on `feed` until success, the step limit, the feed's end, a feed failure or an
/// interrupt; `observer` sees every epoch. IO errors of the observer are the only `Err`.
#[allow(clippy::too_many_arguments)]
pub fn run_loop<A, F, O, R>(
    agent: &mut A,
    feed: &mut F,
    setup: &EpisodeSetup,
    live: &LiveSetup,
    model: &DroneModel,
    rules: &SimRules,
    rng: &mut R,
    observer: &mut O,
) -> std::io::Result<EpisodeOutcome>
where
    A: Agent + ?Sized,
    F: TransitFeed + ?Sized,
    O: EpisodeObserver + ?Sized,
    R: Rng,
{
    let mut lp = Loop {
        agent,
        feed,
        setup: *setup,
        live: *live,
        log: EpisodeLog::new(setup.start, rules.goal),
        ended_by: None,
        asked: HashSet::new(),
        shown: (None, None),
    };
    lp.run(model, rules, rng, observer)?;
    let c = lp.agent.counters();
    let m = &mut lp.log.metrics;
    (m.replans, m.aborts, m.fallbacks) = (c.replans, c.aborts, c.fallbacks);
    Ok(EpisodeOutcome {
        log: lp.log,
        ended_by: lp.ended_by,
    })
}

struct Loop<'a, A: ?Sized, F: ?Sized> {
    agent: &'a mut A,
    feed: &'a mut F,
    setup: EpisodeSetup,
    live: LiveSetup,
    log: EpisodeLog,
    ended_by: Option<EpisodeEnd>,
    asked: HashSet<(String, u32)>,
    /// What the feed was last told to show: the plan (by the agent's replan count) and the
    /// focus car.
    shown: (Option<u32>, Option<Focus>),
}

impl<A: Agent + ?Sized, F: TransitFeed + ?Sized> Loop<'_, A, F> {
    /// The next epoch; a failure ends the run (an interrupt's, when one is set: a Ctrl-C in a
    /// terminal reaches SUMO too, which may die of it first).
    fn next(&mut self) -> Option<Epoch> {
        match self.feed.next_epoch() {
            Ok(e) => e,
            Err(_) if self.interrupted() => {
                self.ended_by = Some(EpisodeEnd::Interrupted);
                None
            }
            Err(e) => {
                self.ended_by = Some(EpisodeEnd::Feed(e));
                None
            }
        }
    }

    fn interrupted(&self) -> bool {
        self.live
            .interrupt
            .is_some_and(|f| f.load(Ordering::Relaxed))
    }

    fn run<O: EpisodeObserver + ?Sized>(
        &mut self,
        model: &DroneModel,
        rules: &SimRules,
        rng: &mut impl Rng,
        observer: &mut O,
    ) -> std::io::Result<()> {
        let Some(mut prev) = self.next() else {
            return Ok(());
        };
        let t0 = prev.time;
        let mut drone = Drone::at_rest(self.setup.start);
        self.agent.observe(&prev);
        self.log.path.push((0.0, drone.state.pos, false));
        observer.epoch(&prev, &drone, prev.time - t0)?;
        let mut ahead: Option<Epoch> = None;
        while self.log.metrics.steps < self.setup.max_steps {
            if self.interrupted() {
                self.ended_by = Some(EpisodeEnd::Interrupted);
                break;
            }
            let action = self.agent.act(&drone.state, drone.riding.as_deref());
            let mode = self.agent.mode();
            if self.live.show_drone {
                self.show(&drone);
            }
            if self.live.pickup && drone.riding.is_none() {
                self.ask_pickups(&prev, &drone, model);
            }
            let Some(cur) = ahead.take().or_else(|| self.next()) else {
                break;
            };
            if self.live.peek
                && let Action::Board(car) = &action
                && cur.car(car).is_some_and(|c| c.track.is_empty())
            {
                ahead = self.next();
                if self.ended_by.is_some() {
                    break;
                }
            }
            for (old, new) in self.feed.take_renames() {
                if drone.riding.as_deref() == Some(old.as_str()) {
                    drone.riding = Some(new);
                }
            }
            let view = StepView {
                prev: &prev,
                cur: &cur,
                next: ahead.as_ref(),
            };
            let was = drone.riding.clone();
            let out = step(&mut drone, &action, &view, model, rules, rng);
            let elapsed = cur.time - t0;
            self.log
                .record(&action, &out, elapsed, was.as_deref(), &drone);
            if self.setup.trace {
                let row = trace_row(&cur, &drone, mode, action, out.event);
                self.log.trace.push(row);
            }
            self.log
                .path
                .push((elapsed, drone.state.pos, drone.riding.is_some()));
            observer.epoch(&cur, &drone, elapsed)?;
            if out.at_goal {
                self.log.metrics.success = true;
                break;
            }
            self.agent.observe(&cur);
            prev = cur;
        }
        let time = self.log.metrics.time;
        if let Some(r) = self
            .log
            .rides
            .last_mut()
            .filter(|r| r.alight_time.is_none() && drone.riding.is_none())
        {
            r.alight_time = Some(time);
        }
        Ok(())
    }

    /// The drone's position every epoch; its plan after each replan and its focus car when
    /// it changes (for a GUI: the plan changes only when the agent replans).
    fn show(&mut self, drone: &Drone) {
        self.feed
            .request(FeedRequest::DronePosition(drone.state.pos));
        let replans = Some(self.agent.counters().replans);
        if self.shown.0 != replans {
            self.shown.0 = replans;
            self.feed.request(FeedRequest::Plan(self.agent.plan_legs()));
        }
        let focus = match &drone.riding {
            Some(car) => Some(Focus {
                car: car.clone(),
                riding: true,
            }),
            None => self.agent.boarding_target().map(|t| Focus {
                car: t.car,
                riding: false,
            }),
        };
        if self.shown.1 != focus {
            self.shown.1.clone_from(&focus);
            self.feed.request(FeedRequest::Focus(focus));
        }
    }

    /// Cooperative pickup: when the drone hovers within boarding range of the waypoint the
    /// agent means to board, due within two epochs, that car is asked once to stop there. An
    /// agent that names no target (the direct baseline) gets every car whose next waypoint is
    /// where the drone hovers.
    fn ask_pickups(&mut self, e: &Epoch, drone: &Drone, model: &DroneModel) {
        if drone.state.speed() >= model.board_speed {
            return;
        }
        let horizon = e.time + 2.0 * self.feed.epoch_duration();
        let intended = self.agent.boarding_target();
        for car in &e.cars {
            let w = match &intended {
                Some(t) if t.car == car.id => car.waypoint(t.waypoint),
                Some(_) => None,
                None => car.waypoints().first(),
            };
            let Some(w) = w else {
                continue;
            };
            let near = distance(w.pos, drone.state.pos) < model.board_radius;
            if near && w.eta <= horizon && self.asked.insert((car.id.clone(), w.id)) {
                self.feed.request(FeedRequest::Pickup {
                    car: car.id.clone(),
                    waypoint: w.id,
                });
                self.log.pickups_requested += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests;
