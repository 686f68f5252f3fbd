//! The PLC's view of the harvester: what the hitch load cell, the drive's speed pickup and the
//! radar report, filtered, sampled at the PLC cycle and quantised in the PLC's units.
//!
//! # Measurement chain (all parameters in [`PlcConfig`])
//! 1. **Load cell**: the hitch force (shovel draught plus the harvester body's resistances)
//!    through a first-order low-pass of time constant `load_filter_s` (default 0.25 s, corner
//!    0.64 Hz). Why: the raw draught oscillates at the vibration frequency (5–15 Hz); a 10 Hz
//!    PLC sampling it unfiltered would alias that ripple into slow fake swings. At 5 Hz the
//!    filter leaves 13 % of the ripple, at 12.5 Hz 5 %.
//! 2. **Sampling**: the filter output is read once per PLC cycle (`cycle_s`, default 0.1 s of
//!    simulated time), as a PLC task does.
//! 3. **Quantisation**: draught to `draught_resolution_n` (10 N, the CAN draft-force
//!    resolution), frequency to 0.05 Hz (pulse counting over a cycle), speed to 0.01 km/h,
//!    depth to 1 mm.
//!
//! Sensor gain and offset and an extra load-cell lag are optional measurement effects
//! ([`crate::plant::effects::MeasurementEffects`]), off by default.

use serde::{Deserialize, Serialize};

/// State of the vibration drive as the PLC reports it (values of `PlcStatus.vibration_state`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VibrationState {
    /// Drive stopped.
    Off = 0,
    /// Accelerating or braking towards the setpoint.
    Ramping = 1,
    /// At the setpoint.
    On = 2,
    /// Drive fault (the twin never raises it by itself).
    Fault = 3,
}

/// Parameters of the PLC measurement model.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlcConfig {
    /// PLC cycle, s of simulated time.
    pub cycle_s: f64,
    /// Time constant of the load-cell low-pass, s.
    pub load_filter_s: f64,
    /// Draught resolution, N.
    pub draught_resolution_n: f64,
    /// Frequency resolution, Hz.
    pub frequency_resolution_hz: f64,
    /// Speed resolution, km/h.
    pub speed_resolution_kmh: f64,
    /// Depth resolution, m.
    pub depth_resolution_m: f64,
    /// The drive counts as "on" when within this fraction of its setpoint.
    pub on_band: f64,
}

impl Default for PlcConfig {
    fn default() -> Self {
        Self {
            cycle_s: 0.1,
            load_filter_s: 0.25,
            draught_resolution_n: 10.0,
            frequency_resolution_hz: 0.05,
            speed_resolution_kmh: 0.01,
            depth_resolution_m: 0.001,
            on_band: 0.02,
        }
    }
}

impl PlcConfig {
    /// Checks the parameters, naming the first bad one.
    pub fn validate(&self) -> Result<(), String> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("plc.{name} = {v} must be a positive number"))
            }
        };
        pos("cycle_s", self.cycle_s)?;
        pos("draught_resolution_n", self.draught_resolution_n)?;
        pos("frequency_resolution_hz", self.frequency_resolution_hz)?;
        pos("speed_resolution_kmh", self.speed_resolution_kmh)?;
        pos("depth_resolution_m", self.depth_resolution_m)?;
        pos("on_band", self.on_band)?;
        if !(self.load_filter_s.is_finite() && self.load_filter_s >= 0.0) {
            return Err(format!(
                "plc.load_filter_s = {} must be >= 0 s",
                self.load_filter_s
            ));
        }
        Ok(())
    }
}

/// One PLC cycle's status, in the PLC's units: the content of `plc/status` and of the CAN
/// status frames.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlcSample {
    /// Simulated time of the cycle, s.
    pub time_s: f64,
    /// Cycle counter (+1 per cycle, wraps).
    pub sequence: u32,
    /// Filtered, quantised draught, N (positive resists forward motion).
    pub draught_n: f64,
    /// Measured vibration frequency, Hz.
    pub frequency_hz: f64,
    /// Vibration amplitude at the tip, m.
    pub amplitude_m: f64,
    /// Measured forward speed, km/h.
    pub speed_kmh: f64,
    /// Working depth, m.
    pub depth_m: f64,
    /// Frequency setpoint held, Hz.
    pub frequency_setpoint_hz: f64,
    /// Speed setpoint held, km/h.
    pub speed_setpoint_kmh: f64,
    /// Drive state.
    pub vibration_state: VibrationState,
}

impl PlcSample {
    /// Drawbar power from the PLC's own values, kW.
    pub fn drawbar_power_kw(&self) -> f64 {
        self.draught_n * self.speed_kmh / 3.6 / 1000.0
    }
}

/// Exact first-order low-pass over a step of length `dt` (input held over the step).
pub fn low_pass(y: f64, u: f64, tau: f64, dt: f64) -> f64 {
    if tau <= 0.0 {
        u
    } else {
        u + (y - u) * (-dt / tau).exp()
    }
}

/// Rounds to the nearest multiple of `step`.
pub fn quantise(x: f64, step: f64) -> f64 {
    (x / step).round() * step
}

/// The running measurement chain: filters updated every plant step, sampled at each cycle.
#[derive(Clone, Debug)]
pub struct PlcMeasurement {
    config: PlcConfig,
    /// Extra load-cell lag (a measurement effect), s.
    extra_lag_s: f64,
    filtered: f64,
    lagged: f64,
    primed: bool,
    next_cycle: f64,
    sequence: u32,
}

impl PlcMeasurement {
    /// A chain whose first cycle ends at `start + cycle_s`.
    pub fn new(config: PlcConfig, extra_lag_s: f64, start: f64) -> Self {
        Self {
            config,
            extra_lag_s: extra_lag_s.max(0.0),
            filtered: 0.0,
            lagged: 0.0,
            primed: false,
            next_cycle: start + config.cycle_s,
            sequence: 0,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &PlcConfig {
        &self.config
    }

    /// Feeds the hitch force (N) held over a step of `dt`; the first value primes the filter
    /// (a PLC powered up under load reads the load, not a ramp from zero).
    pub fn feed(&mut self, hitch_force_n: f64, dt: f64) {
        if !hitch_force_n.is_finite() {
            return;
        }
        if !self.primed {
            self.filtered = hitch_force_n;
            self.lagged = hitch_force_n;
            self.primed = true;
            return;
        }
        self.filtered = low_pass(self.filtered, hitch_force_n, self.config.load_filter_s, dt);
        self.lagged = low_pass(self.lagged, self.filtered, self.extra_lag_s, dt);
    }

    /// Load-cell output before sampling and quantisation, N.
    pub fn filtered_force(&self) -> f64 {
        self.lagged
    }

    /// Simulated time at which the next cycle ends, s.
    pub fn next_cycle(&self) -> f64 {
        self.next_cycle
    }

    /// Completes the cycle due at `next_cycle` from the current actuator state.
    #[allow(clippy::too_many_arguments)]
    pub fn sample(
        &mut self,
        gain: f64,
        offset_n: f64,
        frequency_hz: f64,
        amplitude_m: f64,
        speed_kmh: f64,
        depth_m: f64,
        setpoints: super::Setpoints,
    ) -> PlcSample {
        let c = &self.config;
        let state = if setpoints.frequency_hz == 0.0 && frequency_hz < c.frequency_resolution_hz {
            VibrationState::Off
        } else if (frequency_hz - setpoints.frequency_hz).abs()
            <= c.on_band * setpoints.frequency_hz.max(1.0)
        {
            VibrationState::On
        } else {
            VibrationState::Ramping
        };
        let s = PlcSample {
            time_s: self.next_cycle,
            sequence: self.sequence,
            draught_n: quantise(gain * self.lagged + offset_n, c.draught_resolution_n),
            frequency_hz: quantise(frequency_hz, c.frequency_resolution_hz),
            amplitude_m: quantise(amplitude_m, 1e-4),
            speed_kmh: quantise(speed_kmh, c.speed_resolution_kmh),
            depth_m: quantise(depth_m, c.depth_resolution_m),
            frequency_setpoint_hz: setpoints.frequency_hz,
            speed_setpoint_kmh: setpoints.speed_kmh,
            vibration_state: state,
        };
        self.sequence = self.sequence.wrapping_add(1);
        self.next_cycle += c.cycle_s;
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn filter_step_response_and_quantisation() {
        let mut m = PlcMeasurement::new(PlcConfig::default(), 0.0, 0.0);
        m.feed(0.0, 1e-3);
        for _ in 0..250 {
            m.feed(1000.0, 1e-3);
        }
        // One time constant: 1 − 1/e of the step.
        assert!(
            (m.filtered_force() - 632.1).abs() < 0.5,
            "{}",
            m.filtered_force()
        );
        let sp = super::super::Setpoints {
            frequency_hz: 10.0,
            speed_kmh: 2.0,
        };
        let s = m.sample(1.0, 0.0, 9.99, 0.01, 2.004, 0.2, sp);
        assert_eq!(s.draught_n, 630.0);
        assert_eq!(s.vibration_state, VibrationState::On);
        assert!((s.speed_kmh - 2.0).abs() < 1e-12);
        assert!((s.time_s - 0.1).abs() < 1e-12);
        let s2 = m.sample(1.0, 0.0, 5.0, 0.01, 2.0, 0.2, sp);
        assert_eq!(s2.sequence, 1);
        assert_eq!(s2.vibration_state, VibrationState::Ramping);
    }

    #[test]
    fn filter_attenuates_vibration_ripple() {
        // 5 Hz ripple of ±1000 N on 10 kN: the sampled values stay within ±15 % of the ripple.
        let mut m = PlcMeasurement::new(PlcConfig::default(), 0.0, 0.0);
        let dt = 1e-4;
        let mut worst: f64 = 0.0;
        for k in 0..60_000 {
            let t = k as f64 * dt;
            m.feed(
                10_000.0 + 1000.0 * (2.0 * std::f64::consts::PI * 5.0 * t).sin(),
                dt,
            );
            if t > 2.0 {
                worst = worst.max((m.filtered_force() - 10_000.0).abs());
            }
        }
        assert!(worst < 150.0 && worst > 100.0, "ripple left {worst} N");
    }
}
