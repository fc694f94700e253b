//! A bounds-checked big-endian cursor over received bytes: every read either succeeds or
//! returns [`ProtoError::Truncated`], so hostile input can never panic or over-allocate.

use super::ProtoError;

/// Big-endian cursor over a byte slice; reads borrow from the slice.
#[derive(Debug, Clone, Copy)]
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    /// A reader positioned at the start of `buf`.
    pub fn new(buf: &'a [u8]) -> Self {
        Reader { buf, pos: 0 }
    }

    /// A reader over `buf` positioned at `pos` (clamped to the end), so positions stay
    /// absolute offsets into `buf`.
    pub fn at(buf: &'a [u8], pos: usize) -> Self {
        Reader {
            buf,
            pos: pos.min(buf.len()),
        }
    }

    /// Bytes consumed so far.
    pub fn position(&self) -> usize {
        self.pos
    }

    /// Bytes not yet consumed.
    pub fn remaining(&self) -> usize {
        self.buf.len() - self.pos
    }

    /// True when every byte has been consumed.
    pub fn is_empty(&self) -> bool {
        self.remaining() == 0
    }

    /// The unread part of the buffer.
    pub fn rest(&self) -> &'a [u8] {
        &self.buf[self.pos..]
    }

    /// The whole buffer, read or not (positions are offsets into it).
    pub fn whole(&self) -> &'a [u8] {
        self.buf
    }

    /// Takes the next `n` bytes.
    pub fn bytes(&mut self, n: usize) -> Result<&'a [u8], ProtoError> {
        if n > self.remaining() {
            return Err(ProtoError::Truncated {
                need: n,
                have: self.remaining(),
            });
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N], ProtoError> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.bytes(N)?);
        Ok(a)
    }

    /// Reads one unsigned byte.
    pub fn u8(&mut self) -> Result<u8, ProtoError> {
        Ok(self.array::<1>()?[0])
    }

    /// Reads one signed byte.
    pub fn i8(&mut self) -> Result<i8, ProtoError> {
        Ok(i8::from_be_bytes(self.array()?))
    }

    /// Reads a big-endian `i32`.
    pub fn i32(&mut self) -> Result<i32, ProtoError> {
        Ok(i32::from_be_bytes(self.array()?))
    }

    /// Reads a big-endian `u32`.
    pub fn u32(&mut self) -> Result<u32, ProtoError> {
        Ok(u32::from_be_bytes(self.array()?))
    }

    /// Reads a big-endian `f64`.
    pub fn f64(&mut self) -> Result<f64, ProtoError> {
        Ok(f64::from_be_bytes(self.array()?))
    }

    /// Reads an `i32` element count and checks that `count * min_elem` bytes can still follow,
    /// so a hostile count is rejected before anything is sized from it.
    pub fn count(&mut self, what: &'static str, min_elem: usize) -> Result<usize, ProtoError> {
        let n = self.i32()?;
        let n = usize::try_from(n).map_err(|_| ProtoError::BadLength {
            what,
            len: n as i64,
        })?;
        let need = n.saturating_mul(min_elem);
        if need > self.remaining() {
            return Err(ProtoError::Truncated {
                need,
                have: self.remaining(),
            });
        }
        Ok(n)
    }

    /// Reads a TraCI string (`i32` length + UTF-8 bytes), borrowed.
    pub fn string(&mut self) -> Result<&'a str, ProtoError> {
        let n = self.count("string", 1)?;
        std::str::from_utf8(self.bytes(n)?).map_err(|_| ProtoError::InvalidUtf8)
    }

    /// Reads the polygon point count: `u8 n`, or `u8 0` followed by `i32 n`.
    pub fn shape_len(&mut self) -> Result<usize, ProtoError> {
        match self.u8()? {
            0 => self.count("polygon", 16),
            n => Ok(usize::from(n)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_big_endian() {
        let b = [0, 0, 0, 2, b'h', b'i', 0x3f, 0xf0, 0, 0, 0, 0, 0, 0];
        let mut r = Reader::new(&b);
        assert_eq!(r.string().expect("string"), "hi");
        assert_eq!(r.f64().expect("f64"), 1.0);
        assert!(r.is_empty());
        assert!(matches!(
            r.u8(),
            Err(ProtoError::Truncated { need: 1, have: 0 })
        ));
    }

    #[test]
    fn hostile_counts_are_rejected_before_use() {
        let mut r = Reader::new(&[0x7f, 0xff, 0xff, 0xff, 1, 2]);
        assert!(matches!(r.string(), Err(ProtoError::Truncated { .. })));
        let mut r = Reader::new(&[0xff, 0xff, 0xff, 0xff]);
        assert!(matches!(r.count("x", 1), Err(ProtoError::BadLength { .. })));
    }
}
