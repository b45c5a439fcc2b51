# Benchmarks (Google Benchmark). Not part of ctest; see docs/performance.md.
add_executable(bench-control control_bench.cpp)
target_link_libraries(bench-control PRIVATE control scenario sim benchmark::benchmark)
target_compile_definitions(bench-control PRIVATE TESTBED_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# Reference-to-state round trip (issue 3): plain programs, run by bench/roundtrip.sh.
find_package(Threads REQUIRED)
add_executable(bench-udp-pingpong udp_pingpong.cpp)
target_link_libraries(bench-udp-pingpong PRIVATE cli Threads::Threads)
add_executable(bench-roundtrip-summary roundtrip_summary.cpp)
target_link_libraries(bench-roundtrip-summary PRIVATE cli nlohmann_json::nlohmann_json)

# Experiment store (issue 4): ingest through db::Writer against a bare insert loop, CSV export.
if(TARGET db)
  add_executable(bench-store store_bench.cpp)
  target_link_libraries(bench-store PRIVATE cli db)
endif()

# WebSocket fan-out (issue 5): Beast clients of GET /ws, run by bench/fanout.sh.
if(TARGET server_lib)
  find_package(Boost 1.74 REQUIRED COMPONENTS system)
  add_executable(bench-ws-fanout ws_fanout.cpp)
  target_link_libraries(bench-ws-fanout PRIVATE cli Boost::boost Boost::system Threads::Threads)
endif()
