find_package(benchmark REQUIRED)

# One Google Benchmark binary per bench_*.cpp, built with the project's local flags (-march=native
# when CIDER_NATIVE is on).
file(GLOB CIDER_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
foreach(source ${CIDER_BENCH_SOURCES})
  get_filename_component(name ${source} NAME_WE)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE cider::cider cider_local_flags benchmark::benchmark)
endforeach()

# The fleet layer's loopback benchmark: a plain program (it forks actor processes), not Google Benchmark.
if(TARGET cider::fleet)
  add_subdirectory(fleet)
endif()
