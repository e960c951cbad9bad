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

# The include direction between layers (scripts/check_layers.py), and that the check fails on a
# header that includes upward.
if(Python3_Interpreter_FOUND)
  add_test(NAME layers:include_direction COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/check_layers.py ${PROJECT_SOURCE_DIR}/include/cider)
  add_test(NAME layers:check_refuses_upward_include
           COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/check_layers.py ${CMAKE_CURRENT_SOURCE_DIR}/layer_fixture)
  set_tests_properties(layers:check_refuses_upward_include PROPERTIES PASS_REGULAR_EXPRESSION "includes cider/algo/rlpd.hpp, a higher layer")
endif()
