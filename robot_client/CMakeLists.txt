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
testbed_layer(robot_lib robot_client)
# sim: the simulated plant behind SimDrive and the board emulator; scenario: robot files.
target_link_libraries(robot_lib PUBLIC sim scenario protocol Boost::boost Boost::system Threads::Threads)

add_executable(testbed-robot main.cpp)
target_link_libraries(testbed-robot PRIVATE robot_lib cli)

add_executable(testbed-board-emu board_emu_main.cpp)
target_link_libraries(testbed-board-emu PRIVATE robot_lib cli)
