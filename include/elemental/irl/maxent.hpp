#pragma once
/// \file
/// Approximate MaxEnt IRL (the paper's Algorithm 1): the reward is linear in the features,
/// R_theta(s) = theta . phi(s); the gradient is the difference of feature counts between the
/// demonstrations and the current policy (Eq. 4); it is L1-normalised (Eq. 5), added with step
/// alpha, and theta is L1-normalised again (Eq. 6). Each normalisation can be switched off for
/// the paper's ablations. One addition of ours, off by default (irl_options::noise_floor):
/// gradient components within sampling noise are zeroed before Eq. 5. Pure math: no physics, no
/// networks.
#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <vector>

namespace elemental {

/// How a set of trajectories becomes one feature-count vector.
enum class feature_count_mode {
    trajectory_sum, ///< Eq. 4 as written: sum over each trajectory's states, averaged over trajectories
    step_mean,      ///< mean over all states (insensitive to episode length)
};

/// Settings of the IRL outer loop (paper, Table of hyperparameters: alpha 1.0, m 5).
struct irl_options {
    int iterations = 5;       ///< m
    double alpha = 1.0;       ///< reward learning rate
    bool normalize_gradient = true; ///< Eq. 5 (ablation: off)
    bool normalize_weights = true;  ///< Eq. 6 (ablation: off)
    feature_count_mode counts = feature_count_mode::trajectory_sum;
    /// The noise floor, an addition of ours (off: the paper's Eq. 5-6 exactly). When on, the two
    /// rules below zero gradient components before Eq. 5.
    bool noise_floor = false;
    /// Gradient components within `noise_z` standard errors of zero (the demonstrations' and the
    /// policy's sampling error of their counts) are set to zero before Eq. 5, so that once the
    /// policy matches a feature, sampling noise is not blown up to a full-size step by the L1
    /// normalisation (which can flip a weight's sign). 0 switches this rule off.
    double noise_z = 2.0;
    /// ... and so are components smaller than `match_tolerance` times the features' mean spread
    /// over the demonstration states (per step; times the mean demonstration length for
    /// trajectory sums): a gap a tenth of the features' typical variation is matched, however
    /// many samples resolve it. 0 switches this off.
    double match_tolerance = 0.1;
};

/// Feature counts of trajectories given as per-trajectory sums and lengths.
/// `sums` is num_features x num_trajectories (column j = sum of phi over trajectory j).
inline Eigen::VectorXd feature_counts(const Eigen::MatrixXd& sums, const std::vector<int>& lengths,
                                      feature_count_mode mode) {
    const auto n = sums.cols();
    if (n == 0) return Eigen::VectorXd::Zero(sums.rows());
    if (mode == feature_count_mode::trajectory_sum) return sums.rowwise().sum() / static_cast<double>(n);
    double steps = 0;
    for (int l : lengths) steps += l;
    return sums.rowwise().sum() / (steps > 0 ? steps : 1.0);
}

/// Standard error of `feature_counts(sums, lengths, mode)` per feature: the spread of the
/// per-trajectory values (sums, or per-step means) over sqrt(number of trajectories). Zero for
/// fewer than two trajectories.
inline Eigen::VectorXd feature_count_stderr(const Eigen::MatrixXd& sums, const std::vector<int>& lengths,
                                            feature_count_mode mode) {
    const auto n = sums.cols();
    if (n < 2) return Eigen::VectorXd::Zero(sums.rows());
    Eigen::MatrixXd v = sums;
    if (mode == feature_count_mode::step_mean)
        for (Eigen::Index j = 0; j < n; ++j) {
            const auto len = j < static_cast<Eigen::Index>(lengths.size()) ? lengths[static_cast<std::size_t>(j)] : 1;
            v.col(j) /= std::max(len, 1);
        }
    const Eigen::VectorXd mean = v.rowwise().mean();
    const Eigen::VectorXd var = (v.colwise() - mean).array().square().rowwise().sum() / static_cast<double>(n - 1);
    return (var / static_cast<double>(n)).cwiseSqrt();
}

/// The gradient with every component within `z` combined standard errors of zero, or within
/// `matched` (a per-feature gap already small enough to count as matched), set to zero
/// (irl_options::noise_z, match_tolerance). z <= 0 and an empty `matched` return it unchanged.
inline Eigen::VectorXd significant_gradient(const Eigen::VectorXd& gradient, const Eigen::VectorXd& demo_stderr,
                                            const Eigen::VectorXd& policy_stderr, double z,
                                            const Eigen::VectorXd& matched = Eigen::VectorXd()) {
    Eigen::VectorXd g = gradient;
    for (Eigen::Index k = 0; k < g.size(); ++k) {
        const double se = std::sqrt(demo_stderr(k) * demo_stderr(k) + policy_stderr(k) * policy_stderr(k));
        const double floor = k < matched.size() ? matched(k) : 0.0;
        if ((z > 0 && std::abs(g(k)) <= z * se) || std::abs(g(k)) < floor) g(k) = 0.0;
    }
    return g;
}

/// theta = (1/n, ..., 1/n): the paper's initialisation.
inline Eigen::VectorXd uniform_weights(int n) { return Eigen::VectorXd::Constant(n, n > 0 ? 1.0 / n : 0.0); }

/// Eq. 4: demo counts minus policy counts.
inline Eigen::VectorXd irl_gradient(const Eigen::VectorXd& demo_counts, const Eigen::VectorXd& policy_counts) {
    return demo_counts - policy_counts;
}

/// One IRL update of theta in place: Eq. 5 (grad /= |grad|_1), theta += alpha grad, Eq. 6
/// (theta /= |theta|_1). A zero gradient or zero theta leaves the normalisation out rather
/// than dividing by zero. Returns the gradient actually applied.
inline Eigen::VectorXd irl_update(Eigen::VectorXd& theta, const Eigen::VectorXd& gradient, const irl_options& opt) {
    Eigen::VectorXd g = gradient;
    if (opt.normalize_gradient) {
        const double l1 = g.lpNorm<1>();
        if (l1 > 0 && std::isfinite(l1)) g /= l1;
    }
    theta += opt.alpha * g;
    if (opt.normalize_weights) {
        const double l1 = theta.lpNorm<1>();
        if (l1 > 0 && std::isfinite(l1)) theta /= l1;
    }
    return g;
}

} // namespace elemental
