//! Parsers for particle input that the scene files and benchmarks use (text in, data out).

use crate::particles::ParticleInit;
use nalgebra::Vector3;

/// Errors parsing particle text.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum InputError {
    /// A line does not have the expected columns.
    #[error("line {line}: {why} (expected `id x y z radius`, SI units; '#' starts a comment)")]
    BadLine {
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        why: String,
    },
    /// The same id appears twice.
    #[error("line {line}: particle id {id} appears twice; ids must be unique")]
    DuplicateId {
        /// 1-based line number.
        line: usize,
        /// The id.
        id: u64,
    },
    /// No particle in the file.
    #[error("no particles found: the file is empty or all comments")]
    Empty,
}

/// Parses `id x y z radius` lines (whitespace-separated, `#` comments) into spheres at rest.
pub fn parse_xyzr(text: &str, material: u16) -> Result<Vec<ParticleInit>, InputError> {
    let mut out = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for (k, raw) in text.lines().enumerate() {
        let line = k + 1;
        let body = raw.split('#').next().unwrap_or("").trim();
        if body.is_empty() {
            continue;
        }
        let cols: Vec<&str> = body.split_whitespace().collect();
        if cols.len() != 5 {
            return Err(InputError::BadLine {
                line,
                why: format!("found {} columns", cols.len()),
            });
        }
        let id: u64 = cols[0].parse().map_err(|_| InputError::BadLine {
            line,
            why: format!("id '{}' is not a non-negative integer", cols[0]),
        })?;
        let mut v = [0.0; 4];
        for (slot, c) in v.iter_mut().zip(&cols[1..]) {
            *slot = c
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| InputError::BadLine {
                    line,
                    why: format!("'{c}' is not a finite number"),
                })?;
        }
        if v[3] <= 0.0 {
            return Err(InputError::BadLine {
                line,
                why: format!("radius {} must be positive", v[3]),
            });
        }
        if !seen.insert(id) {
            return Err(InputError::DuplicateId { line, id });
        }
        out.push(ParticleInit::at_rest(
            id,
            Vector3::new(v[0], v[1], v[2]),
            v[3],
            material,
        ));
    }
    if out.is_empty() {
        return Err(InputError::Empty);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_rejects_clearly() {
        let p = parse_xyzr("# c\n1 0 0 0.1 0.005\n\n2 1e-2 0 0.1 0.005 # x\n", 0).unwrap();
        assert_eq!(p.len(), 2);
        assert_eq!(p[1].pos.x, 0.01);
        let e = parse_xyzr("1 0 0 nan 0.1\n", 0).unwrap_err();
        assert!(e.to_string().contains("line 1"));
        assert!(matches!(
            parse_xyzr("1 0 0 0\n", 0),
            Err(InputError::BadLine { .. })
        ));
        assert!(matches!(
            parse_xyzr("1 0 0 0 1\n1 0 0 0 1\n", 0),
            Err(InputError::DuplicateId { .. })
        ));
        assert_eq!(parse_xyzr("# nothing\n", 0).unwrap_err(), InputError::Empty);
    }
}
