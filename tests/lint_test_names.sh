#!/bin/sh
# ctest's doctest discovery splits a TEST_CASE name at ';' (a CMake list separator): such a case
# is registered as two tests that match nothing and pass without running. Fail on any.
# Usage: lint_test_names.sh TESTS_DIR
bad=$(grep -n 'TEST_CASE("[^"]*;' "$1"/*.cpp)
if [ -n "$bad" ]; then
    echo "TEST_CASE names with ';' (ctest would run nothing for them):"
    echo "$bad"
    exit 1
fi
echo "no TEST_CASE name contains ';'"
