// The MLP's small-matrix products (rl/small_gemm.hpp) against the same products in double
// precision, over row counts the kernels tile and ones they must refuse, inner dimensions and
// batch sizes around their register blocks, blocks of larger matrices (outer stride > rows),
// with and without bias, activation and accumulation; and a column's result the same bits
// whatever the batch around it.
#include <elemental/rl/mlp.hpp>
#include <elemental/rl/small_gemm.hpp>

#include <doctest/doctest.h>

#include <cmath>
#include <string>

using namespace elemental;

namespace {

Eigen::MatrixXf random_matrix(Eigen::Index r, Eigen::Index c, rng& g) {
    Eigen::MatrixXf m(r, c);
    for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = normal(g);
    return m;
}

/// Largest |a - b| relative to the scale of the inner products (sum of |terms|).
double worst_error(const Eigen::MatrixXd& want, const Eigen::MatrixXf& got, const Eigen::MatrixXd& scale) {
    return ((want - got.cast<double>()).array().abs() / (scale.array() + 1e-30)).maxCoeff();
}

constexpr int row_counts[] = {1, 2, 3, 4, 5, 7, 8, 12, 16, 20, 24, 32, 40, 48, 56, 64, 65, 72, 80, 96, 112, 128, 256};
constexpr int inner_dims[] = {1, 3, 13, 32, 60};
constexpr int batch_sizes[] = {1, 2, 5, 11, 12, 13, 25, 37};

} // namespace

TEST_CASE("Y = act(W X + b) equals the double-precision product for every shape it takes, and writes nothing for one it refuses") {
    rng g(7);
    int taken = 0, refused = 0;
    for (int m : row_counts)
        for (int k : inner_dims)
            for (int n : batch_sizes) {
                CAPTURE(m);
                CAPTURE(k);
                CAPTURE(n);
                const Eigen::MatrixXf W = random_matrix(m, k, g), b = random_matrix(m, 1, g);
                // X and Y as blocks of larger matrices: outer strides above their row counts.
                const Eigen::MatrixXf Xbig = random_matrix(k + 3, n + 2, g);
                const auto X = Xbig.block(1, 2, k, n);
                Eigen::MatrixXf Ybig = Eigen::MatrixXf::Constant(m + 5, n + 1, 7.0f);
                auto Y = Ybig.block(2, 1, m, n);
                const bool relu = (m + k + n) % 2 == 0;
                const bool ok = relu ? rl_detail::small_gemm_nn(W, b.data(), X, Y, rl_detail::relu_forward_op{})
                                     : rl_detail::small_gemm_nn(W, b.data(), X, Y);
                if (!ok) {
                    ++refused;
                    CHECK((Ybig.array() == 7.0f).all());
                    continue;
                }
                ++taken;
                Eigen::MatrixXd want = W.cast<double>() * X.cast<double>();
                want.colwise() += b.cast<double>().col(0);
                if (relu) want = want.cwiseMax(0.0);
                const Eigen::MatrixXd scale = W.cast<double>().cwiseAbs() * X.cast<double>().cwiseAbs() +
                                              b.cast<double>().cwiseAbs().replicate(1, n);
                CHECK(worst_error(want, Y, scale) < 1e-6);
                // the rows and columns around the block are untouched
                Eigen::MatrixXf outside = Ybig;
                outside.block(2, 1, m, n).setConstant(7.0f);
                CHECK((outside.array() == 7.0f).all());
            }
    // What the PPO networks need is taken on every SIMD target: 32- and 8-row layers.
    const Eigen::MatrixXf W32 = random_matrix(32, 60, g), W8 = random_matrix(8, 32, g), X = random_matrix(60, 4, g);
    Eigen::MatrixXf Y32(32, 4), Y8(8, 4);
    CHECK(rl_detail::small_gemm_nn(W32, nullptr, X, Y32));
    CHECK(rl_detail::small_gemm_nn(W8, nullptr, Y32, Y8));
    Eigen::MatrixXf Y1(1, 4);
    CHECK_FALSE(rl_detail::small_gemm_nn(Eigen::MatrixXf(random_matrix(1, 60, g)), nullptr, X, Y1)); // a value head: Eigen's
    CHECK(taken > 0);
    CHECK(refused > 0);
}

TEST_CASE("G (+)= D X^T equals the double-precision product for every shape it takes, and writes nothing for one it refuses") {
    rng g(11);
    for (bool accumulate : {false, true})
        for (int m : row_counts)
            for (int k : inner_dims)
                for (int n : {1, 7, 64, 301}) {
                    CAPTURE(accumulate);
                    CAPTURE(m);
                    CAPTURE(k);
                    CAPTURE(n);
                    const Eigen::MatrixXf Dbig = random_matrix(m + 2, n, g), X = random_matrix(k, n, g);
                    const auto D = Dbig.bottomRows(m);
                    Eigen::MatrixXf G0 = random_matrix(m, k, g);
                    Eigen::MatrixXf G = G0;
                    if (!rl_detail::small_gemm_nt(D, X, G, accumulate)) {
                        CHECK((G.array() == G0.array()).all());
                        continue;
                    }
                    Eigen::MatrixXd want = D.cast<double>() * X.cast<double>().transpose();
                    Eigen::MatrixXd scale = D.cast<double>().cwiseAbs() * X.cast<double>().cwiseAbs().transpose();
                    if (accumulate) {
                        want += G0.cast<double>();
                        scale += G0.cast<double>().cwiseAbs();
                    }
                    // a float sum over n terms in one order: error grows with n
                    CHECK(worst_error(want, G, scale) < 1e-7 * (n + 10));
                }
}

TEST_CASE("a column's output is the same bits alone, in any batch and at any position in it") {
    rng g(5);
    for (int m : {8, 16, 32, 64}) {
        CAPTURE(m);
        const Eigen::MatrixXf W = random_matrix(m, 60, g), b = random_matrix(m, 1, g), X = random_matrix(60, 40, g);
        Eigen::MatrixXf all(m, 40);
        REQUIRE(rl_detail::small_gemm_nn(W, b.data(), X, all, rl_detail::elu_forward_op{}));
        for (int j : {0, 5, 11, 12, 23, 38, 39}) {
            CAPTURE(j);
            Eigen::MatrixXf one(m, 1);
            REQUIRE(rl_detail::small_gemm_nn(W, b.data(), X.col(j), one, rl_detail::elu_forward_op{}));
            CHECK((one.col(0).array() == all.col(j).array()).all());
            Eigen::MatrixXf part(m, 40 - j);
            REQUIRE(rl_detail::small_gemm_nn(W, b.data(), X.rightCols(40 - j), part, rl_detail::elu_forward_op{}));
            CHECK((part.col(0).array() == all.col(j).array()).all());
        }
    }
}

TEST_CASE("an MLP of the PPO networks' shape: its passes through the kernels match double precision") {
    // 60 -> [32, 32] -> 8 as the Ant-sized update (bench_ppo) and a 1-output value head, each
    // activation: forward, the weight gradients and dLoss/dx against the same arithmetic in double.
    rng g(9);
    for (int out : {8, 1})
        for (activation act : {activation::relu, activation::elu, activation::tanh}) {
            CAPTURE(out);
            CAPTURE(to_string(act));
            mlp net(60, {32, 32}, out, act);
            net.init(g);
            const Eigen::MatrixXf x = random_matrix(60, 257, g), R = random_matrix(out, 257, g);
            mlp::workspace ws;
            net.reserve(ws, 300);
            net.forward(x, ws);
            net.backward(x, ws, R);
            Eigen::MatrixXf dx(60, 300);
            net.backward(x, ws, R, false, &dx);
            // the same network in double, written out
            auto f = [&](const Eigen::MatrixXd& z) -> Eigen::MatrixXd {
                switch (act) {
                case activation::relu: return z.cwiseMax(0.0);
                case activation::elu: return z.unaryExpr([](double v) { return v > 0 ? v : std::expm1(v); });
                case activation::tanh: return z.array().tanh().matrix();
                }
                return z;
            };
            auto df = [&](const Eigen::MatrixXd& a) -> Eigen::MatrixXd {
                switch (act) {
                case activation::relu: return a.unaryExpr([](double v) { return v > 0 ? 1.0 : 0.0; });
                case activation::elu: return a.unaryExpr([](double v) { return v > 0 ? 1.0 : v + 1.0; });
                case activation::tanh: return (1.0 - a.array().square()).matrix();
                }
                return a;
            };
            std::vector<Eigen::MatrixXd> h{x.cast<double>()};
            for (int l = 0; l < 3; ++l) {
                Eigen::MatrixXd z = net.weight(l).cast<double>() * h.back();
                z.colwise() += net.bias(l).cast<double>();
                h.push_back(l < 2 ? f(z) : z);
            }
            CHECK((h[3] - ws.output(257).cast<double>()).cwiseAbs().maxCoeff() < 1e-4);
            Eigen::MatrixXd d = R.cast<double>();
            for (int l = 2; l >= 0; --l) {
                const Eigen::MatrixXd gw = d * h[static_cast<std::size_t>(l)].transpose();
                const double tol = 1e-4 * std::max(1.0, gw.cwiseAbs().maxCoeff());
                CHECK((gw - net.weight_grad(l).cast<double>()).cwiseAbs().maxCoeff() < tol);
                d = net.weight(l).cast<double>().transpose() * d;
                if (l > 0) d = d.cwiseProduct(df(h[static_cast<std::size_t>(l)]));
            }
            CHECK((d - dx.leftCols(257).cast<double>()).cwiseAbs().maxCoeff() < 1e-4 * std::max(1.0, d.cwiseAbs().maxCoeff()));
        }
}
