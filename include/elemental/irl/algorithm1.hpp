#pragma once
/// \file
/// The paper's Algorithm 1 as a class: `maxent_irl` holds theta and the demonstrations' feature
/// counts, takes one step from the current policy's counts (Eq. 4-6; the noise floor of
/// irl_options only when its `noise_floor` is on), and keeps the history of its steps. No files, no environment, no
/// networks: the loop trains the policy in between and calls `step`.
#include <elemental/irl/maxent.hpp>

#include <Eigen/Core>

#include <algorithm>
#include <vector>

namespace elemental {

/// What one IRL step did (irl.json records these per step).
struct irl_step_record {
    int irl_step = 0;
    Eigen::VectorXd theta_before, gradient, demo_counts_stderr, policy_counts_stderr, applied, theta, demo_counts,
        policy_counts;
};

class maxent_irl {
public:
    /// `demo_sums`: num_features x trajectories, the per-trajectory feature sums of the
    /// demonstrations; `demo_lengths`: their lengths; `demo_step_sd`: each feature's per-step
    /// spread over the demonstration states (for the match floor, irl_options::match_tolerance).
    maxent_irl(const irl_options& opt, const Eigen::MatrixXd& demo_sums, const std::vector<int>& demo_lengths,
               const Eigen::VectorXd& demo_step_sd)
        : opt_(opt), demo_counts_(feature_counts(demo_sums, demo_lengths, opt.counts)),
          demo_stderr_(feature_count_stderr(demo_sums, demo_lengths, opt.counts)),
          theta_(uniform_weights(static_cast<int>(demo_sums.rows()))) {
        const auto nf = demo_sums.rows();
        double mean_len = 0;
        for (int l : demo_lengths) mean_len += l;
        mean_len = demo_lengths.empty() ? 0.0 : mean_len / static_cast<double>(demo_lengths.size());
        // A gap below match_tolerance x the features' typical per-step spread over the
        // demonstrations is matched. One floor for all features: Eq. 5 compares raw gaps across
        // features, so the floor is on that common scale.
        floor_ = Eigen::VectorXd::Constant(
            nf, opt.noise_floor ? opt.match_tolerance * (nf > 0 ? demo_step_sd.mean() : 0.0) *
                                      (opt.counts == feature_count_mode::trajectory_sum ? mean_len : 1.0)
                                : 0.0);
    }

    [[nodiscard]] const irl_options& options() const noexcept { return opt_; }
    [[nodiscard]] const Eigen::VectorXd& theta() const noexcept { return theta_; }
    [[nodiscard]] const Eigen::VectorXd& demo_counts() const noexcept { return demo_counts_; }
    [[nodiscard]] const Eigen::VectorXd& demo_counts_stderr() const noexcept { return demo_stderr_; }
    /// The per-feature gap below which a component counts as matched (0 when the floor is off).
    [[nodiscard]] const Eigen::VectorXd& match_floor() const noexcept { return floor_; }
    [[nodiscard]] const std::vector<irl_step_record>& history() const noexcept { return history_; }

    /// One step from the policy's per-episode feature sums (num_features x episodes) and
    /// lengths: Eq. 4 gradient, the noise floor when irl_options::noise_floor, Eq. 5 and Eq. 6.
    /// Returns its record.
    const irl_step_record& step(const Eigen::MatrixXd& policy_sums, const std::vector<int>& policy_lengths) {
        irl_step_record r;
        r.irl_step = static_cast<int>(history_.size());
        r.theta_before = theta_;
        r.demo_counts = demo_counts_;
        r.demo_counts_stderr = demo_stderr_;
        r.policy_counts = feature_counts(policy_sums, policy_lengths, opt_.counts);
        r.policy_counts_stderr = feature_count_stderr(policy_sums, policy_lengths, opt_.counts);
        r.gradient = irl_gradient(demo_counts_, r.policy_counts);
        r.applied = irl_update(theta_,
                               opt_.noise_floor
                                   ? significant_gradient(r.gradient, demo_stderr_, r.policy_counts_stderr, opt_.noise_z, floor_)
                                   : r.gradient,
                               opt_);
        r.theta = theta_;
        history_.push_back(std::move(r));
        return history_.back();
    }

private:
    irl_options opt_;
    Eigen::VectorXd demo_counts_, demo_stderr_, theta_, floor_;
    std::vector<irl_step_record> history_;
};

} // namespace elemental
