#pragma once
/// \file
/// `reward_probe`: an observer of a learned reward while a policy trains on it. Fed every
/// training step's features and rewards, it keeps what the loop reports afterwards:
/// - the window of the last `window` steps: per-step feature means and the mean learned reward
///   (the policy side of Box 2);
/// - the Pearson correlation of the learned reward with the ground truth on the current IRL
///   step's training states and on every training state so far;
/// - optionally, per-episode feature sums of the completed training episodes (policy counts
///   from training, `counts_from_training`).
#include <elemental/eval/rollout.hpp>
#include <elemental/eval/episode_features.hpp>
#include <elemental/sim/task_spec.hpp>

#include <Eigen/Core>

#include <algorithm>

namespace elemental {

class reward_probe {
public:
    reward_probe(int num_features, int window, int num_envs, bool keep_episode_sums)
        : nf_(num_features), window_(window), num_envs_(num_envs), keep_sums_(keep_episode_sums),
          recent_(num_features, window), recent_reward_(window), episodes_(num_features, num_envs) {}

    /// Starts an IRL step: the window, the step's correlation and the episode sums begin anew;
    /// the correlation over all training states goes on.
    void begin_step() {
        seen_ = 0;
        episodes_.reset(nf_, num_envs_);
        step_corr_ = pearson{};
    }

    /// One training step: phi (num_features x N) of the states reached, the learned reward of
    /// each world, and the step's batch (ground-truth reward, episode ends).
    void observe(const Eigen::MatrixXf& phi, const Eigen::VectorXf& learned, const step_batch& b) {
        const auto slot = static_cast<Eigen::Index>(seen_ % window_);
        recent_.col(slot) = phi.cast<double>().rowwise().mean();
        recent_reward_(slot) = static_cast<double>(learned.mean());
        ++seen_;
        if (keep_sums_) episodes_.add(phi, b.done);
        for (Eigen::Index i = 0; i < learned.size(); ++i) {
            step_corr_.add(learned[i], b.reward[i]);
            all_corr_.add(learned[i], b.reward[i]);
        }
    }

    /// Steps in the window so far (at most `window`).
    [[nodiscard]] long window_steps() const { return std::min<long>(seen_, window_); }
    /// Per-step feature means over the window (empty vector when no step was seen).
    [[nodiscard]] Eigen::VectorXd window_feature_means() const {
        const long have = window_steps();
        return have ? Eigen::VectorXd(recent_.leftCols(have).rowwise().mean()) : Eigen::VectorXd();
    }
    [[nodiscard]] double window_reward() const {
        const long have = window_steps();
        return have ? recent_reward_.head(have).mean() : 0.0;
    }
    /// Learned vs ground-truth reward on the current IRL step's training states.
    [[nodiscard]] double step_correlation() const { return step_corr_.value(); }
    /// ... on every training state observed.
    [[nodiscard]] double all_correlation() const { return all_corr_.value(); }
    /// The completed training episodes of the current IRL step (when kept).
    [[nodiscard]] const episode_feature_accumulator& episodes() const { return episodes_; }

private:
    int nf_, window_, num_envs_;
    bool keep_sums_;
    Eigen::MatrixXd recent_;
    Eigen::VectorXd recent_reward_;
    long seen_ = 0;
    episode_feature_accumulator episodes_;
    pearson step_corr_, all_corr_;
};

} // namespace elemental
