# libFuzzer harnesses (CIDER_BUILD_FUZZERS=ON, clang only): one executable per fuzz_*.cpp, built
# with -fsanitize=fuzzer,address,undefined; fuzz_make_seeds writes the seed corpora. Run them with
# scripts/fuzz.sh.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "CIDER_BUILD_FUZZERS needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++")
endif()

set(CIDER_FUZZ_SANITIZERS -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
file(GLOB CIDER_FUZZ_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_*.cpp)
foreach(source ${CIDER_FUZZ_SOURCES})
  get_filename_component(name ${source} NAME_WE)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE cider::cider cider_warnings)
  if(name STREQUAL "fuzz_make_seeds")
    target_compile_options(${name} PRIVATE ${CIDER_FUZZ_SANITIZERS})
    target_link_options(${name} PRIVATE ${CIDER_FUZZ_SANITIZERS})
  else()
    target_compile_options(${name} PRIVATE -fsanitize=fuzzer ${CIDER_FUZZ_SANITIZERS})
    target_link_options(${name} PRIVATE -fsanitize=fuzzer ${CIDER_FUZZ_SANITIZERS})
  endif()
endforeach()
