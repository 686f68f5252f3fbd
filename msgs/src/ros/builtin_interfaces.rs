//! `builtin_interfaces`: ROS time.

use serde::{Deserialize, Serialize};

use super::ros_message;

/// `builtin_interfaces/msg/Time`: a point in ROS time (simulated time in the twin).
///
/// Negative times keep `nanosec` in `[0, 1e9)`: -1.7 s is `{sec: -2, nanosec: 300_000_000}`.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize,
)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds to add to `sec`, in `[0, 1e9)`.
    pub nanosec: u32,
}

ros_message!(
    Time,
    "builtin_interfaces/msg/Time",
    include_str!("../../ros_std/builtin_interfaces/msg/Time.msg"),
    [("sec", "int32"), ("nanosec", "uint32")]
);

impl Time {
    /// Time zero.
    pub const ZERO: Time = Time { sec: 0, nanosec: 0 };

    /// From nanoseconds; saturates outside the `i32` seconds range (years ±68).
    pub fn from_nanos(nanos: i64) -> Time {
        let sec = nanos.div_euclid(1_000_000_000);
        let nanosec = nanos.rem_euclid(1_000_000_000) as u32;
        if sec > i64::from(i32::MAX) {
            Time {
                sec: i32::MAX,
                nanosec: 999_999_999,
            }
        } else if sec < i64::from(i32::MIN) {
            Time {
                sec: i32::MIN,
                nanosec: 0,
            }
        } else {
            Time {
                sec: sec as i32,
                nanosec,
            }
        }
    }

    /// Nanoseconds since time zero.
    pub fn as_nanos(self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }

    /// From seconds, rounded to the nearest nanosecond (NaN gives zero, infinities saturate).
    pub fn from_secs_f64(secs: f64) -> Time {
        // `as` saturates and maps NaN to 0, which is what we want here.
        Time::from_nanos((secs * 1e9).round() as i64)
    }

    /// Seconds since time zero.
    pub fn as_secs_f64(self) -> f64 {
        f64::from(self.sec) + f64::from(self.nanosec) * 1e-9
    }
}
