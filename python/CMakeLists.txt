# The Python module `cider` (target cider_python): pybind11 from Debian, for Debian's python3
# (/usr/bin/python3, which has python3-numpy; pass -DPython_EXECUTABLE=... for another one).
# Built with the example drivers' flags (cider_local_flags) and from their task suites
# (examples/continual/suites.hpp), so that its learning is bit for bit the driver's.
# Use it from the build tree: PYTHONPATH=build/python /usr/bin/python3 -c "import cider".

if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "The Python the module cider is built for")
endif()
find_package(Python 3 QUIET COMPONENTS Interpreter Development.Module NumPy)
if(Python_FOUND)
  find_package(pybind11 2.6 CONFIG QUIET)
endif()
if(NOT Python_FOUND OR NOT pybind11_FOUND)
  message(STATUS "CIDER_PYTHON: Python 3 with numpy and its headers, or pybind11, not found (Debian: python3-dev python3-numpy "
                 "pybind11-dev): the Python module cider is not built")
  return()
endif()

# NO_EXTRAS: no link-time optimisation, so the module's code is compiled as the driver's is.
pybind11_add_module(cider_python MODULE NO_EXTRAS module.cpp envs.cpp learner.cpp continual.cpp data.cpp)
set_target_properties(cider_python PROPERTIES OUTPUT_NAME cider LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python)
target_include_directories(cider_python PRIVATE ${PROJECT_SOURCE_DIR}/examples/continual)
target_link_libraries(cider_python PRIVATE cider::cider cider_local_flags)
if(TARGET cider_bullet_tasks)
  # The Bullet tasks' own sources again, position-independent for the shared module (the drivers'
  # static library cider_bullet_tasks is not), with that library's include directories and links.
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(PYTHON_BULLET REQUIRED IMPORTED_TARGET bullet-float64)  # examples/ found it; its target is local there
  get_target_property(bullet_sources cider_bullet_tasks SOURCES)
  get_target_property(bullet_dir cider_bullet_tasks SOURCE_DIR)
  list(TRANSFORM bullet_sources PREPEND ${bullet_dir}/)
  add_library(cider_python_bullet_tasks STATIC EXCLUDE_FROM_ALL ${bullet_sources})
  set_target_properties(cider_python_bullet_tasks PROPERTIES POSITION_INDEPENDENT_CODE ON)
  target_include_directories(cider_python_bullet_tasks PUBLIC ${bullet_dir}/include)
  target_include_directories(cider_python_bullet_tasks SYSTEM PRIVATE ${PYTHON_BULLET_INCLUDE_DIRS})
  target_link_libraries(cider_python_bullet_tasks PUBLIC cider::cider cider_local_flags PRIVATE PkgConfig::PYTHON_BULLET)
  target_link_libraries(cider_python PRIVATE cider_python_bullet_tasks)
  target_compile_definitions(cider_python PRIVATE CIDER_HAVE_BULLET)
endif()
message(STATUS "CIDER_PYTHON: the module cider for ${Python_EXECUTABLE} (${Python_VERSION}) in ${PROJECT_BINARY_DIR}/python")

# tests/python: the module's tests, run by the same Python (label python).
if(CIDER_BUILD_TESTS AND TARGET cider_continual)
  add_test(NAME python_module
           COMMAND ${CMAKE_COMMAND} -E env PYTHONPATH=${PROJECT_BINARY_DIR}/python
                   CIDER_CONTINUAL=$<TARGET_FILE:cider_continual> CIDER_TEST_WORK=${CMAKE_CURRENT_BINARY_DIR}/test-python
                   ${Python_EXECUTABLE} ${PROJECT_SOURCE_DIR}/tests/python/test_module.py)
  set_tests_properties(python_module PROPERTIES TIMEOUT 180 LABELS python)
endif()
