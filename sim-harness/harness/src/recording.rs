//! `run.mcap`: a run's records as ROS 2 messages (CDR, `ros2msg` schemas in the file), for
//! Foxglove, Lichtblick, the Rerun viewer, `ros2 bag` and Python readers; no ROS install
//! is needed to read it. Written beside `summary.json` by every run that writes records
//! (in-process, multi-process, `observe`, and `compare` once per mode).
//!
//! Message times are the run's own time base: seconds since the run's start (simulated
//! body time in-process and in sync runs; the observer's clock in async multi-process
//! runs), as nanoseconds from 0. The file's `run` metadata names the scenario, seed,
//! mode, transport and that time base.
//!
//! | topic | type | when |
//! |---|---|---|
//! | `/swarm/poses` | `geometry_msgs/msg/PoseArray` | each retarget, robots in id order (`frame_id` is `world;robots=<ids>`) |
//! | `/robot_<id>/pose` | `geometry_msgs/msg/PoseStamped` | every step of the trace |
//! | `/swarm/cells` | `visualization_msgs/msg/MarkerArray` | each retarget whose cells were recorded (runs of up to 1,000 robots; a multi-process run's cells are rebuilt from the recorded poses): a closed `LINE_STRIP` per cell (namespace `cells`) and a `SPHERE` per centroid (namespace `centroids`), marker id = robot id; `DELETE` for a robot gone since the last one |
//! | `/light/true`, `/light/estimate` | `geometry_msgs/msg/PointStamped` | each retarget (the estimate once there is one) |
//! | `/sensor_<id>/illuminance` | `sensor_msgs/msg/Illuminance` | each reading (the paper's dimensionless `i(q)` in the `illuminance` field; `frame_id` is `sensor_<id>`) |
//! | `/sensors` | `visualization_msgs/msg/MarkerArray` | once, at 0: a `CUBE` per sensor (namespace `sensors`, marker id = sensor id) |
//! | `/region` | `geometry_msgs/msg/PolygonStamped` | once, at 0 |
//! | `/metrics/cost_h`, `/metrics/max_centroid_residual`, `/metrics/tracking_error` | `std_msgs/msg/Float64` | each retarget |
//!
//! Frame: `world` (the region's coordinates, metres, z = 0). Every channel carries
//! rosbag2's `offered_qos_profiles` and `topic_type_hash` metadata; `/region` and
//! `/sensors` are offered transient local (latched), the rest as `rclcpp::QoS(10)`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use anyhow::Context;
use robot::geometry::Point;
use ros2_wire::mcap_recorder::{FileMetadata, McapRecorder, RECORDED_QOS};
use ros2_wire::msgs::geometry_msgs::{
    Point as RosPoint, Point32, PointStamped, Polygon, PolygonStamped, Pose, PoseArray, PoseStamped, Quaternion,
    Vector3,
};
use ros2_wire::msgs::sensor_msgs::Illuminance;
use ros2_wire::msgs::std_msgs::{ColorRGBA, Float64, Header};
use ros2_wire::msgs::visualization_msgs::{Marker, MarkerArray};
use ros2_wire::rmw_zenoh::{Durability, QosProfile};

use crate::report::Summary;
use crate::scenario::Scenario;
use crate::sim::Simulation;

/// The frame every message is in.
pub const FRAME: &str = ros2_wire::WORLD_FRAME;

/// The file's name in a run's folder.
pub const FILE: &str = "run.mcap";

use crate::sim::instant_ns as ns;

fn header(t_s: f64, frame_id: &str) -> Header {
    Header::at(ns(t_s), frame_id)
}

fn point(p: Point) -> RosPoint {
    RosPoint { x: p.x, y: p.y, z: 0.0 }
}

fn pose_at(x: f64, y: f64, vx: f64, vy: f64) -> Pose {
    Pose { position: RosPoint { x, y, z: 0.0 }, orientation: Quaternion::facing(vx, vy) }
}

/// Robot `robot`'s marker in `namespace` at `t_s`, doing `action`; the rest default.
fn marker(t_s: f64, namespace: &str, robot: u32, action: i32) -> Marker {
    Marker { header: header(t_s, FRAME), ns: namespace.into(), id: robot as i32, action, ..Marker::default() }
}

fn colour(robot: u32, alpha: f32) -> ColorRGBA {
    // A fixed hue per robot (golden-angle steps), full saturation.
    let h = (robot as f32 * 137.508).rem_euclid(360.0) / 60.0;
    let x = 1.0 - (h.rem_euclid(2.0) - 1.0).abs();
    let (r, g, b) = match h as u32 {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        3 => (0.0, x, 1.0),
        4 => (x, 0.0, 1.0),
        _ => (1.0, 0.0, x),
    };
    ColorRGBA { r, g, b, a: alpha }
}

/// Writes `dir/run.mcap` for `sim` (atomically: a temporary file, then a rename).
///
/// # Errors
/// I/O and encoding errors.
pub fn write_run_mcap(dir: &Path, scenario: &Scenario, summary: &Summary, sim: &Simulation) -> anyhow::Result<()> {
    let path = dir.join(FILE);
    let tmp = dir.join(format!(".{FILE}.tmp"));
    // How long the recording takes is a figure of docs/recordings.md, logged at info.
    #[allow(clippy::disallowed_methods)]
    let started = std::time::Instant::now();
    let entries: BTreeMap<String, String> = [
        ("scenario", summary.scenario.clone()),
        ("seed", summary.seed.to_string()),
        ("mode", summary.mode.as_str().to_owned()),
        ("transport", summary.transport.clone()),
        ("robots", summary.robots.to_string()),
        ("frame", FRAME.to_owned()),
        ("time_base", "seconds since the run's start (sync and in-process: body time), as nanoseconds".to_owned()),
        ("partial", summary.partial.to_string()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_owned(), v))
    .collect();
    let mut rec = McapRecorder::create(&tmp, &FileMetadata { name: "run".into(), entries })
        .with_context(|| format!("creating {}", tmp.display()))?;

    let latched = QosProfile { durability: Durability::TransientLocal, depth: 1, ..RECORDED_QOS };
    let region = rec.channel_with_qos::<PolygonStamped>("/region", &latched)?;
    let [x0, y0, x1, y1] = scenario.file.parameters.region;
    let corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)];
    let polygon =
        Polygon { points: corners.iter().map(|&(x, y)| Point32 { x: x as f32, y: y as f32, z: 0.0 }).collect() };
    rec.write(&region, 0, &PolygonStamped { header: header(0.0, FRAME), polygon })?;

    // The sensors where they stand, then every reading on the sensor's own topic.
    let sensors = rec.channel_with_qos::<MarkerArray>("/sensors", &latched)?;
    let markers = (scenario.sensors.iter().enumerate())
        .map(|(id, &p)| Marker {
            r#type: Marker::CUBE,
            pose: Pose { position: point(p), orientation: Quaternion::IDENTITY },
            scale: Vector3 { x: 0.02, y: 0.02, z: 0.02 },
            color: ColorRGBA { r: 0.4, g: 0.4, b: 0.4, a: 1.0 },
            ..marker(0.0, "sensors", id as u32, Marker::ADD)
        })
        .collect();
    rec.write(&sensors, 0, &MarkerArray { markers })?;
    let mut sensor_topics = BTreeMap::new();
    for r in &sim.readings {
        let channel = match sensor_topics.entry(r.sensor) {
            std::collections::btree_map::Entry::Occupied(e) => e.into_mut(),
            std::collections::btree_map::Entry::Vacant(e) => {
                e.insert(rec.channel::<Illuminance>(&format!("/sensor_{}/illuminance", r.sensor))?)
            }
        };
        let msg = Illuminance {
            header: header(r.t_s, &format!("sensor_{}", r.sensor)),
            illuminance: r.intensity,
            variance: 0.0,
        };
        rec.write(channel, ns(r.t_s), &msg)?;
    }

    // Every step of every robot, on the robot's own topic.
    let mut robot_topics = BTreeMap::new();
    for s in &sim.steps {
        let channel = match robot_topics.entry(s.robot) {
            std::collections::btree_map::Entry::Occupied(e) => e.into_mut(),
            std::collections::btree_map::Entry::Vacant(e) => {
                e.insert(rec.channel::<PoseStamped>(&format!("/robot_{}/pose", s.robot))?)
            }
        };
        let msg = PoseStamped { header: header(s.t_s, FRAME), pose: pose_at(s.x, s.y, s.vx, s.vy) };
        rec.write(channel, ns(s.t_s), &msg)?;
    }

    // Each retarget: the swarm's poses (from the trace at the retarget's time).
    let poses = rec.channel::<PoseArray>("/swarm/poses")?;
    let at_retarget = sim.steps_at_retargets();
    for (t, steps) in &at_retarget {
        let ids: Vec<String> = steps.iter().map(|s| s.robot.to_string()).collect();
        let t_s = *t as f64 / 1e9;
        let array = PoseArray {
            header: header(t_s, &format!("{FRAME};robots={}", ids.join(","))),
            poses: steps.iter().map(|s| pose_at(s.x, s.y, s.vx, s.vy)).collect(),
        };
        rec.write(&poses, *t, &array)?;
    }

    // Each retarget whose cells were recorded: the cells with their centroids.
    let cells = rec.channel::<MarkerArray>("/swarm/cells")?;
    let mut shown: BTreeSet<u32> = BTreeSet::new();
    let mut k = 0;
    while k < sim.cells.len() {
        let t = sim.cells[k].t_s;
        let end = sim.cells[k..].iter().position(|c| c.t_s != t).map_or(sim.cells.len(), |n| k + n);
        let round = &sim.cells[k..end];
        let now: BTreeSet<u32> = round.iter().map(|c| c.robot).collect();
        let mut markers = Vec::with_capacity(2 * round.len());
        for c in round {
            let mut outline: Vec<RosPoint> = c.cell.iter().map(|&p| point(p)).collect();
            if let Some(&first) = outline.first() {
                outline.push(first);
            }
            markers.push(Marker {
                r#type: Marker::LINE_STRIP,
                pose: Pose::default(),
                scale: Vector3 { x: 0.003, y: 0.0, z: 0.0 },
                color: colour(c.robot, 1.0),
                points: outline,
                ..marker(t, "cells", c.robot, Marker::ADD)
            });
            markers.push(Marker {
                r#type: Marker::SPHERE,
                pose: Pose { position: point(c.target), orientation: Quaternion::IDENTITY },
                scale: Vector3 { x: 0.015, y: 0.015, z: 0.015 },
                color: colour(c.robot, 0.8),
                ..marker(t, "centroids", c.robot, Marker::ADD)
            });
        }
        for gone in shown.difference(&now) {
            for namespace in ["cells", "centroids"] {
                markers.push(marker(t, namespace, *gone, Marker::DELETE));
            }
        }
        rec.write(&cells, ns(t), &MarkerArray { markers })?;
        shown = now;
        k = end;
    }

    // Each retarget: the light, its estimate and the metrics.
    let light = rec.channel::<PointStamped>("/light/true")?;
    let estimate = rec.channel::<PointStamped>("/light/estimate")?;
    let cost = rec.channel::<Float64>("/metrics/cost_h")?;
    let residual = rec.channel::<Float64>("/metrics/max_centroid_residual")?;
    let tracking = rec.channel::<Float64>("/metrics/tracking_error")?;
    for r in &sim.rounds {
        let t = ns(r.t_s);
        rec.write(
            &light,
            t,
            &PointStamped { header: header(r.t_s, FRAME), point: RosPoint { x: r.light_x, y: r.light_y, z: 0.0 } },
        )?;
        if r.estimate_x.is_finite() && r.estimate_y.is_finite() {
            let p = RosPoint { x: r.estimate_x, y: r.estimate_y, z: 0.0 };
            rec.write(&estimate, t, &PointStamped { header: header(r.t_s, FRAME), point: p })?;
        }
        rec.write(&cost, t, &Float64 { data: r.cost_h })?;
        rec.write(&residual, t, &Float64 { data: r.max_centroid_residual })?;
        rec.write(&tracking, t, &Float64 { data: r.tracking_error })?;
    }
    rec.finish()?;
    std::fs::rename(&tmp, &path).with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
    let bytes = std::fs::metadata(&path).map_or(0, |m| m.len());
    tracing::info!(bytes, steps = sim.steps.len(), seconds = started.elapsed().as_secs_f64(), "run.mcap written");
    Ok(())
}
