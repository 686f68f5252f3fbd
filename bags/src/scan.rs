//! A forgiving record scanner for MCAP files that may be truncated, killed mid-write or
//! damaged: it walks the records from the start, opens every chunk (also the one a killed
//! writer left open, whose header still holds placeholder lengths), hands each intact record
//! to a callback, and reports where and why the readable data ends.
//!
//! The `mcap` crate's readers stop at the first bad record; recovery needs to go on past a
//! damaged chunk and to salvage the records of a half-written one, hence this module.

use std::collections::BTreeMap;
use std::io::Read;

use mcap::records::{op, ChunkHeader, Record};
use serde::Serialize;

use crate::error::{BagError, Result};

/// How the readable data of a file ends.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub enum ScanEnd {
    /// Footer and end magic found: the file was finished.
    Complete,
    /// The file stops inside a record or before the footer.
    Truncated {
        /// Byte offset where the incomplete record starts (or the file ends).
        offset: u64,
        /// What is missing.
        what: String,
    },
    /// A record could not be framed (bad opcode or length) and no later chunk was found.
    Corrupt {
        /// Byte offset of the bad record.
        offset: u64,
        /// What is wrong.
        what: String,
    },
}

/// Counts of one scan; `damage` lists every problem found on the way.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ScanStats {
    /// Complete messages handed to the callback.
    pub messages: u64,
    /// Messages per topic (by channel topic name).
    pub per_topic: BTreeMap<String, u64>,
    /// Earliest message log time, ns.
    pub start_ns: Option<u64>,
    /// Latest message log time, ns.
    pub end_ns: Option<u64>,
    /// Intact chunks read whole.
    pub complete_chunks: u64,
    /// Chunks read only in part (cut, left open by a killed writer, or damaged).
    pub partial_chunks: u64,
    /// Offset up to which the file was understood.
    pub readable_bytes: u64,
    /// Size of the file.
    pub file_bytes: u64,
    /// Messages left out because their chunk failed its CRC check.
    pub dropped_messages: u64,
    /// Problems met (damaged chunks, skipped bytes), in file order.
    pub damage: Vec<String>,
    /// Profile of the header record.
    pub profile: Option<String>,
    /// Library of the header record.
    pub library: Option<String>,
}

impl ScanStats {
    fn count(&mut self, topic: &str, log_time: u64) {
        self.messages += 1;
        if let Some(n) = self.per_topic.get_mut(topic) {
            *n += 1;
        } else {
            self.per_topic.insert(topic.to_string(), 1);
        }
        self.start_ns = Some(self.start_ns.map_or(log_time, |s| s.min(log_time)));
        self.end_ns = Some(self.end_ns.map_or(log_time, |e| e.max(log_time)));
    }
}

/// True when `buf` starts like an MCAP file (or is a cut-off prefix of the magic).
pub(crate) fn check_magic(path: &std::path::Path, buf: &[u8]) -> Result<()> {
    let n = buf.len().min(mcap::MAGIC.len());
    if buf[..n] == mcap::MAGIC[..n] && !buf.is_empty() {
        return Ok(());
    }
    let detail = if buf.is_empty() {
        "the file is empty".to_string()
    } else {
        let head: String = buf
            .iter()
            .take(8)
            .map(|b| {
                if b.is_ascii_graphic() {
                    (*b as char).to_string()
                } else {
                    format!("\\x{b:02x}")
                }
            })
            .collect();
        format!("it starts with \"{head}\", not the MCAP magic \"\\x89MCAP0\\r\\n\"")
    };
    Err(BagError::NotMcap {
        path: path.to_path_buf(),
        detail,
    })
}

/// Scans `buf` (a whole MCAP file, magic checked by the caller) and calls `on_record` for
/// every intact record outside the summary section, chunk contents unpacked. Chunks that
/// fail their CRC are left out unless `keep_unverified`.
pub(crate) fn scan(
    buf: &[u8],
    keep_unverified: bool,
    on_record: &mut dyn FnMut(&Record<'_>) -> Result<()>,
) -> Result<(ScanEnd, ScanStats)> {
    let mut st = ScanStats {
        file_bytes: buf.len() as u64,
        ..ScanStats::default()
    };
    let mut channels: BTreeMap<u16, String> = BTreeMap::new();
    let magic = mcap::MAGIC.len();
    if buf.len() < magic {
        return Ok((
            ScanEnd::Truncated {
                offset: 0,
                what: format!("only {} bytes: not even the start magic", buf.len()),
            },
            st,
        ));
    }
    let mut pos = magic;
    let mut in_summary = false;
    loop {
        st.readable_bytes = pos as u64;
        let rest = buf.len() - pos;
        if rest == 0 {
            return Ok((
                ScanEnd::Truncated {
                    offset: pos as u64,
                    what: "the file ends without summary and footer".into(),
                },
                st,
            ));
        }
        if rest < 9 {
            return Ok((
                ScanEnd::Truncated {
                    offset: pos as u64,
                    what: format!("the file ends inside a record header ({rest} of 9 bytes)"),
                },
                st,
            ));
        }
        let opcode = buf[pos];
        let len = u64::from_le_bytes(buf[pos + 1..pos + 9].try_into().unwrap_or([0xff; 8]));
        let valid_op = (op::HEADER..=op::DATA_END).contains(&opcode) || opcode >= 0x80;
        if !valid_op {
            match resync(buf, pos + 1) {
                Some(next) => {
                    st.damage.push(format!(
                        "bytes {pos}..{next}: invalid record opcode 0x{opcode:02x}; skipped to the next chunk"
                    ));
                    pos = next;
                    continue;
                }
                None => {
                    return Ok((
                        ScanEnd::Corrupt {
                            offset: pos as u64,
                            what: format!("invalid record opcode 0x{opcode:02x}"),
                        },
                        st,
                    ))
                }
            }
        }
        let body_start = pos + 9;
        if len > (rest - 9) as u64 {
            if opcode == op::CHUNK && !in_summary {
                salvage_open_chunk(&buf[body_start..], pos, &mut channels, &mut st, on_record)?;
            }
            let what = if len == u64::MAX {
                format!(
                    "record 0x{opcode:02x} was still being written (placeholder length): the writer was killed"
                )
            } else {
                format!(
                    "record 0x{opcode:02x} needs {len} bytes, only {} are left",
                    rest - 9
                )
            };
            return Ok((
                ScanEnd::Truncated {
                    offset: pos as u64,
                    what,
                },
                st,
            ));
        }
        let body = &buf[body_start..body_start + len as usize];
        let next = body_start + len as usize;
        if opcode == op::FOOTER {
            // Also a footer without a summary section, which the spec allows.
            st.readable_bytes = next as u64;
            let end_ok = buf.len() >= next + magic && buf[next..next + magic] == *mcap::MAGIC;
            return Ok((
                if end_ok {
                    ScanEnd::Complete
                } else {
                    ScanEnd::Truncated {
                        offset: next as u64,
                        what: "the end magic after the footer is missing".into(),
                    }
                },
                st,
            ));
        }
        if in_summary {
            pos = next;
            continue;
        }
        match mcap::parse_record(opcode, body) {
            Ok(Record::Chunk { header, data }) => {
                let complete = read_chunk(
                    &header,
                    &data,
                    pos,
                    keep_unverified,
                    &mut channels,
                    &mut st,
                    on_record,
                )?;
                if complete {
                    st.complete_chunks += 1;
                } else {
                    st.partial_chunks += 1;
                }
            }
            Ok(Record::DataEnd(_)) => in_summary = true,
            Ok(record) => {
                handle(&record, &mut channels, &mut st, on_record)?;
            }
            Err(e) => st
                .damage
                .push(format!("record 0x{opcode:02x} at byte {pos}: {e}; skipped")),
        }
        pos = next;
    }
}

/// Bookkeeping for one intact record, then the callback.
fn handle(
    record: &Record<'_>,
    channels: &mut BTreeMap<u16, String>,
    st: &mut ScanStats,
    on_record: &mut dyn FnMut(&Record<'_>) -> Result<()>,
) -> Result<()> {
    match record {
        Record::Header(h) => {
            st.profile = Some(h.profile.clone());
            st.library = Some(h.library.clone());
        }
        Record::Channel(c) => {
            channels.insert(c.id, c.topic.clone());
        }
        Record::Message { header, .. } => match channels.get(&header.channel_id) {
            Some(topic) => st.count(topic, header.log_time),
            None => {
                st.damage.push(format!(
                    "message on unknown channel {} dropped",
                    header.channel_id
                ));
                return Ok(());
            }
        },
        _ => {}
    }
    on_record(record)
}

/// Decompresses and walks a chunk whose record is complete; returns whether every byte of it
/// was intact.
fn read_chunk(
    header: &ChunkHeader,
    data: &[u8],
    offset: usize,
    keep_unverified: bool,
    channels: &mut BTreeMap<u16, String>,
    st: &mut ScanStats,
    on_record: &mut dyn FnMut(&Record<'_>) -> Result<()>,
) -> Result<bool> {
    let (raw, err) = decompress(&header.compression, data, Some(header.uncompressed_size));
    let mut intact = err.is_none();
    if let Some(e) = err {
        st.damage.push(format!(
            "chunk at byte {offset}: {e}; kept the {} bytes decoded before the damage",
            raw.len()
        ));
    } else if raw.len() as u64 != header.uncompressed_size {
        intact = false;
        st.damage.push(format!(
            "chunk at byte {offset}: {} bytes decoded, header says {}",
            raw.len(),
            header.uncompressed_size
        ));
    } else if header.uncompressed_crc != 0 && crc32fast::hash(&raw) != header.uncompressed_crc {
        if !keep_unverified {
            // Which of its records are damaged cannot be told: leave the whole chunk out, but
            // keep the channel and schema records it defines (later chunks need them).
            let mut probe = ScanStats::default();
            let mut probe_channels = channels.clone();
            walk_records(&raw, offset, &mut probe_channels, &mut probe, &mut |_| {
                Ok(())
            })?;
            walk_records(
                &raw,
                offset,
                channels,
                &mut ScanStats::default(),
                &mut |r| match r {
                    Record::Message { .. } => Ok(()),
                    other => on_record(other),
                },
            )?;
            st.dropped_messages += probe.messages;
            let range = match (probe.start_ns, probe.end_ns) {
                (Some(a), Some(b)) => {
                    format!(", log time {:.3}–{:.3} s", a as f64 * 1e-9, b as f64 * 1e-9)
                }
                _ => String::new(),
            };
            st.damage.push(format!(
                "chunk at byte {offset}: CRC mismatch: its {} messages{range} were left out \
                 (`twin bag recover --keep-unverified` keeps them, possibly damaged)",
                probe.messages
            ));
            return Ok(false);
        }
        intact = false;
        st.damage.push(format!(
            "chunk at byte {offset}: CRC mismatch; its records were kept but may be damaged"
        ));
    }
    let whole = walk_records(&raw, offset, channels, st, on_record)?;
    if !whole && intact {
        intact = false;
        st.damage.push(format!(
            "chunk at byte {offset}: its records do not fill it; kept those before the damage"
        ));
    }
    Ok(intact)
}

/// Reads what it can of a chunk whose record runs past the end of the file.
fn salvage_open_chunk(
    body: &[u8],
    offset: usize,
    channels: &mut BTreeMap<u16, String>,
    st: &mut ScanStats,
    on_record: &mut dyn FnMut(&Record<'_>) -> Result<()>,
) -> Result<()> {
    // Chunk header: start, end (u64), uncompressed size (u64), CRC (u32), compression
    // (u32 length + bytes), compressed size (u64); then the compressed records.
    let fixed = 8 + 8 + 8 + 4;
    let Some(clen) = body
        .get(fixed..fixed + 4)
        .and_then(|b| b.try_into().ok())
        .map(u32::from_le_bytes)
    else {
        return Ok(());
    };
    let name_end = fixed + 4 + clen as usize;
    let Some(name) = body
        .get(fixed + 4..name_end)
        .and_then(|b| std::str::from_utf8(b).ok())
    else {
        return Ok(());
    };
    let Some(csize) = body
        .get(name_end..name_end + 8)
        .and_then(|b| b.try_into().ok())
        .map(u64::from_le_bytes)
    else {
        return Ok(());
    };
    let mut data = &body[name_end + 8..];
    if csize != u64::MAX && (csize as usize) < data.len() {
        data = &data[..csize as usize];
    }
    let (raw, _) = decompress(name, data, None);
    let before = st.messages;
    walk_records(&raw, offset, channels, st, on_record)?;
    st.partial_chunks += 1;
    st.damage.push(format!(
        "chunk at byte {offset} is incomplete: {} messages salvaged from its first {} bytes",
        st.messages - before,
        data.len()
    ));
    Ok(())
}

/// Walks the records of decompressed chunk data; false when it stops before the end.
fn walk_records(
    raw: &[u8],
    chunk_offset: usize,
    channels: &mut BTreeMap<u16, String>,
    st: &mut ScanStats,
    on_record: &mut dyn FnMut(&Record<'_>) -> Result<()>,
) -> Result<bool> {
    let mut pos = 0usize;
    while pos < raw.len() {
        if raw.len() - pos < 9 {
            return Ok(false);
        }
        let opcode = raw[pos];
        let len = u64::from_le_bytes(raw[pos + 1..pos + 9].try_into().unwrap_or([0xff; 8]));
        if len > (raw.len() - pos - 9) as u64 {
            return Ok(false);
        }
        let body = &raw[pos + 9..pos + 9 + len as usize];
        match mcap::parse_record(opcode, body) {
            Ok(record) => handle(&record, channels, st, on_record)?,
            Err(e) => {
                st.damage.push(format!(
                    "chunk at byte {chunk_offset}: record at chunk offset {pos}: {e}; rest of the chunk skipped"
                ));
                return Ok(false);
            }
        }
        pos += 9 + len as usize;
    }
    Ok(true)
}

/// Decompresses chunk data as far as it goes: the bytes decoded and, if it stopped early,
/// why. Stops at `limit` bytes when given (the header's uncompressed size).
fn decompress(compression: &str, data: &[u8], limit: Option<u64>) -> (Vec<u8>, Option<String>) {
    let cap = limit.map_or(usize::MAX, |l| usize::try_from(l).unwrap_or(usize::MAX));
    match compression {
        "" => {
            let n = data.len().min(cap);
            (data[..n].to_vec(), None)
        }
        "zstd" => match zstd::stream::read::Decoder::with_buffer(data) {
            Ok(mut d) => read_lenient(&mut d, cap),
            Err(e) => (Vec::new(), Some(format!("zstd: {e}"))),
        },
        "lz4" => match lz4::Decoder::new(data) {
            Ok(mut d) => read_lenient(&mut d, cap),
            Err(e) => (Vec::new(), Some(format!("lz4: {e}"))),
        },
        other => (
            Vec::new(),
            Some(format!("unsupported chunk compression {other:?}")),
        ),
    }
}

fn read_lenient(r: &mut dyn Read, cap: usize) -> (Vec<u8>, Option<String>) {
    let mut out = Vec::new();
    let mut block = vec![0u8; 64 * 1024];
    loop {
        if out.len() >= cap {
            out.truncate(cap);
            return (out, None);
        }
        match r.read(&mut block) {
            Ok(0) => return (out, None),
            Ok(n) => out.extend_from_slice(&block[..n]),
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return (out, Some(format!("decompression stopped: {e}"))),
        }
    }
}

/// Finds the next offset after `from` that frames a plausible complete chunk record.
fn resync(buf: &[u8], from: usize) -> Option<usize> {
    (from..buf.len().saturating_sub(9)).find(|&p| {
        if buf[p] != op::CHUNK {
            return false;
        }
        let Ok(len_bytes) = buf[p + 1..p + 9].try_into() else {
            return false;
        };
        let len = u64::from_le_bytes(len_bytes);
        if len < 40 || len > (buf.len() - p - 9) as u64 {
            return false;
        }
        match mcap::parse_record(op::CHUNK, &buf[p + 9..p + 9 + len as usize]) {
            Ok(Record::Chunk { header, data }) => {
                matches!(header.compression.as_str(), "" | "zstd" | "lz4")
                    && header.compressed_size == data.len() as u64
                    && header.message_start_time <= header.message_end_time
            }
            _ => false,
        }
    })
}
