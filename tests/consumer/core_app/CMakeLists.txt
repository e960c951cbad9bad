# A downstream project that links cider::core alone, from an install prefix that holds only the
# core's headers (run_consumer.cmake, MODE=core): it compiles every core header.
cmake_minimum_required(VERSION 3.16)
project(cider_core_consumer LANGUAGES CXX)

# Older than cider's C++17: cider::core must raise it through its interface.
set(CMAKE_CXX_STANDARD 14)

# The directory of core_headers.hpp, which includes every header of the install's include/cider.
set(CIDER_CORE_HEADERS_DIR "" CACHE PATH "directory of the generated core_headers.hpp")
if(NOT EXISTS ${CIDER_CORE_HEADERS_DIR}/core_headers.hpp)
  message(FATAL_ERROR "CIDER_CORE_HEADERS_DIR must hold core_headers.hpp, found '${CIDER_CORE_HEADERS_DIR}'")
endif()

find_package(cider CONFIG REQUIRED)

add_executable(core_app main.cpp)
target_include_directories(core_app PRIVATE ${CIDER_CORE_HEADERS_DIR})
target_link_libraries(core_app PRIVATE cider::core)
