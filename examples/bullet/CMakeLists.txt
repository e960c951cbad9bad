# The six Bullet tasks (issue 5): a static library, a render command, tests and a benchmark.
# Bullet is used only here; the core library cider::cider never links it.
# examples/CMakeLists.txt found Bullet (PkgConfig::BULLET) before adding this directory.

add_library(cider_bullet_tasks STATIC
  src/geometry.cpp
  src/world.cpp
  src/camera_rays.cpp
  src/depth_camera.cpp
  src/scene_colours.cpp
  src/rgb_camera.cpp
  src/gripper_fingers.cpp
  src/fixture_parts.cpp
  src/task_spec.cpp
  src/tasks/socket_insertion.cpp
  src/tasks/toothbrush_hanging.cpp
  src/tasks/phone_box_closing.cpp
  src/tasks/connector_plugging.cpp
  src/tasks/safety_hook_coupling.cpp
  src/tasks/chip_tray_placement.cpp
  src/task_env.cpp
  src/scripted_operator.cpp
  src/render_svg.cpp)
target_include_directories(cider_bullet_tasks PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
# cider_local_flags is PUBLIC: with -march=native the Eigen members in these headers change
# alignment, so every consumer must be compiled with the same flags.
target_link_libraries(cider_bullet_tasks PUBLIC cider::cider cider_local_flags PRIVATE PkgConfig::BULLET)
# Bullet's own headers warn under -Wall -Wextra -march=native; treat them as system headers.
target_include_directories(cider_bullet_tasks SYSTEM PRIVATE ${BULLET_INCLUDE_DIRS})

add_executable(cider_render_tasks tools/render_tasks.cpp)
target_link_libraries(cider_render_tasks PRIVATE cider_bullet_tasks cider_local_flags)

add_executable(cider_render_rgb_views tools/render_rgb_views.cpp)
target_link_libraries(cider_render_rgb_views PRIVATE cider_bullet_tasks cider_local_flags)

add_executable(cider_inspect_policy tools/inspect_policy.cpp)
target_link_libraries(cider_inspect_policy PRIVATE cider_bullet_tasks cider_local_flags)

if(CIDER_BUILD_TESTS)
  find_package(doctest REQUIRED)
  include(doctest)
  add_executable(test_bullet_tasks tests/test_main.cpp tests/test_geometry.cpp tests/test_tasks.cpp tests/test_rgb_camera.cpp)
  target_link_libraries(test_bullet_tasks PRIVATE cider_bullet_tasks doctest::doctest cider_local_flags)
  doctest_discover_tests(test_bullet_tasks TEST_PREFIX "bullet: ")
endif()

if(CIDER_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(bench_bullet_tasks bench/bench_tasks.cpp)
  target_link_libraries(bench_bullet_tasks PRIVATE cider_bullet_tasks benchmark::benchmark cider_local_flags)
  add_executable(bench_bullet_cameras bench/bench_cameras.cpp)
  target_link_libraries(bench_bullet_cameras PRIVATE cider_bullet_tasks benchmark::benchmark cider_local_flags)
endif()
