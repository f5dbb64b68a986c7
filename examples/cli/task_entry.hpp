#pragma once
// The tasks' code of the `elemental` command: `make_cli_task<W>()` instantiates every entry
// point for task W (its PPO, loop, baselines, demos, features check), and
// `register_task_share<Unit, Units>()` adds the tasks whose index in the list is Unit modulo
// Units. examples/cli_tasks.cpp is built once per share (ELEMENTAL_CLI_TASK_UNITS in CMake), so
// the shares compile in parallel. The `elemental` command holds the main job's task in a unit of
// its own and the other tasks' shares are its module (task_part, cli/task_module.hpp).
#include "demos.hpp"
#include "eval.hpp"
#include "features.hpp"
#include "registry.hpp"
#include "run.hpp"
#include "train.hpp"

#ifdef ELEMENTAL_TASK_LIST_HEADER  // a build of the command with a list of its own (tests/tasks/all.hpp)
#include ELEMENTAL_TASK_LIST_HEADER
#else
#include <tasks/all.hpp>
#endif

#include <tasks/cartpole/cartpole.hpp> // the built-in task (builtin_task), whatever the list

#include <type_traits>
#include <utility>

namespace elemental::cli {

/// The tasks this build knows: tasks/all.hpp, or the list ELEMENTAL_TASK_LIST names.
#ifdef ELEMENTAL_TASK_LIST
using cli_tasks = ELEMENTAL_TASK_LIST;
#else
using cli_tasks = tasks::all;
#endif

template <class W>
cli_task make_cli_task(std::size_t order) {
    cli_task t;
    t.order = order;
    t.name = task_name_of<W>();
    t.default_spec = [] { return W::make_spec(typename W::config{}); };
    t.train = [](const train_options& o, std::ostream& progress, bool tty, std::ostream& out) {
        return train_policy<W>(o, progress, tty, out);
    };
    t.eval = [](const eval_options& o, std::ostream& out) { return evaluate_policy_file<W>(o, out); };
    t.run = [](const std::filesystem::path& root, const json& cfg, const note_provider& notes) {
        return run_method<W>(root, cfg, notes);
    };
    t.demos = [](const demos_options& o) { demos_for<W>(o); };
    t.features_check = [](const features_check_options& o) { features_check_for<W>(o); };
    return t;
}

/// Which of the list's tasks a unit holds (ELEMENTAL_CLI_PART): every one (a command with all
/// its tasks built in: the test build's), the built-in ones of a command with a task module
/// (the main job's task: the README's first command builds only these), or the module's.
enum class task_part { all = 0, builtin = 1, module = 2 };

/// The tasks the `elemental` command holds itself when the others are in its module: the main
/// job's (`elemental run --task cartpole`).
template <class W>
inline constexpr bool builtin_task = std::is_same_v<W, tasks::cartpole>;

/// Adds the tasks of cli_tasks in `Part` whose index is Unit modulo Units; the others are not
/// compiled here.
template <std::size_t Unit, std::size_t Units, task_part Part = task_part::all>
bool register_task_share() {
    static_assert(Units >= 1 && Unit < Units);
    [&]<std::size_t... I>(std::index_sequence<I...>) {
        (
            [&] {
                using W = typename cli_tasks::template at<I>;
                constexpr bool in_part = Part == task_part::all || (Part == task_part::builtin) == builtin_task<W>;
                if constexpr (in_part && I % Units == Unit) add_cli_task(make_cli_task<W>(I));
            }(),
            ...);
    }(std::make_index_sequence<cli_tasks::size>{});
    return true;
}

} // namespace elemental::cli
