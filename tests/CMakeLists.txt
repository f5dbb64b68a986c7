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

# The test programs' optimisation, after the build type's flags and ELEMENTAL_OPTIMIZATION (the
# last -O wins). -O1 compiles the suite in less time than -O2 or Release's -O3 and gives the same
# numbers (no -ffast-math, FMA contraction off: the level changes no floating-point result); the
# heavy computing of the tests is in the command, at its own level, and in Bullet. The two test
# groups took 155 CPU-s at -O1 against 246 at -O2, the suite's run the same (README). Setting
# ELEMENTAL_OPTIMIZATION to another level leaves the tests at this one, so that demo_test's
# comparison of this program's and the command's files checks the levels agree.
set(ELEMENTAL_TEST_OPTIMIZATION "-O1" CACHE STRING "Optimisation flag of the test programs (empty: ELEMENTAL_OPTIMIZATION's)")

# One doctest main (compiled once), and the test units tests/<unit>_test.cpp: a new unit needs no
# CMake edit. Every TEST_CASE is a ctest test named "<unit>: <case>" whichever way it is built.
add_library(elemental_test_main OBJECT main.cpp)
target_link_libraries(elemental_test_main PUBLIC doctest::doctest)
file(GLOB ELEMENTAL_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)

# Grouped test programs (default): the units of a group are compiled as ONE translation unit, so
# the headers they share (Eigen, Bullet, nlohmann, the framework's inline code) are compiled once
# per group instead of once per unit. Most of a unit's compile time was those headers (demo's
# headers alone: 37 of its 53 CPU-s of parsing), which is what kept the suite's build near 25 min.
# OFF: one program per unit (`cmake --build build --target test_<unit>` builds one alone).
option(ELEMENTAL_TEST_UNITY "Compile the test units in groups, one translation unit per group" ON)
# Two groups (2026-12-25): the framework's inline code and Eigen's, Bullet's and nlohmann's
# templates are compiled once per group, and the suite's build is CPU-bound on 2 cores, so fewer
# groups build sooner: the 8 groups of 2026-12-17 compiled in 383 CPU-s at -O2, these two in 246
# (README, "Performance"). A unit's static initialisers run in
# every test of its program, so a process-wide setting made at start-up is shared, never made per
# unit (tests/temp_cache.hpp: the one private XDG_CACHE_HOME of a program). A unit in no group
# gets a program of its own.
set(ELEMENTAL_TEST_GROUPS
  "robots:ant,humanoid,anymal,cartpole,bullet_world,concepts,allegro_hand,shadow_hand,franka_cabinet,ballbalance,quadcopter,allegro_hand_picture,shadow_hand_picture,franka_cabinet_picture,render,demo,report,ablation,baselines,prompt,features_isolation,jobs"
  "framework:ppo,mlp,small_gemm,gae,loop,irl,table,features_compile,features_extract,features_probe,feedback,offline,vlm_cache,vlm_core,vlm_openai,vlm_cli_faults,vlm_note_cli,cli_run,custom_task_cli,human_feedback,locomotion_picture,readme_walk,report_methods,hand_tasks_cli,franka_cabinet_cli,new_tasks_cli")

# A test program with its sources and the units whose cases it holds.
function(elemental_test_program tgt units)
  add_executable(${tgt} ${ARGN} $<TARGET_OBJECTS:elemental_test_main>)
  target_link_libraries(${tgt} PRIVATE elemental::elemental elemental::physics elemental::render
                        elemental::vlm doctest::doctest)
  target_compile_definitions(${tgt} PRIVATE
    ELEMENTAL_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    ELEMENTAL_TEST_BINARY_DIR="${CMAKE_CURRENT_BINARY_DIR}"
    ELEMENTAL_CLI_PATH="$<$<TARGET_EXISTS:elemental_cli>:$<TARGET_FILE:elemental_cli>>"
    ELEMENTAL_TEST_TASKS_CLI_PATH="$<$<TARGET_EXISTS:elemental_test_tasks>:$<TARGET_FILE:elemental_test_tasks>>")
  elemental_own_target(${tgt})
  if(ELEMENTAL_TEST_OPTIMIZATION)
    target_compile_options(${tgt} PRIVATE ${ELEMENTAL_TEST_OPTIMIZATION})
  endif()
  if(units MATCHES "(^|;)vlm_")
    target_link_libraries(${tgt} PRIVATE PkgConfig::elemental_httplib)
  endif()
  if(TARGET elemental_cli)
    add_dependencies(${tgt} elemental_cli elemental_tasks)
  endif()
  if(units MATCHES "(^|;)custom_task_cli(;|$)" AND TARGET elemental_test_tasks)
    add_dependencies(${tgt} elemental_test_tasks)
  endif()
  # ctest learns the cases when it reads the test files (tests/doctest_units.cmake), each run as
  # `<program> --source-file=*/<unit>_test.cpp --test-case=<case>`.
  file(GENERATE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/${tgt}_units.cmake CONTENT
       "set(ELEMENTAL_UNITS_EXE \"$<TARGET_FILE:${tgt}>\")\nset(ELEMENTAL_UNITS \"${units}\")\nset(ELEMENTAL_UNITS_DIR \"${CMAKE_CURRENT_BINARY_DIR}\")\nset(ELEMENTAL_UNITS_CMAKE \"${CMAKE_COMMAND}\")\ninclude(\"${CMAKE_CURRENT_SOURCE_DIR}/doctest_units.cmake\")\n")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${CMAKE_CURRENT_BINARY_DIR}/${tgt}_units.cmake)
endfunction()

set(ungrouped ${ELEMENTAL_TEST_SOURCES})
set(grouped_units "")
if(ELEMENTAL_TEST_UNITY)
  foreach(group ${ELEMENTAL_TEST_GROUPS})
    string(REGEX MATCH "^[^:]+" name ${group})
    string(REGEX REPLACE "^[^:]+:" "" units ${group})
    string(REPLACE "," ";" units ${units})
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${name}_test.cpp)
      message(FATAL_ERROR "ELEMENTAL_TEST_GROUPS: group ${name} has the name of the unit tests/${name}_test.cpp (both would be test_${name})")
    endif()
    # The group's translation unit: every unit's #include lines first, outside any namespace (the
    # headers are guarded, so the unit's own #include lines below then add nothing); then each
    # unit's code in a namespace of its own, so that helpers of the same name do not collide.
    set(preamble "")
    set(bodies "")
    set(present "")
    foreach(unit ${units})
      set(src ${CMAKE_CURRENT_SOURCE_DIR}/${unit}_test.cpp)
      if(NOT EXISTS ${src})
        message(FATAL_ERROR "ELEMENTAL_TEST_GROUPS: group ${name} names unit ${unit}, but ${src} does not exist")
      endif()
      if(unit IN_LIST grouped_units)
        message(FATAL_ERROR "ELEMENTAL_TEST_GROUPS: unit ${unit} is in more than one group (its cases would be two tests of one name)")
      endif()
      list(APPEND grouped_units ${unit})
      list(REMOVE_ITEM ungrouped ${src})
      list(APPEND present ${unit})
      set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${src})
      file(STRINGS ${src} includes REGEX "^#include ")
      foreach(inc ${includes})
        string(REGEX REPLACE "^#include \"([^\"]+)\"" "#include \"${CMAKE_CURRENT_SOURCE_DIR}/\\1\"" inc "${inc}")
        string(APPEND preamble "${inc}\n")
      endforeach()
      string(APPEND bodies "namespace elemental_test_unit_${unit} {\n#include \"${src}\"\n} // namespace elemental_test_unit_${unit}\n")
    endforeach()
    set(unity ${CMAKE_CURRENT_BINARY_DIR}/test_group_${name}.cpp)
    file(CONFIGURE OUTPUT ${unity} CONTENT
         "// Generated by tests/CMakeLists.txt (ELEMENTAL_TEST_UNITY): the units ${present}.\n${preamble}\n${bodies}" @ONLY)
    elemental_test_program(test_${name} "${present}" ${unity})
  endforeach()
endif()
foreach(src ${ungrouped})
  get_filename_component(unit ${src} NAME_WE)
  string(REGEX REPLACE "_test$" "" unit ${unit})
  elemental_test_program(test_${unit} "${unit}" ${src})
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
