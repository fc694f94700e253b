//! The typed fast path for the hot subscription result: a context subscription whose variables
//! are known in advance (the all-vehicles subscription answered with every step), decoded in
//! one pass straight into columns (struct of arrays) instead of an index of generic values.
//!
//! Why: a step of a large scenario carries every vehicle's state, and the generic path reads
//! each value twice (once to validate and index, once per typed `get` after a linear search)
//! and checks UTF-8 of every string each time. Here each value is read once into a typed
//! column; strings stay byte ranges into the reply and are checked for UTF-8 only when read
//! as `&str` ([`StrColumn::str`]), so a caller that compares bytes with what it already knows
//! (a vehicle id seen last step) never re-validates them.
//!
//! Same answers as the generic path ([`super::ObjectView::get`], variable by variable in
//! column order): a row whose layout differs from the columns (another variable order, an
//! error status, another type) is decoded through the generic per-variable rules and gets
//! that path's first error. Framing errors (truncation, unknown types, trailing bytes) fail
//! the whole result as in the generic path; the one difference is UTF-8, checked lazily, so an
//! invalid string costs only the row that reads it.

use super::ProtoError;
use super::constants as c;
use super::reader::Reader;
use super::typed::{Var, VarError};
use super::value::{Pos2D, Value};

/// The wire type a column's values must arrive as.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColumnType {
    /// `POSITION_2D`.
    Pos2D,
    /// `TYPE_DOUBLE`.
    Double,
    /// `TYPE_INTEGER`.
    Int,
    /// `TYPE_STRING` (kept as bytes).
    Str,
}

impl ColumnType {
    /// The TraCI type id.
    pub fn type_id(self) -> u8 {
        match self {
            ColumnType::Pos2D => c::POSITION_2D,
            ColumnType::Double => c::TYPE_DOUBLE,
            ColumnType::Int => c::TYPE_INTEGER,
            ColumnType::Str => c::TYPE_STRING,
        }
    }
}

/// Rust value types a column can hold (the `T` of a [`Var<T>`]).
pub trait ColumnValue {
    /// The column's wire type.
    const TYPE: ColumnType;
}
impl ColumnValue for Pos2D {
    const TYPE: ColumnType = ColumnType::Pos2D;
}
impl ColumnValue for f64 {
    const TYPE: ColumnType = ColumnType::Double;
}
impl ColumnValue for i32 {
    const TYPE: ColumnType = ColumnType::Int;
}
impl ColumnValue for String {
    const TYPE: ColumnType = ColumnType::Str;
}

/// One column of a table: a variable and the type it must arrive as.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Column {
    /// The variable id.
    pub var: u8,
    /// Its wire type.
    pub ty: ColumnType,
}

impl Column {
    /// The column of a typed variable: `Column::of(vars::vehicle::SPEED)`.
    pub fn of<T: ColumnValue>(var: Var<T>) -> Column {
        Column {
            var: var.var,
            ty: T::TYPE,
        }
    }
}

/// A byte range `start..end` into the reply buffer.
type Span = (u32, u32);

#[derive(Debug, Clone)]
enum Data {
    Pos(Vec<Pos2D>),
    F64(Vec<f64>),
    I32(Vec<i32>),
    Str(Vec<Span>),
}

impl Data {
    fn new(ty: ColumnType) -> Data {
        match ty {
            ColumnType::Pos2D => Data::Pos(Vec::new()),
            ColumnType::Double => Data::F64(Vec::new()),
            ColumnType::Int => Data::I32(Vec::new()),
            ColumnType::Str => Data::Str(Vec::new()),
        }
    }

    fn truncate(&mut self, n: usize) {
        match self {
            Data::Pos(v) => v.truncate(n),
            Data::F64(v) => v.truncate(n),
            Data::I32(v) => v.truncate(n),
            Data::Str(v) => v.truncate(n),
        }
    }

    fn push_default(&mut self) {
        match self {
            Data::Pos(v) => v.push(Pos2D::default()),
            Data::F64(v) => v.push(0.0),
            Data::I32(v) => v.push(0),
            Data::Str(v) => v.push((0, 0)),
        }
    }
}

/// One variable of a row read by the generic rules: id, status, position of its typed value.
#[derive(Debug, Clone, Copy)]
struct Entry {
    var: u8,
    status: u8,
    at: usize,
}

/// The objects of one context subscription result, column by column. Buffers are reused from
/// step to step, so a step of the same size allocates nothing.
#[derive(Debug, Clone)]
pub struct Table {
    columns: Vec<Column>,
    data: Vec<Data>,
    ids: Vec<Span>,
    /// Rows that could not be read, with the generic path's error (sorted by row).
    errors: Vec<(u32, VarError)>,
    scratch: Vec<Entry>,
    slow_rows: usize,
}

impl Table {
    /// An empty table with `columns` (a repeated variable keeps its first column only).
    pub fn new(columns: &[Column]) -> Table {
        let mut cols: Vec<Column> = Vec::with_capacity(columns.len());
        for col in columns {
            if !cols.iter().any(|k| k.var == col.var) {
                cols.push(*col);
            }
        }
        Table {
            data: cols.iter().map(|k| Data::new(k.ty)).collect(),
            columns: cols,
            ids: Vec::new(),
            errors: Vec::new(),
            scratch: Vec::new(),
            slow_rows: 0,
        }
    }

    /// The columns, in order.
    pub fn columns(&self) -> &[Column] {
        &self.columns
    }

    /// Empties the table (keeps its buffers).
    pub fn clear(&mut self) {
        self.ids.clear();
        self.errors.clear();
        self.slow_rows = 0;
        for d in &mut self.data {
            d.truncate(0);
        }
    }

    /// Decodes the objects of a context result whose header (object id, context domain and
    /// `nvars`) `r` has already read: `i32 count`, then per object its id and `nvars`
    /// variables. Positions are offsets into the buffer `r` reads. On error the table is empty.
    pub fn decode_objects(&mut self, r: &mut Reader<'_>, nvars: usize) -> Result<(), ProtoError> {
        self.clear();
        let res = self.decode_rows(r, nvars);
        if res.is_err() {
            self.clear();
        }
        res
    }

    fn decode_rows(&mut self, r: &mut Reader<'_>, nvars: usize) -> Result<(), ProtoError> {
        let n = r.count("context objects", 4)?;
        let fast = nvars == self.columns.len();
        for _ in 0..n {
            self.ids.push(span(r)?);
            let row = self.ids.len() - 1;
            let start = *r;
            if fast && self.row_fast(r)? {
                continue;
            }
            for d in &mut self.data {
                d.truncate(row);
            }
            *r = start;
            self.row_slow(r, nvars, row)?;
        }
        Ok(())
    }

    /// Reads a row laid out exactly as the columns, all statuses OK; `Ok(false)` (with some
    /// columns pushed) as soon as it is not.
    fn row_fast(&mut self, r: &mut Reader<'_>) -> Result<bool, ProtoError> {
        for (col, data) in self.columns.iter().zip(&mut self.data) {
            let var = r.u8()?;
            let status = r.u8()?;
            let ty = r.u8()?;
            if var != col.var || status != c::RTYPE_OK || ty != col.ty.type_id() {
                return Ok(false);
            }
            match data {
                Data::Pos(v) => v.push(Pos2D {
                    x: r.f64()?,
                    y: r.f64()?,
                }),
                Data::F64(v) => v.push(r.f64()?),
                Data::I32(v) => v.push(r.i32()?),
                Data::Str(v) => v.push(span(r)?),
            }
        }
        Ok(true)
    }

    /// Reads a row by the generic rules (any order, any type, per-variable errors): each
    /// column takes the first entry of its variable, as [`super::ObjectView::get`] does.
    fn row_slow(&mut self, r: &mut Reader<'_>, nvars: usize, row: usize) -> Result<(), ProtoError> {
        self.slow_rows += 1;
        self.scratch.clear();
        for _ in 0..nvars {
            let var = r.u8()?;
            let status = r.u8()?;
            let at = r.position();
            Value::decode(r)?;
            self.scratch.push(Entry { var, status, at });
        }
        let buf = r.whole();
        let mut error = None;
        for (col, data) in self.columns.iter().zip(&mut self.data) {
            match column_value(buf, &self.scratch, *col) {
                Ok(v) => push(data, v),
                Err(e) => {
                    data.push_default();
                    error.get_or_insert(e);
                }
            }
        }
        if let Some(e) = error {
            self.errors.push((row as u32, e));
        }
        Ok(())
    }

    /// Rows decoded through the generic rules in the last decode (0 when SUMO sent the layout
    /// asked for, which is what the fast path is for).
    pub fn slow_rows(&self) -> usize {
        self.slow_rows
    }

    /// A view over `buf`, the buffer the table was decoded from.
    pub fn view<'r>(&'r self, buf: &'r [u8]) -> TableView<'r> {
        TableView { table: self, buf }
    }
}

/// A value of one column, read by the generic rules.
enum Cell {
    Pos(Pos2D),
    F64(f64),
    I32(i32),
    Str(Span),
}

fn push(data: &mut Data, v: Cell) {
    match (data, v) {
        (Data::Pos(d), Cell::Pos(p)) => d.push(p),
        (Data::F64(d), Cell::F64(x)) => d.push(x),
        (Data::I32(d), Cell::I32(x)) => d.push(x),
        (Data::Str(d), Cell::Str(s)) => d.push(s),
        // `column_value` returns the cell of the column's own type.
        (d, _) => d.push_default(),
    }
}

fn column_value(buf: &[u8], entries: &[Entry], col: Column) -> Result<Cell, VarError> {
    let e = entries
        .iter()
        .find(|e| e.var == col.var)
        .ok_or(VarError::Missing(col.var))?;
    let mut r = Reader::at(buf, e.at);
    let v = Value::decode(&mut r).map_err(VarError::Proto)?;
    if e.status != c::RTYPE_OK {
        return Err(VarError::Sumo(match v {
            Value::Str(s) => s.to_owned(),
            other => format!("{other:?}"),
        }));
    }
    let cell = match (col.ty, v) {
        (ColumnType::Pos2D, Value::Pos2D(p)) => Cell::Pos(p),
        (ColumnType::Double, Value::Double(x)) => Cell::F64(x),
        (ColumnType::Int, Value::Int(x)) => Cell::I32(x),
        (ColumnType::Str, Value::Str(s)) => {
            // The string's bytes end where the value ended.
            let end = r.position() as u32;
            Cell::Str((end - s.len() as u32, end))
        }
        (ty, other) => {
            return Err(VarError::Proto(ProtoError::UnexpectedType {
                expected: ty.type_id(),
                found: other.type_id(),
            }));
        }
    };
    Ok(cell)
}

/// Reads a TraCI string's length and bytes without checking UTF-8; returns its byte range.
fn span(r: &mut Reader<'_>) -> Result<Span, ProtoError> {
    let n = r.count("string", 1)?;
    let start = r.position();
    r.bytes(n)?;
    Ok((start as u32, (start + n) as u32))
}

/// A decoded table together with the reply bytes its strings point into.
#[derive(Debug, Clone, Copy)]
pub struct TableView<'r> {
    table: &'r Table,
    buf: &'r [u8],
}

impl<'r> TableView<'r> {
    /// Number of objects (rows).
    pub fn len(&self) -> usize {
        self.table.ids.len()
    }

    /// True when no object was reported.
    pub fn is_empty(&self) -> bool {
        self.table.ids.is_empty()
    }

    /// The object ids, as bytes.
    pub fn ids(&self) -> StrColumn<'r> {
        StrColumn {
            spans: &self.table.ids,
            buf: self.buf,
        }
    }

    /// Rows that could not be read, with the error the generic path gives for their first
    /// failing column (sorted by row; their column values are defaults).
    pub fn errors(&self) -> &'r [(u32, VarError)] {
        &self.table.errors
    }

    /// The error of `row`, if it could not be read.
    pub fn row_error(&self, row: usize) -> Option<&'r VarError> {
        let errors = &self.table.errors;
        let k = errors.binary_search_by_key(&(row as u32), |e| e.0).ok()?;
        Some(&errors[k].1)
    }

    fn data(&self, var: u8) -> Option<&'r Data> {
        let k = self.table.columns.iter().position(|c| c.var == var)?;
        self.table.data.get(k)
    }

    /// The column of a position variable, one value per row.
    pub fn positions(&self, var: Var<Pos2D>) -> Option<&'r [Pos2D]> {
        match self.data(var.var)? {
            Data::Pos(v) => Some(v),
            _ => None,
        }
    }

    /// The column of a double variable.
    pub fn doubles(&self, var: Var<f64>) -> Option<&'r [f64]> {
        match self.data(var.var)? {
            Data::F64(v) => Some(v),
            _ => None,
        }
    }

    /// The column of an integer variable.
    pub fn ints(&self, var: Var<i32>) -> Option<&'r [i32]> {
        match self.data(var.var)? {
            Data::I32(v) => Some(v),
            _ => None,
        }
    }

    /// The column of a string variable.
    pub fn strings(&self, var: Var<String>) -> Option<StrColumn<'r>> {
        match self.data(var.var)? {
            Data::Str(spans) => Some(StrColumn {
                spans,
                buf: self.buf,
            }),
            _ => None,
        }
    }
}

/// A column of strings kept as byte ranges into the reply.
#[derive(Debug, Clone, Copy)]
pub struct StrColumn<'r> {
    spans: &'r [Span],
    buf: &'r [u8],
}

impl<'r> StrColumn<'r> {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.spans.len()
    }

    /// True when there are no rows.
    pub fn is_empty(&self) -> bool {
        self.spans.is_empty()
    }

    /// The raw bytes of `row` (not checked for UTF-8; empty for a row out of range).
    pub fn bytes(&self, row: usize) -> &'r [u8] {
        self.spans
            .get(row)
            .and_then(|&(a, b)| self.buf.get(a as usize..b as usize))
            .unwrap_or(&[])
    }

    /// The string of `row`, checked for UTF-8.
    pub fn str(&self, row: usize) -> Result<&'r str, ProtoError> {
        std::str::from_utf8(self.bytes(row)).map_err(|_| ProtoError::InvalidUtf8)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::proto::writer as w;
    use crate::vars::vehicle;

    fn row(out: &mut Vec<u8>, id: &str, speed: f64, road: &str) {
        w::put_string(out, id);
        out.extend([c::VAR_SPEED, c::RTYPE_OK]);
        w::put_typed_f64(out, speed);
        out.extend([c::VAR_ROAD_ID, c::RTYPE_OK]);
        w::put_typed_string(out, road);
    }

    fn table() -> Table {
        Table::new(&[Column::of(vehicle::SPEED), Column::of(vehicle::ROAD_ID)])
    }

    #[test]
    fn decodes_columns_and_borrows_strings() {
        let mut b = Vec::new();
        w::put_i32(&mut b, 2);
        row(&mut b, "a", 1.5, "e1");
        row(&mut b, "b", 2.5, ":j0_0");
        let mut t = table();
        t.decode_objects(&mut Reader::new(&b), 2).expect("decodes");
        let v = t.view(&b);
        assert_eq!(v.len(), 2);
        assert_eq!(v.ids().bytes(1), b"b");
        assert_eq!(v.doubles(vehicle::SPEED), Some(&[1.5, 2.5][..]));
        let roads = v.strings(vehicle::ROAD_ID).expect("road column");
        assert_eq!(roads.str(1), Ok(":j0_0"));
        assert!(v.errors().is_empty());
        assert_eq!(t.slow_rows(), 0);
    }

    #[test]
    fn an_error_status_costs_its_row_only() {
        let mut b = Vec::new();
        w::put_i32(&mut b, 2);
        w::put_string(&mut b, "a");
        b.extend([c::VAR_SPEED, c::RTYPE_ERR]);
        w::put_typed_string(&mut b, "gone");
        b.extend([c::VAR_ROAD_ID, c::RTYPE_OK]);
        w::put_typed_string(&mut b, "e1");
        row(&mut b, "b", 2.5, "e2");
        let mut t = table();
        t.decode_objects(&mut Reader::new(&b), 2).expect("decodes");
        let v = t.view(&b);
        assert_eq!(v.row_error(0), Some(&VarError::Sumo("gone".into())));
        assert_eq!(v.row_error(1), None);
        assert_eq!(v.doubles(vehicle::SPEED).map(|s| s[1]), Some(2.5));
        assert_eq!(t.slow_rows(), 1);
    }

    #[test]
    fn truncation_fails_the_result_and_empties_the_table() {
        let mut b = Vec::new();
        w::put_i32(&mut b, 1);
        row(&mut b, "a", 1.5, "e1");
        b.pop();
        let mut t = table();
        assert!(matches!(
            t.decode_objects(&mut Reader::new(&b), 2),
            Err(ProtoError::Truncated { .. })
        ));
        assert!(t.view(&b).is_empty());
    }
}
