//! One vehicle's state in the fleet, split by how often it is read: the per-step part inline
//! (read and written for every vehicle at every SUMO step), the rest (ids, the route plan,
//! finished reports) behind a box.
//!
//! Why: after SUMO's own step the fleet is out of the CPU caches, and a step's update of a car
//! touches every cache line of its record that holds a field it reads. Keeping ids, strings
//! and the plan's vectors out of line halves the record a step touches.

use crate::eta_quality::CarSlot;
use crate::net::XY;
use crate::waypoints::{Bounds, Motion, Obs, RoutePlan, Segment};
use dreamr_planner::feed::{CarInfo, TrackPoint};

/// Where a vehicle is in its life in the fleet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Life {
    /// Seen, its route not set yet (no plan).
    New,
    /// On the network with a route (`cold.plan` set), in `Fleet::live`.
    Active,
    /// Finished (arrived, teleported, vanished, or replaced by a reroute), still in
    /// `Fleet::live` until the next epoch reports it once.
    Finished,
    /// Finished and reported: parked by `Fleet::compact`, or waiting for a teleport's end.
    Done,
}

impl Life {
    /// Whether the car is in `Fleet::live` (an epoch looks at it).
    pub(super) fn is_live(self) -> bool {
        matches!(self, Life::Active | Life::Finished)
    }
}

/// A vehicle: the per-step state inline, the rest in [`Cold`].
#[derive(Debug, Clone)]
pub(super) struct Car {
    /// Creation order (the fleet's cars are stored in this order, parked ones aside; the
    /// epoch lists cars in it).
    pub(super) seq: u64,
    /// Vehicle length (m).
    pub(super) length: f64,
    /// Its life cycle (read every step; the plan itself only when needed).
    pub(super) life: Life,
    pub(super) last: Option<Obs>,
    /// Centre position (SUMO x/y) at the last observation.
    pub(super) centre: XY,
    /// The last heading computed: the angle's bits and its unit vector.
    pub(super) heading: Option<(u64, [f64; 2])>,
    /// Centre route distance and time of the last observation (for pass detection).
    pub(super) last_centre_dist: Option<(f64, f64)>,
    /// Route index of the edge the vehicle is on, when it entered it, and whether the entry was
    /// seen (not the departure edge), for learning span times.
    pub(super) entered: Option<(usize, f64, bool)>,
    /// Seconds spent standing still on the current span (for learning moving times).
    pub(super) span_stopped: f64,
    /// The step at which the vehicle was last observed.
    pub(super) seen_step: u64,
    /// Its row in that step's observations (to find it in the next step without hashing).
    pub(super) row: usize,
    /// Whether `cold.route_id` equals the route id of the last observation (`None`: not
    /// known, the route was set since).
    pub(super) route_same: Option<bool>,
    /// Index of the first waypoint ahead of the centre at the last observation (a hint).
    pub(super) wp_ahead: usize,
    /// The centre distances around `wp_ahead` in the plan (`None`: not known).
    pub(super) wp_bounds: Option<Bounds>,
    /// The current edge's segment of the plan (`None`: not known).
    pub(super) seg: Option<Segment>,
    /// Sub-step centre positions since the last epoch: the first `track_n` in the fleet's
    /// track arena (`Fleet::tracks`), any further ones here.
    pub(super) track_n: u8,
    /// Whether its plan has planned stops (each step tells the plan where the car is).
    pub(super) stops: bool,
    pub(super) track: Vec<TrackPoint>,
    /// The route index after which the plan's edges are counted in `Fleet::ahead_count`
    /// (`None`: none are).
    pub(super) ahead_from: Option<u32>,
    pub(super) cold: Box<Cold>,
}

/// What a step rarely reads of a vehicle.
#[derive(Debug, Clone)]
pub(super) struct Cold {
    pub(super) sumo_id: String,
    pub(super) feed_id: String,
    pub(super) generation: u32,
    pub(super) route_id: String,
    /// The route id of the last observation while its route is being fetched.
    pub(super) pending_route_id: String,
    pub(super) plan: Option<RoutePlan>,
    /// Feed ids of this vehicle that finished since the last epoch, to report once.
    pub(super) finished: Vec<CarInfo>,
    pub(super) next_wp_id: u32,
    /// The ETA tracker's slot of `feed_id` (`None`: nothing predicted for it yet).
    pub(super) eta_slot: Option<CarSlot>,
    /// Whether the drone may ride it (else it is traffic only, never in an epoch).
    pub(super) rideable: bool,
    /// How it accelerates and brakes (the time it loses at a stop).
    pub(super) motion: Motion,
}

impl Car {
    /// A vehicle just seen as `id`, without a route yet.
    pub(super) fn new(id: &str, seq: u64) -> Car {
        Car {
            seq,
            length: 0.0,
            life: Life::New,
            last: None,
            centre: XY([0.0, 0.0]),
            heading: None,
            last_centre_dist: None,
            entered: None,
            span_stopped: 0.0,
            seen_step: 0,
            row: usize::MAX,
            route_same: None,
            wp_ahead: 0,
            wp_bounds: None,
            seg: None,
            track_n: 0,
            stops: false,
            track: Vec::new(),
            ahead_from: None,
            cold: Box::new(Cold {
                sumo_id: id.to_owned(),
                feed_id: id.to_owned(),
                generation: 0,
                route_id: String::new(),
                pending_route_id: String::new(),
                plan: None,
                finished: Vec::new(),
                next_wp_id: 1,
                eta_slot: None,
                rideable: true,
                motion: Motion::default(),
            }),
        }
    }
}
