# Downstream-use tests: install cider into a temporary prefix and build tests/consumer/app against
# it with find_package, and build the same app with add_subdirectory(<cider source>).
# consumer_core builds tests/consumer/core_app against cider::core alone, from an install that
# holds only the core's headers: it fails when a core header needs what cider::core does not link.
foreach(mode find_package add_subdirectory core)
  set(prefix ${CMAKE_BINARY_DIR}/consumer-prefix)
  if(mode STREQUAL "core")
    set(prefix ${CMAKE_BINARY_DIR}/consumer-core-prefix)
  endif()
  add_test(NAME consumer_${mode}
    COMMAND ${CMAKE_COMMAND}
      -DMODE=${mode}
      -DCIDER_SOURCE_DIR=${PROJECT_SOURCE_DIR}
      -DWORK_DIR=${CMAKE_BINARY_DIR}/consumer-${mode}
      -DPREFIX=${prefix}
      "-DGENERATOR=${CMAKE_GENERATOR}"
      -DCXX_COMPILER=${CMAKE_CXX_COMPILER}
      -DEXPECTED_VERSION=${PROJECT_VERSION}
      -P ${CMAKE_CURRENT_SOURCE_DIR}/run_consumer.cmake)
  set_tests_properties(consumer_${mode} PROPERTIES TIMEOUT 900 LABELS consumer)
endforeach()
