//! The ROS 2 package files agree with the crate: CMakeLists.txt generates exactly the files in
//! msg/, package.xml declares what colcon/rosidl need, and the upstream definitions in
//! ros_std/ keep their exact field and constant lines.

use std::collections::BTreeSet;
use std::path::Path;

use msgs::ros::known_types;
use msgs::ros::msg_def::MsgDef;

fn read(rel: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(rel);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn msg_files() -> BTreeSet<String> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("msg");
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.ends_with(".msg"))
        .collect()
}

/// The `rosidl_generate_interfaces(...)` call of CMakeLists.txt: its interface files and its
/// DEPENDENCIES.
fn rosidl_call() -> (BTreeSet<String>, BTreeSet<String>) {
    let cmake = read("CMakeLists.txt");
    let start = cmake
        .find("rosidl_generate_interfaces(")
        .expect("rosidl_generate_interfaces call");
    let body = &cmake[start + "rosidl_generate_interfaces(".len()..];
    let body = &body[..body.find(')').unwrap()];
    let mut tokens = body.split_whitespace();
    assert_eq!(tokens.next(), Some("${PROJECT_NAME}"));
    let mut files = BTreeSet::new();
    let mut deps = BTreeSet::new();
    let mut in_deps = false;
    for t in tokens {
        match t {
            "DEPENDENCIES" => in_deps = true,
            _ if in_deps => {
                deps.insert(t.to_string());
            }
            _ => {
                let f = t.trim_matches('"');
                files.insert(f.strip_prefix("msg/").expect("msg/ file").to_string());
            }
        }
    }
    (files, deps)
}

#[test]
fn cmake_generates_exactly_the_msg_files() {
    let (files, deps) = rosidl_call();
    assert_eq!(files, msg_files());
    assert_eq!(
        deps,
        BTreeSet::from(["std_msgs".to_string(), "builtin_interfaces".to_string()])
    );
    let cmake = read("CMakeLists.txt");
    assert!(cmake.contains("project(harvester_msgs)"));
    for pkg in [
        "ament_cmake",
        "rosidl_default_generators",
        "std_msgs",
        "builtin_interfaces",
    ] {
        assert!(
            cmake.contains(&format!("find_package({pkg} REQUIRED)")),
            "find_package({pkg})"
        );
    }
    assert!(cmake.contains("ament_export_dependencies(rosidl_default_runtime)"));
    assert!(cmake.trim_end().ends_with("ament_package()"));
}

#[test]
fn every_msg_file_is_a_rust_type_and_back() {
    let rust: BTreeSet<String> = known_types()
        .filter_map(|t| t.strip_prefix("harvester_msgs/msg/"))
        .map(|n| format!("{n}.msg"))
        .collect();
    assert_eq!(rust, msg_files());
    for file in msg_files() {
        let name = file.trim_end_matches(".msg");
        let text = read(&format!("msg/{file}"));
        assert_eq!(
            msgs::ros::definition(&format!("harvester_msgs/{name}")),
            Some(text.as_str()),
            "{file}: embedded text"
        );
    }
}

#[test]
fn package_xml_declares_a_rosidl_package() {
    let xml = read("package.xml");
    for needle in [
        r#"<package format="3">"#,
        "<name>harvester_msgs</name>",
        "<buildtool_depend>ament_cmake</buildtool_depend>",
        "<build_depend>rosidl_default_generators</build_depend>",
        "<exec_depend>rosidl_default_runtime</exec_depend>",
        "<member_of_group>rosidl_interface_packages</member_of_group>",
        "<build_type>ament_cmake</build_type>",
        "<depend>std_msgs</depend>",
        "<depend>builtin_interfaces</depend>",
    ] {
        assert!(xml.contains(needle), "package.xml lacks {needle}");
    }
    // Every package the messages use is a declared dependency.
    let (_, cmake_deps) = rosidl_call();
    for file in msg_files() {
        let name = file.trim_end_matches(".msg");
        let def = MsgDef::parse(
            &format!("harvester_msgs/{name}"),
            &read(&format!("msg/{file}")),
        )
        .unwrap();
        for dep in def.dependencies() {
            let pkg = dep.split('/').next().unwrap();
            if pkg != "harvester_msgs" {
                assert!(
                    xml.contains(&format!("<depend>{pkg}</depend>")),
                    "{file}: {pkg} not in package.xml"
                );
                assert!(
                    cmake_deps.contains(pkg),
                    "{file}: {pkg} not in DEPENDENCIES"
                );
            }
        }
    }
}

/// Non-comment, non-blank lines, trimmed at the right.
fn code_lines(text: &str) -> Vec<String> {
    text.lines()
        .map(|l| match l.find('#') {
            Some(i) => &l[..i],
            None => l,
        })
        .map(|l| l.trim_end().to_string())
        .filter(|l| !l.is_empty())
        .collect()
}

#[test]
fn upstream_definitions_keep_their_exact_lines() {
    // The field and constant lines of ros2/rcl_interfaces and ros2/common_interfaces
    // (Humble..Jazzy), spacing included: Wrench really has two spaces.
    let upstream: &[(&str, &[&str])] = &[
        (
            "builtin_interfaces/msg/Time",
            &["int32 sec", "uint32 nanosec"],
        ),
        (
            "std_msgs/msg/Header",
            &["builtin_interfaces/Time stamp", "string frame_id"],
        ),
        (
            "geometry_msgs/msg/Vector3",
            &["float64 x", "float64 y", "float64 z"],
        ),
        (
            "geometry_msgs/msg/Wrench",
            &["Vector3  force", "Vector3  torque"],
        ),
        (
            "geometry_msgs/msg/WrenchStamped",
            &["std_msgs/Header header", "Wrench wrench"],
        ),
        (
            "rosgraph_msgs/msg/Clock",
            &["builtin_interfaces/Time clock"],
        ),
        (
            "diagnostic_msgs/msg/KeyValue",
            &["string key", "string value"],
        ),
        (
            "diagnostic_msgs/msg/DiagnosticStatus",
            &[
                "byte OK=0",
                "byte WARN=1",
                "byte ERROR=2",
                "byte STALE=3",
                "byte level",
                "string name",
                "string message",
                "string hardware_id",
                "KeyValue[] values",
            ],
        ),
        (
            "diagnostic_msgs/msg/DiagnosticArray",
            &["std_msgs/Header header", "DiagnosticStatus[] status"],
        ),
        (
            "can_msgs/msg/Frame",
            &[
                "std_msgs/Header header",
                "uint32 id",
                "bool is_rtr",
                "bool is_extended",
                "bool is_error",
                "uint8 dlc",
                "uint8[8] data",
            ],
        ),
    ];
    for (name, lines) in upstream {
        let file = read(&format!("ros_std/{name}.msg"));
        assert_eq!(code_lines(&file), *lines, "{name}");
        assert_eq!(
            msgs::ros::definition(name),
            Some(file.as_str()),
            "{name}: embedded text"
        );
        assert!(
            file.ends_with('\n'),
            "{name}: installed .msg files end with a newline"
        );
    }
    let std_types = known_types()
        .filter(|t| !t.starts_with("harvester_msgs/"))
        .count();
    assert_eq!(std_types, upstream.len());
}
