// The MLP: forward against a hand computation, gradients against central finite differences
// for every activation, partial-batch passes equal full ones, accumulation.
#include <elemental/rl/adam.hpp>
#include <elemental/rl/mlp.hpp>
#include <elemental/rl/running_mean_std.hpp>

#include <doctest/doctest.h>

#include <cmath>

using namespace elemental;

namespace {

Eigen::MatrixXf random_matrix(int r, int c, rng& g, float scale = 1.0f) {
    Eigen::MatrixXf m(r, c);
    for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = scale * normal(g);
    return m;
}

/// Loss = sum(out .* R), so dLoss/dout = R.
double loss_of(const mlp& net, const Eigen::MatrixXf& x, const Eigen::MatrixXf& R) {
    mlp::workspace ws;
    net.reserve(ws, static_cast<int>(x.cols()));
    net.forward(x, ws);
    return static_cast<double>((ws.output(static_cast<int>(x.cols())).cast<double>().array() * R.cast<double>().array()).sum());
}

} // namespace

TEST_CASE("forward matches a hand computation") {
    mlp net(2, {2}, 1, activation::relu);
    net.weight(0) << 1, -1, 0.5f, 2;
    net.bias(0) << 0.1f, -3;
    net.weight(1) << 2, 5;
    net.bias(1) << 0.25f;
    Eigen::MatrixXf x(2, 2);
    x << 1, 3, 2, -1;
    mlp::workspace ws;
    net.reserve(ws, 2);
    net.forward(x, ws);
    // column 0: h = relu([1-2+0.1, 0.5+4-3]) = [0, 1.5] -> 2*0 + 5*1.5 + 0.25 = 7.75
    // column 1: h = relu([3+1+0.1, 1.5-2-3]) = [4.1, 0] -> 8.2 + 0.25 = 8.45
    CHECK(ws.output(2)(0, 0) == doctest::Approx(7.75));
    CHECK(ws.output(2)(0, 1) == doctest::Approx(8.45));
}

TEST_CASE("gradients match central finite differences") {
    for (activation act : {activation::tanh, activation::elu, activation::relu}) {
        const std::string act_name = to_string(act);
        CAPTURE(act_name);
        rng g(derive_seed(11, static_cast<std::uint64_t>(act)));
        mlp net(5, {7, 6}, 3, act);
        net.init(g);
        for (Eigen::Index i = 0; i < net.params().size(); ++i) net.params()[i] += 0.1f * normal(g); // nonzero biases
        const int n = 9;
        const Eigen::MatrixXf x = random_matrix(5, n, g);
        const Eigen::MatrixXf R = random_matrix(3, n, g);
        mlp::workspace ws;
        net.reserve(ws, n);
        net.forward(x, ws);
        Eigen::MatrixXf dx(5, n);
        net.backward(x, ws, R, false, &dx);
        const Eigen::VectorXf analytic = net.grads();
        const float h = 1e-3f;
        int checked = 0;
        for (Eigen::Index k = 0; k < net.num_params(); ++k) {
            const float p = net.params()[k];
            net.params()[k] = p + h;
            const double up = loss_of(net, x, R);
            net.params()[k] = p - h;
            const double down = loss_of(net, x, R);
            net.params()[k] = p;
            const double fd = (up - down) / (2.0 * h);
            CHECK(std::abs(fd - analytic[k]) <= 2e-2 * std::max(1.0, std::abs(fd)));
            ++checked;
        }
        CHECK(checked == net.num_params());
        // input gradient
        for (int i = 0; i < 5; ++i)
            for (int c = 0; c < n; c += 4) {
                Eigen::MatrixXf xp = x, xm = x;
                xp(i, c) += h;
                xm(i, c) -= h;
                const double fd = (loss_of(net, xp, R) - loss_of(net, xm, R)) / (2.0 * h);
                CHECK(std::abs(fd - dx(i, c)) <= 2e-2 * std::max(1.0, std::abs(fd)));
            }
    }
}

TEST_CASE("a pass on the first n columns of a larger workspace equals a pass sized n, accumulate adds") {
    rng g(3);
    mlp net(4, {8}, 2, activation::elu);
    net.init(g);
    const Eigen::MatrixXf x = random_matrix(4, 5, g), R = random_matrix(2, 5, g);
    mlp::workspace big, exact;
    net.reserve(big, 64);
    net.reserve(exact, 5);
    net.forward(x, big);
    net.forward(x, exact);
    CHECK((big.output(5) - exact.output(5)).cwiseAbs().maxCoeff() == 0.0f);
    net.backward(x, exact, R);
    const Eigen::VectorXf once = net.grads();
    net.backward(x, exact, R, true);
    CHECK((net.grads() - 2.0f * once).cwiseAbs().maxCoeff() <= 1e-5f);
    // one column alone (the GEMV path) equals that column of the batch
    mlp::workspace one;
    net.reserve(one, 1);
    net.forward(x.col(3), one);
    CHECK((one.output(1) - exact.output(5).col(3)).cwiseAbs().maxCoeff() <= 1e-6f);
}

TEST_CASE("init: PyTorch's U(-1/sqrt(fan_in), 1/sqrt(fan_in)) weights, zero biases") {
    rng g(5);
    mlp net(16, {32}, 4, activation::relu);
    net.init(g);
    CHECK(net.weight(0).cwiseAbs().maxCoeff() <= 0.25f);
    CHECK(net.weight(0).cwiseAbs().maxCoeff() > 0.2f);
    CHECK(net.bias(0).cwiseAbs().maxCoeff() == 0.0f);
    CHECK_THROWS_AS(mlp(0, {4}, 1, activation::relu), config_error);
    CHECK_THROWS_WITH((void)activation_from_string("gelu"), doctest::Contains("[elemental.config.choice]"));
}

TEST_CASE("Adam's first step moves each parameter by lr against its gradient's sign") {
    adam opt(3);
    Eigen::VectorXf p(3), gr(3);
    p << 1, 2, 3;
    gr << 0.5f, -2, 0;
    opt.step(p, gr, 0.1f);
    CHECK(p[0] == doctest::Approx(0.9));
    CHECK(p[1] == doctest::Approx(2.1));
    CHECK(p[2] == doctest::Approx(3.0));
}

TEST_CASE("running mean/std: merged batches equal the statistics of all of them") {
    rng g(9);
    const Eigen::MatrixXf a = random_matrix(3, 50, g, 2.0f), b = random_matrix(3, 70, g, 0.5f);
    running_mean_std r(3);
    moments m;
    m.reset(3);
    m.add(a);
    m.add(b);
    r.update(m);
    Eigen::MatrixXd all(3, 120);
    all << a.cast<double>(), b.cast<double>();
    // the prior (mean 0, var 1, count 1) counts as one sample
    const Eigen::VectorXd mean = all.rowwise().sum() / 121.0;
    for (int i = 0; i < 3; ++i) {
        const double m2 = (all.row(i).array() - mean[i]).square().sum() + 1.0 + mean[i] * mean[i];
        CHECK(r.mean()[i] == doctest::Approx(mean[i]).epsilon(1e-9));
        CHECK(r.var()[i] == doctest::Approx(m2 / 121.0).epsilon(1e-9));
    }
    Eigen::MatrixXf y(3, 120), back(3, 120);
    Eigen::MatrixXf x(3, 120);
    x << a, b;
    r.normalize(x, y);
    CHECK(y.cwiseAbs().maxCoeff() <= 5.0f);
    r.denormalize(y, back);
    CHECK((back - x).cwiseAbs().maxCoeff() <= 1e-4f);
}
