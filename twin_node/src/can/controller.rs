//! PLC logic under test: a draught limiter that commands the vibration frequency over CAN.
//!
//! It reads only CAN frames (HarvesterStatus) and writes only CAN frames (VibrationCommand),
//! through the `msgs::can` codec of harvester.dbc, as PLC code on the real bus would. Used by
//! the `plc_controller` binary (over SocketCAN) and by the twin's closed-loop tests.
//!
//! Control law (a PI on frequency with conditional-integration anti-windup), evaluated once
//! per status frame (the 100 ms PLC cycle, so the law does not depend on the time scale):
//!
//! ```text
//! e = draught − limit                       (> 0: over the limit)
//! f = clamp(f_base + kp·e + I, f_min, f_max)
//! I += ki·e·T   unless f is saturated and e pushes further into the saturation
//! ```
//!
//! Why frequency up lowers draught: vibratory digging loosens the soil ahead of the share
//! when the vibration velocity exceeds the forward speed; above the limit the controller
//! vibrates harder, below it it falls back towards `f_min` to save hydraulic power.

use msgs::can::{CanError, CounterCheck, HarvesterStatus, VibrationCommand, HARVESTER_STATUS};

/// Settings of the limiter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LimiterConfig {
    /// Draught limit, N.
    pub limit_n: f64,
    /// Proportional gain, Hz per N.
    pub kp_hz_per_n: f64,
    /// Integral gain, Hz per N·s.
    pub ki_hz_per_n_s: f64,
    /// Frequency at zero error, Hz.
    pub base_hz: f64,
    /// Lowest commanded frequency, Hz (the drive's steady minimum or more).
    pub min_hz: f64,
    /// Highest commanded frequency, Hz.
    pub max_hz: f64,
    /// Status cycle, s (the DBC's 100 ms).
    pub cycle_s: f64,
}

impl Default for LimiterConfig {
    fn default() -> Self {
        Self {
            limit_n: 6000.0,
            kp_hz_per_n: 0.0005,
            ki_hz_per_n_s: 0.002,
            base_hz: 9.75,
            min_hz: 5.0,
            max_hz: 18.0,
            cycle_s: HARVESTER_STATUS.cycle_ms as f64 / 1000.0,
        }
    }
}

/// The limiter's state.
#[derive(Clone, Debug)]
pub struct DraughtLimiter {
    /// Settings.
    pub config: LimiterConfig,
    integral_hz: f64,
    status_counter: CounterCheck,
    command_counter: u8,
    /// Last commanded frequency, Hz.
    pub last_command_hz: f64,
}

impl DraughtLimiter {
    /// A limiter starting at `base_hz`.
    pub fn new(config: LimiterConfig) -> Self {
        Self {
            config,
            integral_hz: 0.0,
            status_counter: CounterCheck::default(),
            command_counter: 0,
            last_command_hz: config.base_hz,
        }
    }

    /// The frequency for one status (one PLC cycle).
    pub fn update(&mut self, draught_n: f64) -> f64 {
        let c = &self.config;
        let e = draught_n - c.limit_n;
        let unclamped = c.base_hz + c.kp_hz_per_n * e + self.integral_hz;
        let f = unclamped.clamp(c.min_hz, c.max_hz);
        let saturated_further =
            (unclamped >= c.max_hz && e > 0.0) || (unclamped <= c.min_hz && e < 0.0);
        if !saturated_further {
            self.integral_hz += c.ki_hz_per_n_s * e * c.cycle_s;
        }
        // Round to the command resolution so the frame carries exactly this value.
        self.last_command_hz = (f * 100.0).round() / 100.0;
        self.last_command_hz
    }

    /// Handles one HarvesterStatus frame: the VibrationCommand frame to send, or why the
    /// status was not used (bad length, checksum, repeated or stale counter).
    pub fn on_status(&mut self, data: &[u8]) -> Result<(HarvesterStatus, [u8; 8]), CanError> {
        let s = HarvesterStatus::decode(data)?;
        self.status_counter
            .check(HARVESTER_STATUS.name, s.counter)?;
        let f = self.update(s.draught_n);
        let frame = VibrationCommand {
            frequency_hz: f,
            counter: self.command_counter,
        }
        .encode()?;
        self.command_counter = (self.command_counter + 1) & 0x0F;
        Ok((s, frame))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A responsive surrogate plant: steady draught 9000 − 250·f N, through the drive's
    /// 0.4 s lag and the load cell's 0.25 s filter, sampled every 0.1 s.
    #[test]
    fn pi_settles_at_the_limit_on_a_responsive_plant() {
        let mut lim = DraughtLimiter::new(LimiterConfig {
            limit_n: 6000.0,
            ..LimiterConfig::default()
        });
        let (mut f_act, mut d) = (9.75, 9000.0 - 250.0 * 9.75);
        let mut cmd = 9.75;
        let mut trace = Vec::new();
        for _ in 0..600 {
            for _ in 0..100 {
                let dt = 0.001;
                f_act += (cmd - f_act) * dt / 0.4;
                d += (9000.0 - 250.0 * f_act - d) * dt / 0.25;
            }
            cmd = lim.update(d);
            trace.push((d, cmd));
        }
        let tail = &trace[trace.len() - 100..];
        for &(d, c) in tail {
            assert!(
                (d - 6000.0).abs() < 30.0,
                "draught {d} N not settled at 6000"
            );
            assert!((c - 12.0).abs() < 0.1, "command {c} Hz not settled at 12");
        }
        // Overshoot of the command stays bounded (no limit cycle into saturation).
        assert!(trace.iter().all(|&(_, c)| c < 16.0));
    }

    #[test]
    fn frames_in_frames_out() {
        let mut lim = DraughtLimiter::new(LimiterConfig::default());
        let st = HarvesterStatus {
            draught_n: 8000.0,
            frequency_hz: 9.75,
            speed_kmh: 2.0,
            depth_m: 0.2,
            counter: 4,
            vibration_state: 2,
        };
        let (_, cmd) = lim.on_status(&st.encode()).unwrap();
        let c = VibrationCommand::decode(&cmd).unwrap();
        assert!(c.frequency_hz > 9.75, "over the limit: more vibration");
        assert!(matches!(
            lim.on_status(&st.encode()),
            Err(CanError::RepeatedCounter { .. })
        ));
        let mut bad = HarvesterStatus { counter: 5, ..st }.encode();
        bad[1] ^= 1;
        assert!(matches!(
            lim.on_status(&bad),
            Err(CanError::BadChecksum { .. })
        ));
    }
}
