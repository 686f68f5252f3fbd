//! `ros2msg` schema texts as rosbag2 writes them into MCAP Schema records.

use msgs::diagnostic_msgs::DiagnosticArray;
use msgs::geometry_msgs::{Vector3, Wrench, WrenchStamped};
use msgs::harvester_msgs::PlcStatus;
use msgs::ros::schema::{ros2msg_schema_with, SEPARATOR};
use msgs::ros::{known_types, msg_def::MsgDef};
use msgs::rosgraph_msgs::Clock;
use msgs::std_msgs::Header;
use msgs::{builtin_interfaces::Time, ros2msg_schema, MsgError, RosMessage};

fn block(name: &str, text: &str) -> String {
    format!("\n{}\nMSG: {name}\n{text}", "=".repeat(80))
}

#[test]
fn separator_is_80_equals() {
    assert_eq!(SEPARATOR.len(), 80);
    assert!(SEPARATOR.chars().all(|c| c == '='));
}

#[test]
fn wrench_stamped_in_rosbag2_order() {
    // rosbag2 visits each type's dependencies sorted (a std::set), depth first:
    // geometry_msgs/Wrench < std_msgs/Header, and Wrench's Vector3 comes right after Wrench.
    let expect = [
        WrenchStamped::DEFINITION.to_string(),
        block("geometry_msgs/Wrench", Wrench::DEFINITION),
        block("geometry_msgs/Vector3", Vector3::DEFINITION),
        block("std_msgs/Header", Header::DEFINITION),
        block("builtin_interfaces/Time", Time::DEFINITION),
    ]
    .concat();
    let schema = ros2msg_schema("geometry_msgs/msg/WrenchStamped").unwrap();
    assert_eq!(schema, expect);
    assert_eq!(WrenchStamped::ros2msg_schema(), expect);
    assert_eq!(
        ros2msg_schema("geometry_msgs/WrenchStamped").unwrap(),
        expect
    );
    // Vector3 is used twice (force, torque) but listed once.
    assert_eq!(schema.matches("MSG: geometry_msgs/Vector3\n").count(), 1);
    // Blank line before each separator, as in bags written by rosbag2.
    assert!(schema.contains("Wrench wrench\n\n===="));
}

#[test]
fn plc_status_has_header_then_time() {
    let expect = [
        PlcStatus::DEFINITION.to_string(),
        block("std_msgs/Header", Header::DEFINITION),
        block("builtin_interfaces/Time", Time::DEFINITION),
    ]
    .concat();
    assert_eq!(PlcStatus::ros2msg_schema(), expect);
}

#[test]
fn diagnostic_array_closure() {
    let schema = DiagnosticArray::ros2msg_schema();
    let order: Vec<&str> = schema
        .lines()
        .filter_map(|l| l.strip_prefix("MSG: "))
        .collect();
    assert_eq!(
        order,
        [
            "diagnostic_msgs/DiagnosticStatus",
            "diagnostic_msgs/KeyValue",
            "std_msgs/Header",
            "builtin_interfaces/Time"
        ]
    );
}

#[test]
fn leaf_types_have_no_blocks() {
    assert_eq!(Time::ros2msg_schema(), Time::DEFINITION);
    assert_eq!(Vector3::ros2msg_schema(), Vector3::DEFINITION);
    assert_eq!(
        Clock::ros2msg_schema(),
        [
            Clock::DEFINITION.to_string(),
            block("builtin_interfaces/Time", Time::DEFINITION)
        ]
        .concat()
    );
}

#[test]
fn every_known_type_has_a_complete_schema() {
    for name in known_types() {
        let schema = ros2msg_schema(name).unwrap();
        // Every message type referenced anywhere in the schema has its block.
        let delimiter = format!("\n{SEPARATOR}\nMSG: ");
        let mut parts = schema.split(&delimiter);
        let root = parts.next().unwrap();
        let mut defs = vec![MsgDef::parse(name, root).unwrap()];
        let mut listed = Vec::new();
        for part in parts {
            let (dep, text) = part.split_once('\n').unwrap();
            listed.push(dep.to_string());
            defs.push(MsgDef::parse(dep, text).unwrap());
        }
        for def in &defs {
            for dep in def.dependencies() {
                assert!(listed.contains(&dep), "{name}: {dep} has no block");
            }
        }
        let mut unique = listed.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), listed.len(), "{name}: a block appears twice");
    }
}

#[test]
fn unknown_and_cyclic_types_are_errors() {
    assert!(matches!(
        ros2msg_schema("harvester_msgs/msg/Nope"),
        Err(MsgError::UnknownType { .. })
    ));
    assert!(matches!(
        ros2msg_schema("not a type"),
        Err(MsgError::UnknownType { .. })
    ));

    // A custom source, as the bags crate would supply from a bag.
    let lookup = |name: &str| match name {
        "a_msgs/A" => Some("B b\n"),
        "a_msgs/B" => Some("float64 x\nA[] back\n"),
        "c_msgs/Missing" => Some("z_msgs/Gone g\n"),
        _ => None,
    };
    // A refers to B refers to A: rosbag2 would list A once more, then stop (seen set).
    let schema = ros2msg_schema_with("a_msgs/msg/A", lookup).unwrap();
    assert_eq!(schema.matches("MSG: ").count(), 2);
    assert_eq!(
        ros2msg_schema_with("c_msgs/Missing", lookup),
        Err(MsgError::UnknownType {
            type_name: "z_msgs/Gone".into()
        })
    );
}
