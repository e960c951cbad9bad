# cider_fleet: one task's run as a learner process and actor processes over ZeroMQ (issue 14).
# Reuses the continual driver's task suites (examples/continual/suites.hpp) without touching it.
if(NOT TARGET cider::fleet)
  message(STATUS "cider::fleet not available: cider_fleet is not built")
  return()
endif()
find_package(CLI11 REQUIRED)
# Target cider_fleet_driver (cider_fleet is the library's target), binary cider_fleet.
add_executable(cider_fleet_driver fleet.cpp)
set_target_properties(cider_fleet_driver PROPERTIES OUTPUT_NAME cider_fleet)
target_include_directories(cider_fleet_driver PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../continual)
target_link_libraries(cider_fleet_driver PRIVATE cider::fleet cider_local_flags CLI11::CLI11)
if(TARGET cider_bullet_tasks)
  target_link_libraries(cider_fleet_driver PRIVATE cider_bullet_tasks)
  target_compile_definitions(cider_fleet_driver PRIVATE CIDER_HAVE_BULLET)
endif()

# End to end on loopback: a learner and two actor processes on one PointReach task, a short budget.
if(CIDER_BUILD_TESTS)
  # the run resumes from <out>/learner: each test starts from an empty directory
  add_test(NAME cider_fleet_run_clean COMMAND ${CMAKE_COMMAND} -E rm -rf ${CMAKE_CURRENT_BINARY_DIR}/test-run)
  set_tests_properties(cider_fleet_run_clean PROPERTIES FIXTURES_SETUP fleet_run_dir LABELS fleet)
  add_test(NAME cider_fleet_run
           COMMAND cider_fleet_driver run --suite point_reach --task 0 --actors 2 --preset quick --steps 600 --eval-episodes 5
                   --demonstrations 3 --endpoint tcp://127.0.0.1:* --out ${CMAKE_CURRENT_BINARY_DIR}/test-run)
  set_tests_properties(cider_fleet_run PROPERTIES TIMEOUT 120 LABELS fleet FIXTURES_REQUIRED fleet_run_dir
                       PASS_REGULAR_EXPRESSION "\"actor_exit_codes\": \\[[ \n]*0,[ \n]*0[ \n]*\\]")
  # The learner killed mid-run and run again: it resumes from its last save (tests/fleet).
  add_test(NAME cider_fleet_learner_kill
           COMMAND bash ${PROJECT_SOURCE_DIR}/tests/fleet/fleet_learner_kill.sh $<TARGET_FILE:cider_fleet_driver>
                   ${CMAKE_CURRENT_BINARY_DIR}/test-learner-kill)
  set_tests_properties(cider_fleet_learner_kill PROPERTIES TIMEOUT 180 LABELS fleet)
endif()
