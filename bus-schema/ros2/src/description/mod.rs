//! Type metadata of a ROS 2 message: names, fields, constants, and what is derived from
//! them (the `ros2msg` schema text and the RIHS01 type hash).
//!
//! Each message type carries one static [`MessageDescription`] (its
//! [`RosMessage::DESCRIPTION`]), built by the `ros_message!` macro from the same field list
//! as its CDR code, so the wire and the metadata cannot drift apart.

mod ros2msg;
mod type_hash;

pub use type_hash::{TypeHash, TypeHashParseError};

use crate::cdr::{CdrRead, CdrWrite};

/// A ROS 2 message type: CDR encoding plus its static description.
pub trait RosMessage: CdrWrite + CdrRead {
    /// The type's fields, constants and name.
    const DESCRIPTION: MessageDescription;
}

/// The built-in ROS 2 field types this crate maps to Rust types.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PrimitiveType {
    /// `bool`, Rust `bool`.
    Bool,
    /// `int8`, Rust `i8`.
    Int8,
    /// `uint8`, Rust `u8`.
    UInt8,
    /// `int16`, Rust `i16`.
    Int16,
    /// `uint16`, Rust `u16`.
    UInt16,
    /// `int32`, Rust `i32`.
    Int32,
    /// `uint32`, Rust `u32`.
    UInt32,
    /// `int64`, Rust `i64`.
    Int64,
    /// `uint64`, Rust `u64`.
    UInt64,
    /// `float32`, Rust `f32`.
    Float32,
    /// `float64`, Rust `f64`.
    Float64,
    /// Unbounded `string`, Rust `String`.
    String,
}

impl PrimitiveType {
    /// The name used in `.msg` files (`float64`).
    pub const fn msg_name(self) -> &'static str {
        match self {
            Self::Bool => "bool",
            Self::Int8 => "int8",
            Self::UInt8 => "uint8",
            Self::Int16 => "int16",
            Self::UInt16 => "uint16",
            Self::Int32 => "int32",
            Self::UInt32 => "uint32",
            Self::Int64 => "int64",
            Self::UInt64 => "uint64",
            Self::Float32 => "float32",
            Self::Float64 => "float64",
            Self::String => "string",
        }
    }

    /// The `type_id` of a single field of this type in `type_description_interfaces/FieldType`
    /// (REP 2016). An array adds 48, an unbounded sequence 144.
    pub const fn type_id(self) -> u8 {
        match self {
            Self::Int8 => 2,
            Self::UInt8 => 3,
            Self::Int16 => 4,
            Self::UInt16 => 5,
            Self::Int32 => 6,
            Self::UInt32 => 7,
            Self::Int64 => 8,
            Self::UInt64 => 9,
            Self::Float32 => 10,
            Self::Float64 => 11,
            Self::Bool => 15,
            Self::String => 17,
        }
    }
}

/// What one field, array element or sequence element holds.
#[derive(Debug, Clone, Copy)]
pub enum ElementType {
    /// A built-in type.
    Primitive(PrimitiveType),
    /// A nested message.
    Message(&'static MessageDescription),
}

/// The shape of a field: one value, a fixed array or an unbounded sequence.
#[derive(Debug, Clone, Copy)]
pub enum FieldType {
    /// `T name`.
    Single(ElementType),
    /// `T[N] name`, a Rust `[T; N]`.
    Array(ElementType, usize),
    /// `T[] name`, a Rust `Vec<T>`.
    Sequence(ElementType),
}

impl FieldType {
    /// The element type, whatever the shape.
    pub const fn element(self) -> ElementType {
        match self {
            Self::Single(element) | Self::Array(element, _) | Self::Sequence(element) => element,
        }
    }
}

/// One field of a message.
#[derive(Debug, Clone, Copy)]
pub struct FieldDescription {
    /// Field name as in the `.msg` file.
    pub name: &'static str,
    /// Field type.
    pub field_type: FieldType,
}

/// One constant of a message (`int32 ARROW=0`).
#[derive(Debug, Clone, Copy)]
pub struct ConstantDescription {
    /// Constant name.
    pub name: &'static str,
    /// Constant type.
    pub primitive: PrimitiveType,
    /// Value as written in the `.msg` file.
    pub value: &'static str,
}

/// Static description of one message type.
#[derive(Debug, Clone, Copy)]
pub struct MessageDescription {
    /// Full ROS 2 name, `package/msg/Type`.
    pub ros_name: &'static str,
    /// Constants, in `.msg` order.
    pub constants: &'static [ConstantDescription],
    /// Fields, in `.msg` (and wire) order.
    pub fields: &'static [FieldDescription],
}

impl MessageDescription {
    /// The package, `geometry_msgs` for `geometry_msgs/msg/PoseStamped`.
    pub fn package(&self) -> &'static str {
        self.ros_name.split('/').next().unwrap_or(self.ros_name)
    }

    /// The bare type name, `PoseStamped` for `geometry_msgs/msg/PoseStamped`.
    pub fn type_name(&self) -> &'static str {
        self.ros_name.rsplit('/').next().unwrap_or(self.ros_name)
    }

    /// The short name used in `.msg` files and MCAP `MSG:` lines, `geometry_msgs/PoseStamped`.
    pub fn msg_file_name(&self) -> String {
        format!("{}/{}", self.package(), self.type_name())
    }

    /// The DDS type name that rmw implementations use on the wire.
    ///
    /// ```
    /// use ros2_wire::RosMessage;
    /// use ros2_wire::msgs::geometry_msgs::PoseStamped;
    ///
    /// assert_eq!(PoseStamped::DESCRIPTION.dds_name(), "geometry_msgs::msg::dds_::PoseStamped_");
    /// ```
    pub fn dds_name(&self) -> String {
        format!("{}::msg::dds_::{}_", self.package(), self.type_name())
    }

    /// The nested message types this one refers to, directly or not, each once, in
    /// depth-first order of first use (the order of the `MSG:` sections of
    /// [`Self::ros2msg_schema`]).
    pub fn dependencies(&self) -> Vec<&'static MessageDescription> {
        let mut found: Vec<&'static MessageDescription> = Vec::new();
        collect_dependencies(self, &mut found);
        found
    }

    /// The schema text of MCAP's `ros2msg` encoding: this type's definition, then each
    /// dependency after a line of 80 `=` and `MSG: package/Type`.
    ///
    /// Definitions list the constants then the fields, one per line, without comments
    /// (the form `rosbags` generates).
    pub fn ros2msg_schema(&self) -> String {
        ros2msg::schema_text(self)
    }

    /// The REP 2016 type description of this type and its dependencies as the canonical
    /// JSON text that the RIHS01 hash is taken over.
    pub fn type_description_json(&self) -> String {
        type_hash::type_description_json(self)
    }

    /// The RIHS01 type hash (REP 2016): SHA-256 of [`Self::type_description_json`].
    ///
    /// ```
    /// use ros2_wire::RosMessage;
    /// use ros2_wire::msgs::std_msgs::RosString;
    ///
    /// // The value rmw_zenoh's design document shows for std_msgs/msg/String.
    /// assert_eq!(
    ///     RosString::DESCRIPTION.type_hash().to_string(),
    ///     "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
    /// );
    /// ```
    pub fn type_hash(&self) -> TypeHash {
        TypeHash::of_json(&self.type_description_json())
    }
}

fn collect_dependencies(description: &MessageDescription, found: &mut Vec<&'static MessageDescription>) {
    for field in description.fields {
        if let ElementType::Message(nested) = field.field_type.element()
            && found.iter().all(|known| known.ros_name != nested.ros_name)
        {
            found.push(nested);
            collect_dependencies(nested, found);
        }
    }
}

/// A Rust type that can be a ROS field element: a primitive, `String` or a message.
pub trait RosElement {
    /// What the element is.
    const ELEMENT: ElementType;
}

/// A Rust type that can be a ROS field: an element, `[T; N]` or `Vec<T>` of elements.
pub trait RosField {
    /// The field's shape and element.
    const FIELD_TYPE: FieldType;
}

impl<T: RosElement> RosField for T {
    const FIELD_TYPE: FieldType = FieldType::Single(T::ELEMENT);
}

impl<T: RosElement> RosField for Vec<T> {
    const FIELD_TYPE: FieldType = FieldType::Sequence(T::ELEMENT);
}

impl<T: RosElement, const N: usize> RosField for [T; N] {
    const FIELD_TYPE: FieldType = FieldType::Array(T::ELEMENT, N);
}

macro_rules! impl_primitive_element {
    ($($rust:ty => $primitive:ident),* $(,)?) => {$(
        impl RosElement for $rust {
            const ELEMENT: ElementType = ElementType::Primitive(PrimitiveType::$primitive);
        }
    )*};
}

impl_primitive_element!(
    bool => Bool,
    i8 => Int8,
    u8 => UInt8,
    i16 => Int16,
    u16 => UInt16,
    i32 => Int32,
    u32 => UInt32,
    i64 => Int64,
    u64 => UInt64,
    f32 => Float32,
    f64 => Float64,
    String => String,
);

/// `name` without a leading `r#` (so the raw identifier `r#type` names the field `type`).
#[doc(hidden)]
pub const fn strip_raw_identifier(name: &'static str) -> &'static str {
    let bytes = name.as_bytes();
    if bytes.len() > 2 && bytes[0] == b'r' && bytes[1] == b'#' {
        let (_, rest) = bytes.split_at(2);
        match std::str::from_utf8(rest) {
            Ok(stripped) => stripped,
            Err(_) => name,
        }
    } else {
        name
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::geometry_msgs::{PoseStamped, PoseWithCovariance};
    use crate::msgs::visualization_msgs::{Marker, MarkerArray};

    #[test]
    fn names_split_into_package_and_type() {
        let description = PoseStamped::DESCRIPTION;
        assert_eq!(description.package(), "geometry_msgs");
        assert_eq!(description.type_name(), "PoseStamped");
        assert_eq!(description.msg_file_name(), "geometry_msgs/PoseStamped");
    }

    #[test]
    fn dependencies_are_depth_first_and_unique() {
        let names: Vec<_> = PoseStamped::DESCRIPTION.dependencies().iter().map(|d| d.ros_name).collect();
        assert_eq!(
            names,
            [
                "std_msgs/msg/Header",
                "builtin_interfaces/msg/Time",
                "geometry_msgs/msg/Pose",
                "geometry_msgs/msg/Point",
                "geometry_msgs/msg/Quaternion"
            ]
        );
        // MarkerArray reaches Header through Marker and through CompressedImage: listed once.
        let marker_array = MarkerArray::DESCRIPTION.dependencies();
        assert_eq!(marker_array.iter().filter(|d| d.ros_name == "std_msgs/msg/Header").count(), 1);
    }

    #[test]
    fn covariance_is_a_fixed_array_of_36() {
        let covariance = PoseWithCovariance::DESCRIPTION.fields[1];
        assert_eq!(covariance.name, "covariance");
        assert!(matches!(covariance.field_type, FieldType::Array(ElementType::Primitive(PrimitiveType::Float64), 36)));
    }

    #[test]
    fn raw_identifier_field_is_named_without_its_prefix() {
        assert!(Marker::DESCRIPTION.fields.iter().any(|field| field.name == "type"));
        assert_eq!(strip_raw_identifier("r#type"), "type");
        assert_eq!(strip_raw_identifier("r"), "r");
        assert_eq!(strip_raw_identifier("frame_id"), "frame_id");
    }
}
