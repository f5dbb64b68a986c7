#pragma once
// The tasks the `elemental` command knows, at run time: one `cli_task` per task, holding the
// task's entry points (train, eval, run, demos, features check) as plain function pointers.
// The entries are made by `make_cli_task<W>()` (task_entry.hpp) in the translation units that
// hold the tasks' code (examples/cli_tasks.cpp: the built-in tasks' unit and the task module's
// ELEMENTAL_CLI_TASK_UNITS units, each with a share of the task list), and added here before
// main() runs (the built-in ones) or when main() loads the module (cli/task_module.hpp). So the
// command's own code (option parsing, tables, reports, jobs) is compiled once, apart from the
// tasks', and the shares compile in parallel. The library stays header-only: this is the
// command's own build.
#include <elemental/experiment/grid.hpp>
#include <elemental/loop/human_note.hpp>
#include <elemental/run/summary.hpp>
#include <elemental/sim/task_list.hpp>
#include <elemental/sim/task_spec.hpp>
#include <elemental/util/error.hpp>
#include <elemental/util/config.hpp>

#include <algorithm>
#include <filesystem>
#include <iosfwd>
#include <string>
#include <vector>

namespace elemental {
struct train_options;
struct eval_options;
} // namespace elemental

namespace elemental::cli {

struct demos_options;
struct features_check_options;

/// One task's entry points.
struct cli_task {
    std::size_t order = 0;  ///< its place in the task list (`elemental tasks` lists in this order)
    std::string name;
    task_spec (*default_spec)() = nullptr;
    int (*train)(const train_options&, std::ostream& progress, bool tty, std::ostream& out) = nullptr;
    int (*eval)(const eval_options&, std::ostream& out) = nullptr;
    run_summary (*run)(const std::filesystem::path& root, const json& cfg, const note_provider& notes) = nullptr;
    void (*demos)(const demos_options&) = nullptr;
    void (*features_check)(const features_check_options&) = nullptr;
};

/// Every task of this build, in list order once main() runs.
inline std::vector<cli_task>& cli_task_registry() {
    static std::vector<cli_task> tasks;
    return tasks;
}

/// Adds a task (called during static initialisation by the units that hold the tasks' code: the
/// command's own, or the task module's while it is loaded).
inline bool add_cli_task(cli_task t) {
    auto& r = cli_task_registry();
    r.insert(std::upper_bound(r.begin(), r.end(), t.order, [](std::size_t o, const cli_task& x) { return o < x.order; }),
             std::move(t));
    return true;
}

/// The task module this command loads when it starts (cli/task_module.hpp): the file name
/// beside the command, set by the unit that holds the built-in tasks; empty when every task is
/// built in (a build of the command with a task list of its own).
inline std::string& cli_task_module_name() {
    static std::string name;
    return name;
}

/// The module's path when it was looked for and is not there (an `elemental_cli`-only build),
/// and whether that is the default place beside the command (in its build directory); the
/// unknown-task message then says how to build it.
struct missing_task_module {
    std::string path;
    bool beside_command = true;
};
inline missing_task_module& cli_task_module_missing() {
    static missing_task_module m;
    return m;
}

/// The hint the unknown-task message and `elemental tasks` give when the module is not built.
inline std::string task_module_hint() {
    const missing_task_module& m = cli_task_module_missing();
    if (m.path.empty()) return {};
    const std::string dir = m.beside_command ? std::filesystem::path(m.path).parent_path().string() : "<build dir>";
    return "the other tasks are in " + m.path + ", which is not built: cmake --build " + dir + " --target elemental_tasks";
}

/// Names of the tasks this build knows, in the order `elemental tasks` lists them.
inline std::vector<std::string> task_names() {
    std::vector<std::string> n;
    for (const auto& t : cli_task_registry()) n.push_back(t.name);
    return n;
}

/// The task called `name`; an unknown name throws `[elemental.config.unknown_task]` with the
/// known names (sim/task_list.hpp's unknown_task_error, as task_list::visit).
inline const cli_task& cli_task_named(const std::string& name) {
    for (const auto& t : cli_task_registry())
        if (t.name == name) return t;
    throw unknown_task_error(name, task_names(), task_module_hint());
}

/// The registry as the grid and the jobs take their tasks.
inline grid_tasks cli_grid_tasks() {
    return {[](const std::string& t) { cli_task_named(t); },
            [](const std::string& t, const std::filesystem::path& dir, const json& cfg) {
                return cli_task_named(t).run(dir, cfg, note_provider{});
            }};
}

} // namespace elemental::cli
