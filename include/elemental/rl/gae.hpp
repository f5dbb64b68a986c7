#pragma once
/// \file
/// Generalised advantage estimation (Schulman et al. 2016) over a rollout of T vectorised steps
/// of N worlds, and the value bootstrap on time-limit endings, as rl_games computes them:
///
///   delta_t = r_t + gamma V_{t+1} (1 - done_t) - V_t
///   A_t     = delta_t + gamma lambda (1 - done_t) A_{t+1}        returns_t = A_t + V_t
///
/// where done_t says the episode ended in step t, V_{t+1} is the value of the observation the
/// policy sees after step t (and of the observation after the last step for t = T - 1). An
/// episode cut by the time limit did not fail, so its reward gets gamma V(terminal state) added
/// before this recursion (`bootstrap_timeouts`): the time limit is not part of the state the
/// critic sees, and without the bootstrap it would learn that the world ends at random.
///
/// Layout: rewards, values, dones, advantages and returns are N x T (column t = step t), so each
/// step of the recursion is a vector operation over the worlds.
#include <Eigen/Core>

#include <cstdint>
#include <vector>

namespace elemental {

inline void compute_gae(const Eigen::Ref<const Eigen::MatrixXf>& rewards, const Eigen::Ref<const Eigen::MatrixXf>& values,
                        const Eigen::Ref<const Eigen::VectorXf>& last_values, const Eigen::Ref<const Eigen::MatrixXf>& dones,
                        float gamma, float lambda, Eigen::Ref<Eigen::MatrixXf> advantages,
                        Eigen::Ref<Eigen::MatrixXf> returns) {
    const Eigen::Index T = rewards.cols();
    if (T == 0) return;
    // The last step bootstraps from the values after the rollout.
    advantages.col(T - 1) = (rewards.col(T - 1).array() +
                             gamma * last_values.array() * (1.0f - dones.col(T - 1).array()) -
                             values.col(T - 1).array()).matrix();
    for (Eigen::Index t = T - 2; t >= 0; --t) {
        const auto not_done = 1.0f - dones.col(t).array();
        advantages.col(t) = (rewards.col(t).array() + gamma * values.col(t + 1).array() * not_done -
                             values.col(t).array() + (gamma * lambda) * not_done * advantages.col(t + 1).array())
                                .matrix();
    }
    returns = advantages + values;
}

/// r_i += gamma * V_i where world i's episode ended by the time limit in this step (V_i: the
/// value of its terminal observation, before the reset).
inline void bootstrap_timeouts(Eigen::Ref<Eigen::VectorXf> rewards, const std::vector<std::uint8_t>& timeouts,
                               const Eigen::Ref<const Eigen::VectorXf>& terminal_values, float gamma) {
    for (Eigen::Index i = 0; i < rewards.size(); ++i)
        if (timeouts[static_cast<std::size_t>(i)]) rewards[i] += gamma * terminal_values[i];
}

} // namespace elemental
