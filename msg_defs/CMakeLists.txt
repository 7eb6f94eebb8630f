cmake_minimum_required(VERSION 3.8)
project(eg_ros_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(nav_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/State.msg"
  "msg/Transition.msg"
  "msg/ModelUpdate.msg"
  "msg/Progress.msg"
  "msg/ProbeResult.msg"
  "msg/WorldInfo.msg"
  "srv/Execute.srv"
  "srv/Probe.srv"
  "srv/ComputeGains.srv"
  "srv/GetSnapshot.srv"
  "srv/GetTransitions.srv"
  "srv/GetLandscape.srv"
  "action/Explore.action"
  DEPENDENCIES std_msgs nav_msgs action_msgs builtin_interfaces
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
