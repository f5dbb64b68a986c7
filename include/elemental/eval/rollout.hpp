#pragma once
/// \file
/// Evaluation rollouts of a policy: one complete episode per world from a reset, with the
/// statistics the loop, the reports and the paper's tables need: per-episode feature sums
/// (policy feature counts, Eq. 4 / Eq. 7), per-step feature means (Box 2), observation
/// statistics (the feature-independent `demo_match`), task success and the Pearson correlation
/// of the learned reward with the ground-truth reward on the policy's states (Table 2).
#include <elemental/concepts.hpp>

#include <Eigen/Core>

#include <cmath>
#include <functional>
#include <limits>
#include <vector>

namespace elemental {

/// A deterministic action function: fills act_dim x N actions from obs_dim x N observations.
using act_fn = std::function<void(const Eigen::MatrixXf& obs, Eigen::MatrixXf& actions)>;

/// Streaming Pearson correlation.
struct pearson {
    double n = 0, sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
    void add(double x, double y) {
        n += 1;
        sx += x;
        sy += y;
        sxx += x * x;
        syy += y * y;
        sxy += x * y;
    }
    [[nodiscard]] double value() const {
        const double vx = n * sxx - sx * sx, vy = n * syy - sy * sy;
        if (n < 2 || vx <= 0 || vy <= 0) return std::numeric_limits<double>::quiet_NaN();
        return (n * sxy - sx * sy) / std::sqrt(vx * vy);
    }
};

struct rollout_stats {
    Eigen::MatrixXd feature_sums;      ///< num_features x episodes
    std::vector<int> lengths;          ///< per episode
    Eigen::VectorXd feature_step_mean; ///< per-step mean of each feature
    Eigen::VectorXd obs_mean, obs_sd;  ///< per-step observation statistics
    double success = std::numeric_limits<double>::quiet_NaN(); ///< task success (its own metric)
    double episode_length = 0;
    double irl_reward = 0;             ///< mean theta . phi per step
    double gt_reward = 0;              ///< mean ground-truth reward per step
    double reward_correlation = std::numeric_limits<double>::quiet_NaN();
    std::int64_t steps = 0;
};

/// Observation statistics of a set of states (obs_dim x T).
inline void observation_stats(const Eigen::MatrixXf& states, Eigen::VectorXd& mean, Eigen::VectorXd& sd) {
    const Eigen::MatrixXd s = states.cast<double>();
    mean = s.rowwise().mean();
    sd = ((s.colwise() - mean).array().square().rowwise().mean()).sqrt().matrix();
}

/// Feature-independent distance of a policy's behaviour from the demonstrations' (smaller is
/// closer): the mean standardised gap of per-dimension observation means and spreads, plus the
/// relative gap of episode lengths. A user with only demonstrations has no success metric;
/// this is what `demo_match` selection ranks by.
inline double demo_match_distance(const Eigen::VectorXd& demo_mean, const Eigen::VectorXd& demo_sd, double demo_len,
                                  const Eigen::VectorXd& pol_mean, const Eigen::VectorXd& pol_sd, double pol_len) {
    const Eigen::ArrayXd floor = 0.05 * (1.0 + demo_mean.array().abs());
    const Eigen::ArrayXd scale = demo_sd.array().max(floor);
    const double mean_gap = ((pol_mean - demo_mean).array().abs() / scale).mean();
    const double sd_gap = ((pol_sd - demo_sd).array().abs() / scale).mean();
    const double len_gap = demo_len > 0 ? std::abs(pol_len - demo_len) / demo_len : 0.0;
    return mean_gap + sd_gap + len_gap;
}

/// Runs one episode in every world of `env` (from a reset) with `act`; features and theta may
/// be null (then only task statistics are kept). Every world's first episode is counted, so
/// short and long episodes are weighted alike.
template <class E, class F>
rollout_stats evaluate_policy(E& env, const act_fn& act, F* features, const Eigen::VectorXd* theta) {
    static_assert(check_environment<E>());
    const task_spec& spec = env.spec();
    const int n = env.num_envs();
    const int nf = features ? features->num_features() : 0;
    Eigen::MatrixXf obs = env.reset();
    Eigen::MatrixXf actions(spec.act_dim, n), phi(nf, n);
    Eigen::MatrixXd running = Eigen::MatrixXd::Zero(nf, n);
    std::vector<int> finished(static_cast<std::size_t>(n), 0), length(static_cast<std::size_t>(n), 0);
    rollout_stats r;
    r.feature_sums.setZero(nf, n);
    r.lengths.assign(static_cast<std::size_t>(n), 0);
    Eigen::VectorXd fsum = Eigen::VectorXd::Zero(nf), osum = Eigen::VectorXd::Zero(spec.obs_dim),
                    osq = Eigen::VectorXd::Zero(spec.obs_dim);
    pearson corr;
    double irl_sum = 0, gt_sum = 0, success_sum = 0;
    long success_n = 0;
    int open = n;
    for (int t = 0; t < spec.max_episode_length + 1 && open > 0; ++t) {
        act(obs, actions);
        const step_batch& b = env.step(actions);
        if (features) features->compute(b.next_obs, phi);
        double per_step_success_sum = 0;
        int per_step_success_n = 0;
        for (int i = 0; i < n; ++i) {
            const auto si = static_cast<std::size_t>(i);
            if (finished[si]) continue;
            ++length[si];
            ++r.steps;
            const auto x = b.next_obs.col(i).cast<double>();
            osum += x;
            osq += x.cwiseProduct(x);
            gt_sum += b.reward[i];
            if (features) {
                running.col(i) += phi.col(i).cast<double>();
                fsum += phi.col(i).cast<double>();
                if (theta) {
                    const double learned = theta->dot(phi.col(i).cast<double>());
                    irl_sum += learned;
                    corr.add(learned, b.reward[i]);
                }
            }
            if (spec.success == success_kind::mean_per_step) {
                per_step_success_sum += b.success[i];
                ++per_step_success_n;
            }
            if (b.done[si]) {
                finished[si] = 1;
                --open;
                r.feature_sums.col(i) = running.col(i);
                r.lengths[si] = length[si];
                if (spec.success == success_kind::episode_length) {
                    success_sum += b.episode_length[si];
                    ++success_n;
                } else if (spec.success == success_kind::episode_success ||
                           spec.success == success_kind::consecutive_successes) {
                    success_sum += b.success[i];
                    ++success_n;
                }
            }
        }
        if (per_step_success_n) {
            success_sum += per_step_success_sum / per_step_success_n;
            ++success_n;
        }
        obs = b.obs;
    }
    for (int i = 0; i < n; ++i)  // worlds cut by the step cap (should not happen: timeouts end them)
        if (!finished[static_cast<std::size_t>(i)]) {
            r.feature_sums.col(i) = running.col(i);
            r.lengths[static_cast<std::size_t>(i)] = length[static_cast<std::size_t>(i)];
        }
    const double steps = static_cast<double>(std::max<std::int64_t>(r.steps, 1));
    r.feature_step_mean = fsum / steps;
    r.obs_mean = osum / steps;
    r.obs_sd = (osq / steps - r.obs_mean.cwiseProduct(r.obs_mean)).cwiseMax(0.0).cwiseSqrt();
    r.irl_reward = irl_sum / steps;
    r.gt_reward = gt_sum / steps;
    r.reward_correlation = corr.value();
    double len = 0;
    for (int l : r.lengths) len += l;
    r.episode_length = len / n;
    if (success_n) r.success = success_sum / static_cast<double>(success_n);
    return r;
}

/// Table 1's metric for a policy that is not trained in the environment (random, BC), measured
/// as for a trained one: `act` runs `steps` control steps in every world of `env` from a reset,
/// with the worlds resetting as in training, and the task's per-step success (success_signal, the
/// reference's definition) is averaged over the final success_window_steps steps, as PPO's
/// training report does for its final steps.
template <class E>
double window_success(E& env, const act_fn& act, std::int64_t steps) {
    static_assert(check_environment<E>());
    const task_spec& spec = env.spec();
    const int n = env.num_envs();
    Eigen::MatrixXf obs = env.reset();
    Eigen::MatrixXf actions(spec.act_dim, n);
    std::vector<double> window;
    window.reserve(static_cast<std::size_t>(success_window_steps));
    success_signal signal;
    for (std::int64_t t = 0; t < steps; ++t) {
        act(obs, actions);
        const step_batch& b = env.step(actions);
        const double v = signal.step(spec, b);
        if (t >= steps - success_window_steps) window.push_back(v);
        obs = b.obs;
    }
    double s = 0;
    int k = 0;
    for (double v : window)
        if (std::isfinite(v)) {
            s += v;
            ++k;
        }
    return k ? s / k : std::numeric_limits<double>::quiet_NaN();
}

} // namespace elemental
