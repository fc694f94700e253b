//! The planning agents: Algorithm 1 of the paper, driven one epoch at a time, generic over the
//! local layer that prices the graph's edges and flies its macro-actions ([`LocalLayer`]): HHP's
//! policies ([`HhpAgent`]) or the RHC baseline's nominal weights and receding-horizon control
//! ([`super::RhcAgent`]).

use std::sync::Arc;
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::dynamics::{DroneModel, DroneState};
use crate::feed::{Epoch, PlanLeg, Vec2};
use crate::global::astar::Counts;
use crate::global::{
    Graph, HhpBounds, HhpWeights, MacroAction, MacroKind, Plan, Planner, SearchConfig, VertexId,
};
use crate::params::Params;
use crate::policy::{CfAction, PolicySet, RideAction};
use crate::sim::{Action, Agent, AgentCounters, BoardingTarget};

/// Settings of the HHP agent.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct AgentConfig {
    /// Replan at least this often (s), the paper's Delta T; `None` for event-only replanning
    /// (the v0.2 code). 50 s by default (HEAD's value); [`AgentConfig::for_params`] takes the
    /// fidelity's ([`Params::default_replan_period`]).
    pub replan_period: Option<f64>,
    /// Seed of the agent's own RNG (Monte Carlo in the online policies).
    pub seed: u64,
    /// Drop CF edges failing the paper's beta test in the successor function.
    pub beta_test: bool,
}

impl Default for AgentConfig {
    fn default() -> Self {
        Self {
            replan_period: Some(50.0),
            seed: 15,
            beta_test: true,
        }
    }
}

impl AgentConfig {
    /// The defaults of a parameter set: the replanning period its fidelity asks for
    /// ([`Params::default_replan_period`]).
    pub fn for_params(p: &Params) -> Self {
        Self {
            replan_period: p.default_replan_period(),
            ..Self::default()
        }
    }
}

/// What a planning agent's local layer does: price the graph's edges and fly its macro-actions.
pub trait LocalLayer: std::fmt::Debug {
    /// The parameters (time step, fidelity).
    fn params(&self) -> &Params;
    /// The energy weight alpha.
    fn alpha(&self) -> f64;
    /// Plans with these weights: `beta_test` as [`AgentConfig::beta_test`].
    fn plan(
        &self,
        planner: &mut Planner,
        graph: &Graph,
        source: crate::global::VertexId,
        vel: Vec2,
        search: &SearchConfig,
        beta_test: bool,
    ) -> Option<Plan>;
    /// The constrained-flight action toward `target`, due in `tau` s.
    fn cf_action(
        &mut self,
        drone: &DroneState,
        target: Vec2,
        tau: f64,
        eta_std: Option<f64>,
        rng: &mut ChaCha8Rng,
    ) -> CfAction;
    /// The unconstrained-flight acceleration toward `goal`.
    fn uf_action(&mut self, drone: &DroneState, goal: Vec2, rng: &mut ChaCha8Rng) -> Vec2;
    /// The ride action, `tau` s before the alight waypoint's ETA.
    fn ride_action(&mut self, tau: f64, eta_std: Option<f64>, rng: &mut ChaCha8Rng) -> RideAction;
    /// Whether the last flight action was a fallback (a failed solve), for the trace's mode.
    fn fell_back(&self) -> bool {
        false
    }
    /// Flight actions that fell back so far.
    fn fallbacks(&self) -> u32 {
        0
    }
}

/// HHP's local layer: the macro-action policies of one policy set, and its edge weights.
#[derive(Debug)]
pub struct HhpLocal {
    set: Arc<PolicySet>,
    bounds: Arc<HhpBounds>,
}

impl LocalLayer for HhpLocal {
    fn params(&self) -> &Params {
        self.set.params()
    }

    fn alpha(&self) -> f64 {
        self.set.alpha()
    }

    fn plan(
        &self,
        planner: &mut Planner,
        graph: &Graph,
        source: crate::global::VertexId,
        vel: Vec2,
        search: &SearchConfig,
        beta_test: bool,
    ) -> Option<Plan> {
        let mut weights =
            HhpWeights::new(&self.set, &self.bounds).with_goal(graph.pos(graph.goal()));
        weights.beta_test = beta_test;
        planner.plan(graph, source, vel, &weights, search)
    }

    fn cf_action(
        &mut self,
        drone: &DroneState,
        target: Vec2,
        tau: f64,
        eta_std: Option<f64>,
        rng: &mut ChaCha8Rng,
    ) -> CfAction {
        self.set.cf_action(drone, target, tau, eta_std, rng)
    }

    fn uf_action(&mut self, drone: &DroneState, goal: Vec2, rng: &mut ChaCha8Rng) -> Vec2 {
        self.set.uf_action(drone, goal, rng)
    }

    fn ride_action(&mut self, tau: f64, eta_std: Option<f64>, rng: &mut ChaCha8Rng) -> RideAction {
        self.set.ride_action(tau, eta_std, rng)
    }
}

/// One search the agent ran.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SearchRecord {
    /// Graph time of the search (s).
    pub time: f64,
    /// Wall-clock duration (s).
    pub seconds: f64,
    /// Vertices expanded.
    pub expansions: usize,
    /// Heap pushes, refined bounds and priced edges.
    #[serde(default)]
    pub counts: Counts,
    /// Remaining waypoint vertices of active cars (the searchable |V|).
    pub vertices: usize,
    /// Whether a plan was found.
    pub found: bool,
}

/// The end of the current macro-action.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Target {
    /// Constrained flight (to board), ride (to alight) or the flight to the goal.
    pub kind: MacroKind,
    /// The car boarded or ridden (`None` for the goal).
    pub car: Option<String>,
    /// The waypoint id on that car's route (0 for the goal).
    pub waypoint: u32,
    /// Where (m).
    pub pos: Vec2,
    /// When (the waypoint's current ETA, s; infinite for the goal).
    pub eta: f64,
}

/// What the agent did last, to detect the events that trigger a replan.
#[derive(Debug, Clone, PartialEq)]
enum Last {
    Nothing,
    Flew,
    Boarded(String),
    Rode(String),
    Alighted,
}

/// A planning agent (Algorithm 1) over the local layer `L` (see the module doc of
/// [`crate::agent`]).
#[derive(Debug)]
pub struct PlanningAgent<L> {
    local: L,
    cfg: AgentConfig,
    search: SearchConfig,
    graph: Graph,
    planner: Planner,
    plan: Option<Plan>,
    goal: Vec2,
    rng: ChaCha8Rng,
    now: f64,
    last_plan: f64,
    replan: bool,
    last: Last,
    counters: AgentCounters,
    mode: &'static str,
    searches: Vec<SearchRecord>,
    clock: fn() -> f64,
    /// The drone model (its boarding set).
    model: DroneModel,
}

/// The chance that the car reaches the waypoint within the coming step at which a drone at rest
/// on it sends BOARD before the ETA is due (`Params::boards_on_forecast`): a BOARD the car does
/// not come for costs one step of holding still, a car that passes unboarded costs the
/// connection.
const BOARD_CHANCE: f64 = 0.05;

/// Seconds on a monotonic wall clock (the default search timer).
fn wall_clock() -> f64 {
    static START: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
    START.get_or_init(Instant::now).elapsed().as_secs_f64()
}

/// The HHP agent: Algorithm 1 with the macro-action policies.
pub type HhpAgent = PlanningAgent<HhpLocal>;

impl HhpAgent {
    /// An agent flying from `start` to `goal` with the policies of one (params, alpha, beta).
    pub fn new(policies: Arc<PolicySet>, cfg: AgentConfig, start: Vec2, goal: Vec2) -> Self {
        let bounds = Arc::new(HhpBounds::new(&policies));
        Self::with_bounds(policies, bounds, cfg, start, goal)
    }

    /// As [`HhpAgent::new`], sharing precomputed edge-weight bounds of the same policy set.
    pub fn with_bounds(
        policies: Arc<PolicySet>,
        bounds: Arc<HhpBounds>,
        cfg: AgentConfig,
        start: Vec2,
        goal: Vec2,
    ) -> Self {
        let local = HhpLocal {
            set: policies,
            bounds,
        };
        PlanningAgent::with_local(local, cfg, start, goal)
    }
}

impl<L: LocalLayer> PlanningAgent<L> {
    /// An agent from `start` to `goal` over the local layer `local`.
    pub fn with_local(local: L, cfg: AgentConfig, _start: Vec2, goal: Vec2) -> Self {
        let search = SearchConfig::new(local.params(), local.alpha());
        Self {
            search,
            graph: Graph::new(goal),
            planner: Planner::default(),
            plan: None,
            goal,
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
            now: 0.0,
            last_plan: f64::NEG_INFINITY,
            replan: true,
            last: Last::Nothing,
            counters: AgentCounters::default(),
            mode: "",
            searches: Vec::new(),
            clock: wall_clock,
            model: DroneModel::new(local.params()),
            local,
            cfg,
        }
    }

    /// Time searches with `clock` (seconds, monotonic) instead of the wall clock, e.g. a
    /// thread CPU-time clock in a benchmark on a loaded machine.
    pub fn with_search_clock(mut self, clock: fn() -> f64) -> Self {
        self.clock = clock;
        self
    }

    /// The local layer.
    pub fn local(&self) -> &L {
        &self.local
    }

    /// The current plan, if any.
    pub fn plan(&self) -> Option<&Plan> {
        self.plan.as_ref()
    }

    /// Where the current macro-action leads (for a visualisation or a cooperative pickup).
    pub fn target(&self) -> Option<Target> {
        let m = self.first()?;
        Some(Target {
            kind: m.kind,
            car: self.car_id(&m),
            waypoint: self.graph.waypoint_id(m.to),
            pos: self.graph.pos(m.to),
            eta: self.graph.time(m.to),
        })
    }

    /// The agent's graph.
    pub fn graph(&self) -> &Graph {
        &self.graph
    }

    /// Every search run so far, in order.
    pub fn searches(&self) -> &[SearchRecord] {
        &self.searches
    }

    /// Force a replan at the next `act` (e.g. after the world changed in a way epochs do not show).
    pub fn request_replan(&mut self) {
        self.replan = true;
    }

    fn first(&self) -> Option<MacroAction> {
        self.plan.as_ref().and_then(|p| p.macros.first().copied())
    }

    /// Replan from the drone's current state (a new drone vertex, or a ride source when riding).
    fn replan_now(&mut self, drone: &DroneState, riding: Option<&str>) {
        let source = match riding.and_then(|id| self.graph.car_by_id(id)) {
            Some(car) => self.graph.add_ride_source(car, drone.pos, self.now),
            None => self.graph.add_drone_vertex(drone.pos, self.now),
        };
        let vel = if riding.is_some() {
            [0.0, 0.0]
        } else {
            drone.vel
        };
        let t = (self.clock)();
        self.plan = self.local.plan(
            &mut self.planner,
            &self.graph,
            source,
            vel,
            &self.search,
            self.cfg.beta_test,
        );
        self.searches.push(SearchRecord {
            time: self.now,
            seconds: (self.clock)() - t,
            expansions: self.plan.as_ref().map_or(0, |p| p.expansions),
            counts: self.plan.as_ref().map_or(Counts::default(), |p| p.counts),
            vertices: self.graph.num_remaining(),
            found: self.plan.is_some(),
        });
        if let Some(s) = self.searches.last() {
            tracing::debug!(
                time = s.time,
                ms = s.seconds * 1e3,
                expansions = s.expansions,
                vertices = s.vertices,
                found = s.found,
                "global search"
            );
        }
        self.counters.replans += 1;
        self.last_plan = self.now;
        self.replan = false;
    }

    /// Whether this step must replan (Algorithm 1 line 29 and the reference's events).
    fn needs_replan(&self, riding: Option<&str>) -> bool {
        let mode_changed = match (&self.last, riding) {
            // A BOARD the car did not come for: wait for it while it has not passed.
            (Last::Boarded(c), None) if self.waits_for(c) => false,
            (Last::Boarded(_), _) | (Last::Alighted, _) => true,
            (Last::Rode(c), r) => r != Some(c.as_str()),
            (Last::Flew, r) => r.is_some(),
            (Last::Nothing, _) => true,
        };
        // A periodic replan waits while a connection is due: the board attempt this epoch
        // replans anyway, and a plan made now could no longer reach the waypoint in time.
        let due = self.first().is_some_and(|m| {
            m.kind == MacroKind::ConstrainedFlight
                && self.graph.time(m.to) - self.now < self.local.params().timestep
        });
        let periodic = !due
            && self
                .cfg
                .replan_period
                .is_some_and(|p| self.now - self.last_plan >= p - 1e-9);
        let target_gone = match self.first() {
            None => true,
            Some(m) => m.kind != MacroKind::UnconstrainedFlight && !self.target_valid(m),
        };
        self.replan || mode_changed || periodic || target_gone
    }

    /// Whether, after a BOARD of car `car` that failed, the agent keeps its connection: when
    /// boarding on the forecast and the car has not passed the waypoint yet.
    fn waits_for(&self, car: &str) -> bool {
        self.local.params().boards_on_forecast()
            && self.first().is_some_and(|m| {
                m.kind == MacroKind::ConstrainedFlight
                    && self.car_id(&m).as_deref() == Some(car)
                    && self.target_valid(m)
            })
    }

    /// Whether a drone at rest on the waypoint of `m`, due in `tau` s, boards now: boarding on
    /// the forecast, when the chance that the car comes within the step reaches
    /// [`BOARD_CHANCE`].
    fn boards_early(&self, drone: &DroneState, m: MacroAction, tau: f64) -> bool {
        let p = self.local.params();
        if !p.boards_on_forecast() || tau < p.timestep {
            return false;
        }
        if !self
            .model
            .in_success_set(&drone.relative_to(self.graph.pos(m.to)))
        {
            return false;
        }
        let eta = self.graph.eta_forecast(m.to, p.car_time_std);
        eta.arrival_cdf(p.timestep - tau) >= BOARD_CHANCE
    }

    fn target_valid(&self, m: MacroAction) -> bool {
        match m.kind {
            MacroKind::ConstrainedFlight => self.graph.is_remaining(m.to),
            // A ride may end at a waypoint the car is just passing; it is handled by `ride`.
            MacroKind::Ride => m.car.is_some_and(|c| self.graph.car_route(c).active),
            MacroKind::UnconstrainedFlight => true,
        }
    }

    fn car_id(&self, m: &MacroAction) -> Option<String> {
        m.car.map(|c| self.graph.car_route(c).id.clone())
    }

    fn constrained(&mut self, drone: &DroneState, m: MacroAction) -> Action {
        let tau = self.graph.time(m.to) - self.now;
        if self.boards_early(drone, m, tau)
            && let Some(car) = self.car_id(&m)
        {
            self.mode = "cf";
            self.last = Last::Boarded(car.clone());
            return Action::Board(car);
        }
        let std = self.graph.eta_std(m.to);
        let action = self
            .local
            .cf_action(drone, self.graph.pos(m.to), tau, std, &mut self.rng);
        self.mode = if self.local.fell_back() {
            "cf-fallback"
        } else {
            "cf"
        };
        match action {
            CfAction::Accelerate(u) => {
                self.last = Last::Flew;
                Action::Accel(u)
            }
            CfAction::Board => match self.car_id(&m) {
                Some(car) => {
                    self.last = Last::Boarded(car.clone());
                    Action::Board(car)
                }
                None => self.hold(),
            },
            CfAction::Missed => {
                self.replan = true;
                self.hold()
            }
            CfAction::Abort => {
                self.counters.aborts += 1;
                self.replan = true;
                self.hold()
            }
        }
    }

    fn ride(&mut self, riding: &str, m: MacroAction) -> Action {
        self.mode = "ride";
        let tau = self.graph.time(m.to) - self.now;
        let alight = tau < 0.0
            || self
                .local
                .ride_action(tau, self.graph.eta_std(m.to), &mut self.rng)
                == RideAction::Alight;
        if alight {
            self.last = Last::Alighted;
            Action::Alight
        } else {
            self.last = Last::Rode(riding.to_string());
            Action::Stay
        }
    }

    fn hold(&mut self) -> Action {
        self.last = Last::Flew;
        Action::HOLD
    }
}

impl<L: LocalLayer> Agent for PlanningAgent<L> {
    fn observe(&mut self, epoch: &Epoch) {
        self.graph.update(epoch);
        self.now = epoch.time;
    }

    fn act(&mut self, drone: &DroneState, riding: Option<&str>) -> Action {
        if self.needs_replan(riding) {
            self.replan_now(drone, riding);
        }
        let first = self.first();
        match (riding, first) {
            (Some(car), Some(m))
                if m.kind == MacroKind::Ride && self.car_id(&m).as_deref() == Some(car) =>
            {
                self.ride(car, m)
            }
            (Some(car), _) => {
                // Riding without a ride plan: stay while the car still has somewhere to go
                // (replan next epoch), get off once its route is over.
                self.mode = "ride";
                self.replan = true;
                let active = self
                    .graph
                    .car_by_id(car)
                    .is_some_and(|c| self.graph.car_route(c).active);
                if active && first.is_none() {
                    self.last = Last::Rode(car.to_string());
                    Action::Stay
                } else {
                    self.last = Last::Alighted;
                    Action::Alight
                }
            }
            (None, Some(m)) if m.kind == MacroKind::ConstrainedFlight => self.constrained(drone, m),
            (None, Some(m)) if m.kind == MacroKind::UnconstrainedFlight => {
                let u = self.local.uf_action(drone, self.goal, &mut self.rng);
                self.mode = if self.local.fell_back() {
                    "uf-fallback"
                } else {
                    "uf"
                };
                self.last = Last::Flew;
                Action::Accel(u)
            }
            (None, _) => {
                self.mode = "wait";
                self.replan = true;
                self.hold()
            }
        }
    }

    fn counters(&self) -> AgentCounters {
        AgentCounters {
            fallbacks: self.local.fallbacks(),
            ..self.counters
        }
    }

    fn mode(&self) -> &'static str {
        self.mode
    }

    fn plan_legs(&self) -> Vec<PlanLeg> {
        let Some(plan) = &self.plan else {
            return Vec::new();
        };
        plan.macros
            .iter()
            .map(|m| {
                let mut points = vec![self.graph.pos(m.from)];
                let mut along = None;
                if m.kind == MacroKind::Ride
                    && let Some(c) = m.car
                {
                    // The waypoints ridden past, so the line follows the car's roads.
                    let r = self.graph.car_route(c);
                    let after = if (r.first..r.end).contains(&m.from.0) {
                        m.from.0
                    } else {
                        r.remaining
                    };
                    let passed = (after..=m.to.0).map(VertexId);
                    let ids = passed.clone().map(|v| self.graph.waypoint_id(v)).collect();
                    points.extend(passed.filter(|&v| v != m.from).map(|v| self.graph.pos(v)));
                    along = Some((r.id.clone(), ids));
                }
                if points.len() < 2 {
                    points.push(self.graph.pos(m.to));
                }
                PlanLeg {
                    ride: m.kind == MacroKind::Ride,
                    points,
                    along,
                }
            })
            .collect()
    }

    fn boarding_target(&self) -> Option<BoardingTarget> {
        let t = self.target()?;
        (t.kind == MacroKind::ConstrainedFlight).then_some(())?;
        Some(BoardingTarget {
            car: t.car?,
            waypoint: t.waypoint,
        })
    }
}
