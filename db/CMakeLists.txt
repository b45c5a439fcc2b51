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
target_include_directories(db PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(db PUBLIC SQLite::SQLite3 Threads::Threads nlohmann_json::nlohmann_json
                      PRIVATE Eigen3::Eigen)

add_executable(testbed-db testbed_db_main.cpp)
# sim: `identify --out` checks the robot file it writes with sim::load_robot_file.
target_link_libraries(testbed-db PRIVATE db sim cli)
