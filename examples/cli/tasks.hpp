#pragma once
// `elemental tasks`: the tasks this build knows, with their dimensions and success metric.
#include "common.hpp"

namespace elemental::cli {

inline void register_tasks(CLI::App& app) {
    auto* cmd = app.add_subcommand("tasks", "List the tasks this build knows");
    auto verbose = std::make_shared<bool>(false);
    cmd->add_flag("-v,--verbose", *verbose, "Also print each task's observation layout");
    cmd->callback([verbose] {
        for (const auto& task : cli_task_registry()) {
            const auto spec = task.default_spec();
            std::cout << spec.name << "  obs " << spec.obs_dim << "  act " << spec.act_dim << "  episode "
                      << spec.max_episode_length << "  success: " << spec.success_name << "\n    "
                      << spec.description << "\n";
            if (*verbose)
                for (const auto& f : spec.layout)
                    std::cout << "    [" << f.begin << ":" << f.end << ") " << f.name << ": " << f.meaning << "\n";
        }
        if (const std::string hint = task_module_hint(); !hint.empty()) std::cerr << "elemental: " << hint << "\n";
    });
}

} // namespace elemental::cli
