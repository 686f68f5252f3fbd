//! Steady field measurements: one row per operating point (a run held at one frequency and
//! speed and averaged, as the published trials report them), read from CSV with `#`
//! comments. The row order is kept as the run order (drift and run-order effects).

use super::{GapError, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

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
}

/// Parses field CSV text; needs `frequency_hz`, `speed_kmh`, `draught_n` (extra columns are
/// kept out; `drawbar_kw` is optional).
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
        let p = FieldPoint {
            frequency_hz: num(cf, "frequency_hz")?,
            speed_kmh: num(cv, "speed_kmh")?,
            draught_n: num(cd, "draught_n")?,
            drawbar_kw: match cp {
                Some(c) if !rec.get(c).unwrap_or("").is_empty() => Some(num(c, "drawbar_kw")?),
                _ => None,
            },
            order: i,
        };
        if !(p.speed_kmh > 0.0 && p.frequency_hz >= 0.0) {
            return Err(GapError::Field(format!(
                "row {}: speed must be > 0 and frequency >= 0",
                i + 1
            )));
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
    }
}
