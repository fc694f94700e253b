//! Append-only big-endian encoders for request building: callers own the buffer, so one message
//! buffer is reused across steps without allocating.

use super::constants as c;

/// Appends one byte.
pub fn put_u8(out: &mut Vec<u8>, v: u8) {
    out.push(v);
}

/// Appends a big-endian `i32`.
pub fn put_i32(out: &mut Vec<u8>, v: i32) {
    out.extend_from_slice(&v.to_be_bytes());
}

/// Appends a big-endian `f64`.
pub fn put_f64(out: &mut Vec<u8>, v: f64) {
    out.extend_from_slice(&v.to_be_bytes());
}

/// Appends a TraCI string (`i32` length + UTF-8 bytes), untyped.
pub fn put_string(out: &mut Vec<u8>, s: &str) {
    put_len(out, s.len());
    out.extend_from_slice(s.as_bytes());
}

/// Appends a length as `i32`, saturating: lengths beyond `i32::MAX` cannot be sent by TraCI.
pub fn put_len(out: &mut Vec<u8>, n: usize) {
    put_i32(out, i32::try_from(n).unwrap_or(i32::MAX));
}

/// Appends a typed string.
pub fn put_typed_string(out: &mut Vec<u8>, s: &str) {
    out.push(c::TYPE_STRING);
    put_string(out, s);
}

/// Appends a typed string list.
pub fn put_typed_string_list<S: AsRef<str>>(out: &mut Vec<u8>, items: &[S]) {
    out.push(c::TYPE_STRINGLIST);
    put_len(out, items.len());
    for s in items {
        put_string(out, s.as_ref());
    }
}

/// Appends a typed double.
pub fn put_typed_f64(out: &mut Vec<u8>, v: f64) {
    out.push(c::TYPE_DOUBLE);
    put_f64(out, v);
}

/// Appends a typed integer.
pub fn put_typed_i32(out: &mut Vec<u8>, v: i32) {
    out.push(c::TYPE_INTEGER);
    put_i32(out, v);
}

/// Appends a typed signed byte.
pub fn put_typed_byte(out: &mut Vec<u8>, v: i8) {
    out.push(c::TYPE_BYTE);
    out.extend_from_slice(&v.to_be_bytes());
}

/// Appends a typed unsigned byte.
pub fn put_typed_ubyte(out: &mut Vec<u8>, v: u8) {
    out.push(c::TYPE_UBYTE);
    out.push(v);
}

/// Appends a compound header announcing `n` items.
pub fn put_compound(out: &mut Vec<u8>, n: i32) {
    out.push(c::TYPE_COMPOUND);
    put_i32(out, n);
}

/// Appends a typed 2D position.
pub fn put_pos2d(out: &mut Vec<u8>, x: f64, y: f64) {
    out.push(c::POSITION_2D);
    put_f64(out, x);
    put_f64(out, y);
}

/// Appends a typed lon/lat position.
pub fn put_lonlat(out: &mut Vec<u8>, lon: f64, lat: f64) {
    out.push(c::POSITION_LON_LAT);
    put_f64(out, lon);
    put_f64(out, lat);
}

/// Appends a typed road position (edge, offset, lane).
pub fn put_roadmap(out: &mut Vec<u8>, edge: &str, pos: f64, lane: u8) {
    out.push(c::POSITION_ROADMAP);
    put_string(out, edge);
    put_f64(out, pos);
    out.push(lane);
}

/// Appends a typed colour.
pub fn put_color(out: &mut Vec<u8>, rgba: [u8; 4]) {
    out.push(c::TYPE_COLOR);
    out.extend_from_slice(&rgba);
}

/// Appends a typed polygon; more than 255 points use the `u8 0` + `i32 n` count form.
pub fn put_polygon(out: &mut Vec<u8>, points: &[(f64, f64)]) {
    out.push(c::TYPE_POLYGON);
    match u8::try_from(points.len()) {
        Ok(n) if n > 0 => out.push(n),
        _ => {
            out.push(0);
            put_len(out, points.len());
        }
    }
    for &(x, y) in points {
        put_f64(out, x);
        put_f64(out, y);
    }
}
