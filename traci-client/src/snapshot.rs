//! The bridge's per-vehicle state in one typed struct, read for many vehicles in one round trip
//! (a batch) or decoded from a subscription result with the same variables.

use crate::batch::{Batch, Handle};
use crate::client::{Client, ClientError};
use crate::proto::constants as c;
use crate::proto::{ObjectView, Pos2D, VarError};
use crate::vars::vehicle as v;

/// What the bridge reads of a vehicle every epoch.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct VehicleState {
    /// Vehicle id.
    pub id: String,
    /// Front bumper position, metres.
    pub position: Pos2D,
    /// Speed, m/s.
    pub speed: f64,
    /// Heading, degrees (0 = north, clockwise).
    pub angle: f64,
    /// Current edge.
    pub road: String,
    /// Current lane.
    pub lane: String,
    /// Offset along the lane, metres.
    pub lane_position: f64,
    /// Route edges.
    pub route: Vec<String>,
    /// Index of the current edge in `route`.
    pub route_index: i32,
    /// Vehicle length, metres.
    pub length: f64,
}

/// The variables of [`VehicleState`], for `subscribe` / `subscribe_all_vehicles`.
pub const VEHICLE_STATE_VARS: [u8; 9] = [
    c::VAR_POSITION,
    c::VAR_SPEED,
    c::VAR_ANGLE,
    c::VAR_ROAD_ID,
    c::VAR_LANE_ID,
    c::VAR_LANEPOSITION,
    c::VAR_EDGES,
    c::VAR_ROUTE_INDEX,
    c::VAR_LENGTH,
];

impl VehicleState {
    /// Decodes a subscription result that carries [`VEHICLE_STATE_VARS`].
    pub fn from_object(o: &ObjectView<'_>) -> Result<VehicleState, VarError> {
        Ok(VehicleState {
            id: o.id().to_owned(),
            position: o.get(v::POSITION)?,
            speed: o.get(v::SPEED)?,
            angle: o.get(v::ANGLE)?,
            road: o.get(v::ROAD_ID)?.to_owned(),
            lane: o.get(v::LANE_ID)?.to_owned(),
            lane_position: o.get(v::LANE_POSITION)?,
            route: o.get(v::ROUTE)?.to_vec(),
            route_index: o.get(v::ROUTE_INDEX)?,
            length: o.get(v::LENGTH)?,
        })
    }
}

type StateHandles = (
    Handle<Pos2D>,
    Handle<f64>,
    Handle<f64>,
    Handle<String>,
    Handle<String>,
    Handle<f64>,
    Handle<Vec<String>>,
    Handle<i32>,
    Handle<f64>,
);

impl Client {
    /// Reads the [`VehicleState`] of every id in one round trip; a vehicle that is gone gets its
    /// own error without affecting the others.
    pub fn vehicle_states<S: AsRef<str>>(
        &mut self,
        ids: &[S],
    ) -> Result<Vec<Result<VehicleState, VarError>>, ClientError> {
        let mut b = Batch::new();
        let handles: Vec<StateHandles> = ids
            .iter()
            .map(|id| {
                let id = id.as_ref();
                (
                    b.get(v::POSITION, id),
                    b.get(v::SPEED, id),
                    b.get(v::ANGLE, id),
                    b.get(v::ROAD_ID, id),
                    b.get(v::LANE_ID, id),
                    b.get(v::LANE_POSITION, id),
                    b.get(v::ROUTE, id),
                    b.get(v::ROUTE_INDEX, id),
                    b.get(v::LENGTH, id),
                )
            })
            .collect();
        let r = self.execute(&mut b)?;
        let state = |id: &str, h: &StateHandles| -> Result<VehicleState, VarError> {
            Ok(VehicleState {
                id: id.to_owned(),
                position: r.get(h.0)?,
                speed: r.get(h.1)?,
                angle: r.get(h.2)?,
                road: r.owned(h.3)?,
                lane: r.owned(h.4)?,
                lane_position: r.get(h.5)?,
                route: r.owned(h.6)?,
                route_index: r.get(h.7)?,
                length: r.get(h.8)?,
            })
        };
        Ok(ids
            .iter()
            .zip(&handles)
            .map(|(id, h)| state(id.as_ref(), h))
            .collect())
    }
}
