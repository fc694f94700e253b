//! Decoding of the replies every command gets: the status response, typed GET responses and the
//! version answer.

use super::ProtoError;
use super::constants as c;
use super::frame::read_command;
use super::reader::Reader;
use super::value::Value;

/// The status response SUMO sends first for every command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Status<'a> {
    /// The command this status answers.
    pub cmd: u8,
    /// `RTYPE_OK` (0x00), `RTYPE_NOTIMPLEMENTED` (0x01) or `RTYPE_ERR` (0xff).
    pub code: u8,
    /// SUMO's description (the error text when `code` is not OK).
    pub description: &'a str,
}

impl Status<'_> {
    /// True for `RTYPE_OK`.
    pub fn is_ok(&self) -> bool {
        self.code == c::RTYPE_OK
    }
}

/// Reads a status response and checks it answers `expected_cmd`.
pub fn read_status<'a>(r: &mut Reader<'a>, expected_cmd: u8) -> Result<Status<'a>, ProtoError> {
    let cmd = read_command(r)?;
    if cmd.id != expected_cmd {
        return Err(ProtoError::UnexpectedCommand {
            expected: expected_cmd,
            found: cmd.id,
        });
    }
    let mut cr = Reader::new(cmd.content);
    let code = cr.u8()?;
    let description = cr.string()?;
    expect_end(&cr, cmd.id)?;
    Ok(Status {
        cmd: cmd.id,
        code,
        description,
    })
}

/// Reads a GET response (`response id, var, object id, typed value`) and checks its header.
pub fn read_get_response<'a>(
    r: &mut Reader<'a>,
    response: u8,
    var: u8,
    object: &str,
) -> Result<Value<'a>, ProtoError> {
    let cmd = read_command(r)?;
    if cmd.id != response {
        return Err(ProtoError::UnexpectedCommand {
            expected: response,
            found: cmd.id,
        });
    }
    let mut cr = Reader::new(cmd.content);
    let got_var = cr.u8()?;
    let got_obj = cr.string()?;
    if got_var != var || got_obj != object {
        return Err(ProtoError::WrongAnswer {
            var,
            found_var: got_var,
            object: got_obj.to_owned(),
        });
    }
    let value = Value::decode(&mut cr)?;
    expect_end(&cr, cmd.id)?;
    Ok(value)
}

/// Reads the answer to `getVersion`: API version and SUMO's identification string.
pub fn read_version<'a>(r: &mut Reader<'a>) -> Result<(i32, &'a str), ProtoError> {
    let cmd = read_command(r)?;
    if cmd.id != c::CMD_GETVERSION {
        return Err(ProtoError::UnexpectedCommand {
            expected: c::CMD_GETVERSION,
            found: cmd.id,
        });
    }
    let mut cr = Reader::new(cmd.content);
    let api = cr.i32()?;
    let name = cr.string()?;
    expect_end(&cr, cmd.id)?;
    Ok((api, name))
}

/// Fails unless the command content has been consumed exactly (a length mismatch means the
/// decoder and SUMO disagree about the layout, so the value cannot be trusted).
pub fn expect_end(r: &Reader<'_>, cmd: u8) -> Result<(), ProtoError> {
    if r.is_empty() {
        Ok(())
    } else {
        Err(ProtoError::TrailingBytes {
            cmd,
            extra: r.remaining(),
        })
    }
}
