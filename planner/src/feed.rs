//! The transit feed: what the global layer sees of the cars, one epoch at a time.
//!
//! An [`Epoch`] is a time and the cars active then, each with its position and its remaining
//! route as waypoints with ETAs (or `None` once the route has finished). A [`TransitFeed`] yields
//! epochs one at a time, so an agent only ever sees the present and the past. The synthetic grid
//! generator, the DreamrHHP episode-file reader and the SUMO bridge all implement it.
//!
//! Frame: the planner frame, metres, x east and y north. Times are seconds since the episode
//! start.

/// A 2-D point or vector in the planner frame (metres, or metres per second).
pub type Vec2 = [f64; 2];

/// One waypoint of a car's remaining route.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Waypoint {
    /// Waypoint id, unique within the car and increasing along the route.
    pub id: u32,
    /// Where the car will be (planner frame, metres).
    pub pos: Vec2,
    /// Estimated time of arrival there (seconds since episode start).
    pub eta: f64,
}

/// A car's position at one simulator sub-step inside an epoch (finer than the epoch).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrackPoint {
    /// Simulation time of the sample (seconds since episode start).
    pub time: f64,
    /// Car position then (planner frame, metres).
    pub pos: Vec2,
}

/// One car as seen at one epoch.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CarInfo {
    /// Car id, stable across epochs ("car-17", or the SUMO vehicle id).
    pub id: String,
    /// The car's position at the epoch time.
    pub pos: Vec2,
    /// Remaining waypoints in id order, ETAs non-decreasing; `None` once the route has finished.
    pub route: Option<Vec<Waypoint>>,
    /// Positions of the car at simulator sub-steps in the half-open interval
    /// (previous epoch time, this epoch time], oldest first. Empty when the feed has no finer
    /// resolution than the epoch (the synthetic feed); the episode simulator then falls back to the
    /// reference boarding rule.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub track: Vec<TrackPoint>,
}

/// The cars active at one time.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Epoch {
    /// Epoch index, 0 for the first.
    pub index: u32,
    /// Epoch time (seconds since episode start).
    pub time: f64,
    /// Cars in a deterministic order (the order the feed first saw them).
    pub cars: Vec<CarInfo>,
}

/// Error from a transit feed (a file that does not parse, a simulator that died), with its
/// cause.
#[derive(Debug, thiserror::Error)]
pub enum FeedError {
    /// An episode file that cannot be read.
    #[error(transparent)]
    Episode(#[from] crate::episode::EpisodeError),
    /// Another feed's failure (the SUMO bridge's, for one).
    #[error(transparent)]
    Source(Box<dyn std::error::Error + Send + Sync>),
}

/// A request the agent makes of the world it rides in; feeds that cannot honour it ignore it.
#[derive(Debug, Clone, PartialEq)]
pub enum FeedRequest {
    /// Ask car `car` to stop briefly at waypoint `waypoint` so the drone can board (cooperative pickup).
    Pickup {
        /// Car id.
        car: String,
        /// Waypoint id on that car's route.
        waypoint: u32,
    },
    /// Where the drone is now, for visualisation (a POI in sumo-gui).
    DronePosition(Vec2),
    /// The agent's current plan as legs, for visualisation; sent when the plan changes (an
    /// empty list: no plan).
    Plan(Vec<PlanLeg>),
    /// The car the drone is flying to board or riding, for visualisation; sent when it
    /// changes (`None`: neither).
    Focus(Option<Focus>),
}

/// One leg of a plan as drawn: a flight or a ride, through the points it passes.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanLeg {
    /// A ride on a car (else a flight).
    pub ride: bool,
    /// The leg's points in the planner frame, in order (at least two).
    pub points: Vec<Vec2>,
    /// For a ride: the car ridden and the ids of its waypoints the leg passes, in order (the
    /// last is where the drone alights), so a feed can draw the roads between them.
    pub along: Option<(String, Vec<u32>)>,
}

/// The car a drone is about: the one it flies to board or the one it rides.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Focus {
    /// The car's feed id.
    pub car: String,
    /// Riding it (else flying to board it).
    pub riding: bool,
}

/// A source of epochs. Implementations never reveal the future: `next_epoch` is the only way
/// forward, and a consumer sees epoch k only after asking for it.
pub trait TransitFeed {
    /// The time between epochs (seconds); 5 s in the paper.
    fn epoch_duration(&self) -> f64;

    /// Advance to the next epoch, or `Ok(None)` when the feed has ended.
    fn next_epoch(&mut self) -> Result<Option<Epoch>, FeedError>;

    /// Pass a request to the world before the next epoch is produced. The default ignores it.
    fn request(&mut self, _request: FeedRequest) {}

    /// (old id, new id) pairs of cars that continue under a new id since the last call (a
    /// SUMO vehicle rerouted: the old id finishes, the new one has fresh waypoints), so a
    /// drone riding the old one rides on. None by default.
    fn take_renames(&mut self) -> Vec<(String, String)> {
        Vec::new()
    }
}

impl CarInfo {
    /// True once the car's route has finished (`route` is `None`).
    pub fn is_finished(&self) -> bool {
        self.route.is_none()
    }

    /// The remaining waypoints (empty once finished).
    pub fn waypoints(&self) -> &[Waypoint] {
        self.route.as_deref().unwrap_or(&[])
    }

    /// The remaining waypoint with id `id`, if it has not been passed.
    pub fn waypoint(&self, id: u32) -> Option<&Waypoint> {
        self.waypoints().iter().find(|w| w.id == id)
    }
}

impl Epoch {
    /// The car with id `id`, if it is in this epoch.
    pub fn car(&self, id: &str) -> Option<&CarInfo> {
        self.cars.iter().find(|c| c.id == id)
    }

    /// Total number of remaining waypoints over all cars (the graph's |V| contribution).
    pub fn num_waypoints(&self) -> usize {
        self.cars.iter().map(|c| c.waypoints().len()).sum()
    }
}

/// A feed over epochs already in memory (tests, small hand-made episodes).
#[derive(Debug, Clone)]
pub struct VecFeed {
    epochs: std::collections::VecDeque<Epoch>,
    epoch_duration: f64,
}

impl VecFeed {
    /// A feed yielding `epochs` in order, `epoch_duration` seconds apart.
    pub fn new(epochs: Vec<Epoch>, epoch_duration: f64) -> Self {
        Self {
            epochs: epochs.into(),
            epoch_duration,
        }
    }
}

impl TransitFeed for VecFeed {
    fn epoch_duration(&self) -> f64 {
        self.epoch_duration
    }

    fn next_epoch(&mut self) -> Result<Option<Epoch>, FeedError> {
        Ok(self.epochs.pop_front())
    }
}

impl<F: TransitFeed + ?Sized> TransitFeed for Box<F> {
    fn epoch_duration(&self) -> f64 {
        (**self).epoch_duration()
    }

    fn next_epoch(&mut self) -> Result<Option<Epoch>, FeedError> {
        (**self).next_epoch()
    }

    fn request(&mut self, request: FeedRequest) {
        (**self).request(request)
    }

    fn take_renames(&mut self) -> Vec<(String, String)> {
        (**self).take_renames()
    }
}
