# cider_fleet_bench: loopback transitions per second and parameter-broadcast latency (issue 14).
add_executable(cider_fleet_bench bench_fleet.cpp)
target_link_libraries(cider_fleet_bench PRIVATE cider::fleet cider_local_flags)
