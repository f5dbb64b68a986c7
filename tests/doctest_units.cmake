# Read by ctest (tests/CMakeLists.txt lists one file per test program in TEST_INCLUDE_FILES): adds
# one test "<unit>: <case>" per TEST_CASE of each unit the program holds, run as
# `<program> --source-file=*/<unit>_test.cpp --test-case=<case>` so that cases of the same name in
# two units of one program stay apart. In: ELEMENTAL_UNITS_EXE, ELEMENTAL_UNITS, ELEMENTAL_UNITS_DIR,
# ELEMENTAL_UNITS_CMAKE (cmake, whose `-E false` stands in for a unit that lists no case).
if(NOT EXISTS "${ELEMENTAL_UNITS_EXE}")
  # Not built: one test that fails and says so (ctest: "Could not find executable").
  foreach(unit ${ELEMENTAL_UNITS})
    add_test("${unit}: NOT_BUILT" "${ELEMENTAL_UNITS_EXE}")
  endforeach()
  return()
endif()
foreach(unit ${ELEMENTAL_UNITS})
  set(file_filter "--source-file=*/${unit}_test.cpp")
  execute_process(COMMAND "${ELEMENTAL_UNITS_EXE}" ${file_filter} --list-test-cases
                  OUTPUT_VARIABLE listing RESULT_VARIABLE rc WORKING_DIRECTORY "${ELEMENTAL_UNITS_DIR}")
  if(NOT rc EQUAL 0)
    add_test("${unit}: LISTING_FAILED" "${ELEMENTAL_UNITS_CMAKE}" -E false)
    continue()
  endif()
  string(REPLACE ";" "\\;" listing "${listing}")
  string(REPLACE "\n" ";" listing "${listing}")
  set(found 0)
  foreach(case ${listing})
    if(case STREQUAL "" OR case MATCHES "^=+$" OR case MATCHES "^\\[doctest\\] ")
      continue()
    endif()
    # doctest's filters split at commas; a comma in a case's name is escaped.
    string(REPLACE "," "\\," filter "${case}")
    add_test("${unit}: ${case}" "${ELEMENTAL_UNITS_EXE}" ${file_filter} "--test-case=${filter}")
    set_tests_properties("${unit}: ${case}" PROPERTIES WORKING_DIRECTORY "${ELEMENTAL_UNITS_DIR}")
    math(EXPR found "${found} + 1")
  endforeach()
  if(found EQUAL 0)
    add_test("${unit}: NO_TEST_CASES" "${ELEMENTAL_UNITS_CMAKE}" -E false)
  endif()
endforeach()
