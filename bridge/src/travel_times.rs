//! Travel times along routes: SUMO's current ones, the ones the bridge learns by watching
//! vehicles cross each span (an edge and the junction after it), and traffic-light waits from
//! the lights' programs and live phases.

use crate::net::{CompiledSignal, EdgeIdx, Network};
use serde::{Deserialize, Serialize};
use std::num::NonZeroU32;

/// What the ETA model needs of one span (a route edge and the junction after it), looked up
/// once when a route is planned instead of hashed for every span of every route at every epoch.
///
/// 32 bytes: an epoch reads the links of every span ahead of every car, a stream from memory
/// after SUMO's step, so ids are kept as `index + 1` in non-zero integers (an absent one costs
/// no extra bytes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpanLink {
    /// The edge.
    pub edge: EdgeIdx,
    /// The next route edge's index + 1 (`None` on the last edge).
    next: Option<NonZeroU32>,
    /// The controlling light's index in `Network::signals` + 1, and the link index.
    signal: Option<(NonZeroU32, u32)>,
    /// Free-flow time over the edge (s).
    pub free_flow: f64,
    /// Free-flow time through the junction into `next` (s; 0 without one).
    pub crossing: f64,
}

const _: () = assert!(std::mem::size_of::<SpanLink>() == 32);

impl SpanLink {
    /// The span of `edge` followed by `next` on `net`.
    pub fn new(net: &Network, edge: EdgeIdx, next: Option<EdgeIdx>) -> SpanLink {
        let signal = next.and_then(|n| net.signal(edge, n));
        SpanLink {
            edge,
            next: next.and_then(|n| NonZeroU32::new(n.0.wrapping_add(1))),
            signal: signal.and_then(|(sig, link)| {
                let sig = u32::try_from(sig).ok()?.checked_add(1)?;
                Some((NonZeroU32::new(sig)?, link))
            }),
            free_flow: net.edge(edge).free_flow_time(),
            crossing: next.map_or(0.0, |n| net.junction_crossing(edge, n).1),
        }
    }

    /// The next route edge (`None` on the last edge).
    pub fn next(&self) -> Option<EdgeIdx> {
        self.next.map(|n| EdgeIdx(n.get() - 1))
    }

    /// The traffic light (index in `Network::signals`) and link controlling the turn.
    pub fn signal(&self) -> Option<(usize, u32)> {
        self.signal.map(|(s, link)| (s.get() as usize - 1, link))
    }
}

/// Per-edge travel times (s), indexed by [`EdgeIdx`]: SUMO's current ones and the ones the
/// bridge learned from watching vehicles traverse each edge.
///
/// SUMO's current travel time is the last step's mean speed over the edge (free flow when the
/// edge is empty), which knows nothing of the red light at its end. So the bridge measures every
/// vehicle's entry-to-entry time over each edge (junction and waiting included) and keeps an
/// exponential average per edge; edges nobody has crossed yet use SUMO's value, at least free
/// flow times the mean observed-to-free-flow ratio of their road class (speed-limit band and
/// whether a light ends the span; over all edges until the class has a few observations). At
/// a light with a known phase, a turn nobody made is its free-flow time scaled by its class's
/// moving ratio plus the exact wait for green.
#[derive(Debug, Clone, PartialEq)]
pub struct TravelTimes {
    /// Per edge, everything the ETA of a span over it reads, side by side: an epoch prices
    /// every span ahead of every car, and separate arrays cost a cache miss each per span.
    edges: Vec<EdgeTimes>,
    /// Live state of each traffic light (index as `Network::signals`): phase and the episode
    /// time of its next switch, refreshed by the feed every epoch.
    pub signals: Vec<Option<(usize, f64)>>,
    /// Each light's program compiled for the waits (index as `signals`).
    programs: Vec<Option<CompiledSignal>>,
    ratio_sum: f64,
    ratio_n: u64,
    /// Per road class ([`road_class`]), the observed-to-free-flow ratios seen so far: the
    /// prior of spans of that class nobody has crossed yet.
    classes: [ClassRatios; CLASSES],
}

/// Road classes of the prior: the speed limit's band (below 9 m/s, 14, 20, above) times
/// whether a traffic light controls the span's turn.
const CLASSES: usize = 8;

/// Observations a class needs before its ratios replace the mean over all spans.
const CLASS_MIN_SAMPLES: u64 = 5;

/// The road class of a span over an edge in speed band `band` ([`speed_band`]), `signalled`
/// or not.
fn road_class(band: u8, signalled: bool) -> usize {
    usize::from(band.min(3)) * 2 + usize::from(signalled)
}

/// The speed band of a speed limit (m/s).
fn speed_band(speed: f64) -> u8 {
    match speed {
        s if s < 9.0 => 0,
        s if s < 14.0 => 1,
        s if s < 20.0 => 2,
        _ => 3,
    }
}

/// Sums of a road class's observed ratios to free flow: entry-to-entry and moving.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct ClassRatios {
    total: f64,
    moving: f64,
    n: u64,
}

/// What is known of one edge's travel time.
#[derive(Debug, Clone, PartialEq)]
struct EdgeTimes {
    /// SUMO's current travel time; `NaN` = unknown (free flow).
    current: f64,
    /// The speed band of its speed limit ([`speed_band`]).
    band: u8,
    /// Learned entry-to-entry time (s), exponential average, and its number of samples.
    learned: f64,
    samples: u32,
    /// The sum of the observed times (a prior keeps their mean, not the last few).
    sum: f64,
    /// The same per next edge, a left turn waiting longer than going straight; a handful per
    /// edge, scanned rather than hashed.
    turns: Vec<Turn>,
}

/// Weight of a new observation in the per-edge average.
const LEARN_RATE: f64 = 0.3;

impl TravelTimes {
    /// Nothing known: every edge at free flow.
    pub fn free_flow(net: &Network) -> Self {
        let edges = net
            .edges
            .iter()
            .map(|e| EdgeTimes {
                current: f64::NAN,
                band: speed_band(e.speed()),
                learned: 0.0,
                samples: 0,
                sum: 0.0,
                turns: Vec::new(),
            })
            .collect();
        TravelTimes {
            edges,
            signals: vec![None; net.signals.len()],
            programs: net.signals.iter().map(|s| s.compiled()).collect(),
            ratio_sum: 0.0,
            ratio_n: 0,
            classes: [ClassRatios::default(); CLASSES],
        }
    }

    /// SUMO's current travel time of `edge`, floored at free flow and capped where the one-step
    /// mean speed collapses near a red light (#8438) to at most `MAX_SLOWDOWN` times free flow.
    pub fn edge_time(&self, net: &Network, edge: EdgeIdx) -> f64 {
        self.edge_time_ff(edge, net.edge(edge).free_flow_time())
    }

    /// [`Self::edge_time`] given the edge's free-flow time `ff`.
    fn edge_time_ff(&self, edge: EdgeIdx, ff: f64) -> f64 {
        const MAX_SLOWDOWN: f64 = 6.0;
        match self.edges.get(edge.0 as usize).map(|e| &e.current) {
            Some(t) if t.is_finite() => t.clamp(ff, ff * MAX_SLOWDOWN),
            _ => ff,
        }
    }

    /// Time from entering `edge` to entering `next` (the junction between them included).
    pub fn span_time(&self, net: &Network, edge: EdgeIdx, next: Option<EdgeIdx>) -> f64 {
        self.span_time_of(&SpanLink::new(net, edge, next))
    }

    /// [`Self::span_time`] of a span looked up in advance.
    pub fn span_time_of(&self, span: &SpanLink) -> f64 {
        let (edge, next) = (span.edge, span.next());
        let k = edge.0 as usize;
        if let Some(t) = next.and_then(|n| self.turn(edge, n)) {
            return t.total;
        }
        if next.is_some()
            && let Some(e) = self.edges.get(k).filter(|e| e.samples > 0)
        {
            return e.learned;
        }
        let ff = span.free_flow + span.crossing;
        let ratio = self
            .class_of(span)
            .map_or_else(|| self.ratio(), |c| c.total / c.n as f64);
        (self.edge_time_ff(edge, span.free_flow) + span.crossing).max(ff * ratio)
    }

    /// The ratios of `span`'s road class, once it has [`CLASS_MIN_SAMPLES`].
    fn class_of(&self, span: &SpanLink) -> Option<&ClassRatios> {
        let band = self.edges.get(span.edge.0 as usize)?.band;
        let c = &self.classes[road_class(band, span.signal().is_some())];
        (c.n >= CLASS_MIN_SAMPLES).then_some(c)
    }

    /// Whether vehicles were seen crossing `edge` (then SUMO's current time is not needed).
    pub fn is_learned(&self, edge: EdgeIdx) -> bool {
        self.edges
            .get(edge.0 as usize)
            .is_some_and(|e| e.samples > 0)
    }

    /// Sets SUMO's current travel time of `edge` (ignored for an edge not in the network).
    pub fn set_current(&mut self, edge: EdgeIdx, seconds: f64) {
        if let Some(e) = self.edges.get_mut(edge.0 as usize) {
            e.current = seconds;
        }
    }

    /// Mean ratio of observed to free-flow span times (1 before any observation).
    pub fn ratio(&self) -> f64 {
        if self.ratio_n == 0 {
            1.0
        } else {
            self.ratio_sum / self.ratio_n as f64
        }
    }

    fn turn(&self, edge: EdgeIdx, next: EdgeIdx) -> Option<&Turn> {
        self.edges
            .get(edge.0 as usize)?
            .turns
            .iter()
            .find(|t| t.next == next)
    }

    /// Time from entering `edge` at time `enter` to entering `next`: where a traffic light with a
    /// known phase controls the turn and vehicles were seen making it, the learned time spent
    /// moving plus the exact wait for green at the predicted arrival; else [`Self::span_time`].
    pub fn span_time_from(
        &self,
        net: &Network,
        edge: EdgeIdx,
        next: Option<EdgeIdx>,
        enter: f64,
    ) -> f64 {
        self.span_time_from_of(net, &SpanLink::new(net, edge, next), enter)
    }

    /// [`Self::span_time_from`] of a span looked up in advance.
    pub fn span_time_from_of(&self, net: &Network, span: &SpanLink, enter: f64) -> f64 {
        match self.signal_wait_of(net, span, 1.0, enter) {
            Some(t) => t,
            None => self.span_time_of(span),
        }
    }

    /// The remaining time on a span when `fraction` of its moving time is left at `now`
    /// (moving part plus the light's wait), if a light with a known phase controls it.
    pub fn signal_wait(
        &self,
        net: &Network,
        edge: EdgeIdx,
        next: Option<EdgeIdx>,
        fraction: f64,
        now: f64,
    ) -> Option<f64> {
        self.signal_wait_of(net, &SpanLink::new(net, edge, next), fraction, now)
    }

    /// [`Self::signal_wait`] of a span looked up in advance.
    pub fn signal_wait_of(
        &self,
        net: &Network,
        span: &SpanLink,
        fraction: f64,
        now: f64,
    ) -> Option<f64> {
        // The light first: most spans have none, and it is in the span itself, where the
        // turn's learned times are a lookup away.
        let (sig, link) = span.signal()?;
        let (phase, switch) = (*self.signals.get(sig)?)?;
        // A turn nobody was seen making: its free-flow time scaled by its class's moving ratio.
        let moving = match self.turn(span.edge, span.next()?) {
            Some(turn) => turn.moving,
            None => {
                let c = self.class_of(span)?;
                (span.free_flow + span.crossing) * c.moving / c.n as f64
            }
        };
        let moving = moving * fraction.clamp(0.0, 1.0);
        let wait = match self.programs.get(sig) {
            Some(Some(p)) => p.wait(phase, switch, link, now + moving),
            _ => net.signals[sig].wait(phase, switch, link, now + moving),
        };
        Some(moving + wait)
    }

    /// A vehicle took `seconds` from entering `edge` to entering `next`, `stopped` of them
    /// standing still.
    pub fn observe(
        &mut self,
        net: &Network,
        edge: EdgeIdx,
        next: EdgeIdx,
        seconds: f64,
        stopped: f64,
    ) {
        let k = edge.0 as usize;
        let ff = net.edge(edge).free_flow_time() + net.junction_crossing(edge, next).1;
        if k >= self.edges.len() || seconds <= 0.0 || ff <= 0.0 {
            return;
        }
        let ema = |old: f64, n: u32| {
            if n == 0 {
                seconds
            } else {
                (1.0 - LEARN_RATE) * old + LEARN_RATE * seconds
            }
        };
        let e = &mut self.edges[k];
        e.learned = ema(e.learned, e.samples);
        e.samples += 1;
        e.sum += seconds;
        let moving = (seconds - stopped).max(0.0);
        let turns = &mut e.turns;
        match turns.iter_mut().find(|t| t.next == next) {
            Some(t) => {
                t.total = ema(t.total, t.samples);
                t.moving = (1.0 - LEARN_RATE) * t.moving + LEARN_RATE * moving;
                t.samples += 1;
                t.sums.0 += seconds;
                t.sums.1 += moving;
            }
            None => turns.push(Turn {
                next,
                total: seconds,
                moving,
                samples: 1,
                sums: (seconds, moving),
            }),
        }
        self.ratio_sum += (seconds / ff).clamp(1.0, 10.0);
        self.ratio_n += 1;
        let class = road_class(self.edges[k].band, net.signal(edge, next).is_some());
        let c = &mut self.classes[class];
        c.total += (seconds / ff).clamp(1.0, 10.0);
        c.moving += (moving / ff).clamp(0.5, 10.0);
        c.n += 1;
    }
}

/// What [`TravelTimes`] learned, by SUMO edge id: a calibration pass's result, the prior
/// every run on the same network and demand starts from (see [`crate::eta_prior`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Learned {
    /// The spans vehicles were seen crossing, in the network's edge order.
    pub edges: Vec<LearnedEdge>,
    /// Per road class: the sums of observed-to-free-flow ratios (entry-to-entry and moving) and
    /// their count.
    pub classes: Vec<(f64, f64, u64)>,
    /// The sum of all observed ratios and their count.
    pub ratio: (f64, u64),
}

/// One edge's learned times (means over the pass).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearnedEdge {
    /// SUMO's edge id.
    pub id: String,
    /// Entry-to-entry time (s), the mean of the observations.
    pub time: f64,
    /// Observations behind it.
    pub samples: u32,
    /// Per next edge (SUMO id): entry-to-entry time, the part spent moving (s), observations.
    pub turns: Vec<(String, f64, f64, u32)>,
}

/// The most observations a prior's road-class ratios count for: a run's own observations
/// outweigh a calibration pass's after a few minutes.
const PRIOR_CLASS_WEIGHT: u64 = 50;

/// A [`Learned`] that does not fit the network it is loaded on.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("the ETA prior names {what}, which the network does not have")]
pub struct PriorMismatch {
    /// What is missing.
    pub what: String,
}

impl TravelTimes {
    /// What was learned so far, by edge id: each span's and turn's mean over every
    /// observation (SUMO's current times are not part of it).
    pub fn learned(&self, net: &Network) -> Learned {
        let edges = self
            .edges
            .iter()
            .enumerate()
            .filter(|(_, e)| e.samples > 0)
            .map(|(k, e)| LearnedEdge {
                id: net.edges[k].id.to_string(),
                time: e.sum / f64::from(e.samples),
                samples: e.samples,
                turns: e
                    .turns
                    .iter()
                    .map(|t| {
                        let next = net.edges[t.next.0 as usize].id.to_string();
                        let n = f64::from(t.samples);
                        (next, t.sums.0 / n, t.sums.1 / n, t.samples)
                    })
                    .collect(),
            })
            .collect();
        Learned {
            edges,
            classes: self
                .classes
                .iter()
                .map(|c| (c.total, c.moving, c.n))
                .collect(),
            ratio: (self.ratio_sum, self.ratio_n),
        }
    }

    /// Free flow, with what `prior` learned on `net`: its spans' times, and its road-class
    /// ratios weighted as at most `PRIOR_CLASS_WEIGHT` observations each.
    pub fn with_prior(net: &Network, prior: &Learned) -> Result<Self, PriorMismatch> {
        let mut t = TravelTimes::free_flow(net);
        let edge = |id: &str| {
            net.edge_idx(id).ok_or_else(|| PriorMismatch {
                what: format!("edge {id}"),
            })
        };
        for e in &prior.edges {
            let k = edge(&e.id)?;
            let turns = e
                .turns
                .iter()
                .map(|(next, total, moving, samples)| {
                    Ok(Turn {
                        next: edge(next)?,
                        total: *total,
                        moving: *moving,
                        samples: *samples,
                        sums: (total * f64::from(*samples), moving * f64::from(*samples)),
                    })
                })
                .collect::<Result<Vec<_>, PriorMismatch>>()?;
            let times = &mut t.edges[k.0 as usize];
            times.learned = e.time;
            times.samples = e.samples;
            times.sum = e.time * f64::from(e.samples);
            times.turns = turns;
        }
        if prior.classes.len() != CLASSES {
            return Err(PriorMismatch {
                what: format!(
                    "{} road classes (the model has {CLASSES})",
                    prior.classes.len()
                ),
            });
        }
        let weigh = |sum: f64, n: u64| {
            if n > PRIOR_CLASS_WEIGHT {
                (
                    sum * PRIOR_CLASS_WEIGHT as f64 / n as f64,
                    PRIOR_CLASS_WEIGHT,
                )
            } else {
                (sum, n)
            }
        };
        for (c, &(total, moving, n)) in t.classes.iter_mut().zip(&prior.classes) {
            let (total, _) = weigh(total, n);
            let (moving, n) = weigh(moving, n);
            *c = ClassRatios { total, moving, n };
        }
        (t.ratio_sum, t.ratio_n) = weigh(prior.ratio.0, prior.ratio.1);
        Ok(t)
    }
}

/// Learned times of one turn (edge -> next edge).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Turn {
    next: EdgeIdx,
    /// Entry-to-entry time (s), exponential average.
    total: f64,
    /// The part of it spent moving (s).
    moving: f64,
    samples: u32,
    /// The sums of the observed totals and moving times.
    sums: (f64, f64),
}
