# Build time (docs/reliability.md, "CI time"). A fresh build spends most of its time parsing
# the same headers again: GoogleTest in each of ~90 test files, Asio and Beast in the
# server's and the network tests' files. Two precompiled headers are built once and reused:
#   precompiled_light.h    every test that uses no networking
#   precompiled_network.h  (with the light one) the server, robot-client and integration
#                          tests; the server library has its own (its flags differ)
# A target reusing a precompiled header must be compiled with the same flags and
# definitions as the one that made it: testbed_test_flags() gives every test the same.
# -Winvalid-pch makes a header that could not be used an error under -Werror, rather than a
# silent slow build. Off with -DTESTBED_PCH=OFF (and for the fuzz build, whose targets are
# few and whose compiler is clang).
option(TESTBED_PCH "Precompiled headers for the tests and the server library" ON)
if(TESTBED_FUZZ)
  set(TESTBED_PCH OFF)
endif()

set(TESTBED_PCH_LIGHT ${PROJECT_SOURCE_DIR}/cmake/precompiled_light.h)
set(TESTBED_PCH_NETWORK ${PROJECT_SOURCE_DIR}/cmake/precompiled_network.h)

# What every test target is compiled with, so that they can share a precompiled header.
# The tests' own code is compiled without optimisation in the release build: what they test
# (the libraries and programs) keeps the build type's -O3, and -O0 compiles the
# GoogleTest-heavy test files about twice as fast (docs/reliability.md, "CI time"). (-O1
# would be slower to compile and trips GCC 12's false -Warray-bounds on std::string.)
function(testbed_test_flags target)
  find_package(Boost 1.74 REQUIRED COMPONENTS system)
  target_link_libraries(${target} PRIVATE GTest::gtest Boost::boost Boost::system nlohmann_json::nlohmann_json
                        Eigen3::Eigen)
  target_include_directories(${target} PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(${target} PRIVATE
    TESTBED_SOURCE_DIR="${PROJECT_SOURCE_DIR}" TESTBED_BINARY_DIR="${CMAKE_BINARY_DIR}")
  target_compile_options(${target} PRIVATE $<$<CONFIG:Release>:-O0> -Winvalid-pch)
endfunction()

# The two donors of the tests' precompiled headers: empty object libraries with the tests'
# flags. testbed_test_pch(target light|network) makes a test reuse one.
if(TESTBED_PCH AND TESTBED_BUILD_TESTS)
  find_package(GTest REQUIRED)
  file(WRITE ${CMAKE_BINARY_DIR}/pch_donor.cpp "// the precompiled headers' donor (cmake/precompiled_headers.cmake)\n")
  foreach(kind light network)
    add_library(testbed_pch_${kind} OBJECT ${CMAKE_BINARY_DIR}/pch_donor.cpp)
    testbed_test_flags(testbed_pch_${kind})
  endforeach()
  target_precompile_headers(testbed_pch_light PRIVATE ${TESTBED_PCH_LIGHT})
  target_precompile_headers(testbed_pch_network PRIVATE ${TESTBED_PCH_LIGHT} ${TESTBED_PCH_NETWORK})
endif()

function(testbed_test_pch target kind)
  if(TESTBED_PCH)
    target_precompile_headers(${target} REUSE_FROM testbed_pch_${kind})
  endif()
endfunction()

# The libraries whose files nearly all include Asio or Beast.
function(testbed_library_pch)
  if(NOT TESTBED_PCH)
    return()
  endif()
  foreach(target ${ARGN})
    if(TARGET ${target})
      target_precompile_headers(${target} PRIVATE ${TESTBED_PCH_NETWORK})
      target_compile_options(${target} PRIVATE -Winvalid-pch)
    endif()
  endforeach()
endfunction()
