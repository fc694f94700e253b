//! Batches: many commands queued into one message, sent in one write and answered by SUMO in one
//! reply. Each command gets a typed [`Handle`]; the [`BatchReply`] yields each command's value or
//! its own error, so one failing command (a vehicle that just left) leaves the others intact.

use crate::proto::constants as c;
use crate::proto::frame::{self, read_command};
use crate::proto::response::{expect_end, read_status};
use crate::proto::typed::{Domain, LonLat, NextStops, RoadPosition, Stage, Var, VarError, VarType};
use crate::proto::value::{Color, Pos2D, Value};
use crate::proto::{ProtoError, Reader, request, writer as w};
use std::marker::PhantomData;
use std::ops::Range;

/// What the reply to one queued command looks like.
#[derive(Debug, Clone)]
pub(crate) enum Kind {
    /// A status response only (SET and control commands).
    Status { cmd: u8 },
    /// Status, then (if OK) a GET response for `var` of the object whose id sits at `id` in the
    /// request buffer.
    Get {
        cmd: u8,
        response: u8,
        var: u8,
        id: Range<u32>,
        /// The value's own decoder, for a type whose value is not self-describing (see
        /// [`VarType::SELF_DESCRIBING`]); `None`: any TraCI value.
        check: Option<ValueCheck>,
    },
    /// Status, then (if OK and `on`) the immediate subscription result with id `response`.
    Subscribe {
        cmd: u8,
        response: u8,
        on: bool,
        id: Range<u32>,
    },
}

/// Checks that a value of one type is at the reader, leaving it after the value.
pub(crate) type ValueCheck = fn(&mut Reader<'_>) -> Result<(), ProtoError>;

fn check_value<T: VarType>(r: &mut Reader<'_>) -> Result<(), ProtoError> {
    T::decode(r).map(drop)
}

impl Kind {
    pub(crate) fn cmd(&self) -> u8 {
        match self {
            Kind::Status { cmd } | Kind::Get { cmd, .. } | Kind::Subscribe { cmd, .. } => *cmd,
        }
    }
}

/// A queue of commands sent as one message. Cloning copies the queued commands, so a fixed
/// set of queries is encoded once and cloned per use (its handles stay valid in the clone).
#[derive(Debug, Clone)]
pub struct Batch {
    pub(crate) buf: Vec<u8>,
    pub(crate) kinds: Vec<Kind>,
}

impl Default for Batch {
    fn default() -> Self {
        Self::new()
    }
}

/// A typed reference to one queued command's result.
#[derive(Debug)]
pub struct Handle<T> {
    index: u32,
    _t: PhantomData<fn() -> T>,
}

impl<T> Clone for Handle<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Handle<T> {}

impl<T> Handle<T> {
    /// Position of the command in its batch.
    pub fn index(&self) -> usize {
        self.index as usize
    }
}

/// Parameters of `vehicle.setStop`.
#[derive(Debug, Clone, PartialEq)]
pub struct StopRequest {
    /// Edge (or stopping place id when `flags` says so).
    pub edge: String,
    /// End position on the edge, metres.
    pub pos: f64,
    /// Lane index.
    pub lane: u8,
    /// Stop duration, seconds (`INVALID_DOUBLE_VALUE` = none).
    pub duration: f64,
    /// `STOP_*` flags.
    pub flags: u8,
    /// Start position, metres (`INVALID_DOUBLE_VALUE` = default).
    pub start_pos: f64,
    /// Stop until this time, seconds (`INVALID_DOUBLE_VALUE` = none).
    pub until: f64,
}

impl StopRequest {
    /// A plain stop at `pos` on lane `lane` of `edge` for `duration` seconds.
    pub fn new(edge: impl Into<String>, pos: f64, lane: u8, duration: f64) -> Self {
        StopRequest {
            edge: edge.into(),
            pos,
            lane,
            duration,
            flags: c::STOP_DEFAULT,
            start_pos: c::INVALID_DOUBLE_VALUE,
            until: c::INVALID_DOUBLE_VALUE,
        }
    }
}

impl Batch {
    /// An empty batch.
    pub fn new() -> Self {
        let mut buf = Vec::with_capacity(256);
        frame::begin_message(&mut buf);
        Batch {
            buf,
            kinds: Vec::new(),
        }
    }

    /// Removes all commands, keeping the buffers for reuse.
    pub fn clear(&mut self) {
        frame::begin_message(&mut self.buf);
        self.kinds.clear();
    }

    /// Number of queued commands.
    pub fn len(&self) -> usize {
        self.kinds.len()
    }

    /// True when nothing is queued.
    pub fn is_empty(&self) -> bool {
        self.kinds.is_empty()
    }

    fn push<T>(&mut self, kind: Kind) -> Handle<T> {
        self.kinds.push(kind);
        Handle {
            index: (self.kinds.len() - 1) as u32,
            _t: PhantomData,
        }
    }

    /// Queues a GET of `var` for object `id`.
    pub fn get<T: VarType>(&mut self, var: Var<T>, id: &str) -> Handle<T> {
        self.get_with(var, id, |_| {})
    }

    /// Queues a GET with typed parameters appended by `params`.
    pub fn get_with<T: VarType>(
        &mut self,
        var: Var<T>,
        id: &str,
        params: impl FnOnce(&mut Vec<u8>),
    ) -> Handle<T> {
        let d = var.domain;
        let start = self.buf.len();
        request::get(&mut self.buf, d, var.var, id, params);
        // Locate the id inside the request so the answer can be checked without copying it.
        let header = if self.buf[start] == 0 { 6 } else { 2 };
        let id_at = (start + header + 1 + 4) as u32;
        self.push(Kind::Get {
            cmd: d.get,
            response: d.get_response,
            var: var.var,
            id: id_at..id_at + id.len() as u32,
            check: (!T::SELF_DESCRIBING).then_some(check_value::<T> as ValueCheck),
        })
    }

    /// Queues a variable subscription to `vars` of `id` (empty `vars` unsubscribes). Sent with
    /// [`crate::Client::step_with`], new vehicles are subscribed in the same round trip as the step.
    pub fn subscribe(&mut self, domain: Domain, id: &str, vars: &[u8]) -> Handle<()> {
        let start = self.buf.len();
        let (b, e) = (request::SUBSCRIBE_BEGIN, request::SUBSCRIBE_END);
        request::subscribe(&mut self.buf, domain, id, vars, b, e);
        self.push_subscription(start, domain.subscribe, domain.subscribe_response, vars, id)
    }

    /// Queues a context subscription: `vars` of every `target` object within `range` metres of
    /// `id` (`range` [`crate::client::ALL_RANGE`] and domain SIMULATION: every vehicle).
    pub fn subscribe_context(
        &mut self,
        domain: Domain,
        id: &str,
        target: Domain,
        range: f64,
        vars: &[u8],
    ) -> Handle<()> {
        let start = self.buf.len();
        let (b, e) = (request::SUBSCRIBE_BEGIN, request::SUBSCRIBE_END);
        request::subscribe_context(&mut self.buf, domain, id, target, range, vars, b, e);
        self.push_subscription(start, domain.context, domain.context_response, vars, id)
    }

    /// Records the subscription command just written at `start`: its object id sits after the
    /// command's header (6 bytes in the extended length form, else 2), the begin and end
    /// times (16) and the id's length (4).
    fn push_subscription(
        &mut self,
        start: usize,
        cmd: u8,
        response: u8,
        vars: &[u8],
        id: &str,
    ) -> Handle<()> {
        let header = if self.buf[start] == 0 { 6 } else { 2 };
        let id_at = (start + header + 16 + 4) as u32;
        self.push(Kind::Subscribe {
            cmd,
            response,
            on: !vars.is_empty(),
            id: id_at..id_at + id.len() as u32,
        })
    }

    /// The object id of queued command `i`, for GETs and subscriptions.
    pub(crate) fn object_of(&self, kind: &Kind) -> &str {
        let r = match kind {
            Kind::Get { id, .. } | Kind::Subscribe { id, .. } => id.clone(),
            Kind::Status { .. } => 0..0,
        };
        let bytes = self
            .buf
            .get(r.start as usize..r.end as usize)
            .unwrap_or(&[]);
        std::str::from_utf8(bytes).unwrap_or("")
    }

    /// Queues a SET of `var` of `id`; `value` appends the typed value.
    pub fn set_raw(
        &mut self,
        domain: Domain,
        var: u8,
        id: &str,
        value: impl FnOnce(&mut Vec<u8>),
    ) -> Handle<()> {
        request::set(&mut self.buf, domain, var, id, value);
        self.push(Kind::Status { cmd: domain.set })
    }

    /// Queues `simulation.convertGeo(x, y)`: network coordinates to lon/lat.
    pub fn convert_to_geo(&mut self, x: f64, y: f64) -> Handle<LonLat> {
        let var = Var::<LonLat>::new(Domain::SIMULATION, c::POSITION_CONVERSION);
        self.get_with(var, "", |o| {
            w::put_compound(o, 2);
            w::put_pos2d(o, x, y);
            w::put_typed_ubyte(o, c::POSITION_LON_LAT);
        })
    }

    /// Queues `simulation.convertGeo(lon, lat, fromGeo=True)`: lon/lat to network coordinates.
    pub fn convert_from_geo(&mut self, lon: f64, lat: f64) -> Handle<Pos2D> {
        let var = Var::<Pos2D>::new(Domain::SIMULATION, c::POSITION_CONVERSION);
        self.get_with(var, "", |o| {
            w::put_compound(o, 2);
            w::put_lonlat(o, lon, lat);
            w::put_typed_ubyte(o, c::POSITION_2D);
        })
    }

    /// Queues `simulation.convert2D(edge, pos, lane)`: road position to network coordinates.
    pub fn convert_road_to_xy(&mut self, edge: &str, pos: f64, lane: u8) -> Handle<Pos2D> {
        let var = Var::<Pos2D>::new(Domain::SIMULATION, c::POSITION_CONVERSION);
        self.get_with(var, "", |o| {
            w::put_compound(o, 2);
            w::put_roadmap(o, edge, pos, lane);
            w::put_typed_ubyte(o, c::POSITION_2D);
        })
    }

    /// Queues `simulation.convertRoad(x, y)`: network coordinates to the nearest road position.
    pub fn convert_xy_to_road(&mut self, x: f64, y: f64, vclass: &str) -> Handle<RoadPosition> {
        let var = Var::<RoadPosition>::new(Domain::SIMULATION, c::POSITION_CONVERSION);
        self.get_with(var, "", |o| {
            w::put_compound(o, 3);
            w::put_pos2d(o, x, y);
            w::put_typed_ubyte(o, c::POSITION_ROADMAP);
            w::put_typed_string(o, vclass);
        })
    }

    /// Queues `simulation.findRoute(from, to, vtype, depart, routing_mode)`.
    pub fn find_route(
        &mut self,
        from: &str,
        to: &str,
        vtype: &str,
        depart: f64,
        routing_mode: i32,
    ) -> Handle<Stage> {
        let var = Var::<Stage>::new(Domain::SIMULATION, c::FIND_ROUTE);
        self.get_with(var, "", |o| {
            w::put_compound(o, 7);
            w::put_typed_string(o, from);
            w::put_typed_string(o, to);
            w::put_typed_string(o, vtype);
            w::put_typed_f64(o, depart);
            w::put_typed_i32(o, routing_mode);
            w::put_typed_f64(o, 0.0);
            w::put_typed_f64(o, c::INVALID_DOUBLE_VALUE);
        })
    }

    /// Queues `vehicle.getStops(id, limit)`: the planned stops, the one the vehicle is at
    /// first (`limit` 0: all of them; n > 0: the next n; n < 0: up to n past ones).
    pub fn vehicle_stops(&mut self, id: &str, limit: i32) -> Handle<NextStops> {
        let var = crate::vars::vehicle::NEXT_STOPS2;
        self.get_with(var, id, |o| w::put_typed_i32(o, limit))
    }

    /// Queues `vehicle.setStop`.
    pub fn vehicle_set_stop(&mut self, id: &str, stop: &StopRequest) -> Handle<()> {
        self.set_raw(Domain::VEHICLE, c::CMD_STOP, id, |o| {
            w::put_compound(o, 7);
            w::put_typed_string(o, &stop.edge);
            w::put_typed_f64(o, stop.pos);
            w::put_typed_byte(o, stop.lane as i8);
            w::put_typed_f64(o, stop.duration);
            w::put_typed_byte(o, stop.flags as i8);
            w::put_typed_f64(o, stop.start_pos);
            w::put_typed_f64(o, stop.until);
        })
    }

    /// Queues `vehicle.moveToXY(id, edge, lane, x, y, angle, keep_route)` (match threshold 100 m).
    #[allow(clippy::too_many_arguments)]
    pub fn vehicle_move_to_xy(
        &mut self,
        id: &str,
        edge: &str,
        lane: i32,
        x: f64,
        y: f64,
        angle: f64,
        keep_route: u8,
    ) -> Handle<()> {
        self.set_raw(Domain::VEHICLE, c::MOVE_TO_XY, id, |o| {
            w::put_compound(o, 7);
            w::put_typed_string(o, edge);
            w::put_typed_i32(o, lane);
            w::put_typed_f64(o, x);
            w::put_typed_f64(o, y);
            w::put_typed_f64(o, angle);
            w::put_typed_byte(o, keep_route as i8);
            w::put_typed_f64(o, 100.0);
        })
    }

    /// Queues `vehicle.add(id, route, vtype, depart)` with SUMO's defaults for the rest
    /// (`depart` like `"now"` or `"12.5"`).
    pub fn vehicle_add(&mut self, id: &str, route: &str, vtype: &str, depart: &str) -> Handle<()> {
        let fields = [
            route, vtype, depart, "first", "base", "0", "current", "max", "current", "", "", "",
        ];
        self.set_raw(Domain::VEHICLE, c::ADD_FULL, id, |o| {
            w::put_compound(o, 14);
            for f in fields {
                w::put_typed_string(o, f);
            }
            w::put_typed_i32(o, 0);
            w::put_typed_i32(o, 0);
        })
    }

    /// Queues `vehicle.remove(id, reason)` (`REMOVE_VAPORIZED` is Python's default).
    pub fn vehicle_remove(&mut self, id: &str, reason: u8) -> Handle<()> {
        self.set_raw(Domain::VEHICLE, c::REMOVE, id, |o| {
            w::put_typed_byte(o, reason as i8)
        })
    }

    /// Queues `route.add(id, edges)`.
    pub fn route_add<S: AsRef<str>>(&mut self, id: &str, edges: &[S]) -> Handle<()> {
        self.set_raw(Domain::ROUTE, c::ADD, id, |o| {
            w::put_typed_string_list(o, edges)
        })
    }

    /// Queues `poi.add(id, x, y, color, poi_type, layer)` (no image, size 1, angle 0).
    pub fn poi_add(
        &mut self,
        id: &str,
        pos: Pos2D,
        color: Color,
        poi_type: &str,
        layer: i32,
    ) -> Handle<()> {
        self.poi_add_sized(id, pos, color, poi_type, layer, [1.0, 1.0])
    }

    /// Queues `poi.add(id, x, y, color, poi_type, layer, width=size[0], height=size[1])` (no
    /// image, angle 0): sumo-gui draws it as a disc of that diameter, metres.
    pub fn poi_add_sized(
        &mut self,
        id: &str,
        pos: Pos2D,
        color: Color,
        poi_type: &str,
        layer: i32,
        size: [f64; 2],
    ) -> Handle<()> {
        self.set_raw(Domain::POI, c::ADD, id, |o| {
            w::put_compound(o, 9);
            w::put_typed_string(o, poi_type);
            w::put_color(o, [color.r, color.g, color.b, color.a]);
            w::put_typed_i32(o, layer);
            w::put_pos2d(o, pos.x, pos.y);
            w::put_typed_string(o, "");
            w::put_typed_f64(o, size[0]);
            w::put_typed_f64(o, size[1]);
            w::put_typed_f64(o, 0.0);
            w::put_typed_string(o, "");
        })
    }

    /// Queues `polygon.add(id, shape, color, fill, poly_type, layer, line_width)`; an
    /// unfilled polygon is drawn as the line through its points.
    #[allow(clippy::too_many_arguments)]
    pub fn polygon_add(
        &mut self,
        id: &str,
        shape: &[(f64, f64)],
        color: Color,
        fill: bool,
        poly_type: &str,
        layer: i32,
        line_width: f64,
    ) -> Handle<()> {
        self.set_raw(Domain::POLYGON, c::ADD, id, |o| {
            w::put_compound(o, 6);
            w::put_typed_string(o, poly_type);
            w::put_color(o, [color.r, color.g, color.b, color.a]);
            w::put_typed_ubyte(o, u8::from(fill));
            w::put_typed_i32(o, layer);
            w::put_polygon(o, shape);
            w::put_typed_f64(o, line_width);
        })
    }

    /// Queues `polygon.remove(id, layer)`.
    pub fn polygon_remove(&mut self, id: &str, layer: i32) -> Handle<()> {
        self.set_raw(Domain::POLYGON, c::REMOVE, id, |o| {
            w::put_typed_i32(o, layer)
        })
    }

    /// Queues `vehicle.setColor(id, color)`.
    pub fn vehicle_set_color(&mut self, id: &str, color: Color) -> Handle<()> {
        self.set_raw(Domain::VEHICLE, c::VAR_COLOR, id, |o| {
            w::put_color(o, [color.r, color.g, color.b, color.a])
        })
    }

    /// Queues `gui.setBoundary(view, xmin, ymin, xmax, ymax)`: the view shows at least this
    /// box, centred on it (widened along one axis to the window's aspect ratio).
    pub fn gui_set_boundary(&mut self, view: &str, b: [f64; 4]) -> Handle<()> {
        self.set_raw(Domain::GUI, c::VAR_VIEW_BOUNDARY, view, |o| {
            w::put_polygon(o, &[(b[0], b[1]), (b[2], b[3])])
        })
    }

    /// Queues `gui.setOffset(view, x, y)`: the view's centre.
    pub fn gui_set_offset(&mut self, view: &str, pos: Pos2D) -> Handle<()> {
        self.set_raw(Domain::GUI, c::VAR_VIEW_OFFSET, view, |o| {
            w::put_pos2d(o, pos.x, pos.y)
        })
    }

    /// Queues `gui.setZoom(view, zoom)` (percent).
    pub fn gui_set_zoom(&mut self, view: &str, zoom: f64) -> Handle<()> {
        self.set_raw(Domain::GUI, c::VAR_VIEW_ZOOM, view, |o| {
            w::put_typed_f64(o, zoom)
        })
    }

    /// Queues `gui.screenshot(view, file, width, height)`, taken at the next simulation step
    /// (-1: the view's own size).
    pub fn gui_screenshot(
        &mut self,
        view: &str,
        file: &str,
        width: i32,
        height: i32,
    ) -> Handle<()> {
        self.set_raw(Domain::GUI, c::VAR_SCREENSHOT, view, |o| {
            w::put_compound(o, 3);
            w::put_typed_string(o, file);
            w::put_typed_i32(o, width);
            w::put_typed_i32(o, height);
        })
    }

    /// Queues `gui.trackVehicle(view, vehicle)` (`""` stops tracking).
    pub fn gui_track_vehicle(&mut self, view: &str, vehicle: &str) -> Handle<()> {
        self.set_raw(Domain::GUI, c::VAR_TRACK_VEHICLE, view, |o| {
            w::put_typed_string(o, vehicle)
        })
    }

    /// Queues `poi.setPosition(id, x, y)`.
    pub fn poi_set_position(&mut self, id: &str, pos: Pos2D) -> Handle<()> {
        self.set_raw(Domain::POI, c::VAR_POSITION, id, |o| {
            w::put_pos2d(o, pos.x, pos.y)
        })
    }

    /// Queues `poi.remove(id, layer)`.
    pub fn poi_remove(&mut self, id: &str, layer: i32) -> Handle<()> {
        self.set_raw(Domain::POI, c::REMOVE, id, |o| w::put_typed_i32(o, layer))
    }

    /// The finished message bytes (length prefix patched), ready to send.
    pub fn message(&mut self) -> &[u8] {
        frame::finish_message(&mut self.buf);
        &self.buf
    }
}

/// Where one command's answer sits in the reply (opaque; read through [`BatchReply`]).
#[derive(Debug, Clone)]
pub enum Entry {
    /// Answered with OK status and no value.
    #[doc(hidden)]
    Done,
    /// A value at this offset.
    #[doc(hidden)]
    Value(u32),
    /// SUMO's error text at this range.
    #[doc(hidden)]
    Sumo(u32, u32),
    /// The answer could not be decoded.
    #[doc(hidden)]
    Proto(ProtoError),
}

impl Batch {
    /// Decodes the reply payload (without the length prefix) to this batch, sans IO;
    /// `entries` is scratch storage reused between calls.
    pub fn decode<'a>(
        &self,
        payload: &'a [u8],
        entries: &'a mut Vec<Entry>,
    ) -> Result<BatchReply<'a>, ProtoError> {
        decode_reply(self, payload, entries)?;
        Ok(BatchReply {
            buf: payload,
            entries,
        })
    }
}

/// Decodes the reply to `batch` (already framed) into `entries`. A framing error aborts (the
/// rest cannot be matched to commands); anything else is recorded per command.
pub(crate) fn decode_reply(
    batch: &Batch,
    reply: &[u8],
    entries: &mut Vec<Entry>,
) -> Result<(), ProtoError> {
    let r = decode_commands(batch, reply, entries)?;
    expect_end(&r, 0)
}

/// Decodes the answers to the batch's commands and returns the reader after them (a step
/// queued behind the batch answers there).
pub(crate) fn decode_commands<'a>(
    batch: &Batch,
    reply: &'a [u8],
    entries: &mut Vec<Entry>,
) -> Result<Reader<'a>, ProtoError> {
    entries.clear();
    let mut r = Reader::new(reply);
    for kind in &batch.kinds {
        // Nearly every answer starts with the same 7 bytes: an OK status, no description.
        if r.rest().get(..7) == Some(&[7, kind.cmd(), c::RTYPE_OK, 0, 0, 0, 0][..])
            && let Kind::Get {
                response,
                var,
                check,
                ..
            } = kind
        {
            r.bytes(7)?;
            let c = read_command(&mut r)?;
            let end = r.position();
            let mut cr = Reader::at(&reply[..end], end - c.content.len());
            let id = batch.object_of(kind).as_bytes();
            entries.push(
                match check_get(c.id, (*response, *var, *check), id, &mut cr) {
                    Ok(at) => Entry::Value(at),
                    Err(e) => Entry::Proto(e),
                },
            );
            continue;
        }
        let status = read_status(&mut r, kind.cmd())?;
        if !status.is_ok() {
            let end = r.position() as u32;
            entries.push(Entry::Sumo(end - status.description.len() as u32, end));
            continue;
        }
        entries.push(match kind {
            Kind::Status { .. } | Kind::Subscribe { on: false, .. } => Entry::Done,
            Kind::Subscribe { response, .. } => {
                // The immediate result is framed by its length; values come with the step.
                let c = read_command(&mut r)?;
                if c.id == *response {
                    Entry::Done
                } else {
                    Entry::Proto(ProtoError::UnexpectedCommand {
                        expected: *response,
                        found: c.id,
                    })
                }
            }
            Kind::Get {
                response,
                var,
                check,
                ..
            } => {
                let c = read_command(&mut r)?;
                let end = r.position();
                let mut cr = Reader::at(&reply[..end], end - c.content.len());
                let id = batch.object_of(kind).as_bytes();
                match check_get(c.id, (*response, *var, *check), id, &mut cr) {
                    Ok(at) => Entry::Value(at),
                    Err(e) => Entry::Proto(e),
                }
            }
        });
    }
    Ok(r)
}

fn check_get(
    found: u8,
    (response, var, check): (u8, u8, Option<ValueCheck>),
    id: &[u8],
    r: &mut Reader<'_>,
) -> Result<u32, ProtoError> {
    if found != response {
        return Err(ProtoError::UnexpectedCommand {
            expected: response,
            found,
        });
    }
    let got_var = r.u8()?;
    // The echoed id is compared as bytes with the one asked (valid UTF-8 already), so a
    // batch of a thousand GETs validates no string; only a mismatch is decoded, for the error.
    let n = r.count("string", 1)?;
    let got_id = r.bytes(n)?;
    if got_var != var || got_id != id {
        return Err(ProtoError::WrongAnswer {
            var,
            found_var: got_var,
            object: String::from_utf8_lossy(got_id).into_owned(),
        });
    }
    let at = r.position() as u32;
    match check {
        Some(check) => check(r)?,
        None => drop(Value::decode(r)?),
    }
    expect_end(r, found)?;
    Ok(at)
}

/// The answers to one executed batch, borrowed from the client until its next call.
#[derive(Debug, Clone, Copy)]
pub struct BatchReply<'c> {
    pub(crate) buf: &'c [u8],
    pub(crate) entries: &'c [Entry],
}

impl<'c> BatchReply<'c> {
    /// Number of answered commands.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// True for an empty batch.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The raw value or error of command `index`.
    pub fn value(&self, index: usize) -> Result<Option<Value<'c>>, VarError> {
        match self.entries.get(index) {
            None => Err(VarError::Missing(0)),
            Some(Entry::Done) => Ok(None),
            Some(Entry::Value(at)) => Value::decode(&mut Reader::at(self.buf, *at as usize))
                .map(Some)
                .map_err(VarError::Proto),
            Some(Entry::Sumo(a, b)) => {
                let text = self.buf.get(*a as usize..*b as usize).unwrap_or(&[]);
                Err(VarError::Sumo(String::from_utf8_lossy(text).into_owned()))
            }
            Some(Entry::Proto(e)) => Err(VarError::Proto(e.clone())),
        }
    }

    /// The typed (borrowed) result of a GET.
    pub fn get<T: VarType>(&self, h: Handle<T>) -> Result<T::Ref<'c>, VarError> {
        if let Some(Entry::Value(at)) = self.entries.get(h.index())
            && !T::SELF_DESCRIBING
        {
            let mut r = Reader::at(self.buf, *at as usize);
            return T::decode(&mut r).map_err(VarError::Proto);
        }
        match self.value(h.index())? {
            Some(v) => T::from_value(v).map_err(VarError::Proto),
            None => Err(VarError::Missing(0)),
        }
    }

    /// The typed owned result of a GET.
    pub fn owned<T: VarType>(&self, h: Handle<T>) -> Result<T::Owned, VarError> {
        self.get(h).map(T::to_owned)
    }

    /// The outcome of a SET or control command.
    pub fn status(&self, h: Handle<()>) -> Result<(), VarError> {
        self.value(h.index()).map(|_| ())
    }
}
