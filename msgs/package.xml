<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>harvester_msgs</name>
  <version>0.1.0</version>
  <description>
    Messages of the harvester-twin: PLC status (plc/status), vibration and speed setpoints
    (plc/cmd/vibration, plc/cmd/speed) and steady-state field observations. The Rust crate in
    the same folder (msgs) encodes the same types; its tests check that both agree.
  </description>
  <maintainer email="harvester-twin@example.com">harvester-twin developers</maintainer>
  <license>MIT OR Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <build_depend>rosidl_default_generators</build_depend>

  <depend>builtin_interfaces</depend>
  <depend>std_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
