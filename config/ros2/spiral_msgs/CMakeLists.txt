cmake_minimum_required(VERSION 3.8)
project(spiral_msgs)

find_package(ament_cmake REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(rosidl_default_generators REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Vector1X.msg"
  "msg/OilState.msg"
  "msg/SpiralPrediction.msg"
  "msg/SpiralCandidate.msg"
  "msg/SpiralAdvice.msg"
  "msg/SpiralWarning.msg"
  DEPENDENCIES builtin_interfaces
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
