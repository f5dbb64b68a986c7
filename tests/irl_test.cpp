#include <elemental/eval/episode_features.hpp>
#include <elemental/irl/algorithm1.hpp>
#include <elemental/irl/maxent.hpp>

#include <doctest/doctest.h>

#include <cmath>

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

TEST_CASE("Algorithm 1 by default is Eq. 5-6 exactly: a gradient within sampling noise is applied, not zeroed") {
    // Two demonstrations and two policy episodes of length 10; feature b's gap (0.1) lies well
    // within its sampling noise (demonstration standard error 1.0).
    Eigen::MatrixXd demo(2, 2), pol(2, 2);
    demo << 10, 12,  // feature a: counts 11
        4, 6;        // feature b: counts 5, standard error sd(4, 6) / sqrt(2) = 1
    pol << 8, 8,     // feature a: 8
        4.9, 4.9;    // feature b: 4.9
    const std::vector<int> len{10, 10};
    const Eigen::VectorXd sd = Eigen::VectorXd::Ones(2);
    irl_options opt;
    CHECK_FALSE(opt.noise_floor);
    maxent_irl irl(opt, demo, len, sd);
    CHECK(irl.match_floor().cwiseAbs().maxCoeff() == 0.0);
    const auto& r = irl.step(pol, len);
    // Eq. 4: (3, 0.1); Eq. 5: / 3.1; theta = (0.5, 0.5) + g = (1.467742, 0.532258); Eq. 6: / 2.
    CHECK(r.gradient(0) == doctest::Approx(3.0));
    CHECK(r.gradient(1) == doctest::Approx(0.1));
    CHECK(r.applied(0) == doctest::Approx(3.0 / 3.1));
    CHECK(r.applied(1) == doctest::Approx(0.1 / 3.1));
    CHECK(r.theta(0) == doctest::Approx((0.5 + 3.0 / 3.1) / 2.0));
    CHECK(r.theta(1) == doctest::Approx((0.5 + 0.1 / 3.1) / 2.0));

    // The noise floor, an option of ours: feature b's component is zeroed before Eq. 5.
    opt.noise_floor = true;
    maxent_irl floored(opt, demo, len, sd);
    const auto& f = floored.step(pol, len);
    CHECK(f.applied(0) == doctest::Approx(1.0));
    CHECK(f.applied(1) == 0.0);
    CHECK(f.theta(0) == doctest::Approx(0.75));
    CHECK(f.theta(1) == doctest::Approx(0.25));
}

TEST_CASE("IRL update: a zero gradient leaves theta as it was (no division by zero)") {
    Eigen::VectorXd t = uniform_weights(2);
    irl_update(t, Eigen::VectorXd::Zero(2), irl_options{});
    CHECK(t(0) == doctest::Approx(0.5));
    CHECK(std::isfinite(t(1)));
}

TEST_CASE("feature count standard errors against hand-computed values") {
    Eigen::MatrixXd sums(2, 3);
    sums << 10, 20, 30,  // feature a: mean 20, sample variance 100 -> se sqrt(100 / 3)
        4, 4, 4;          // feature b: no spread
    const std::vector<int> len{10, 10, 20};
    const auto se = feature_count_stderr(sums, len, feature_count_mode::trajectory_sum);
    CHECK(se(0) == doctest::Approx(std::sqrt(100.0 / 3.0)));
    CHECK(se(1) == doctest::Approx(0.0));
    // Per-step means: a = (1, 2, 1.5): mean 1.5, sample variance 0.25 -> se sqrt(0.25 / 3).
    const auto sm = feature_count_stderr(sums, len, feature_count_mode::step_mean);
    CHECK(sm(0) == doctest::Approx(std::sqrt(0.25 / 3.0)));
    // One trajectory: no spread can be measured.
    CHECK(feature_count_stderr(sums.leftCols(1), {10}, feature_count_mode::trajectory_sum).isZero());
}

TEST_CASE("significant gradient: components within noise are zeroed, so a matched feature keeps its weight") {
    Eigen::VectorXd grad(3), se_demo(3), se_pol(3);
    grad << 3.0, -0.5, 1.0;
    se_demo << 0.3, 0.3, 0.0;
    se_pol << 0.4, 0.4, 0.6;  // combined se 0.5, 0.5, 0.6
    const auto g = significant_gradient(grad, se_demo, se_pol, 2.0);
    CHECK(g(0) == 3.0);  // 3 > 2 x 0.5
    CHECK(g(1) == 0.0);  // 0.5 <= 1.0
    CHECK(g(2) == 0.0);  // 1.0 <= 1.2
    CHECK(significant_gradient(grad, se_demo, se_pol, 0.0) == grad);  // z = 0: the paper's update
    // A match floor: gaps resolved by the samples but smaller than the floor count as matched.
    Eigen::VectorXd floor(3);
    floor << 3.5, 0.1, 0.1;
    const auto f = significant_gradient(grad, se_demo, se_pol, 0.0, floor);
    CHECK(f(0) == 0.0);   // 3 < 3.5
    CHECK(f(1) == -0.5);  // 0.5 >= 0.1
    CHECK(f(2) == 1.0);

    // Through the update: only feature 0 moves; with everything in noise theta stays put.
    Eigen::VectorXd t = uniform_weights(3);
    irl_update(t, g, irl_options{});
    CHECK(t(0) > t(1));
    CHECK(t(1) == doctest::Approx(t(2)));
    Eigen::VectorXd u = uniform_weights(3);
    irl_update(u, significant_gradient(grad, se_demo, se_pol, 10.0), irl_options{});
    CHECK(u == uniform_weights(3));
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
