//! The `ros2msg` schema text of MCAP's ROS 2 profile.

use std::fmt::Write as _;

use super::{ElementType, FieldType, MessageDescription};

/// The line between two definitions of a `ros2msg` schema: 80 `=`.
pub(super) const SEPARATOR: &str = "================================================================================";

/// This type's definition, then `SEPARATOR`, `MSG: package/Type` and the definition of each
/// dependency in depth-first order of first use.
pub(super) fn schema_text(description: &MessageDescription) -> String {
    let mut text = definition(description);
    for dependency in description.dependencies() {
        text.push_str(SEPARATOR);
        text.push('\n');
        text.push_str("MSG: ");
        text.push_str(&dependency.msg_file_name());
        text.push('\n');
        text.push_str(&definition(dependency));
    }
    text
}

/// One type's `.msg` lines: constants (`int32 ARROW=0`), then fields (`float64[36] covariance`),
/// each ending with a newline.
fn definition(description: &MessageDescription) -> String {
    let mut text = String::new();
    for constant in description.constants {
        // Writing to a String cannot fail.
        let _ = writeln!(text, "{} {}={}", constant.primitive.msg_name(), constant.name, constant.value);
    }
    for field in description.fields {
        let element = element_name(field.field_type.element());
        let _ = match field.field_type {
            FieldType::Single(_) => writeln!(text, "{element} {}", field.name),
            FieldType::Array(_, len) => writeln!(text, "{element}[{len}] {}", field.name),
            FieldType::Sequence(_) => writeln!(text, "{element}[] {}", field.name),
        };
    }
    text
}

fn element_name(element: ElementType) -> String {
    match element {
        ElementType::Primitive(primitive) => primitive.msg_name().to_owned(),
        ElementType::Message(nested) => nested.msg_file_name(),
    }
}

#[cfg(test)]
mod tests {
    use crate::RosMessage;
    use crate::msgs::geometry_msgs::{PoseStamped, PoseWithCovariance};

    #[test]
    fn pose_stamped_schema_lists_each_dependency_once() {
        let sep = super::SEPARATOR;
        let expected = format!(
            "std_msgs/Header header\ngeometry_msgs/Pose pose\n\
             {sep}\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
             {sep}\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n\
             {sep}\nMSG: geometry_msgs/Pose\ngeometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n\
             {sep}\nMSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n\
             {sep}\nMSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"
        );
        assert_eq!(PoseStamped::DESCRIPTION.ros2msg_schema(), expected);
        assert_eq!(sep.len(), 80);
    }

    #[test]
    fn fixed_array_is_written_with_its_length() {
        assert!(
            PoseWithCovariance::DESCRIPTION
                .ros2msg_schema()
                .starts_with("geometry_msgs/Pose pose\nfloat64[36] covariance\n")
        );
    }
}
