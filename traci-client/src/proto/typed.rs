//! Typed variable descriptors: a [`Var<T>`] names a domain, a variable id and the Rust type of
//! its value, so adding a variable to the client is one `const` line (see `crate::vars`).

use super::ProtoError;
use super::constants as c;
use super::value::{Color, DoubleList, OwnedValue, Pos2D, Pos3D, Shape, StrList, Value};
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
    /// Converts a decoded value, checking its type.
    fn from_value(v: Value<'_>) -> Result<Self::Ref<'_>, ProtoError>;
    /// Copies the borrowed form.
    fn to_owned(r: Self::Ref<'_>) -> Self::Owned;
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
