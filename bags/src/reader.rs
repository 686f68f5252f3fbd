//! Reading bags: a rosbag2 directory (every `*.mcap` in it, in split order) or one `.mcap`
//! file. [`Bag::open`] checks that every file is finished and reads its summary into a
//! [`BagInfo`]; [`Bag::messages`] streams the messages with their topic and type;
//! [`BagMessage::decode_known`] turns the payloads of the `msgs` types into Rust values.
//!
//! An unfinished or damaged file is refused with an error that says what a recovery would
//! keep and how to run it; files are read whole into memory (the twin's bags are small).

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use msgs::RosMessage;
use serde::Serialize;

use crate::error::{io_err, mcap_err, BagError, Result};
use crate::qos::{parse_profiles, Qos};
use crate::recover::Salvage;
use crate::scan::{check_magic, scan, ScanEnd};

/// The MCAP files of a bag: `path` itself when it is a file, else the `*.mcap` files of the
/// directory ordered by their split index (`name_0.mcap`, `name_1.mcap`, ...).
pub fn bag_files(path: &Path) -> Result<Vec<PathBuf>> {
    let meta = std::fs::metadata(path).map_err(io_err(path))?;
    if !meta.is_dir() {
        return Ok(vec![path.to_path_buf()]);
    }
    let mut files: Vec<(u64, PathBuf)> = std::fs::read_dir(path)
        .map_err(io_err(path))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "mcap"))
        .map(|p| {
            let index = p
                .file_stem()
                .and_then(|s| s.to_str())
                .and_then(|s| s.rsplit_once('_'))
                .and_then(|(_, n)| n.parse().ok())
                .unwrap_or(u64::MAX);
            (index, p)
        })
        .collect();
    if files.is_empty() {
        return Err(BagError::NotMcap {
            path: path.to_path_buf(),
            detail: "the directory holds no .mcap file".into(),
        });
    }
    files.sort();
    Ok(files.into_iter().map(|(_, p)| p).collect())
}

/// One topic of a bag.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TopicInfo {
    /// Topic name.
    pub name: String,
    /// ROS type name (the schema name), empty without a schema.
    pub type_name: String,
    /// Message encoding (`cdr`).
    pub message_encoding: String,
    /// Schema encoding (`ros2msg`).
    pub schema_encoding: String,
    /// Messages on the topic.
    pub message_count: u64,
    /// Offered QoS profiles from the channel metadata; `None` when absent or not understood.
    pub qos: Option<Vec<Qos>>,
}

/// One MCAP file of a bag.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FileInfo {
    /// The file.
    pub path: PathBuf,
    /// Its size, bytes.
    pub size_bytes: u64,
    /// Header profile (`ros2` for rosbag2).
    pub profile: String,
    /// Header library (the writer).
    pub library: String,
    /// Chunk compressions used (`zstd`, `lz4`, `none`).
    pub compression: Vec<String>,
    /// Number of chunks.
    pub chunk_count: u64,
    /// Messages in the file.
    pub message_count: u64,
}

/// What `twin bag info` prints: topics, counts, time range, storage.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BagInfo {
    /// The bag directory or file.
    pub path: PathBuf,
    /// Its MCAP files.
    pub files: Vec<FileInfo>,
    /// Topics, merged over the files, in name order.
    pub topics: Vec<TopicInfo>,
    /// Messages in the bag.
    pub message_count: u64,
    /// Earliest log time, ns (0 for an empty bag).
    pub start_ns: u64,
    /// Latest log time, ns.
    pub end_ns: u64,
    /// `end_ns - start_ns`.
    pub duration_ns: u64,
    /// Problems with `metadata.yaml` (missing, stale), for bag directories.
    pub warnings: Vec<String>,
}

impl fmt::Display for BagInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = |ns: u64| format!("{}.{:09}", ns / 1_000_000_000, ns % 1_000_000_000);
        writeln!(f, "Bag:              {}", self.path.display())?;
        for file in &self.files {
            writeln!(
                f,
                "File:             {} ({} bytes, profile {:?}, library {:?}, {} chunks, compression {})",
                file.path.display(),
                file.size_bytes,
                file.profile,
                file.library,
                file.chunk_count,
                if file.compression.is_empty() {
                    "-".to_string()
                } else {
                    file.compression.join(", ")
                }
            )?;
        }
        writeln!(f, "Storage id:       mcap")?;
        writeln!(f, "Duration:         {} s", s(self.duration_ns))?;
        writeln!(f, "Start:            {} s", s(self.start_ns))?;
        writeln!(f, "End:              {} s", s(self.end_ns))?;
        writeln!(f, "Messages:         {}", self.message_count)?;
        write!(f, "Topic information:")?;
        if self.topics.is_empty() {
            writeln!(f, " none")?;
        }
        for (i, t) in self.topics.iter().enumerate() {
            let qos = match &t.qos {
                Some(q) if !q.is_empty() => q
                    .iter()
                    .map(|q| q.to_string())
                    .collect::<Vec<_>>()
                    .join("; "),
                _ => "missing".to_string(),
            };
            writeln!(
                f,
                "{}Topic: {} | Type: {} | Count: {} | Serialization Format: {} | QoS: {}",
                if i == 0 { " " } else { "                   " },
                t.name,
                t.type_name,
                t.message_count,
                t.message_encoding,
                qos
            )?;
        }
        for w in &self.warnings {
            writeln!(f, "Warning:          {w}")?;
        }
        Ok(())
    }
}

/// A message read from a bag.
#[derive(Debug, Clone)]
pub struct BagMessage {
    /// Its channel (topic, schema, metadata).
    pub channel: Arc<mcap::Channel<'static>>,
    /// Receive time, ns.
    pub log_time_ns: u64,
    /// Send time, ns.
    pub publish_time_ns: u64,
    /// CDR payload with its encapsulation header.
    pub data: Vec<u8>,
}

/// A decoded message of a type the `msgs` crate knows.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "type", content = "value")]
pub enum Decoded {
    /// `harvester_msgs/msg/PlcStatus`.
    PlcStatus(msgs::harvester_msgs::PlcStatus),
    /// `harvester_msgs/msg/FieldObservation`.
    FieldObservation(msgs::harvester_msgs::FieldObservation),
    /// `harvester_msgs/msg/VibrationCommand`.
    VibrationCommand(msgs::harvester_msgs::VibrationCommand),
    /// `harvester_msgs/msg/SpeedCommand`.
    SpeedCommand(msgs::harvester_msgs::SpeedCommand),
    /// `geometry_msgs/msg/WrenchStamped`.
    WrenchStamped(msgs::geometry_msgs::WrenchStamped),
    /// `rosgraph_msgs/msg/Clock`.
    Clock(msgs::rosgraph_msgs::Clock),
    /// `diagnostic_msgs/msg/DiagnosticArray`.
    DiagnosticArray(msgs::diagnostic_msgs::DiagnosticArray),
}

impl BagMessage {
    /// Topic name.
    pub fn topic(&self) -> &str {
        &self.channel.topic
    }

    /// ROS type name (schema name), empty without a schema.
    pub fn type_name(&self) -> &str {
        self.channel.schema.as_ref().map_or("", |s| s.name.as_str())
    }

    /// Decodes the payload as `M`, checking that the channel's type is `M`'s.
    pub fn decode<M: RosMessage>(&self) -> Result<M> {
        let context = || format!("{} at {} ns", self.topic(), self.log_time_ns);
        if self.type_name() != M::TYPE_NAME {
            return Err(BagError::Msg {
                context: context(),
                source: msgs::MsgError::UnknownType {
                    type_name: format!("{} (expected {})", self.type_name(), M::TYPE_NAME),
                },
            });
        }
        msgs::from_cdr(&self.data).map_err(|source| BagError::Msg {
            context: context(),
            source,
        })
    }

    /// Decodes a message of a known type; `Ok(None)` for other types.
    pub fn decode_known(&self) -> Result<Option<Decoded>> {
        use msgs::rosgraph_msgs as r;
        use msgs::{diagnostic_msgs as d, geometry_msgs as g, harvester_msgs as h};
        Ok(Some(match self.type_name() {
            h::PlcStatus::TYPE_NAME => Decoded::PlcStatus(self.decode()?),
            h::FieldObservation::TYPE_NAME => Decoded::FieldObservation(self.decode()?),
            h::VibrationCommand::TYPE_NAME => Decoded::VibrationCommand(self.decode()?),
            h::SpeedCommand::TYPE_NAME => Decoded::SpeedCommand(self.decode()?),
            g::WrenchStamped::TYPE_NAME => Decoded::WrenchStamped(self.decode()?),
            r::Clock::TYPE_NAME => Decoded::Clock(self.decode()?),
            d::DiagnosticArray::TYPE_NAME => Decoded::DiagnosticArray(self.decode()?),
            _ => return Ok(None),
        }))
    }
}

/// An opened, finished bag.
pub struct Bag {
    info: BagInfo,
    files: Vec<(PathBuf, Vec<u8>)>,
}

impl Bag {
    /// Opens a bag directory or MCAP file; unfinished or damaged files are refused with
    /// [`BagError::Truncated`] / [`BagError::Corrupt`], which say how to recover them.
    pub fn open(path: impl AsRef<Path>) -> Result<Bag> {
        let path = path.as_ref();
        let mut files = Vec::new();
        let mut infos = Vec::new();
        let mut channels: Vec<Arc<mcap::Channel<'static>>> = Vec::new();
        let mut counts: BTreeMap<String, u64> = BTreeMap::new();
        let mut range: Option<(u64, u64)> = None;
        for file in bag_files(path)? {
            let buf = std::fs::read(&file).map_err(io_err(&file))?;
            check_magic(&file, &buf)?;
            let summary = match finished_summary(&buf) {
                Ok(s) => s,
                Err(reason) => return Err(unfinished(&file, &buf, reason)),
            };
            let (profile, library) = header_of(&buf);
            let mut info = FileInfo {
                path: file.clone(),
                size_bytes: buf.len() as u64,
                profile,
                library,
                compression: Vec::new(),
                chunk_count: 0,
                message_count: 0,
            };
            let mut file_counts: BTreeMap<u16, u64> = BTreeMap::new();
            let mut file_range = None;
            let stats = summary.as_ref().and_then(|s| s.stats.clone());
            match (&summary, stats) {
                (Some(s), Some(st)) => {
                    file_counts = st.channel_message_counts.clone();
                    info.message_count = st.message_count;
                    if st.message_count > 0 {
                        file_range = Some((st.message_start_time, st.message_end_time));
                    }
                    info.chunk_count = s.chunk_indexes.len() as u64;
                    let mut comp: Vec<String> = s
                        .chunk_indexes
                        .iter()
                        .map(|c| {
                            if c.compression.is_empty() {
                                "none".to_string()
                            } else {
                                c.compression.clone()
                            }
                        })
                        .collect();
                    comp.sort();
                    comp.dedup();
                    info.compression = comp;
                }
                _ => {
                    // No summary statistics: count by streaming the file.
                    for m in stream(&buf).map_err(mcap_err(&file))? {
                        let m = m.map_err(mcap_err(&file))?;
                        *file_counts.entry(m.channel.id).or_insert(0) += 1;
                        info.message_count += 1;
                        file_range = Some(match file_range {
                            None => (m.log_time, m.log_time),
                            Some((a, b)) => (m.log_time.min(a), m.log_time.max(b)),
                        });
                    }
                }
            }
            let file_channels = channels_of(&file, &buf, summary.as_ref())?;
            for c in &file_channels {
                *counts.entry(c.topic.clone()).or_insert(0) +=
                    file_counts.get(&c.id).copied().unwrap_or(0);
                if !channels.iter().any(|k| k.topic == c.topic) {
                    channels.push(c.clone());
                }
            }
            if let Some((a, b)) = file_range {
                range = Some(match range {
                    None => (a, b),
                    Some((x, y)) => (a.min(x), b.max(y)),
                });
            }
            infos.push(info);
            files.push((file, buf));
        }
        let mut topics: Vec<TopicInfo> = channels
            .iter()
            .map(|c| TopicInfo {
                name: c.topic.clone(),
                type_name: c.schema.as_ref().map_or(String::new(), |s| s.name.clone()),
                message_encoding: c.message_encoding.clone(),
                schema_encoding: c
                    .schema
                    .as_ref()
                    .map_or(String::new(), |s| s.encoding.clone()),
                message_count: counts.get(&c.topic).copied().unwrap_or(0),
                qos: c
                    .metadata
                    .get("offered_qos_profiles")
                    .and_then(|t| parse_profiles(t)),
            })
            .collect();
        topics.sort_by(|a, b| a.name.cmp(&b.name));
        let message_count = infos.iter().map(|i| i.message_count).sum();
        let (start_ns, end_ns) = range.unwrap_or((0, 0));
        let warnings = metadata_warnings(path, message_count, &topics);
        Ok(Bag {
            info: BagInfo {
                path: path.to_path_buf(),
                files: infos,
                topics,
                message_count,
                start_ns,
                end_ns,
                duration_ns: end_ns - start_ns,
                warnings,
            },
            files,
        })
    }

    /// Topics, counts, time range and storage.
    pub fn info(&self) -> &BagInfo {
        &self.info
    }

    /// All messages, file by file in file order (log-time order for bags this crate wrote).
    pub fn messages(&self) -> Messages<'_> {
        Messages {
            files: self.files.iter(),
            current: None,
        }
    }

    /// Every message on `topic`, decoded as `M`, with its log time.
    pub fn read_topic<M: RosMessage>(&self, topic: &str) -> Result<Vec<(u64, M)>> {
        let mut out = Vec::new();
        for m in self.messages() {
            let m = m?;
            if m.topic() == topic {
                out.push((m.log_time_ns, m.decode::<M>()?));
            }
        }
        Ok(out)
    }

    /// Every message of type `M` on any topic, decoded, with topic and log time.
    pub fn read_type<M: RosMessage>(&self) -> Result<Vec<(String, u64, M)>> {
        let mut out = Vec::new();
        for m in self.messages() {
            let m = m?;
            if m.type_name() == M::TYPE_NAME {
                out.push((m.topic().to_string(), m.log_time_ns, m.decode::<M>()?));
            }
        }
        Ok(out)
    }
}

/// Iterator over the messages of a [`Bag`].
pub struct Messages<'a> {
    files: std::slice::Iter<'a, (PathBuf, Vec<u8>)>,
    current: Option<(&'a Path, &'a [u8], mcap::MessageStream<'a>)>,
}

impl Iterator for Messages<'_> {
    type Item = Result<BagMessage>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some((path, buf, stream)) = &mut self.current {
                match stream.next() {
                    Some(Ok(m)) => {
                        return Some(Ok(BagMessage {
                            channel: m.channel,
                            log_time_ns: m.log_time,
                            publish_time_ns: m.publish_time,
                            data: m.data.into_owned(),
                        }))
                    }
                    Some(Err(e)) => {
                        let (path, buf) = (path.to_path_buf(), *buf);
                        // A damaged record ends this file; later files still read.
                        self.current = None;
                        return Some(Err(damaged(&path, buf, e)));
                    }
                    None => self.current = None,
                }
            }
            let (path, buf) = self.files.next()?;
            match stream(buf) {
                Ok(s) => self.current = Some((path.as_path(), buf.as_slice(), s)),
                Err(e) => {
                    return Some(Err(BagError::Mcap {
                        path: path.clone(),
                        source: e,
                    }))
                }
            }
        }
    }
}

/// A message stream that checks chunk CRCs: without it a damaged zstd chunk can decode to
/// garbage without any error.
fn stream(buf: &[u8]) -> mcap::McapResult<mcap::MessageStream<'_>> {
    mcap::MessageStream::new_with_options(buf, mcap::read::Options::ValidateChunkCrcs.into())
}

/// The error for a read failure inside a finished file: what a recovery would keep.
fn damaged(path: &Path, buf: &[u8], e: mcap::McapError) -> BagError {
    let mut salvage = Salvage::default();
    match scan(buf, false, &mut |_| Ok(())) {
        Ok((end, st)) => salvage.add(path, end, st),
        Err(other) => return other,
    }
    BagError::Corrupt {
        path: path.to_path_buf(),
        reason: format!("reading messages failed: {e}"),
        salvage: Box::new(salvage),
    }
}

/// The summary of a finished file (`Ok(None)`: finished but without summary section), or
/// why the file is not finished.
fn finished_summary(buf: &[u8]) -> std::result::Result<Option<mcap::Summary>, String> {
    if !buf.ends_with(mcap::MAGIC) || buf.len() < 2 * mcap::MAGIC.len() + 29 {
        return Err("no end magic".into());
    }
    mcap::read::footer(buf).map_err(|e| format!("bad footer: {e}"))?;
    mcap::Summary::read(buf).map_err(|e| format!("bad summary: {e}"))
}

/// The error for a file that is not finished or whose summary is damaged.
fn unfinished(path: &Path, buf: &[u8], reason: String) -> BagError {
    let mut salvage = Salvage::default();
    let (end, st) = match scan(buf, false, &mut |_| Ok(())) {
        Ok(r) => r,
        Err(e) => return e,
    };
    let end_reason = match &end {
        ScanEnd::Complete => reason.clone(),
        ScanEnd::Truncated { offset, what } | ScanEnd::Corrupt { offset, what } => {
            format!("{what}, at byte {offset} of {}", buf.len())
        }
    };
    let corrupt = matches!(end, ScanEnd::Corrupt { .. } | ScanEnd::Complete);
    salvage.add(path, end, st);
    if corrupt {
        BagError::Corrupt {
            path: path.to_path_buf(),
            reason: end_reason,
            salvage: Box::new(salvage),
        }
    } else {
        BagError::Truncated {
            path: path.to_path_buf(),
            reason: end_reason,
            salvage: Box::new(salvage),
        }
    }
}

/// Profile and library of the header record.
fn header_of(buf: &[u8]) -> (String, String) {
    match mcap::read::LinearReader::new(buf).and_then(|mut r| r.next().transpose()) {
        Ok(Some(mcap::records::Record::Header(h))) => (h.profile, h.library),
        _ => (String::new(), String::new()),
    }
}

/// The channels of a file: from the summary when it lists them, else by streaming.
fn channels_of(
    path: &Path,
    buf: &[u8],
    summary: Option<&mcap::Summary>,
) -> Result<Vec<Arc<mcap::Channel<'static>>>> {
    if let Some(s) = summary.filter(|s| !s.channels.is_empty()) {
        let mut v: Vec<_> = s.channels.values().cloned().collect();
        v.sort_by_key(|c| c.id);
        return Ok(v);
    }
    // Channels live in the data section (inside chunks): collect them with a record scan.
    let mut schemas: BTreeMap<u16, Arc<mcap::Schema<'static>>> = BTreeMap::new();
    let mut chans: BTreeMap<u16, Arc<mcap::Channel<'static>>> = BTreeMap::new();
    let (_, _) = scan(buf, true, &mut |r| {
        match r {
            mcap::records::Record::Schema { header, data } => {
                schemas.insert(
                    header.id,
                    Arc::new(mcap::Schema {
                        id: header.id,
                        name: header.name.clone(),
                        encoding: header.encoding.clone(),
                        data: std::borrow::Cow::Owned(data.to_vec()),
                    }),
                );
            }
            mcap::records::Record::Channel(c) => {
                chans.insert(
                    c.id,
                    Arc::new(mcap::Channel {
                        id: c.id,
                        topic: c.topic.clone(),
                        schema: schemas.get(&c.schema_id).cloned(),
                        message_encoding: c.message_encoding.clone(),
                        metadata: c.metadata.clone(),
                    }),
                );
            }
            _ => {}
        }
        Ok(())
    })
    .map_err(|e| match e {
        BagError::Io { .. } => e,
        other => BagError::NotMcap {
            path: path.to_path_buf(),
            detail: other.to_string(),
        },
    })?;
    Ok(chans.into_values().collect())
}

/// Checks a bag directory's `metadata.yaml` against the MCAP contents.
fn metadata_warnings(path: &Path, message_count: u64, topics: &[TopicInfo]) -> Vec<String> {
    let mut w = Vec::new();
    if !path.is_dir() {
        return w;
    }
    let yaml_path = path.join("metadata.yaml");
    let Ok(text) = std::fs::read_to_string(&yaml_path) else {
        w.push(format!(
            "{} is missing: ROS 2 tools and rosbags will not open the directory; \
             `twin bag recover {} OUT_DIR` writes a bag with one",
            yaml_path.display(),
            path.display()
        ));
        return w;
    };
    let count = text.lines().find_map(|l| {
        l.strip_prefix("  message_count:")
            .and_then(|v| v.trim().parse::<u64>().ok())
    });
    match count {
        Some(n) if n != message_count => w.push(format!(
            "metadata.yaml says {n} messages but the MCAP files hold {message_count}: it is stale \
             (readers will report wrong counts); `twin bag recover {} OUT_DIR` rewrites it",
            path.display()
        )),
        None => w.push("metadata.yaml has no top-level message_count".into()),
        _ => {}
    }
    for t in topics {
        if t.qos.as_ref().is_none_or(|q| q.is_empty()) {
            w.push(format!(
                "topic {} has no offered_qos_profiles in its channel metadata: rosbags reads 0 \
                 messages of it from the directory",
                t.name
            ));
        }
    }
    w
}
