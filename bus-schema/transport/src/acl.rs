//! Who may say what over Zenoh: the router's access-control list, one rule per member.
//!
//! Identity over Zenoh is the member's TLS client certificate (mutual TLS); a claimed
//! id in a frame or the publisher id in an attachment is not one. The router lets every
//! member hear the whole swarm (subscribe, query, receive puts, replies and liveliness)
//! and lets it *speak* (put, declare a queryable, reply, hold a liveliness token) only
//! on its own topics, named by its certificate's common name:
//!
//! | common name | speaks on |
//! |---|---|
//! | `robot-<id>` | `cvt/<swarm>/robot/<id>` (poses, Join, Leave), `cvt/<swarm>/tile/**` (beacons) |
//! | `sensor-<id>` | `cvt/<swarm>/sensor/<id>` |
//! | `sensors` (one process or host for every sensor) | `cvt/<swarm>/sensor/*` |
//! | `observer` | `cvt/<swarm>/light` |
//!
//! and each on `cvt/<swarm>/alive/<name>`, its presence. Everything else is denied. So a
//! member with a valid certificate still cannot forge another member's poses, readings,
//! joins or leaves: the router drops them at ingress. A tile's topic has many speakers
//! (every robot in the tile), so a member can forge another robot's beacon there; a
//! beacon only makes its hearers subscribe to the robot's own topic, where poses come
//! from that robot alone, so a forged beacon costs a subscription, never a cell.
//! `deploy/make-certs.sh` writes the same list (its names follow the table above).

use bus_schema::topic::{SwarmName, Topic};

/// The topics (zenoh key expressions) the member named `common_name` speaks on, by the
/// table in the module docs; `None` for a name that follows none of its rows.
#[must_use]
pub fn speaks_on(swarm: &SwarmName, common_name: &str) -> Option<Vec<String>> {
    let id = |prefix: &str| common_name.strip_prefix(prefix).and_then(|n| n.parse::<u32>().ok());
    let mut keys = Vec::new();
    if let Some(r) = id("robot-") {
        keys.push(Topic::robot(swarm, r).as_str().to_owned());
        keys.push(format!("cvt/{swarm}/tile/**"));
    } else if let Some(s) = id("sensor-") {
        keys.push(Topic::sensor(swarm, s).as_str().to_owned());
    } else if common_name == "sensors" {
        keys.push(Topic::every_sensor(swarm));
    } else if common_name == "observer" {
        keys.push(Topic::light(swarm).as_str().to_owned());
    } else {
        return None;
    }
    keys.push(Topic::alive(swarm, common_name).ok()?.as_str().to_owned());
    Some(keys)
}

/// Why a list cannot be made.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AclError {
    /// A member's name follows no row of the table.
    #[error("member {0:?} is none of robot-<id>, sensor-<id>, sensors, observer")]
    UnknownMember(String),
}

/// The router's `access_control` section (JSON5) for `members`, by common name.
///
/// # Errors
/// [`AclError::UnknownMember`] for a name outside the table.
pub fn access_control_json5(swarm: &SwarmName, members: &[&str]) -> Result<String, AclError> {
    let hear_in = r#"["declare_subscriber", "query", "liveliness_query", "declare_liveliness_subscriber"]"#;
    let all = r#"["put", "delete", "declare_subscriber", "query", "reply", "declare_queryable", "liveliness_token", "liveliness_query", "declare_liveliness_subscriber"]"#;
    let speak = r#"["put", "delete", "declare_queryable", "reply", "liveliness_token"]"#;
    let everything = format!("cvt/{swarm}/**");
    let mut rules = vec![
        format!(
            r#"{{ id: "hear-in", messages: {hear_in}, flows: ["ingress"], permission: "allow", key_exprs: [{everything:?}] }}"#
        ),
        format!(
            r#"{{ id: "hear-out", messages: {all}, flows: ["egress"], permission: "allow", key_exprs: [{everything:?}] }}"#
        ),
    ];
    let mut subjects = vec![format!(r#"{{ id: "members", cert_common_names: {members:?} }}"#)];
    let mut policies = vec![r#"{ rules: ["hear-in", "hear-out"], subjects: ["members"] }"#.to_owned()];
    for (k, name) in members.iter().enumerate() {
        let keys = speaks_on(swarm, name).ok_or_else(|| AclError::UnknownMember((*name).to_owned()))?;
        rules.push(format!(
            r#"{{ id: "speak-{k}", messages: {speak}, flows: ["ingress"], permission: "allow", key_exprs: {keys:?} }}"#
        ));
        subjects.push(format!(r#"{{ id: "member-{k}", cert_common_names: [{name:?}] }}"#));
        policies.push(format!(r#"{{ rules: ["speak-{k}"], subjects: ["member-{k}"] }}"#));
    }
    Ok(format!(
        "access_control: {{\n  enabled: true,\n  default_permission: \"deny\",\n  rules: [\n    {}\n  ],\n  subjects: [\n    {}\n  ],\n  policies: [\n    {}\n  ],\n}}",
        rules.join(",\n    "),
        subjects.join(",\n    "),
        policies.join(",\n    ")
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_member_speaks_only_on_its_own_topics() {
        let s = SwarmName::new("lab").unwrap();
        assert_eq!(speaks_on(&s, "robot-3").unwrap(), ["cvt/lab/robot/3", "cvt/lab/tile/**", "cvt/lab/alive/robot-3"]);
        assert_eq!(speaks_on(&s, "sensor-0").unwrap(), ["cvt/lab/sensor/0", "cvt/lab/alive/sensor-0"]);
        assert_eq!(speaks_on(&s, "sensors").unwrap(), ["cvt/lab/sensor/*", "cvt/lab/alive/sensors"]);
        assert_eq!(speaks_on(&s, "observer").unwrap(), ["cvt/lab/light", "cvt/lab/alive/observer"]);
        assert_eq!(speaks_on(&s, "robot-x"), None);
        assert_eq!(access_control_json5(&s, &["robot-0", "intruder"]), Err(AclError::UnknownMember("intruder".into())));
        let acl = access_control_json5(&s, &["robot-0", "observer"]).unwrap();
        assert!(acl.contains(r#"key_exprs: ["cvt/lab/robot/0", "cvt/lab/tile/**", "cvt/lab/alive/robot-0"]"#), "{acl}");
    }
}
