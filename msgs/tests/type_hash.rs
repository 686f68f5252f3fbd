//! REP-2011 type hashes (RIHS01) against ROS's own generator.
//!
//! The expected hashes are literals copied from the `.json` files that
//! rosidl_generator_type_description 4.9.5 (ROS 2 Kilted wheels) wrote:
//! - harvester_msgs: `install/harvester_msgs/share/harvester_msgs/msg/*.json` of a colcon build
//!   of this crate's package (msgs/msg);
//! - std types: `share/<pkg>/msg/<Name>.json` of the Kilted wheels (builtin_interfaces,
//!   std_msgs, geometry_msgs, diagnostic_msgs, rosgraph_msgs);
//! - can_msgs/Frame and the probe_msgs types below: the same generator run (rosidl_adapter
//!   `.msg` → `.idl`, then `generate_type_hash`) on msgs/ros_std/can_msgs/msg/Frame.msg and on
//!   the probe texts of this file, with the Kilted std_msgs/builtin_interfaces as includes (the
//!   wheels have no ros-can-msgs).

use msgs::ros::type_hash::{
    type_description, type_description_with, type_hash, type_hash_from_ros2msg, type_hash_with,
    EMPTY_STRUCT_FIELD, RIHS01_PREFIX,
};
use msgs::ros::{definition, known_types};
use msgs::{
    builtin_interfaces, can_msgs, diagnostic_msgs, geometry_msgs, harvester_msgs, ros2msg_schema,
    rosgraph_msgs, std_msgs, MsgError, RosMessage,
};

/// (type, hash) as the generator wrote them (see the file comment for the sources).
const EXPECTED: &[(&str, &str)] = &[
    (
        "builtin_interfaces/msg/Time",
        "RIHS01_b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197",
    ),
    (
        "std_msgs/msg/Header",
        "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01",
    ),
    (
        "geometry_msgs/msg/Vector3",
        "RIHS01_cc12fe83e4c02719f1ce8070bfd14aecd40f75a96696a67a2a1f37f7dbb0765d",
    ),
    (
        "geometry_msgs/msg/Wrench",
        "RIHS01_018e8519d57c16adbe97c9fe1460ef21fec7e31bc541de3d653a35895677ce52",
    ),
    (
        "geometry_msgs/msg/WrenchStamped",
        "RIHS01_8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77",
    ),
    (
        "rosgraph_msgs/msg/Clock",
        "RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564",
    ),
    (
        "diagnostic_msgs/msg/KeyValue",
        "RIHS01_d68081eaa540288c5440753baecef0c4e16e81a5f78ad68902ded5100413bb42",
    ),
    (
        "diagnostic_msgs/msg/DiagnosticStatus",
        "RIHS01_b0e3e692ea2d54a8af2f4ef1930e81556a2db55216b771f8a7d2724ed47bf0e4",
    ),
    (
        "diagnostic_msgs/msg/DiagnosticArray",
        "RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e",
    ),
    (
        "harvester_msgs/msg/PlcStatus",
        "RIHS01_50c056194e0f0ae1bd041e5f7a0224f3a6338aad1273af6b94687da3a2ce5dcd",
    ),
    (
        "harvester_msgs/msg/VibrationCommand",
        "RIHS01_d19897b85400caf8d69a6f15d4f9bb34d7da407918ef79a0a3b637dd445b25d1",
    ),
    (
        "harvester_msgs/msg/SpeedCommand",
        "RIHS01_5ab41717a20522b3c1a218819d4a9e330a45a2968df5b829e6949909bb3c3e98",
    ),
    (
        "harvester_msgs/msg/FieldObservation",
        "RIHS01_676e32bebc4be647469c2c898adf60f3885b3b258c8419c3dd4e9f5a01f336a8",
    ),
    // Generated from msgs/ros_std/can_msgs/msg/Frame.msg (no can_msgs in the wheels).
    (
        "can_msgs/msg/Frame",
        "RIHS01_0cdc7d15657573ee6ff151e5cc1943888301e370d957e2c077a154f4755fd976",
    ),
];

fn expected(type_name: &str) -> &'static str {
    EXPECTED
        .iter()
        .find(|(n, _)| *n == type_name)
        .map(|(_, h)| *h)
        .unwrap_or_else(|| panic!("no expected hash for {type_name}"))
}

#[test]
fn every_known_type_matches_the_generator() {
    let mut known: Vec<&str> = known_types().collect();
    known.sort_unstable();
    let mut listed: Vec<&str> = EXPECTED.iter().map(|(n, _)| *n).collect();
    listed.sort_unstable();
    assert_eq!(known, listed, "EXPECTED must list exactly the registry");
    for (name, hash) in EXPECTED {
        assert_eq!(type_hash(name).unwrap(), *hash, "{name}");
    }
}

#[test]
fn short_names_give_the_same_hash() {
    assert_eq!(
        type_hash("std_msgs/Header").unwrap(),
        expected("std_msgs/msg/Header")
    );
}

#[test]
fn trait_method_agrees() {
    fn check<M: RosMessage>() {
        assert_eq!(M::type_hash(), expected(M::TYPE_NAME), "{}", M::TYPE_NAME);
    }
    check::<builtin_interfaces::Time>();
    check::<std_msgs::Header>();
    check::<geometry_msgs::Vector3>();
    check::<geometry_msgs::Wrench>();
    check::<geometry_msgs::WrenchStamped>();
    check::<rosgraph_msgs::Clock>();
    check::<diagnostic_msgs::KeyValue>();
    check::<diagnostic_msgs::DiagnosticStatus>();
    check::<diagnostic_msgs::DiagnosticArray>();
    check::<harvester_msgs::PlcStatus>();
    check::<harvester_msgs::VibrationCommand>();
    check::<harvester_msgs::SpeedCommand>();
    check::<harvester_msgs::FieldObservation>();
    check::<can_msgs::Frame>();
}

#[test]
fn hashed_text_is_the_generators_json() {
    // The generator's json.dumps(..., separators=(', ', ': ')) of Time.json without defaults.
    let want = concat!(
        r#"{"type_description": {"type_name": "builtin_interfaces/msg/Time", "fields": ["#,
        r#"{"name": "sec", "type": {"type_id": 6, "capacity": 0, "string_capacity": 0, "nested_type_name": ""}}, "#,
        r#"{"name": "nanosec", "type": {"type_id": 7, "capacity": 0, "string_capacity": 0, "nested_type_name": ""}}"#,
        r#"]}, "referenced_type_descriptions": []}"#
    );
    let d = type_description("builtin_interfaces/msg/Time").unwrap();
    assert_eq!(d.hashable_json(), want);
}

#[test]
fn referenced_types_are_the_sorted_closure() {
    let d = type_description("diagnostic_msgs/msg/DiagnosticArray").unwrap();
    let names: Vec<&str> = d
        .referenced_type_descriptions
        .iter()
        .map(|t| t.type_name.as_str())
        .collect();
    assert_eq!(
        names,
        [
            "builtin_interfaces/msg/Time",
            "diagnostic_msgs/msg/DiagnosticStatus",
            "diagnostic_msgs/msg/KeyValue",
            "std_msgs/msg/Header",
        ]
    );
    // can_msgs/Frame: uint8[8] is a fixed array of uint8 (51) with capacity 8.
    let frame = type_description("can_msgs/msg/Frame").unwrap();
    let data = frame
        .type_description
        .fields
        .iter()
        .find(|f| f.name == "data")
        .unwrap();
    assert_eq!((data.ty.type_id, data.ty.capacity), (51, 8));
}

// --- every field kind the generator distinguishes, on made-up types ------------------------

const PROBE: &str = "\
# every kind of field the generator distinguishes
uint8 LEVEL=3
string NAME=\"a # b\"
bool b
byte by
char c
int8 i8
uint8 u8
int16 i16
uint16 u16
int32 i32
uint32 u32
int64 i64
uint64 u64
float32 f32
float64 f64
string s
wstring ws
string<=8 bs
wstring<=5 bws
float64[3] fixed_arr
int8[<=4] bounded_seq
uint8[] unbounded_seq
string<=8[<=2] bounded_strings
string[2] fixed_strings
wstring[] wide_strings
Inner inner
Inner[2] inner_fixed
Inner[<=3] inner_bounded
probe_msgs/Inner[] inner_seq
std_msgs/Header header
float64 with_default 1.5
string str_default \"hi\"
int32[] arr_default [1, 2]
";

const INNER: &str = "builtin_interfaces/Time stamp\nEmpty nothing\n";

const EMPTY: &str = "# no fields at all\nuint8 ONLY_A_CONSTANT=1\n";

/// Generator output for the probe package (see the file comment).
const PROBE_HASH: &str = "RIHS01_0d2fccd6c4916c31c1135c8b4ff47db2642a508ffff69ca0b400688d0c44cb5f";
const INNER_HASH: &str = "RIHS01_ce1cf839c35b2b2619953ed197eda97c45b7873bca76d02bae5b07c14fc4b6a4";
const EMPTY_HASH: &str = "RIHS01_91063fa262108bb0559a31a81a3019b0478af1285a9af4cba764cc205765cae4";

/// Probe types with the given Probe text; everything else from the crate.
fn probe_lookup(probe: &'static str) -> impl Fn(&str) -> Option<&'static str> {
    move |name: &str| match name {
        "probe_msgs/Probe" => Some(probe),
        "probe_msgs/Inner" => Some(INNER),
        "probe_msgs/Empty" => Some(EMPTY),
        other => definition(other),
    }
}

fn probe_hash(probe: &'static str) -> String {
    type_hash_with("probe_msgs/msg/Probe", probe_lookup(probe)).unwrap()
}

#[test]
fn probe_types_match_the_generator() {
    assert_eq!(probe_hash(PROBE), PROBE_HASH);
    let lookup = probe_lookup(PROBE);
    assert_eq!(
        type_hash_with("probe_msgs/msg/Inner", &lookup).unwrap(),
        INNER_HASH
    );
    assert_eq!(
        type_hash_with("probe_msgs/msg/Empty", &lookup).unwrap(),
        EMPTY_HASH
    );
}

#[test]
fn probe_field_types_are_the_generators() {
    let d = type_description_with("probe_msgs/msg/Probe", probe_lookup(PROBE)).unwrap();
    // (name, type_id, capacity, string_capacity, nested_type_name) from Probe.json.
    let want: &[(&str, u8, u64, u64, &str)] = &[
        ("b", 15, 0, 0, ""),
        ("by", 16, 0, 0, ""),
        ("c", 3, 0, 0, ""),
        ("i8", 2, 0, 0, ""),
        ("u8", 3, 0, 0, ""),
        ("i16", 4, 0, 0, ""),
        ("u16", 5, 0, 0, ""),
        ("i32", 6, 0, 0, ""),
        ("u32", 7, 0, 0, ""),
        ("i64", 8, 0, 0, ""),
        ("u64", 9, 0, 0, ""),
        ("f32", 10, 0, 0, ""),
        ("f64", 11, 0, 0, ""),
        ("s", 17, 0, 0, ""),
        ("ws", 18, 0, 0, ""),
        ("bs", 21, 0, 8, ""),
        ("bws", 22, 0, 5, ""),
        ("fixed_arr", 59, 3, 0, ""),
        ("bounded_seq", 98, 4, 0, ""),
        ("unbounded_seq", 147, 0, 0, ""),
        ("bounded_strings", 117, 2, 8, ""),
        ("fixed_strings", 65, 2, 0, ""),
        ("wide_strings", 162, 0, 0, ""),
        ("inner", 1, 0, 0, "probe_msgs/msg/Inner"),
        ("inner_fixed", 49, 2, 0, "probe_msgs/msg/Inner"),
        ("inner_bounded", 97, 3, 0, "probe_msgs/msg/Inner"),
        ("inner_seq", 145, 0, 0, "probe_msgs/msg/Inner"),
        ("header", 1, 0, 0, "std_msgs/msg/Header"),
        ("with_default", 11, 0, 0, ""),
        ("str_default", 17, 0, 0, ""),
        ("arr_default", 150, 0, 0, ""),
    ];
    let got: Vec<(&str, u8, u64, u64, &str)> = d
        .type_description
        .fields
        .iter()
        .map(|f| {
            (
                f.name.as_str(),
                f.ty.type_id,
                f.ty.capacity,
                f.ty.string_capacity,
                f.ty.nested_type_name.as_str(),
            )
        })
        .collect();
    assert_eq!(got, want);
    let refs: Vec<&str> = d
        .referenced_type_descriptions
        .iter()
        .map(|t| t.type_name.as_str())
        .collect();
    assert_eq!(
        refs,
        [
            "builtin_interfaces/msg/Time",
            "probe_msgs/msg/Empty",
            "probe_msgs/msg/Inner",
            "std_msgs/msg/Header",
        ]
    );
    let empty = &d.referenced_type_descriptions[1];
    assert_eq!(empty.fields.len(), 1);
    assert_eq!(empty.fields[0].name, EMPTY_STRUCT_FIELD);
    assert_eq!(empty.fields[0].ty.type_id, 3);
}

#[test]
fn constants_comments_and_defaults_are_not_hashed() {
    // Drop the constants and comments, change the defaults: same hash.
    let stripped: &'static str = Box::leak(
        PROBE
            .lines()
            .filter(|l| {
                !l.starts_with('#')
                    && !l.starts_with("uint8 LEVEL=")
                    && !l.starts_with("string NAME=")
            })
            .map(|l| match l {
                "float64 with_default 1.5" => {
                    "float64 with_default 2.5 # other default".to_string()
                }
                "string str_default \"hi\"" => "string str_default \"ho\"".to_string(),
                _ => l.to_string(),
            })
            .collect::<Vec<_>>()
            .join("\n")
            .into_boxed_str(),
    );
    assert!(!stripped.contains("LEVEL") && stripped.contains("2.5"));
    assert_eq!(probe_hash(stripped), PROBE_HASH);

    // PlcStatus without its VIBRATION_* constants hashes the same.
    let plc = harvester_msgs::PlcStatus::DEFINITION;
    let no_constants: String = plc
        .lines()
        .filter(|l| !l.starts_with("uint8 VIBRATION_"))
        .map(|l| format!("{l}\n"))
        .collect();
    assert_ne!(no_constants, plc);
    let h = type_hash_with("harvester_msgs/msg/PlcStatus", |n| {
        if n == "harvester_msgs/PlcStatus" {
            Some(no_constants.as_str())
        } else {
            definition(n)
        }
    })
    .unwrap();
    assert_eq!(h, expected("harvester_msgs/msg/PlcStatus"));
}

/// The probe hash with one line of PROBE replaced.
fn probe_hash_with_line(old: &str, new: &str) -> String {
    assert!(PROBE.contains(old), "{old}");
    probe_hash(Box::leak(PROBE.replacen(old, new, 1).into_boxed_str()))
}

#[test]
fn changed_fields_change_the_hash() {
    let mut seen = vec![PROBE_HASH.to_string()];
    for (old, new) in [
        ("float64 f64\n", "float64 f64_renamed\n"),
        ("float64 f64\n", "float32 f64\n"),
        ("bool b\nbyte by\n", "byte by\nbool b\n"),
        ("string<=8 bs\n", "string<=9 bs\n"),
        ("string<=8 bs\n", "string bs\n"),
        ("float64[3] fixed_arr\n", "float64[4] fixed_arr\n"),
        ("float64[3] fixed_arr\n", "float64[<=3] fixed_arr\n"),
        ("float64[3] fixed_arr\n", "float64[] fixed_arr\n"),
        ("byte by\n", "uint8 by\n"),
        ("Inner inner\n", "Inner[] inner\n"),
        ("std_msgs/Header header\n", ""),
    ] {
        let h = probe_hash_with_line(old, new);
        assert!(h.starts_with(RIHS01_PREFIX) && h.len() == RIHS01_PREFIX.len() + 64);
        assert!(
            !seen.contains(&h),
            "{old:?} -> {new:?} did not change the hash"
        );
        seen.push(h);
    }
    // char and uint8 are the same type for the generator (rosidl maps .msg char to uint8).
    assert_eq!(probe_hash_with_line("char c\n", "uint8 c\n"), PROBE_HASH);

    // A change in a nested type changes the hash of every type that refers to it.
    let renamed_header = std_msgs::Header::DEFINITION.replace("frame_id", "frame_name");
    let h = type_hash_with("geometry_msgs/msg/WrenchStamped", |n| {
        if n == "std_msgs/Header" {
            Some(renamed_header.as_str())
        } else {
            definition(n)
        }
    })
    .unwrap();
    assert_ne!(h, expected("geometry_msgs/msg/WrenchStamped"));
}

#[test]
fn hash_from_ros2msg_schema() {
    for name in known_types() {
        let schema = ros2msg_schema(name).unwrap();
        assert_eq!(
            type_hash_from_ros2msg(name, &schema).unwrap(),
            expected(name),
            "{name}"
        );
    }
    // A type outside the crate, all of it in the schema (MSG: lines in either spelling).
    let sep = msgs::ros::schema::SEPARATOR;
    let schema = format!(
        "{PROBE}\n{sep}\nMSG: probe_msgs/Inner\n{INNER}\n{sep}\nMSG: probe_msgs/msg/Empty\n{EMPTY}"
    );
    assert_eq!(
        type_hash_from_ros2msg("probe_msgs/msg/Probe", &schema).unwrap(),
        PROBE_HASH
    );
    // A dependency that neither the schema nor the crate has.
    let e = type_hash_from_ros2msg("probe_msgs/msg/Probe", PROBE).unwrap_err();
    assert_eq!(
        e,
        MsgError::UnknownType {
            type_name: "probe_msgs/Inner".into()
        }
    );
}

#[test]
fn errors() {
    assert!(matches!(
        type_hash("nope_msgs/msg/Nope"),
        Err(MsgError::UnknownType { .. })
    ));
    assert!(matches!(
        type_hash("not a type"),
        Err(MsgError::UnknownType { .. })
    ));
    let bad = type_hash_with("probe_msgs/msg/Bad", |_| Some("float64 Bad_Name\n"));
    assert!(matches!(bad, Err(MsgError::MsgSyntax { .. })), "{bad:?}");
    // A cycle does not loop forever.
    let cyc = type_hash_with("probe_msgs/msg/A", |n| match n {
        "probe_msgs/A" => Some("B b\n"),
        "probe_msgs/B" => Some("A a\n"),
        _ => None,
    });
    assert!(cyc.is_ok());
}
