#pragma once
/// \file
/// `--method gt`: PPO on the task's own reward (the paper's upper bound), for the budget of one
/// ELEMENTAL candidate (m x k epochs; config `gt.epochs` overrides it).
#include <elemental/eval/rollout.hpp>
#include <elemental/features/raw_observation.hpp>
#include <elemental/run/method.hpp>

#include <iostream>

namespace elemental {

struct gt_method {
    static constexpr std::string_view name = "gt";

    template <class W>
    static method_outcome run(run_session<W>& s) {
        config_reader r(config_section(s.config(), "gt"), "gt");
        const int epochs = r.number("epochs", candidate_epochs(s.loop()), 1, 10000000);
        r.finish();
        const std::uint64_t seed = derive_seed(s.loop().seed, run_seeds::gt);
        auto train_env = s.make_env(s.loop().train_envs, derive_seed(seed, 1));
        auto eval_env = s.make_env(s.loop().eval_envs, derive_seed(seed, 2));
        ppo opt = s.make_ppo(derive_seed(seed, 3));
        std::cerr << "[gt] PPO on the task's reward for " << epochs << " epochs" << std::endl;
        const reward_fn gt = [](const step_batch& b, Eigen::VectorXf& out) { out = b.reward; };
        const train_report rep = opt.train(*train_env, gt, train_budget{epochs});
        const act_fn act = [&opt](const Eigen::MatrixXf& o, Eigen::MatrixXf& a) { opt.act(o, a); };
        const rollout_stats st = evaluate_policy(*eval_env, act, static_cast<raw_observation_features*>(nullptr), nullptr);
        s.dir().write_json("policy.json", opt.to_json());
        if (const std::string png = s.render(act); !png.empty()) s.dir().write("policy.png", png);
        method_outcome o{s.summary_head(std::string(name)),
                         "PPO on the task's ground-truth reward (the paper's upper bound), " + std::to_string(epochs) +
                             " epochs: the budget of one ELEMENTAL candidate."};
        candidate_result b = single_policy_result(st);
        b.train_final_success = rep.final_success;
        b.train_final_episode_length = rep.final_episode_length;
        b.env_steps = rep.env_steps;
        b.epochs = epochs;
        b.diverged = rep.diverged;
        o.summary.best = b;
        o.summary.epoch_success = rep.epoch_success;
        o.summary.env_steps = rep.env_steps;
        return o;
    }
};

} // namespace elemental
