cmake_minimum_required(VERSION 3.8)
project(eg_ros_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/State.msg"
  "msg/Transition.msg"
  "msg/ModelUpdate.msg"
  "msg/Progress.msg"
  "msg/ProbeResult.msg"
  "srv/Execute.srv"
  "srv/Probe.srv"
  "srv/ComputeGains.srv"
  "srv/GetSnapshot.srv"
  "srv/GetTransitions.srv"
  "srv/GetLandscape.srv"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
