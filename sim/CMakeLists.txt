# sim: the plant simulator (the offline simulator, the simulated robot) and its outputs.
# On scenario/ and control/; never db/ (offline/ records runs in the store).
add_library(sim
  simulator.cpp
  simulated_robot.cpp
  outputs.cpp
  svg_plot.cpp
  plot_series.cpp
  output_estimate.cpp)
testbed_layer(sim sim)
target_link_libraries(sim PUBLIC scenario control common nlohmann_json::nlohmann_json)

