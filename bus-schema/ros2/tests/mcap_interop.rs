//! An MCAP file from [`McapRecorder`] with every message type, read back by the PyPI
//! packages `mcap` and `mcap-ros2-support` (`tests/python/mcap_read.py`).
//!
//! Needs `python3` with `mcap`, `mcap-ros2-support` and `rosbags`; a missing one fails
//! the test with the command that installs it.

mod common;

use common::{Sample, SampleVisitor, run_python_checker, visit_samples};
use ros2_wire::mcap_recorder::{FileMetadata, McapRecorder};
use serde_json::{Value, json};

/// Writes each sample on its own topic and remembers what it wrote.
struct Record {
    recorder: McapRecorder,
    written: Vec<Value>,
}

impl SampleVisitor for Record {
    fn visit<T: Sample>(&mut self, message: &T) {
        let description = T::DESCRIPTION;
        let index = self.written.len();
        let topic = format!("/{}/{}/{index}", description.package(), description.type_name());
        // Two messages per channel: the channel and schema are reused.
        let channel = self.recorder.channel::<T>(&topic).unwrap();
        for repeat in 0..2u64 {
            let log_time_ns = 1_700_000_000_000_000_000 + 1_000 * index as u64 + repeat;
            self.recorder.write(&channel, log_time_ns, message).unwrap();
            self.written.push(json!({
                "topic": topic,
                "type": description.ros_name,
                "log_time_ns": log_time_ns,
                "value": serde_json::to_value(message).unwrap(),
            }));
        }
    }
}

#[test]
fn mcap_ros2_decodes_every_recorded_message() {
    let dir = tempfile::tempdir().unwrap();
    let mcap_path = dir.path().join("run.mcap");
    let metadata = FileMetadata {
        name: "run".into(),
        entries: [("scenario", "paper"), ("seed", "0"), ("note", "ünïcode")]
            .into_iter()
            .map(|(key, value)| (key.to_owned(), value.to_owned()))
            .collect(),
    };
    let mut record = Record { recorder: McapRecorder::create(&mcap_path, &metadata).unwrap(), written: Vec::new() };
    visit_samples(&mut record);
    record.recorder.finish().unwrap();

    let expected = json!({
        "metadata": { "name": metadata.name, "entries": metadata.entries },
        "messages": record.written,
    });
    let expected_path = dir.path().join("expected.json");
    std::fs::write(&expected_path, serde_json::to_vec(&expected).unwrap()).unwrap();
    let report = run_python_checker("mcap_read.py", &[&mcap_path, &expected_path]);
    assert!(report.starts_with(&format!("{} messages, 0 failures", record.written.len())), "{report}");
}
