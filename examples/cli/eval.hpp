#pragma once
// `elemental eval --task T --policy FILE|random [--episodes N]`: parses flags and calls the library
// (run/evaluate.hpp): one episode per world with the policy's mean action, the task's metric.
#include "common.hpp"

#include <elemental/run/evaluate.hpp>

#include <memory>

namespace elemental::cli {

inline void register_eval(CLI::App& app) {
    auto o = std::make_shared<eval_options>();
    auto* cmd = app.add_subcommand("eval", "Evaluate a policy file on a task (deterministic actions)");
    cmd->add_option("-t,--task", o->task, "Task (see `elemental tasks`)")->capture_default_str();
    cmd->add_option("-p,--policy", o->policy, "Policy JSON (from `elemental train`), or random (uniform actions in [-1, 1], the paper's Random row)")->required();
    cmd->add_option("-n,--episodes", o->episodes, "Episodes, one per world")->capture_default_str();
    cmd->add_option("-c,--config", o->config, "Task config JSON (default tasks/<task>/config.json)");
    cmd->add_option("-s,--seed", o->seed, "Seed of the evaluation worlds")->capture_default_str();
    cmd->add_option("-j,--threads", o->threads, "Environment threads")->capture_default_str();
    cmd->add_option("-o,--out", o->out, "Also write the result as JSON to this file");
    cmd->callback([o] { cli_task_named(o->task).eval(*o, std::cout); });
}

} // namespace elemental::cli
