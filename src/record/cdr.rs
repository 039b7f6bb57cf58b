//! A small CDR serializer: XCDR1 ("plain CDR"), little-endian, as ROS 2 (rmw, rosbag2) writes it.
//!
//! * The buffer starts with the 4-byte encapsulation header `00 01 00 00` (`CDR_LE`, options 0).
//! * A primitive of size s (1, 2, 4, 8 bytes) is aligned to a multiple of s, counted from the end
//!   of that header (the header is not part of the alignment origin).
//! * A string is a `u32` length that counts the terminating NUL, then the bytes, then the NUL.
//! * A sequence (`T[]`) is a `u32` element count, then the elements; a fixed array (`T[N]`) is
//!   the N elements with no count.
//!
//! The writer owns one `Vec<u8>` that [`CdrWriter::reset`] clears (keeping its capacity), so a
//! recorder serializes every message into the same buffer.

/// The encapsulation header of little-endian plain CDR.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Serializes one message at a time into a reused buffer.
#[derive(Debug, Clone)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl CdrWriter {
    /// An empty message: the encapsulation header only.
    pub fn new() -> Self {
        let mut buf = Vec::with_capacity(256);
        buf.extend_from_slice(&CDR_LE_HEADER);
        CdrWriter { buf }
    }

    /// Starts a new message in the same buffer.
    pub fn reset(&mut self) {
        self.buf.clear();
        self.buf.extend_from_slice(&CDR_LE_HEADER);
    }

    /// The message so far, header included.
    pub fn as_bytes(&self) -> &[u8] {
        &self.buf
    }

    /// Bytes after the encapsulation header (the alignment origin).
    pub fn body_len(&self) -> usize {
        self.buf.len() - CDR_LE_HEADER.len()
    }

    /// Pads with zeros to a multiple of `n` bytes from the alignment origin.
    pub fn align(&mut self, n: usize) {
        let rem = self.body_len() % n;
        if rem != 0 {
            self.buf.resize(self.buf.len() + n - rem, 0);
        }
    }

    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }

    /// `bool`: one byte, 0 or 1.
    pub fn bool(&mut self, v: bool) {
        self.buf.push(v as u8);
    }

    pub fn u16(&mut self, v: u16) {
        self.align(2);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn u64(&mut self, v: u64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn f32(&mut self, v: f32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// `string`: u32 length including the NUL, the bytes, the NUL. `s` must hold no NUL itself.
    pub fn string(&mut self, s: &str) {
        debug_assert!(!s.contains('\0'), "CDR strings end at the first NUL");
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }

    /// The element count that starts a sequence (`T[]`).
    pub fn sequence_len(&mut self, n: usize) {
        self.u32(u32::try_from(n).expect("a CDR sequence holds at most u32::MAX elements"));
    }

    /// `uint8[]` / `byte[]`: the count, then the bytes (no padding between them).
    pub fn bytes(&mut self, data: &[u8]) {
        self.sequence_len(data.len());
        self.buf.extend_from_slice(data);
    }

    /// `float64[n]` of zeros (a covariance left unset): the same bytes as `f64_array(&[0.0; n])`.
    pub fn f64_zeros(&mut self, n: usize) {
        self.align(8);
        self.buf.resize(self.buf.len() + 8 * n, 0);
    }

    /// `float64[N]`: a fixed array, no count.
    pub fn f64_array(&mut self, values: &[f64]) {
        for &v in values {
            self.f64(v);
        }
    }
}
