//! CDR as ROS 2 uses it (XCDR1, little endian): a 4-byte encapsulation header `00 01 00 00`,
//! then each primitive aligned to its size relative to the end of that header; strings as a
//! `uint32` length counting the terminating NUL, the bytes, and the NUL.
//!
//! [`Writer`] writes into a caller's fixed buffer: encoding a sample allocates nothing.

/// Writes CDR into a fixed buffer.
#[derive(Debug)]
pub struct Writer<'a> {
    buf: &'a mut [u8],
    len: usize,
    overflow: bool,
}

/// The encapsulation header of little-endian plain CDR.
pub const ENCAPSULATION: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

impl<'a> Writer<'a> {
    pub fn new(buf: &'a mut [u8]) -> Self {
        let mut w = Self { buf, len: 0, overflow: false };
        w.raw(&ENCAPSULATION);
        w
    }

    fn raw(&mut self, bytes: &[u8]) {
        match self.buf.get_mut(self.len..self.len + bytes.len()) {
            Some(dst) => dst.copy_from_slice(bytes),
            None => self.overflow = true,
        }
        self.len += bytes.len();
    }

    fn align(&mut self, n: usize) {
        let pos = self.len - ENCAPSULATION.len();
        let pad = (n - pos % n) % n;
        self.raw(&[0u8; 8][..pad]);
    }

    pub fn u8(&mut self, v: u8) {
        self.raw(&[v]);
    }
    pub fn bool(&mut self, v: bool) {
        self.u8(u8::from(v));
    }
    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.raw(&v.to_le_bytes());
    }
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.raw(&v.to_le_bytes());
    }
    pub fn u64(&mut self, v: u64) {
        self.align(8);
        self.raw(&v.to_le_bytes());
    }
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.raw(&v.to_le_bytes());
    }
    pub fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.raw(s.as_bytes());
        self.u8(0);
    }

    /// The encoded bytes, or `None` if they did not fit the buffer.
    pub fn finish(self) -> Option<&'a [u8]> {
        (!self.overflow).then(|| &self.buf[..self.len])
    }
}

/// Reads CDR written by [`Writer`] (or any XCDR1 little-endian encoder).
#[derive(Debug)]
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

/// Malformed or truncated CDR.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("CDR: {0}")]
pub struct CdrError(pub &'static str);

impl<'a> Reader<'a> {
    pub fn new(buf: &'a [u8]) -> Result<Self, CdrError> {
        match buf.get(..4) {
            Some(h) if h == ENCAPSULATION => Ok(Self { buf, pos: 4 }),
            Some(_) => Err(CdrError("not little-endian plain CDR")),
            None => Err(CdrError("shorter than the encapsulation header")),
        }
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], CdrError> {
        let s = self.buf.get(self.pos..self.pos + n).ok_or(CdrError("truncated"))?;
        self.pos += n;
        Ok(s)
    }

    fn align(&mut self, n: usize) {
        let pos = self.pos - 4;
        self.pos += (n - pos % n) % n;
    }

    pub fn u8(&mut self) -> Result<u8, CdrError> {
        Ok(self.take(1)?[0])
    }
    pub fn bool(&mut self) -> Result<bool, CdrError> {
        Ok(self.u8()? != 0)
    }
    pub fn i32(&mut self) -> Result<i32, CdrError> {
        self.align(4);
        Ok(i32::from_le_bytes(self.take(4)?.try_into().expect("4 bytes")))
    }
    pub fn u32(&mut self) -> Result<u32, CdrError> {
        self.align(4);
        Ok(u32::from_le_bytes(self.take(4)?.try_into().expect("4 bytes")))
    }
    pub fn u64(&mut self) -> Result<u64, CdrError> {
        self.align(8);
        Ok(u64::from_le_bytes(self.take(8)?.try_into().expect("8 bytes")))
    }
    pub fn f64(&mut self) -> Result<f64, CdrError> {
        self.align(8);
        Ok(f64::from_le_bytes(self.take(8)?.try_into().expect("8 bytes")))
    }
    pub fn string(&mut self) -> Result<&'a str, CdrError> {
        let n = self.u32()? as usize;
        let bytes = self.take(n)?;
        let text = bytes.strip_suffix(&[0]).ok_or(CdrError("string without its NUL"))?;
        std::str::from_utf8(text).map_err(|_| CdrError("string is not UTF-8"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn primitives_are_aligned_relative_to_the_payload() {
        let mut buf = [0u8; 64];
        let mut w = Writer::new(&mut buf);
        w.u8(7);
        w.u32(0x0102_0304);
        w.f64(1.0);
        let bytes = w.finish().unwrap();
        assert_eq!(
            bytes,
            // u8 at 0, three bytes of padding, u32 at 4, f64 at 8 (already aligned).
            [0, 1, 0, 0, 7, 0, 0, 0, 4, 3, 2, 1, 0, 0, 0, 0, 0, 0, 0xf0, 0x3f].as_slice()
        );
        let mut r = Reader::new(bytes).unwrap();
        assert_eq!((r.u8().unwrap(), r.u32().unwrap(), r.f64().unwrap()), (7, 0x0102_0304, 1.0));
    }

    #[test]
    fn strings_count_their_nul() {
        let mut buf = [0u8; 32];
        let mut w = Writer::new(&mut buf);
        w.string("ned");
        assert_eq!(w.finish().unwrap(), [0, 1, 0, 0, 4, 0, 0, 0, b'n', b'e', b'd', 0].as_slice());
    }

    #[test]
    fn overflow_is_reported_not_written_past_the_buffer() {
        let mut buf = [0u8; 8];
        let mut w = Writer::new(&mut buf);
        w.f64(1.0);
        assert!(w.finish().is_none());
    }
}
