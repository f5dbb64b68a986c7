// One share of the `elemental` command's tasks (cli/task_entry.hpp): CMake builds this file
// ELEMENTAL_CLI_TASK_UNITS times, with ELEMENTAL_CLI_UNIT = 0, 1, ... and ELEMENTAL_CLI_UNITS
// set, and links every share into the command, which finds them in its registry.
#include "cli/task_entry.hpp"

#if !defined(ELEMENTAL_CLI_UNIT) || !defined(ELEMENTAL_CLI_UNITS)
#error "cli_tasks.cpp is built with ELEMENTAL_CLI_UNIT and ELEMENTAL_CLI_UNITS (examples/CMakeLists.txt)"
#endif

namespace {
[[maybe_unused]] const bool registered = elemental::cli::register_task_share<ELEMENTAL_CLI_UNIT, ELEMENTAL_CLI_UNITS>();
}
