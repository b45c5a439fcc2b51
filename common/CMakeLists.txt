# common: what every layer may use. build_info: the version and commit of this build.
configure_file(build_info.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/build_info.cpp @ONLY)
add_library(build_info ${CMAKE_CURRENT_BINARY_DIR}/build_info.cpp)
target_include_directories(build_info PUBLIC ${PROJECT_SOURCE_DIR})

# cli: the front ends' argument parsing (CLI11), one usage-error format for every main.
find_package(CLI11 CONFIG REQUIRED)
add_library(cli cli.cpp)
target_include_directories(cli PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cli PUBLIC CLI11::CLI11)
