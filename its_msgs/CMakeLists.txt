cmake_minimum_required(VERSION 3.8)
project(its_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Collider.msg"
  "msg/ColliderArray.msg"
  "msg/ExperimentParameters.msg"
  "msg/ExperimentState.msg"
  "msg/ForceHistogram.msg"
  "msg/Interaction.msg"
  "msg/MeshTopology.msg"
  "msg/PartCommand.msg"
  "msg/PartReport.msg"
  "srv/Drag.srv"
  "srv/LoadScene.srv"
  "srv/NavigateCache.srv"
  "srv/PinVertex.srv"
  "srv/RestoreFrame.srv"
  "srv/Seek.srv"
  "srv/SetHistogram.srv"
  DEPENDENCIES builtin_interfaces geometry_msgs std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
