# protocol: the UDP wire format shared by testbed-server and testbed-robot, and its
# authentication (HMAC-SHA256, OpenSSL). No IO besides reading the key file.
find_package(OpenSSL REQUIRED)
add_library(protocol messages.cpp auth.cpp sealed_channel.cpp)
testbed_layer(protocol protocol)
target_link_libraries(protocol PUBLIC control)  # robot parameters on the wire (robot_params.h)
target_link_libraries(protocol PRIVATE OpenSSL::Crypto)
