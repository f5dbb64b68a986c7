#pragma once
/// \file
/// Running mean and variance of a vector signal (observations, values), merged batch by batch
/// with Chan et al.'s parallel formula, as rl_games' `RunningMeanStd`: statistics in double,
/// initial mean 0, variance 1, count 1; normalised values are (x - mean) / sqrt(var + 1e-5)
/// clamped to [-5, 5]. The statistics change only through `update`, so a caller freezes them
/// simply by not calling it (PPO updates once per epoch, after the rollout that used them).
#include <Eigen/Core>

#include <cmath>

namespace elemental {

/// Count, mean and sum of squared deviations of the columns seen so far (one batch that
/// arrives in pieces, e.g. the steps of a rollout).
struct moments {
    double count = 0;
    Eigen::VectorXd mean, m2;

    void reset(int dim) {
        count = 0;
        mean.setZero(dim);
        m2.setZero(dim);
        piece_mean_.setZero(dim);
        piece_m2_.setZero(dim);
    }
    /// Folds the columns of x (dim x n) in.
    void add(const Eigen::Ref<const Eigen::MatrixXf>& x) {
        const auto n = static_cast<double>(x.cols());
        if (n == 0) return;
        piece_mean_ = x.cast<double>().rowwise().sum() / n;
        piece_m2_ = (x.cast<double>().colwise() - piece_mean_).array().square().rowwise().sum().matrix();
        const double tot = count + n;
        piece_mean_ -= mean; // delta
        mean += piece_mean_ * (n / tot);
        m2 += piece_m2_ + piece_mean_.cwiseAbs2() * (count * n / tot);
        count = tot;
    }

private:
    Eigen::VectorXd piece_mean_, piece_m2_;
};

class running_mean_std {
public:
    running_mean_std() = default;
    explicit running_mean_std(int dim, double epsilon = 1e-5, float clip = 5.0f) : eps_(epsilon), clip_(clip) {
        mean_.setZero(dim);
        var_.setOnes(dim);
        count_ = 1.0;
        refresh();
    }

    [[nodiscard]] int dim() const noexcept { return static_cast<int>(mean_.size()); }
    [[nodiscard]] const Eigen::VectorXd& mean() const noexcept { return mean_; }
    [[nodiscard]] const Eigen::VectorXd& var() const noexcept { return var_; }
    [[nodiscard]] double count() const noexcept { return count_; }
    [[nodiscard]] float clip() const noexcept { return clip_; }

    /// Merges a batch's moments into the running statistics.
    void update(const moments& b) {
        if (b.count <= 0) return;
        const double tot = count_ + b.count;
        const Eigen::VectorXd delta = b.mean - mean_;
        const Eigen::VectorXd m2 = var_ * count_ + b.m2 + delta.cwiseAbs2() * (count_ * b.count / tot);
        mean_ += delta * (b.count / tot);
        var_ = m2 / tot;
        count_ = tot;
        refresh();
    }
    /// Merges a batch (dim x n) into the running statistics.
    void update(const Eigen::Ref<const Eigen::MatrixXf>& x) {
        moments m;
        m.reset(dim());
        m.add(x);
        update(m);
    }

    /// out = clamp((x - mean) / sqrt(var + eps), -clip, clip), column by column; out may alias x.
    template <class In, class Out>
    void normalize(const Eigen::MatrixBase<In>& x, const Eigen::MatrixBase<Out>& out_) const {
        auto& out = const_cast<Eigen::MatrixBase<Out>&>(out_);
        // Column by column: a colwise() broadcast has no packet path in Eigen 3.4 (mlp.hpp).
        for (Eigen::Index j = 0; j < x.cols(); ++j)
            out.col(j) = ((x.col(j) - mean_f_).array() * inv_std_f_.array()).cwiseMax(-clip_).cwiseMin(clip_).matrix();
    }
    /// out = clamp(x, -clip, clip) * sqrt(var + eps) + mean, the inverse of `normalize`.
    template <class In, class Out>
    void denormalize(const Eigen::MatrixBase<In>& x, const Eigen::MatrixBase<Out>& out_) const {
        auto& out = const_cast<Eigen::MatrixBase<Out>&>(out_);
        for (Eigen::Index j = 0; j < x.cols(); ++j)
            out.col(j) = (x.col(j).array().cwiseMax(-clip_).cwiseMin(clip_) * std_f_.array()).matrix() + mean_f_;
    }
    /// Scalar versions for a 1-dimensional signal (values).
    [[nodiscard]] float normalize1(float x) const noexcept {
        return std::fmin(std::fmax((x - mean_f_[0]) * inv_std_f_[0], -clip_), clip_);
    }
    [[nodiscard]] float denormalize1(float x) const noexcept {
        return std::fmin(std::fmax(x, -clip_), clip_) * std_f_[0] + mean_f_[0];
    }

    /// Restores saved statistics (from a policy file).
    void restore(Eigen::VectorXd mean, Eigen::VectorXd var, double count) {
        mean_ = std::move(mean);
        var_ = std::move(var);
        count_ = count;
        refresh();
    }

private:
    void refresh() {
        mean_f_ = mean_.cast<float>();
        std_f_ = (var_.array() + eps_).sqrt().cast<float>().matrix();
        inv_std_f_ = (1.0 / (var_.array() + eps_).sqrt()).cast<float>().matrix();
    }

    double eps_ = 1e-5;
    float clip_ = 5.0f;
    Eigen::VectorXd mean_, var_;
    double count_ = 1.0;
    Eigen::VectorXf mean_f_, std_f_, inv_std_f_;
};

} // namespace elemental
