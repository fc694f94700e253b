//! Typed variable tables, one `const` per variable: `vehicle::SPEED` is a `Var<f64>`, so
//! `client.get(vehicle::SPEED, "v0")` returns an `f64` and a batch or subscription result
//! decodes it typed. Adding a variable is one line here.

use crate::proto::constants as c;
use crate::proto::{Color, Domain, NextStops, Pos2D, Var};

macro_rules! vars {
    ($domain:expr; $($(#[$doc:meta])* $name:ident: $t:ty = $id:ident;)*) => {
        $( $(#[$doc])* pub const $name: Var<$t> = Var::new($domain, c::$id); )*
    };
}

/// Vehicle variables.
pub mod vehicle {
    use super::*;
    vars! { Domain::VEHICLE;
        /// Ids of all vehicles in the network.
        ID_LIST: Vec<String> = TRACI_ID_LIST;
        /// Number of vehicles in the network.
        ID_COUNT: i32 = ID_COUNT;
        /// Position of the front bumper, metres.
        POSITION: Pos2D = VAR_POSITION;
        /// Speed in m/s.
        SPEED: f64 = VAR_SPEED;
        /// Heading in degrees (0 = north, clockwise).
        ANGLE: f64 = VAR_ANGLE;
        /// Current edge id (internal edges start with ':').
        ROAD_ID: String = VAR_ROAD_ID;
        /// Current lane id.
        LANE_ID: String = VAR_LANE_ID;
        /// Current lane index.
        LANE_INDEX: i32 = VAR_LANE_INDEX;
        /// Offset of the front bumper along the lane, metres.
        LANE_POSITION: f64 = VAR_LANEPOSITION;
        /// Route id.
        ROUTE_ID: String = VAR_ROUTE_ID;
        /// Edges of the route.
        ROUTE: Vec<String> = VAR_EDGES;
        /// Index of the current edge in the route (-1 before insertion).
        ROUTE_INDEX: i32 = VAR_ROUTE_INDEX;
        /// Vehicle length, metres.
        LENGTH: f64 = VAR_LENGTH;
        /// Vehicle type id.
        TYPE: String = VAR_TYPE;
        /// Vehicle class of its type (`passenger`, `bus`, ...).
        VEHICLE_CLASS: String = VAR_VEHICLECLASS;
        /// Distance driven, metres.
        DISTANCE: f64 = VAR_DISTANCE;
        /// Acceleration in m/s².
        ACCELERATION: f64 = VAR_ACCELERATION;
        /// Maximum acceleration of its type, m/s².
        ACCEL: f64 = VAR_ACCEL;
        /// Comfortable deceleration of its type, m/s².
        DECEL: f64 = VAR_DECEL;
        /// Its maximum speed, m/s.
        MAX_SPEED: f64 = VAR_MAXSPEED;
        /// Its planned stops (`getStops`; a GET takes the limit as an int parameter, see
        /// [`crate::Batch::vehicle_stops`]).
        NEXT_STOPS2: NextStops = VAR_NEXT_STOPS2;
        /// Waiting time in seconds.
        WAITING_TIME: f64 = VAR_WAITING_TIME;
        /// Colour (r, g, b, a) as drawn in sumo-gui.
        COLOR: Color = VAR_COLOR;
    }
}

/// Simulation variables (object id `""`).
pub mod simulation {
    use super::*;
    vars! { Domain::SIMULATION;
        /// Current simulation time, seconds.
        TIME: f64 = VAR_TIME;
        /// Step length, seconds.
        DELTA_T: f64 = VAR_DELTA_T;
        /// Vehicles that departed in the last step.
        DEPARTED_IDS: Vec<String> = VAR_DEPARTED_VEHICLES_IDS;
        /// Vehicles that arrived in the last step.
        ARRIVED_IDS: Vec<String> = VAR_ARRIVED_VEHICLES_IDS;
        /// Vehicles loaded in the last step.
        LOADED_IDS: Vec<String> = VAR_LOADED_VEHICLES_IDS;
        /// Vehicles that started teleporting in the last step.
        TELEPORT_STARTING_IDS: Vec<String> = VAR_TELEPORT_STARTING_VEHICLES_IDS;
        /// Vehicles that ended teleporting in the last step.
        TELEPORT_ENDING_IDS: Vec<String> = VAR_TELEPORT_ENDING_VEHICLES_IDS;
        /// Vehicles that collided in the last step.
        COLLIDING_IDS: Vec<String> = VAR_COLLIDING_VEHICLES_IDS;
        /// Vehicles running plus those still to be inserted; 0 means the demand is done.
        MIN_EXPECTED: i32 = VAR_MIN_EXPECTED_VEHICLES;
        /// Network bounding box as two corners (lower left, upper right).
        NET_BOUNDARY: Vec<Pos2D> = VAR_NET_BOUNDING_BOX;
    }
}

/// Edge variables.
pub mod edge {
    use super::*;
    vars! { Domain::EDGE;
        /// Ids of all edges.
        ID_LIST: Vec<String> = TRACI_ID_LIST;
        /// Travel time at the last step's mean speed, seconds.
        CURRENT_TRAVEL_TIME: f64 = VAR_CURRENT_TRAVELTIME;
        /// Mean speed of the last step, m/s.
        MEAN_SPEED: f64 = LAST_STEP_MEAN_SPEED;
        /// Number of vehicles on the edge in the last step.
        VEHICLE_NUMBER: i32 = LAST_STEP_VEHICLE_NUMBER;
    }
}

/// Lane variables.
pub mod lane {
    use super::*;
    vars! { Domain::LANE;
        /// Ids of all lanes.
        ID_LIST: Vec<String> = TRACI_ID_LIST;
        /// Lane length, metres.
        LENGTH: f64 = VAR_LENGTH;
        /// Lane centre line.
        SHAPE: Vec<Pos2D> = VAR_SHAPE;
        /// Speed limit, m/s.
        MAX_SPEED: f64 = VAR_MAXSPEED;
    }
}

/// Route variables.
pub mod route {
    use super::*;
    vars! { Domain::ROUTE;
        /// Ids of all routes.
        ID_LIST: Vec<String> = TRACI_ID_LIST;
        /// Edges of the route.
        EDGES: Vec<String> = VAR_EDGES;
    }
}

/// Point-of-interest variables.
pub mod poi {
    use super::*;
    vars! { Domain::POI;
        /// Ids of all POIs.
        ID_LIST: Vec<String> = TRACI_ID_LIST;
        /// Position, metres.
        POSITION: Pos2D = VAR_POSITION;
    }
}

/// Polygon variables.
pub mod polygon {
    use super::*;
    vars! { Domain::POLYGON;
        /// Ids of all polygons.
        ID_LIST: Vec<String> = TRACI_ID_LIST;
        /// Shape, metres.
        SHAPE: Vec<Pos2D> = VAR_SHAPE;
        /// Colour (r, g, b, a).
        COLOR: Color = VAR_COLOR;
    }
}

/// sumo-gui view variables (object id: the view's, `View #0` for the first).
pub mod gui {
    use super::*;
    vars! { Domain::GUI;
        /// The network position at the view's centre, metres.
        OFFSET: Pos2D = VAR_VIEW_OFFSET;
        /// The view's zoom, percent.
        ZOOM: f64 = VAR_VIEW_ZOOM;
        /// The view's visible boundary as two corners (lower left, upper right).
        BOUNDARY: Vec<Pos2D> = VAR_VIEW_BOUNDARY;
    }
}
