#pragma once
/// \file
/// Evaluating a policy file (`elemental eval`): the policy's deterministic (mean) action for one
/// episode in each of N fresh worlds (or, for the policy "random", uniform actions in [-1, 1]);
/// the task's success metric, the mean episode length and the mean ground-truth return. A policy file made for another task (its "task" field, or its
/// dimensions) is refused with one line naming both.
#include <elemental/demo/rollout.hpp>
#include <elemental/rl/ppo.hpp>
#include <elemental/run/config.hpp>
#include <elemental/sim/vec_env.hpp>
#include <elemental/util/atomic_file.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

namespace elemental {

struct eval_options {
    std::string task = "cartpole";
    std::string policy;
    std::string config;
    std::string out;
    int episodes = 100;
    int threads = 2;
    std::uint64_t seed = 7;
};

/// What one evaluation measured.
struct policy_eval {
    int episodes = 0;
    double success = 0;        ///< the task's metric (spec.success_name)
    double episode_length = 0; ///< mean
    int min_length = 0, max_length = 0;
    double mean_return = 0; ///< ground-truth return per episode
    /// mean_per_step tasks: the signal's mean over every step of every episode (longer episodes
    /// weigh more, as in a training window); `success` weighs episodes alike. NaN otherwise.
    double step_success = std::numeric_limits<double>::quiet_NaN();
};

/// One episode in each of `episodes` worlds under `act(obs, actions)` (actions arrive sized
/// act_dim x episodes).
template <class W, class Act>
policy_eval evaluate_episodes_with(Act&& act, const typename W::config& tcfg, int episodes, int threads,
                                   std::uint64_t seed) {
    vec_env<W> env(tcfg, {.num_envs = episodes, .threads = threads, .seed = seed});
    const task_spec& spec = env.spec();
    const int n = env.num_envs();
    std::vector<int> length(static_cast<std::size_t>(n), 0);
    std::vector<double> ret(static_cast<std::size_t>(n), 0.0), per_step(static_cast<std::size_t>(n), 0.0);
    int remaining = n;
    const Eigen::MatrixXf* obs = &env.reset();
    Eigen::MatrixXf actions = Eigen::MatrixXf::Zero(spec.act_dim, n);
    while (remaining > 0) {
        act(*obs, actions);
        const step_batch& b = env.step(actions);
        for (int i = 0; i < n; ++i) {
            const auto si = static_cast<std::size_t>(i);
            if (length[si] > 0) continue; // this world's first episode is over
            ret[si] += b.reward[i];
            // consecutive_successes: the signal is the episode's goal count so far; keep its last value
            if (spec.success == success_kind::consecutive_successes) per_step[si] = b.success[i];
            else per_step[si] += b.success[i];
            if (b.done[si]) {
                length[si] = b.episode_length[si];
                --remaining;
            }
        }
        obs = &b.obs;
    }
    policy_eval r;
    r.episodes = n;
    double len_sum = 0, succ_sum = 0, ret_sum = 0;
    for (int i = 0; i < n; ++i) {
        const auto si = static_cast<std::size_t>(i);
        len_sum += length[si];
        ret_sum += ret[si];
        // episode_success: the signal is 1 at the last step of a successful episode, else 0
        // consecutive_successes: the goals reached in the episode
        const bool whole = spec.success == success_kind::episode_success || spec.success == success_kind::consecutive_successes;
        succ_sum += whole ? per_step[si] : per_step[si] / length[si];
    }
    r.episode_length = len_sum / n;
    r.mean_return = ret_sum / n;
    r.success = spec.success == success_kind::episode_length ? r.episode_length : succ_sum / n;
    if (spec.success == success_kind::mean_per_step)
        r.step_success = std::accumulate(per_step.begin(), per_step.end(), 0.0) / len_sum;
    r.min_length = *std::min_element(length.begin(), length.end());
    r.max_length = *std::max_element(length.begin(), length.end());
    return r;
}

/// One episode in each of `episodes` worlds, the policy's deterministic (mean) actions.
template <class W>
policy_eval evaluate_episodes(ppo& policy, const typename W::config& tcfg, int episodes, int threads, std::uint64_t seed) {
    return evaluate_episodes_with<W>([&policy](const Eigen::MatrixXf& o, Eigen::MatrixXf& a) { policy.act(o, a); }, tcfg,
                                     episodes, threads, seed);
}

/// Reads a policy file and checks it was made for `task` (the file's "task" field and its
/// dimensions against the task's spec).
inline ppo load_policy_for(const std::string& path, const std::string& task, const task_spec& spec) {
    const json j = read_json_file(path);
    if (j.is_object() && j.contains("task") && j.at("task").is_string() && j.at("task").get<std::string>() != task)
        throw config_error("elemental.eval.task_mismatch", "policy " + path + " was trained for task \"" +
                                                               j.at("task").get<std::string>() + "\", not \"" + task + "\"");
    ppo p = ppo::from_json(j);
    if (p.obs_dim() != spec.obs_dim || p.act_dim() != spec.act_dim)
        throw config_error("elemental.eval.task_mismatch",
                           "policy " + path + " has obs " + std::to_string(p.obs_dim()) + ", act " +
                               std::to_string(p.act_dim()) + "; task " + task + " has obs " + std::to_string(spec.obs_dim) +
                               ", act " + std::to_string(spec.act_dim));
    return p;
}

template <class W>
int evaluate_policy_file(const eval_options& o, std::ostream& out_text) {
    if (o.episodes < 1 || o.episodes > 100000)
        throw config_error("elemental.config.range", "--episodes " + std::to_string(o.episodes) + " is outside [1, 100000]");
    if (o.threads < 1 || o.threads > 256)
        throw config_error("elemental.config.range", "--threads " + std::to_string(o.threads) + " is outside [1, 256]");
    const json cfg = load_task_config(o.task, o.config);
    const typename W::config tcfg = W::config::from_json(config_section(cfg, "task"));
    const task_spec spec = W::make_spec(tcfg);
    policy_eval r;
    if (o.policy == "random") {
        // The paper's Random row: uniform actions in [-1, 1], as `run --method random` acts.
        r = evaluate_episodes_with<W>(random_policy(o.seed), tcfg, o.episodes, o.threads, o.seed);
    } else {
        ppo policy = load_policy_for(o.policy, o.task, spec);
        r = evaluate_episodes<W>(policy, tcfg, o.episodes, o.threads, o.seed);
    }
    char line[256];
    out_text << "eval " << o.task << ": " << r.episodes << " episodes of "
             << (o.policy == "random" ? std::string("random (uniform actions in [-1, 1])") : o.policy) << ": ";
    if (spec.success != success_kind::episode_length) {
        std::snprintf(line, sizeof line, "%s %.3f; ", spec.success_name.c_str(), r.success);
        out_text << line;
        if (spec.success == success_kind::mean_per_step) {
            std::snprintf(line, sizeof line, "over all steps %.3f; ", r.step_success);
            out_text << line;
        }
    }
    std::snprintf(line, sizeof line, "mean episode length %.1f (min %d, max %d); mean return %.2f\n", r.episode_length,
                  r.min_length, r.max_length, r.mean_return);
    out_text << line;
    if (!o.out.empty()) {
        const json j = {{"task", o.task},         {"policy", o.policy},
                        {"episodes", r.episodes}, {"seed", o.seed},
                        {"success_name", spec.success_name}, {"success", r.success},
                        {"episode_length", r.episode_length}, {"min_length", r.min_length},
                        {"max_length", r.max_length}, {"mean_return", r.mean_return},
                        {"step_success", std::isfinite(r.step_success) ? json(r.step_success) : json(nullptr)}};
        write_file_atomic(o.out, j.dump(2) + "\n");
    }
    return 0;
}

} // namespace elemental
