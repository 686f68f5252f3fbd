//! The simulation box and its periodic axes.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

type Vec3 = Vector3<f64>;

/// An axis-aligned box; particles may leave it on non-periodic axes (walls are separate
/// objects), while periodic axes wrap.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Domain {
    /// Lower corner, m.
    pub lo: [f64; 3],
    /// Upper corner, m.
    pub hi: [f64; 3],
    /// Periodic flags for x, y, z.
    #[serde(default)]
    pub periodic: [bool; 3],
}

impl Domain {
    /// Box edge lengths.
    pub fn lengths(&self) -> Vec3 {
        Vec3::new(
            self.hi[0] - self.lo[0],
            self.hi[1] - self.lo[1],
            self.hi[2] - self.lo[2],
        )
    }

    /// Wraps a position into the box on periodic axes.
    #[inline]
    pub fn wrap(&self, p: &mut Vec3) {
        for a in 0..3 {
            if self.periodic[a] {
                let l = self.hi[a] - self.lo[a];
                let mut x = p[a];
                while x < self.lo[a] {
                    x += l;
                }
                while x >= self.hi[a] {
                    x -= l;
                }
                p[a] = x;
            }
        }
    }

    /// Shift vector for an image code (see [`image_code`]).
    #[inline]
    pub fn image_shift(&self, code: u8) -> Vec3 {
        let l = self.lengths();
        let (sx, sy, sz) = decode_image(code);
        Vec3::new(sx as f64 * l.x, sy as f64 * l.y, sz as f64 * l.z)
    }

    /// Checks the box is usable.
    pub fn validate(&self) -> Result<(), String> {
        for a in 0..3 {
            if !(self.lo[a].is_finite() && self.hi[a].is_finite() && self.hi[a] > self.lo[a]) {
                return Err(format!(
                    "domain axis {a}: lo = {} must be finite and below hi = {}",
                    self.lo[a], self.hi[a]
                ));
            }
        }
        Ok(())
    }
}

/// Encodes a periodic image offset (each in −1..=1) in one byte; 13 is "no shift".
#[inline]
pub fn image_code(sx: i32, sy: i32, sz: i32) -> u8 {
    ((sx + 1) + 3 * (sy + 1) + 9 * (sz + 1)) as u8
}

/// Inverse of [`image_code`].
#[inline]
pub fn decode_image(code: u8) -> (i32, i32, i32) {
    let c = code as i32;
    (c % 3 - 1, (c / 3) % 3 - 1, c / 9 - 1)
}

/// The code of the opposite shift.
#[inline]
pub fn invert_image(code: u8) -> u8 {
    26 - code
}

/// Image code meaning "no shift".
pub const NO_SHIFT: u8 = 13;
