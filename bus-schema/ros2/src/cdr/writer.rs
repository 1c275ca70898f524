//! [`CdrWriter`]: appends CDR primitives to a buffer that starts with the encapsulation header.

use super::{CdrEncodeError, ENCAPSULATION_CDR_LE};

/// Builds one CDR (XCDR1, little endian) payload.
///
/// The buffer starts with the 4-byte encapsulation header `00 01 00 00`. Every primitive
/// of size `n` is preceded by zero padding up to the next multiple of `n`, counted from the
/// first byte after the header (the body start), as Fast-CDR does.
#[derive(Debug, Clone)]
pub struct CdrWriter {
    buffer: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl CdrWriter {
    /// A writer holding only the encapsulation header.
    pub fn new() -> Self {
        Self::with_buffer(Vec::new())
    }

    /// A writer that reuses `buffer`: it is cleared, then the header is written.
    pub fn with_buffer(mut buffer: Vec<u8>) -> Self {
        buffer.clear();
        buffer.extend_from_slice(&ENCAPSULATION_CDR_LE);
        Self { buffer }
    }

    /// The bytes written so far, header included.
    pub fn as_bytes(&self) -> &[u8] {
        &self.buffer
    }

    /// The finished payload, header included.
    pub fn into_bytes(self) -> Vec<u8> {
        self.buffer
    }

    /// Number of body bytes written so far (the header not counted).
    pub fn body_len(&self) -> usize {
        self.buffer.len() - ENCAPSULATION_CDR_LE.len()
    }

    /// Pads with zeros until the body length is a multiple of `alignment` bytes.
    pub fn align(&mut self, alignment: usize) {
        let padding = (alignment - self.body_len() % alignment) % alignment;
        self.buffer.resize(self.buffer.len() + padding, 0);
    }

    /// Appends `bytes` aligned to `alignment` (the primitive's size in bytes).
    pub fn write_aligned(&mut self, alignment: usize, bytes: &[u8]) {
        self.align(alignment);
        self.buffer.extend_from_slice(bytes);
    }

    /// Appends raw bytes with no alignment (the elements of an `uint8[]`, string bodies).
    pub fn write_raw(&mut self, bytes: &[u8]) {
        self.buffer.extend_from_slice(bytes);
    }

    /// Writes a sequence or string length as a `u32` aligned to 4.
    ///
    /// # Errors
    /// [`CdrEncodeError::LengthOverflow`] when `len` does not fit a `u32`.
    pub fn write_length(&mut self, len: usize) -> Result<(), CdrEncodeError> {
        let len32 = u32::try_from(len).map_err(|_| CdrEncodeError::LengthOverflow { len })?;
        self.write_aligned(4, &len32.to_le_bytes());
        Ok(())
    }

    /// Writes a CDR string: `u32` length counting the NUL, the UTF-8 bytes, then a NUL.
    ///
    /// # Errors
    /// [`CdrEncodeError::LengthOverflow`] for a string of 4 GiB or more.
    pub fn write_string(&mut self, text: &str) -> Result<(), CdrEncodeError> {
        // `saturating_add`: a string of `usize::MAX` bytes cannot exist; it would fail the u32 check anyway.
        self.write_length(text.len().saturating_add(1))?;
        self.write_raw(text.as_bytes());
        self.write_raw(&[0]);
        Ok(())
    }
}
