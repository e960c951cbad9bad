find_package(CLI11 REQUIRED)
add_executable(cider_continual continual.cpp)
target_link_libraries(cider_continual PRIVATE cider::cider cider_local_flags CLI11::CLI11)
if(TARGET cider_bullet_tasks)
  target_link_libraries(cider_continual PRIVATE cider_bullet_tasks)
  target_compile_definitions(cider_continual PRIVATE CIDER_HAVE_BULLET)
endif()
if(TARGET cider::metrics)  # --tensorboard DIR: live metrics as TensorBoard event files and JSON lines
  target_link_libraries(cider_continual PRIVATE cider::metrics)
  target_compile_definitions(cider_continual PRIVATE CIDER_HAVE_METRICS)
  if(CIDER_BUILD_TESTS)  # killed and re-run until done: readable after every kill, the uninterrupted run's values at the end
    add_test(NAME cider_continual_metrics_kill_resume
             COMMAND bash ${PROJECT_SOURCE_DIR}/tests/metrics/driver_kill_resume.sh $<TARGET_FILE:cider_continual>
                     ${CMAKE_CURRENT_BINARY_DIR}/test-metrics-kill-resume)
    set_tests_properties(cider_continual_metrics_kill_resume PROPERTIES TIMEOUT 300 LABELS metrics)
  endif()
endif()
if(TARGET cider::fleet)  # --actors N: episodes from actor processes over ZeroMQ
  target_link_libraries(cider_continual PRIVATE cider::fleet)
  target_include_directories(cider_continual PRIVATE ${PROJECT_SOURCE_DIR}/examples/fleet)
  target_compile_definitions(cider_continual PRIVATE CIDER_HAVE_FLEET)
  if(CIDER_BUILD_TESTS)  # two PointReach stages from two actor processes, one killed mid-stage (tests/fleet)
    add_test(NAME cider_continual_fleet
             COMMAND bash ${PROJECT_SOURCE_DIR}/tests/fleet/continual_fleet.sh $<TARGET_FILE:cider_continual>
                     ${CMAKE_CURRENT_BINARY_DIR}/test-continual-fleet)
    set_tests_properties(cider_continual_fleet PROPERTIES TIMEOUT 120 LABELS fleet)
  endif()
endif()

# Where a student's drift from its teacher comes from (encoder or actor), on a run's archives.
add_executable(cider_drift_sources tools/drift_sources.cpp)
target_link_libraries(cider_drift_sources PRIVATE cider::cider cider_local_flags)
# Whether a learner's critics overrate its own policy on each task's stored data.
add_executable(cider_critic_check tools/critic_check.cpp)
target_link_libraries(cider_critic_check PRIVATE cider::cider cider_local_flags)

# The driver end to end with every baseline on two PointReach tasks (a few seconds).
if(CIDER_BUILD_TESTS AND NOT CMAKE_VERSION VERSION_LESS 3.19)
  if(TARGET cider_bullet_tasks)
    set(have_bullet ON)
  else()
    set(have_bullet OFF)
  endif()
  add_test(NAME cider_continual_baselines
           COMMAND ${CMAKE_COMMAND} -DDRIVER=$<TARGET_FILE:cider_continual> -DCRITIC_CHECK=$<TARGET_FILE:cider_critic_check>
                   -DWORK=${CMAKE_CURRENT_BINARY_DIR}/test-baselines-driver
                   -DHAVE_BULLET=${have_bullet}
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/test_baselines_driver.cmake)
  set_tests_properties(cider_continual_baselines PROPERTIES TIMEOUT 120)
endif()

# Kill -9 at any moment (issue 13): the driver killed many times, at random moments and inside
# file writes, resumes to a report and checkpoints bit-identical to an uninterrupted run's.
if(CIDER_BUILD_TESTS)
  add_executable(cider_run_check ${PROJECT_SOURCE_DIR}/tests/kill/run_check.cpp)
  target_link_libraries(cider_run_check PRIVATE cider::cider cider_warnings)
  add_test(NAME cider_continual_kill_resume
           COMMAND bash ${PROJECT_SOURCE_DIR}/tests/kill/kill_resume.sh $<TARGET_FILE:cider_continual> $<TARGET_FILE:cider_run_check>
                   ${CMAKE_CURRENT_BINARY_DIR}/test-kill-resume)
  set_tests_properties(cider_continual_kill_resume PROPERTIES TIMEOUT 600)
endif()
