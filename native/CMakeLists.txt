cmake_minimum_required(VERSION 3.18...3.31)
project(dbfc_native LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python 3.10 COMPONENTS Interpreter Development.Module REQUIRED)

# Pinocchio, Eigen, urdfdom and eiquadprog come as cmeel wheels: their CMake configs live under
# site-packages/cmeel.prefix of the build environment.
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m cmeel cmake
  OUTPUT_VARIABLE CMEEL_PREFIX OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
list(APPEND CMAKE_PREFIX_PATH "${CMEEL_PREFIX}")
if(NOT DEFINED nanobind_ROOT)
  execute_process(
    COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
    OUTPUT_VARIABLE nanobind_ROOT OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
endif()

find_package(nanobind CONFIG REQUIRED)
# EXACT: a module built against one Pinocchio and loaded with another can abort in buildModel.
find_package(pinocchio 4.1.0 EXACT CONFIG REQUIRED)
find_package(eiquadprog CONFIG REQUIRED)

# NOMINSIZE: keep the build type's -O3 (nanobind would add -Os). No -march=native: it changes
# Eigen's alignment in Pinocchio's Model/Data against the prebuilt libpinocchio (heap corruption).
nanobind_add_module(_core NB_STATIC NOMINSIZE
  src/bindings.cpp src/robot_model.cpp src/controller.cpp src/closed_loop.cpp)
target_link_libraries(_core PRIVATE
  pinocchio::pinocchio_default pinocchio::pinocchio_parsers eiquadprog::eiquadprog)
target_compile_definitions(_core PRIVATE DBFC_PINOCCHIO_VERSION="${pinocchio_VERSION}")
# The libraries are found at run time in the cmeel prefix next to the installed package.
set_target_properties(_core PROPERTIES INSTALL_RPATH "$ORIGIN/../cmeel.prefix/lib")

configure_file(dbfc_native/_build_info.py.in "${CMAKE_CURRENT_BINARY_DIR}/_build_info.py" @ONLY)
install(TARGETS _core LIBRARY DESTINATION dbfc_native)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/_build_info.py" DESTINATION dbfc_native)
