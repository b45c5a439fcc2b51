# control: the pure control library. Eigen only: no IO, JSON, files or clocks.
add_library(control
  check.cpp
  robot_params.cpp
  plant.cpp
  ly_comp.cpp
  controller.cpp
  trajectory.cpp
  waypoint_trajectory.cpp
  odometry.cpp
  diagnostics.cpp
  motion_limits.cpp)
target_include_directories(control PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(control PUBLIC Eigen3::Eigen)
