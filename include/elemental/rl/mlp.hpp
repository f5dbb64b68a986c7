#pragma once
/// \file
/// A small fully connected network on Eigen, float, batched column-wise: a batch of N inputs is
/// an `in x N` column-major matrix and every layer is `W * X + b` followed by an activation (the
/// last layer is linear). Built for PPO's inner loop, where it runs thousands of times per second
/// on batches of a few thousand samples, so:
///
/// - all parameters live in one contiguous vector (and all gradients in another), so the
///   optimiser, gradient clipping and serialisation see one flat block;
/// - activations and back-propagated errors go to a caller-owned `mlp::workspace` sized once, so
///   a forward or backward pass allocates nothing (DESIGN.md, "Performance": page faults on these
///   machines cost more than the arithmetic);
/// - activation derivatives are Eigen functors with packet (SIMD) paths; Eigen 3.4's `select()`
///   has none, and a ReLU mask through it halves the update speed.
#include <elemental/rl/small_gemm.hpp>
#include <elemental/util/error.hpp>
#include <elemental/util/rng.hpp>

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

namespace elemental {

/// Hidden-layer nonlinearity.
enum class activation { relu, elu, tanh };

[[nodiscard]] inline const char* to_string(activation a) noexcept {
    switch (a) {
    case activation::relu: return "relu";
    case activation::elu: return "elu";
    case activation::tanh: return "tanh";
    }
    return "?";
}

/// "relu", "elu" or "tanh"; anything else throws `[elemental.config.choice]` naming the value.
[[nodiscard]] inline activation activation_from_string(const std::string& s) {
    if (s == "relu") return activation::relu;
    if (s == "elu") return activation::elu;
    if (s == "tanh") return activation::tanh;
    throw config_error("elemental.config.choice", "activation \"" + s + "\" is not one of: elu, relu, tanh");
}

namespace rl_detail {

/// ReLU's backward pass on an upstream gradient g given the layer's output a: g where a > 0.
struct relu_backward_op {
    EIGEN_STRONG_INLINE float operator()(float g, float a) const { return a > 0.0f ? g : 0.0f; }
    template <class Packet>
    EIGEN_STRONG_INLINE Packet packetOp(const Packet& g, const Packet& a) const {
        using namespace Eigen::internal;
        return pand(g, pcmp_lt(pzero(a), a));
    }
};

/// ReLU: max(z, 0).
struct relu_forward_op {
    template <class Packet>
    EIGEN_STRONG_INLINE Packet packetOp(const Packet& z) const {
        return Eigen::internal::pmax(z, Eigen::internal::pzero(z));
    }
};

/// tanh, as Eigen's `.tanh()` computes it on whole packets.
struct tanh_forward_op {
    template <class Packet>
    EIGEN_STRONG_INLINE Packet packetOp(const Packet& z) const { return Eigen::internal::ptanh(z); }
};

/// ELU (alpha = 1): z for z > 0, exp(z) - 1 otherwise.
struct elu_forward_op {
    EIGEN_STRONG_INLINE float operator()(float z) const { return z > 0.0f ? z : std::expm1(z); }
    template <class Packet>
    EIGEN_STRONG_INLINE Packet packetOp(const Packet& z) const {
        using namespace Eigen::internal;
        return pselect(pcmp_lt(pzero(z), z), z, psub(pexp(pmin(z, pzero(z))), pset1<Packet>(1.0f)));
    }
};

/// ELU's backward pass given its output a: g for a > 0, g * (a + 1) (= g * exp(z)) otherwise.
struct elu_backward_op {
    EIGEN_STRONG_INLINE float operator()(float g, float a) const { return a > 0.0f ? g : g * (a + 1.0f); }
    template <class Packet>
    EIGEN_STRONG_INLINE Packet packetOp(const Packet& g, const Packet& a) const {
        using namespace Eigen::internal;
        return pselect(pcmp_lt(pzero(a), a), g, pmul(g, padd(a, pset1<Packet>(1.0f))));
    }
};

/// tanh's backward pass given its output a: g * (1 - a^2).
struct tanh_backward_op {
    EIGEN_STRONG_INLINE float operator()(float g, float a) const { return g * (1.0f - a * a); }
    template <class Packet>
    EIGEN_STRONG_INLINE Packet packetOp(const Packet& g, const Packet& a) const {
        using namespace Eigen::internal;
        return pmul(g, psub(pset1<Packet>(1.0f), pmul(a, a)));
    }
};

} // namespace rl_detail
} // namespace elemental

namespace Eigen::internal {
template <>
struct functor_traits<elemental::rl_detail::relu_backward_op> {
    enum { Cost = 2, PacketAccess = true };
};
template <>
struct functor_traits<elemental::rl_detail::elu_forward_op> {
    enum { Cost = 20, PacketAccess = packet_traits<float>::HasExp };
};
template <>
struct functor_traits<elemental::rl_detail::elu_backward_op> {
    enum { Cost = 4, PacketAccess = true };
};
template <>
struct functor_traits<elemental::rl_detail::tanh_backward_op> {
    enum { Cost = 3, PacketAccess = true };
};
} // namespace Eigen::internal

namespace elemental {

/// A multilayer perceptron `in -> hidden... -> out` with one activation on every hidden layer
/// and a linear output layer.
class mlp {
public:
    /// Activations and back-propagated errors of one batch. Sized by `reserve(cols)`; a pass on
    /// n <= cols columns uses the first n and allocates nothing.
    struct workspace {
        std::vector<Eigen::MatrixXf> hidden; ///< per hidden layer: its output, h_l x cols
        std::vector<Eigen::MatrixXf> delta;  ///< per hidden layer: dLoss/d(its output), h_l x cols
        Eigen::MatrixXf out;                 ///< the network's output, out x cols
        Eigen::VectorXf weight_t;            ///< room for a layer's transposed weights (backward)
        int cols = 0;
        /// The network's output for the last forward pass on n columns.
        [[nodiscard]] auto output(int n) const { return out.leftCols(n); }
    };

    mlp() = default;

    /// Layers in -> hidden[0] -> ... -> out. Weights are zero until `init`.
    mlp(int in, std::vector<int> hidden, int out, activation act) : act_(act) {
        if (in < 1 || out < 1)
            throw config_error("elemental.config.range", "mlp dimensions " + std::to_string(in) + " -> " +
                                                             std::to_string(out) + " must be >= 1");
        sizes_.push_back(in);
        for (int h : hidden) {
            if (h < 1) throw config_error("elemental.config.range", "mlp hidden size " + std::to_string(h) + " must be >= 1");
            sizes_.push_back(h);
        }
        sizes_.push_back(out);
        Eigen::Index off = 0;
        for (int l = 0; l < num_layers(); ++l) {
            w_off_.push_back(off);
            off += static_cast<Eigen::Index>(sizes_[l + 1]) * sizes_[l];
            b_off_.push_back(off);
            off += sizes_[l + 1];
        }
        params_.setZero(off);
        grads_.setZero(off);
    }

    /// PyTorch's default `nn.Linear` weight initialisation, U(-1/sqrt(fan_in), 1/sqrt(fan_in)),
    /// with zero biases (as rl_games' default initialiser); the output layer's weights are then
    /// multiplied by `output_scale`.
    void init(rng& g, float output_scale = 1.0f) {
        for (int l = 0; l < num_layers(); ++l) {
            const float k = 1.0f / std::sqrt(static_cast<float>(sizes_[l]));
            auto w = weight(l);
            for (Eigen::Index j = 0; j < w.cols(); ++j)
                for (Eigen::Index i = 0; i < w.rows(); ++i) w(i, j) = uniform(g, -k, k);
            if (l == num_layers() - 1) w *= output_scale;
            bias(l).setZero();
        }
    }

    [[nodiscard]] int in_dim() const noexcept { return sizes_.empty() ? 0 : sizes_.front(); }
    [[nodiscard]] int out_dim() const noexcept { return sizes_.empty() ? 0 : sizes_.back(); }
    [[nodiscard]] int num_layers() const noexcept { return static_cast<int>(sizes_.size()) - 1; }
    /// Layer widths, input first, output last.
    [[nodiscard]] const std::vector<int>& sizes() const noexcept { return sizes_; }
    [[nodiscard]] activation act() const noexcept { return act_; }
    [[nodiscard]] Eigen::Index num_params() const noexcept { return params_.size(); }

    /// All weights and biases, layer by layer (W column-major, then b).
    [[nodiscard]] Eigen::VectorXf& params() noexcept { return params_; }
    [[nodiscard]] const Eigen::VectorXf& params() const noexcept { return params_; }
    /// dLoss/dparams, same layout as `params()`, filled by `backward`.
    [[nodiscard]] Eigen::VectorXf& grads() noexcept { return grads_; }
    [[nodiscard]] const Eigen::VectorXf& grads() const noexcept { return grads_; }

    [[nodiscard]] Eigen::Map<Eigen::MatrixXf> weight(int l) { return {params_.data() + w_off_[l], sizes_[l + 1], sizes_[l]}; }
    [[nodiscard]] Eigen::Map<const Eigen::MatrixXf> weight(int l) const {
        return {params_.data() + w_off_[l], sizes_[l + 1], sizes_[l]};
    }
    [[nodiscard]] Eigen::Map<Eigen::VectorXf> bias(int l) { return {params_.data() + b_off_[l], sizes_[l + 1]}; }
    [[nodiscard]] Eigen::Map<const Eigen::VectorXf> bias(int l) const { return {params_.data() + b_off_[l], sizes_[l + 1]}; }
    [[nodiscard]] Eigen::Map<Eigen::MatrixXf> weight_grad(int l) { return {grads_.data() + w_off_[l], sizes_[l + 1], sizes_[l]}; }
    [[nodiscard]] Eigen::Map<Eigen::VectorXf> bias_grad(int l) { return {grads_.data() + b_off_[l], sizes_[l + 1]}; }

    /// Sizes `ws` for batches of up to `cols` columns (a no-op when it already is).
    void reserve(workspace& ws, int cols) const {
        Eigen::Index most = 0;
        for (int l = 0; l < num_layers(); ++l) most = std::max(most, weight(l).size());
        if (ws.cols == cols && ws.hidden.size() == static_cast<std::size_t>(num_layers() - 1) && ws.out.rows() == out_dim() &&
            ws.weight_t.size() >= most)
            return;
        ws.hidden.resize(static_cast<std::size_t>(num_layers() - 1));
        ws.delta.resize(ws.hidden.size());
        for (std::size_t l = 0; l < ws.hidden.size(); ++l) {
            ws.hidden[l].setZero(sizes_[l + 1], cols);
            ws.delta[l].setZero(sizes_[l + 1], cols);
        }
        ws.out.setZero(out_dim(), cols);
        ws.weight_t.setZero(most);
        ws.cols = cols;
    }

    /// Forward pass on the columns of `x` (in x n, n <= ws.cols); the output is `ws.output(n)`.
    void forward(const Eigen::Ref<const Eigen::MatrixXf>& x, workspace& ws) const {
        const Eigen::Index n = x.cols();
        if (n == 1) {
            forward_one(x.col(0), ws);
            return;
        }
        for (int l = 0; l < num_layers(); ++l) {
            const bool last = l == num_layers() - 1;
            auto y = last ? ws.out.leftCols(n) : ws.hidden[static_cast<std::size_t>(l)].leftCols(n);
            const auto b = bias(l);
            // The layer in one pass (rl/small_gemm.hpp): bias, product and activation in registers.
            const bool fused = l == 0 ? layer_product(weight(0), b.data(), x, y, last)
                                      : layer_product(weight(l), b.data(), ws.hidden[static_cast<std::size_t>(l - 1)].leftCols(n), y, last);
            if (fused) continue;
            if (l == 0) y.noalias() = weight(0) * x;
            else y.noalias() = weight(l) * ws.hidden[static_cast<std::size_t>(l - 1)].leftCols(n);
            if (last) {
                if (b.size() == 1) y.array() += b[0]; // a value head
                else
                    for (Eigen::Index j = 0; j < n; ++j) y.col(j) += b;
                break;
            }
            // Column by column: `y.colwise() + b` (a Replicate of dynamic size) has no packet path
            // in Eigen 3.4, so the whole expression would run scalar: libm's expm1f was 37% of the
            // main job's time (perf, 2026-12-17). A column plus a vector is packet-accessible, and
            // is exactly what forward_one evaluates.
            switch (act_) {
            case activation::relu:
                for (Eigen::Index j = 0; j < n; ++j) y.col(j) = (y.col(j) + b).cwiseMax(0.0f);
                break;
            case activation::elu:
                for (Eigen::Index j = 0; j < n; ++j) y.col(j) = (y.col(j) + b).unaryExpr(rl_detail::elu_forward_op{});
                break;
            case activation::tanh:
                for (Eigen::Index j = 0; j < n; ++j) y.col(j) = (y.col(j) + b).array().tanh().matrix();
                break;
            }
        }
    }

    /// Backward pass after `forward(x, ws)`: given d_out = dLoss/d(output) (out x n), writes
    /// dLoss/dparams into `grads()` (adding to what is there when `accumulate`), and
    /// dLoss/dx into `*d_x` when it is given (in x n, preallocated by the caller).
    void backward(const Eigen::Ref<const Eigen::MatrixXf>& x, workspace& ws,
                  const Eigen::Ref<const Eigen::MatrixXf>& d_out, bool accumulate = false,
                  Eigen::MatrixXf* d_x = nullptr) {
        const Eigen::Index n = x.cols();
        for (int l = num_layers() - 1; l >= 0; --l) {
            const bool last = l == num_layers() - 1;
            const auto su = static_cast<std::size_t>(l);
            // delta of this layer's pre-activation: the output gradient, or the stored delta.
            const Eigen::Ref<const Eigen::MatrixXf> delta = last ? d_out : Eigen::Ref<const Eigen::MatrixXf>(ws.delta[su].leftCols(n));
            auto gw = weight_grad(l);
            auto gb = bias_grad(l);
            if (l == 0) {
                if (!rl_detail::small_gemm_nt(delta, x, gw, accumulate)) {
                    if (accumulate) gw.noalias() += delta * x.transpose();
                    else gw.noalias() = delta * x.transpose();
                }
            } else {
                const auto in = ws.hidden[su - 1].leftCols(n);
                if (!rl_detail::small_gemm_nt(delta, in, gw, accumulate)) {
                    if (accumulate) gw.noalias() += delta * in.transpose();
                    else gw.noalias() = delta * in.transpose();
                }
            }
            if (accumulate) gb += delta.rowwise().sum();
            else gb = delta.rowwise().sum();
            if (l > 0) {
                auto d_prev = ws.delta[su - 1].leftCols(n);
                const auto a_prev = ws.hidden[su - 1].leftCols(n);
                // W^T delta as a product of a column-major W^T (a copy of W's few entries).
                Eigen::Map<Eigen::MatrixXf> w_t(ws.weight_t.data(), sizes_[l], sizes_[l + 1]);
                w_t = weight(l).transpose();
                if (!rl_detail::small_gemm_nn(w_t, nullptr, delta, d_prev))
                    d_prev.noalias() = weight(l).transpose() * delta;
                switch (act_) {
                case activation::relu: d_prev = d_prev.binaryExpr(a_prev, rl_detail::relu_backward_op{}); break;
                case activation::elu: d_prev = d_prev.binaryExpr(a_prev, rl_detail::elu_backward_op{}); break;
                case activation::tanh: d_prev = d_prev.binaryExpr(a_prev, rl_detail::tanh_backward_op{}); break;
                }
            } else if (d_x) {
                d_x->leftCols(n).noalias() = weight(0).transpose() * delta;
            }
        }
    }

private:
    // act(W in + b) into y by the small-matrix kernels (no activation on the output layer); false
    // for a shape they do not take.
    template <class In, class Out>
    bool layer_product(const Eigen::Map<const Eigen::MatrixXf>& w, const float* b, const In& in, Out& y, bool last) const {
        if (last) return rl_detail::small_gemm_nn(w, b, in, y);
        switch (act_) {
        case activation::relu: return rl_detail::small_gemm_nn(w, b, in, y, rl_detail::relu_forward_op{});
        case activation::elu: return rl_detail::small_gemm_nn(w, b, in, y, rl_detail::elu_forward_op{});
        case activation::tanh: return rl_detail::small_gemm_nn(w, b, in, y, rl_detail::tanh_forward_op{});
        }
        return false;
    }

    // One observation (inference in a control loop): vector products and vector expressions
    // throughout, skipping the matrix product's run-time dispatch and the broadcasts.
    void forward_one(const Eigen::Ref<const Eigen::VectorXf>& x, workspace& ws) const {
        for (int l = 0; l < num_layers(); ++l) {
            const bool last = l == num_layers() - 1;
            auto y = last ? ws.out.col(0) : ws.hidden[static_cast<std::size_t>(l)].col(0);
            if (l == 0) y.noalias() = weight(0) * x;
            else y.noalias() = weight(l) * ws.hidden[static_cast<std::size_t>(l - 1)].col(0);
            if (last) {
                y += bias(l);
                break;
            }
            switch (act_) {
            case activation::relu: y = (y + bias(l)).cwiseMax(0.0f); break;
            case activation::elu: y = (y + bias(l)).unaryExpr(rl_detail::elu_forward_op{}); break;
            case activation::tanh: y = (y + bias(l)).array().tanh().matrix(); break;
            }
        }
    }

    activation act_ = activation::relu;
    std::vector<int> sizes_;
    std::vector<Eigen::Index> w_off_, b_off_;
    Eigen::VectorXf params_, grads_;
};

} // namespace elemental
