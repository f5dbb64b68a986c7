// One share of the `elemental` command's tasks (cli/task_entry.hpp): CMake builds this file
// ELEMENTAL_CLI_TASK_UNITS times, with ELEMENTAL_CLI_UNIT = 0, 1, ... and ELEMENTAL_CLI_UNITS
// set, and links every share into the command, which finds them in its registry. With
// ELEMENTAL_CLI_PART 1 it is the unit of the built-in tasks (the main job's), with 2 a share of
// the task module's (cli/task_entry.hpp, cli/task_module.hpp).
#include "cli/task_entry.hpp"

#if !defined(ELEMENTAL_CLI_UNIT) || !defined(ELEMENTAL_CLI_UNITS)
#error "cli_tasks.cpp is built with ELEMENTAL_CLI_UNIT and ELEMENTAL_CLI_UNITS (examples/CMakeLists.txt)"
#endif

#ifndef ELEMENTAL_CLI_PART
#define ELEMENTAL_CLI_PART 0
#endif

namespace {
constexpr auto part = static_cast<elemental::cli::task_part>(ELEMENTAL_CLI_PART);
[[maybe_unused]] const bool registered = [] {
    // The unit of the built-in tasks tells the command to load the others' module (task_module.hpp).
    if constexpr (part == elemental::cli::task_part::builtin) elemental::cli::cli_task_module_name() = "elemental_tasks.so";
    return elemental::cli::register_task_share<ELEMENTAL_CLI_UNIT, ELEMENTAL_CLI_UNITS, part>();
}();
} // namespace
