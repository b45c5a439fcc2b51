# server: the command server library and testbed-server.
find_package(Boost 1.74 REQUIRED COMPONENTS system)
find_package(Threads REQUIRED)

add_library(server_lib
  http_server.cpp
  http_admission.cpp
  http_session.cpp
  udp_endpoint.cpp
  bind_error.cpp
  robot_registry.cpp
  endpoint_probe.cpp
  experiment.cpp
  reliable_sender.cpp
  experiment_controller.cpp
  controller_commands.cpp
  controller_records.cpp
  controller_leader_loss.cpp
  controller_estop.cpp
  controller_views.cpp
  leader_policy.cpp
  divergence.cpp
  hub.cpp
  api.cpp
  store_api.cpp
  store_policy.cpp
  telemetry.cpp
  websocket_session.cpp
  scenario_api.cpp
  static_files.cpp
  auth_token.cpp
  access_policy.cpp)
testbed_layer(server_lib server)
target_link_libraries(server_lib PUBLIC scenario protocol db common build_info Boost::boost Boost::system Threads::Threads
  nlohmann_json::nlohmann_json)

add_executable(testbed-server main.cpp)
target_link_libraries(testbed-server PRIVATE server_lib cli)
# Where the dashboard and the scenario files are when --web / --scenarios are not given.
target_compile_definitions(testbed-server PRIVATE
  TESTBED_WEB_DIR="${PROJECT_SOURCE_DIR}/web"
  TESTBED_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/scenarios")

# E-STOP without HTTP, over UDP to the server or straight to daemons (docs/protocol.md).
add_executable(testbed-estop estop_main.cpp)
target_link_libraries(testbed-estop PRIVATE protocol cli Boost::boost Boost::system)
