cmake_minimum_required(VERSION 3.16)
project(flap_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Wingbeat.msg"
  "msg/TunnelState.msg"
  "msg/TrialSpec.msg"
  "msg/TrialEvent.msg"
  "msg/RigDescription.msg"
  "msg/WrenchBlock.msg"
  "msg/DaqStatus.msg"
  "msg/WingState.msg"
  "msg/TrialResult.msg"
  "msg/StabilitySlope.msg"
  "msg/SweepStatus.msg"
  "msg/DriftOffsets.msg"
  "msg/StabilityTable.msg"
  "msg/AnalogBlock.msg"
  "msg/WindowStop.msg"
  "srv/SetWingbeat.srv"
  "srv/SetPitch.srv"
  "srv/SetWindSpeed.srv"
  "action/RunSweep.action"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
