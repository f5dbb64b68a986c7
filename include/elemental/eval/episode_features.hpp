#pragma once
/// \file
/// `episode_feature_accumulator`: per-world running feature sums that close into per-episode
/// sums when an episode ends (the policy's feature counts, from training or evaluation rollouts).
#include <Eigen/Core>

#include <algorithm>
#include <vector>

namespace elemental {

/// Per-world running feature sums that close into per-episode sums when an episode ends; used
/// for the policy's feature counts, from training rollouts or from dedicated evaluation ones.
class episode_feature_accumulator {
public:
    episode_feature_accumulator() = default;
    episode_feature_accumulator(int num_features, int num_envs) { reset(num_features, num_envs); }

    void reset(int num_features, int num_envs) {
        running_.setZero(num_features, num_envs);
        steps_.assign(static_cast<std::size_t>(num_envs), 0);
        clear_completed();
    }
    void clear_completed() {
        completed_.clear();
        lengths_.clear();
    }

    /// Adds phi (num_features x N) of one step; `done[i]` closes world i's episode after it.
    template <class DoneVec>
    void add(const Eigen::MatrixXf& phi, const DoneVec& done) {
        running_ += phi.cast<double>();
        for (Eigen::Index i = 0; i < running_.cols(); ++i) {
            ++steps_[static_cast<std::size_t>(i)];
            if (done[static_cast<std::size_t>(i)]) {
                completed_.push_back(running_.col(i));
                lengths_.push_back(steps_[static_cast<std::size_t>(i)]);
                running_.col(i).setZero();
                steps_[static_cast<std::size_t>(i)] = 0;
            }
        }
    }

    [[nodiscard]] int num_completed() const { return static_cast<int>(completed_.size()); }
    [[nodiscard]] const std::vector<int>& lengths() const { return lengths_; }
    /// num_features x num_completed: the sums of the completed episodes (the last `max` ones).
    [[nodiscard]] Eigen::MatrixXd sums(int max = -1) const {
        const int n = num_completed();
        const int take = max < 0 ? n : std::min(max, n);
        Eigen::MatrixXd out(running_.rows(), take);
        for (int j = 0; j < take; ++j) out.col(j) = completed_[static_cast<std::size_t>(n - take + j)];
        return out;
    }
    [[nodiscard]] std::vector<int> last_lengths(int max = -1) const {
        const int n = num_completed();
        const int take = max < 0 ? n : std::min(max, n);
        return {lengths_.end() - take, lengths_.end()};
    }

private:
    Eigen::MatrixXd running_;
    std::vector<int> steps_;
    std::vector<Eigen::VectorXd> completed_;
    std::vector<int> lengths_;
};

} // namespace elemental
