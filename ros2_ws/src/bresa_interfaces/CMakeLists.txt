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

# Loadable from the venv with no environment sourced (every node and test runs from .venv/bin): each
# library finds its siblings in lib/ by its RUNPATH, the Python extensions in
# lib/python3.X/site-packages/bresa_interfaces/ three levels up.
set(CMAKE_INSTALL_RPATH "$ORIGIN;$ORIGIN/../../..")

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ActionCommand.msg"
  "msg/ReflexEvent.msg"
  "msg/ActionResult.msg"
  "msg/CriticUpdate.msg"
  DEPENDENCIES std_msgs
)

# rosidl_typesupport_c hands a type to the rmw by dlopen()ing lib<pkg>__<typesupport>.so by its bare name
# (type_support_dispatch.hpp), which searches LD_LIBRARY_PATH, not this package's RUNPATH. Linked as
# dependencies of the dispatch library, the Fast DDS and introspection libraries are already loaded when
# it asks, and dlopen() returns them by their soname; with the workspace sourced they are the same files.
target_link_options(${PROJECT_NAME}__rosidl_typesupport_c PRIVATE "LINKER:--no-as-needed")
target_link_libraries(${PROJECT_NAME}__rosidl_typesupport_c PRIVATE
  ${PROJECT_NAME}__rosidl_typesupport_fastrtps_c
  ${PROJECT_NAME}__rosidl_typesupport_introspection_c)

ament_package()
