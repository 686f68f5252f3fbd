//! Recovery of truncated, killed or damaged recordings: every complete message is copied into
//! a new, valid bag (profile `ros2`, the same schemas and channels, a fresh `rosbag2`
//! metadata record and `metadata.yaml`).
//!
//! The old `metadata.yaml` is never copied: it would report the counts of the lost data
//! (reference §5).

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use mcap::records::Record;
use serde::Serialize;

use crate::error::{io_err, mcap_err, BagError, Result};
use crate::qos::{parse_profiles, Qos};
use crate::reader::bag_files;
use crate::scan::{check_magic, scan, ScanEnd, ScanStats};
use crate::writer::{BagWriter, TopicId, WriterOptions, WrittenBag};

/// What a scan of possibly damaged MCAP files found readable.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Salvage {
    /// Complete messages.
    pub messages: u64,
    /// Complete messages per topic.
    pub per_topic: BTreeMap<String, u64>,
    /// Earliest log time of a complete message, ns.
    pub start_ns: Option<u64>,
    /// Latest log time of a complete message, ns.
    pub end_ns: Option<u64>,
    /// Bytes understood, summed over the files.
    pub readable_bytes: u64,
    /// Bytes in the files.
    pub file_bytes: u64,
    /// Complete messages left out because their chunk failed its CRC check.
    pub dropped_messages: u64,
    /// Chunks read whole.
    pub complete_chunks: u64,
    /// Chunks read in part.
    pub partial_chunks: u64,
    /// Every problem met, prefixed with its file.
    pub damage: Vec<String>,
    /// How each file ends.
    pub ends: Vec<(PathBuf, ScanEnd)>,
}

impl Salvage {
    pub(crate) fn add(&mut self, path: &Path, end: ScanEnd, st: ScanStats) {
        self.messages += st.messages;
        self.dropped_messages += st.dropped_messages;
        for (t, n) in st.per_topic {
            *self.per_topic.entry(t).or_insert(0) += n;
        }
        self.start_ns = match (self.start_ns, st.start_ns) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        self.end_ns = match (self.end_ns, st.end_ns) {
            (Some(a), Some(b)) => Some(a.max(b)),
            (a, b) => a.or(b),
        };
        self.readable_bytes += st.readable_bytes;
        self.file_bytes += st.file_bytes;
        self.complete_chunks += st.complete_chunks;
        self.partial_chunks += st.partial_chunks;
        let name = path.display().to_string();
        self.damage
            .extend(st.damage.into_iter().map(|d| format!("{name}: {d}")));
        self.ends.push((path.to_path_buf(), end));
    }

    /// True when every file was finished and nothing was damaged.
    pub fn is_clean(&self) -> bool {
        self.damage.is_empty() && self.ends.iter().all(|(_, e)| *e == ScanEnd::Complete)
    }
}

impl fmt::Display for Salvage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} complete messages on {} topic{}",
            self.messages,
            self.per_topic.len(),
            if self.per_topic.len() == 1 { "" } else { "s" }
        )?;
        if let (Some(s), Some(e)) = (self.start_ns, self.end_ns) {
            write!(
                f,
                ", log time {:.3} s to {:.3} s",
                s as f64 * 1e-9,
                e as f64 * 1e-9
            )?;
        }
        write!(
            f,
            ", are readable ({} of {} bytes understood",
            self.readable_bytes, self.file_bytes
        )?;
        if self.dropped_messages > 0 {
            write!(
                f,
                "; {} messages in chunks that failed their CRC left out",
                self.dropped_messages
            )?;
        }
        if self.partial_chunks > 0 {
            write!(f, "; {} chunks read in part", self.partial_chunks)?;
        }
        write!(f, ")")
    }
}

/// Scans a bag directory or MCAP file without writing anything.
pub fn salvage_scan(path: impl AsRef<Path>) -> Result<Salvage> {
    let mut salvage = Salvage::default();
    for file in bag_files(path.as_ref())? {
        let buf = std::fs::read(&file).map_err(io_err(&file))?;
        check_magic(&file, &buf)?;
        let (end, st) = scan(&buf, false, &mut |_| Ok(()))?;
        salvage.add(&file, end, st);
    }
    Ok(salvage)
}

/// Result of [`recover`].
#[derive(Debug, Clone)]
pub struct RecoveryReport {
    /// The damaged input.
    pub input: PathBuf,
    /// What was found readable (and so copied).
    pub salvage: Salvage,
    /// The new bag.
    pub output: WrittenBag,
    /// Things changed on the way (missing QoS replaced, records dropped).
    pub notes: Vec<String>,
}

impl fmt::Display for RecoveryReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "recovered {} messages into {}",
            self.output.metadata.message_count,
            self.output.dir.display()
        )?;
        writeln!(f, "input {}: {}", self.input.display(), self.salvage)?;
        for (path, end) in &self.salvage.ends {
            match end {
                ScanEnd::Complete => writeln!(f, "  {}: finished file", path.display())?,
                ScanEnd::Truncated { offset, what } => writeln!(
                    f,
                    "  {}: data ends at byte {offset}: {what}",
                    path.display()
                )?,
                ScanEnd::Corrupt { offset, what } => writeln!(
                    f,
                    "  {}: unreadable from byte {offset}: {what}",
                    path.display()
                )?,
            }
        }
        for d in &self.salvage.damage {
            writeln!(f, "  {d}")?;
        }
        for n in &self.notes {
            writeln!(f, "  note: {n}")?;
        }
        for (topic, n) in &self.salvage.per_topic {
            writeln!(f, "  {topic}: {n} messages")?;
        }
        Ok(())
    }
}

/// How [`recover`] writes and what it keeps.
#[derive(Debug, Clone, Default)]
pub struct RecoverOptions {
    /// Options of the new bag.
    pub writer: WriterOptions,
    /// Keep the messages of chunks whose CRC does not match (some may be damaged).
    pub keep_unverified: bool,
}

/// Copies every complete message of the bag directory or MCAP file `input` into the new bag
/// directory `output` (which must not exist or be empty).
pub fn recover(
    input: impl AsRef<Path>,
    output: impl AsRef<Path>,
    options: RecoverOptions,
) -> Result<RecoveryReport> {
    let input = input.as_ref();
    let files = bag_files(input)?;
    let mut buffers = Vec::with_capacity(files.len());
    for file in &files {
        let buf = std::fs::read(file).map_err(io_err(file))?;
        // Refuse a non-MCAP input before creating anything.
        check_magic(file, &buf)?;
        buffers.push(buf);
    }
    let mut writer = BagWriter::create(output.as_ref(), options.writer)?;
    let mut salvage = Salvage::default();
    let mut notes = Vec::new();
    for (file, buf) in files.iter().zip(&buffers) {
        let mut copier = Copier {
            writer: &mut writer,
            schemas: BTreeMap::new(),
            topics: BTreeMap::new(),
            notes: &mut notes,
            file,
        };
        let (end, st) = scan(buf, options.keep_unverified, &mut |record| {
            copier.record(record)
        })?;
        salvage.add(file, end, st);
    }
    if salvage.damage.iter().any(|d| d.contains("unknown channel")) {
        notes.push(
            "messages whose channel record was lost cannot be decoded and were dropped".into(),
        );
    }
    let output = writer.finish()?;
    Ok(RecoveryReport {
        input: input.to_path_buf(),
        salvage,
        output,
        notes,
    })
}

/// Copies the records of one input file into the new bag.
struct Copier<'w> {
    writer: &'w mut BagWriter,
    schemas: BTreeMap<u16, (String, String, Vec<u8>)>,
    topics: BTreeMap<u16, Option<TopicId>>,
    notes: &'w mut Vec<String>,
    file: &'w Path,
}

impl Copier<'_> {
    fn record(&mut self, record: &Record<'_>) -> Result<()> {
        match record {
            Record::Schema { header, data } => {
                self.schemas.insert(
                    header.id,
                    (header.name.clone(), header.encoding.clone(), data.to_vec()),
                );
            }
            Record::Channel(c) => {
                if self.topics.contains_key(&c.id) {
                    return Ok(());
                }
                let Some((type_name, encoding, data)) = self.schemas.get(&c.schema_id) else {
                    self.notes.push(format!(
                        "{}: topic {} has no schema (id {}); its messages were dropped",
                        self.file.display(),
                        c.topic,
                        c.schema_id
                    ));
                    self.topics.insert(c.id, None);
                    return Ok(());
                };
                let qos = match c.metadata.get("offered_qos_profiles") {
                    Some(text) => match parse_profiles(text) {
                        Some(p) if !p.is_empty() => p,
                        _ => {
                            self.notes.push(format!(
                                "topic {}: QoS {text:?} not understood; wrote the default (reliable, keep_last 10)",
                                c.topic
                            ));
                            vec![Qos::default()]
                        }
                    },
                    None => {
                        // Without the key rosbags reads 0 messages from the directory (§6).
                        self.notes.push(format!(
                            "topic {}: no offered_qos_profiles in the input; wrote the default (reliable, keep_last 10)",
                            c.topic
                        ));
                        vec![Qos::default()]
                    }
                };
                let hash = c
                    .metadata
                    .get("topic_type_hash")
                    .cloned()
                    .unwrap_or_default();
                match self
                    .writer
                    .add_topic_with(&c.topic, type_name, encoding, data, &qos, &hash)
                {
                    Ok(id) => {
                        self.topics.insert(c.id, Some(id));
                    }
                    Err(BagError::TopicConflict { .. }) => {
                        self.notes.push(format!(
                            "{}: a second channel for topic {} with another type or QoS was dropped",
                            self.file.display(),
                            c.topic
                        ));
                        self.topics.insert(c.id, None);
                    }
                    Err(e) => return Err(e),
                }
            }
            Record::Message { header, data } => {
                if let Some(Some(id)) = self.topics.get(&header.channel_id) {
                    self.writer.write_with_publish_time(
                        *id,
                        header.log_time,
                        header.publish_time,
                        data,
                    )?;
                }
            }
            // The rosbag2 record describes the old, larger bag: finish() writes a new one.
            Record::Metadata(m) if m.name != "rosbag2" => {
                self.writer.write_raw_metadata(m)?;
            }
            Record::Attachment { header, data, .. } => {
                self.writer.attach(&mcap::Attachment {
                    log_time: header.log_time,
                    create_time: header.create_time,
                    name: header.name.clone(),
                    media_type: header.media_type.clone(),
                    data: std::borrow::Cow::Borrowed(data),
                })?;
            }
            _ => {}
        }
        Ok(())
    }
}

impl BagWriter {
    /// Copies a metadata record as it is.
    pub(crate) fn write_raw_metadata(&mut self, m: &mcap::records::Metadata) -> Result<()> {
        let path = self.mcap_path().to_path_buf();
        self.mcap_mut()?.write_metadata(m).map_err(mcap_err(path))
    }

    /// Copies an attachment as it is.
    pub(crate) fn attach(&mut self, a: &mcap::Attachment<'_>) -> Result<()> {
        let path = self.mcap_path().to_path_buf();
        self.mcap_mut()?.attach(a).map_err(mcap_err(path))
    }
}
