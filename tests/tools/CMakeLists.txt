# Tools the tests use. testbed-netem: the UDP impairment proxy (issue 6); its model is a
# library of its own so that tests/tools/*_test.cpp test it on a fake clock.
find_package(Boost 1.74 REQUIRED COMPONENTS system)
find_package(Threads REQUIRED)

add_library(netem_lib netem/impairment.cpp netem/netem_proxy.cpp)
target_include_directories(netem_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(netem_lib PUBLIC Boost::boost Boost::system Threads::Threads nlohmann_json::nlohmann_json)

add_executable(testbed-netem netem/netem_main.cpp)
target_link_libraries(testbed-netem PRIVATE netem_lib cli)
