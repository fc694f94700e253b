//! The sans-IO TraCI codec: framing, typed values, requests, replies and subscription results.
//!
//! Architecture invariant: nothing in `proto` does IO or reads a clock; it turns bytes into
//! values and back. Every decoder is total: malformed input gives a [`ProtoError`], never a panic,
//! and no allocation is sized from an unchecked length prefix.

pub mod constants;
pub mod frame;
pub mod reader;
pub mod request;
pub mod response;
pub mod subscription;
pub mod table;
pub mod typed;
pub mod value;
pub mod writer;

pub use frame::{Command, Decoder};
pub use reader::Reader;
pub use response::Status;
pub use subscription::{ObjectView, SubscriptionResults, SubscriptionView};
pub use table::{Column, ColumnType, ColumnValue, StrColumn, Table, TableView};
pub use typed::{Domain, LonLat, NextStop, NextStops, RoadPosition, Stage, Var, VarError, VarType};
pub use value::{Color, Compound, DoubleList, OwnedValue, Pos2D, Pos3D, Shape, StrList, Value};

/// A decoding failure. The enclosing message is still framed correctly, so callers can skip it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ProtoError {
    /// Input ended early.
    #[error("truncated: need {need} bytes, {have} left")]
    Truncated {
        /// Bytes needed.
        need: usize,
        /// Bytes available.
        have: usize,
    },
    /// A length or count is negative or otherwise impossible.
    #[error("bad length {len} for {what}")]
    BadLength {
        /// What was being read.
        what: &'static str,
        /// The offending value.
        len: i64,
    },
    /// A message prefix exceeds the configured maximum.
    #[error("message of {len} bytes exceeds the {max} byte limit")]
    MessageTooLarge {
        /// Declared length.
        len: usize,
        /// Limit.
        max: usize,
    },
    /// An unknown type id.
    #[error("unknown type id 0x{0:02x}")]
    UnknownType(u8),
    /// A value of another type than expected.
    #[error("expected type 0x{expected:02x}, found 0x{found:02x}")]
    UnexpectedType {
        /// Expected type id.
        expected: u8,
        /// Found type id.
        found: u8,
    },
    /// A reply to another command than the one asked.
    #[error("expected command 0x{expected:02x}, found 0x{found:02x}")]
    UnexpectedCommand {
        /// Expected command id.
        expected: u8,
        /// Found command id.
        found: u8,
    },
    /// A GET answer for another variable or object.
    #[error("answer for variable 0x{found_var:02x} of {object:?}, asked 0x{var:02x}")]
    WrongAnswer {
        /// Asked variable.
        var: u8,
        /// Answered variable.
        found_var: u8,
        /// Answered object.
        object: String,
    },
    /// A command's content is longer than what its layout consumed.
    #[error("{extra} unexpected bytes at the end of command 0x{cmd:02x}")]
    TrailingBytes {
        /// Command id.
        cmd: u8,
        /// Unconsumed bytes.
        extra: usize,
    },
    /// A subscription response id that is neither a variable nor a context response.
    #[error("unknown subscription response 0x{0:02x}")]
    UnknownSubscription(u8),
    /// A compound with fewer items than its layout needs.
    #[error("compound too short for {0}")]
    TooShort(&'static str),
    /// Compounds nested deeper than [`value::MAX_DEPTH`].
    #[error("compound nesting too deep")]
    TooDeep,
    /// A string that is not UTF-8.
    #[error("string is not utf-8")]
    InvalidUtf8,
}
