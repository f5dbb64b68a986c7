#pragma once
// `elemental train --task T --reward gt`: parses flags and calls the library (run/train.hpp):
// PPO on the task's ground-truth reward into --out (default runs/train-<task>-<seed>). This is
// the command that made the committed tasks/<task>/expert.json.
#include "common.hpp"

#include <elemental/run/train.hpp>

#include <memory>

namespace elemental::cli {

inline void register_train(CLI::App& app) {
    auto o = std::make_shared<train_options>();
    auto* cmd = app.add_subcommand("train", "Train a PPO policy on a task's ground-truth reward");
    cmd->add_option("-t,--task", o->task, "Task (see `elemental tasks`)")->capture_default_str();
    cmd->add_option("--variant", o->variant, "Task variant (ant: reversed_obs, low_gravity, backward)");
    cmd->add_option("--reward", o->reward, "Reward to train on: gt (the task's ground truth)")
        ->check(CLI::IsMember({"gt"}))
        ->capture_default_str();
    cmd->add_option("-c,--config", o->config, "Config JSON (default tasks/<task>/config.json)");
    cmd->add_option("-s,--seed", o->seed, "Seed of the run")->capture_default_str();
    cmd->add_option("-e,--epochs", o->epochs, "PPO epochs (default: the config's ppo.max_epochs)");
    cmd->add_option("-j,--threads", o->threads, "Environment threads")->capture_default_str();
    cmd->add_option("-n,--num-envs", o->num_envs, "Parallel worlds (default: the config's train.num_envs)");
    cmd->add_option("-o,--out", o->out, "Output directory (default runs/train-<task>-<seed>)");
    cmd->add_option("--init", o->init, "Continue from a policy.json or checkpoint.json (Adam restarts)");
    cmd->add_option("--checkpoint-every", o->checkpoint_every, "Epochs between OUT/checkpoint.json writes (0: none)")
        ->capture_default_str();
    cmd->add_option("--keep-best", o->keep_best,
                    "Addition of ours: evaluate each checkpoint on this many episodes and keep the best as OUT/best.json (0: off)")
        ->capture_default_str();
    cmd->callback([o] {
        const int rc = cli_task_named(o->task).train(*o, std::cerr, stderr_is_terminal(), std::cout);
        if (rc != 0) throw CLI::RuntimeError(rc);
    });
}

} // namespace elemental::cli
