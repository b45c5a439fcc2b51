# protocol: the UDP wire format shared by testbed-server and testbed-robot. No IO.
add_library(protocol messages.cpp)
target_include_directories(protocol PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(protocol PUBLIC control)  # robot parameters on the wire (robot_params.h)
