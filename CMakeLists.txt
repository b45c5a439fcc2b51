cmake_minimum_required(VERSION 3.25)
project(formation_testbed VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

option(TESTBED_WERROR "Treat warnings as errors" OFF)
option(TESTBED_BUILD_TESTS "Build the GoogleTest suites" ON)
option(TESTBED_BUILD_BENCH "Build the benchmarks in bench/" ON)
set(TESTBED_SANITIZE "" CACHE STRING "Sanitizers to build with, e.g. address;undefined")
# Development: TESTBED_CCACHE=1 in the environment compiles through ccache when it is there
# (CI measures a fresh build and does not set it).
if(DEFINED ENV{TESTBED_CCACHE} AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  find_program(TESTBED_CCACHE_PROGRAM ccache)
  if(TESTBED_CCACHE_PROGRAM)
    # Precompiled headers (cmake/precompiled_headers.cmake) are cached only with this sloppiness.
    set(CMAKE_CXX_COMPILER_LAUNCHER ${CMAKE_COMMAND} -E env
        CCACHE_SLOPPINESS=pch_defines,time_macros,include_file_mtime,include_file_ctime
        ${TESTBED_CCACHE_PROGRAM})
  endif()
endif()
option(TESTBED_FUZZ "Build the libFuzzer targets of tests/fuzz (clang only; preset fuzz)" OFF)

add_compile_options(-Wall -Wextra)
if(TESTBED_WERROR)
  add_compile_options(-Werror)
endif()
if(TESTBED_SANITIZE)
  list(JOIN TESTBED_SANITIZE "," _san)
  add_compile_options(-fsanitize=${_san} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${_san})
endif()
if(TESTBED_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "TESTBED_FUZZ needs clang++ (libFuzzer): use the preset fuzz")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)  # coverage for the fuzzers in every library
endif()

# Recorded with every experiment: the version and the commit the build came from.
execute_process(COMMAND git rev-parse --short=12 HEAD WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                OUTPUT_VARIABLE TESTBED_GIT_COMMIT OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT TESTBED_GIT_COMMIT)
  set(TESTBED_GIT_COMMIT "unknown")
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.10 REQUIRED)

# A library's folder is reachable as "<folder>/x.h" through the library only: the folder's
# layer directory holds one link to it, and the library exports that directory. A target
# then sees the folders of the libraries it links (directly or through them) and no others,
# so control/ including "sim/..." does not compile. External headers in /usr/include
# (Asio, SQLite, nlohmann) are reachable by every folder: tests/architecture checks those
# against docs/architecture.md.
function(testbed_layer target folder)
  set(dir ${CMAKE_BINARY_DIR}/layers/${folder})
  file(MAKE_DIRECTORY ${dir})
  file(CREATE_LINK ${PROJECT_SOURCE_DIR}/${folder} ${dir}/${folder} SYMBOLIC)
  target_include_directories(${target} PUBLIC ${dir})
endfunction()

# Modules, lowest first (docs/architecture.md). control/ links Eigen and common/ only: it
# may not see IO, JSON or clocks.
add_subdirectory(common)
add_subdirectory(control)
add_subdirectory(identify)
add_subdirectory(scenario)
add_subdirectory(sim)
foreach(module protocol db server robot_client offline)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()

include(cmake/precompiled_headers.cmake)
testbed_library_pch(server_lib)

if(TESTBED_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(TESTBED_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
if(TESTBED_BUILD_BENCH)
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    add_subdirectory(bench)
  else()
    message(STATUS "Google Benchmark not found: bench/ is not built")
  endif()
endif()
