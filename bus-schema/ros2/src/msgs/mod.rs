//! Typed ROS 2 (Jazzy) messages, one module per ROS package.
//!
//! Field names, order and types are those of the Jazzy `.msg` files (as the `rosbags`
//! Jazzy typestore lists them); serde names are the ROS field names. Each type is one
//! `ros_message!` invocation, which writes the struct, its [`CdrWrite`](crate::cdr::CdrWrite)
//! and [`CdrRead`](crate::cdr::CdrRead) impls and its
//! [`RosMessage::DESCRIPTION`](crate::RosMessage::DESCRIPTION) from the one field list.
//! Adding a type is one more invocation in its package's module.

/// Defines a ROS message struct with its CDR impls and description.
///
/// ```text
/// ros_message! {
///     /// Docs.
///     #[derive(Default)]
///     "pkg/msg/Type" => pub struct Type {
///         /// Field docs.
///         pub field: FieldRustType,
///     }
///     constants {
///         /// Constant docs.
///         NAME: i32 = 0;
///     }
/// }
/// ```
///
/// Field types are primitives, `String`, `Vec<T>`, `[T; N]` or other message types.
/// Struct fields are read and written in the order listed (Rust evaluates struct
/// expression fields in source order).
macro_rules! ros_message {
    (
        $(#[$attr:meta])*
        $ros_name:literal => pub struct $name:ident {
            $( $(#[$field_attr:meta])* pub $field:ident : $ty:ty ),* $(,)?
        }
        $( constants {
            $( $(#[$const_attr:meta])* $const_name:ident : $const_ty:ty = $const_value:expr ; )*
        } )?
    ) => {
        $(#[$attr])*
        #[derive(Debug, Clone, PartialEq, ::serde::Serialize, ::serde::Deserialize)]
        pub struct $name {
            $( $(#[$field_attr])* pub $field: $ty, )*
        }

        $( impl $name {
            $( $(#[$const_attr])* pub const $const_name: $const_ty = $const_value; )*
        } )?

        impl $crate::cdr::CdrWrite for $name {
            fn write_cdr(&self, writer: &mut $crate::cdr::CdrWriter) -> Result<(), $crate::cdr::CdrEncodeError> {
                $( $crate::cdr::CdrWrite::write_cdr(&self.$field, writer)?; )*
                Ok(())
            }
        }

        impl $crate::cdr::CdrRead for $name {
            const MIN_ENCODED_SIZE: usize = 0 $( + <$ty as $crate::cdr::CdrRead>::MIN_ENCODED_SIZE )*;

            fn read_cdr(reader: &mut $crate::cdr::CdrReader<'_>) -> Result<Self, $crate::cdr::CdrDecodeError> {
                Ok(Self { $( $field: <$ty as $crate::cdr::CdrRead>::read_cdr(reader)?, )* })
            }
        }

        impl $crate::description::RosElement for $name {
            const ELEMENT: $crate::description::ElementType =
                $crate::description::ElementType::Message(&<$name as $crate::RosMessage>::DESCRIPTION);
        }

        impl $crate::RosMessage for $name {
            const DESCRIPTION: $crate::description::MessageDescription = $crate::description::MessageDescription {
                ros_name: $ros_name,
                constants: &[ $( $( $crate::description::ConstantDescription {
                    name: stringify!($const_name),
                    primitive: $crate::msgs::primitive_of(
                        <$const_ty as $crate::description::RosElement>::ELEMENT,
                    ),
                    value: stringify!($const_value),
                }, )* )? ],
                fields: &[ $( $crate::description::FieldDescription {
                    name: $crate::description::strip_raw_identifier(stringify!($field)),
                    field_type: <$ty as $crate::description::RosField>::FIELD_TYPE,
                }, )* ],
            };
        }
    };
}

pub mod builtin_interfaces;
pub mod geometry_msgs;
pub mod nav_msgs;
pub mod sensor_msgs;
pub mod std_msgs;
pub mod visualization_msgs;

mod fixed_array_serde;

use crate::description::{ElementType, PrimitiveType};

/// The primitive of a constant's type. Only evaluated in `const` items: a message type
/// there stops the build, not the program.
#[doc(hidden)]
pub const fn primitive_of(element: ElementType) -> PrimitiveType {
    match element {
        ElementType::Primitive(primitive) => primitive,
        ElementType::Message(_) => panic!("a ROS constant has a primitive type"),
    }
}
