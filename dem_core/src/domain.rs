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
                let (lo, hi) = (self.lo[a], self.hi[a]);
                let l = hi - lo;
                let mut x = p[a];
                // One box length either way is all a particle moves between two builds; a
                // farther one (a blow-up) is wrapped in one step, not by a loop that never
                // ends for a huge or infinite coordinate (which becomes NaN, and the
                // neighbour build reports it).
                if x < lo {
                    x += l;
                } else if x >= hi {
                    x -= l;
                }
                if !(lo..hi).contains(&x) {
                    let w = lo + (x - lo).rem_euclid(l);
                    x = if !x.is_finite() {
                        f64::NAN
                    } else if w < hi {
                        w
                    } else {
                        lo
                    };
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_takes_one_step_however_far_a_particle_went() {
        let d = Domain {
            lo: [0.0, -0.1, 0.0],
            hi: [1.0, 0.1, 1.0],
            periodic: [true, true, false],
        };
        let wrapped = |x: f64, y: f64| {
            let mut p = Vec3::new(x, y, 5.0);
            d.wrap(&mut p);
            p
        };
        // One box length out: one addition, as always (these bits are in every result).
        assert_eq!(wrapped(-0.25, 0.15).x, -0.25 + 1.0);
        assert_eq!(wrapped(-0.25, 0.15).y, 0.15 - 0.2);
        assert_eq!(wrapped(0.5, 0.0), Vec3::new(0.5, 0.0, 5.0), "inside stays");
        assert_eq!(
            wrapped(1.0, -0.1).x,
            0.0,
            "the upper face belongs to the next box"
        );
        // A blow-up: far out is wrapped in one step (a loop of additions would take 10^12
        // turns here), an infinite coordinate becomes NaN for the neighbour build to report.
        let far = wrapped(1e12 + 0.25, -3e9);
        assert!(
            (0.0..1.0).contains(&far.x) && (-0.1..0.1).contains(&far.y),
            "{far:?}"
        );
        assert!((far.x - 0.25).abs() < 1e-3, "{far:?}");
        assert!(wrapped(f64::INFINITY, 0.0).x.is_nan());
        assert!(wrapped(0.5, f64::NEG_INFINITY).y.is_nan());
        assert_eq!(wrapped(0.5, 0.0).z, 5.0, "open axes untouched");
    }
}
