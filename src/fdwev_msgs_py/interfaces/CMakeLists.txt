cmake_minimum_required(VERSION 3.16)
project(fdwev_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

# The PyPI ROS wheels export Python and numpy include directories of the machine that built
# them (/opt/python/cp3XY-cp3XY/...). Point every imported target that carries such a path at
# this interpreter's real include directories before generation.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)
function(fdwev_fix_wheel_include_dirs)
  get_property(targets DIRECTORY PROPERTY IMPORTED_TARGETS)
  foreach(target IN LISTS targets)
    get_target_property(dirs ${target} INTERFACE_INCLUDE_DIRECTORIES)
    if(dirs AND "${dirs}" MATCHES "/opt/python/cp3")
      set(fixed "")
      foreach(dir IN LISTS dirs)
        if(dir MATCHES "^/opt/python/cp3[0-9]+-cp3[0-9]+[^/]*/include/python3")
          list(APPEND fixed ${Python3_INCLUDE_DIRS})
        elseif(dir MATCHES "^/opt/python/cp3.*numpy")
          list(APPEND fixed ${Python3_NumPy_INCLUDE_DIRS})
        else()
          list(APPEND fixed ${dir})
        endif()
      endforeach()
      set_target_properties(${target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${fixed}")
    endif()
  endforeach()
endfunction()

file(GLOB msg_files RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} CONFIGURE_DEPENDS msg/*.msg)
rosidl_generate_interfaces(${PROJECT_NAME}
  ${msg_files}
  DEPENDENCIES std_msgs
)
fdwev_fix_wheel_include_dirs()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
