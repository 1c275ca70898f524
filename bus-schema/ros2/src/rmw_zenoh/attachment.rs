//! The attachment rmw_zenoh puts on every sample (and service request and reply).
//!
//! 33 bytes: `i64` LE sequence number, `i64` LE source timestamp (ns since the Unix
//! epoch), the byte `0x10` (the GID length, as Zenoh's serializer writes a 16-byte array:
//! a LEB128 length), then the 16-byte GID of the publisher (or service client).

/// Bytes in a publisher (or client) GID.
pub const GID_LEN: usize = 16;

/// Prefix of the older named-field form (rmw_zenoh Jazzy 0.2.0 – 0.2.3): the Zenoh
/// serialization of the string `sequence_number` (LEB128 length 15, then the bytes).
const LEGACY_PREFIX: &[u8] = b"\x0fsequence_number";

/// Metadata of one sample as rmw_zenoh sends it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Attachment {
    /// Per-publisher counter: 1 for the first sample, then +1 per sample.
    pub sequence_number: i64,
    /// When the sample was published, ns since the Unix epoch.
    pub source_timestamp_ns: i64,
    /// The publisher's GID (rmw_zenoh derives it from the publisher's liveliness token;
    /// any value unique to the publisher serves).
    pub source_gid: [u8; GID_LEN],
}

/// Why bytes are not an rmw_zenoh attachment.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AttachmentDecodeError {
    /// The older named-field form of rmw_zenoh Jazzy 0.2.0 – 0.2.3.
    #[error("attachment has the named-field form of rmw_zenoh 0.2.0-0.2.3, which is not supported")]
    LegacyNamedFields,
    /// Not 33 bytes.
    #[error("attachment is {len} bytes, not {}", Attachment::ENCODED_LEN)]
    WrongLength {
        /// Bytes received.
        len: usize,
    },
    /// The GID length byte is not 16.
    #[error("attachment GID length byte is {found}, not 16")]
    WrongGidLength {
        /// The byte found.
        found: u8,
    },
}

impl Attachment {
    /// Encoded size in bytes.
    pub const ENCODED_LEN: usize = 8 + 8 + 1 + GID_LEN;

    /// The 33 bytes of this attachment.
    ///
    /// ```
    /// use ros2_wire::rmw_zenoh::Attachment;
    ///
    /// let bytes = Attachment { sequence_number: 1, source_timestamp_ns: 2, source_gid: [0xAB; 16] }.encode();
    /// assert_eq!(bytes[..8], [1, 0, 0, 0, 0, 0, 0, 0]);
    /// assert_eq!(bytes[8..16], [2, 0, 0, 0, 0, 0, 0, 0]);
    /// assert_eq!(bytes[16], 0x10);
    /// assert_eq!(bytes[17..], [0xAB; 16]);
    /// ```
    pub fn encode(&self) -> [u8; Self::ENCODED_LEN] {
        let mut bytes = [0u8; Self::ENCODED_LEN];
        bytes[..8].copy_from_slice(&self.sequence_number.to_le_bytes());
        bytes[8..16].copy_from_slice(&self.source_timestamp_ns.to_le_bytes());
        bytes[16] = GID_LEN as u8;
        bytes[17..].copy_from_slice(&self.source_gid);
        bytes
    }

    /// A publisher GID derived from its liveliness token, as rmw_zenoh derives one from
    /// the entity: the first 16 bytes of the token's SHA-256, so a publisher keeps its
    /// GID across restarts and two publishers never share one.
    ///
    /// ```
    /// use ros2_wire::rmw_zenoh::Attachment;
    /// assert_ne!(Attachment::gid_of_token("@ros2_lv/0/a/0/1/MP"), Attachment::gid_of_token("@ros2_lv/0/a/0/2/MP"));
    /// ```
    pub fn gid_of_token(token: &str) -> [u8; GID_LEN] {
        use sha2::Digest;
        let digest = sha2::Sha256::digest(token.as_bytes());
        let mut gid = [0u8; GID_LEN];
        gid.copy_from_slice(&digest[..GID_LEN]);
        gid
    }

    /// Parses the 33-byte form.
    ///
    /// # Errors
    /// [`AttachmentDecodeError::LegacyNamedFields`] for the 0.2.0 – 0.2.3 form,
    /// [`AttachmentDecodeError::WrongLength`] or [`AttachmentDecodeError::WrongGidLength`]
    /// otherwise.
    pub fn decode(bytes: &[u8]) -> Result<Self, AttachmentDecodeError> {
        if bytes.starts_with(LEGACY_PREFIX) {
            return Err(AttachmentDecodeError::LegacyNamedFields);
        }
        let Ok(bytes) = <&[u8; Self::ENCODED_LEN]>::try_from(bytes) else {
            return Err(AttachmentDecodeError::WrongLength { len: bytes.len() });
        };
        let (sequence, rest) = bytes.split_at(8);
        let (timestamp, rest) = rest.split_at(8);
        let (gid_len, gid) = rest.split_at(1);
        if gid_len[0] as usize != GID_LEN {
            return Err(AttachmentDecodeError::WrongGidLength { found: gid_len[0] });
        }
        // The splits above cut the 33 bytes into 8 + 8 + 1 + 16, so these conversions hold.
        let to_array = |slice: &[u8]| <[u8; 8]>::try_from(slice).unwrap_or_default();
        let mut source_gid = [0u8; GID_LEN];
        source_gid.copy_from_slice(gid);
        Ok(Self {
            sequence_number: i64::from_le_bytes(to_array(sequence)),
            source_timestamp_ns: i64::from_le_bytes(to_array(timestamp)),
            source_gid,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn attachment_round_trips_with_negative_values() {
        let attachment = Attachment {
            sequence_number: i64::MAX,
            source_timestamp_ns: -1,
            source_gid: core::array::from_fn(|i| i as u8),
        };
        let bytes = attachment.encode();
        assert_eq!(bytes.len(), 33);
        assert_eq!(bytes[8..16], [0xFF; 8]);
        assert_eq!(Attachment::decode(&bytes), Ok(attachment));
    }

    #[test]
    fn golden_attachment_bytes() {
        // Sequence 1, timestamp 1_700_000_000_000_000_000 ns = 0x17979CFE362A0000.
        let attachment =
            Attachment { sequence_number: 1, source_timestamp_ns: 1_700_000_000_000_000_000, source_gid: [7; 16] };
        let mut expected = vec![1, 0, 0, 0, 0, 0, 0, 0, 0x00, 0x00, 0x2A, 0x36, 0xFE, 0x9C, 0x97, 0x17, 0x10];
        expected.extend_from_slice(&[7; 16]);
        assert_eq!(attachment.encode().to_vec(), expected);
    }

    #[test]
    fn wrong_lengths_are_refused() {
        let bytes = Attachment { sequence_number: 1, source_timestamp_ns: 0, source_gid: [0; 16] }.encode();
        assert_eq!(Attachment::decode(&bytes[..32]), Err(AttachmentDecodeError::WrongLength { len: 32 }));
        assert_eq!(Attachment::decode(&[]), Err(AttachmentDecodeError::WrongLength { len: 0 }));
        let mut long = bytes.to_vec();
        long.push(0);
        assert_eq!(Attachment::decode(&long), Err(AttachmentDecodeError::WrongLength { len: 34 }));
        let mut bad_gid_len = bytes;
        bad_gid_len[16] = 15;
        assert_eq!(Attachment::decode(&bad_gid_len), Err(AttachmentDecodeError::WrongGidLength { found: 15 }));
    }

    #[test]
    fn legacy_named_field_form_is_recognised() {
        let mut legacy = b"\x0fsequence_number".to_vec();
        legacy.extend_from_slice(&1i64.to_le_bytes());
        assert_eq!(Attachment::decode(&legacy), Err(AttachmentDecodeError::LegacyNamedFields));
    }
}
