# The fleet layer's tests (cider::fleet, on loopback). Every TEST_CASE is its own CTest test,
# each bounded by a timeout of 30 s (they take at most a few seconds).
file(GLOB CIDER_FLEET_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(source ${CIDER_FLEET_TEST_SOURCES})
  get_filename_component(name ${source} NAME_WE)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE cider_test_main cider::fleet)
  doctest_discover_tests(${name} TEST_PREFIX "${name}: " PROPERTIES TIMEOUT 30 LABELS fleet
    ENVIRONMENT "CIDER_SOURCE_DIR=${PROJECT_SOURCE_DIR}\\;CIDER_BINARY_DIR=${PROJECT_BINARY_DIR}")
endforeach()
