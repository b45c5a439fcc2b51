# common: what every layer may use. check: the project-wide assertion (TESTBED_CHECK);
# build_info: the version and commit of this build.
add_library(common check.cpp)
testbed_layer(common common)

configure_file(build_info.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/build_info.cpp @ONLY)
add_library(build_info ${CMAKE_CURRENT_BINARY_DIR}/build_info.cpp)
testbed_layer(build_info common)
