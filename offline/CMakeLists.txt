# offline: testbed-sim, a scenario run in the plant simulator, its outputs written, and
# (--db) the run recorded in the experiment store the way the server records a live one.
# The one folder that sees both sim/ and db/.
add_library(sim_recorder sim_recorder.cpp)
testbed_layer(sim_recorder offline)
target_link_libraries(sim_recorder PUBLIC sim scenario db build_info)

add_executable(testbed-sim testbed_sim_main.cpp)
target_link_libraries(testbed-sim PRIVATE sim sim_recorder cli)
