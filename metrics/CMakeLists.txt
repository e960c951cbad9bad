# cider::metrics: live metrics as TensorBoard event files and JSON lines (metrics_sink.hpp), its
# own static library because it needs Debian's protobuf (libprotobuf-dev, protobuf-compiler); the
# core (cider::cider) never links it. Without protobuf the target is left out, and so are the
# driver's --tensorboard flag and the tests of tests/metrics.
find_package(Protobuf QUIET)
if(NOT Protobuf_FOUND OR NOT TARGET protobuf::libprotobuf OR NOT TARGET protobuf::protoc)
  message(STATUS "protobuf (libprotobuf-dev, protobuf-compiler) not found: cider::metrics and cider_continual --tensorboard are not built")
  return()
endif()

set(cider_metrics_generated ${CMAKE_CURRENT_BINARY_DIR}/generated)
set(cider_metrics_proto ${CMAKE_CURRENT_SOURCE_DIR}/proto/cider_tensorboard.proto)
add_custom_command(
  OUTPUT ${cider_metrics_generated}/cider_tensorboard.pb.cc ${cider_metrics_generated}/cider_tensorboard.pb.h
  COMMAND ${CMAKE_COMMAND} -E make_directory ${cider_metrics_generated}
  COMMAND protobuf::protoc --cpp_out=${cider_metrics_generated} -I ${CMAKE_CURRENT_SOURCE_DIR}/proto ${cider_metrics_proto}
  DEPENDS ${cider_metrics_proto} protobuf::protoc
  COMMENT "protoc: cider_tensorboard.proto"
  VERBATIM)

add_library(cider_metrics STATIC
  src/event_file.cpp
  src/metrics_sink.cpp
  ${cider_metrics_generated}/cider_tensorboard.pb.cc)
add_library(cider::metrics ALIAS cider_metrics)
target_compile_features(cider_metrics PUBLIC cxx_std_17)
target_include_directories(cider_metrics PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include ${cider_metrics_generated})
target_link_libraries(cider_metrics PUBLIC cider::rl protobuf::libprotobuf PRIVATE cider_warnings)
# protoc's output is not ours to keep free of warnings.
set_source_files_properties(${cider_metrics_generated}/cider_tensorboard.pb.cc PROPERTIES COMPILE_OPTIONS "-w")
if(NOT CIDER_TOP_LEVEL)
  set_target_properties(cider_metrics PROPERTIES EXCLUDE_FROM_ALL ON)  # built when a consumer links it
endif()
