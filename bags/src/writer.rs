//! [`BagWriter`]: writes a rosbag2 bag directory (`metadata.yaml` + `<name>_0.mcap`) that
//! `ros2 bag`, Foxglove, `rosbags` and `mcap-ros2-support` read.
//!
//! The MCAP file has profile `ros2`, one `ros2msg` schema per type (full dependency blocks),
//! `cdr` channels whose metadata carries `offered_qos_profiles` and `topic_type_hash`, zstd
//! chunks with chunk and message indexes, statistics and summary offsets, and the `rosbag2`
//! metadata record. Crash loss is bounded by closing the open chunk at least every
//! [`WriterOptions::flush_interval`] of wall time.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use msgs::RosMessage;

use crate::error::{io_err, mcap_err, BagError, Result};
use crate::metadata::{BagMetadata, FileMetadata, TopicMetadata};
use crate::qos::{profiles_to_yaml_string, Qos};

/// Chunk compression of a bag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ChunkCompression {
    /// Uncompressed chunks.
    None,
    /// Zstandard chunks (rosbag2's `zstd_fast`/`zstd_small` presets).
    #[default]
    Zstd,
    /// LZ4 frame chunks.
    Lz4,
}

impl ChunkCompression {
    fn to_mcap(self) -> Option<mcap::Compression> {
        match self {
            ChunkCompression::None => None,
            ChunkCompression::Zstd => Some(mcap::Compression::Zstd),
            ChunkCompression::Lz4 => Some(mcap::Compression::Lz4),
        }
    }
}

/// How a [`BagWriter`] writes.
#[derive(Debug, Clone)]
pub struct WriterOptions {
    /// Chunk compression.
    pub compression: ChunkCompression,
    /// Uncompressed chunk size at which a chunk is closed, bytes.
    pub chunk_size: u64,
    /// Longest wall time a message may wait in an open chunk; `None` = only size-driven chunks.
    pub flush_interval: Option<Duration>,
    /// Writer identification in the MCAP header.
    pub library: String,
    /// `ros_distro` of the metadata.
    pub ros_distro: String,
    /// Emit per-chunk message indexes (needed for time-indexed reads by rosbag2).
    pub message_indexes: bool,
}

impl Default for WriterOptions {
    fn default() -> Self {
        WriterOptions {
            compression: ChunkCompression::Zstd,
            chunk_size: 1 << 20,
            flush_interval: Some(Duration::from_secs(1)),
            library: format!("harvester-twin bags {}", env!("CARGO_PKG_VERSION")),
            ros_distro: "jazzy".to_string(),
            message_indexes: true,
        }
    }
}

/// A topic of a bag being written, as returned by [`BagWriter::add_topic`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct TopicId(pub(crate) u16);

impl TopicId {
    /// The MCAP channel id.
    pub fn channel_id(self) -> u16 {
        self.0
    }
}

#[derive(Debug, Clone)]
struct TopicState {
    name: String,
    type_name: String,
    qos: Vec<Qos>,
    type_hash: String,
    count: u64,
}

/// What [`BagWriter::finish`] wrote.
#[derive(Debug, Clone)]
pub struct WrittenBag {
    /// The bag directory.
    pub dir: PathBuf,
    /// The MCAP file inside it.
    pub mcap_path: PathBuf,
    /// The metadata written to `metadata.yaml` and the `rosbag2` record.
    pub metadata: BagMetadata,
}

/// Writes one rosbag2 bag directory. Call [`BagWriter::finish`]; dropping the writer also
/// finishes it, best effort, logging errors.
pub struct BagWriter {
    dir: PathBuf,
    mcap_path: PathBuf,
    file_name: String,
    options: WriterOptions,
    mcap: Option<mcap::Writer<BufWriter<File>>>,
    topics: BTreeMap<u16, TopicState>,
    time_range: Option<(u64, u64)>,
    message_count: u64,
    last_flush: Instant,
    flushed_messages: u64,
    writes_since_check: u32,
    scratch: Vec<u8>,
}

/// Writes between two clock reads for the periodic flush: keeps `Instant::now` off the hot
/// path of small messages while bounding the check delay to microseconds.
const CLOCK_CHECK_EVERY: u32 = 256;

impl BagWriter {
    /// Creates the bag directory `dir` (which must not exist or be empty) and its MCAP file.
    pub fn create(dir: impl AsRef<Path>, options: WriterOptions) -> Result<BagWriter> {
        let dir = dir.as_ref().to_path_buf();
        if dir.exists() {
            let mut entries = std::fs::read_dir(&dir).map_err(io_err(&dir))?;
            if entries.next().is_some() {
                return Err(BagError::OutputExists { path: dir });
            }
        } else {
            std::fs::create_dir_all(&dir).map_err(io_err(&dir))?;
        }
        let name = dir
            .canonicalize()
            .ok()
            .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
            .filter(|n| !n.is_empty())
            .unwrap_or_else(|| "bag".to_string());
        let file_name = format!("{name}_0.mcap");
        let mcap_path = dir.join(&file_name);
        let file = File::create(&mcap_path).map_err(io_err(&mcap_path))?;
        let mut wo = mcap::WriteOptions::new()
            .profile("ros2")
            .library(options.library.clone())
            .compression(options.compression.to_mcap())
            .chunk_size(Some(options.chunk_size))
            .emit_message_indexes(options.message_indexes)
            // rosbag2 turns chunk CRCs off for speed; we keep them so recovery can tell a
            // damaged chunk from a good one.
            .calculate_chunk_crcs(true);
        if options.compression == ChunkCompression::Zstd {
            // Extra compression threads only slow small messages down (reference §7).
            wo = wo.compression_threads(0);
        }
        let writer = wo
            .create(BufWriter::with_capacity(1 << 20, file))
            .map_err(mcap_err(&mcap_path))?;
        Ok(BagWriter {
            dir,
            mcap_path,
            file_name,
            options,
            mcap: Some(writer),
            topics: BTreeMap::new(),
            time_range: None,
            message_count: 0,
            last_flush: Instant::now(),
            flushed_messages: 0,
            writes_since_check: 0,
            scratch: Vec::with_capacity(256),
        })
    }

    /// The bag directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The MCAP file being written.
    pub fn mcap_path(&self) -> &Path {
        &self.mcap_path
    }

    /// Messages on disk as of the last flush: what survives a kill of the process.
    pub fn flushed_messages(&self) -> u64 {
        self.flushed_messages
    }

    /// Messages written so far.
    pub fn message_count(&self) -> u64 {
        self.message_count
    }

    pub(crate) fn mcap_mut(&mut self) -> Result<&mut mcap::Writer<BufWriter<File>>> {
        self.mcap.as_mut().ok_or(BagError::Finished)
    }

    /// Adds a topic of ROS type `type_name` (`pkg/msg/Type`) whose full `ros2msg` schema is
    /// `schema_text`; adding the same topic again returns the same id. The channel's
    /// `topic_type_hash` (and metadata.yaml's `type_description_hash`) is the REP-2011 hash
    /// computed from `schema_text` (types it lacks from the `msgs` crate). A schema that does
    /// not yield one (a foreign type with an incomplete schema) is still recorded, with an
    /// empty hash as rosbag2 writes for unknown types, and a warning: data is never refused
    /// for its metadata.
    pub fn add_topic(
        &mut self,
        name: &str,
        type_name: &str,
        schema_text: &str,
        qos: &Qos,
    ) -> Result<TopicId> {
        let type_hash = msgs::ros::type_hash::type_hash_from_ros2msg(type_name, schema_text)
            .unwrap_or_else(|e| {
                tracing::warn!(
                    "topic {name}: no type hash (RIHS01) for {type_name} from its ros2msg schema ({e}); recorded with an empty hash"
                );
                String::new()
            });
        self.add_topic_with(
            name,
            type_name,
            "ros2msg",
            schema_text.as_bytes(),
            &[*qos],
            &type_hash,
        )
    }

    /// Adds a topic for a message type of the `msgs` crate (schema from the type).
    pub fn add_message_topic<M: RosMessage>(&mut self, name: &str, qos: &Qos) -> Result<TopicId> {
        let schema = msgs::ros2msg_schema(M::TYPE_NAME).map_err(|source| BagError::Msg {
            context: format!("schema of {}", M::TYPE_NAME),
            source,
        })?;
        self.add_topic(name, M::TYPE_NAME, &schema, qos)
    }

    /// Adds a topic with an explicit schema encoding, QoS list and type hash (recovery keeps
    /// what the damaged file had).
    pub(crate) fn add_topic_with(
        &mut self,
        name: &str,
        type_name: &str,
        schema_encoding: &str,
        schema_data: &[u8],
        qos: &[Qos],
        type_hash: &str,
    ) -> Result<TopicId> {
        if let Some((id, t)) = self.topics.iter().find(|(_, t)| t.name == name) {
            if t.type_name == type_name && t.qos == qos {
                return Ok(TopicId(*id));
            }
            return Err(BagError::TopicConflict {
                topic: name.to_string(),
                existing: format!("{} ({:?})", t.type_name, t.qos),
                new: format!("{type_name} ({qos:?})"),
            });
        }
        let path = self.mcap_path.clone();
        let w = self.mcap_mut()?;
        let schema_id = w
            .add_schema(type_name, schema_encoding, schema_data)
            .map_err(mcap_err(&path))?;
        let mut metadata = BTreeMap::new();
        metadata.insert(
            "offered_qos_profiles".to_string(),
            profiles_to_yaml_string(qos),
        );
        metadata.insert("topic_type_hash".to_string(), type_hash.to_string());
        let channel_id = w
            .add_channel(schema_id, name, "cdr", &metadata)
            .map_err(mcap_err(&path))?;
        self.topics.insert(
            channel_id,
            TopicState {
                name: name.to_string(),
                type_name: type_name.to_string(),
                qos: qos.to_vec(),
                type_hash: type_hash.to_string(),
                count: 0,
            },
        );
        Ok(TopicId(channel_id))
    }

    /// Writes one CDR payload (encapsulation header included) received at `log_time_ns`
    /// (sim time for the twin); the publish time is the same.
    pub fn write(&mut self, topic: TopicId, log_time_ns: u64, cdr: &[u8]) -> Result<()> {
        self.write_with_publish_time(topic, log_time_ns, log_time_ns, cdr)
    }

    /// Writes one CDR payload with distinct receive (`log_time_ns`) and send times.
    pub fn write_with_publish_time(
        &mut self,
        topic: TopicId,
        log_time_ns: u64,
        publish_time_ns: u64,
        cdr: &[u8],
    ) -> Result<()> {
        let Some(state) = self.topics.get_mut(&topic.0) else {
            return Err(BagError::UnknownTopic(topic.0));
        };
        state.count += 1;
        let path = &self.mcap_path;
        let w = self.mcap.as_mut().ok_or(BagError::Finished)?;
        // rosbag2 writes sequence 0 (reference §1.1).
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: topic.0,
                sequence: 0,
                log_time: log_time_ns,
                publish_time: publish_time_ns,
            },
            cdr,
        )
        .map_err(|source| BagError::Mcap {
            path: path.clone(),
            source,
        })?;
        self.message_count += 1;
        self.time_range = Some(match self.time_range {
            None => (log_time_ns, log_time_ns),
            Some((a, b)) => (a.min(log_time_ns), b.max(log_time_ns)),
        });
        self.writes_since_check += 1;
        if self.writes_since_check >= CLOCK_CHECK_EVERY {
            self.tick()?;
        }
        Ok(())
    }

    /// Encodes `msg` as CDR and writes it.
    pub fn write_message<M: RosMessage>(
        &mut self,
        topic: TopicId,
        log_time_ns: u64,
        msg: &M,
    ) -> Result<()> {
        // Same codec and header as `msgs::to_cdr`, into a reused buffer: one allocation per
        // message is a measurable share of the recording budget for small messages.
        let mut buf = std::mem::take(&mut self.scratch);
        buf.clear();
        buf.extend_from_slice(&msgs::ros::cdr::CDR_LE_HEADER);
        let encoded = cdr_encoding::to_writer::<M, byteorder::LittleEndian, _>(&mut buf, msg)
            .map_err(|e| BagError::Msg {
                context: format!("encoding {}", M::TYPE_NAME),
                source: msgs::MsgError::Encode {
                    type_name: M::TYPE_NAME,
                    reason: e.to_string(),
                },
            });
        let result = encoded.and_then(|()| self.write(topic, log_time_ns, &buf));
        self.scratch = buf;
        result
    }

    /// Closes the open chunk and flushes the file if the flush interval has passed. Writes call
    /// this themselves; call it from a timer when messages may stop arriving for a while.
    pub fn tick(&mut self) -> Result<()> {
        self.writes_since_check = 0;
        if let Some(interval) = self.options.flush_interval {
            if self.last_flush.elapsed() >= interval {
                self.flush()?;
            }
        }
        Ok(())
    }

    /// Closes the open chunk and flushes everything to the operating system, so that a killed
    /// process keeps every message written so far.
    pub fn flush(&mut self) -> Result<()> {
        let path = self.mcap_path.clone();
        self.mcap_mut()?.flush().map_err(mcap_err(&path))?;
        self.last_flush = Instant::now();
        self.flushed_messages = self.message_count;
        tracing::debug!(
            "bag flushed: {} messages on disk in {}",
            self.flushed_messages,
            path.display()
        );
        Ok(())
    }

    /// The metadata of what has been written so far.
    pub fn metadata(&self) -> BagMetadata {
        let (start, end) = self.time_range.unwrap_or((0, 0));
        BagMetadata {
            starting_time_ns: start,
            duration_ns: end - start,
            message_count: self.message_count,
            topics: self
                .topics
                .values()
                .map(|t| TopicMetadata {
                    name: t.name.clone(),
                    type_name: t.type_name.clone(),
                    serialization_format: "cdr".to_string(),
                    offered_qos_profiles: t.qos.clone(),
                    type_description_hash: t.type_hash.clone(),
                    message_count: t.count,
                })
                .collect(),
            files: vec![FileMetadata {
                path: self.file_name.clone(),
                starting_time_ns: start,
                duration_ns: end - start,
                message_count: self.message_count,
            }],
            ros_distro: self.options.ros_distro.clone(),
        }
    }

    /// Writes the `rosbag2` metadata record, the summary (statistics, indexes, offsets), the
    /// footer, and `metadata.yaml`.
    pub fn finish(mut self) -> Result<WrittenBag> {
        self.finish_inner()
    }

    fn finish_inner(&mut self) -> Result<WrittenBag> {
        let metadata = self.metadata();
        let path = self.mcap_path.clone();
        let mut w = self.mcap.take().ok_or(BagError::Finished)?;
        let mut record = BTreeMap::new();
        record.insert(
            "serialized_metadata".to_string(),
            metadata.to_serialized_metadata(),
        );
        record.insert("ROS_DISTRO".to_string(), self.options.ros_distro.clone());
        w.write_metadata(&mcap::records::Metadata {
            name: "rosbag2".to_string(),
            metadata: record,
        })
        .map_err(mcap_err(&path))?;
        w.finish().map_err(mcap_err(&path))?;
        let buf = w.into_inner();
        let file = buf.into_inner().map_err(|e| BagError::Io {
            path: path.clone(),
            source: e.into_error(),
        })?;
        file.sync_all().map_err(io_err(&path))?;
        write_metadata_yaml(&self.dir, &metadata)?;
        tracing::debug!(
            bag = %self.dir.display(),
            messages = metadata.message_count,
            "bag finished"
        );
        Ok(WrittenBag {
            dir: self.dir.clone(),
            mcap_path: path,
            metadata,
        })
    }
}

impl Drop for BagWriter {
    fn drop(&mut self) {
        if self.mcap.is_some() {
            if let Err(e) = self.finish_inner() {
                tracing::warn!(bag = %self.dir.display(), "finishing the bag on drop failed: {e}");
            }
        }
    }
}

/// Writes `metadata.yaml` atomically (temporary file, then rename), so that a crash never
/// leaves half a file beside a good MCAP.
pub(crate) fn write_metadata_yaml(dir: &Path, metadata: &BagMetadata) -> Result<()> {
    let tmp = dir.join(".metadata.yaml.tmp");
    let dst = dir.join("metadata.yaml");
    let mut f = File::create(&tmp).map_err(io_err(&tmp))?;
    f.write_all(metadata.to_metadata_yaml().as_bytes())
        .map_err(io_err(&tmp))?;
    f.sync_all().map_err(io_err(&tmp))?;
    std::fs::rename(&tmp, &dst).map_err(io_err(&dst))?;
    Ok(())
}
