//! CDR (XCDR1, little endian, Fast-CDR layout): the only encoder and decoder of the crate.
//!
//! A payload is the 4-byte encapsulation header `00 01 00 00` (CDR, little endian, no
//! options), then the body:
//!
//! - a primitive of `n` bytes (`bool`, integers, `f32`, `f64`) is little endian, after zero
//!   padding to the next multiple of `n` counted from the body start;
//! - a string is a `u32` length that counts the terminating NUL, the UTF-8 bytes, the NUL;
//! - a sequence (`T[]`, a Rust `Vec<T>`) is a `u32` element count, then the elements;
//! - a fixed array (`T[N]`, a Rust `[T; N]`) is the `N` elements with no count;
//! - a message is its fields in declaration order, with no padding of its own.
//!
//! [`CdrWrite`] and [`CdrRead`] are implemented for the primitives, `String`, `Vec<T>` and
//! `[T; N]`; a message type gets both from the `ros_message!` macro in [`crate::msgs`].

mod reader;
mod writer;

pub use reader::CdrReader;
pub use writer::CdrWriter;

/// Encapsulation header of a little endian plain CDR payload.
pub const ENCAPSULATION_CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Most trailing bytes [`decode`] accepts after the message: some writers pad the payload
/// to a multiple of 4 bytes.
pub const MAX_TRAILING_PADDING: usize = 3;

/// Why a value could not be encoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CdrEncodeError {
    /// A string or sequence is longer than a CDR `u32` length can say.
    #[error("length {len} does not fit the u32 length of a CDR string or sequence")]
    LengthOverflow {
        /// The length that did not fit, in bytes (string) or elements (sequence).
        len: usize,
    },
}

/// Why a payload could not be decoded. Offsets are body offsets in bytes (after the header).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CdrDecodeError {
    /// Fewer than 4 bytes: no room for the encapsulation header.
    #[error("payload is {len} bytes, shorter than the 4-byte encapsulation header")]
    MissingHeader {
        /// Payload length in bytes.
        len: usize,
    },
    /// The header names another representation (big endian, XCDR2, parameter lists...).
    #[error("encapsulation {found:02x?} is not CDR little endian (00 01)")]
    UnsupportedEncapsulation {
        /// The first two header bytes.
        found: [u8; 2],
    },
    /// The body ends inside a value or its padding.
    #[error("truncated at body offset {offset}: {needed} bytes needed, {available} left")]
    Truncated {
        /// Where the value (or its padding) starts.
        offset: usize,
        /// Bytes the value needs.
        needed: usize,
        /// Bytes left in the body.
        available: usize,
    },
    /// A string's last byte is not NUL.
    #[error("string at body offset {offset} does not end with NUL")]
    StringNotTerminated {
        /// Offset of the string's length field.
        offset: usize,
    },
    /// A string's bytes are not UTF-8.
    #[error("string at body offset {offset} is not UTF-8")]
    InvalidUtf8 {
        /// Offset of the string's length field.
        offset: usize,
    },
    /// A `bool` byte is neither 0 nor 1.
    #[error("bool at body offset {offset} is {value}, not 0 or 1")]
    InvalidBool {
        /// Offset of the byte.
        offset: usize,
        /// The byte found.
        value: u8,
    },
    /// A sequence count larger than the bytes left could hold.
    #[error("sequence at body offset {offset} claims {count} elements with only {remaining} bytes left")]
    SequenceTooLong {
        /// Offset of the count field.
        offset: usize,
        /// The count read.
        count: usize,
        /// Bytes left after the count.
        remaining: usize,
    },
    /// More than [`MAX_TRAILING_PADDING`] bytes follow the message.
    #[error("{count} bytes follow the message (at most {MAX_TRAILING_PADDING} bytes of padding allowed)")]
    TrailingBytes {
        /// Bytes after the last field.
        count: usize,
    },
}

/// A value that writes itself as CDR.
pub trait CdrWrite {
    /// Appends this value to `writer`, aligning each primitive.
    ///
    /// # Errors
    /// [`CdrEncodeError::LengthOverflow`] for a string or sequence over `u32::MAX`.
    fn write_cdr(&self, writer: &mut CdrWriter) -> Result<(), CdrEncodeError>;
}

/// A value that reads itself from CDR.
pub trait CdrRead: Sized {
    /// Fewest body bytes any encoding of this type takes, padding not counted. Used to
    /// refuse sequence counts that the remaining bytes could not hold.
    const MIN_ENCODED_SIZE: usize;

    /// Reads one value at the reader's position.
    ///
    /// # Errors
    /// Any [`CdrDecodeError`] but `MissingHeader`, `UnsupportedEncapsulation` and
    /// `TrailingBytes`.
    fn read_cdr(reader: &mut CdrReader<'_>) -> Result<Self, CdrDecodeError>;
}

/// Encodes `message` as a full CDR payload: header, then body.
///
/// ```
/// use ros2_wire::cdr;
/// use ros2_wire::msgs::std_msgs::Float64;
///
/// // Header, then the f64 1.0 (0x3FF0000000000000) little endian at body offset 0.
/// let bytes = cdr::encode(&Float64 { data: 1.0 }).unwrap();
/// assert_eq!(bytes, [0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0xF0, 0x3F]);
/// ```
///
/// # Errors
/// [`CdrEncodeError::LengthOverflow`] for a string or sequence over `u32::MAX`.
pub fn encode<T: CdrWrite + ?Sized>(message: &T) -> Result<Vec<u8>, CdrEncodeError> {
    let mut writer = CdrWriter::new();
    message.write_cdr(&mut writer)?;
    Ok(writer.into_bytes())
}

/// Encodes `message` into `buffer` (cleared first), reusing its allocation.
///
/// # Errors
/// As [`encode`].
pub fn encode_into<T: CdrWrite + ?Sized>(message: &T, buffer: &mut Vec<u8>) -> Result<(), CdrEncodeError> {
    let mut writer = CdrWriter::with_buffer(std::mem::take(buffer));
    let result = message.write_cdr(&mut writer);
    *buffer = writer.into_bytes();
    result
}

/// Decodes a full CDR payload (header, then body) as a `T`.
///
/// Up to [`MAX_TRAILING_PADDING`] bytes after the message are ignored; the header's two
/// option bytes are not checked.
///
/// ```
/// use ros2_wire::cdr::{self, CdrDecodeError};
/// use ros2_wire::msgs::std_msgs::Float64;
///
/// let value: Float64 = cdr::decode(&[0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0xF0, 0x3F]).unwrap();
/// assert_eq!(value.data, 1.0);
/// // One byte short: the f64 at body offset 0 needs 8 bytes, 7 are left.
/// let short = cdr::decode::<Float64>(&[0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0xF0]);
/// assert_eq!(short, Err(CdrDecodeError::Truncated { offset: 0, needed: 8, available: 7 }));
/// ```
///
/// # Errors
/// Any [`CdrDecodeError`]; never panics on any input.
pub fn decode<T: CdrRead>(payload: &[u8]) -> Result<T, CdrDecodeError> {
    let Some((header, body)) = payload.split_first_chunk::<4>() else {
        return Err(CdrDecodeError::MissingHeader { len: payload.len() });
    };
    if header[..2] != ENCAPSULATION_CDR_LE[..2] {
        return Err(CdrDecodeError::UnsupportedEncapsulation { found: [header[0], header[1]] });
    }
    let mut reader = CdrReader::new(body);
    let value = T::read_cdr(&mut reader)?;
    if reader.remaining() > MAX_TRAILING_PADDING {
        return Err(CdrDecodeError::TrailingBytes { count: reader.remaining() });
    }
    Ok(value)
}

macro_rules! impl_cdr_number {
    ($($number:ty),* $(,)?) => {$(
        impl CdrWrite for $number {
            fn write_cdr(&self, writer: &mut CdrWriter) -> Result<(), CdrEncodeError> {
                writer.write_aligned(std::mem::size_of::<$number>(), &self.to_le_bytes());
                Ok(())
            }
        }

        impl CdrRead for $number {
            const MIN_ENCODED_SIZE: usize = std::mem::size_of::<$number>();

            fn read_cdr(reader: &mut CdrReader<'_>) -> Result<Self, CdrDecodeError> {
                Ok(<$number>::from_le_bytes(reader.take_aligned()?))
            }
        }
    )*};
}

impl_cdr_number!(i8, u8, i16, u16, i32, u32, i64, u64, f32, f64);

impl CdrWrite for bool {
    fn write_cdr(&self, writer: &mut CdrWriter) -> Result<(), CdrEncodeError> {
        writer.write_raw(&[u8::from(*self)]);
        Ok(())
    }
}

impl CdrRead for bool {
    const MIN_ENCODED_SIZE: usize = 1;

    fn read_cdr(reader: &mut CdrReader<'_>) -> Result<Self, CdrDecodeError> {
        let offset = reader.position();
        match reader.take_aligned::<1>()? {
            [0] => Ok(false),
            [1] => Ok(true),
            [value] => Err(CdrDecodeError::InvalidBool { offset, value }),
        }
    }
}

impl CdrWrite for String {
    fn write_cdr(&self, writer: &mut CdrWriter) -> Result<(), CdrEncodeError> {
        writer.write_string(self)
    }
}

impl CdrWrite for str {
    fn write_cdr(&self, writer: &mut CdrWriter) -> Result<(), CdrEncodeError> {
        writer.write_string(self)
    }
}

impl CdrRead for String {
    /// The length field alone (a length of 0 is read as the empty string).
    const MIN_ENCODED_SIZE: usize = 4;

    fn read_cdr(reader: &mut CdrReader<'_>) -> Result<Self, CdrDecodeError> {
        reader.read_string()
    }
}

impl<T: CdrWrite> CdrWrite for Vec<T> {
    fn write_cdr(&self, writer: &mut CdrWriter) -> Result<(), CdrEncodeError> {
        self.as_slice().write_cdr(writer)
    }
}

impl<T: CdrWrite> CdrWrite for [T] {
    fn write_cdr(&self, writer: &mut CdrWriter) -> Result<(), CdrEncodeError> {
        writer.write_length(self.len())?;
        self.iter().try_for_each(|element| element.write_cdr(writer))
    }
}

impl<T: CdrRead> CdrRead for Vec<T> {
    const MIN_ENCODED_SIZE: usize = 4;

    fn read_cdr(reader: &mut CdrReader<'_>) -> Result<Self, CdrDecodeError> {
        let count = reader.read_sequence_length(T::MIN_ENCODED_SIZE)?;
        (0..count).map(|_| T::read_cdr(reader)).collect()
    }
}

impl<T: CdrWrite, const N: usize> CdrWrite for [T; N] {
    fn write_cdr(&self, writer: &mut CdrWriter) -> Result<(), CdrEncodeError> {
        self.iter().try_for_each(|element| element.write_cdr(writer))
    }
}

impl<T: CdrRead, const N: usize> CdrRead for [T; N] {
    const MIN_ENCODED_SIZE: usize = N * T::MIN_ENCODED_SIZE;

    fn read_cdr(reader: &mut CdrReader<'_>) -> Result<Self, CdrDecodeError> {
        let elements = (0..N).map(|_| T::read_cdr(reader)).collect::<Result<Vec<T>, _>>()?;
        // The iterator above yields exactly N elements or returns early with the error.
        elements.try_into().map_err(|_| unreachable!("exactly N elements were read"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn primitives_are_aligned_to_their_size_from_the_body_start() {
        // u8 at 0, pad 1, u16 at 2, u32 at 4, pad to 8, f64 at 8: 16 body bytes.
        let mut writer = CdrWriter::new();
        7u8.write_cdr(&mut writer).unwrap();
        0x0102u16.write_cdr(&mut writer).unwrap();
        0x0304_0506u32.write_cdr(&mut writer).unwrap();
        1.0f64.write_cdr(&mut writer).unwrap();
        assert_eq!(
            writer.as_bytes(),
            [0, 1, 0, 0, 7, 0, 0x02, 0x01, 0x06, 0x05, 0x04, 0x03, 0, 0, 0, 0, 0, 0, 0xF0, 0x3F]
        );
    }

    #[test]
    fn string_length_counts_the_nul() {
        // "map": length 4 (3 bytes + NUL), then 'm' 'a' 'p' 0.
        let bytes = encode("map").unwrap();
        assert_eq!(bytes, [0, 1, 0, 0, 4, 0, 0, 0, b'm', b'a', b'p', 0]);
        assert_eq!(decode::<String>(&bytes).unwrap(), "map");
    }

    #[test]
    fn empty_string_is_a_lone_nul() {
        let bytes = encode("").unwrap();
        assert_eq!(bytes, [0, 1, 0, 0, 1, 0, 0, 0, 0]);
        assert_eq!(decode::<String>(&bytes).unwrap(), "");
    }

    #[test]
    fn zero_string_length_reads_as_empty() {
        assert_eq!(decode::<String>(&[0, 1, 0, 0, 0, 0, 0, 0]).unwrap(), "");
    }

    #[test]
    fn utf8_string_length_counts_bytes_not_characters() {
        // "é" is 2 bytes in UTF-8: length 3.
        let bytes = encode("é").unwrap();
        assert_eq!(bytes, [0, 1, 0, 0, 3, 0, 0, 0, 0xC3, 0xA9, 0]);
    }

    #[test]
    fn sequence_is_a_count_then_aligned_elements() {
        // count 2 at 0, pad to 8, two f64.
        let bytes = encode(&vec![1.0f64, -2.0]).unwrap();
        assert_eq!(bytes.len(), 4 + 4 + 4 + 16);
        assert_eq!(&bytes[4..8], [2, 0, 0, 0]);
        assert_eq!(decode::<Vec<f64>>(&bytes).unwrap(), [1.0, -2.0]);
    }

    #[test]
    fn fixed_array_has_no_count() {
        let bytes = encode(&[1u16, 2, 3]).unwrap();
        assert_eq!(bytes, [0, 1, 0, 0, 1, 0, 2, 0, 3, 0]);
        assert_eq!(decode::<[u16; 3]>(&bytes).unwrap(), [1, 2, 3]);
    }

    #[test]
    fn short_payload_is_missing_its_header() {
        assert_eq!(decode::<u8>(&[0, 1, 0]), Err(CdrDecodeError::MissingHeader { len: 3 }));
        assert_eq!(decode::<u8>(&[]), Err(CdrDecodeError::MissingHeader { len: 0 }));
    }

    #[test]
    fn big_endian_payload_is_refused() {
        assert_eq!(decode::<u8>(&[0, 0, 0, 0, 1]), Err(CdrDecodeError::UnsupportedEncapsulation { found: [0, 0] }));
    }

    #[test]
    fn bool_other_than_zero_or_one_is_refused() {
        assert_eq!(decode::<bool>(&[0, 1, 0, 0, 2]), Err(CdrDecodeError::InvalidBool { offset: 0, value: 2 }));
    }

    #[test]
    fn string_without_nul_is_refused() {
        assert_eq!(
            decode::<String>(&[0, 1, 0, 0, 2, 0, 0, 0, b'a', b'b']),
            Err(CdrDecodeError::StringNotTerminated { offset: 0 })
        );
    }

    #[test]
    fn string_with_invalid_utf8_is_refused() {
        assert_eq!(
            decode::<String>(&[0, 1, 0, 0, 2, 0, 0, 0, 0xFF, 0]),
            Err(CdrDecodeError::InvalidUtf8 { offset: 0 })
        );
    }

    #[test]
    fn huge_sequence_count_is_refused_before_allocating() {
        // Count 0xFFFFFFFF of f64 with 0 bytes left.
        assert_eq!(
            decode::<Vec<f64>>(&[0, 1, 0, 0, 0xFF, 0xFF, 0xFF, 0xFF]),
            Err(CdrDecodeError::SequenceTooLong { offset: 0, count: u32::MAX as usize, remaining: 0 })
        );
    }

    #[test]
    fn up_to_three_padding_bytes_are_accepted_and_four_are_not() {
        assert_eq!(decode::<u8>(&[0, 1, 0, 0, 9, 0, 0, 0]), Ok(9));
        assert_eq!(decode::<u8>(&[0, 1, 0, 0, 9, 0, 0, 0, 0]), Err(CdrDecodeError::TrailingBytes { count: 4 }));
    }

    #[test]
    fn encode_into_reuses_the_buffer() {
        let mut buffer = vec![0xAA; 64];
        encode_into(&5u32, &mut buffer).unwrap();
        assert_eq!(buffer, [0, 1, 0, 0, 5, 0, 0, 0]);
    }
}
