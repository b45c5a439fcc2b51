# Benchmarks (Google Benchmark). Not part of ctest; see docs/performance.md.
add_executable(bench-control control_bench.cpp)
target_link_libraries(bench-control PRIVATE control sim benchmark::benchmark)
target_compile_definitions(bench-control PRIVATE TESTBED_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
