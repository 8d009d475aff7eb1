cmake_minimum_required(VERSION 3.16)
project(atlantis_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TrackError.msg"
  "msg/RudderCommand.msg"
  "msg/RudderAngle.msg"
  "msg/WaterSpeed.msg"
  "msg/ApparentWind.msg"
  "msg/Heading.msg"
  "msg/WingTail.msg"
  "msg/ControllerState.msg"
  "msg/Line.msg"
  "msg/TrueState.msg"
  "msg/WingCommand.msg"
  "msg/Mission.msg"
  "srv/SetMission.srv"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
