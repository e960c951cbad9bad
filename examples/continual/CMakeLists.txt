find_package(CLI11 REQUIRED)
add_executable(cider_continual continual.cpp)
target_link_libraries(cider_continual PRIVATE cider::cider cider_local_flags CLI11::CLI11)
if(TARGET cider_bullet_tasks)
  target_link_libraries(cider_continual PRIVATE cider_bullet_tasks)
  target_compile_definitions(cider_continual PRIVATE CIDER_HAVE_BULLET)
endif()

# The driver end to end with every baseline on two PointReach tasks (a few seconds).
if(CIDER_BUILD_TESTS AND NOT CMAKE_VERSION VERSION_LESS 3.19)
  add_test(NAME cider_continual_baselines
           COMMAND ${CMAKE_COMMAND} -DDRIVER=$<TARGET_FILE:cider_continual> -DWORK=${CMAKE_CURRENT_BINARY_DIR}/test-baselines-driver
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/test_baselines_driver.cmake)
  set_tests_properties(cider_continual_baselines PROPERTIES TIMEOUT 120)
endif()

# Where a student's drift from its teacher comes from (encoder or actor), on a run's archives.
add_executable(cider_drift_sources tools/drift_sources.cpp)
target_link_libraries(cider_drift_sources PRIVATE cider::cider cider_local_flags)
