#pragma once
/// \file
/// Adam (Kingma & Ba 2015) on one flat parameter block, with PyTorch's defaults (beta1 0.9,
/// beta2 0.999, eps 1e-8, bias correction) so that an update here matches `torch.optim.Adam`
/// as rl_games uses it. The learning rate is an argument of `step`, because PPO's KL-adaptive
/// schedule changes it after every minibatch.
#include <Eigen/Core>

#include <cmath>
#include <cstdint>

namespace elemental {

class adam {
public:
    struct options {
        float beta1 = 0.9f;
        float beta2 = 0.999f;
        float eps = 1e-8f;
    };

    adam() = default;
    explicit adam(Eigen::Index size) { reset(size); }
    adam(Eigen::Index size, options opt) : opt_(opt) { reset(size); }

    /// Forgets the moment estimates (a fresh optimiser over `size` parameters).
    void reset(Eigen::Index size) {
        m_.setZero(size);
        v_.setZero(size);
        t_ = 0;
    }

    /// params -= lr * m_hat / (sqrt(v_hat) + eps), after folding `grads` into the moments.
    void step(Eigen::Ref<Eigen::VectorXf> params, const Eigen::Ref<const Eigen::VectorXf>& grads, float lr) {
        ++t_;
        const float b1 = opt_.beta1, b2 = opt_.beta2;
        m_ = b1 * m_ + (1.0f - b1) * grads;
        v_ = b2 * v_ + (1.0f - b2) * grads.cwiseAbs2();
        // PyTorch's formulation: denom = sqrt(v) / sqrt(1 - b2^t) + eps, step = lr / (1 - b1^t).
        const double bc1 = 1.0 - std::pow(static_cast<double>(b1), static_cast<double>(t_));
        const double bc2 = 1.0 - std::pow(static_cast<double>(b2), static_cast<double>(t_));
        const auto step_size = static_cast<float>(lr / bc1);
        const auto inv_sqrt_bc2 = static_cast<float>(1.0 / std::sqrt(bc2));
        params.array() -= step_size * m_.array() / (v_.array().sqrt() * inv_sqrt_bc2 + opt_.eps);
    }

    [[nodiscard]] std::int64_t steps() const noexcept { return t_; }
    [[nodiscard]] const Eigen::VectorXf& first_moment() const noexcept { return m_; }
    [[nodiscard]] const Eigen::VectorXf& second_moment() const noexcept { return v_; }
    /// Restores saved moments (warm start from a file).
    void restore(Eigen::VectorXf m, Eigen::VectorXf v, std::int64_t t) {
        m_ = std::move(m);
        v_ = std::move(v);
        t_ = t;
    }

private:
    options opt_{};
    Eigen::VectorXf m_, v_;
    std::int64_t t_ = 0;
};

} // namespace elemental
