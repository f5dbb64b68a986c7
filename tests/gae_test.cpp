// GAE and the timeout bootstrap against a case computed by hand.
#include <elemental/rl/gae.hpp>

#include <doctest/doctest.h>

using namespace elemental;

TEST_CASE("GAE on two worlds x three steps: a failure, a timeout with bootstrap") {
    const float gamma = 0.9f, lambda = 0.8f;
    Eigen::MatrixXf rewards(2, 3), values(2, 3), dones(2, 3), adv(2, 3), ret(2, 3);
    Eigen::VectorXf last(2);
    // world 0: fails in step 1, a new episode runs on; world 1: times out in step 2.
    rewards << 1, 1, 1, /**/ 0, 2, 0;
    values << 0.5f, 0.6f, 0.7f, /**/ 1, 1, 1;
    dones << 0, 1, 0, /**/ 0, 0, 1;
    last << 0.8f, 5.0f;
    // step 2's timeout: r += gamma * V(terminal state) = 0.9 * 3
    Eigen::VectorXf r2 = rewards.col(2);
    Eigen::VectorXf terminal_v(2);
    terminal_v << 100.0f, 3.0f; // world 0 did not time out: its value must be ignored
    bootstrap_timeouts(r2, {0, 1}, terminal_v, gamma);
    CHECK(r2[0] == doctest::Approx(1.0));
    CHECK(r2[1] == doctest::Approx(2.7));
    rewards.col(2) = r2;
    compute_gae(rewards, values, last, dones, gamma, lambda, adv, ret);
    // world 0: A2 = 1 + .9*.8 - .7 = 1.02; A1 = 1 - .6 = 0.4 (done); A0 = 1 + .9*.6 - .5 + .72*.4 = 1.328
    CHECK(adv(0, 2) == doctest::Approx(1.02));
    CHECK(adv(0, 1) == doctest::Approx(0.4));
    CHECK(adv(0, 0) == doctest::Approx(1.328));
    // world 1: A2 = 2.7 - 1 = 1.7 (done: V after the rollout ignored); A1 = 2 + .9 - 1 + .72*1.7 = 3.124;
    // A0 = 0 + .9 - 1 + .72*3.124 = 2.14928
    CHECK(adv(1, 2) == doctest::Approx(1.7));
    CHECK(adv(1, 1) == doctest::Approx(3.124));
    CHECK(adv(1, 0) == doctest::Approx(2.14928));
    CHECK((ret - (adv + values)).cwiseAbs().maxCoeff() == 0.0f);
}

TEST_CASE("lambda = 1 and no dones gives discounted returns minus values, lambda = 0 gives TD errors") {
    const float gamma = 0.5f;
    Eigen::MatrixXf rewards(1, 3), values(1, 3), dones = Eigen::MatrixXf::Zero(1, 3), adv(1, 3), ret(1, 3);
    Eigen::VectorXf last(1);
    rewards << 1, 2, 4;
    values << 0.25f, -1, 2;
    last << 8;
    compute_gae(rewards, values, last, dones, gamma, 1.0f, adv, ret);
    CHECK(ret(0, 0) == doctest::Approx(1 + 0.5 * 2 + 0.25 * 4 + 0.125 * 8));
    CHECK(ret(0, 2) == doctest::Approx(4 + 0.5 * 8));
    compute_gae(rewards, values, last, dones, gamma, 0.0f, adv, ret);
    CHECK(adv(0, 0) == doctest::Approx(1 + 0.5 * -1 - 0.25));
    CHECK(adv(0, 1) == doctest::Approx(2 + 0.5 * 2 + 1));
}
