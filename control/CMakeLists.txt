# control: the pure control library. Eigen and common/ only: no IO, JSON, files or clocks.
add_library(control
  robot_params.cpp
  plant.cpp
  ly_comp.cpp
  controller.cpp
  trajectory.cpp
  waypoint_trajectory.cpp
  odometry.cpp
  diagnostics.cpp
  motion_limits.cpp)
testbed_layer(control control)
target_link_libraries(control PUBLIC common Eigen3::Eigen)
