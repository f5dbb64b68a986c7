#pragma once
/// \file
/// `--method bc`: behaviour cloning, PPO's actor network regressed on the demonstrations'
/// actions (rl/behaviour_cloning.hpp). Learns from the demonstrations alone: no environment step.
#include <elemental/eval/rollout.hpp>
#include <elemental/features/raw_observation.hpp>
#include <elemental/rl/behaviour_cloning.hpp>
#include <elemental/run/method.hpp>

#include <iostream>

namespace elemental {

struct bc_method {
    static constexpr std::string_view name = "bc";

    template <class W>
    static method_outcome run(run_session<W>& s) {
        const bc_config bcfg = bc_config::from_json(config_section(s.config(), "bc"));
        const task_spec& spec = s.spec();
        int total = 0;
        for (const auto& t : s.demos().trajectories) total += t.length();
        Eigen::MatrixXf obs(spec.obs_dim, total), act(spec.act_dim, total);
        int at = 0;
        for (const auto& t : s.demos().trajectories) {
            obs.middleCols(at, t.length()) = t.obs;  // the state each action was taken in
            act.middleCols(at, t.length()) = t.actions;
            at += t.length();
        }
        ppo policy = s.make_ppo(derive_seed(s.loop().seed, run_seeds::bc));
        std::cerr << "[bc] regressing " << total << " demonstration actions, " << bcfg.epochs << " epochs" << std::endl;
        const bc_report rep = behaviour_cloning(policy, obs, act, bcfg, s.loop().seed);
        auto eval_env = s.make_env(s.loop().eval_envs, derive_seed(s.loop().seed, run_seeds::eval_env));
        const act_fn actf = [&policy](const Eigen::MatrixXf& o, Eigen::MatrixXf& a) { policy.act(o, a); };
        const rollout_stats st = evaluate_policy(*eval_env, actf, static_cast<raw_observation_features*>(nullptr), nullptr);
        s.dir().write_json("policy.json", policy.to_json());
        if (const std::string png = s.render(actf); !png.empty()) s.dir().write("policy.png", png);
        s.dir().write_json("bc.json", {{"config", bcfg.to_json()}, {"epoch_loss", rep.epoch_loss}, {"samples", rep.samples}});
        method_outcome o{s.summary_head(std::string(name)),
                         "Behaviour cloning: PPO's actor network regressed on the demonstrations' actions (MSE, Adam)."};
        candidate_result b = single_policy_result(st);
        b.final_loss = rep.epoch_loss.empty() ? 0.0 : rep.epoch_loss.back();
        b.train_final_success = untrained_train_success(s, actf, derive_seed(s.loop().seed, run_seeds::window_env));
        o.summary.best = b;
        o.summary.env_steps = 0;  // BC learns from the demonstrations alone
        return o;
    }
};

} // namespace elemental
