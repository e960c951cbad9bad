# Example drivers. Each subdirectory adds its own targets; the Bullet task library comes first so
# that the drivers can link it. Without Bullet (pkg-config module bullet-float64) the Bullet tasks
# and their tools are skipped and the other examples build (cider_continual without the Bullet suites).
find_package(PkgConfig QUIET)
if(PkgConfig_FOUND)
  pkg_check_modules(BULLET QUIET IMPORTED_TARGET bullet-float64)
endif()
if(BULLET_FOUND)
  add_subdirectory(bullet)
else()
  message(STATUS "Bullet (bullet-float64) not found: the Bullet tasks and tools are not built")
endif()
file(GLOB CIDER_EXAMPLE_DIRS LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(dir ${CIDER_EXAMPLE_DIRS})
  if(IS_DIRECTORY ${dir} AND EXISTS ${dir}/CMakeLists.txt AND NOT dir MATCHES "/bullet$")
    add_subdirectory(${dir})
  endif()
endforeach()
