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
find_package(Threads REQUIRED)

# NOMINSIZE: keep the build type's -O3 (nanobind would add -Os). No -march=native: it changes
# Eigen's alignment in Pinocchio's Model/Data against the prebuilt libpinocchio (heap corruption).
nanobind_add_module(_core NB_STATIC NOMINSIZE
  src/bindings.cpp src/capture_point.cpp src/robot_model.cpp src/controller.cpp src/closed_loop.cpp src/cop_feedback.cpp src/physics.cpp src/dense.cpp src/ik.cpp src/tracking.cpp src/recover.cpp src/walker.cpp src/sensors.cpp src/geometry.cpp src/swing.cpp src/preview.cpp src/overlap.cpp)

# The dense kernels of eq (20) (src/dense.hpp): one object per instruction set, the variant picked
# at load time by the CPU. The file includes no header, so -mavx2 reaches nothing but its loops.
function(dbfc_dense_kernels variant width)
  add_library(dense_${variant} OBJECT src/dense_kernels.cpp)
  set_target_properties(dense_${variant} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  target_compile_definitions(dense_${variant} PRIVATE DBFC_DENSE_NS=${variant} DBFC_DENSE_WIDTH=${width})
  target_compile_options(dense_${variant} PRIVATE ${ARGN})
  target_sources(_core PRIVATE $<TARGET_OBJECTS:dense_${variant}>)
endfunction()
dbfc_dense_kernels(generic 2)
include(CheckCXXCompilerFlag)
check_cxx_compiler_flag("-mavx2 -mfma" DBFC_COMPILER_HAS_AVX2)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$" AND DBFC_COMPILER_HAS_AVX2)
  # -ffp-contract=fast: ISO C++ mode would otherwise keep a*b + c as two roundings, no FMA.
  dbfc_dense_kernels(avx2 4 -mavx2 -mfma -ffp-contract=fast)
  target_compile_definitions(_core PRIVATE DBFC_HAVE_AVX2_KERNELS)
endif()
target_link_libraries(_core PRIVATE
  pinocchio::pinocchio_default pinocchio::pinocchio_parsers eiquadprog::eiquadprog Threads::Threads)
target_compile_definitions(_core PRIVATE DBFC_PINOCCHIO_VERSION="${pinocchio_VERSION}")
# The libraries are found at run time in the cmeel prefix next to the installed package.
set_target_properties(_core PROPERTIES INSTALL_RPATH "$ORIGIN/../cmeel.prefix/lib")

configure_file(dbfc_native/_build_info.py.in "${CMAKE_CURRENT_BINARY_DIR}/_build_info.py" @ONLY)
install(TARGETS _core LIBRARY DESTINATION dbfc_native)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/_build_info.py" DESTINATION dbfc_native)
