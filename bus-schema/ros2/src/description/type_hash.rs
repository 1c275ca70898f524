//! RIHS01 type hashes (REP 2016).
//!
//! The hash is SHA-256 over a JSON text of the type's description and of every type it
//! refers to. The JSON is written exactly as Python's `json.dumps` writes it with its
//! default separators (`", "` and `": "`), which is what `rosidl` (and `rosbags`) hash:
//!
//! ```text
//! {"type_description": {"type_name": "pkg/msg/T", "fields": [FIELD, ...]},
//!  "referenced_type_descriptions": [{"type_name": ..., "fields": [...]}, ...]}
//! FIELD = {"name": "x", "type": {"type_id": 11, "capacity": 0, "string_capacity": 0,
//!          "nested_type_name": ""}}
//! ```
//!
//! (on one line). Referenced types are sorted by name. Constants, default values and
//! comments are not part of the hash. `type_id` is the REP 2016 field type id: 1 for a
//! nested message, the primitive's id otherwise, plus 48 for a fixed array and 144 for
//! an unbounded sequence; `capacity` is an array's length.

use std::fmt;
use std::str::FromStr;

use sha2::{Digest, Sha256};

use super::{ElementType, FieldDescription, FieldType, MessageDescription, PrimitiveType};

/// `type_id` of a nested message field.
const TYPE_ID_NESTED: u8 = 1;
/// Added to the element's `type_id` for a fixed array.
const TYPE_ID_ARRAY_OFFSET: u8 = 48;
/// Added to the element's `type_id` for an unbounded sequence.
const TYPE_ID_SEQUENCE_OFFSET: u8 = 144;
/// Prefix of the text form.
const RIHS01_PREFIX: &str = "RIHS01_";

/// A RIHS01 type hash: the 32 bytes of SHA-256. Displays as `RIHS01_` and 64 lowercase hex
/// digits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct TypeHash(pub [u8; 32]);

impl TypeHash {
    /// SHA-256 of `json`.
    pub fn of_json(json: &str) -> Self {
        Self(Sha256::digest(json.as_bytes()).into())
    }
}

impl fmt::Display for TypeHash {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(RIHS01_PREFIX)?;
        self.0.iter().try_for_each(|byte| write!(f, "{byte:02x}"))
    }
}

/// Why a text is not a RIHS01 hash.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TypeHashParseError {
    /// The text does not start with `RIHS01_`.
    #[error("type hash does not start with RIHS01_")]
    MissingPrefix,
    /// Not 64 hex digits after the prefix.
    #[error("type hash needs 64 hex digits after RIHS01_")]
    InvalidDigits,
}

impl FromStr for TypeHash {
    type Err = TypeHashParseError;

    /// Parses `RIHS01_` and 64 hex digits (either case).
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let digits = text.strip_prefix(RIHS01_PREFIX).ok_or(TypeHashParseError::MissingPrefix)?;
        if digits.len() != 64 || !digits.is_ascii() {
            return Err(TypeHashParseError::InvalidDigits);
        }
        let mut bytes = [0u8; 32];
        for (byte, pair) in bytes.iter_mut().zip(digits.as_bytes().chunks_exact(2)) {
            // `pair` is two ASCII bytes (checked above), so it is valid UTF-8.
            let pair = std::str::from_utf8(pair).map_err(|_| TypeHashParseError::InvalidDigits)?;
            *byte = u8::from_str_radix(pair, 16).map_err(|_| TypeHashParseError::InvalidDigits)?;
        }
        Ok(Self(bytes))
    }
}

/// The canonical JSON of `description` and its dependencies (see the module docs).
pub(super) fn type_description_json(description: &MessageDescription) -> String {
    let mut referenced = description.dependencies();
    referenced.sort_by_key(|dependency| dependency.ros_name);
    let mut json = String::from("{\"type_description\": ");
    write_struct(&mut json, description);
    json.push_str(", \"referenced_type_descriptions\": [");
    for (index, dependency) in referenced.iter().enumerate() {
        if index > 0 {
            json.push_str(", ");
        }
        write_struct(&mut json, dependency);
    }
    json.push_str("]}");
    json
}

/// `{"type_name": ..., "fields": [...]}`. A type without fields gets the one `uint8`
/// placeholder field that rosidl gives empty messages.
fn write_struct(json: &mut String, description: &MessageDescription) {
    const PLACEHOLDER: [FieldDescription; 1] = [FieldDescription {
        name: "structure_needs_at_least_one_member",
        field_type: FieldType::Single(ElementType::Primitive(PrimitiveType::UInt8)),
    }];
    let fields: &[FieldDescription] = if description.fields.is_empty() { &PLACEHOLDER } else { description.fields };
    json.push_str("{\"type_name\": ");
    write_json_string(json, description.ros_name);
    json.push_str(", \"fields\": [");
    for (index, field) in fields.iter().enumerate() {
        if index > 0 {
            json.push_str(", ");
        }
        write_field(json, field);
    }
    json.push_str("]}");
}

fn write_field(json: &mut String, field: &FieldDescription) {
    let (offset, capacity) = match field.field_type {
        FieldType::Single(_) => (0, 0),
        FieldType::Array(_, len) => (TYPE_ID_ARRAY_OFFSET, len),
        FieldType::Sequence(_) => (TYPE_ID_SEQUENCE_OFFSET, 0),
    };
    let (element_id, nested_type_name) = match field.field_type.element() {
        ElementType::Primitive(primitive) => (primitive.type_id(), ""),
        ElementType::Message(nested) => (TYPE_ID_NESTED, nested.ros_name),
    };
    json.push_str("{\"name\": ");
    write_json_string(json, field.name);
    json.push_str(&format!(
        ", \"type\": {{\"type_id\": {}, \"capacity\": {capacity}, \"string_capacity\": 0, \"nested_type_name\": ",
        element_id + offset
    ));
    write_json_string(json, nested_type_name);
    json.push_str("}}");
}

/// A JSON string as Python's `json.dumps` writes it with `ensure_ascii=True`.
fn write_json_string(json: &mut String, text: &str) {
    json.push('"');
    for character in text.chars() {
        match character {
            '"' => json.push_str("\\\""),
            '\\' => json.push_str("\\\\"),
            '\n' => json.push_str("\\n"),
            '\r' => json.push_str("\\r"),
            '\t' => json.push_str("\\t"),
            '\u{08}' => json.push_str("\\b"),
            '\u{0C}' => json.push_str("\\f"),
            ' '..='\u{7f}' => json.push(character),
            _ => {
                let mut units = [0u16; 2];
                for unit in character.encode_utf16(&mut units) {
                    json.push_str(&format!("\\u{unit:04x}"));
                }
            }
        }
    }
    json.push('"');
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::RosMessage;
    use crate::msgs::builtin_interfaces::Time;
    use crate::msgs::geometry_msgs::{PointStamped, PolygonStamped, PoseArray, PoseStamped};
    use crate::msgs::visualization_msgs::MarkerArray;

    #[test]
    fn time_description_json_is_python_json_dumps_text() {
        assert_eq!(
            Time::DESCRIPTION.type_description_json(),
            "{\"type_description\": {\"type_name\": \"builtin_interfaces/msg/Time\", \"fields\": [\
             {\"name\": \"sec\", \"type\": {\"type_id\": 6, \"capacity\": 0, \"string_capacity\": 0, \"nested_type_name\": \"\"}}, \
             {\"name\": \"nanosec\", \"type\": {\"type_id\": 7, \"capacity\": 0, \"string_capacity\": 0, \"nested_type_name\": \"\"}}]}, \
             \"referenced_type_descriptions\": []}"
        );
    }

    /// The values in the project's ROS 2 notes (computed there with rosbags 0.11.9).
    #[test]
    fn hashes_match_the_recorded_values() {
        let cases = [
            (PoseStamped::DESCRIPTION, "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8"),
            (PoseArray::DESCRIPTION, "RIHS01_af0cc36d190e104d546d168d6b39df04fa4b4ccecf59cb4c9ed328d3d5004aa0"),
            (PolygonStamped::DESCRIPTION, "RIHS01_b7cf07932f1523d4b4088075945c1a0141f7cd21da87cc940fc61652e9138b46"),
            (PointStamped::DESCRIPTION, "RIHS01_4c0296af86e01e562e9e0405d138a01537247580076c58ea38d7923ac1045897"),
            (MarkerArray::DESCRIPTION, "RIHS01_86cb8800b6fb05b5eff1abd7a56f62a5641d3ae9a1c29e78e67e704f1d067dcf"),
        ];
        for (description, expected) in cases {
            assert_eq!(description.type_hash().to_string(), expected, "{}", description.ros_name);
        }
    }

    #[test]
    fn hash_text_round_trips() {
        let hash = PoseStamped::DESCRIPTION.type_hash();
        assert_eq!(hash.to_string().parse::<TypeHash>(), Ok(hash));
        assert_eq!("RIHS02_00".parse::<TypeHash>(), Err(TypeHashParseError::MissingPrefix));
        assert_eq!("RIHS01_abc".parse::<TypeHash>(), Err(TypeHashParseError::InvalidDigits));
        let not_hex = format!("RIHS01_{}", "g".repeat(64));
        assert_eq!(not_hex.parse::<TypeHash>(), Err(TypeHashParseError::InvalidDigits));
    }

    #[test]
    fn json_strings_escape_like_python() {
        let mut json = String::new();
        write_json_string(&mut json, "a\"b\\c\né😀");
        assert_eq!(json, "\"a\\\"b\\\\c\\n\\u00e9\\ud83d\\ude00\"");
    }
}
