find_package(doctest REQUIRED)
include(doctest)

add_library(cider_test_main STATIC test_main.cpp)
target_link_libraries(cider_test_main PUBLIC cider::cider doctest::doctest cider_local_flags)

# One executable per test_*.cpp; every TEST_CASE is registered with CTest under its own name.
file(GLOB CIDER_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(source ${CIDER_TEST_SOURCES})
  get_filename_component(name ${source} NAME_WE)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE cider_test_main)
  doctest_discover_tests(${name} TEST_PREFIX "${name}: " PROPERTIES
    ENVIRONMENT "CIDER_SOURCE_DIR=${PROJECT_SOURCE_DIR}\\;CIDER_BINARY_DIR=${PROJECT_BINARY_DIR}")
endforeach()

# Issue 12: two units built for different instruction sets, linked into one binary, must agree on
# cider's classes. Not cider_local_flags: its -march=native would override the units' flags.
# Eigen's allocator depends on EIGEN_MAX_ALIGN_BYTES, so all units fix it, as Eigen documents for
# mixing instruction sets. The units without AVX-512 come first: the linker keeps the first copy of
# an inline function, so on a CPU without AVX-512 their calls reach no AVX-512 code.
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang" AND CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64)$")
  add_executable(test_mixed_isa mixed_isa/test_mixed_isa.cpp mixed_isa/probe_baseline.cpp mixed_isa/probe_avx512.cpp test_main.cpp)
  target_link_libraries(test_mixed_isa PRIVATE cider::cider doctest::doctest cider_warnings)
  target_compile_definitions(test_mixed_isa PRIVATE EIGEN_MAX_ALIGN_BYTES=64)
  set_source_files_properties(mixed_isa/probe_avx512.cpp PROPERTIES
    COMPILE_OPTIONS "-mavx512f;-mavx512dq;-mavx512bw;-mavx512vl;-mfma")
  set_source_files_properties(mixed_isa/probe_baseline.cpp PROPERTIES COMPILE_OPTIONS "-march=x86-64")
  doctest_discover_tests(test_mixed_isa TEST_PREFIX "test_mixed_isa: ")
else()
  message(STATUS "test_mixed_isa needs GCC or Clang on x86-64: not built")
endif()

if(TARGET cider::fleet)
  add_subdirectory(fleet)
endif()

# cider::metrics (TensorBoard event files and JSON lines), when protobuf was found.
if(TARGET cider::metrics)
  add_subdirectory(metrics)
endif()

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/consumer/CMakeLists.txt)
  add_subdirectory(consumer)
endif()

# The user guide's examples: every docs/snippets/<name>.cpp is built as snippet_<name> and run as
# the test snippet:<name> (in its own working directory), so the guide cannot drift from the code.
file(GLOB CIDER_SNIPPET_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/docs/snippets/*.cpp)
foreach(source ${CIDER_SNIPPET_SOURCES})
  get_filename_component(name ${source} NAME_WE)
  add_executable(snippet_${name} ${source})
  target_link_libraries(snippet_${name} PRIVATE cider::cider cider_local_flags)
  set(snippet_dir ${CMAKE_CURRENT_BINARY_DIR}/snippets/${name})
  file(MAKE_DIRECTORY ${snippet_dir})
  add_test(NAME snippet:${name} COMMAND snippet_${name} WORKING_DIRECTORY ${snippet_dir})
  set_tests_properties(snippet:${name} PROPERTIES TIMEOUT 120 LABELS snippet)
endforeach()
# The guide's C++ blocks must be excerpts of those programs.
find_package(Python3 COMPONENTS Interpreter QUIET)
if(Python3_Interpreter_FOUND)
  add_test(NAME snippet:guide_excerpts
    COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/docs/snippets/check_excerpts.py
      ${PROJECT_SOURCE_DIR}/docs/user-guide.md ${PROJECT_SOURCE_DIR}/docs/snippets)
  set_tests_properties(snippet:guide_excerpts PROPERTIES LABELS snippet)
else()
  message(STATUS "python3 not found: the test snippet:guide_excerpts is not registered")
endif()

# The include direction between layers and CMake targets (scripts/check_layers.py) on the real
# headers, the map of the headers in docs/design.md against the files, and that the check fails on
# each fixture of tests/layer_fixture (each a small include/cider tree with one kind of violation),
# naming the file, the line and the rule.
# The check needs python3 (scripts/setup.sh installs it): without it, configuration fails rather
# than leaving the tests out.
find_package(Python3 COMPONENTS Interpreter QUIET)
if(NOT Python3_Interpreter_FOUND)
  message(FATAL_ERROR "python3 not found: the layer tests (layers:*, scripts/check_layers.py) need it. "
                      "Install python3 (scripts/setup.sh does) or pass -DPython3_EXECUTABLE=<path>.")
endif()
set(cider_check_layers ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/check_layers.py)
add_test(NAME layers:include_direction
         COMMAND ${cider_check_layers} ${PROJECT_SOURCE_DIR}/include/cider --cmake ${PROJECT_SOURCE_DIR}/CMakeLists.txt
                 --map ${PROJECT_SOURCE_DIR}/docs/design.md)
# layers:<name> runs the check on layer_fixture/<fixture>/cider (with the fixture's CMakeLists.txt
# and map design.md where it has them) and passes when the output holds `message` and a non-zero
# count of violations.
function(cider_layer_fixture_test name fixture message)
  set(dir ${CMAKE_CURRENT_SOURCE_DIR}/layer_fixture/${fixture})
  set(cmake_file ${PROJECT_SOURCE_DIR}/CMakeLists.txt)
  if(EXISTS ${dir}/CMakeLists.txt)
    set(cmake_file ${dir}/CMakeLists.txt)
  endif()
  set(map)
  if(EXISTS ${dir}/design.md)
    set(map --map ${dir}/design.md)
  endif()
  add_test(NAME layers:${name}
           COMMAND ${cider_check_layers} ${dir}/cider --cmake ${cmake_file} ${map})
  set_tests_properties(layers:${name} PROPERTIES
    PASS_REGULAR_EXPRESSION "${message}.*check_layers: [0-9]+ files, [0-9]+ includes, [1-9][0-9]* violations")
endfunction()
cider_layer_fixture_test(check_refuses_upward_include upward
  "core/upward\\.hpp:3: #include \"cider/algo/rlpd\\.hpp\": rank rule: core/ \\(rank 1\\) includes algo/ \\(rank 7\\), a higher layer")
cider_layer_fixture_test(check_refuses_relative_upward_include relative
  "core/relative\\.hpp:3: #include \"\\.\\./algo/rlpd\\.hpp\": rank rule: core/ \\(rank 1\\) includes algo/ \\(rank 7\\), a higher layer")
cider_layer_fixture_test(check_refuses_upward_include_in_ipp ipp
  "autodiff/tape\\.ipp:3: #include <cider/nn/mlp\\.hpp>: rank rule: autodiff/ \\(rank 2\\) includes nn/ \\(rank 3\\), a higher layer")
cider_layer_fixture_test(check_refuses_peer_include peer
  "nn/mlp\\.hpp:4: #include \"\\.\\./optim/adam\\.hpp\": rank rule: nn/ includes optim/, a peer layer \\(both rank 3\\)")
cider_layer_fixture_test(check_refuses_tools_including_fleet target_fleet
  "tools/svg\\.hpp:4: #include \"cider/fleet/transport\\.hpp\": target rule: tools/ is in cider::tools, which does not link cider::fleet")
cider_layer_fixture_test(check_refuses_testing_including_baselines target_baselines
  "testing/tasks\\.hpp:4: #include \"cider/baselines/td3bc\\.hpp\": target rule: testing/ is in cider::tools, which does not link cider::baselines")
cider_layer_fixture_test(check_refuses_zeromq_outside_fleet target_zeromq
  "algo/learner\\.hpp:4: #include <zmq\\.hpp>: target rule: algo/ is in cider::rl, which does not link cppzmq")
cider_layer_fixture_test(check_refuses_cmake_drift cmake_drift
  "target cider_tools \\(cider::tools\\), which check_layers\\.py maps layers to, is not defined there")
cider_layer_fixture_test(check_refuses_file_missing_from_map map_drift
  "map: .*map_drift/cider/core/unlisted\\.hpp exists, but the map in .*design\\.md \\('## Map of the headers'\\) does not list it")
cider_layer_fixture_test(check_refuses_map_entry_without_file map_drift
  "map: .*design\\.md lists core/gone\\.hpp, which does not exist under")
# It says that it cannot run (and exits with 2) when it has nothing to read.
add_test(NAME layers:check_fails_without_input
         COMMAND ${cider_check_layers} ${CMAKE_CURRENT_SOURCE_DIR}/layer_fixture/no_such_tree/cider)
set_tests_properties(layers:check_fails_without_input PROPERTIES
  PASS_REGULAR_EXPRESSION "check_layers: cannot run: .*no_such_tree/cider is not a directory")
