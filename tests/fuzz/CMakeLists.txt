# libFuzzer targets (preset fuzz: clang++, ASan + UBSan, TESTBED_FUZZ=ON; run them with
# `./testbed fuzz SECONDS`). Every library is compiled with -fsanitize=fuzzer-no-link (top
# CMakeLists.txt); the targets link libFuzzer's main. Their crashes become regression
# files in tests/fuzz/regressions/, run under the normal build by
# tests/protocol/fuzz_regression_test.cpp and tests/scenario/fuzz_regression_test.cpp.
function(testbed_add_fuzzer name lib)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${lib})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
endfunction()

testbed_add_fuzzer(fuzz_protocol_decoder protocol)
# The scenario library, not sim/ (clang 14 lacks some C++20 sim/ uses).
testbed_add_fuzzer(fuzz_scenario_parser scenario)

# Writes the protocol seed corpus (not run by ./testbed fuzz: its output is committed).
add_executable(make_protocol_corpus make_protocol_corpus.cpp)
target_link_libraries(make_protocol_corpus PRIVATE protocol)
set_target_properties(make_protocol_corpus PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
