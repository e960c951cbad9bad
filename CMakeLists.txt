cmake_minimum_required(VERSION 3.16)

# The version lives in include/cider/version.hpp only.
file(STRINGS ${CMAKE_CURRENT_SOURCE_DIR}/include/cider/version.hpp cider_version_line REGEX "CIDER_VERSION_STRING")
string(REGEX MATCH "[0-9]+\\.[0-9]+\\.[0-9]+" cider_version "${cider_version_line}")
project(cider VERSION ${cider_version} LANGUAGES CXX)

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(CIDER_TOP_LEVEL OFF)
if(CMAKE_SOURCE_DIR STREQUAL PROJECT_SOURCE_DIR)
  set(CIDER_TOP_LEVEL ON)
endif()

option(CIDER_BUILD_TESTS "Build the doctest suite" ${CIDER_TOP_LEVEL})
option(CIDER_BUILD_EXAMPLES "Build the example drivers (needs Bullet for the Bullet tasks)" ${CIDER_TOP_LEVEL})
option(CIDER_BUILD_BENCHMARKS "Build the Google Benchmark targets" ${CIDER_TOP_LEVEL})
option(CIDER_BUILD_FUZZERS "Build the libFuzzer harnesses in fuzz/ (needs clang)" OFF)
option(CIDER_NATIVE "Compile tests, examples and benchmarks with -march=native (never exported)" ON)

if(CIDER_TOP_LEVEL AND NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)

# The library: header-only, C++17, no architecture flags. One target per layer group, each linking
# the one below (scripts/check_layers.py checks that headers include only downward):
#   cider::core       detail/ core/ autodiff/ nn/ optim/ routing/ losses/
#   cider::rl         data/ env/ eval/ algo/ continual/ (the learners, archives, reports as numbers,
#                     the continual loop and its methods)
#   cider::baselines  baselines/ (TD3+BC, the offline methods)
#   cider::tools      tools/ (SVG pictures and Markdown from reports), testing/ (task fixtures)
#   cider::cider      all of them
add_library(cider_core INTERFACE)
target_compile_features(cider_core INTERFACE cxx_std_17)
target_include_directories(cider_core INTERFACE
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(cider_core INTERFACE Eigen3::Eigen nlohmann_json::nlohmann_json)
add_library(cider_rl INTERFACE)
target_link_libraries(cider_rl INTERFACE cider_core)
add_library(cider_baselines INTERFACE)
target_link_libraries(cider_baselines INTERFACE cider_rl)
add_library(cider_tools INTERFACE)
target_link_libraries(cider_tools INTERFACE cider_rl)
add_library(cider INTERFACE)
target_link_libraries(cider INTERFACE cider_baselines cider_tools)
foreach(layer core rl baselines tools)
  add_library(cider::${layer} ALIAS cider_${layer})
  set_target_properties(cider_${layer} PROPERTIES EXPORT_NAME ${layer})
endforeach()
add_library(cider::cider ALIAS cider)

# Flags for the project's own binaries (tests, examples, benchmarks): never part of cider::cider.
add_library(cider_warnings INTERFACE)
# GCC 12 reports false (maybe-)uninitialized warnings inside its AVX-512 intrinsics used by Eigen.
target_compile_options(cider_warnings INTERFACE -Wall -Wextra $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized -Wno-uninitialized>)
add_library(cider_local_flags INTERFACE)
target_link_libraries(cider_local_flags INTERFACE cider_warnings)
if(CIDER_NATIVE)
  target_compile_options(cider_local_flags INTERFACE -march=native)
endif()

install(TARGETS cider cider_core cider_rl cider_baselines cider_tools EXPORT ciderTargets)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT ciderTargets NAMESPACE cider:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/cider)
configure_package_config_file(cmake/ciderConfig.cmake.in
  ${PROJECT_BINARY_DIR}/ciderConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/cider)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/ciderConfigVersion.cmake
  COMPATIBILITY SameMajorVersion ARCH_INDEPENDENT)
install(FILES ${PROJECT_BINARY_DIR}/ciderConfig.cmake ${PROJECT_BINARY_DIR}/ciderConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/cider)

# The fleet layer (actors and a learner over ZeroMQ): its own target, cider::fleet. The core
# (cider::cider) never includes it and does not need ZeroMQ.
option(CIDER_FLEET "Build the fleet layer cider::fleet (needs Debian's cppzmq-dev and libzmq3-dev)" ON)
set(CIDER_HAVE_FLEET OFF)
if(CIDER_FLEET)
  find_package(cppzmq QUIET)
  if(cppzmq_FOUND)
    set(CIDER_HAVE_FLEET ON)
    add_library(cider_fleet INTERFACE)
    add_library(cider::fleet ALIAS cider_fleet)
    set_target_properties(cider_fleet PROPERTIES EXPORT_NAME fleet)
    target_link_libraries(cider_fleet INTERFACE cider cppzmq)
    install(TARGETS cider_fleet EXPORT ciderFleetTargets)
    install(EXPORT ciderFleetTargets NAMESPACE cider:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/cider)
  else()
    message(STATUS "cppzmq not found: cider::fleet, its tests, example and benchmark are not built")
  endif()
endif()

# Live metrics as TensorBoard event files and JSON lines: its own static library, cider::metrics
# (metrics/CMakeLists.txt), which needs Debian's protobuf. The core (cider::cider) does not.
option(CIDER_METRICS "Build cider::metrics (needs Debian's libprotobuf-dev and protobuf-compiler)" ON)
if(CIDER_METRICS)
  add_subdirectory(metrics)
endif()

if(CIDER_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(CIDER_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
# The Python module `cider` (python/): its own target, cider_python, on by default where pybind11
# and Python are found. It builds on the example drivers' task suites, so it comes after them; the
# core (cider::cider) never needs Python.
option(CIDER_PYTHON "Build the Python module cider (needs Debian's pybind11-dev, python3-dev, python3-numpy)" ON)
if(CIDER_PYTHON)
  if(CIDER_BUILD_EXAMPLES)
    add_subdirectory(python)
  else()
    message(STATUS "CIDER_PYTHON needs CIDER_BUILD_EXAMPLES (the module uses the drivers' task suites): not built")
  endif()
endif()
if(CIDER_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
if(CIDER_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()
