cmake_minimum_required(VERSION 3.16)
project(bresa_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)

# The PyPI ROS wheels' exported targets name the include directories of the Python and numpy they were
# built with, in a manylinux build image (/opt/python/cp3XX-cp3XX/...): point them at this machine's.
# A no-op where ROS comes from a distribution's packages, whose targets name real paths.
get_property(_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_target IN LISTS _imported)
  get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(_dirs AND "${_dirs}" MATCHES "/opt/python/cp[0-9]+-cp[0-9]+/")
    list(FILTER _dirs EXCLUDE REGEX "^/opt/python/cp[0-9]+-cp[0-9]+/")
    list(APPEND _dirs ${Python3_INCLUDE_DIRS} ${Python3_NumPy_INCLUDE_DIRS})
    set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_dirs}")
  endif()
endforeach()

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ActionCommand.msg"
  "msg/ReflexEvent.msg"
  "msg/ActionResult.msg"
  "msg/CriticUpdate.msg"
  DEPENDENCIES std_msgs
)
ament_package()
