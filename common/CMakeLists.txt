# common: what every layer may use. build_info: the version and commit of this build.
configure_file(build_info.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/build_info.cpp @ONLY)
add_library(build_info ${CMAKE_CURRENT_BINARY_DIR}/build_info.cpp)
target_include_directories(build_info PUBLIC ${PROJECT_SOURCE_DIR})
