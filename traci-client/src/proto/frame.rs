//! Message and command framing: a message is `u32 total length` + commands; a command is
//! `u8 len` + `u8 id` + content, or `u8 0` + `u32 len` + `u8 id` + content when longer than 255.

use super::ProtoError;
use super::reader::Reader;

/// Default cap on one incoming message; SUMO's largest replies (all vehicles' routes of a big
/// scenario) stay far below it, a hostile prefix above it is refused before reading on.
pub const DEFAULT_MAX_MESSAGE: usize = 256 << 20;

/// One command inside a message: its id and its content after the id byte.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Command<'a> {
    /// Command id byte.
    pub id: u8,
    /// Content following the id.
    pub content: &'a [u8],
}

/// Reads the next command, accepting both length forms and checking the declared length.
pub fn read_command<'a>(r: &mut Reader<'a>) -> Result<Command<'a>, ProtoError> {
    let short = r.u8()?;
    let (header, len) = if short == 0 {
        (6usize, r.u32()? as usize)
    } else {
        (2usize, usize::from(short))
    };
    if len < header {
        return Err(ProtoError::BadLength {
            what: "command",
            len: len as i64,
        });
    }
    let id = r.u8()?;
    let content = r.bytes(len - header)?;
    Ok(Command { id, content })
}

/// Appends a command with the short length form when it fits, the extended one otherwise.
///
/// `content` writes everything after the id byte; the header is patched afterwards so callers
/// never compute lengths by hand.
pub fn write_command(out: &mut Vec<u8>, id: u8, content: impl FnOnce(&mut Vec<u8>)) {
    let start = out.len();
    out.extend_from_slice(&[0, 0, 0, 0, 0, id]);
    content(out);
    let body = out.len() - start - 6;
    if body + 2 <= 255 {
        // Short form: shift the content 4 bytes left over the unused extended header.
        out[start] = (body + 2) as u8;
        out[start + 1] = id;
        out.copy_within(start + 6.., start + 2);
        out.truncate(start + 2 + body);
    } else {
        let len = u32::try_from(body + 6).unwrap_or(u32::MAX);
        out[start + 1..start + 5].copy_from_slice(&len.to_be_bytes());
    }
}

/// Starts a message in `out` (clearing it): reserves the length prefix.
pub fn begin_message(out: &mut Vec<u8>) {
    out.clear();
    out.extend_from_slice(&[0, 0, 0, 0]);
}

/// Patches the length prefix of a message started with [`begin_message`].
pub fn finish_message(out: &mut [u8]) {
    let len = u32::try_from(out.len()).unwrap_or(u32::MAX);
    if out.len() >= 4 {
        out[..4].copy_from_slice(&len.to_be_bytes());
    }
}

/// Parses a message length prefix, returning the payload length that follows it.
pub fn payload_len(prefix: [u8; 4], max: usize) -> Result<usize, ProtoError> {
    let total = u32::from_be_bytes(prefix) as usize;
    if total < 4 {
        return Err(ProtoError::BadLength {
            what: "message",
            len: total as i64,
        });
    }
    if total > max {
        return Err(ProtoError::MessageTooLarge { len: total, max });
    }
    Ok(total - 4)
}

/// Finds a complete message at the start of `buf`: `Ok(None)` means more bytes are needed,
/// `Ok(Some((consumed, payload)))` a whole message.
pub fn split_message(buf: &[u8], max: usize) -> Result<Option<(usize, &[u8])>, ProtoError> {
    let Some(prefix) = buf.get(..4) else {
        return Ok(None);
    };
    let mut p = [0u8; 4];
    p.copy_from_slice(prefix);
    let len = payload_len(p, max)?;
    Ok(buf.get(4..4 + len).map(|payload| (4 + len, payload)))
}

/// An incremental message splitter: feed bytes as they arrive, take whole payloads out.
#[derive(Debug, Default)]
pub struct Decoder {
    buf: Vec<u8>,
    start: usize,
    max: usize,
}

impl Decoder {
    /// A decoder refusing messages longer than `max` bytes.
    pub fn new(max: usize) -> Self {
        Decoder {
            buf: Vec::new(),
            start: 0,
            max,
        }
    }

    /// Appends received bytes.
    pub fn feed(&mut self, bytes: &[u8]) {
        if self.start > 0 && self.start == self.buf.len() {
            self.buf.clear();
            self.start = 0;
        }
        self.buf.extend_from_slice(bytes);
    }

    /// The next complete message payload, if one has fully arrived.
    pub fn next_message(&mut self) -> Result<Option<&[u8]>, ProtoError> {
        match split_message(&self.buf[self.start..], self.max)? {
            None => Ok(None),
            Some((used, _)) => {
                let from = self.start;
                self.start += used;
                Ok(Some(&self.buf[from + 4..from + used]))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_command_forms_round_trip() {
        for n in [0usize, 1, 253, 254, 300] {
            let mut out = Vec::new();
            write_command(&mut out, 0xa4, |o| o.extend(std::iter::repeat_n(7u8, n)));
            let extended = n + 2 > 255;
            assert_eq!(out.len(), n + if extended { 6 } else { 2 });
            let mut r = Reader::new(&out);
            let cmd = read_command(&mut r).expect("command");
            assert_eq!((cmd.id, cmd.content.len()), (0xa4, n));
            assert!(r.is_empty());
        }
    }

    #[test]
    fn extended_form_for_short_commands_is_read() {
        let b = [0, 0, 0, 0, 7, 0xe4, 9];
        let cmd = read_command(&mut Reader::new(&b)).expect("command");
        assert_eq!((cmd.id, cmd.content), (0xe4, &[9u8][..]));
    }

    #[test]
    fn bad_lengths_are_errors() {
        assert!(read_command(&mut Reader::new(&[1, 0])).is_err());
        assert!(read_command(&mut Reader::new(&[0, 0, 0, 0, 3, 1])).is_err());
        assert!(read_command(&mut Reader::new(&[9, 1, 2])).is_err());
        assert!(payload_len([0, 0, 0, 3], 100).is_err());
        assert!(matches!(
            payload_len([0xff, 0xff, 0xff, 0xff], 1 << 20),
            Err(ProtoError::MessageTooLarge { .. })
        ));
    }
}
