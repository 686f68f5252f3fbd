//! The Rust types agree with the `.msg` files: field by field (name and type, against the
//! hand-written `RosMessage::FIELDS` and against what serde actually serializes, in order and
//! recursively through nested messages), constants, and names.

mod common;

use common::{shape_of, Shape};
use msgs::diagnostic_msgs::DiagnosticStatus;
use msgs::harvester_msgs::{FieldObservation, PlcStatus, SpeedCommand, VibrationCommand};
use msgs::ros::msg_def::{is_reserved_name, ArrayKind, BaseType, MsgDef, Primitive};
use msgs::ros::{definition, known_types, short_type_name};
use msgs::RosMessage;
use serde::Serialize;

/// Runs `$check` for every message type with its sample value.
macro_rules! for_all_types {
    ($check:ident) => {{
        use msgs::{builtin_interfaces::*, diagnostic_msgs::*, geometry_msgs::*};
        use msgs::{harvester_msgs::*, rosgraph_msgs::*, std_msgs::*};
        $check::<Time>(&common::time());
        $check::<Header>(&common::header());
        $check::<Vector3>(&common::vector3());
        $check::<Wrench>(&common::wrench());
        $check::<WrenchStamped>(&common::wrench_stamped());
        $check::<Clock>(&common::clock());
        $check::<KeyValue>(&common::key_value());
        $check::<DiagnosticStatus>(&common::diagnostic_status());
        $check::<DiagnosticArray>(&common::diagnostic_array());
        $check::<PlcStatus>(&common::plc_status());
        $check::<VibrationCommand>(&common::vibration_command());
        $check::<SpeedCommand>(&common::speed_command());
        $check::<FieldObservation>(&common::field_observation());
        $check::<msgs::can_msgs::Frame>(&common::can_frame());
    }};
}

fn parsed<T: RosMessage>() -> MsgDef {
    MsgDef::parse(T::TYPE_NAME, T::DEFINITION).unwrap_or_else(|e| panic!("{}: {e}", T::TYPE_NAME))
}

fn check_fields_table<T: RosMessage>(_: &T) {
    let from_msg = parsed::<T>().field_signature();
    let from_rust: Vec<(String, String)> = T::fields()
        .iter()
        .map(|(n, t)| (n.to_string(), t.to_string()))
        .collect();
    assert_eq!(
        from_msg,
        from_rust,
        "{}: .msg fields vs RosMessage::FIELDS",
        T::TYPE_NAME
    );
}

#[test]
fn msg_fields_equal_rust_fields_table() {
    for_all_types!(check_fields_table);
}

/// Checks a serde shape against a `.msg` field type, recursing into nested messages through
/// the crate's registry of definitions.
fn check_shape(path: &str, shape: &Shape, base: &BaseType, array: ArrayKind) {
    match array {
        ArrayKind::Single => check_base(path, shape, base),
        ArrayKind::Unbounded | ArrayKind::Bounded(_) => match shape {
            Shape::Seq(items) => {
                assert!(
                    !items.is_empty(),
                    "{path}: sample sequence is empty, element type unchecked"
                );
                for (i, item) in items.iter().enumerate() {
                    check_base(&format!("{path}[{i}]"), item, base);
                }
            }
            other => panic!("{path}: .msg has a sequence, serde gives {other:?}"),
        },
        ArrayKind::Fixed(n) => match shape {
            Shape::Tuple(items) if items.len() == n => {
                for (i, item) in items.iter().enumerate() {
                    check_base(&format!("{path}[{i}]"), item, base);
                }
            }
            other => panic!("{path}: .msg has a fixed array of {n}, serde gives {other:?}"),
        },
    }
}

fn check_base(path: &str, shape: &Shape, base: &BaseType) {
    let expected = match base {
        BaseType::Primitive(p) => match p {
            Primitive::Bool => Shape::Bool,
            // byte and char are one unsigned octet each in ROS 2.
            Primitive::Byte | Primitive::Char | Primitive::Uint8 => Shape::U8,
            Primitive::Int8 => Shape::I8,
            Primitive::Int16 => Shape::I16,
            Primitive::Uint16 => Shape::U16,
            Primitive::Int32 => Shape::I32,
            Primitive::Uint32 => Shape::U32,
            Primitive::Int64 => Shape::I64,
            Primitive::Uint64 => Shape::U64,
            Primitive::Float32 => Shape::F32,
            Primitive::Float64 => Shape::F64,
        },
        BaseType::String { wide: false, .. } => Shape::Str,
        BaseType::String { wide: true, .. } => panic!("{path}: wstring has no Rust mapping here"),
        BaseType::Message { package, name } => {
            let full = format!("{package}/{name}");
            let text =
                definition(&full).unwrap_or_else(|| panic!("{path}: {full} not in the registry"));
            let def = MsgDef::parse(&full, text).unwrap();
            check_struct(path, shape, &def);
            return;
        }
    };
    assert_eq!(shape, &expected, "{path}: .msg type {base}");
}

fn check_struct(path: &str, shape: &Shape, def: &MsgDef) {
    let Shape::Struct(rust_name, fields) = shape else {
        panic!(
            "{path}: .msg has message {}, serde gives {shape:?}",
            def.short_name()
        );
    };
    assert_eq!(
        *rust_name, def.name,
        "{path}: Rust struct name vs .msg name"
    );
    let rust_names: Vec<&str> = fields.iter().map(|(n, _)| *n).collect();
    let msg_names: Vec<&str> = def.fields.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(
        rust_names,
        msg_names,
        "{path}: serde field order vs {}.msg",
        def.short_name()
    );
    for ((name, field_shape), field) in fields.iter().zip(&def.fields) {
        check_shape(
            &format!("{path}.{name}"),
            field_shape,
            &field.ty.base,
            field.ty.array,
        );
    }
}

fn check_serde_shape<T: RosMessage + Serialize>(sample: &T) {
    check_struct(T::TYPE_NAME, &shape_of(sample), &parsed::<T>());
}

#[test]
fn serde_field_order_and_types_match_msg_recursively() {
    for_all_types!(check_serde_shape);
}

#[test]
fn shape_check_catches_a_swapped_field() {
    // A struct with the right field names but the wrong order must fail the check.
    #[derive(Serialize)]
    struct Time {
        nanosec: u32,
        sec: i32,
    }
    let def = parsed::<msgs::builtin_interfaces::Time>();
    let result = std::panic::catch_unwind(|| {
        check_struct("swapped", &shape_of(&Time { nanosec: 0, sec: 0 }), &def)
    });
    assert!(result.is_err());
}

fn check_names<T: RosMessage>(_: &T) {
    assert_eq!(T::dds_type_name(), {
        let (pkg, name) = msgs::ros::msg_def::split_type_name(T::TYPE_NAME).unwrap();
        format!("{pkg}::msg::dds_::{name}_")
    });
    assert!(T::TYPE_NAME.contains("/msg/"), "{}", T::TYPE_NAME);
    assert_eq!(definition(T::TYPE_NAME), Some(T::DEFINITION));
    assert_eq!(
        definition(&short_type_name(T::TYPE_NAME)),
        Some(T::DEFINITION)
    );
}

#[test]
fn type_names_and_registry() {
    for_all_types!(check_names);
    assert_eq!(
        PlcStatus::dds_type_name(),
        "harvester_msgs::msg::dds_::PlcStatus_"
    );
    assert_eq!(
        msgs::rosgraph_msgs::Clock::dds_type_name(),
        "rosgraph_msgs::msg::dds_::Clock_"
    );
    assert_eq!(known_types().count(), 14);
    assert_eq!(definition("harvester_msgs/msg/Nope"), None);
}

/// The value of a constant in the `.msg`, parsed as `V`.
fn constant<T: RosMessage, V: std::str::FromStr>(name: &str) -> V
where
    V::Err: std::fmt::Debug,
{
    let def = parsed::<T>();
    let c = def
        .constant(name)
        .unwrap_or_else(|| panic!("{}: no constant {name}", T::TYPE_NAME));
    c.value.parse().unwrap()
}

#[test]
fn rust_constants_equal_msg_constants() {
    assert_eq!(constant::<DiagnosticStatus, u8>("OK"), DiagnosticStatus::OK);
    assert_eq!(
        constant::<DiagnosticStatus, u8>("WARN"),
        DiagnosticStatus::WARN
    );
    assert_eq!(
        constant::<DiagnosticStatus, u8>("ERROR"),
        DiagnosticStatus::ERROR
    );
    assert_eq!(
        constant::<DiagnosticStatus, u8>("STALE"),
        DiagnosticStatus::STALE
    );
    assert_eq!(parsed::<DiagnosticStatus>().constants.len(), 4);
    // Upstream's level is `byte`, Humble and later.
    let level = &parsed::<DiagnosticStatus>().fields[0];
    assert_eq!(
        (level.name.as_str(), &level.ty.base),
        ("level", &BaseType::Primitive(Primitive::Byte))
    );

    assert_eq!(
        constant::<PlcStatus, u8>("VIBRATION_OFF"),
        PlcStatus::VIBRATION_OFF
    );
    assert_eq!(
        constant::<PlcStatus, u8>("VIBRATION_RAMPING"),
        PlcStatus::VIBRATION_RAMPING
    );
    assert_eq!(
        constant::<PlcStatus, u8>("VIBRATION_ON"),
        PlcStatus::VIBRATION_ON
    );
    assert_eq!(
        constant::<PlcStatus, u8>("VIBRATION_FAULT"),
        PlcStatus::VIBRATION_FAULT
    );
    assert_eq!(parsed::<PlcStatus>().constants.len(), 4);
    for c in &parsed::<PlcStatus>().constants {
        assert_eq!(
            c.ty,
            BaseType::Primitive(Primitive::Uint8),
            "{}: same type as vibration_state",
            c.name
        );
    }
    assert_eq!(
        constant::<VibrationCommand, f64>("FREQUENCY_OFF_HZ"),
        VibrationCommand::FREQUENCY_OFF_HZ
    );
    assert!(parsed::<SpeedCommand>().constants.is_empty());
    assert!(parsed::<FieldObservation>().constants.is_empty());
}

fn check_harvester_docs<T: RosMessage>() {
    let def = parsed::<T>();
    assert_eq!(def.package, "harvester_msgs");
    assert_eq!(
        def.fields[0].name,
        "header",
        "{}: setpoints and status carry a header",
        T::TYPE_NAME
    );
    assert_eq!(def.fields[0].ty.to_string(), "std_msgs/Header");
    for f in &def.fields {
        assert!(
            !is_reserved_name(&f.name),
            "{}.{} is a reserved word in a binding",
            T::TYPE_NAME,
            f.name
        );
        assert!(
            !f.comment.is_empty(),
            "{}.{} has no comment",
            T::TYPE_NAME,
            f.name
        );
        if f.ty.to_string() == "float64" {
            // Every quantity names its unit, in the name suffix and in the comment.
            let unit = ["_n", "_hz", "_m", "_kmh", "_kw"]
                .iter()
                .find(|s| f.name.ends_with(*s));
            assert!(
                unit.is_some(),
                "{}.{} has no unit suffix",
                T::TYPE_NAME,
                f.name
            );
            let words = ["N", "Hz", "m", "km/h", "kW"];
            assert!(
                words.iter().any(|w| f
                    .comment
                    .split(|c: char| !(c.is_alphanumeric() || c == '/'))
                    .any(|x| x == *w)),
                "{}.{}: comment {:?} names no unit",
                T::TYPE_NAME,
                f.name,
                f.comment
            );
        }
    }
    for c in &def.constants {
        assert!(!is_reserved_name(&c.name), "{}.{}", T::TYPE_NAME, c.name);
        assert!(
            !c.comment.is_empty(),
            "{}.{} has no comment",
            T::TYPE_NAME,
            c.name
        );
    }
}

#[test]
fn harvester_messages_are_documented_and_bindable() {
    check_harvester_docs::<PlcStatus>();
    check_harvester_docs::<VibrationCommand>();
    check_harvester_docs::<SpeedCommand>();
    check_harvester_docs::<FieldObservation>();
}
