find_package(CLI11 REQUIRED)
# The `elemental` command in several translation units, so that `cmake --build -j N` uses N
# cores for it: elemental.cpp (option parsing, tables, reports, jobs: no task's code) and
# builds of cli_tasks.cpp, each with a share of the task list (cli/task_entry.hpp).
set(ELEMENTAL_CLI_TASK_UNITS 1 CACHE STRING "Translation units the task module's tasks are compiled in")
if(NOT ELEMENTAL_CLI_TASK_UNITS MATCHES "^[1-9][0-9]*$")
  message(FATAL_ERROR "ELEMENTAL_CLI_TASK_UNITS must be a positive integer, not \"${ELEMENTAL_CLI_TASK_UNITS}\"")
endif()
# (a cache entry, so that the function below finds it from other directories: tests/)
set(ELEMENTAL_CLI_LIBS elemental::elemental elemental::physics elemental::render elemental::vlm CLI11::CLI11
    CACHE INTERNAL "Libraries of the elemental command's units")
add_library(elemental_cli_main OBJECT elemental.cpp)
target_link_libraries(elemental_cli_main PRIVATE ${ELEMENTAL_CLI_LIBS})
elemental_own_target(elemental_cli_main)

# elemental_cli_task_units(TARGET PREFIX UNITS [DEFINITIONS...]): UNITS object libraries
# PREFIX0, PREFIX1, ... of cli_tasks.cpp (each with every UNITS-th task), compiled with
# DEFINITIONS and added to TARGET.
function(elemental_cli_task_units tgt prefix units)
  math(EXPR last "${units} - 1")
  get_target_property(tgt_type ${tgt} TYPE)
  foreach(u RANGE ${last})
    add_library(${prefix}${u} OBJECT ${CMAKE_SOURCE_DIR}/examples/cli_tasks.cpp)
    target_compile_definitions(${prefix}${u} PRIVATE ELEMENTAL_CLI_UNIT=${u} ELEMENTAL_CLI_UNITS=${units} ${ARGN})
    target_include_directories(${prefix}${u} PRIVATE ${CMAKE_SOURCE_DIR}/examples)
    target_link_libraries(${prefix}${u} PRIVATE ${ELEMENTAL_CLI_LIBS})
    # Objects of a shared library or module are position-independent.
    if(tgt_type MATCHES "^(SHARED|MODULE)_LIBRARY$")
      set_target_properties(${prefix}${u} PROPERTIES POSITION_INDEPENDENT_CODE ON)
    endif()
    elemental_own_target(${prefix}${u})
    target_sources(${tgt} PRIVATE $<TARGET_OBJECTS:${prefix}${u}>)
  endforeach()
endfunction()

# elemental_cli_executable(TARGET UNITS [DEFINITIONS...]): the command's main unit plus UNITS
# units of all its tasks, compiled with DEFINITIONS (a build with a task list of its own names
# it there: tests/CMakeLists.txt).
function(elemental_cli_executable tgt units)
  add_executable(${tgt} $<TARGET_OBJECTS:elemental_cli_main>)
  set_target_properties(${tgt} PROPERTIES LINKER_LANGUAGE CXX)
  target_link_libraries(${tgt} PRIVATE ${ELEMENTAL_CLI_LIBS})
  elemental_cli_task_units(${tgt} ${tgt}_tasks ${units} ${ARGN})
  elemental_own_target(${tgt})
endfunction()

# The `elemental` command: its main unit and the main job's task (Cartpole, ELEMENTAL_CLI_PART 1),
# two units that build side by side, so the README's first command (`--target elemental_cli`)
# waits for Cartpole's code only. The other tasks are the module elemental_tasks.so beside it
# (ELEMENTAL_CLI_PART 2, ELEMENTAL_CLI_TASK_UNITS units), which the command loads when it starts
# (cli/task_module.hpp) and the full build builds. The command exports its symbols, so that the
# module's code shares the command's registry and every other process-wide object.
elemental_cli_executable(elemental_cli 1 ELEMENTAL_CLI_PART=1)
set_target_properties(elemental_cli PROPERTIES OUTPUT_NAME elemental RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}
                      ENABLE_EXPORTS ON)
target_link_libraries(elemental_cli PRIVATE ${CMAKE_DL_LIBS})
add_library(elemental_tasks MODULE)
set_target_properties(elemental_tasks PROPERTIES PREFIX "" LINKER_LANGUAGE CXX LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
target_link_libraries(elemental_tasks PRIVATE ${ELEMENTAL_CLI_LIBS})
elemental_cli_task_units(elemental_tasks elemental_tasks_unit ${ELEMENTAL_CLI_TASK_UNITS} ELEMENTAL_CLI_PART=2)
elemental_own_target(elemental_tasks)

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
