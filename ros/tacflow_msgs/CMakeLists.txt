cmake_minimum_required(VERSION 3.8)
project(tacflow_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

# Keep in sync with crates/tacflow-msgs (a test there parses these files and checks the Rust
# types field by field).
rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TactileFeatures.msg"
  "msg/Marker.msg"
  "msg/MarkerField.msg"
  "msg/PairFeatures.msg"
  "msg/PlacingState.msg"
  "msg/NodeState.msg"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
