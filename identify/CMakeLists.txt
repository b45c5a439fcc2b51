# identify: the numerics of parameter identification (m, η, J, γ from logged samples).
# Pure computation on control/ and Eigen; db/ reads the samples from the store.
add_library(identify identify.cpp)
testbed_layer(identify identify)
target_link_libraries(identify PUBLIC control)
