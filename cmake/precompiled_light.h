// Precompiled header of the tests that use no networking (cmake/precompiled_headers.cmake):
// GoogleTest, the standard library, nlohmann-json and Eigen, parsed once per build rather
// than once per test file. Nothing may depend on it: every file still includes what it uses.
#pragma once

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>
