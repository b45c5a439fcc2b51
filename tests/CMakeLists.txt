# Every tests/<module>/*_test.cpp is one GoogleTest executable.
# Folder decides the label: control/ and sim/ are `unit`; integration/ is `integration`;
# browser/ is `browser`.
find_package(GTest REQUIRED)
include(GoogleTest)
add_subdirectory(tools)  # testbed-netem, before the tests that depend on it

function(testbed_add_tests folder label libs)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*_test.cpp)
  foreach(src ${sources})
    get_filename_component(name ${src} NAME_WE)
    set(target ${folder}_${name})
    add_executable(${target} ${src})
    set_property(GLOBAL APPEND PROPERTY TESTBED_TESTS_${label} ${target})
    target_link_libraries(${target} PRIVATE ${libs} GTest::gtest GTest::gtest_main)
    target_include_directories(${target} PRIVATE ${PROJECT_SOURCE_DIR})
    target_compile_definitions(${target} PRIVATE
      TESTBED_SOURCE_DIR="${PROJECT_SOURCE_DIR}" TESTBED_BINARY_DIR="${CMAKE_BINARY_DIR}")
    set_target_properties(${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
    foreach(tool testbed-sim testbed-server testbed-robot testbed-db testbed-board-emu testbed-netem testbed-estop)
      if(TARGET ${tool})
        add_dependencies(${target} ${tool})
      endif()
    endforeach()
    if(label STREQUAL "unit")
      gtest_discover_tests(${target} PROPERTIES LABELS ${label} DISCOVERY_TIMEOUT 60)
    else()
      # Real processes with real-time loops: one at a time, so they do not share 2 cores.
      gtest_discover_tests(${target} PROPERTIES LABELS ${label} RUN_SERIAL TRUE TIMEOUT 300
                           DISCOVERY_TIMEOUT 60)
    endif()
  endforeach()
endfunction()

testbed_add_tests(control unit control)
testbed_add_tests(sim unit sim)
testbed_add_tests(tools unit netem_lib)
testbed_add_tests(common unit cli)  # the front ends' argument parsing (common/cli.h)
if(TARGET protocol)
  testbed_add_tests(protocol unit protocol)
endif()
if(TARGET db)
  testbed_add_tests(db unit db)
endif()
if(TARGET server_lib)
  testbed_add_tests(server unit server_lib)
endif()
if(TARGET robot_lib)
  testbed_add_tests(robot_client unit robot_lib)
endif()
if(TARGET testbed-server AND TARGET testbed-robot)
  find_package(Boost 1.74 REQUIRED COMPONENTS system)
  testbed_add_tests(integration integration "db;protocol;Boost::boost;Boost::system;nlohmann_json::nlohmann_json")
  # The dashboard in headless Chromium (playwright-core from web/node_modules).
  testbed_add_tests(browser browser "db;Boost::boost;Boost::system;nlohmann_json::nlohmann_json")
endif()

# `./testbed test --integration` builds only these (and the programs they start).
get_property(integration_targets GLOBAL PROPERTY TESTBED_TESTS_integration)
if(integration_targets)
  add_custom_target(integration-tests DEPENDS ${integration_targets})
endif()
