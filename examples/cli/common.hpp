#pragma once
// Shared pieces of the `elemental` command: the task registry (runtime name -> compile-time
// World type), locating a task's files, and loading its JSON config.
#include <elemental/elemental.hpp>
#include <tasks/ant/ant.hpp>
#include <tasks/cartpole/cartpole.hpp>

#include <CLI/CLI.hpp>

#include <filesystem>
#include <iostream>
#include <string>
#include <type_traits>
#include <unistd.h>

namespace elemental::cli {

namespace fs = std::filesystem;

/// Names of the tasks this build knows, in the order `elemental tasks` lists them.
inline const std::vector<std::string>& task_names() {
    static const std::vector<std::string> names = {"cartpole", "ant"};
    return names;
}

/// Calls f(std::type_identity<World>{}) for the task called `name`.
template <class F>
decltype(auto) with_task(const std::string& name, F&& f) {
    if (name == "cartpole") return f(std::type_identity<tasks::cartpole>{});
    if (name == "ant") return f(std::type_identity<tasks::ant>{});
    std::string known;
    for (const auto& n : task_names()) known += (known.empty() ? "" : ", ") + n;
    throw config_error("elemental.config.unknown_task", "unknown task \"" + name + "\" (known: " + known + ")");
}

/// The folder with tasks/ and prompts/: $ELEMENTAL_HOME, else the source tree this was built from.
inline fs::path data_root() {
    if (const char* h = std::getenv("ELEMENTAL_HOME"); h && *h) return h;
    return ELEMENTAL_SOURCE_DIR;
}
inline fs::path task_dir(const std::string& task) { return data_root() / "tasks" / task; }

/// The task's config: tasks/<task>/config.json, or the file given with --config.
inline json load_task_config(const std::string& task, const std::string& override_path) {
    const fs::path p = override_path.empty() ? task_dir(task) / "config.json" : fs::path(override_path);
    return read_json_file(p);
}

inline const json& section(const json& j, const char* key) {
    static const json null_json;
    return j.contains(key) ? j.at(key) : null_json;
}

/// True when stderr is a terminal (progress lines redraw in place there).
inline bool stderr_is_terminal() { return ::isatty(2) == 1; }

} // namespace elemental::cli
