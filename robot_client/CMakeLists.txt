# robot_client: the robot daemon library, testbed-robot, and the motor board emulator
# testbed-board-emu (hardware-in-the-loop tests; docs/hardware.md).
find_package(Boost 1.74 REQUIRED COMPONENTS system)
find_package(Threads REQUIRED)

add_library(robot_lib
  sim_drive.cpp
  input.cpp
  input_filter.cpp
  link_latency.cpp
  robot_agent.cpp
  clock_sync.cpp
  daemon.cpp
  hello_schedule.cpp
  hardware_robot.cpp
  serial_protocol.cpp
  serial_port.cpp
  serial_drive.cpp
  board_emulator.cpp)
target_include_directories(robot_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(robot_lib PUBLIC sim protocol Boost::boost Boost::system Threads::Threads)

add_executable(testbed-robot main.cpp)
target_link_libraries(testbed-robot PRIVATE robot_lib cli)

add_executable(testbed-board-emu board_emu_main.cpp)
target_link_libraries(testbed-board-emu PRIVATE robot_lib cli)
