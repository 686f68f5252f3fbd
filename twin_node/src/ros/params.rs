//! The node's ROS 2 parameters, served by ros2-client's parameter services (`get_parameters`,
//! `set_parameters`, `list_parameters`, `describe_parameters`, ... and `/parameter_events`).
//!
//! | name | type | live |
//! |---|---|---|
//! | `time_scale` | double, simulated s per wall s; 0 = as fast as possible | yes |
//! | `plc_period` | double, s of simulated time | read-only |
//! | `soil`, `shovel`, `preset` | string | read-only |
//! | `depth` | double, m | read-only |
//!
//! Read-only parameters describe the plant that was built at start: the PLC cycle is part of
//! the plant's measurement chain and the soil bin is generated for one soil, shovel, depth and
//! preset, so changing them means restarting `twin run` with other arguments. A set request
//! for them is refused with that explanation (the service reply carries the reason).

use crate::runtime::{RuntimeControl, TimeScale};
use ros2_client::{NodeOptions, ParameterValue};
use std::sync::mpsc::Sender;
use std::sync::Mutex;

/// Live-changeable: time scale (double; 0 = max).
pub const TIME_SCALE: &str = "time_scale";
/// Read-only: PLC cycle, s.
pub const PLC_PERIOD: &str = "plc_period";
/// Read-only: soil.
pub const SOIL: &str = "soil";
/// Read-only: shovel.
pub const SHOVEL: &str = "shovel";
/// Read-only: depth, m.
pub const DEPTH: &str = "depth";
/// Read-only: fidelity preset.
pub const PRESET: &str = "preset";
/// Built into every ROS 2 node; the twin is the clock source, so it must stay false.
pub const USE_SIM_TIME: &str = "use_sim_time";

/// The values the node starts with.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeParams {
    /// Requested time scale.
    pub time_scale: TimeScale,
    /// PLC cycle, s.
    pub plc_period_s: f64,
    /// Soil name.
    pub soil: String,
    /// Shovel name.
    pub shovel: String,
    /// Digging depth, m.
    pub depth_m: f64,
    /// Fidelity preset name.
    pub preset: String,
}

/// The parameter value of a time scale (0 = max).
pub fn time_scale_value(s: TimeScale) -> ParameterValue {
    ParameterValue::Double(match s {
        TimeScale::Factor(f) => f,
        TimeScale::Max => 0.0,
    })
}

/// Validates a `time_scale` value: a finite double ≥ 0 (an integer is accepted too, since
/// `ros2 param set ... time_scale 1` sends one).
pub fn parse_time_scale(v: &ParameterValue) -> Result<TimeScale, String> {
    let x = match v {
        ParameterValue::Double(x) => *x,
        ParameterValue::Integer(i) => *i as f64,
        other => return Err(format!("time_scale must be a number, got {other:?}")),
    };
    if x == 0.0 {
        Ok(TimeScale::Max)
    } else if x.is_finite() && x > 0.0 {
        Ok(TimeScale::Factor(x))
    } else {
        Err(format!(
            "time_scale {x} is invalid: use a positive factor (1 = real time) or 0 for as fast as possible"
        ))
    }
}

impl NodeParams {
    fn initial(&self) -> Vec<(&'static str, ParameterValue)> {
        vec![
            (TIME_SCALE, time_scale_value(self.time_scale)),
            (PLC_PERIOD, ParameterValue::Double(self.plc_period_s)),
            (SOIL, ParameterValue::String(self.soil.clone())),
            (SHOVEL, ParameterValue::String(self.shovel.clone())),
            (DEPTH, ParameterValue::Double(self.depth_m)),
            (PRESET, ParameterValue::String(self.preset.clone())),
        ]
    }

    /// Checks a set request (also run on the initial values, which it must accept).
    pub fn validate(&self, name: &str, value: &ParameterValue) -> Result<(), String> {
        match name {
            TIME_SCALE => parse_time_scale(value).map(|_| ()),
            USE_SIM_TIME => match value {
                ParameterValue::Boolean(false) => Ok(()),
                _ => Err("use_sim_time must stay false: the twin publishes /clock itself".into()),
            },
            _ => match self.initial().into_iter().find(|(n, _)| *n == name) {
                Some((_, v)) if v == *value => Ok(()),
                Some((n, _)) => Err(format!(
                    "{n} is read-only while the twin runs: restart `twin run` with --{} <value>",
                    if n == PLC_PERIOD { "plc-period" } else { n }
                )),
                // Undeclared names are refused by ros2-client itself.
                None => Ok(()),
            },
        }
    }

    /// Node options declaring the parameters; an accepted `time_scale` goes to the runtime.
    pub fn node_options(&self, control: Sender<RuntimeControl>) -> NodeOptions {
        let mut o = NodeOptions::new().enable_rosout(true);
        for (name, value) in self.initial() {
            o = o.declare_parameter(name, value);
        }
        let checker = self.clone();
        // (sender, scale the runtime runs at): the store also runs the set action on the
        // declared value at start, which must not re-anchor the runtime's schedule.
        let control = Mutex::new((control, self.time_scale));
        o.parameter_validator(Box::new(move |name, value| checker.validate(name, value)))
            .parameter_set_action(Box::new(move |name, value| {
                if name != TIME_SCALE {
                    return Ok(());
                }
                let scale = parse_time_scale(value)?;
                let mut c = control.lock().unwrap_or_else(|e| e.into_inner());
                if scale == c.1 {
                    return Ok(());
                }
                tracing::info!("parameter time_scale = {scale}");
                c.0.send(RuntimeControl::TimeScale(scale))
                    .map_err(|_| "the runtime has stopped".to_string())?;
                c.1 = scale;
                Ok(())
            }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> NodeParams {
        NodeParams {
            time_scale: TimeScale::Factor(1.0),
            plc_period_s: 0.1,
            soil: "clay".into(),
            shovel: "fork".into(),
            depth_m: 0.2,
            preset: "twin".into(),
        }
    }

    #[test]
    fn time_scale_is_live_and_the_plant_parameters_are_read_only() {
        let p = params();
        assert!(p.validate(TIME_SCALE, &ParameterValue::Double(0.5)).is_ok());
        assert!(p.validate(TIME_SCALE, &ParameterValue::Integer(2)).is_ok());
        assert!(p
            .validate(TIME_SCALE, &ParameterValue::Double(-1.0))
            .is_err());
        assert!(p
            .validate(TIME_SCALE, &ParameterValue::Double(f64::NAN))
            .is_err());
        assert!(p
            .validate(TIME_SCALE, &ParameterValue::String("x".into()))
            .is_err());
        assert_eq!(
            parse_time_scale(&ParameterValue::Double(0.0)).unwrap(),
            TimeScale::Max
        );
        // Initial values pass (the store validates them at start), others are refused.
        for (n, v) in p.initial() {
            assert!(p.validate(n, &v).is_ok(), "{n}");
        }
        let e = p
            .validate(PLC_PERIOD, &ParameterValue::Double(0.05))
            .unwrap_err();
        assert!(e.contains("--plc-period"), "{e}");
        assert!(p
            .validate(SOIL, &ParameterValue::String("sandy-loam".into()))
            .is_err());
        assert!(p
            .validate(USE_SIM_TIME, &ParameterValue::Boolean(true))
            .is_err());
    }
}
