//! Our CDR bytes, type hashes and schema texts against the PyPI package `rosbags`
//! (`tests/python/rosbags_cdr.py`, `tests/python/rosbags_types.py`).
//!
//! Needs `python3` with `rosbags` (and `numpy`, which it brings); a missing one fails the
//! test with the command that installs it.

mod common;

use std::collections::BTreeMap;

use common::{Sample, SampleVisitor, run_python_checker, visit_samples};
use ros2_wire::cdr;
use serde_json::{Value, json};

/// Collects each sample as `{"type", "value", "cdr_hex"}` and each type's metadata.
#[derive(Default)]
struct Collect {
    samples: Vec<Value>,
    types: BTreeMap<&'static str, Value>,
}

impl SampleVisitor for Collect {
    fn visit<T: Sample>(&mut self, message: &T) {
        let description = T::DESCRIPTION;
        let hex: String = cdr::encode(message).unwrap().iter().map(|byte| format!("{byte:02x}")).collect();
        self.samples.push(json!({
            "type": description.ros_name,
            "value": serde_json::to_value(message).unwrap(),
            "cdr_hex": hex,
        }));
        self.types.insert(
            description.ros_name,
            json!({
                "type": description.ros_name,
                "type_hash": description.type_hash().to_string(),
                "ros2msg": description.ros2msg_schema(),
            }),
        );
    }
}

fn collected() -> Collect {
    let mut collect = Collect::default();
    visit_samples(&mut collect);
    collect
}

#[test]
fn rosbags_serializes_every_sample_to_our_bytes() {
    let collect = collected();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("samples.json");
    std::fs::write(&path, serde_json::to_vec(&collect.samples).unwrap()).unwrap();
    let report = run_python_checker("rosbags_cdr.py", &[&path]);
    assert!(report.starts_with(&format!("{} samples, 0 failures", collect.samples.len())), "{report}");
}

#[test]
fn rosbags_computes_our_type_hashes_and_schema_texts() {
    let collect = collected();
    let types: Vec<&Value> = collect.types.values().collect();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("types.json");
    std::fs::write(&path, serde_json::to_vec(&types).unwrap()).unwrap();
    let report = run_python_checker("rosbags_types.py", &[&path]);
    assert!(report.starts_with(&format!("{} types, 0 failures", types.len())), "{report}");
}
