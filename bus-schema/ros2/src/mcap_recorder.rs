//! [`McapRecorder`]: writes typed ROS 2 messages to an MCAP file (profile `ros2`, schemas
//! `ros2msg`, messages `cdr`), the format of rosbag2 and of Foxglove, Lichtblick and Rerun.
//!
//! Files are chunked (4 MiB before compression), each chunk compressed with zstd on the
//! writing thread: zstd's worker threads take a lock for every write, and a recording's
//! writes are single messages of tens of bytes.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{self, BufWriter, Seek, Write};
use std::marker::PhantomData;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::RosMessage;
use crate::cdr::{self, CdrEncodeError};
use crate::rmw_zenoh::QosProfile;

/// MCAP profile of ROS 2 recordings.
pub const PROFILE: &str = "ros2";
/// MCAP schema encoding of `.msg` text.
pub const SCHEMA_ENCODING: &str = "ros2msg";
/// MCAP message encoding of CDR payloads.
pub const MESSAGE_ENCODING: &str = "cdr";
/// Channel metadata key of the offered QoS profiles (rosbag2's YAML).
pub const OFFERED_QOS_KEY: &str = "offered_qos_profiles";
/// Channel metadata key of the channel type's RIHS01 hash (rosbag2 Jazzy and later).
pub const TYPE_HASH_KEY: &str = "topic_type_hash";
/// The QoS [`McapRecorder::channel`] records: `rclcpp::QoS(10)` as rmw_zenoh completes it
/// (reliable, volatile, keep last 10, infinite durations, automatic liveliness).
pub const RECORDED_QOS: QosProfile = QosProfile { depth: 10, ..QosProfile::RMW_ZENOH_DEFAULT };
/// The `library` field of the MCAP header.
const LIBRARY: &str = concat!("ros2-wire ", env!("CARGO_PKG_VERSION"));

/// A chunk's size before compression.
const CHUNK_SIZE: u64 = 4 << 20;

/// Gives each recorder an id so a channel handle from another recorder is refused.
static NEXT_RECORDER_ID: AtomicU64 = AtomicU64::new(0);

/// The file's metadata record: a name and key/value strings.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct FileMetadata {
    /// Record name (`run`).
    pub name: String,
    /// Key/value pairs, written in key order.
    pub entries: BTreeMap<String, String>,
}

/// Why recording failed.
#[derive(Debug, thiserror::Error)]
pub enum McapRecordError {
    /// The file could not be created, written or flushed.
    #[error("MCAP file I/O failed: {0}")]
    Io(#[from] io::Error),
    /// The MCAP writer refused a record.
    #[error("MCAP writer failed: {0}")]
    Mcap(#[from] mcap::McapError),
    /// The message could not be CDR encoded.
    #[error("CDR encoding failed: {0}")]
    Encode(#[from] CdrEncodeError),
    /// The channel handle belongs to another recorder.
    #[error("channel {topic:?} belongs to another recorder")]
    ForeignChannel {
        /// The channel's topic.
        topic: String,
    },
}

/// A typed channel of one recorder: messages of type `T` on one topic.
#[derive(Debug)]
pub struct McapChannel<T> {
    recorder_id: u64,
    channel_id: u16,
    topic: String,
    message_type: PhantomData<fn(&T)>,
}

impl<T> McapChannel<T> {
    /// The topic.
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// The MCAP channel id.
    pub fn channel_id(&self) -> u16 {
        self.channel_id
    }
}

/// Writes one MCAP file.
///
/// ```
/// use ros2_wire::mcap_recorder::{FileMetadata, McapRecorder};
/// use ros2_wire::msgs::std_msgs::Float64;
///
/// let dir = tempfile::tempdir().unwrap();
/// let metadata = FileMetadata { name: "run".into(), entries: [("seed".into(), "0".into())].into() };
/// let mut recorder = McapRecorder::create(dir.path().join("run.mcap"), &metadata).unwrap();
/// let channel = recorder.channel::<Float64>("/cost").unwrap();
/// recorder.write(&channel, 1_000_000_000, &Float64 { data: 0.5 }).unwrap();
/// recorder.finish().unwrap();
/// ```
pub struct McapRecorder<W: Write + Seek = PositionedFile> {
    writer: mcap::Writer<W>,
    recorder_id: u64,
    /// Schema id and type hash text per ROS type name: each schema is written, and each
    /// hash computed, once (a 10,000-robot run has as many pose channels).
    schema_ids: HashMap<&'static str, (u16, String)>,
    /// Messages written so far per channel id (the next MCAP `sequence`).
    sequences: HashMap<u16, u32>,
    /// Reused CDR buffer.
    payload: Vec<u8>,
}

impl McapRecorder<PositionedFile> {
    /// Creates (or truncates) the file at `path` and writes the header and `metadata`.
    ///
    /// # Errors
    /// [`McapRecordError::Io`] if the file cannot be created, [`McapRecordError::Mcap`] if a
    /// record cannot be written.
    pub fn create(path: impl AsRef<Path>, metadata: &FileMetadata) -> Result<Self, McapRecordError> {
        Self::new(PositionedFile::new(File::create(path)?), metadata)
    }
}

/// A buffered file that keeps its own position, so asking for it costs nothing.
///
/// The MCAP writer asks for the stream's position before each message index it writes
/// at the end of a chunk (one per channel in the chunk); on a `BufWriter<File>` every
/// such question is a flush and an `lseek`. A run recording 10,000 robots' poses on a
/// topic each made two system calls per recorded pose that way.
#[derive(Debug)]
pub struct PositionedFile {
    file: BufWriter<File>,
    position: u64,
}

impl PositionedFile {
    /// Buffers writes to `file`, which is at its start (as [`File::create`] leaves it).
    pub fn new(file: File) -> Self {
        Self { file: BufWriter::with_capacity(1 << 20, file), position: 0 }
    }
}

impl Write for PositionedFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.file.write(buf)?;
        self.position += n as u64;
        Ok(n)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.file.flush()
    }
}

impl Seek for PositionedFile {
    fn seek(&mut self, to: io::SeekFrom) -> io::Result<u64> {
        if to == io::SeekFrom::Current(0) {
            return Ok(self.position);
        }
        self.position = self.file.seek(to)?;
        Ok(self.position)
    }

    fn stream_position(&mut self) -> io::Result<u64> {
        Ok(self.position)
    }
}

impl<W: Write + Seek> McapRecorder<W> {
    /// Starts an MCAP stream on `writer` (a file, or an `io::Cursor<Vec<u8>>`) and writes
    /// the header and `metadata`.
    ///
    /// # Errors
    /// [`McapRecordError::Mcap`] if a record cannot be written.
    pub fn new(writer: W, metadata: &FileMetadata) -> Result<Self, McapRecordError> {
        let mut writer = mcap::WriteOptions::new()
            .profile(PROFILE)
            .library(LIBRARY)
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(CHUNK_SIZE))
            .compression_threads(0)
            .create(writer)?;
        writer.write_metadata(&mcap::records::Metadata {
            name: metadata.name.clone(),
            metadata: metadata.entries.clone(),
        })?;
        Ok(Self {
            writer,
            recorder_id: NEXT_RECORDER_ID.fetch_add(1, Ordering::Relaxed),
            schema_ids: HashMap::new(),
            sequences: HashMap::new(),
            payload: Vec::new(),
        })
    }

    /// A channel for messages of type `T` on `topic`. The type's `ros2msg` schema is
    /// written the first time the type is used; asking twice for the same topic and type
    /// gives the same MCAP channel.
    ///
    /// # Errors
    /// [`McapRecordError::Mcap`] if a record cannot be written.
    pub fn channel<T: RosMessage>(&mut self, topic: &str) -> Result<McapChannel<T>, McapRecordError> {
        self.channel_with_qos(topic, &RECORDED_QOS)
    }

    /// [`Self::channel`] with the QoS the channel says it was offered with (for example
    /// transient local for a topic written once, so a player latches it).
    ///
    /// Like rosbag2, each channel's metadata holds `offered_qos_profiles` (rosbag2's YAML,
    /// [`QosProfile::rosbag2_yaml`]) and `topic_type_hash` (the RIHS01 hash of `T`).
    ///
    /// # Errors
    /// [`McapRecordError::Mcap`] if a record cannot be written.
    pub fn channel_with_qos<T: RosMessage>(
        &mut self,
        topic: &str,
        qos: &QosProfile,
    ) -> Result<McapChannel<T>, McapRecordError> {
        let description = &T::DESCRIPTION;
        let (schema_id, type_hash) = match self.schema_ids.get(description.ros_name) {
            Some((id, hash)) => (*id, hash.clone()),
            None => {
                let schema = description.ros2msg_schema();
                let id = self.writer.add_schema(description.ros_name, SCHEMA_ENCODING, schema.as_bytes())?;
                let hash = description.type_hash().to_string();
                self.schema_ids.insert(description.ros_name, (id, hash.clone()));
                (id, hash)
            }
        };
        let metadata =
            BTreeMap::from([(OFFERED_QOS_KEY.to_owned(), qos.rosbag2_yaml()), (TYPE_HASH_KEY.to_owned(), type_hash)]);
        let channel_id = self.writer.add_channel(schema_id, topic, MESSAGE_ENCODING, &metadata)?;
        Ok(McapChannel {
            recorder_id: self.recorder_id,
            channel_id,
            topic: topic.to_owned(),
            message_type: PhantomData,
        })
    }

    /// Writes `message` on `channel`, logged (and published) at `log_time_ns`, ns since the
    /// Unix epoch (or since the start of a simulated run).
    ///
    /// # Errors
    /// [`McapRecordError::ForeignChannel`] for a channel of another recorder,
    /// [`McapRecordError::Encode`] or [`McapRecordError::Mcap`] otherwise.
    pub fn write<T: RosMessage>(
        &mut self,
        channel: &McapChannel<T>,
        log_time_ns: u64,
        message: &T,
    ) -> Result<(), McapRecordError> {
        if channel.recorder_id != self.recorder_id {
            return Err(McapRecordError::ForeignChannel { topic: channel.topic.clone() });
        }
        cdr::encode_into(message, &mut self.payload)?;
        let sequence = self.sequences.entry(channel.channel_id).or_insert(0);
        let header = mcap::records::MessageHeader {
            channel_id: channel.channel_id,
            sequence: *sequence,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        *sequence = sequence.wrapping_add(1);
        self.writer.write_to_known_channel(&header, &self.payload)?;
        Ok(())
    }

    /// Writes the summary and footer, flushes, and returns the underlying writer.
    ///
    /// Dropping a recorder without calling this still finishes the file, but errors are
    /// then lost.
    ///
    /// # Errors
    /// [`McapRecordError::Mcap`] or [`McapRecordError::Io`].
    pub fn finish(mut self) -> Result<W, McapRecordError> {
        self.writer.finish()?;
        let mut inner = self.writer.into_inner();
        inner.flush()?;
        Ok(inner)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::geometry_msgs::{Point, PointStamped};
    use crate::msgs::std_msgs::Float64;
    use std::io::Cursor;

    fn metadata() -> FileMetadata {
        FileMetadata { name: "run".into(), entries: [("scenario".to_owned(), "paper".to_owned())].into() }
    }

    #[test]
    fn schema_is_written_once_per_type() {
        let mut recorder = McapRecorder::new(Cursor::new(Vec::new()), &metadata()).unwrap();
        let a = recorder.channel::<Float64>("/a").unwrap();
        let b = recorder.channel::<Float64>("/b").unwrap();
        let c = recorder.channel::<PointStamped>("/c").unwrap();
        assert_eq!(recorder.schema_ids.len(), 2);
        assert_ne!(a.channel_id(), b.channel_id());
        let again = recorder.channel::<Float64>("/a").unwrap();
        assert_eq!(again.channel_id(), a.channel_id());
        recorder.write(&a, 1, &Float64 { data: 1.0 }).unwrap();
        recorder.write(&c, 2, &PointStamped { point: Point { x: 1.0, y: 2.0, z: 3.0 }, ..Default::default() }).unwrap();
        let bytes = recorder.finish().unwrap().into_inner();
        // MCAP magic at both ends.
        assert_eq!(&bytes[..8], b"\x89MCAP0\r\n");
        assert_eq!(&bytes[bytes.len() - 8..], b"\x89MCAP0\r\n");
    }

    #[test]
    fn every_channel_carries_its_qos_and_type_hash_like_rosbag2() {
        let mut recorder = McapRecorder::new(Cursor::new(Vec::new()), &metadata()).unwrap();
        let latched = QosProfile { durability: crate::rmw_zenoh::Durability::TransientLocal, ..RECORDED_QOS };
        let a = recorder.channel::<Float64>("/a").unwrap();
        let b = recorder.channel_with_qos::<PointStamped>("/b", &latched).unwrap();
        recorder.write(&a, 1, &Float64 { data: 1.0 }).unwrap();
        recorder.write(&b, 2, &PointStamped::default()).unwrap();
        let bytes = recorder.finish().unwrap().into_inner();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let by_topic = |topic: &str| summary.channels.values().find(|c| c.topic == topic).unwrap().clone();
        let (a, b) = (by_topic("/a"), by_topic("/b"));
        assert_eq!(a.metadata[TYPE_HASH_KEY], Float64::DESCRIPTION.type_hash().to_string());
        assert_eq!(b.metadata[TYPE_HASH_KEY], PointStamped::DESCRIPTION.type_hash().to_string());
        assert_eq!(a.metadata[OFFERED_QOS_KEY], RECORDED_QOS.rosbag2_yaml());
        // Transient local is durability 1.
        assert!(b.metadata[OFFERED_QOS_KEY].contains("\n  durability: 1\n"), "{}", b.metadata[OFFERED_QOS_KEY]);
    }

    /// Records `channels` topics of `per_channel` points each, round-robin (as a run's
    /// robots' poses are).
    fn record_points<W: Write + Seek>(recorder: &mut McapRecorder<W>, channels: u32, per_channel: u32) {
        let topics: Vec<_> =
            (0..channels).map(|c| recorder.channel::<PointStamped>(&format!("/robot_{c}/point")).unwrap()).collect();
        for k in 0..per_channel {
            for (c, topic) in topics.iter().enumerate() {
                let point = Point { x: f64::from(k), y: c as f64, z: f64::from(k) * 0.5 };
                recorder.write(topic, u64::from(k) * 1_000, &PointStamped { point, ..Default::default() }).unwrap();
            }
        }
    }

    /// The file recorder knows its position without asking the file: what it writes must
    /// be byte for byte what a recorder into memory writes, over several chunks each
    /// ending in a message index per channel.
    #[test]
    fn a_file_recording_is_byte_for_byte_the_recording_in_memory() {
        // About 80 bytes a point: three chunks.
        let (channels, per_channel) = (300, (3 * CHUNK_SIZE / 80 / 300) as u32);
        let mut in_memory = McapRecorder::new(Cursor::new(Vec::new()), &metadata()).unwrap();
        record_points(&mut in_memory, channels, per_channel);
        let expected = in_memory.finish().unwrap().into_inner();

        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("points.mcap");
        let mut on_file = McapRecorder::create(&path, &metadata()).unwrap();
        record_points(&mut on_file, channels, per_channel);
        drop(on_file.finish().unwrap());
        let written = std::fs::read(&path).unwrap();
        assert!(written == expected, "{} bytes on file, {} in memory", written.len(), expected.len());

        let summary = mcap::Summary::read(&written).unwrap().unwrap();
        assert!(summary.chunk_indexes.len() > 1, "{} chunks", summary.chunk_indexes.len());
        let messages = mcap::MessageStream::new(&written).unwrap().map(Result::unwrap).count();
        assert_eq!(messages, (channels * per_channel) as usize);
    }

    #[test]
    fn channel_of_another_recorder_is_refused() {
        let mut first = McapRecorder::new(Cursor::new(Vec::new()), &metadata()).unwrap();
        let mut second = McapRecorder::new(Cursor::new(Vec::new()), &metadata()).unwrap();
        let channel = first.channel::<Float64>("/a").unwrap();
        let _ = second.channel::<Float64>("/a").unwrap();
        assert!(matches!(
            second.write(&channel, 0, &Float64 { data: 0.0 }),
            Err(McapRecordError::ForeignChannel { .. })
        ));
    }
}
