cmake_minimum_required(VERSION 3.8)
project(its_msgs)

find_package(ament_cmake REQUIRED)
# ITS_MSGS_PYTHON_ONLY: generate the C and Python type supports only, which is all rclpy uses (a
# virtualenv of PyPI wheels, tools/build-its-msgs: half the build time). Off by default: a
# colcon build of this package makes every type support, as any interface package does.
option(ITS_MSGS_PYTHON_ONLY "generate only the C and Python type supports" OFF)
if(ITS_MSGS_PYTHON_ONLY)
  find_package(rosidl_cmake REQUIRED)
  foreach(generator rosidl_generator_type_description rosidl_generator_c rosidl_typesupport_c
      rosidl_typesupport_fastrtps_c rosidl_typesupport_introspection_c rosidl_generator_py)
    find_package(${generator} REQUIRED)
  endforeach()
else()
  find_package(rosidl_default_generators REQUIRED)
endif()
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(std_msgs REQUIRED)

if(ITS_MSGS_PYTHON_ONLY)
  # the message packages found above register their C++ generators too: drop those
  list(FILTER AMENT_EXTENSIONS_rosidl_generate_idl_interfaces EXCLUDE REGEX "_cpp:")
endif()
rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Collider.msg"
  "msg/ColliderArray.msg"
  "msg/ExperimentParameters.msg"
  "msg/ExperimentState.msg"
  "msg/ForceHistogram.msg"
  "msg/Interaction.msg"
  "msg/MeshTopology.msg"
  "msg/PackedExperimentState.msg"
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
