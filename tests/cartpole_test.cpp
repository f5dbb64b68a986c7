#include <elemental/sim/vec_env.hpp>
#include <tasks/cartpole/cartpole.hpp>

#include <doctest/doctest.h>

using namespace elemental;
using cartpole_env = vec_env<tasks::cartpole>;

TEST_CASE("spec and observation source cut from the header") {
    cartpole_env env({}, {.num_envs = 2, .threads = 1, .seed = 3});
    CHECK(env.spec().obs_dim == 4);
    CHECK(env.spec().act_dim == 1);
    CHECK(env.spec().layout.size() == 4);
    const auto src = std::string(env.observation_source());
    CHECK(src.find("obs_buf[2] = static_cast<float>(body_->getJointPos(1));") != std::string::npos);
    CHECK(src.find("elemental:observation") == std::string::npos);
}

TEST_CASE("initial state in the reference ranges, and a zero action lets the pole fall") {
    cartpole_env env({}, {.num_envs = 64, .threads = 2, .seed = 7});
    const auto& obs = env.reset();
    CHECK(obs.row(0).cwiseAbs().maxCoeff() <= 0.1f);
    CHECK(obs.row(3).cwiseAbs().maxCoeff() <= 0.25f);
    Eigen::MatrixXf a = Eigen::MatrixXf::Zero(1, 64);
    int ended = 0;
    double len_sum = 0;
    for (int t = 0; t < 499; ++t) {
        const auto& b = env.step(a);
        for (int i = 0; i < 64; ++i)
            if (b.done[i]) {
                ++ended;
                len_sum += b.episode_length[i];
                CHECK(b.reward[i] == doctest::Approx(-2.0));
                CHECK(std::abs(b.next_obs(2, i)) > M_PI / 2 - 0.2);
                CHECK(std::abs(b.obs(2, i)) <= 0.1f); // post-reset observation
            }
        if (ended >= 64) break;
    }
    CHECK(ended >= 64);
    MESSAGE("mean length with zero action: " << len_sum / ended);
    CHECK(len_sum / ended < 200);
}

TEST_CASE("pushing right moves the cart right") {
    cartpole_env env({}, {.num_envs = 1, .threads = 1, .seed = 1});
    env.reset();
    const float x0 = env.last().obs(0, 0);
    Eigen::MatrixXf a = Eigen::MatrixXf::Constant(1, 1, 0.2f);
    for (int t = 0; t < 5; ++t) env.step(a);
    CHECK(env.last().next_obs(0, 0) > x0 + 0.01f);
    CHECK(env.last().next_obs(1, 0) > 0.5f);
}

TEST_CASE("same seed gives identical trajectories whatever the thread count") {
    auto run = [](int threads) {
        cartpole_env env({}, {.num_envs = 33, .threads = threads, .seed = 11});
        env.reset();
        Eigen::MatrixXf a(1, 33);
        rng g(5);
        Eigen::MatrixXf acc = Eigen::MatrixXf::Zero(4, 33);
        for (int t = 0; t < 300; ++t) {
            for (int i = 0; i < 33; ++i) a(0, i) = uniform(g, -1, 1);
            acc += env.step(a).obs;
        }
        return acc;
    };
    const auto a1 = run(1), a2 = run(2);
    CHECK((a1 - a2).cwiseAbs().maxCoeff() == 0.0f);
}

TEST_CASE("timeouts are flagged apart from failures") {
    tasks::cartpole_config cfg;
    cfg.max_episode_length = 10;
    cartpole_env env(cfg, {.num_envs = 8, .threads = 1, .seed = 2});
    env.reset();
    Eigen::MatrixXf a = Eigen::MatrixXf::Zero(1, 8);
    for (int t = 0; t < 8; ++t) {
        const auto& b = env.step(a);
        for (int i = 0; i < 8; ++i) CHECK_FALSE(b.done[i]);
    }
    const auto& b = env.step(a);
    for (int i = 0; i < 8; ++i) {
        CHECK(b.done[i]);
        CHECK(b.timeout[i]);
        CHECK(b.episode_length[i] == 9);
    }
}

TEST_CASE("bad config names the key and the value") {
    json j = {{"reset_dist", -1.0}};
    CHECK_THROWS_WITH(tasks::cartpole_config::from_json(j),
                      doctest::Contains("[elemental.config.range] task.reset_dist = -1.0 is outside"));
    json k = {{"reset_distance", 3.0}};
    CHECK_THROWS_WITH(tasks::cartpole_config::from_json(k),
                      doctest::Contains("[elemental.config.unknown_key] task.reset_distance"));
}
