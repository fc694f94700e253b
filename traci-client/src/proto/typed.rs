//! Typed variable descriptors: a [`Var<T>`] names a domain, a variable id and the Rust type of
//! its value, so adding a variable to the client is one `const` line (see `crate::vars`).

use super::constants as c;
use super::value::{Color, DoubleList, OwnedValue, Pos2D, Pos3D, Shape, StrList, Value};
use super::{ProtoError, Reader};
use std::marker::PhantomData;

/// The command ids of one TraCI domain (vehicle, edge, simulation…).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Domain {
    /// GET command id (also the id naming the domain in context subscriptions).
    pub get: u8,
    /// GET response id.
    pub get_response: u8,
    /// SET command id.
    pub set: u8,
    /// Variable subscription command id.
    pub subscribe: u8,
    /// Variable subscription response id.
    pub subscribe_response: u8,
    /// Context subscription command id.
    pub context: u8,
    /// Context subscription response id.
    pub context_response: u8,
}

macro_rules! domain {
    ($name:ident, $doc:literal, $get:ident, $resp:ident, $set:ident, $sub:ident, $subr:ident, $ctx:ident, $ctxr:ident) => {
        #[doc = $doc]
        pub const $name: Domain = Domain {
            get: c::$get,
            get_response: c::$resp,
            set: c::$set,
            subscribe: c::$sub,
            subscribe_response: c::$subr,
            context: c::$ctx,
            context_response: c::$ctxr,
        };
    };
}

impl Domain {
    domain!(
        VEHICLE,
        "Vehicles.",
        CMD_GET_VEHICLE_VARIABLE,
        RESPONSE_GET_VEHICLE_VARIABLE,
        CMD_SET_VEHICLE_VARIABLE,
        CMD_SUBSCRIBE_VEHICLE_VARIABLE,
        RESPONSE_SUBSCRIBE_VEHICLE_VARIABLE,
        CMD_SUBSCRIBE_VEHICLE_CONTEXT,
        RESPONSE_SUBSCRIBE_VEHICLE_CONTEXT
    );
    domain!(
        SIMULATION,
        "The simulation itself.",
        CMD_GET_SIM_VARIABLE,
        RESPONSE_GET_SIM_VARIABLE,
        CMD_SET_SIM_VARIABLE,
        CMD_SUBSCRIBE_SIM_VARIABLE,
        RESPONSE_SUBSCRIBE_SIM_VARIABLE,
        CMD_SUBSCRIBE_SIM_CONTEXT,
        RESPONSE_SUBSCRIBE_SIM_CONTEXT
    );
    domain!(
        EDGE,
        "Edges.",
        CMD_GET_EDGE_VARIABLE,
        RESPONSE_GET_EDGE_VARIABLE,
        CMD_SET_EDGE_VARIABLE,
        CMD_SUBSCRIBE_EDGE_VARIABLE,
        RESPONSE_SUBSCRIBE_EDGE_VARIABLE,
        CMD_SUBSCRIBE_EDGE_CONTEXT,
        RESPONSE_SUBSCRIBE_EDGE_CONTEXT
    );
    domain!(
        LANE,
        "Lanes.",
        CMD_GET_LANE_VARIABLE,
        RESPONSE_GET_LANE_VARIABLE,
        CMD_SET_LANE_VARIABLE,
        CMD_SUBSCRIBE_LANE_VARIABLE,
        RESPONSE_SUBSCRIBE_LANE_VARIABLE,
        CMD_SUBSCRIBE_LANE_CONTEXT,
        RESPONSE_SUBSCRIBE_LANE_CONTEXT
    );
    domain!(
        ROUTE,
        "Routes.",
        CMD_GET_ROUTE_VARIABLE,
        RESPONSE_GET_ROUTE_VARIABLE,
        CMD_SET_ROUTE_VARIABLE,
        CMD_SUBSCRIBE_ROUTE_VARIABLE,
        RESPONSE_SUBSCRIBE_ROUTE_VARIABLE,
        CMD_SUBSCRIBE_ROUTE_CONTEXT,
        RESPONSE_SUBSCRIBE_ROUTE_CONTEXT
    );
    domain!(
        POI,
        "Points of interest.",
        CMD_GET_POI_VARIABLE,
        RESPONSE_GET_POI_VARIABLE,
        CMD_SET_POI_VARIABLE,
        CMD_SUBSCRIBE_POI_VARIABLE,
        RESPONSE_SUBSCRIBE_POI_VARIABLE,
        CMD_SUBSCRIBE_POI_CONTEXT,
        RESPONSE_SUBSCRIBE_POI_CONTEXT
    );
    domain!(
        VEHICLE_TYPE,
        "Vehicle types.",
        CMD_GET_VEHICLETYPE_VARIABLE,
        RESPONSE_GET_VEHICLETYPE_VARIABLE,
        CMD_SET_VEHICLETYPE_VARIABLE,
        CMD_SUBSCRIBE_VEHICLETYPE_VARIABLE,
        RESPONSE_SUBSCRIBE_VEHICLETYPE_VARIABLE,
        CMD_SUBSCRIBE_VEHICLETYPE_CONTEXT,
        RESPONSE_SUBSCRIBE_VEHICLETYPE_CONTEXT
    );
    domain!(
        JUNCTION,
        "Junctions.",
        CMD_GET_JUNCTION_VARIABLE,
        RESPONSE_GET_JUNCTION_VARIABLE,
        CMD_SET_JUNCTION_VARIABLE,
        CMD_SUBSCRIBE_JUNCTION_VARIABLE,
        RESPONSE_SUBSCRIBE_JUNCTION_VARIABLE,
        CMD_SUBSCRIBE_JUNCTION_CONTEXT,
        RESPONSE_SUBSCRIBE_JUNCTION_CONTEXT
    );
    domain!(
        POLYGON,
        "Polygons (shapes drawn in sumo-gui).",
        CMD_GET_POLYGON_VARIABLE,
        RESPONSE_GET_POLYGON_VARIABLE,
        CMD_SET_POLYGON_VARIABLE,
        CMD_SUBSCRIBE_POLYGON_VARIABLE,
        RESPONSE_SUBSCRIBE_POLYGON_VARIABLE,
        CMD_SUBSCRIBE_POLYGON_CONTEXT,
        RESPONSE_SUBSCRIBE_POLYGON_CONTEXT
    );
    domain!(
        GUI,
        "The sumo-gui view.",
        CMD_GET_GUI_VARIABLE,
        RESPONSE_GET_GUI_VARIABLE,
        CMD_SET_GUI_VARIABLE,
        CMD_SUBSCRIBE_GUI_VARIABLE,
        RESPONSE_SUBSCRIBE_GUI_VARIABLE,
        CMD_SUBSCRIBE_GUI_CONTEXT,
        RESPONSE_SUBSCRIBE_GUI_CONTEXT
    );
}

/// A variable of a domain whose value decodes as `T`.
#[derive(Debug)]
pub struct Var<T> {
    /// The domain the variable belongs to.
    pub domain: Domain,
    /// The variable id byte.
    pub var: u8,
    _t: PhantomData<fn() -> T>,
}

impl<T> Clone for Var<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Var<T> {}

impl<T> Var<T> {
    /// Names variable `var` of `domain`.
    pub const fn new(domain: Domain, var: u8) -> Self {
        Var {
            domain,
            var,
            _t: PhantomData,
        }
    }
}

/// Why a typed value could not be produced.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VarError {
    /// SUMO answered this variable (or command) with an error.
    #[error("sumo error: {0}")]
    Sumo(String),
    /// The variable was not part of the result.
    #[error("variable 0x{0:02x} not in result")]
    Missing(u8),
    /// The value had another type or was malformed.
    #[error("{0}")]
    Proto(ProtoError),
}

/// A Rust type a TraCI value decodes into, borrowed (`Ref`) or owned (`Owned`).
pub trait VarType {
    /// The borrowed form (no allocation).
    type Ref<'a>;
    /// The owned form.
    type Owned;
    /// Whether the value decodes as any TraCI value does (its type byte and, for a compound,
    /// its item count say where it ends); `false` for a value only [`Self::decode`] reads.
    const SELF_DESCRIBING: bool = true;
    /// Converts a decoded value, checking its type.
    fn from_value(v: Value<'_>) -> Result<Self::Ref<'_>, ProtoError>;
    /// Copies the borrowed form.
    fn to_owned(r: Self::Ref<'_>) -> Self::Owned;
    /// Reads a typed value at `r` (type byte and body).
    fn decode<'a>(r: &mut Reader<'a>) -> Result<Self::Ref<'a>, ProtoError> {
        Self::from_value(Value::decode(r)?)
    }
}

fn mismatch(expected: u8, v: &Value<'_>) -> ProtoError {
    ProtoError::UnexpectedType {
        expected,
        found: v.type_id(),
    }
}

macro_rules! plain {
    ($t:ty, $variant:ident, $id:expr) => {
        impl VarType for $t {
            type Ref<'a> = $t;
            type Owned = $t;
            fn from_value(v: Value<'_>) -> Result<$t, ProtoError> {
                match v {
                    Value::$variant(x) => Ok(x),
                    other => Err(mismatch($id, &other)),
                }
            }
            fn to_owned(r: $t) -> $t {
                r
            }
        }
    };
}
plain!(f64, Double, c::TYPE_DOUBLE);
plain!(i32, Int, c::TYPE_INTEGER);
plain!(u8, UByte, c::TYPE_UBYTE);
plain!(i8, Byte, c::TYPE_BYTE);
plain!(Pos2D, Pos2D, c::POSITION_2D);
plain!(Pos3D, Pos3D, c::POSITION_3D);
plain!(Color, Color, c::TYPE_COLOR);

macro_rules! borrowed {
    ($t:ty, $r:ty, $variant:ident, $id:expr, $own:expr) => {
        impl VarType for $t {
            type Ref<'a> = $r;
            type Owned = $t;
            fn from_value(v: Value<'_>) -> Result<Self::Ref<'_>, ProtoError> {
                match v {
                    Value::$variant(x) => Ok(x),
                    other => Err(mismatch($id, &other)),
                }
            }
            fn to_owned(r: Self::Ref<'_>) -> $t {
                $own(r)
            }
        }
    };
}
borrowed!(String, &'a str, Str, c::TYPE_STRING, str::to_owned);
borrowed!(
    Vec<String>,
    StrList<'a>,
    StrList,
    c::TYPE_STRINGLIST,
    |l: StrList<'_>| l.to_vec()
);
borrowed!(
    Vec<Pos2D>,
    Shape<'a>,
    Polygon,
    c::TYPE_POLYGON,
    |s: Shape<'_>| s.to_vec()
);
borrowed!(
    Vec<f64>,
    DoubleList<'a>,
    DoubleList,
    c::TYPE_DOUBLELIST,
    |l: DoubleList<'_>| l.iter().collect()
);

impl VarType for OwnedValue {
    type Ref<'a> = Value<'a>;
    type Owned = OwnedValue;
    fn from_value(v: Value<'_>) -> Result<Value<'_>, ProtoError> {
        Ok(v)
    }
    fn to_owned(r: Value<'_>) -> OwnedValue {
        r.to_owned_value()
    }
}

/// A geographic position.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LonLat {
    /// Longitude in degrees.
    pub lon: f64,
    /// Latitude in degrees.
    pub lat: f64,
}

impl VarType for LonLat {
    type Ref<'a> = LonLat;
    type Owned = LonLat;
    fn from_value(v: Value<'_>) -> Result<LonLat, ProtoError> {
        match v {
            Value::LonLat(lon, lat) => Ok(LonLat { lon, lat }),
            other => Err(mismatch(c::POSITION_LON_LAT, &other)),
        }
    }
    fn to_owned(r: LonLat) -> LonLat {
        r
    }
}

/// A position on the road network: edge, offset along it, lane index.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RoadPosition {
    /// Edge id.
    pub edge: String,
    /// Offset from the edge start in metres.
    pub pos: f64,
    /// Lane index (0 = rightmost).
    pub lane: u8,
}

impl VarType for RoadPosition {
    type Ref<'a> = RoadPosition;
    type Owned = RoadPosition;
    fn from_value(v: Value<'_>) -> Result<RoadPosition, ProtoError> {
        match v {
            Value::Roadmap(edge, pos, lane) => Ok(RoadPosition {
                edge: edge.to_owned(),
                pos,
                lane,
            }),
            other => Err(mismatch(c::POSITION_ROADMAP, &other)),
        }
    }
    fn to_owned(r: RoadPosition) -> RoadPosition {
        r
    }
}

/// One planned stop of a vehicle (`TraCINextStopData`), as `vehicle.getStops` returns it.
/// Times are SUMO seconds; [`c::INVALID_DOUBLE_VALUE`] (-2^30) marks one not set (`until`
/// without an until-time, `arrival` of a stop not reached yet).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct NextStop {
    /// Lane id.
    pub lane: String,
    /// Start position on the lane (m).
    pub start_pos: f64,
    /// End position on the lane (m): where the front halts on a free stop.
    pub end_pos: f64,
    /// Stopping place id (bus stop, parking area, ...; empty for a plain lane stop).
    pub stopping_place: String,
    /// `getStops` flags: 1 parking, 2 person-triggered, 4 container-triggered, 8 bus stop,
    /// 16 container stop, 32 charging station, 64 parking area.
    pub flags: i32,
    /// Stop duration (s); the remaining duration once the stop is reached.
    pub duration: f64,
    /// Earliest departure (SUMO time).
    pub until: f64,
    /// Intended arrival (SUMO time).
    pub intended_arrival: f64,
    /// Actual arrival (SUMO time) once reached.
    pub arrival: f64,
    /// Actual departure (SUMO time) of a past stop.
    pub depart: f64,
    /// Vehicle split off at the stop.
    pub split: String,
    /// Vehicle joined at the stop.
    pub join: String,
    /// Activity description.
    pub act_type: String,
    /// Trip id.
    pub trip_id: String,
    /// Line.
    pub line: String,
    /// Speed of a waypoint stop passed without halting (m/s; 0 for a real stop).
    pub speed: f64,
}

/// A vehicle's stop list (`VAR_NEXT_STOPS2`): a compound of the stop count, then sixteen
/// items per stop. SUMO 1.28's compound header does not count the items (it says 9 for two
/// stops), so the list is read by the stop count, as SUMO's Python client reads it. Ask it with
/// [`crate::Batch::vehicle_stops`], which sends the limit SUMO requires.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct NextStops(pub Vec<NextStop>);

/// Items per stop in a [`NextStops`] compound.
const STOP_ITEMS: usize = 16;

impl NextStops {
    /// The stops of the compound items `it` (the count, then sixteen items per stop).
    fn read<'a>(
        mut next: impl FnMut() -> Result<Value<'a>, ProtoError>,
    ) -> Result<NextStops, ProtoError> {
        let n = i32::from_value(next()?)?;
        if !(0..=1 << 16).contains(&n) {
            return Err(ProtoError::BadLength {
                what: "stop list",
                len: i64::from(n),
            });
        }
        let mut stops = Vec::with_capacity(n as usize);
        for _ in 0..n {
            stops.push(NextStop {
                lane: String::from_value(next()?)?.to_owned(),
                end_pos: f64::from_value(next()?)?,
                stopping_place: String::from_value(next()?)?.to_owned(),
                flags: i32::from_value(next()?)?,
                duration: f64::from_value(next()?)?,
                until: f64::from_value(next()?)?,
                start_pos: f64::from_value(next()?)?,
                intended_arrival: f64::from_value(next()?)?,
                arrival: f64::from_value(next()?)?,
                depart: f64::from_value(next()?)?,
                split: String::from_value(next()?)?.to_owned(),
                join: String::from_value(next()?)?.to_owned(),
                act_type: String::from_value(next()?)?.to_owned(),
                trip_id: String::from_value(next()?)?.to_owned(),
                line: String::from_value(next()?)?.to_owned(),
                speed: f64::from_value(next()?)?,
            });
        }
        Ok(NextStops(stops))
    }
}

impl VarType for NextStops {
    type Ref<'a> = NextStops;
    type Owned = NextStops;
    const SELF_DESCRIBING: bool = false;
    fn decode<'a>(r: &mut Reader<'a>) -> Result<NextStops, ProtoError> {
        let ty = r.u8()?;
        if ty != c::TYPE_COMPOUND {
            return Err(ProtoError::UnexpectedType {
                expected: c::TYPE_COMPOUND,
                found: ty,
            });
        }
        // The header's count, not the items' (see the type's doc).
        r.bytes(4)?;
        NextStops::read(|| Value::decode(r))
    }
    /// A compound whose header counts its items (as the codec's own encoder writes it).
    fn from_value(v: Value<'_>) -> Result<NextStops, ProtoError> {
        let Value::Compound(cp) = v else {
            return Err(mismatch(c::TYPE_COMPOUND, &v));
        };
        let mut it = cp.iter();
        let stops = NextStops::read(|| it.next().ok_or(ProtoError::TooShort("stop list")))?;
        if cp.len() != 1 + stops.0.len() * STOP_ITEMS {
            return Err(ProtoError::BadLength {
                what: "stop list compound",
                len: cp.len() as i64,
            });
        }
        Ok(stops)
    }
    fn to_owned(r: NextStops) -> NextStops {
        r
    }
}

/// A routing result (`TraCIStage`), as returned by `simulation.findRoute`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Stage {
    /// Stage type (`STAGE_DRIVING` etc.).
    pub stage_type: i32,
    /// Vehicle type used.
    pub vtype: String,
    /// Public transport line.
    pub line: String,
    /// Destination stop.
    pub dest_stop: String,
    /// Edges of the route.
    pub edges: Vec<String>,
    /// Estimated travel time in seconds.
    pub travel_time: f64,
    /// Routing cost.
    pub cost: f64,
    /// Route length in metres.
    pub length: f64,
    /// Intended vehicle.
    pub intended: String,
    /// Departure time.
    pub depart: f64,
    /// Departure position.
    pub depart_pos: f64,
    /// Arrival position.
    pub arrival_pos: f64,
    /// Description.
    pub description: String,
}

impl VarType for Stage {
    type Ref<'a> = Stage;
    type Owned = Stage;
    fn from_value(v: Value<'_>) -> Result<Stage, ProtoError> {
        let Value::Compound(cp) = v else {
            return Err(mismatch(c::TYPE_COMPOUND, &v));
        };
        if cp.len() != 13 {
            return Err(ProtoError::BadLength {
                what: "stage compound",
                len: cp.len() as i64,
            });
        }
        let mut it = cp.iter();
        let mut next = || it.next().ok_or(ProtoError::TooShort("stage"));
        Ok(Stage {
            stage_type: i32::from_value(next()?)?,
            vtype: String::from_value(next()?)?.to_owned(),
            line: String::from_value(next()?)?.to_owned(),
            dest_stop: String::from_value(next()?)?.to_owned(),
            edges: Vec::<String>::from_value(next()?)?.to_vec(),
            travel_time: f64::from_value(next()?)?,
            cost: f64::from_value(next()?)?,
            length: f64::from_value(next()?)?,
            intended: String::from_value(next()?)?.to_owned(),
            depart: f64::from_value(next()?)?,
            depart_pos: f64::from_value(next()?)?,
            arrival_pos: f64::from_value(next()?)?,
            description: String::from_value(next()?)?.to_owned(),
        })
    }
    fn to_owned(r: Stage) -> Stage {
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::proto::{Reader, writer as w};

    fn stop_items(o: &mut Vec<u8>, lane: &str, end: f64, duration: f64, arrival: f64) {
        w::put_typed_string(o, lane);
        w::put_typed_f64(o, end);
        w::put_typed_string(o, "stop_b");
        w::put_typed_i32(o, 8);
        w::put_typed_f64(o, duration);
        w::put_typed_f64(o, c::INVALID_DOUBLE_VALUE);
        w::put_typed_f64(o, 150.0);
        for t in [c::INVALID_DOUBLE_VALUE, arrival, c::INVALID_DOUBLE_VALUE] {
            w::put_typed_f64(o, t);
        }
        for s in ["", "", "", "", "L1"] {
            w::put_typed_string(o, s);
        }
        w::put_typed_f64(o, 0.0);
    }

    #[test]
    fn a_stop_list_decodes_in_sumos_field_order() {
        // The layout SUMO 1.28 answers `getStops` with (what traci's `_readStopData` reads),
        // its compound header saying 9 for two stops.
        let mut o = Vec::new();
        w::put_compound(&mut o, 9);
        w::put_typed_i32(&mut o, 2);
        stop_items(&mut o, "B0C0_0", 170.0, 19.75, 158.25);
        stop_items(&mut o, "D0E0_0", 165.0, 20.0, c::INVALID_DOUBLE_VALUE);
        let mut r = Reader::new(&o);
        let NextStops(stops) = NextStops::decode(&mut r).unwrap();
        assert!(r.rest().is_empty());
        // Every truncation is an error, never a panic.
        for n in 0..o.len() {
            assert!(
                NextStops::decode(&mut Reader::new(&o[..n])).is_err(),
                "{n} bytes"
            );
        }
        // A compound counting its items decodes as a value too.
        let mut counted = Vec::new();
        w::put_compound(&mut counted, 1 + 2 * 16);
        counted.extend_from_slice(&o[5..]);
        let v = Value::decode(&mut Reader::new(&counted)).unwrap();
        assert_eq!(NextStops::from_value(v).unwrap().0, stops);
        assert_eq!(stops.len(), 2);
        let s = &stops[0];
        assert_eq!(
            (s.lane.as_str(), s.stopping_place.as_str()),
            ("B0C0_0", "stop_b")
        );
        assert_eq!((s.start_pos, s.end_pos, s.duration), (150.0, 170.0, 19.75));
        assert_eq!((s.flags, s.arrival, s.line.as_str()), (8, 158.25, "L1"));
        assert_eq!(s.until, c::INVALID_DOUBLE_VALUE);
        assert_eq!(
            (stops[1].end_pos, stops[1].arrival),
            (165.0, c::INVALID_DOUBLE_VALUE)
        );
        // An empty list, and a count that disagrees with the items, are told apart.
        let mut o = Vec::new();
        w::put_compound(&mut o, 1);
        w::put_typed_i32(&mut o, 0);
        let v = Value::decode(&mut Reader::new(&o)).unwrap();
        assert_eq!(NextStops::from_value(v).unwrap(), NextStops(Vec::new()));
        let mut o = Vec::new();
        w::put_compound(&mut o, 1);
        w::put_typed_i32(&mut o, 1);
        let v = Value::decode(&mut Reader::new(&o)).unwrap();
        assert!(NextStops::from_value(v).is_err());
    }
}
