# ROS 2 interface package harvester_msgs (build with colcon). The Rust crate `msgs` in this
# folder is independent of this file; msgs/tests/ros_package.rs checks that the list below
# names exactly the files in msg/.
cmake_minimum_required(VERSION 3.8)
project(harvester_msgs)

find_package(ament_cmake REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(rosidl_default_generators REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/FieldObservation.msg"
  "msg/PlcStatus.msg"
  "msg/SpeedCommand.msg"
  "msg/VibrationCommand.msg"
  DEPENDENCIES std_msgs builtin_interfaces
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
