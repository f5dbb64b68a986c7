#pragma once
/// \file
/// `--method random`: uniform actions in [-1, 1], the paper's lower bound.
#include <elemental/eval/rollout.hpp>
#include <elemental/features/raw_observation.hpp>
#include <elemental/run/method.hpp>

namespace elemental {

struct random_method {
    static constexpr std::string_view name = "random";

    template <class W>
    static method_outcome run(run_session<W>& s) {
        // Many episodes: the random policy's figure is a mean over short, noisy episodes.
        auto env = s.make_env(std::max(s.loop().eval_envs, 100), derive_seed(s.loop().seed, run_seeds::eval_env));
        const act_fn act = random_policy(derive_seed(s.loop().seed, run_seeds::random));
        const rollout_stats st = evaluate_policy(*env, act, static_cast<raw_observation_features*>(nullptr), nullptr);
        method_outcome o{s.summary_head(std::string(name)), "Uniformly random actions in [-1, 1] (the paper's lower bound)."};
        o.summary.best = single_policy_result(st);
        o.summary.best->train_final_success =
            untrained_train_success(s, act, derive_seed(s.loop().seed, run_seeds::window_env));
        o.summary.best->env_steps = 0;
        o.summary.env_steps = 0;  // nothing is trained (env_steps counts training steps, as the paper's budgets)
        return o;
    }
};

} // namespace elemental
