//! Field data import: CSV files of field measurements into bags.
//!
//! Two shapes are understood, told apart by a time column:
//! - **steady state** (`frequency_hz, speed_kmh, draught_n[, drawbar_kw, ...]`), one row per
//!   operating point held until the means settled, as in `data/field/clay_training.csv`:
//!   becomes one `harvester_msgs/msg/FieldObservation` per row on [`FIELD_TOPIC`]. No time
//!   series is invented: every observation carries the same stamp (zero or a given start).
//! - **time series** (`time_s` plus any of `draught_n, frequency_hz, speed_kmh, amplitude_m,
//!   depth_m, frequency_setpoint_hz, speed_setpoint_kmh`): becomes `PlcStatus` messages on
//!   [`PLC_TOPIC`] stamped with the row times.
//!
//! Lines starting with `#` are comments. Unknown columns are kept out of the messages (the
//! message has no place for them) and reported; a bad value is an error naming its line and
//! column.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use msgs::builtin_interfaces::Time;
use msgs::harvester_msgs::{FieldObservation, PlcStatus};
use msgs::std_msgs::Header;
use serde::Serialize;

use crate::error::{io_err, BagError, Result};
use crate::qos::Qos;
use crate::writer::{BagWriter, WriterOptions, WrittenBag};

/// Topic of imported steady-state observations.
pub const FIELD_TOPIC: &str = "/harvester/field/observation";
/// Topic of PLC status messages (imported time series, twin recordings).
pub const PLC_TOPIC: &str = "/harvester/plc/status";

/// Names accepted for the time column of a time series.
const TIME_COLUMNS: &[&str] = &["time_s", "t_s", "time"];

/// Options of [`import_csv`].
#[derive(Debug, Clone)]
pub struct ImportOptions {
    /// Soil name written into each observation (empty = not given).
    pub soil: String,
    /// Working depth, m (NaN = not given).
    pub depth_m: f64,
    /// Source name; `None` uses the CSV file stem.
    pub source: Option<String>,
    /// Stamp of steady-state observations and offset of time-series stamps, ns.
    pub start_ns: u64,
}

impl Default for ImportOptions {
    fn default() -> Self {
        ImportOptions {
            soil: String::new(),
            depth_m: f64::NAN,
            source: None,
            start_ns: 0,
        }
    }
}

/// A parsed field CSV.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum FieldData {
    /// One observation per operating point.
    Steady(Vec<FieldObservation>),
    /// Time-stamped PLC status samples (stamp = start + time column).
    Series(Vec<PlcStatus>),
}

/// A parsed CSV with the columns that had no place in the messages.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ParsedCsv {
    /// The data.
    pub data: FieldData,
    /// Columns not carried by the messages, with their values by row (NaN when empty).
    pub extra_columns: BTreeMap<String, Vec<f64>>,
}

/// What [`import_csv`] wrote.
#[derive(Debug, Clone)]
pub struct ImportReport {
    /// The bag.
    pub bag: WrittenBag,
    /// Topic written.
    pub topic: String,
    /// Messages written.
    pub messages: usize,
    /// Columns that were read but not stored.
    pub ignored_columns: Vec<String>,
}

/// Parses a field CSV (see the module doc for the two shapes).
pub fn parse_csv(path: impl AsRef<Path>, opts: &ImportOptions) -> Result<ParsedCsv> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(io_err(path))?;
    let source = opts.source.clone().unwrap_or_else(|| {
        path.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    });
    parse_csv_text(path, &text, opts, &source)
}

fn csv_err(path: &Path, line: u64, column: &str, reason: impl Into<String>) -> BagError {
    BagError::Csv {
        path: path.to_path_buf(),
        line,
        column: column.to_string(),
        reason: reason.into(),
    }
}

/// Parses CSV text; `path` only names the file in errors.
pub(crate) fn parse_csv_text(
    path: &Path,
    text: &str,
    opts: &ImportOptions,
    source: &str,
) -> Result<ParsedCsv> {
    let mut rdr = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .flexible(false)
        .from_reader(text.as_bytes());
    let headers: Vec<String> = rdr
        .headers()
        .map_err(|e| csv_err(path, 1, "", format!("cannot read the header row: {e}")))?
        .iter()
        .map(|h| h.to_ascii_lowercase())
        .collect();
    if headers.iter().all(|h| h.is_empty()) {
        return Err(csv_err(
            path,
            0,
            "",
            "no header row (file empty or only comments)",
        ));
    }
    let col = |name: &str| headers.iter().position(|h| h == name);
    let time_col = TIME_COLUMNS.iter().find_map(|c| col(c));
    let mut rows: Vec<(u64, Vec<f64>)> = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line());
            csv_err(path, line, "", e.to_string())
        })?;
        let line = rec.position().map_or(0, |p| p.line());
        let mut values = Vec::with_capacity(headers.len());
        for (i, cell) in rec.iter().enumerate() {
            let v = if cell.is_empty() || cell.eq_ignore_ascii_case("nan") {
                f64::NAN
            } else {
                cell.parse::<f64>().map_err(|_| {
                    csv_err(path, line, &headers[i], format!("{cell:?} is not a number"))
                })?
            };
            values.push(v);
        }
        rows.push((line, values));
    }
    if rows.is_empty() {
        return Err(csv_err(path, 0, "", "no data rows"));
    }
    let required = |name: &str, line: u64, row: &[f64]| -> Result<f64> {
        let i = col(name).ok_or_else(|| {
            csv_err(
                path,
                1,
                name,
                format!(
                    "missing column {name:?} (header has: {})",
                    headers.join(", ")
                ),
            )
        })?;
        let v = row[i];
        if !v.is_finite() {
            return Err(csv_err(path, line, name, "a value is required here"));
        }
        Ok(v)
    };
    let optional = |name: &str, row: &[f64]| col(name).map_or(f64::NAN, |i| row[i]);
    let mut used: Vec<&str> = Vec::new();
    let data = if let Some(tc) = time_col {
        let tname = headers[tc].clone();
        used.push(
            TIME_COLUMNS
                .iter()
                .find(|c| **c == tname)
                .copied()
                .unwrap_or("time_s"),
        );
        let known = [
            "draught_n",
            "frequency_hz",
            "speed_kmh",
            "amplitude_m",
            "depth_m",
            "frequency_setpoint_hz",
            "speed_setpoint_kmh",
        ];
        if !known.iter().any(|k| col(k).is_some()) {
            return Err(csv_err(
                path,
                1,
                "draught_n",
                format!("a time series needs at least one of {}", known.join(", ")),
            ));
        }
        used.extend(known);
        let mut out = Vec::with_capacity(rows.len());
        let mut last_t = f64::NEG_INFINITY;
        for (i, (line, row)) in rows.iter().enumerate() {
            let t = required(&tname, *line, row)?;
            if t < last_t {
                return Err(csv_err(
                    path,
                    *line,
                    &tname,
                    format!("time goes backwards ({t} after {last_t})"),
                ));
            }
            last_t = t;
            let stamp_ns = opts.start_ns as f64 + t * 1e9;
            if !(0.0..9.2e18).contains(&stamp_ns) {
                return Err(csv_err(
                    path,
                    *line,
                    &tname,
                    "time before zero or beyond the ROS time range",
                ));
            }
            let freq = optional("frequency_hz", row);
            let depth = optional("depth_m", row);
            out.push(PlcStatus {
                header: Header::new(Time::from_nanos(stamp_ns.round() as i64), "field"),
                sequence_number: i as u32,
                draught_force_n: optional("draught_n", row),
                vibration_frequency_hz: freq,
                vibration_amplitude_m: optional("amplitude_m", row),
                forward_speed_kmh: optional("speed_kmh", row),
                working_depth_m: if depth.is_nan() { opts.depth_m } else { depth },
                vibration_frequency_setpoint_hz: optional("frequency_setpoint_hz", row),
                forward_speed_setpoint_kmh: optional("speed_setpoint_kmh", row),
                vibration_state: if freq > 0.0 {
                    PlcStatus::VIBRATION_ON
                } else {
                    PlcStatus::VIBRATION_OFF
                },
            });
        }
        FieldData::Series(out)
    } else {
        used.extend(["frequency_hz", "speed_kmh", "draught_n", "drawbar_kw"]);
        let stamp = Time::from_nanos(i64::try_from(opts.start_ns).unwrap_or(i64::MAX));
        let mut out = Vec::with_capacity(rows.len());
        for (line, row) in &rows {
            let f = required("frequency_hz", *line, row)?;
            let v = required("speed_kmh", *line, row)?;
            let d = required("draught_n", *line, row)?;
            for (name, value) in [("frequency_hz", f), ("speed_kmh", v)] {
                if value < 0.0 {
                    return Err(csv_err(path, *line, name, "must not be negative"));
                }
            }
            out.push(FieldObservation {
                header: Header::new(stamp, ""),
                source: source.to_string(),
                label: format!("line {line}: {f} Hz, {v} km/h"),
                frequency_hz: f,
                speed_kmh: v,
                soil: opts.soil.clone(),
                depth_m: opts.depth_m,
                draught_n: d,
                drawbar_power_kw: optional("drawbar_kw", row),
            });
        }
        FieldData::Steady(out)
    };
    let extra_columns = headers
        .iter()
        .enumerate()
        .filter(|(_, h)| !used.contains(&h.as_str()))
        .map(|(i, h)| (h.clone(), rows.iter().map(|(_, r)| r[i]).collect()))
        .collect();
    Ok(ParsedCsv {
        data,
        extra_columns,
    })
}

/// Imports a field CSV as a bag in `out_dir` (a new directory).
pub fn import_csv(
    csv_path: impl AsRef<Path>,
    out_dir: impl AsRef<Path>,
    opts: &ImportOptions,
) -> Result<ImportReport> {
    let csv_path = csv_path.as_ref();
    let parsed = parse_csv(csv_path, opts)?;
    let ignored_columns: Vec<String> = parsed.extra_columns.keys().cloned().collect();
    if !ignored_columns.is_empty() {
        tracing::info!(
            "{}: columns {} have no field in the messages and are not stored",
            csv_path.display(),
            ignored_columns.join(", ")
        );
    }
    let mut w = BagWriter::create(out_dir.as_ref(), WriterOptions::default())?;
    let (topic, messages) = match &parsed.data {
        FieldData::Steady(obs) => {
            let id = w.add_message_topic::<FieldObservation>(FIELD_TOPIC, &Qos::default())?;
            for o in obs {
                w.write_message(id, stamp_ns(&o.header.stamp), o)?;
            }
            (FIELD_TOPIC, obs.len())
        }
        FieldData::Series(series) => {
            let id = w.add_message_topic::<PlcStatus>(PLC_TOPIC, &Qos::default())?;
            for s in series {
                w.write_message(id, stamp_ns(&s.header.stamp), s)?;
            }
            (PLC_TOPIC, series.len())
        }
    };
    let bag = w.finish()?;
    Ok(ImportReport {
        bag,
        topic: topic.to_string(),
        messages,
        ignored_columns,
    })
}

/// A ROS time as bag log time (negative times clamp to zero).
pub(crate) fn stamp_ns(t: &Time) -> u64 {
    u64::try_from(t.as_nanos()).unwrap_or(0)
}

/// The path of the CSV shipped with the repository (for tests and examples).
pub fn shipped_clay_csv() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/field/clay_training.csv")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<ParsedCsv> {
        parse_csv_text(Path::new("t.csv"), text, &ImportOptions::default(), "t")
    }

    #[test]
    fn bad_values_name_line_and_column() {
        let e = parse("# c\nfrequency_hz,speed_kmh,draught_n\n5,1,100\n5,x,200\n")
            .expect_err("bad value");
        let s = e.to_string();
        assert!(
            s.contains("line 4") && s.contains("speed_kmh") && s.contains("\"x\""),
            "{s}"
        );
        let e = parse("frequency_hz,draught_n\n5,100\n").expect_err("missing column");
        assert!(
            e.to_string().contains("missing column \"speed_kmh\""),
            "{e}"
        );
        let e = parse("frequency_hz,speed_kmh,draught_n\n5,1\n").expect_err("short row");
        assert!(e.to_string().contains("line 2"), "{e}");
        let e = parse("frequency_hz,speed_kmh,draught_n\n5,1,\n").expect_err("empty required");
        assert!(e.to_string().contains("draught_n"), "{e}");
        assert!(parse("# only comments\n").is_err());
        let e = parse("time_s,draught_n\n0,1\n-1,2\n").expect_err("backwards");
        assert!(
            e.to_string().contains("line 3") && e.to_string().contains("backwards"),
            "{e}"
        );
    }

    #[test]
    fn time_series_becomes_plc_status() {
        let p = parse("time_s,draught_n,frequency_hz,speed_kmh\n0.0,10,5,1\n0.1,11,5,1\n")
            .expect("series");
        let FieldData::Series(s) = p.data else {
            panic!("expected a series")
        };
        assert_eq!(s.len(), 2);
        assert_eq!(s[1].header.stamp.as_nanos(), 100_000_000);
        assert_eq!(s[1].draught_force_n, 11.0);
        assert_eq!(s[1].sequence_number, 1);
        assert!(s[0].vibration_amplitude_m.is_nan());
        assert_eq!(s[0].vibration_state, PlcStatus::VIBRATION_ON);
    }
}
