#pragma once
// Shared pieces of the `elemental` command: the task registry (runtime name -> compile-time
// World type), locating a task's files, and loading its JSON config.
#include <elemental/elemental.hpp>
#include <elemental/run/config.hpp>
#include <elemental/util/paths.hpp>
#ifdef ELEMENTAL_TASK_LIST_HEADER  // a build of the command with a list of its own (tests/tasks/all.hpp)
#include ELEMENTAL_TASK_LIST_HEADER
#else
#include <tasks/all.hpp>
#endif

#include <CLI/CLI.hpp>

#include <filesystem>
#include <iostream>
#include <string>
#include <type_traits>
#include <unistd.h>

namespace elemental::cli {

namespace fs = std::filesystem;

/// The tasks this build knows: tasks/all.hpp, or the list ELEMENTAL_TASK_LIST names.
#ifdef ELEMENTAL_TASK_LIST
using cli_tasks = ELEMENTAL_TASK_LIST;
#else
using cli_tasks = tasks::all;
#endif

/// Names of the tasks this build knows, in the order `elemental tasks` lists them.
inline std::vector<std::string> task_names() { return cli_tasks::names(); }

/// Calls f(std::type_identity<World>{}) for the task called `name`.
template <class F>
decltype(auto) with_task(const std::string& name, F&& f) {
    return cli_tasks::visit(name, f);
}

inline fs::path task_dir(const std::string& task) { return data_root() / "tasks" / task; }
inline const json& section(const json& j, const char* key) { return config_section(j, key); }

/// True when stderr is a terminal (progress lines redraw in place there).
inline bool stderr_is_terminal() { return ::isatty(2) == 1; }

} // namespace elemental::cli
