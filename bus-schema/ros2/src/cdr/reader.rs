//! [`CdrReader`]: reads CDR primitives from a payload body, checking every bound.

use super::CdrDecodeError;

/// Reads one CDR (XCDR1, little endian) body: the bytes after the encapsulation header.
///
/// Offsets in errors are body offsets in bytes. Alignment is relative to the body start.
#[derive(Debug, Clone)]
pub struct CdrReader<'a> {
    body: &'a [u8],
    position: usize,
}

impl<'a> CdrReader<'a> {
    /// A reader at the start of `body` (the payload without its 4-byte header).
    pub fn new(body: &'a [u8]) -> Self {
        Self { body, position: 0 }
    }

    /// Current body offset in bytes.
    pub fn position(&self) -> usize {
        self.position
    }

    /// Bytes left after the current position.
    pub fn remaining(&self) -> usize {
        self.body.len() - self.position
    }

    /// Skips padding up to the next multiple of `alignment` bytes.
    ///
    /// # Errors
    /// [`CdrDecodeError::Truncated`] when the padding runs past the end.
    pub fn align(&mut self, alignment: usize) -> Result<(), CdrDecodeError> {
        let padding = (alignment - self.position % alignment) % alignment;
        self.take(padding).map(|_| ())
    }

    /// The next `count` bytes, unaligned.
    ///
    /// # Errors
    /// [`CdrDecodeError::Truncated`] when fewer than `count` bytes remain.
    pub fn take(&mut self, count: usize) -> Result<&'a [u8], CdrDecodeError> {
        if count > self.remaining() {
            return Err(CdrDecodeError::Truncated {
                offset: self.position,
                needed: count,
                available: self.remaining(),
            });
        }
        let bytes = &self.body[self.position..self.position + count];
        self.position += count;
        Ok(bytes)
    }

    /// The next `N` bytes after aligning to `N` (a primitive of size `N`).
    ///
    /// # Errors
    /// [`CdrDecodeError::Truncated`] when the padding or the value runs past the end.
    pub fn take_aligned<const N: usize>(&mut self) -> Result<[u8; N], CdrDecodeError> {
        self.align(N)?;
        let mut value = [0u8; N];
        value.copy_from_slice(self.take(N)?);
        Ok(value)
    }

    /// Reads a sequence length (`u32`, aligned to 4) and checks it against the bytes left.
    ///
    /// Every element of every supported type takes at least `min_element_size` bytes, so a
    /// count larger than `remaining / min_element_size` cannot be honest; refusing it here
    /// keeps a hostile count from allocating gigabytes.
    ///
    /// # Errors
    /// [`CdrDecodeError::Truncated`], or [`CdrDecodeError::SequenceTooLong`].
    pub fn read_sequence_length(&mut self, min_element_size: usize) -> Result<usize, CdrDecodeError> {
        let offset = self.position;
        let count = u32::from_le_bytes(self.take_aligned::<4>()?) as usize;
        let min_size = min_element_size.max(1);
        if count > self.remaining() / min_size {
            return Err(CdrDecodeError::SequenceTooLong { offset, count, remaining: self.remaining() });
        }
        Ok(count)
    }

    /// Reads a CDR string: `u32` length counting the NUL, the bytes, the NUL.
    ///
    /// A length of 0 (no NUL at all) is read as the empty string, as Fast-CDR does.
    ///
    /// # Errors
    /// [`CdrDecodeError::Truncated`], [`CdrDecodeError::StringNotTerminated`] or
    /// [`CdrDecodeError::InvalidUtf8`].
    pub fn read_string(&mut self) -> Result<String, CdrDecodeError> {
        let offset = self.position;
        let len = u32::from_le_bytes(self.take_aligned::<4>()?) as usize;
        if len == 0 {
            return Ok(String::new());
        }
        let bytes = self.take(len)?;
        let (text, terminator) = bytes.split_at(len - 1);
        if terminator != [0] {
            return Err(CdrDecodeError::StringNotTerminated { offset });
        }
        let text = std::str::from_utf8(text).map_err(|_| CdrDecodeError::InvalidUtf8 { offset })?;
        Ok(text.to_owned())
    }
}
