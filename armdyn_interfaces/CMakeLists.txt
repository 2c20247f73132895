cmake_minimum_required(VERSION 3.16)
project(armdyn_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)

set(_armdyn_interface_deps
  builtin_interfaces
  geometry_msgs
  sensor_msgs
  std_msgs
  trajectory_msgs
)
foreach(_dep IN LISTS _armdyn_interface_deps)
  find_package(${_dep} REQUIRED)
endforeach()
# rosidl_generate_interfaces adds these itself (services and actions); find
# them here so that the include-directory fix below covers them too.
find_package(service_msgs REQUIRED)
find_package(action_msgs REQUIRED)

# The ROS 2 wheels on PyPI export their *__rosidl_generator_py targets with the
# Python/NumPy include directories of the machine they were built on
# (e.g. /opt/python/cp311-cp311/...). CMake rejects imported targets whose
# INTERFACE_INCLUDE_DIRECTORIES do not exist, so drop the missing entries.
# In a normal ROS 2 workspace every directory exists and this changes nothing.
get_property(_armdyn_imported_targets DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_target IN LISTS _armdyn_imported_targets)
  if(NOT _target MATCHES "__rosidl_generator_py$")
    continue()
  endif()
  get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(NOT _dirs)
    continue()
  endif()
  set(_kept "")
  set(_dropped "")
  foreach(_dir IN LISTS _dirs)
    # Keep generator expressions untouched; test only plain paths.
    if(_dir MATCHES "^\\$<" OR EXISTS "${_dir}")
      list(APPEND _kept "${_dir}")
    else()
      list(APPEND _dropped "${_dir}")
    endif()
  endforeach()
  if(_dropped)
    message(STATUS "armdyn_interfaces: dropping missing include dirs of ${_target}: ${_dropped}")
    set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
  endif()
endforeach()

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Ellipsoid.msg"
  "msg/Manipulability.msg"
  "msg/ContactSurface.msg"
  "msg/Contact.msg"
  "msg/ContactArray.msg"
  "msg/CollisionState.msg"
  "srv/InverseDynamics.srv"
  "srv/DynamicsTerms.srv"
  "srv/ForwardSimulate.srv"
  "srv/IdentifyPayload.srv"
  "srv/Retime.srv"
  "srv/Linearize.srv"
  "action/Simulate.action"
  DEPENDENCIES ${_armdyn_interface_deps}
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
