//! `/diagnostics` (`diagnostic_msgs/msg/DiagnosticArray`), in `diagnostic_updater` style: one
//! array per wall second (the runtime's diagnostics period), plus one at once when a setpoint
//! is rejected, with three statuses:
//!
//! - `<node>: real-time runtime`: requested and achieved real-time factor, step time,
//!   overruns, particles. WARN when the achieved factor is below 95 % of the requested one
//!   (the DEM cannot keep up; stamps stay simulated time, so this is the only place it shows);
//!   ERROR when the plant stopped on an error.
//! - `<node>: setpoints`: accepted/rejected counts, malformed messages, the held setpoints and
//!   the last rejections with their reasons. WARN when a setpoint was rejected or a malformed
//!   message dropped since the previous array.
//! - `<node>: plant`: soil, shovel, preset, actual frequency and speed, last PLC values.

use super::params::NodeParams;
use super::topics::stamp;
use crate::runtime::falls_behind;
use crate::runtime::RuntimeDiagnostics;
use dem_core::plant::PlcSample;
use msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use msgs::std_msgs::Header;
use std::collections::VecDeque;

/// How many recent rejections `/diagnostics` lists.
const KEEP_REJECTIONS: usize = 5;

/// What the diagnostics report, accumulated from the runtime events.
#[derive(Debug)]
pub struct DiagState {
    node: String,
    params: NodeParams,
    runtime: Option<RuntimeDiagnostics>,
    plc: Option<PlcSample>,
    rejections: VecDeque<(f64, String)>,
    rejected_since_report: u64,
    malformed: u64,
    malformed_since_report: u64,
    stopped: bool,
}

impl DiagState {
    /// Empty state for the node `node` (fully qualified name).
    pub fn new(node: &str, params: NodeParams) -> Self {
        Self {
            node: node.to_string(),
            params,
            runtime: None,
            plc: None,
            rejections: VecDeque::new(),
            rejected_since_report: 0,
            malformed: 0,
            malformed_since_report: 0,
            stopped: false,
        }
    }

    /// Latest runtime figures; `stopped` for the final ones.
    pub fn runtime(&mut self, d: RuntimeDiagnostics, stopped: bool) {
        self.runtime = Some(d);
        self.stopped |= stopped;
    }

    /// Latest PLC sample.
    pub fn plc(&mut self, s: PlcSample) {
        self.plc = Some(s);
    }

    /// A setpoint the plant refused, with its reason.
    pub fn rejected(&mut self, time_s: f64, reason: String) {
        if self.rejections.len() == KEEP_REJECTIONS {
            self.rejections.pop_front();
        }
        self.rejections.push_back((time_s, reason));
        self.rejected_since_report += 1;
    }

    /// A message on a command topic that could not be decoded.
    pub fn malformed(&mut self, topic: &str, reason: &str) {
        self.malformed += 1;
        self.malformed_since_report += 1;
        let t = self.sim_time();
        self.rejections
            .push_back((t, format!("malformed message on {topic}: {reason}")));
        if self.rejections.len() > KEEP_REJECTIONS {
            self.rejections.pop_front();
        }
    }

    /// Malformed messages so far.
    pub fn malformed_count(&self) -> u64 {
        self.malformed
    }

    fn sim_time(&self) -> f64 {
        let r = self.runtime.as_ref().map_or(0.0, |d| d.sim_time_s);
        let p = self.plc.as_ref().map_or(0.0, |s| s.time_s);
        r.max(p)
    }

    /// The array to publish now (clears the "since the previous array" flags).
    pub fn report(&mut self) -> DiagnosticArray {
        let t = self.sim_time();
        let d = self.runtime.clone().unwrap_or_default();
        let hw = format!("harvester-twin {}", self.params.preset);
        let mut status = vec![
            self.runtime_status(&d, &hw),
            self.setpoint_status(&d, &hw),
            self.plant_status(&d, &hw),
        ];
        if let Some(c) = &d.can {
            status.push(self.can_status(c, &hw));
        }
        self.rejected_since_report = 0;
        self.malformed_since_report = 0;
        DiagnosticArray {
            header: Header::new(stamp(t), ""),
            status,
        }
    }

    fn runtime_status(&self, d: &RuntimeDiagnostics, hw: &str) -> DiagnosticStatus {
        let requested = d
            .requested_scale
            .map_or("max".to_string(), |f| format!("{f}"));
        let (level, message) = if let Some(e) = &d.error {
            (DiagnosticStatus::ERROR, format!("plant stopped: {e}"))
        } else if self.stopped {
            (DiagnosticStatus::STALE, "runtime stopped".to_string())
        } else if self.runtime.is_none() {
            (DiagnosticStatus::OK, "starting".to_string())
        } else {
            match d.requested_scale {
                Some(f) if falls_behind(d.achieved_factor, f) => (
                    DiagnosticStatus::WARN,
                    format!(
                        "DEM slower than requested: real-time factor {:.3} of {f}",
                        d.achieved_factor
                    ),
                ),
                _ => (
                    DiagnosticStatus::OK,
                    format!(
                        "real-time factor {:.3} (requested {requested})",
                        d.achieved_factor
                    ),
                ),
            }
        };
        DiagnosticStatus {
            level,
            name: format!("{}: real-time runtime", self.node),
            message,
            hardware_id: hw.to_string(),
            values: vec![
                KeyValue::new("requested_time_scale", &requested),
                KeyValue::new(
                    "achieved_real_time_factor",
                    format!("{:.4}", d.achieved_factor),
                ),
                KeyValue::new("mean_real_time_factor", format!("{:.4}", d.mean_factor)),
                KeyValue::new("step_time_s", format!("{:.3e}", d.step_time_s)),
                KeyValue::new("dem_dt_s", format!("{:.3e}", d.dt_s)),
                KeyValue::new("overruns", d.overruns),
                KeyValue::new("sim_time_s", format!("{:.3}", d.sim_time_s)),
                KeyValue::new("wall_time_s", format!("{:.3}", d.wall_time_s)),
                KeyValue::new("particles", d.particles),
                KeyValue::new("plc_period_s", self.params.plc_period_s),
            ],
        }
    }

    fn setpoint_status(&self, d: &RuntimeDiagnostics, hw: &str) -> DiagnosticStatus {
        let (level, message) = if self.rejected_since_report > 0 || self.malformed_since_report > 0
        {
            let last = self.rejections.back().map_or("", |(_, r)| r.as_str());
            (DiagnosticStatus::WARN, format!("setpoint rejected: {last}"))
        } else {
            (DiagnosticStatus::OK, "setpoints accepted".to_string())
        };
        let mut values = vec![
            KeyValue::new("accepted", d.accepted),
            KeyValue::new("rejected", d.rejected),
            KeyValue::new("malformed", self.malformed),
        ];
        if let Some(s) = d.setpoints {
            values.push(KeyValue::new("frequency_setpoint_hz", s.frequency_hz));
            values.push(KeyValue::new("speed_setpoint_kmh", s.speed_kmh));
        }
        for (i, (t, r)) in self.rejections.iter().rev().enumerate() {
            values.push(KeyValue::new(
                format!("rejection_{i}"),
                format!("t={t:.3} s: {r}"),
            ));
        }
        DiagnosticStatus {
            level,
            name: format!("{}: setpoints", self.node),
            message,
            hardware_id: hw.to_string(),
            values,
        }
    }

    /// The CAN bridge's counters (bad traffic by kind, fallbacks, connection, address claim);
    /// WARN while the bus is down or a stale command has put a setpoint into its fallback,
    /// ERROR when the twin lost its address and sends nothing.
    fn can_status(&self, c: &crate::can::CanDiagnostics, hw: &str) -> DiagnosticStatus {
        let fallback = c.vibration_fallback || c.speed_fallback;
        let (level, message) = if !c.connected {
            (
                DiagnosticStatus::WARN,
                format!("{}: bus down, reconnecting", c.interface),
            )
        } else if c.address_state == "cannot_claim" {
            (
                DiagnosticStatus::ERROR,
                format!(
                    "{}: address 0x{:02X} lost (Cannot Claim): sending nothing; give the twin a free --can-address",
                    c.interface, c.source_address
                ),
            )
        } else if fallback {
            (
                DiagnosticStatus::WARN,
                format!("{}: command stale, fallback active", c.interface),
            )
        } else {
            (DiagnosticStatus::OK, format!("{}: connected", c.interface))
        };
        DiagnosticStatus {
            level,
            name: format!("{}: can bridge", self.node),
            message,
            hardware_id: hw.to_string(),
            values: c
                .key_values()
                .into_iter()
                .map(|(k, v)| KeyValue::new(k, v))
                .collect(),
        }
    }

    fn plant_status(&self, d: &RuntimeDiagnostics, hw: &str) -> DiagnosticStatus {
        let p = &self.params;
        let mut values = vec![
            KeyValue::new("soil", &p.soil),
            KeyValue::new("shovel", &p.shovel),
            KeyValue::new("depth_m", p.depth_m),
            KeyValue::new("preset", &p.preset),
            KeyValue::new(
                "actual_frequency_hz",
                format!("{:.3}", d.actual_frequency_hz),
            ),
            KeyValue::new("actual_speed_kmh", format!("{:.3}", d.actual_speed_kmh)),
        ];
        if let Some(s) = &self.plc {
            values.push(KeyValue::new("draught_n", s.draught_n));
            values.push(KeyValue::new("working_depth_m", s.depth_m));
            values.push(KeyValue::new(
                "vibration_state",
                format!("{:?}", s.vibration_state).to_lowercase(),
            ));
        }
        DiagnosticStatus {
            level: if d.error.is_some() {
                DiagnosticStatus::ERROR
            } else {
                DiagnosticStatus::OK
            },
            name: format!("{}: plant", self.node),
            message: format!("{} / {} / {} m / {}", p.soil, p.shovel, p.depth_m, p.preset),
            hardware_id: hw.to_string(),
            values,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runtime::TimeScale;

    fn state() -> DiagState {
        DiagState::new(
            "/harvester/twin",
            NodeParams {
                time_scale: TimeScale::Factor(1.0),
                plc_period_s: 0.1,
                soil: "clay".into(),
                shovel: "fork".into(),
                depth_m: 0.2,
                preset: "twin".into(),
            },
        )
    }

    #[test]
    fn slow_dem_and_rejections_warn() {
        let mut s = state();
        s.runtime(
            RuntimeDiagnostics {
                requested_scale: Some(1.0),
                achieved_factor: 0.3,
                ..Default::default()
            },
            false,
        );
        let a = s.report();
        assert_eq!(a.status[0].level, DiagnosticStatus::WARN);
        assert_eq!(a.status[1].level, DiagnosticStatus::OK);
        s.rejected(1.0, "vibration setpoint 50 Hz is out of range".into());
        let a = s.report();
        assert_eq!(a.status[1].level, DiagnosticStatus::WARN);
        assert!(a.status[1].message.contains("out of range"));
        // The warning clears with the next array; the rejection stays listed.
        let a = s.report();
        assert_eq!(a.status[1].level, DiagnosticStatus::OK);
        assert!(a.status[1]
            .values
            .iter()
            .any(|kv| kv.value.contains("out of range")));
        s.malformed("plc/cmd/speed", "truncated");
        assert_eq!(s.report().status[1].level, DiagnosticStatus::WARN);
        assert_eq!(s.malformed_count(), 1);
    }

    #[test]
    fn can_bridge_status_is_an_error_when_the_address_is_lost() {
        let mut s = state();
        let can = crate::can::CanDiagnostics {
            interface: "vcan0".into(),
            connected: true,
            address_state: "cannot_claim".into(),
            source_address: 0x80,
            ..Default::default()
        };
        s.runtime(
            RuntimeDiagnostics {
                can: Some(can),
                ..Default::default()
            },
            false,
        );
        let a = s.report();
        let st = a
            .status
            .iter()
            .find(|x| x.name.ends_with("can bridge"))
            .unwrap();
        assert_eq!(st.level, DiagnosticStatus::ERROR);
        assert!(st.message.contains("0x80") && st.message.contains("--can-address"));
        assert!(st
            .values
            .iter()
            .any(|kv| kv.key == "address_state" && kv.value == "cannot_claim"));
    }

    #[test]
    fn can_bridge_status_appears_and_warns_when_down_or_stale() {
        let mut s = state();
        let can = crate::can::CanDiagnostics {
            interface: "vcan0".into(),
            connected: true,
            ..Default::default()
        };
        s.runtime(
            RuntimeDiagnostics {
                can: Some(can.clone()),
                ..Default::default()
            },
            false,
        );
        let a = s.report();
        let st = a
            .status
            .iter()
            .find(|x| x.name.ends_with("can bridge"))
            .unwrap();
        assert_eq!(st.level, DiagnosticStatus::OK);
        assert!(st
            .values
            .iter()
            .any(|kv| kv.key == "interface" && kv.value == "vcan0"));
        for bad in [
            crate::can::CanDiagnostics {
                connected: false,
                ..can.clone()
            },
            crate::can::CanDiagnostics {
                speed_fallback: true,
                ..can.clone()
            },
        ] {
            s.runtime(
                RuntimeDiagnostics {
                    can: Some(bad),
                    ..Default::default()
                },
                false,
            );
            let a = s.report();
            let st = a
                .status
                .iter()
                .find(|x| x.name.ends_with("can bridge"))
                .unwrap();
            assert_eq!(st.level, DiagnosticStatus::WARN, "{}", st.message);
        }
        // Without a bridge there is no CAN entry.
        s.runtime(RuntimeDiagnostics::default(), false);
        assert!(!s
            .report()
            .status
            .iter()
            .any(|x| x.name.ends_with("can bridge")));
    }
}
