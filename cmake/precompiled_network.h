// Precompiled header of the networking code and its tests (cmake/precompiled_headers.cmake):
// Asio and Beast, the slowest headers of the build to parse, with what
// precompiled_light.h holds. Nothing may depend on it: every file still includes what it uses.
#pragma once

// Boost 1.74's asio/awaitable.hpp uses std::exchange without including <utility>.
#include <utility>

// Only the Asio headers the project's files include, never <boost/asio.hpp>: a header in
// the precompiled one is seen by every file that uses it, and some change what a file
// means (asio/packaged_task.hpp makes asio::post of a std::packaged_task return its
// future, which a file that does not include it retrieves itself).
#include <boost/asio/connect.hpp>
#include <boost/asio/dispatch.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/ip/udp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/read.hpp>
#include <boost/asio/signal_set.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/thread_pool.hpp>
#include <boost/asio/write.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>
