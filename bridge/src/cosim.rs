//! The co-simulation loop: each epoch the feed (SUMO) advances, the agent observes the epoch and
//! acts, and the planner's own simulator step moves the drone (its double integrator, boarding
//! checked against every SUMO sub-step of the car's track, riding = being where the car is).
//!
//! The loop adds what only a live world has: a ridden vehicle that continues under a new feed
//! id after a reroute keeps its drone; one that vanishes leaves the drone hovering where it was
//! last seen (the simulator's `CarLost`); optional cooperative pickups ask a car whose next
//! waypoint the hovering drone is waiting at to stop there; the drone's position goes to the feed
//! for the GUI. A feed failure (SUMO died) ends the run with the error kept in the outcome, so
//! the caller can still write everything up to the last epoch.

use crate::trace::TraceWriter;
use dreamr_planner::dynamics::DroneModel;
use dreamr_planner::feed::{Epoch, FeedRequest, TransitFeed, Vec2};
use dreamr_planner::sim::{
    Action, Agent, Drone, Metrics, SimRules, StepEvent, StepOutcome, StepView, step,
};
use rand::Rng;
use std::collections::HashSet;
use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};

/// The outcome's error when the run was interrupted.
pub const INTERRUPTED: &str = "interrupted (Ctrl-C)";

/// The episode to run.
#[derive(Debug, Clone, Copy)]
pub struct CosimSetup {
    /// Drone start (planner frame).
    pub start: Vec2,
    /// Drone goal (planner frame).
    pub goal: Vec2,
    /// At most this many epochs.
    pub max_steps: u32,
    /// Ask cars to stop for the drone (cooperative pickup).
    pub pickup: bool,
    /// Send the drone position to the feed every epoch (the GUI's POI).
    pub show_drone: bool,
    /// Set (by a Ctrl-C handler) to end the run after the current epoch; it then ends like a
    /// run whose SUMO died: the outcome's error says so and everything so far is kept.
    pub interrupt: Option<&'static AtomicBool>,
}

/// One ride of the drone.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Ride {
    /// Feed id of the car at boarding.
    pub car: String,
    /// Episode time of boarding and of alighting (`None`: still riding at the end).
    pub board_time: f64,
    /// Episode time of alighting.
    pub alight_time: Option<f64>,
    /// Where the drone boarded and alighted (planner frame).
    pub board_pos: Vec2,
    /// Where the drone alighted.
    pub alight_pos: Option<Vec2>,
    /// Distance carried (sum of epoch-to-epoch moves), metres.
    pub distance: f64,
}

/// What a run produced.
#[derive(Debug, Clone, Default)]
pub struct CosimOutcome {
    /// The planner's episode metrics.
    pub metrics: Metrics,
    /// Rides in order.
    pub rides: Vec<Ride>,
    /// The drone after each epoch: (time, position, riding).
    pub path: Vec<(f64, Vec2, bool)>,
    /// Number of times a ridden car vanished under the drone.
    pub cars_lost: u32,
    /// Pickup stops requested.
    pub pickups_requested: u32,
    /// The feed error that ended the run early, if any.
    pub error: Option<String>,
}

struct Loop<'a, A: ?Sized, F: ?Sized, W: Write> {
    progress: &'a mut dyn FnMut(f64),
    agent: &'a mut A,
    feed: &'a mut F,
    setup: CosimSetup,
    trace: Option<&'a mut TraceWriter<W>>,
    out: CosimOutcome,
    asked: HashSet<(String, u32)>,
}

/// Runs one episode, calling `progress` with the episode time after every epoch; IO errors of
/// the trace are the only `Err`.
#[allow(clippy::too_many_arguments)]
pub fn run_cosim<A: Agent + ?Sized, F: TransitFeed + ?Sized, W: Write>(
    agent: &mut A,
    feed: &mut F,
    setup: &CosimSetup,
    model: &DroneModel,
    rules: &SimRules,
    rng: &mut impl Rng,
    trace: Option<&mut TraceWriter<W>>,
    progress: &mut dyn FnMut(f64),
) -> std::io::Result<CosimOutcome> {
    let straight = dreamr_planner::dynamics::distance(setup.start, setup.goal);
    let out = CosimOutcome {
        metrics: Metrics {
            straight_line: straight,
            ..Metrics::default()
        },
        ..Default::default()
    };
    let mut lp = Loop {
        progress,
        agent,
        feed,
        setup: *setup,
        trace,
        out,
        asked: HashSet::new(),
    };
    let rules = rules.with_goal(setup.goal);
    lp.run(model, &rules, rng)?;
    let c = lp.agent.counters();
    let m = &mut lp.out.metrics;
    (m.replans, m.aborts, m.fallbacks) = (c.replans, c.aborts, c.fallbacks);
    Ok(lp.out)
}

impl<A: Agent + ?Sized, F: TransitFeed + ?Sized, W: Write> Loop<'_, A, F, W> {
    fn next(&mut self) -> Option<Epoch> {
        match self.feed.next_epoch() {
            Ok(e) => e,
            // Ctrl-C in a terminal reaches SUMO too, which may die of it first.
            Err(_) if self.interrupted() => {
                self.out.error = Some(INTERRUPTED.into());
                None
            }
            Err(e) => {
                self.out.error = Some(e.to_string());
                None
            }
        }
    }

    fn interrupted(&self) -> bool {
        self.setup
            .interrupt
            .is_some_and(|f| f.load(Ordering::Relaxed))
    }

    fn run(
        &mut self,
        model: &DroneModel,
        rules: &SimRules,
        rng: &mut impl Rng,
    ) -> std::io::Result<()> {
        let Some(mut prev) = self.next() else {
            return Ok(());
        };
        let t0 = prev.time;
        let mut drone = Drone::at_rest(self.setup.start);
        self.agent.observe(&prev);
        self.record_epoch(&prev, &drone, t0)?;
        while self.out.metrics.steps < self.setup.max_steps {
            if self.interrupted() {
                self.out.error = Some(INTERRUPTED.into());
                break;
            }
            let action = self.agent.act(&drone.state, drone.riding.as_deref());
            if self.setup.show_drone {
                self.feed
                    .request(FeedRequest::DronePosition(drone.state.pos));
            }
            if self.setup.pickup && drone.riding.is_none() {
                self.ask_pickups(&prev, &drone, model);
            }
            let Some(cur) = self.next() else { break };
            for (old, new) in self.feed.take_renames() {
                if drone.riding.as_deref() == Some(old.as_str()) {
                    drone.riding = Some(new);
                }
            }
            let view = StepView {
                prev: &prev,
                cur: &cur,
                next: None,
            };
            let was = drone.riding.clone();
            let res = step(&mut drone, &action, &view, model, rules, rng);
            self.account(&action, &res, &cur, was.as_deref(), &drone, t0);
            self.record_epoch(&cur, &drone, t0)?;
            if res.at_goal {
                self.out.metrics.success = true;
                break;
            }
            self.agent.observe(&cur);
            prev = cur;
        }
        if let Some(r) = self
            .out
            .rides
            .last_mut()
            .filter(|r| r.alight_time.is_none() && drone.riding.is_none())
        {
            r.alight_time = Some(self.out.metrics.time);
        }
        Ok(())
    }

    fn record_epoch(&mut self, e: &Epoch, drone: &Drone, t0: f64) -> std::io::Result<()> {
        self.out
            .path
            .push((e.time - t0, drone.state.pos, drone.riding.is_some()));
        (self.progress)(e.time - t0);
        match self.trace.as_deref_mut() {
            Some(t) => t.epoch(e, drone.state.pos, drone.riding.as_deref()),
            None => Ok(()),
        }
    }

    /// Metrics and ride bookkeeping for one step (mirrors the planner's episode simulator).
    fn account(
        &mut self,
        action: &Action,
        res: &StepOutcome,
        cur: &Epoch,
        was: Option<&str>,
        drone: &Drone,
        t0: f64,
    ) {
        let m = &mut self.out.metrics;
        m.steps += 1;
        m.time = cur.time - t0;
        m.energy += res.energy;
        m.time_cost += res.time_cost;
        m.cost = m.energy + m.time_cost;
        m.distance_flown += res.flown;
        if matches!(action, Action::Board(_)) {
            m.hops_attempted += 1;
        }
        let t = m.time;
        let pos = drone.state.pos;
        match res.event {
            StepEvent::Boarded => self.out.rides.push(Ride {
                car: drone.riding.clone().unwrap_or_default(),
                board_time: t,
                alight_time: None,
                board_pos: pos,
                alight_pos: None,
                distance: 0.0,
            }),
            StepEvent::Alighted | StepEvent::CarLost => {
                self.out.cars_lost += u32::from(res.event == StepEvent::CarLost);
                if let Some(r) = self.out.rides.last_mut() {
                    r.alight_time = Some(t);
                    r.alight_pos = Some(pos);
                }
            }
            _ => {}
        }
        if res.event == StepEvent::Boarded {
            m.hops_successful += 1;
        }
        // A ride step (Stay, and the Alight that ends it) carries the drone with the car.
        if was.is_some() {
            if let (Some(r), Some(&(_, last, _))) =
                (self.out.rides.last_mut(), self.out.path.last())
            {
                r.distance += dreamr_planner::dynamics::distance(last, pos);
            }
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
            let near =
                dreamr_planner::dynamics::distance(w.pos, drone.state.pos) < model.board_radius;
            if near && w.eta <= horizon && self.asked.insert((car.id.clone(), w.id)) {
                self.feed.request(FeedRequest::Pickup {
                    car: car.id.clone(),
                    waypoint: w.id,
                });
                self.out.pickups_requested += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests;
