# sim: scenarios, the offline simulator and its outputs. Depends on control/.
add_library(sim
  scenario.cpp
  simulator.cpp
  simulated_robot.cpp
  outputs.cpp
  svg_plot.cpp
  plot_series.cpp
  output_estimate.cpp)
target_include_directories(sim PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sim PUBLIC control nlohmann_json::nlohmann_json)

# Recording offline runs in the store (testbed-sim --db) sits beside the simulator, not in it.
add_library(sim_recorder sim_recorder.cpp)
target_link_libraries(sim_recorder PUBLIC sim db build_info)

add_executable(testbed-sim testbed_sim_main.cpp)
target_link_libraries(testbed-sim PRIVATE sim sim_recorder cli)
