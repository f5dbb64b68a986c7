// Quadcopter: spec and layout, masses, reset ranges, the reward on hand-computed states, the three
// termination conditions, thrust and joint-target integration, the drives (implicit against
// explicit PD), physics sanity (hover thrust holds altitude, free fall matches g, a yaw command
// turns the body the predicted way), determinism across runs and thread counts, random calibration.
#include <elemental/sim/vec_env.hpp>
#include <elemental/util/config.hpp>
#include <elemental/util/error.hpp>
#include <tasks/quadcopter/quadcopter.hpp>

#include <doctest/doctest.h>

#include <array>
#include <cmath>

using namespace elemental;
using tasks::quadcopter;
using quad_env = vec_env<quadcopter>;

namespace {

std::array<float, 21> observe(const quadcopter& w) {
    std::array<float, 21> o{};
    w.observe(o.data());
    return o;
}

/// One step that brings every thrust to `thrust` from 0 (thrust += 2 N x action per step).
void set_thrust(quadcopter& w, double thrust, std::array<float, 12> a = {}) {
    for (int k = 0; k < 4; ++k) a[static_cast<std::size_t>(8 + k)] = static_cast<float>((thrust - w.thrust(k)) / 2.0);
    w.step(a.data());
}

void hold(quadcopter& w, int steps) {
    const std::array<float, 12> zero{};
    for (int t = 0; t < steps; ++t) w.step(zero.data());
}

} // namespace

TEST_CASE("spec: 21 observations in IsaacGym's order, 12 actions, the observation source cut from the header") {
    const auto spec = quadcopter::make_spec({});
    CHECK(spec.name == "quadcopter");
    CHECK(spec.description == "to make the quadcopter reach and hover near a fixed position");
    CHECK(spec.obs_dim == 21);
    CHECK(spec.act_dim == 12);
    CHECK(spec.max_episode_length == 500);
    CHECK(spec.control_dt == doctest::Approx(0.01));
    CHECK(spec.substeps == 2);
    CHECK(spec.success == success_kind::mean_per_step);
    const std::vector<std::pair<std::string, std::pair<int, int>>> expect = {
        {"target_offset", {0, 3}},     {"orientation", {3, 7}},           {"linear_velocity", {7, 10}},
        {"angular_velocity", {10, 13}}, {"rotor_joint_positions", {13, 21}}};
    REQUIRE(spec.layout.size() == expect.size());
    for (std::size_t k = 0; k < expect.size(); ++k) {
        CHECK(spec.layout[k].name == expect[k].first);
        CHECK(spec.layout[k].begin == expect[k].second.first);
        CHECK(spec.layout[k].end == expect[k].second.second);
        CHECK_FALSE(spec.layout[k].meaning.empty());
    }
    const std::string src(quadcopter::observation_source());
    CHECK(src.find("void observe(float* obs_buf) const") != std::string::npos);
    CHECK(src.find("obs_buf[13 + j]") != std::string::npos);
    CHECK(src.find("elemental:observation") == std::string::npos);
}

TEST_CASE("config: reference defaults, bad values name the key") {
    const auto c = tasks::quadcopter_config::from_json(json::object());
    CHECK(c.kp == 1000.0);
    CHECK(c.max_thrust == 2.0);
    CHECK(c.dof_action_speed_scale == doctest::Approx(8 * M_PI));
    CHECK_THROWS_WITH_AS(tasks::quadcopter_config::from_json(json{{"max_thrust", -1}}), doctest::Contains("task.max_thrust"),
                         config_error);
    CHECK_THROWS_WITH_AS(tasks::quadcopter_config::from_json(json{{"reset_z_low", 1.0}, {"reset_z_high", 0.5}}),
                         doctest::Contains("reset_z_low"), config_error);
    CHECK_THROWS_AS(tasks::quadcopter_config::from_json(json{{"thrust", 1}}), config_error);
}

TEST_CASE("model: the reference's masses and rotor positions") {
    const tasks::quadcopter_config cfg;
    quadcopter w(cfg, quadcopter::make_spec(cfg));
    CHECK(w.total_mass() == doctest::Approx(0.25153).epsilon(1e-4));
    CHECK(w.body().getBaseMass() == doctest::Approx(0.047124).epsilon(1e-4));
    CHECK(w.body().getLinkMass(quadcopter::rotor_link(0)) == doctest::Approx(0.050265).epsilon(1e-4));
    std::array<double, 8> zero{};
    w.set_state(btVector3(0, 0, 1), zero);
    for (int k = 0; k < 4; ++k) {
        const btVector3 c = w.body().localPosToWorld(quadcopter::rotor_link(k), btVector3(0, 0, 0));
        const double phi = quadcopter::rotor_heading(k);
        CHECK(c.x() == doctest::Approx(0.145 * std::cos(phi)).epsilon(1e-6));
        CHECK(c.y() == doctest::Approx(0.145 * std::sin(phi)).epsilon(1e-6));
        CHECK(c.z() == doctest::Approx(1.0));
    }
}

TEST_CASE("reset: position, joint angles and rest within the reference's ranges, thrusts 0, targets at the joints") {
    quad_env env({}, {.num_envs = 64, .threads = 1, .seed = 2});
    const Eigen::MatrixXf obs = env.reset();
    for (int i = 0; i < 64; ++i) {
        // obs[0:3] = (target - pos) / 3 with target (0, 0, 1): x, y in [-1.5, 1.5], z in [0.8, 2.5].
        CHECK(std::abs(obs(0, i)) <= 0.5f + 1e-6f);
        CHECK(std::abs(obs(1, i)) <= 0.5f + 1e-6f);
        const double z = 1.0 - 3.0 * obs(2, i);
        CHECK(z >= 0.8 - 1e-5);
        CHECK(z <= 2.5 + 1e-5);
        CHECK(obs(3, i) == 0.0f); // level: quaternion (0, 0, 0, 1)
        CHECK(obs(4, i) == 0.0f);
        CHECK(obs(5, i) == 0.0f);
        CHECK(obs(6, i) == 1.0f);
        for (int k = 7; k < 13; ++k) CHECK(obs(k, i) == 0.0f);
        const auto& w = env.world(i);
        for (int j = 0; j < 8; ++j) {
            CHECK(std::abs(obs(13 + j, i)) <= 0.2f);
            CHECK(w.joint_target(j) == doctest::Approx(obs(13 + j, i)));
        }
        for (int k = 0; k < 4; ++k) CHECK(w.thrust(k) == 0.0);
    }
}

TEST_CASE("reward: pos + pos (up + spin) on hand-built observations") {
    const tasks::quadcopter_config cfg;
    quadcopter w(cfg, quadcopter::make_spec(cfg));
    std::array<float, 21> o{};
    o[6] = 1.0f; // level, at the target, not spinning
    auto t = w.reward_terms(o.data());
    CHECK(t.distance == 0.0);
    CHECK(t.total == doctest::Approx(3.0));
    float r = 0, s = 0;
    CHECK_FALSE(w.evaluate(o.data(), nullptr, r, s));
    CHECK(r == doctest::Approx(3.0));
    CHECK(s == 0.0f);
    // 1 m beside the target (obs = offset / 3), tilted 90 deg about x (up_z = 0), spinning at 2 rad/s.
    o[0] = static_cast<float>(1.0 / 3.0);
    o[3] = static_cast<float>(std::sin(M_PI / 4));
    o[6] = static_cast<float>(std::cos(M_PI / 4));
    o[12] = static_cast<float>(2.0 / M_PI);
    t = w.reward_terms(o.data());
    CHECK(t.distance == doctest::Approx(1.0));
    CHECK(t.position == doctest::Approx(0.5));
    CHECK(t.tilt == doctest::Approx(1.0).epsilon(1e-5));
    CHECK(t.up == doctest::Approx(0.5).epsilon(1e-5));
    CHECK(t.spin == doctest::Approx(0.2).epsilon(1e-5));
    CHECK(t.total == doctest::Approx(0.5 + 0.5 * (0.5 + 0.2)).epsilon(1e-5));
    CHECK_FALSE(w.evaluate(o.data(), nullptr, r, s));
    CHECK(s == doctest::Approx(-1.0));
    // Spin about x or y and the joint angles do not enter the reward.
    o[10] = 0.7f;
    o[11] = -0.4f;
    for (int j = 13; j < 21; ++j) o[static_cast<std::size_t>(j)] = 0.3f;
    CHECK(w.reward_terms(o.data()).total == doctest::Approx(t.total));
}

TEST_CASE("termination: farther than 3 m from the target, or below 0.3 m") {
    const tasks::quadcopter_config cfg;
    quadcopter w(cfg, quadcopter::make_spec(cfg));
    std::array<float, 21> o{};
    o[6] = 1.0f;
    float r = 0, s = 0;
    o[0] = static_cast<float>(2.99 / 3);
    CHECK_FALSE(w.evaluate(o.data(), nullptr, r, s));
    o[0] = static_cast<float>(3.01 / 3);
    CHECK(w.evaluate(o.data(), nullptr, r, s));
    o[0] = 0;
    o[2] = static_cast<float>((1.0 - 0.31) / 3); // z = 0.31
    CHECK_FALSE(w.evaluate(o.data(), nullptr, r, s));
    o[2] = static_cast<float>((1.0 - 0.29) / 3); // z = 0.29
    CHECK(w.evaluate(o.data(), nullptr, r, s));

    // With no thrust the quadcopter falls from 1 m and the episode ends as it passes 0.3 m.
    std::array<double, 8> zero{};
    w.set_state(btVector3(0, 0, 1), zero);
    int steps = 0;
    for (bool done = false; !done && steps < 100; ++steps) {
        hold(w, 1);
        const auto obs = observe(w);
        done = w.evaluate(obs.data(), nullptr, r, s);
    }
    CHECK(steps == doctest::Approx(38).epsilon(0.05)); // sqrt(2 x 0.7 / 9.81) = 0.378 s

    // Hovering, the episode times out at step 499.
    const auto long_cfg = tasks::quadcopter_config::from_json(json{{"reset_joint_range", 0.0}});
    quad_env env(long_cfg, {.num_envs = 2, .threads = 1, .seed = 1});
    env.reset();
    const double hover = env.world(0).total_mass() * 9.81 / 4;
    Eigen::MatrixXf a = Eigen::MatrixXf::Zero(12, 2);
    a.bottomRows(4).setConstant(static_cast<float>(hover / 2.0));
    env.step(a);
    a.setZero();
    for (int t = 2; t < 499; ++t) {
        const auto& b = env.step(a);
        for (int i = 0; i < 2; ++i) REQUIRE_FALSE(b.done[static_cast<std::size_t>(i)]);
    }
    const auto& b = env.step(a);
    for (int i = 0; i < 2; ++i) {
        CHECK(b.timeout[static_cast<std::size_t>(i)]);
        CHECK(b.episode_length[static_cast<std::size_t>(i)] == 499);
    }
}

TEST_CASE("actions: thrust moves 2 N per step and stays in [0, 2] N, joint targets 0.25 rad per step within +-30 deg") {
    const tasks::quadcopter_config cfg;
    quadcopter w(cfg, quadcopter::make_spec(cfg));
    std::array<double, 8> zero{};
    w.set_state(btVector3(0, 0, 1), zero);
    std::array<float, 12> a{};
    a[0] = 1.0f;
    a[1] = -0.5f;
    a[8] = 0.25f;
    a[9] = -1.0f;
    a[10] = 1.0f;
    w.step(a.data());
    CHECK(w.joint_target(0) == doctest::Approx(0.08 * M_PI));
    CHECK(w.joint_target(1) == doctest::Approx(-0.04 * M_PI));
    CHECK(w.thrust(0) == doctest::Approx(0.5));
    CHECK(w.thrust(1) == 0.0);
    CHECK(w.thrust(2) == doctest::Approx(2.0));
    w.step(a.data());
    w.step(a.data());
    CHECK(w.joint_target(0) == doctest::Approx(M_PI / 6));
    CHECK(w.thrust(0) == doctest::Approx(1.5));
    CHECK(w.thrust(2) == doctest::Approx(2.0));
    // The observation is the state: joint angles follow their targets within the step.
    const auto o = observe(w);
    CHECK(o[13] == doctest::Approx(M_PI / 6).epsilon(0.02));
}

TEST_CASE("physics: thrust equal to the weight holds altitude over 2 s") {
    const tasks::quadcopter_config cfg;
    quadcopter w(cfg, quadcopter::make_spec(cfg));
    std::array<double, 8> zero{};
    w.set_state(btVector3(0, 0, 1), zero);
    const double hover = w.total_mass() * 9.81 / 4;
    CHECK(hover == doctest::Approx(0.6169).epsilon(1e-3));
    set_thrust(w, hover);
    hold(w, 199);
    const btVector3 p = w.body().getBasePos();
    MESSAGE("hover: after 2 s at " << p.x() << " " << p.y() << " " << p.z());
    CHECK(std::abs(p.z() - 1.0) < 0.02);
    CHECK(std::hypot(p.x(), p.y()) < 0.02);
    CHECK(w.body().getBaseOmega().length() < 1e-3);
    // 10% more thrust climbs, 10% less sinks.
    quadcopter up(cfg, quadcopter::make_spec(cfg)), down(cfg, quadcopter::make_spec(cfg));
    up.set_state(btVector3(0, 0, 1), zero);
    down.set_state(btVector3(0, 0, 1), zero);
    set_thrust(up, 1.1 * hover);
    set_thrust(down, 0.9 * hover);
    hold(up, 99);
    hold(down, 99);
    // 0.1 g for 1 s: about 0.49 m.
    CHECK(up.body().getBasePos().z() - 1.0 == doctest::Approx(0.49).epsilon(0.05));
    CHECK(1.0 - down.body().getBasePos().z() == doctest::Approx(0.49).epsilon(0.05));
}

TEST_CASE("physics: with zero thrust the quadcopter falls at g") {
    const tasks::quadcopter_config cfg;
    quadcopter w(cfg, quadcopter::make_spec(cfg));
    std::array<double, 8> zero{};
    w.set_state(btVector3(0, 0, 2), zero);
    hold(w, 50);
    CHECK(w.body().getBaseVel().z() == doctest::Approx(-9.81 * 0.5).epsilon(1e-6));
    // Semi-implicit Euler over 100 substeps of 5 ms: z = 2 - g h^2 n (n + 1) / 2.
    CHECK(w.body().getBasePos().z() == doctest::Approx(2.0 - 9.81 * 25e-6 * 100 * 101 / 2).epsilon(1e-6));
    CHECK(w.body().getBasePos().z() == doctest::Approx(2.0 - 0.5 * 9.81 * 0.25).epsilon(0.02)); // and g t^2 / 2
}

TEST_CASE("physics: rolling every rotor the same way turns the body about z, the way r x F says") {
    const tasks::quadcopter_config cfg;
    quadcopter w(cfg, quadcopter::make_spec(cfg));
    std::array<double, 8> zero{};
    w.set_state(btVector3(0, 0, 1), zero);
    const double hover = w.total_mass() * 9.81 / 4;
    // Roll targets +0.126 rad: each disc normal tilts towards its arm's -y (tangential) axis, so
    // each thrust has a component -T sin(a) along the counter-clockwise tangent at radius 0.145 m:
    // a clockwise (negative) yaw torque 4 x 0.145 x T sin(a).
    std::array<float, 12> a{};
    for (int k = 0; k < 4; ++k) a[static_cast<std::size_t>(2 * k + 1)] = 0.5f;
    set_thrust(w, hover, a);
    const btVector3 n = w.body().localDirToWorld(quadcopter::rotor_link(0), btVector3(0, 0, 1));
    const double phi = quadcopter::rotor_heading(0);
    CHECK(n.dot(btVector3(-std::sin(phi), std::cos(phi), 0)) == doctest::Approx(-std::sin(0.04 * M_PI)).epsilon(0.02));
    hold(w, 20);
    const double wz = w.body().getBaseOmega().z();
    MESSAGE("yaw rate after 0.2 s: " << wz << " rad/s");
    CHECK(wz < -1.0);
    // And the opposite command turns it the other way.
    quadcopter v(cfg, quadcopter::make_spec(cfg));
    v.set_state(btVector3(0, 0, 1), zero);
    for (int k = 0; k < 4; ++k) a[static_cast<std::size_t>(2 * k + 1)] = -0.5f;
    set_thrust(v, hover, a);
    hold(v, 20);
    CHECK(v.body().getBaseOmega().z() == doctest::Approx(-wz).epsilon(1e-3));
}

TEST_CASE("drives: the implicit PD holds a joint at its target, the same spring as an explicit torque chatters") {
    tasks::quadcopter_config cfg;
    std::array<float, 12> a{};
    for (int j = 0; j < 8; ++j) a[static_cast<std::size_t>(j)] = 0.4f; // targets +0.1 rad
    auto worst_error = [&](const tasks::quadcopter_config& c) {
        quadcopter w(c, quadcopter::make_spec(c));
        std::array<double, 8> zero{};
        w.set_state(btVector3(0, 0, 1), zero);
        set_thrust(w, 0.6, a);
        double worst = 0;
        for (int t = 0; t < 20; ++t) {
            hold(w, 1);
            for (int j = 0; j < 8; ++j) worst = std::max(worst, std::abs(w.body().getJointPos(j) - w.joint_target(j)));
        }
        return worst;
    };
    const double implicit = worst_error(cfg);
    cfg.explicit_pd = true;
    const double explicit2 = worst_error(cfg);
    MESSAGE("largest |q - target| after the first step: implicit " << implicit << " rad, explicit (2 substeps) " << explicit2);
    CHECK(implicit < 0.01);
    CHECK(explicit2 > 0.1);
}

TEST_CASE("determinism: the same seed gives the same trajectory, at 1 and 2 threads") {
    auto run = [](int threads) {
        quad_env env({}, {.num_envs = 8, .threads = threads, .seed = 5});
        env.reset();
        rng g(9);
        Eigen::MatrixXf a(12, 8);
        for (int t = 0; t < 150; ++t) {
            for (int i = 0; i < a.size(); ++i) a.data()[i] = uniform(g, -1, 1);
            env.step(a);
        }
        return Eigen::MatrixXf(env.last().obs);
    };
    const Eigen::MatrixXf a = run(1), b = run(1), c = run(2);
    CHECK(a == b);
    CHECK(a == c);
}

TEST_CASE("calibration: uniform random actions end about where IsaacGym's do (paper: -1.63)") {
    quad_env env({}, {.num_envs = 64, .threads = 2, .seed = 1});
    env.reset();
    rng g(7);
    Eigen::MatrixXf a(12, 64);
    double sum = 0;
    const int steps = 300;
    for (int t = 0; t < steps; ++t) {
        for (int i = 0; i < a.size(); ++i) a.data()[i] = uniform(g, -1, 1);
        sum += env.step(a).success.mean();
    }
    const double success = sum / steps;
    MESSAGE("random policy: success " << success << ", blow-ups " << env.last().blowups);
    CHECK(success < -1.63 * 0.8);
    CHECK(success > -1.63 * 1.2);
    CHECK(env.last().blowups == 0);
}
