//! Bounds-checked little-endian reads over a byte slice, shared by the bag container and the
//! message decoders: a read past the end is an error naming the field, never a panic.

use std::fmt;

/// A read that needed more bytes than were left.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct OutOfBytes {
    /// The field being read.
    pub field: &'static str,
    /// Where the field starts, in bytes from the start of the cursor's slice.
    pub at: usize,
}

impl fmt::Display for OutOfBytes {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "the bytes end inside `{}`, {} bytes in",
            self.field, self.at
        )
    }
}

/// A read position in a byte slice.
pub(crate) struct ByteCursor<'a> {
    bytes: &'a [u8],
    position: usize,
}

impl<'a> ByteCursor<'a> {
    /// A cursor at the start of `bytes`.
    pub fn new(bytes: &'a [u8]) -> Self {
        Self { bytes, position: 0 }
    }

    /// Bytes read so far.
    pub fn position(&self) -> usize {
        self.position
    }

    /// Bytes not read yet.
    pub fn remaining(&self) -> usize {
        self.bytes.len() - self.position
    }

    /// The next `count` bytes.
    pub fn take(&mut self, count: usize, field: &'static str) -> Result<&'a [u8], OutOfBytes> {
        let error = OutOfBytes {
            field,
            at: self.position,
        };
        let end = self.position.checked_add(count).ok_or(error)?;
        let taken = self.bytes.get(self.position..end).ok_or(error)?;
        self.position = end;
        Ok(taken)
    }

    /// Up to `count` bytes: fewer when the slice ends first.
    pub fn take_at_most(&mut self, count: usize) -> &'a [u8] {
        let taken = self.remaining().min(count);
        let start = self.position;
        self.position += taken;
        &self.bytes[start..self.position]
    }

    fn array<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], OutOfBytes> {
        let rest = self.bytes.get(self.position..).unwrap_or_default();
        let (head, _) = rest.split_first_chunk::<N>().ok_or(OutOfBytes {
            field,
            at: self.position,
        })?;
        self.position += N;
        Ok(*head)
    }

    /// A `u32`.
    pub fn u32(&mut self, field: &'static str) -> Result<u32, OutOfBytes> {
        self.array(field).map(u32::from_le_bytes)
    }

    /// A `u32` used as a length or count.
    pub fn length(&mut self, field: &'static str) -> Result<usize, OutOfBytes> {
        // u32 always fits in usize on the 32- and 64-bit targets we build for.
        self.u32(field).map(|value| value as usize)
    }

    /// An `f32`.
    pub fn f32(&mut self, field: &'static str) -> Result<f32, OutOfBytes> {
        self.array(field).map(f32::from_le_bytes)
    }

    /// An `f64`.
    pub fn f64(&mut self, field: &'static str) -> Result<f64, OutOfBytes> {
        self.array(field).map(f64::from_le_bytes)
    }

    /// A ROS time or a bag record time: `u32 sec, u32 nsec`, as ns.
    pub fn time_ns(&mut self, field: &'static str) -> Result<u64, OutOfBytes> {
        let sec = self.u32(field)?;
        let nsec = self.u32(field)?;
        // u32::MAX * 1e9 + u32::MAX < u64::MAX, so this cannot overflow.
        Ok(u64::from(sec) * 1_000_000_000 + u64::from(nsec))
    }

    /// A length-prefixed byte string: `u32 length, bytes`.
    pub fn bytes_with_len(&mut self, field: &'static str) -> Result<&'a [u8], OutOfBytes> {
        let start = self.position;
        let len = self.length(field)?;
        self.take(len, field)
            .map_err(|_| OutOfBytes { field, at: start })
    }
}
