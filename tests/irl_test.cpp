#include <elemental/irl/maxent.hpp>

#include <doctest/doctest.h>

using namespace elemental;

TEST_CASE("feature counts: trajectory sums averaged over trajectories (Eq. 4) and per-step means") {
    Eigen::MatrixXd sums(2, 2);
    sums << 10, 20,  // feature a: trajectories summed to 10 and 20
        4, 2;         // feature b
    const std::vector<int> len{10, 20};
    const auto c = feature_counts(sums, len, feature_count_mode::trajectory_sum);
    CHECK(c(0) == doctest::Approx(15.0));
    CHECK(c(1) == doctest::Approx(3.0));
    const auto m = feature_counts(sums, len, feature_count_mode::step_mean);
    CHECK(m(0) == doctest::Approx(1.0));     // 30 / 30 steps
    CHECK(m(1) == doctest::Approx(0.2));     // 6 / 30
}

TEST_CASE("IRL update: gradient and both normalisations against hand-computed values") {
    Eigen::VectorXd theta = uniform_weights(3);
    CHECK(theta.sum() == doctest::Approx(1.0));
    Eigen::VectorXd demo(3), pol(3);
    demo << 4, 1, 0;
    pol << 1, 2, 0;
    const Eigen::VectorXd grad = irl_gradient(demo, pol);  // (3, -1, 0)
    CHECK(grad(0) == 3);
    CHECK(grad(1) == -1);

    irl_options opt;  // alpha 1, both normalisations
    Eigen::VectorXd t = theta;
    const auto g = irl_update(t, grad, opt);
    // Eq. 5: (0.75, -0.25, 0); theta + g = (1/3+0.75, 1/3-0.25, 1/3) = (1.08333, 0.08333, 0.33333);
    // Eq. 6: L1 = 1.5 -> (0.72222, 0.05556, 0.22222).
    CHECK(g(0) == doctest::Approx(0.75));
    CHECK(g(1) == doctest::Approx(-0.25));
    CHECK(t(0) == doctest::Approx(1.0833333 / 1.5));
    CHECK(t(1) == doctest::Approx(0.0833333 / 1.5));
    CHECK(t(2) == doctest::Approx(0.3333333 / 1.5));
    CHECK(t.lpNorm<1>() == doctest::Approx(1.0));

    // Ablation: no gradient normalisation -> raw gradient with alpha 0.5, then Eq. 6.
    opt.normalize_gradient = false;
    opt.alpha = 0.5;
    t = theta;
    irl_update(t, grad, opt);
    // theta + 0.5*(3,-1,0) = (1.83333, -0.16667, 0.33333); L1 = 2.33333
    CHECK(t(0) == doctest::Approx(1.8333333 / 2.3333333));
    CHECK(t(1) == doctest::Approx(-0.1666667 / 2.3333333));

    // Ablation: no weight normalisation either -> plain gradient ascent.
    opt.normalize_weights = false;
    t = theta;
    irl_update(t, grad, opt);
    CHECK(t(0) == doctest::Approx(1.8333333));
    CHECK(t(1) == doctest::Approx(-0.1666667));
    CHECK(t(2) == doctest::Approx(0.3333333));
}

TEST_CASE("IRL update: a zero gradient leaves theta as it was (no division by zero)") {
    Eigen::VectorXd t = uniform_weights(2);
    irl_update(t, Eigen::VectorXd::Zero(2), irl_options{});
    CHECK(t(0) == doctest::Approx(0.5));
    CHECK(std::isfinite(t(1)));
}

TEST_CASE("episode accumulator closes per-world sums at done") {
    episode_feature_accumulator acc(1, 2);
    Eigen::MatrixXf phi(1, 2);
    phi << 1, 2;
    std::vector<std::uint8_t> none{0, 0}, first{1, 0}, both{1, 1};
    acc.add(phi, none);
    acc.add(phi, first);  // world 0 ends after 2 steps: sum 2
    acc.add(phi, both);   // world 0: 1 step sum 1; world 1: 3 steps sum 6
    REQUIRE(acc.num_completed() == 3);
    const auto s = acc.sums();
    CHECK(s(0, 0) == 2);
    CHECK(s(0, 1) == 1);
    CHECK(s(0, 2) == 6);
    CHECK(acc.lengths() == std::vector<int>{2, 1, 3});
    CHECK(acc.sums(1)(0, 0) == 6);
}
