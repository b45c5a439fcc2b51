# scenario: the scenario types, their JSON reading and validation, and the JSON of robot
# parameters, gains, followers and odometry. On control/ and nlohmann-json; no files but
# the ones it is asked to read, no clocks, no sockets.
add_library(scenario scenario.cpp reader.cpp config_json.cpp)
testbed_layer(scenario scenario)
target_link_libraries(scenario PUBLIC control common nlohmann_json::nlohmann_json)
