# Every tests/<module>/*_test.cpp is one GoogleTest executable.
# Folder decides the label: the library folders and architecture/ are `unit`; integration/ is `integration`;
# browser/ is `browser`.
find_package(GTest REQUIRED)
include(GoogleTest)
add_subdirectory(tools)  # testbed-netem, before the tests that depend on it

# The folders whose tests use networking share the larger precompiled header.
set(TESTBED_NETWORK_TEST_FOLDERS server robot_client integration browser tools)

function(testbed_add_tests folder label libs)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*_test.cpp)
  foreach(src ${sources})
    get_filename_component(name ${src} NAME_WE)
    set(target ${folder}_${name})
    add_executable(${target} ${src})
    set_property(GLOBAL APPEND PROPERTY TESTBED_TESTS_${label} ${target})
    target_link_libraries(${target} PRIVATE ${libs} GTest::gtest GTest::gtest_main)
    testbed_test_flags(${target})
    if(folder IN_LIST TESTBED_NETWORK_TEST_FOLDERS)
      testbed_test_pch(${target} network)
    else()
      testbed_test_pch(${target} light)
    endif()
    set_target_properties(${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
    foreach(tool testbed-sim testbed-server testbed-robot testbed-db testbed-board-emu testbed-netem testbed-estop)
      if(TARGET ${tool})
        add_dependencies(${target} ${tool})
      endif()
    endforeach()
    if(label STREQUAL "unit")
      gtest_discover_tests(${target} PROPERTIES LABELS ${label} DISCOVERY_TIMEOUT 60)
    elseif(TESTBED_SANITIZE)
      # Under the sanitizers (./testbed test --sanitize, CI's sanitize phase) the suite is
      # run for the sanitizers' findings, and a test failing there on timing alone does not
      # fail CI (.ci/run): two at a time, as ctest -j gives.
      gtest_discover_tests(${target} PROPERTIES LABELS ${label} TIMEOUT 300 DISCOVERY_TIMEOUT 60)
    else()
      # Real processes with real-time loops: one at a time, so they do not share 2 cores.
      gtest_discover_tests(${target} PROPERTIES LABELS ${label} RUN_SERIAL TRUE TIMEOUT 300
                           DISCOVERY_TIMEOUT 60)
    endif()
  endforeach()
endfunction()

testbed_add_tests(control unit control)
testbed_add_tests(scenario unit scenario)
testbed_add_tests(sim unit sim)
testbed_add_tests(identify unit identify)
testbed_add_tests(tools unit netem_lib)
# The include checker and the tree against docs/architecture.md (no library: it reads files).
testbed_add_tests(architecture unit "")
testbed_add_tests(common unit cli)  # the front ends' argument parsing (common/cli.h)
if(TARGET protocol)
  testbed_add_tests(protocol unit protocol)
endif()
if(TARGET db)
  testbed_add_tests(db unit "db;scenario")
endif()
if(TARGET testbed-sim)
  testbed_add_tests(offline unit "sim;db")
endif()
if(TARGET server_lib)
  testbed_add_tests(server unit server_lib)
endif()
if(TARGET robot_lib)
  testbed_add_tests(robot_client unit robot_lib)
endif()
if(TARGET testbed-server AND TARGET testbed-robot)
  find_package(Boost 1.74 REQUIRED COMPONENTS system)
  # The harness's compiled part (its HTTP client), with the tests' flags.
  add_library(integration_harness STATIC integration/harness.cpp)
  testbed_test_flags(integration_harness)
  testbed_test_pch(integration_harness network)
  testbed_add_tests(integration integration
                    "integration_harness;db;protocol;Boost::boost;Boost::system;nlohmann_json::nlohmann_json")
  # The dashboard in headless Chromium (playwright-core from web/node_modules).
  testbed_add_tests(browser browser "integration_harness;db;Boost::boost;Boost::system;nlohmann_json::nlohmann_json")
endif()

# `./testbed test --integration` builds only these (and the programs they start).
get_property(integration_targets GLOBAL PROPERTY TESTBED_TESTS_integration)
if(integration_targets)
  add_custom_target(integration-tests DEPENDS ${integration_targets})
endif()
