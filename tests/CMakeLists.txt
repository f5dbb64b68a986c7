find_package(doctest REQUIRED)
include(doctest)
# The VLM client's tests (vlm_*) run a real cpp-httplib server; Debian ships it compiled.
if(NOT TARGET PkgConfig::elemental_httplib)
  pkg_check_modules(elemental_httplib REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)
endif()

# The `elemental` command built with the test build's task list (tests/tasks/all.hpp:
# tests/tasks/pendulum, added as README's "Add your own task" says).
if(TARGET elemental_cli)
  # The command's main unit is the same object as elemental_cli's; only the tasks' unit differs.
  find_package(CLI11 REQUIRED)
  elemental_cli_executable(elemental_test_tasks 1 "ELEMENTAL_TASK_LIST_HEADER=<tests/tasks/all.hpp>"
                           "ELEMENTAL_TASK_LIST=elemental::tasks_with_tests::all")
endif()

# The test programs' optimisation, after the build type's flags (the last -O wins). -O2 compiles
# the suite in less time than Release's -O3 and gives the same numbers (no -ffast-math, FMA
# contraction off: the level changes no floating-point result); the command, the examples and
# the benchmarks keep the build type's flags.
set(ELEMENTAL_TEST_OPTIMIZATION "-O2" CACHE STRING "Optimisation flag of the test programs (empty: the build type's)")

# One doctest main (compiled once), one test program per tests/<unit>_test.cpp: a new unit needs
# no CMake edit, and a unit can be built alone (`cmake --build build --target test_<unit>`).
add_library(elemental_test_main OBJECT main.cpp)
target_link_libraries(elemental_test_main PUBLIC doctest::doctest)
file(GLOB ELEMENTAL_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
foreach(src ${ELEMENTAL_TEST_SOURCES})
  get_filename_component(unit ${src} NAME_WE)
  string(REGEX REPLACE "_test$" "" unit ${unit})
  add_executable(test_${unit} ${src} $<TARGET_OBJECTS:elemental_test_main>)
  target_link_libraries(test_${unit} PRIVATE elemental::elemental elemental::physics elemental::render
                        elemental::vlm doctest::doctest)
  target_compile_definitions(test_${unit} PRIVATE
    ELEMENTAL_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    ELEMENTAL_TEST_BINARY_DIR="${CMAKE_CURRENT_BINARY_DIR}"
    ELEMENTAL_CLI_PATH="$<$<TARGET_EXISTS:elemental_cli>:$<TARGET_FILE:elemental_cli>>"
    ELEMENTAL_TEST_TASKS_CLI_PATH="$<$<TARGET_EXISTS:elemental_test_tasks>:$<TARGET_FILE:elemental_test_tasks>>")
  elemental_own_target(test_${unit})
  if(ELEMENTAL_TEST_OPTIMIZATION)
    target_compile_options(test_${unit} PRIVATE ${ELEMENTAL_TEST_OPTIMIZATION})
  endif()
  if(unit MATCHES "^vlm_")
    target_link_libraries(test_${unit} PRIVATE PkgConfig::elemental_httplib)
  endif()
  if(TARGET elemental_cli)
    add_dependencies(test_${unit} elemental_cli)
  endif()
  if(unit STREQUAL "custom_task_cli" AND TARGET elemental_test_tasks)
    add_dependencies(test_${unit} elemental_test_tasks)
  endif()
  doctest_discover_tests(test_${unit} TEST_PREFIX "${unit}: ")
endforeach()

# Every TEST_CASE runs under ctest: a ';' in its name would split it into tests that match nothing.
add_test(NAME lint.test_case_names COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/lint_test_names.sh ${CMAKE_CURRENT_SOURCE_DIR})

# Compile-must-fail cases (Eigen's failtest idea): each tests/fail/*.cpp must NOT compile.
file(GLOB ELEMENTAL_FAIL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fail/*.cpp)
foreach(src ${ELEMENTAL_FAIL_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(failtest_${name} EXCLUDE_FROM_ALL ${src})
  target_link_libraries(failtest_${name} PRIVATE elemental::elemental)
  add_test(NAME failtest.${name}
           COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR} --target failtest_${name})
  set_tests_properties(failtest.${name} PROPERTIES WILL_FAIL TRUE)
  # ... and fails for the right reason: the sentence the case names in its first line.
  file(STRINGS ${src} expect REGEX "^// expect: " LIMIT_COUNT 1)
  if(expect)
    string(REGEX REPLACE "^// expect: " "" expect "${expect}")
    add_test(NAME failtest.${name}.message
             COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR} --target failtest_${name})
    set_tests_properties(failtest.${name}.message PROPERTIES PASS_REGULAR_EXPRESSION "${expect}"
                         DEPENDS failtest.${name})
  endif()
endforeach()

# The installed package works for a consumer: install into a scratch prefix, then configure,
# build and run tests/consumer against it through find_package(elemental).
add_test(NAME install.find_package
         COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${CMAKE_SOURCE_DIR} -DBINARY_DIR=${CMAKE_BINARY_DIR}
                 -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer_check
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/check.cmake)

# The examples run as tests (CI builds and runs them).
if(TARGET custom_task)
  # A fresh run directory every time (an existing one would be resumed, not recomputed).
  set(custom_run ${CMAKE_CURRENT_BINARY_DIR}/custom_task_run)
  add_test(NAME example.custom_task
           COMMAND sh -c "rm -rf '${custom_run}' && XDG_CACHE_HOME='${CMAKE_CURRENT_BINARY_DIR}/jit_cache' '$<TARGET_FILE:custom_task>' --out '${custom_run}'")
endif()

if(TARGET elemental_cli AND TARGET fake_vlm_server)
  add_test(NAME e2e.openai_then_replay COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/e2e_openai_replay.sh ${CMAKE_BINARY_DIR})
endif()

# Includes point down the layers (README, "Layout"); and the check itself fails on a header that
# includes a component above its own (a scratch tree holding one such header).
add_test(NAME layering.includes_point_down
         COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${CMAKE_SOURCE_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/layering.cmake)
set(bad_tree ${CMAKE_CURRENT_BINARY_DIR}/layering_bad)
file(WRITE ${bad_tree}/include/elemental/util/reaches_up.hpp "#pragma once\n#include <elemental/loop/elemental_loop.hpp>\n")
add_test(NAME layering.check_catches_an_upward_include
         COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${bad_tree} -P ${CMAKE_CURRENT_SOURCE_DIR}/layering.cmake)
set_tests_properties(layering.check_catches_an_upward_include PROPERTIES
                     PASS_REGULAR_EXPRESSION "util/reaches_up.hpp \\(util, layer 0\\) includes <elemental/loop/elemental_loop.hpp>")
