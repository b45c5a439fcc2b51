# common: what every layer may use. check: the project-wide assertion (TESTBED_CHECK);
# build_info: the version and commit of this build.
add_library(common check.cpp)
testbed_layer(common common)

configure_file(build_info.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/build_info.cpp @ONLY)
add_library(build_info ${CMAKE_CURRENT_BINARY_DIR}/build_info.cpp)
testbed_layer(build_info common)

# cli: the front ends' argument parsing (CLI11), one usage-error format for every main.
find_package(CLI11 CONFIG REQUIRED)
add_library(cli cli.cpp)
target_include_directories(cli PUBLIC ${CMAKE_BINARY_DIR}/layers/common)  # as build_info
target_link_libraries(cli PUBLIC CLI11::CLI11)
