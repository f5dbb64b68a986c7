#pragma once
/// \file
/// What a method of `elemental run --method` is: a type with a `name` and a static
/// `run(run_session<W>&) -> method_outcome` (the summary it made and one sentence on what it
/// did, for summary.md). `run_method` (run/methods.hpp) times it and writes the summary; the
/// methods themselves write only their own files. One method per file: method_<name>.hpp.
#include <elemental/eval/rollout.hpp>
#include <elemental/loop/results.hpp>
#include <elemental/run/session.hpp>
#include <elemental/run/summary.hpp>

#include <string>
#include <string_view>

namespace elemental {

struct method_outcome {
    run_summary summary;
    std::string note; ///< one sentence on what the method did (summary.md)
};

/// PPO epochs one ELEMENTAL candidate spends (m x k): the budget of the single-policy methods.
inline int candidate_epochs(const loop_config& l) { return l.irl.iterations * l.policy_epochs; }

/// Control steps per world that one candidate trains (m x k epochs of the PPO horizon).
inline std::int64_t candidate_steps_per_world(const loop_config& l, const ppo_config& p) {
    return static_cast<std::int64_t>(candidate_epochs(l)) * p.horizon;
}

/// Table 1's number for a method that does not train in the environment (random, BC): its
/// policy run for as many steps as one candidate trains, in as many worlds, with success
/// averaged over the final 100 steps (eval/rollout.hpp: window_success).
template <class W>
double untrained_train_success(const run_session<W>& s, const act_fn& act, std::uint64_t seed) {
    auto env = s.make_env(s.loop().train_envs, seed);
    return window_success(*env, act, candidate_steps_per_world(s.loop(), s.ppo_settings()));
}

/// The result of a single-policy method's evaluation rollouts ("." is the run directory itself).
inline candidate_result single_policy_result(const rollout_stats& st) {
    candidate_result c;
    c.dir = ".";
    c.usable = true;
    eval_result e;
    e.success = st.success;
    e.episode_length = st.episode_length;
    e.gt_reward = st.gt_reward;
    e.episodes = static_cast<int>(st.lengths.size());
    c.eval = e;
    return c;
}

template <class M, class W>
concept Method = requires(run_session<W>& s) {
    { M::name } -> std::convertible_to<std::string_view>;
    { M::run(s) } -> std::same_as<method_outcome>;
};

} // namespace elemental
