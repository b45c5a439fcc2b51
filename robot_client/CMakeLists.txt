# robot_client: the robot daemon library and testbed-robot.
find_package(Boost 1.74 REQUIRED COMPONENTS system)
find_package(Threads REQUIRED)

add_library(robot_lib
  sim_drive.cpp
  input.cpp
  robot_agent.cpp
  clock_sync.cpp
  daemon.cpp)
target_include_directories(robot_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(robot_lib PUBLIC sim protocol Boost::boost Boost::system Threads::Threads)

add_executable(testbed-robot main.cpp)
target_link_libraries(testbed-robot PRIVATE robot_lib)
