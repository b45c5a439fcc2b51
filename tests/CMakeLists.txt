# Every tests/<module>/*_test.cpp is one GoogleTest executable.
# Folder decides the label: control/ and sim/ are `unit`; integration/ is `integration`.
find_package(GTest REQUIRED)
include(GoogleTest)

function(testbed_add_tests folder label libs)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*_test.cpp)
  foreach(src ${sources})
    get_filename_component(name ${src} NAME_WE)
    set(target ${folder}_${name})
    add_executable(${target} ${src})
    target_link_libraries(${target} PRIVATE ${libs} GTest::gtest GTest::gtest_main)
    target_compile_definitions(${target} PRIVATE
      TESTBED_SOURCE_DIR="${PROJECT_SOURCE_DIR}" TESTBED_BINARY_DIR="${CMAKE_BINARY_DIR}")
    set_target_properties(${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
    if(TARGET testbed-sim)
      add_dependencies(${target} testbed-sim)
    endif()
    gtest_discover_tests(${target} PROPERTIES LABELS ${label} DISCOVERY_TIMEOUT 60)
  endforeach()
endfunction()

testbed_add_tests(control unit control)
testbed_add_tests(sim unit sim)
