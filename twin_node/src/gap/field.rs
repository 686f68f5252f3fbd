//! Steady field measurements: one row per operating point (a run held at one frequency and
//! speed and averaged, as the published trials report them), read from CSV with `#`
//! comments. The row order is kept as the run order (drift and run-order effects).
//!
//! An optional `kind` column marks auxiliary rows the field engineers record besides the
//! digging runs: `standstill` (machine at rest, shovel lifted, load cell read) and `tow`
//! (shovel lifted, driven). They carry no soil force, so they measure the load-cell offset
//! and the rolling resistance on their own ([`PointKind`]).

use super::{GapError, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// What a field row measured.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PointKind {
    /// A digging run at steady setpoints (the operating points the twin emulates).
    #[default]
    Dig,
    /// Machine at rest, shovel lifted, load cell read: no force on the hitch, so the reading
    /// is the load-cell offset.
    Standstill,
    /// Shovel lifted and driven (vibration off or on): no soil force, so the reading is the
    /// rolling resistance (through the load-cell gain) plus the offset.
    Tow,
}

impl PointKind {
    /// The values of the `kind` column.
    pub const NAMES: [&'static str; 3] = ["dig", "standstill", "tow"];

    /// Name as in the CSV.
    pub fn name(self) -> &'static str {
        match self {
            PointKind::Dig => "dig",
            PointKind::Standstill => "standstill",
            PointKind::Tow => "tow",
        }
    }

    /// Parses a `kind` cell; an empty cell is a digging run (backward compatible).
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "" | "dig" => Some(PointKind::Dig),
            "standstill" => Some(PointKind::Standstill),
            "tow" => Some(PointKind::Tow),
            _ => None,
        }
    }

    /// A standstill or tow row: calibration data, not an operating point.
    pub fn is_aux(self) -> bool {
        self != PointKind::Dig
    }

    /// For `skip_serializing_if`: files without auxiliary rows serialise as before.
    pub fn is_dig(&self) -> bool {
        *self == PointKind::Dig
    }
}

/// One steady field operating point.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FieldPoint {
    /// Vibration frequency, Hz.
    pub frequency_hz: f64,
    /// Forward speed, km/h.
    pub speed_kmh: f64,
    /// Mean draught at the hitch, N.
    pub draught_n: f64,
    /// Drawbar power, kW (if logged).
    pub drawbar_kw: Option<f64>,
    /// Position in the file (run order), from 0.
    pub order: usize,
    /// Digging run or auxiliary row (`kind` column; `dig` when absent).
    #[serde(default, skip_serializing_if = "PointKind::is_dig")]
    pub kind: PointKind,
}

/// Parses field CSV text; needs `frequency_hz`, `speed_kmh`, `draught_n` (extra columns are
/// kept out; `drawbar_kw` and `kind` are optional). Digging rows need speed > 0, standstill
/// rows speed 0, tow rows speed > 0; frequency >= 0 everywhere.
pub fn parse_field(text: &str) -> Result<Vec<FieldPoint>> {
    let body: String = text
        .lines()
        .filter(|l| !l.trim_start().starts_with('#') && !l.trim().is_empty())
        .collect::<Vec<_>>()
        .join("\n");
    let mut rd = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(body.as_bytes());
    let header = rd
        .headers()
        .map_err(|e| GapError::Field(format!("header: {e}")))?
        .clone();
    let col = |name: &str| header.iter().position(|h| h == name);
    let need = |name: &str| {
        col(name).ok_or_else(|| {
            GapError::Field(format!(
                "missing column '{name}' (have: {})",
                header.iter().collect::<Vec<_>>().join(", ")
            ))
        })
    };
    let (cf, cv, cd) = (
        need("frequency_hz")?,
        need("speed_kmh")?,
        need("draught_n")?,
    );
    let cp = col("drawbar_kw");
    let ck = col("kind");
    let mut out = Vec::new();
    for (i, rec) in rd.records().enumerate() {
        let rec = rec.map_err(|e| GapError::Field(format!("row {}: {e}", i + 1)))?;
        let num = |c: usize, name: &str| -> Result<f64> {
            let s = rec.get(c).unwrap_or("");
            let x: f64 = s.parse().map_err(|_| {
                GapError::Field(format!("row {}: {name} '{s}' is not a number", i + 1))
            })?;
            if !x.is_finite() {
                return Err(GapError::Field(format!("row {}: {name} is {x}", i + 1)));
            }
            Ok(x)
        };
        let kind = match ck {
            Some(c) => {
                let s = rec.get(c).unwrap_or("");
                PointKind::parse(s).ok_or_else(|| {
                    GapError::Field(format!(
                        "row {}: kind '{s}' is not one of {} (empty = dig)",
                        i + 1,
                        PointKind::NAMES.join(", ")
                    ))
                })?
            }
            None => PointKind::Dig,
        };
        let p = FieldPoint {
            frequency_hz: num(cf, "frequency_hz")?,
            speed_kmh: num(cv, "speed_kmh")?,
            draught_n: num(cd, "draught_n")?,
            drawbar_kw: match cp {
                Some(c) if !rec.get(c).unwrap_or("").is_empty() => Some(num(c, "drawbar_kw")?),
                _ => None,
            },
            order: i,
            kind,
        };
        match kind {
            PointKind::Dig if !(p.speed_kmh > 0.0 && p.frequency_hz >= 0.0) => {
                return Err(GapError::Field(format!(
                    "row {}: speed must be > 0 and frequency >= 0",
                    i + 1
                )));
            }
            PointKind::Standstill if !(p.speed_kmh == 0.0 && p.frequency_hz >= 0.0) => {
                return Err(GapError::Field(format!(
                    "row {}: a standstill row needs speed 0 (the machine at rest) and frequency >= 0; speed is {}",
                    i + 1,
                    p.speed_kmh
                )));
            }
            PointKind::Tow if !(p.speed_kmh > 0.0 && p.frequency_hz >= 0.0) => {
                return Err(GapError::Field(format!(
                    "row {}: a tow row needs speed > 0 (driven with the shovel lifted) and frequency >= 0",
                    i + 1
                )));
            }
            _ => {}
        }
        out.push(p);
    }
    if out.is_empty() {
        return Err(GapError::Field("no data rows".into()));
    }
    Ok(out)
}

/// Reads a field CSV file.
pub fn read_field(path: &Path) -> Result<Vec<FieldPoint>> {
    let text = std::fs::read_to_string(path).map_err(|e| GapError::Io {
        path: path.display().to_string(),
        source: e,
    })?;
    parse_field(&text)
}

/// Distinct levels of a factor (sorted), merging values within 1e-6.
pub fn levels(x: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut v: Vec<f64> = x.collect();
    v.sort_by(|a, b| a.total_cmp(b));
    v.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
    v
}

/// True when two operating points coincide (the field logs setpoints to 0.01).
pub fn same_point(f1: f64, v1: f64, f2: f64, v2: f64) -> bool {
    (f1 - f2).abs() < 0.02 && (v1 - v2).abs() < 0.02
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_comments_and_rejects_bad_rows() {
        let ok = "# c\nfrequency_hz,speed_kmh,draught_n,drawbar_kw\n5,1,100,0.1\n9.75,2,90,\n";
        let p = parse_field(ok).unwrap();
        assert_eq!(p.len(), 2);
        assert_eq!(p[1].drawbar_kw, None);
        assert_eq!(p[1].order, 1);
        let missing = "frequency_hz,draught_n\n5,100\n";
        assert!(parse_field(missing)
            .unwrap_err()
            .to_string()
            .contains("speed_kmh"));
        let nan = "frequency_hz,speed_kmh,draught_n\n5,1,NaN\n";
        assert!(parse_field(nan)
            .unwrap_err()
            .to_string()
            .contains("draught_n"));
        let text = "frequency_hz,speed_kmh,draught_n\n5,1,abc\n";
        assert!(parse_field(text)
            .unwrap_err()
            .to_string()
            .contains("not a number"));
        assert!(parse_field("frequency_hz,speed_kmh,draught_n\n").is_err());
        assert!(p.iter().all(|q| q.kind == PointKind::Dig));
    }

    #[test]
    fn kind_column_marks_auxiliary_rows() {
        let text = "frequency_hz,speed_kmh,draught_n,kind\n5,1,100,\n5,2,120,dig\n0,0,-40,standstill\n0,2,3010,tow\n9.75,0,-30,standstill\n";
        let p = parse_field(text).unwrap();
        let kinds: Vec<PointKind> = p.iter().map(|q| q.kind).collect();
        use PointKind::*;
        assert_eq!(kinds, [Dig, Dig, Standstill, Tow, Standstill]);
        assert_eq!(p[3].draught_n, 3010.0);
        assert_eq!(p[2].order, 2);
        // Serialised without the field for digging rows (reports of files without the
        // column stay as they were), with it for auxiliary ones.
        assert!(!serde_json::to_string(&p[0]).unwrap().contains("kind"));
        assert!(serde_json::to_string(&p[3])
            .unwrap()
            .contains("\"kind\":\"tow\""));
    }

    #[test]
    fn bad_kinds_and_speeds_are_rejected() {
        let err = |t: &str| parse_field(t).unwrap_err().to_string();
        let e = err("frequency_hz,speed_kmh,draught_n,kind\n5,1,100,dig\n0,0,10,parked\n");
        assert!(
            e.contains("row 2") && e.contains("'parked'") && e.contains("dig, standstill, tow"),
            "{e}"
        );
        let e = err("frequency_hz,speed_kmh,draught_n,kind\n5,1,100,\n0,1.5,10,standstill\n");
        assert!(
            e.contains("row 2") && e.contains("standstill row needs speed 0"),
            "{e}"
        );
        let e = err("frequency_hz,speed_kmh,draught_n,kind\n0,0,3000,tow\n");
        assert!(
            e.contains("row 1") && e.contains("tow row needs speed > 0"),
            "{e}"
        );
        // A digging row still needs a speed, with or without the column.
        let e = err("frequency_hz,speed_kmh,draught_n,kind\n5,0,100,dig\n");
        assert!(e.contains("speed must be > 0"), "{e}");
        let e = err("frequency_hz,speed_kmh,draught_n\n5,0,100\n");
        assert!(e.contains("speed must be > 0"), "{e}");
        // Case matters: the column is machine-written.
        assert!(err("frequency_hz,speed_kmh,draught_n,kind\n0,0,1,Standstill\n").contains("kind"));
    }
}
