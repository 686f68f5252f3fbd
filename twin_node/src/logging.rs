//! Log set-up: `tracing` to stderr with the user's filter, minus one known upstream false alarm.

use anyhow::Result;
use tracing::field::{Field, Visit};
use tracing::{Event, Level, Subscriber};
use tracing_subscriber::layer::{Context, Layer, SubscriberExt};
use tracing_subscriber::util::SubscriberInitExt;

/// Default filter: our info lines; the DDS stack only when it warns. RustDDS warns about every
/// datagram over 1500 bytes, which on the loopback of the default (localhost) discovery range
/// is no problem, so that target speaks only on errors.
pub const DEFAULT_FILTER: &str =
    "info,rustdds=warn,ros2_client=warn,rustdds::network::udp_sender=error";

/// Installs the stderr logger with `filter` (`EnvFilter` syntax).
pub fn init(filter: &str) -> Result<()> {
    tracing_subscriber::registry()
        .with(tracing_subscriber::EnvFilter::try_new(filter)?)
        .with(KnownFalseAlarms)
        .with(
            tracing_subscriber::fmt::layer()
                .with_writer(std::io::stderr)
                // Colour codes only on a terminal: logs redirected to a file stay plain text.
                .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr())),
        )
        .init();
    Ok(())
}

/// Drops the ERROR that RustDDS logs at every node start because ros2-client 0.12 (its
/// `Spinner`) subscribes to `/clock` as `builtin_interfaces/Time` instead of
/// `rosgraph_msgs/Clock`, the type this node publishes. The twin owns `/clock` and never
/// reads that subscription, so the mismatch is harmless; every other discovery error passes.
struct KnownFalseAlarms;

impl<S: Subscriber> Layer<S> for KnownFalseAlarms {
    fn event_enabled(&self, event: &Event<'_>, _: Context<'_, S>) -> bool {
        if *event.metadata().level() != Level::ERROR {
            return true;
        }
        let mut fields = Fields::default();
        event.record(&mut fields);
        // RustDDS logs through `log`: the bridge puts the real target in a `log.target` field.
        let target = fields
            .log_target
            .as_deref()
            .unwrap_or(event.metadata().target());
        !(target == "rustdds::discovery::discovery_db" && is_clock_type_clash(&fields.message))
    }
}

/// The message of ros2-client's `/clock` reader clashing with our `/clock` writer.
fn is_clock_type_clash(message: &str) -> bool {
    message.starts_with("Inconsistent topic update")
        && message.contains("rosgraph_msgs::msg::dds_::Clock_")
        && message.contains("builtin_interfaces::msg::dds_::Time_")
}

/// The message and `log` target of an event.
#[derive(Default)]
struct Fields {
    message: String,
    log_target: Option<String>,
}

impl Visit for Fields {
    fn record_str(&mut self, field: &Field, value: &str) {
        match field.name() {
            "log.target" => self.log_target = Some(value.to_owned()),
            "message" => self.message = value.to_owned(),
            _ => {}
        }
    }

    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            self.message = format!("{value:?}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_clock_type_clash_is_recognised() {
        assert!(is_clock_type_clash(
            "Inconsistent topic update from GUID {0112} : type was: \"rosgraph_msgs::msg::dds_::Clock_\" new type: \"builtin_interfaces::msg::dds_::Time_\""
        ));
        assert!(!is_clock_type_clash(
            "Inconsistent topic update from GUID {0112} : type was: \"harvester_msgs::msg::dds_::PlcStatus_\" new type: \"std_msgs::msg::dds_::String_\""
        ));
        assert!(!is_clock_type_clash("Cannot remove Writer GUID"));
    }
}
