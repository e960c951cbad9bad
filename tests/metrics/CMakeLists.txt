# cider::metrics' tests: event files read back and decoded with protobuf, a writer killed
# mid-run, a resumed writer. Every TEST_CASE is its own CTest test.
file(GLOB CIDER_METRICS_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(source ${CIDER_METRICS_TEST_SOURCES})
  get_filename_component(name ${source} NAME_WE)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE cider_test_main cider::metrics)
  doctest_discover_tests(${name} TEST_PREFIX "${name}: " PROPERTIES TIMEOUT 60 LABELS metrics
    ENVIRONMENT "CIDER_SOURCE_DIR=${PROJECT_SOURCE_DIR}\\;CIDER_BINARY_DIR=${PROJECT_BINARY_DIR}")
endforeach()
