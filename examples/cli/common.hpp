#pragma once
// Shared pieces of the `elemental` command: the task registry (runtime name -> compile-time
// World type), locating a task's files, and loading its JSON config.
#include <elemental/elemental.hpp>
#include <elemental/util/paths.hpp>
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

inline fs::path task_dir(const std::string& task) { return data_root() / "tasks" / task; }

/// The task's config: tasks/<task>/config.json, or the file given with --config.
inline json load_task_config(const std::string& task, const std::string& override_path) {
    if (override_path.empty()) {
        // A task without a config file runs on its reference defaults.
        const fs::path p = task_dir(task) / "config.json";
        return fs::exists(p) ? read_json_file(p) : json::object();
    }
    return read_json_file(override_path);
}

inline const json& section(const json& j, const char* key) {
    static const json null_json;
    return j.contains(key) ? j.at(key) : null_json;
}

/// True when stderr is a terminal (progress lines redraw in place there).
inline bool stderr_is_terminal() { return ::isatty(2) == 1; }

} // namespace elemental::cli
