# db: the SQLite experiment store, its writer thread, and testbed-db.
find_package(SQLite3 REQUIRED)
find_package(Threads REQUIRED)

if(NOT EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/store.cpp)
  return()  # being written
endif()
add_library(db
  sqlite_util.cpp
  schema.cpp
  store.cpp
  store_statements.cpp
  writer.cpp
  export.cpp
  stats.cpp
  identify.cpp
  terminal_text.cpp)
testbed_layer(db db)
target_link_libraries(db PUBLIC identify SQLite::SQLite3 Threads::Threads nlohmann_json::nlohmann_json)

add_executable(testbed-db testbed_db_main.cpp)
# scenario: `identify --out` checks the robot file it writes with scenario::load_robot_file.
target_link_libraries(testbed-db PRIVATE db scenario cli)
