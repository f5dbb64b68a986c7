#pragma once
// Shared pieces of the `elemental` command: the task registry (registry.hpp: runtime name ->
// the task's entry points), locating a task's files, and loading its JSON config. The task list
// itself (tasks/all.hpp) is read only by task_entry.hpp, in the units that hold the tasks' code.
#include "registry.hpp"

#include <elemental/elemental.hpp>
#include <elemental/run/config.hpp>
#include <elemental/util/paths.hpp>

#include <CLI/CLI.hpp>

#include <filesystem>
#include <iostream>
#include <string>
#include <type_traits>
#include <unistd.h>

namespace elemental::cli {

namespace fs = std::filesystem;

inline fs::path task_dir(const std::string& task) { return data_root() / "tasks" / task; }
inline const json& section(const json& j, const char* key) { return config_section(j, key); }

/// True when stderr is a terminal (progress lines redraw in place there).
inline bool stderr_is_terminal() { return ::isatty(2) == 1; }

} // namespace elemental::cli
