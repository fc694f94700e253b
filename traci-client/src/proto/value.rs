//! TraCI typed values: [`Value`] borrows from the received bytes (no allocation per value),
//! [`OwnedValue`] owns its data and can be encoded. Lists and compounds are validated once when
//! decoded and then iterated lazily.

use super::ProtoError;
use super::constants as c;
use super::reader::Reader;
use super::writer as w;

/// Compound values nest; deeper input is rejected so a hostile message cannot exhaust the stack.
pub const MAX_DEPTH: usize = 16;

/// A 2D position (network coordinates, metres).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pos2D {
    /// x in metres.
    pub x: f64,
    /// y in metres.
    pub y: f64,
}

/// A 3D position (network coordinates, metres).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pos3D {
    /// x in metres.
    pub x: f64,
    /// y in metres.
    pub y: f64,
    /// z in metres.
    pub z: f64,
}

/// An RGBA colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Color {
    /// Red.
    pub r: u8,
    /// Green.
    pub g: u8,
    /// Blue.
    pub b: u8,
    /// Alpha (255 = opaque).
    pub a: u8,
}

/// A decoded value borrowing from the message it was read from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value<'a> {
    /// `POSITION_LON_LAT`: longitude, latitude.
    LonLat(f64, f64),
    /// `POSITION_2D`.
    Pos2D(Pos2D),
    /// `POSITION_LON_LAT_ALT`: longitude, latitude, altitude.
    LonLatAlt(f64, f64, f64),
    /// `POSITION_3D`.
    Pos3D(Pos3D),
    /// `POSITION_ROADMAP`: edge id, offset on the edge, lane index.
    Roadmap(&'a str, f64, u8),
    /// `TYPE_POLYGON`.
    Polygon(Shape<'a>),
    /// `TYPE_UBYTE`.
    UByte(u8),
    /// `TYPE_BYTE`.
    Byte(i8),
    /// `TYPE_INTEGER`.
    Int(i32),
    /// `TYPE_DOUBLE`.
    Double(f64),
    /// `TYPE_STRING`.
    Str(&'a str),
    /// `TYPE_STRINGLIST`.
    StrList(StrList<'a>),
    /// `TYPE_COMPOUND`.
    Compound(Compound<'a>),
    /// `TYPE_DOUBLELIST`.
    DoubleList(DoubleList<'a>),
    /// `TYPE_COLOR`.
    Color(Color),
}

/// A validated string list; iterating it yields `&str` without allocating.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StrList<'a> {
    raw: &'a [u8],
    len: usize,
}

/// A validated polygon (list of 2D points).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shape<'a> {
    raw: &'a [u8],
    len: usize,
}

/// A validated list of doubles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DoubleList<'a> {
    raw: &'a [u8],
    len: usize,
}

/// A validated compound; iterating it yields its typed items.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Compound<'a> {
    raw: &'a [u8],
    len: usize,
}

macro_rules! list_common {
    ($t:ident) => {
        impl<'a> $t<'a> {
            /// Number of items.
            pub fn len(&self) -> usize {
                self.len
            }
            /// True when there are no items.
            pub fn is_empty(&self) -> bool {
                self.len == 0
            }
        }
    };
}
list_common!(StrList);
list_common!(Shape);
list_common!(DoubleList);
list_common!(Compound);

impl<'a> StrList<'a> {
    /// The strings in order.
    pub fn iter(&self) -> impl Iterator<Item = &'a str> + 'a {
        let mut r = Reader::new(self.raw);
        (0..self.len).map_while(move |_| r.string().ok())
    }
    /// Copies the strings into owned `String`s.
    pub fn to_vec(&self) -> Vec<String> {
        self.iter().map(str::to_owned).collect()
    }
}

impl<'a> Shape<'a> {
    /// The points in order.
    pub fn iter(&self) -> impl Iterator<Item = Pos2D> + 'a {
        self.raw.chunks_exact(16).map(|p| Pos2D {
            x: be_f64(&p[..8]),
            y: be_f64(&p[8..]),
        })
    }
    /// Copies the points into a `Vec`.
    pub fn to_vec(&self) -> Vec<Pos2D> {
        self.iter().collect()
    }
}

impl<'a> DoubleList<'a> {
    /// The doubles in order.
    pub fn iter(&self) -> impl Iterator<Item = f64> + 'a {
        self.raw.chunks_exact(8).map(be_f64)
    }
}

impl<'a> Compound<'a> {
    /// The items in order.
    pub fn iter(&self) -> impl Iterator<Item = Value<'a>> + 'a {
        let mut r = Reader::new(self.raw);
        (0..self.len).map_while(move |_| Value::decode(&mut r).ok())
    }
}

fn be_f64(b: &[u8]) -> f64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(b);
    f64::from_be_bytes(a)
}

impl<'a> Value<'a> {
    /// Decodes one typed value (type byte + body).
    pub fn decode(r: &mut Reader<'a>) -> Result<Value<'a>, ProtoError> {
        Self::decode_depth(r, 0)
    }

    /// Decodes the body of a value whose type byte has already been read.
    pub fn decode_body(ty: u8, r: &mut Reader<'a>) -> Result<Value<'a>, ProtoError> {
        Self::decode_body_depth(ty, r, 0)
    }

    fn decode_depth(r: &mut Reader<'a>, depth: usize) -> Result<Value<'a>, ProtoError> {
        let ty = r.u8()?;
        Self::decode_body_depth(ty, r, depth)
    }

    fn decode_body_depth(
        ty: u8,
        r: &mut Reader<'a>,
        depth: usize,
    ) -> Result<Value<'a>, ProtoError> {
        Ok(match ty {
            c::POSITION_LON_LAT => Value::LonLat(r.f64()?, r.f64()?),
            c::POSITION_2D => Value::Pos2D(Pos2D {
                x: r.f64()?,
                y: r.f64()?,
            }),
            c::POSITION_LON_LAT_ALT => Value::LonLatAlt(r.f64()?, r.f64()?, r.f64()?),
            c::POSITION_3D => Value::Pos3D(Pos3D {
                x: r.f64()?,
                y: r.f64()?,
                z: r.f64()?,
            }),
            c::POSITION_ROADMAP => Value::Roadmap(r.string()?, r.f64()?, r.u8()?),
            c::TYPE_POLYGON => {
                let len = r.shape_len()?;
                Value::Polygon(Shape {
                    raw: r.bytes(len * 16)?,
                    len,
                })
            }
            c::TYPE_UBYTE => Value::UByte(r.u8()?),
            c::TYPE_BYTE => Value::Byte(r.i8()?),
            c::TYPE_INTEGER => Value::Int(r.i32()?),
            c::TYPE_DOUBLE => Value::Double(r.f64()?),
            c::TYPE_STRING => Value::Str(r.string()?),
            c::TYPE_STRINGLIST => {
                let len = r.count("string list", 4)?;
                let start = *r;
                for _ in 0..len {
                    r.string()?;
                }
                Value::StrList(StrList {
                    raw: consumed(start, r),
                    len,
                })
            }
            c::TYPE_COMPOUND => {
                if depth >= MAX_DEPTH {
                    return Err(ProtoError::TooDeep);
                }
                let len = r.count("compound", 1)?;
                let start = *r;
                for _ in 0..len {
                    Self::decode_depth(r, depth + 1)?;
                }
                Value::Compound(Compound {
                    raw: consumed(start, r),
                    len,
                })
            }
            c::TYPE_DOUBLELIST => {
                let len = r.count("double list", 8)?;
                Value::DoubleList(DoubleList {
                    raw: r.bytes(len * 8)?,
                    len,
                })
            }
            c::TYPE_COLOR => {
                let [r_, g, b, a] = [r.u8()?, r.u8()?, r.u8()?, r.u8()?];
                Value::Color(Color { r: r_, g, b, a })
            }
            other => return Err(ProtoError::UnknownType(other)),
        })
    }

    /// The wire type id of this value.
    pub fn type_id(&self) -> u8 {
        match self {
            Value::LonLat(..) => c::POSITION_LON_LAT,
            Value::Pos2D(_) => c::POSITION_2D,
            Value::LonLatAlt(..) => c::POSITION_LON_LAT_ALT,
            Value::Pos3D(_) => c::POSITION_3D,
            Value::Roadmap(..) => c::POSITION_ROADMAP,
            Value::Polygon(_) => c::TYPE_POLYGON,
            Value::UByte(_) => c::TYPE_UBYTE,
            Value::Byte(_) => c::TYPE_BYTE,
            Value::Int(_) => c::TYPE_INTEGER,
            Value::Double(_) => c::TYPE_DOUBLE,
            Value::Str(_) => c::TYPE_STRING,
            Value::StrList(_) => c::TYPE_STRINGLIST,
            Value::Compound(_) => c::TYPE_COMPOUND,
            Value::DoubleList(_) => c::TYPE_DOUBLELIST,
            Value::Color(_) => c::TYPE_COLOR,
        }
    }

    /// Copies the value into an [`OwnedValue`].
    pub fn to_owned_value(&self) -> OwnedValue {
        match *self {
            Value::LonLat(a, b) => OwnedValue::LonLat(a, b),
            Value::Pos2D(p) => OwnedValue::Pos2D(p),
            Value::LonLatAlt(a, b, h) => OwnedValue::LonLatAlt(a, b, h),
            Value::Pos3D(p) => OwnedValue::Pos3D(p),
            Value::Roadmap(e, p, l) => OwnedValue::Roadmap(e.to_owned(), p, l),
            Value::Polygon(s) => OwnedValue::Polygon(s.to_vec()),
            Value::UByte(v) => OwnedValue::UByte(v),
            Value::Byte(v) => OwnedValue::Byte(v),
            Value::Int(v) => OwnedValue::Int(v),
            Value::Double(v) => OwnedValue::Double(v),
            Value::Str(s) => OwnedValue::Str(s.to_owned()),
            Value::StrList(l) => OwnedValue::StrList(l.to_vec()),
            Value::Compound(cp) => {
                OwnedValue::Compound(cp.iter().map(|v| v.to_owned_value()).collect())
            }
            Value::DoubleList(l) => OwnedValue::DoubleList(l.iter().collect()),
            Value::Color(col) => OwnedValue::Color(col),
        }
    }
}

fn consumed<'a>(start: Reader<'a>, now: &Reader<'a>) -> &'a [u8] {
    let all = start.rest();
    &all[..now.position() - start.position()]
}

/// An owned TraCI value, used for parameters and for keeping results beyond a message.
#[derive(Debug, Clone, PartialEq)]
pub enum OwnedValue {
    /// `POSITION_LON_LAT`.
    LonLat(f64, f64),
    /// `POSITION_2D`.
    Pos2D(Pos2D),
    /// `POSITION_LON_LAT_ALT`.
    LonLatAlt(f64, f64, f64),
    /// `POSITION_3D`.
    Pos3D(Pos3D),
    /// `POSITION_ROADMAP`.
    Roadmap(String, f64, u8),
    /// `TYPE_POLYGON`.
    Polygon(Vec<Pos2D>),
    /// `TYPE_UBYTE`.
    UByte(u8),
    /// `TYPE_BYTE`.
    Byte(i8),
    /// `TYPE_INTEGER`.
    Int(i32),
    /// `TYPE_DOUBLE`.
    Double(f64),
    /// `TYPE_STRING`.
    Str(String),
    /// `TYPE_STRINGLIST`.
    StrList(Vec<String>),
    /// `TYPE_COMPOUND`.
    Compound(Vec<OwnedValue>),
    /// `TYPE_DOUBLELIST`.
    DoubleList(Vec<f64>),
    /// `TYPE_COLOR`.
    Color(Color),
}

impl OwnedValue {
    /// Appends the typed encoding (type byte + body).
    pub fn encode(&self, out: &mut Vec<u8>) {
        match self {
            OwnedValue::LonLat(a, b) => w::put_lonlat(out, *a, *b),
            OwnedValue::Pos2D(p) => w::put_pos2d(out, p.x, p.y),
            OwnedValue::LonLatAlt(a, b, h) | OwnedValue::Pos3D(Pos3D { x: a, y: b, z: h }) => {
                let id = match self {
                    OwnedValue::Pos3D(_) => c::POSITION_3D,
                    _ => c::POSITION_LON_LAT_ALT,
                };
                out.push(id);
                for v in [a, b, h] {
                    w::put_f64(out, *v);
                }
            }
            OwnedValue::Roadmap(e, p, l) => w::put_roadmap(out, e, *p, *l),
            OwnedValue::Polygon(pts) => {
                let pts: Vec<(f64, f64)> = pts.iter().map(|p| (p.x, p.y)).collect();
                w::put_polygon(out, &pts);
            }
            OwnedValue::UByte(v) => w::put_typed_ubyte(out, *v),
            OwnedValue::Byte(v) => w::put_typed_byte(out, *v),
            OwnedValue::Int(v) => w::put_typed_i32(out, *v),
            OwnedValue::Double(v) => w::put_typed_f64(out, *v),
            OwnedValue::Str(s) => w::put_typed_string(out, s),
            OwnedValue::StrList(l) => w::put_typed_string_list(out, l),
            OwnedValue::Compound(items) => {
                w::put_compound(out, i32::try_from(items.len()).unwrap_or(i32::MAX));
                for it in items {
                    it.encode(out);
                }
            }
            OwnedValue::DoubleList(l) => {
                out.push(c::TYPE_DOUBLELIST);
                w::put_len(out, l.len());
                for v in l {
                    w::put_f64(out, *v);
                }
            }
            OwnedValue::Color(col) => w::put_color(out, [col.r, col.g, col.b, col.a]),
        }
    }
}
