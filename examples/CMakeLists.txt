find_package(CLI11 REQUIRED)
# The `elemental` command in several translation units, so that `cmake --build -j N` uses N
# cores for it: elemental.cpp (option parsing, tables, reports, jobs: no task's code) and
# ELEMENTAL_CLI_TASK_UNITS builds of cli_tasks.cpp, each with every k-th task of the task list
# (cli/task_entry.hpp).
set(ELEMENTAL_CLI_TASK_UNITS 1 CACHE STRING "Translation units the elemental command's tasks are compiled in")
if(NOT ELEMENTAL_CLI_TASK_UNITS MATCHES "^[1-9][0-9]*$")
  message(FATAL_ERROR "ELEMENTAL_CLI_TASK_UNITS must be a positive integer, not \"${ELEMENTAL_CLI_TASK_UNITS}\"")
endif()
# (a cache entry, so that the function below finds it from other directories: tests/)
set(ELEMENTAL_CLI_LIBS elemental::elemental elemental::physics elemental::render elemental::vlm CLI11::CLI11
    CACHE INTERNAL "Libraries of the elemental command's units")
add_library(elemental_cli_main OBJECT elemental.cpp)
target_link_libraries(elemental_cli_main PRIVATE ${ELEMENTAL_CLI_LIBS})
elemental_own_target(elemental_cli_main)

# elemental_cli_executable(TARGET UNITS [DEFINITIONS...]): the command's main unit plus UNITS
# units of the tasks, compiled with DEFINITIONS (a build with a task list of its own names it
# there: tests/CMakeLists.txt).
function(elemental_cli_executable tgt units)
  add_executable(${tgt} $<TARGET_OBJECTS:elemental_cli_main>)
  set_target_properties(${tgt} PROPERTIES LINKER_LANGUAGE CXX)
  target_link_libraries(${tgt} PRIVATE ${ELEMENTAL_CLI_LIBS})
  math(EXPR last "${units} - 1")
  foreach(u RANGE ${last})
    add_library(${tgt}_tasks${u} OBJECT ${CMAKE_SOURCE_DIR}/examples/cli_tasks.cpp)
    target_compile_definitions(${tgt}_tasks${u} PRIVATE ELEMENTAL_CLI_UNIT=${u} ELEMENTAL_CLI_UNITS=${units} ${ARGN})
    target_include_directories(${tgt}_tasks${u} PRIVATE ${CMAKE_SOURCE_DIR}/examples)
    target_link_libraries(${tgt}_tasks${u} PRIVATE ${ELEMENTAL_CLI_LIBS})
    elemental_own_target(${tgt}_tasks${u})
    target_sources(${tgt} PRIVATE $<TARGET_OBJECTS:${tgt}_tasks${u}>)
  endforeach()
  elemental_own_target(${tgt})
endfunction()

elemental_cli_executable(elemental_cli ${ELEMENTAL_CLI_TASK_UNITS})
set_target_properties(elemental_cli PROPERTIES OUTPUT_NAME elemental RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

# A small OpenAI-compatible server with generated feature-function replies (not a model), for
# trying `--vlm openai` end to end: OPENAI_BASE_URL=http://127.0.0.1:PORT/v1.
if(NOT TARGET PkgConfig::elemental_httplib)
  pkg_check_modules(elemental_httplib REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)
endif()
add_executable(fake_vlm_server fake_vlm_server.cpp)
set_target_properties(fake_vlm_server PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
target_link_libraries(fake_vlm_server PRIVATE elemental::elemental PkgConfig::elemental_httplib CLI11::CLI11)
elemental_own_target(fake_vlm_server)

# The "add your own task" example: a user-defined Bullet task run through ElementalLoop.
add_executable(custom_task custom_task.cpp)
set_target_properties(custom_task PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
target_link_libraries(custom_task PRIVATE elemental::elemental elemental::physics elemental::render elemental::vlm
                      CLI11::CLI11)
elemental_own_target(custom_task)
