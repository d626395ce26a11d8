cmake_minimum_required(VERSION 3.16)
project(rrr3_msgs C CXX)

# Interfaces only: every msg/*.msg of this package (CONFIGURE_DEPENDS re-globs when a file is added).
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(rosgraph_msgs REQUIRED)
find_package(sensor_msgs REQUIRED)

file(GLOB _msg_files RELATIVE "${CMAKE_CURRENT_SOURCE_DIR}" CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/msg/*.msg")
list(SORT _msg_files)
if(NOT _msg_files)
  message(FATAL_ERROR "rrr3_msgs: no msg/*.msg files found")
endif()

rosidl_generate_interfaces(${PROJECT_NAME}
  ${_msg_files}
  DEPENDENCIES std_msgs rosgraph_msgs sensor_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
