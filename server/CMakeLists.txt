# server: the command server library and testbed-server.
find_package(Boost 1.74 REQUIRED COMPONENTS system)
find_package(Threads REQUIRED)

if(NOT EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/http_server.cpp)
  return()
endif()
add_library(server_lib
  http_server.cpp)
target_include_directories(server_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(server_lib PUBLIC sim protocol Boost::boost Boost::system Threads::Threads
  nlohmann_json::nlohmann_json)
