cmake_minimum_required(VERSION 3.16)
project(hosm_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)

# Every plant model's <Model>Signals.msg, written by tools/gen_signal_msgs.py from plant_sim.
file(GLOB _hosm_signals RELATIVE "${CMAKE_CURRENT_SOURCE_DIR}" CONFIGURE_DEPENDS "msg/*Signals.msg")
list(SORT _hosm_signals)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/PlantState.msg"
  "msg/ControlCommand.msg"
  "msg/ControllerStatus.msg"
  "msg/SupervisorStatus.msg"
  "msg/SupervisorEvent.msg"
  ${_hosm_signals}
  "srv/SwitchController.srv"
  "srv/SetActive.srv"
  DEPENDENCIES std_msgs builtin_interfaces
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()

# The ROS 2 wheels on PyPI export their *__rosidl_generator_py targets with the include
# directories of the machine that built them (/opt/python/...), which do not exist here.
# Replace every include directory that does not exist with this Python's and NumPy's.
# On a regular ROS 2 installation every path exists and nothing changes.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
get_property(_hosm_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_target IN LISTS _hosm_imported)
  get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(NOT _dirs)
    continue()
  endif()
  set(_fixed "")
  set(_changed FALSE)
  foreach(_dir IN LISTS _dirs)
    if(_dir MATCHES "^\\$<" OR EXISTS "${_dir}")
      list(APPEND _fixed "${_dir}")
    else()
      set(_changed TRUE)
    endif()
  endforeach()
  if(_changed)
    list(APPEND _fixed ${Python3_INCLUDE_DIRS} ${Python3_NumPy_INCLUDE_DIRS})
    list(REMOVE_DUPLICATES _fixed)
    set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_fixed}")
  endif()
endforeach()
