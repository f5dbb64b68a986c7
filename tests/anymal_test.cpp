// Anymal: spec and layout (the reference's indices), the collapsed model's masses and joint
// frames, reset ranges and commands, the reward on hand-computed states, both contact resets and
// the timeout, determinism across runs and thread counts, physics sanity (standing under PD holds
// the base height; with zero gains it collapses and resets), random calibration.
#include <elemental/sim/vec_env.hpp>
#include <elemental/util/config.hpp>
#include <elemental/util/error.hpp>
#include <tasks/anymal/anymal.hpp>

#include <doctest/doctest.h>

#include "same_steps.hpp"

#include <array>
#include <cmath>

using namespace elemental;
using tasks::anymal;
using anymal_env = vec_env<anymal>;

namespace {

std::array<float, 48> observe(const anymal& w) {
    std::array<float, 48> o{};
    w.observe(o.data());
    return o;
}

std::array<double, 12> default_angles() { return tasks::anymal_config{}.default_angles; }

} // namespace

TEST_CASE("spec: 48 observations in IsaacGym's order, 12 actions, the observation source cut from the header") {
    const auto spec = anymal::make_spec({});
    CHECK(spec.name == "anymal");
    CHECK(spec.description == "to make the quadruped follow randomly chosen x,y, and yaw target velocities");
    CHECK(spec.obs_dim == 48);
    CHECK(spec.act_dim == 12);
    CHECK(spec.max_episode_length == 2500);
    CHECK(spec.control_dt == doctest::Approx(0.02));
    CHECK(spec.substeps == 2);
    CHECK(spec.success == success_kind::mean_per_step);
    CHECK(spec.visual == visual_demo_kind::superimposed);
    const std::vector<std::pair<std::string, std::pair<int, int>>> expect = {
        {"base_linear_velocity", {0, 3}}, {"base_angular_velocity", {3, 6}}, {"projected_gravity", {6, 9}},
        {"commands", {9, 12}},            {"joint_positions", {12, 24}},     {"joint_velocities", {24, 36}},
        {"actions", {36, 48}}};
    REQUIRE(spec.layout.size() == expect.size());
    for (std::size_t k = 0; k < expect.size(); ++k) {
        CHECK(spec.layout[k].name == expect[k].first);
        CHECK(spec.layout[k].begin == expect[k].second.first);
        CHECK(spec.layout[k].end == expect[k].second.second);
        CHECK_FALSE(spec.layout[k].meaning.empty());
    }
    const std::string src(anymal::observation_source());
    CHECK(src.find("void observe(float* obs_buf) const") != std::string::npos);
    CHECK(src.find("projected_gravity") != std::string::npos);
    CHECK(src.find("commands_scale") != std::string::npos);
    CHECK(src.find("elemental:observation") == std::string::npos);
}

TEST_CASE("config: reference defaults, bad values name the key") {
    const auto c = tasks::anymal_config::from_json(json::object());
    CHECK(c.kp == 85.0);
    CHECK(c.kd == 2.0);
    CHECK(c.action_scale == 0.5);
    CHECK(c.torque_reward_scale == -0.000025);
    CHECK(c.default_angles[1] == 0.4);
    CHECK(c.default_angles[4] == -0.4);
    CHECK(c.default_angles[8] == -0.8);
    CHECK_THROWS_WITH_AS(tasks::anymal_config::from_json(json{{"kp", -1}}), doctest::Contains("task.kp"), config_error);
    CHECK_THROWS_WITH_AS(tasks::anymal_config::from_json(json{{"command_x_low", 1.0}, {"command_x_high", 0.5}}),
                         doctest::Contains("command_x_low"), config_error);
    CHECK_THROWS_AS(tasks::anymal_config::from_json(json{{"stiffness", 1}}), config_error);
}

TEST_CASE("model: robots.md's collapsed masses, joint anchors, axes and feet where the URDF puts them") {
    const tasks::anymal_config cfg;
    anymal w(cfg, anymal::make_spec(cfg));
    CHECK(w.total_mass() == doctest::Approx(52.135).epsilon(1e-4));
    CHECK(w.body().getBaseMass() == doctest::Approx(26.3732));
    CHECK(w.body().getLinkMass(anymal::link(0, 1)) == doctest::Approx(3.071));
    CHECK(w.body().getLinkMass(anymal::link(3, 2)) == doctest::Approx(0.58842));
    // The zero pose with the base origin at (0, 0, 0.62): feet at x +-0.44775, y +-0.30116, z -0.60047.
    std::array<double, 12> zero{};
    w.set_state(btVector3(0, 0, 0.62), btQuaternion::getIdentity(), zero);
    CHECK(w.base_origin().z() == doctest::Approx(0.62));
    const int sx[4] = {1, -1, 1, -1}, sy[4] = {1, 1, -1, -1};
    for (int leg = 0; leg < 4; ++leg) {
        CAPTURE(leg);
        const btVector3 f = w.foot_position(leg);
        CHECK(f.x() == doctest::Approx(sx[leg] * 0.44775).epsilon(1e-6));
        CHECK(f.y() == doctest::Approx(sy[leg] * 0.30116).epsilon(1e-6));
        CHECK(f.z() == doctest::Approx(0.62 - 0.60047).epsilon(1e-6));
    }
    // A positive HFE angle swings the leg backward (robots.md 5.2): about +y through the HFE anchor.
    std::array<double, 12> q = zero;
    q[1] = 0.5; // LF_HFE
    w.set_state(btVector3(0, 0, 0.62), btQuaternion::getIdentity(), q);
    const btVector3 f = w.foot_position(0);
    const double dx = 0.44775 - 0.3598, dz = -0.60047;
    CHECK(f.x() == doctest::Approx(0.3598 + dx * std::cos(0.5) + dz * std::sin(0.5)).epsilon(1e-6));
    CHECK(f.z() == doctest::Approx(0.62 - dx * std::sin(0.5) + dz * std::cos(0.5)).epsilon(1e-6));
    CHECK(f.y() == doctest::Approx(0.30116).epsilon(1e-6));
}

TEST_CASE("reset: base at 0.62 m level and at rest, joints at default x [0.5, 1.5], commands in range") {
    anymal_env env({}, {.num_envs = 32, .threads = 1, .seed = 2});
    const Eigen::MatrixXf obs = env.reset();
    const auto d = default_angles();
    double cmd_x_spread = 0;
    for (int i = 0; i < 32; ++i) {
        const auto& w = env.world(i);
        CHECK(w.base_origin().z() == doctest::Approx(0.62));
        for (int k = 0; k < 6; ++k) CHECK(obs(k, i) == doctest::Approx(0.0).epsilon(1e-6));
        CHECK(obs(6, i) == doctest::Approx(0.0).epsilon(1e-6));
        CHECK(obs(8, i) == doctest::Approx(-1.0));
        CHECK(std::abs(obs(9, i)) <= 4.0f); // cmd_x U(-2, 2) x 2
        CHECK(std::abs(obs(10, i)) <= 2.0f); // cmd_y U(-1, 1) x 2
        CHECK(std::abs(obs(11, i)) <= 0.25f); // yaw U(-1, 1) x 0.25
        CHECK(obs(9, i) == doctest::Approx(2.0 * w.commands()[0]));
        cmd_x_spread = std::max(cmd_x_spread, std::abs(w.commands()[0]));
        for (int j = 0; j < 12; ++j) {
            CAPTURE(j);
            const double q = w.body().getJointPos(j);
            CHECK(q / d[j] >= 0.5 - 1e-6);
            CHECK(q / d[j] <= 1.5 + 1e-6);
            CHECK(obs(12 + j, i) == doctest::Approx(q - d[j]).epsilon(1e-5));
            CHECK(std::abs(obs(24 + j, i)) <= 0.1f * 0.05f + 1e-7f);
            CHECK(obs(36 + j, i) == 0.0f);
        }
    }
    CHECK(cmd_x_spread > 1.0); // the commands do vary
}

TEST_CASE("reward: exp tracking terms and the torque penalty on hand-computed states, clipped at 0") {
    const tasks::anymal_config cfg;
    anymal w(cfg, anymal::make_spec(cfg));
    const std::array<double, 12> no_torque{};
    // Perfect tracking, no torque: (1.0 + 0.5) x dt.
    auto t = w.reward_terms({1.0, -0.5, 0.3}, {1.0, -0.5}, 0.3, no_torque);
    CHECK(t.lin_vel_error == 0.0);
    CHECK(t.ang_vel_error == 0.0);
    CHECK(t.total == doctest::Approx(1.5 * 0.02));
    // 0.5 m/s off in x, 0.5 rad/s off in yaw: exp(-1) each; torques 10 N m on every joint.
    std::array<double, 12> tau;
    tau.fill(10.0);
    t = w.reward_terms({1.0, 0.0, 0.0}, {0.5, 0.0}, 0.5, tau);
    CHECK(t.lin_vel_error == doctest::Approx(0.25));
    CHECK(t.ang_vel_error == doctest::Approx(0.25));
    CHECK(t.lin_vel_xy == doctest::Approx(std::exp(-1.0) * 0.02));
    CHECK(t.ang_vel_z == doctest::Approx(std::exp(-1.0) * 0.5 * 0.02));
    CHECK(t.torque == doctest::Approx(-12 * 100 * 2.5e-5 * 0.02));
    CHECK(t.total == doctest::Approx(1.5 * std::exp(-1.0) * 0.02 - 12 * 100 * 2.5e-5 * 0.02));
    // Far off and 80 N m everywhere: the sum is negative, the reward 0.
    tau.fill(80.0);
    t = w.reward_terms({2.0, 1.0, 1.0}, {-2.0, -1.0}, -1.0, tau);
    CHECK(t.lin_vel_xy + t.ang_vel_z + t.torque < 0.0);
    CHECK(t.total == 0.0);
    // evaluate on the world's state: standing still under a command (1, 0, 0) reads error 1.
    std::array<double, 12> q = default_angles();
    w.set_state(btVector3(0, 0, 0.62), btQuaternion::getIdentity(), q);
    w.set_commands({1.0, 0.0, 0.0});
    float r = 0, s = 0;
    CHECK_FALSE(w.evaluate(nullptr, nullptr, r, s));
    CHECK(s == doctest::Approx(-1.0));
    CHECK(r == doctest::Approx(std::exp(-4.0) * 0.02 + 0.5 * 0.02));
}

TEST_CASE("termination: the base on the ground, a thigh on the ground, and the 2500-step timeout") {
    const tasks::anymal_config cfg;
    const std::array<float, 12> zero_action{};
    float r = 0, s = 0;
    auto steps_until_done = [&](anymal& w, int limit) {
        int n = 0;
        for (bool done = false; !done && n < limit; ++n) {
            w.step(zero_action.data());
            done = w.evaluate(nullptr, zero_action.data(), r, s);
        }
        return n;
    };
    {
        // Upside down 0.3 m up: the base lands on its back.
        anymal w(cfg, anymal::make_spec(cfg));
        w.set_state(btVector3(0, 0, 0.3), btQuaternion(btVector3(1, 0, 0), M_PI), default_angles());
        CHECK(steps_until_done(w, 100) < 100);
        CHECK(w.base_contact_force() > 1.0);
    }
    {
        // Rolled 90 deg onto its left side, low: a left thigh touches first.
        anymal w(cfg, anymal::make_spec(cfg));
        w.set_state(btVector3(0, 0, 0.35), btQuaternion(btVector3(1, 0, 0), M_PI / 2), default_angles());
        CHECK(steps_until_done(w, 100) < 100);
        CHECK(w.knee_contact_force() > 1.0);
    }
    {
        // Standing on its feet: no contact reset within 1 s.
        anymal w(cfg, anymal::make_spec(cfg));
        w.set_state(btVector3(0, 0, 0.62), btQuaternion::getIdentity(), default_angles());
        CHECK(steps_until_done(w, 50) == 50);
        CHECK(w.base_contact_force() == 0.0);
        CHECK(w.knee_contact_force() == 0.0);
    }
    {
        // The timeout, shortened to 40 steps: standing still, the episode ends at step 39.
        const auto short_cfg = tasks::anymal_config::from_json(json{{"max_episode_length", 40}});
        anymal_env env(short_cfg, {.num_envs = 2, .threads = 1, .seed = 1});
        env.reset();
        const Eigen::MatrixXf a = Eigen::MatrixXf::Zero(12, 2);
        for (int t = 1; t < 39; ++t) {
            const auto& b = env.step(a);
            for (int i = 0; i < 2; ++i) REQUIRE_FALSE(b.done[static_cast<std::size_t>(i)]);
        }
        const auto& b = env.step(a);
        for (int i = 0; i < 2; ++i) {
            CHECK(b.timeout[static_cast<std::size_t>(i)]);
            CHECK(b.episode_length[static_cast<std::size_t>(i)] == 39);
        }
    }
}

TEST_CASE("physics: standing at the default angles under PD holds the base height within 2 cm for 2 s") {
    const tasks::anymal_config cfg;
    anymal w(cfg, anymal::make_spec(cfg));
    w.set_state(btVector3(0, 0, 0.62), btQuaternion::getIdentity(), default_angles());
    const std::array<float, 12> zero{};
    for (int t = 0; t < 50; ++t) w.step(zero.data()); // 1 s: the drop from 0.62 m onto the feet rings out
    const double settled = w.base_origin().z();
    MESSAGE("settled base height " << settled << " m");
    // The legs at the default angles put the base origin 0.549 m above the ground (feet 3 cm
    // spheres); the 85 N m/rad drives sag under the 52 kg body, but by centimetres.
    CHECK(settled > 0.45);
    CHECK(settled < 0.56);
    double lo = settled, hi = settled, drift = 0;
    for (int t = 0; t < 100; ++t) {
        w.step(zero.data());
        lo = std::min(lo, w.base_origin().z());
        hi = std::max(hi, w.base_origin().z());
        drift = std::max(drift, std::hypot(w.base_origin().x(), w.base_origin().y()));
        float r = 0, s = 0;
        REQUIRE_FALSE(w.evaluate(nullptr, zero.data(), r, s));
    }
    CHECK(hi - settled < 0.02);
    CHECK(settled - lo < 0.02);
    CHECK(drift < 0.02);
    // Level: projected gravity stays (0, 0, -1).
    const auto o = observe(w);
    CHECK(o[8] == doctest::Approx(-1.0).epsilon(1e-3));
    // The knees carry the weight: KFE torques of the PD hold ~ 10-30 N m, as a 52 kg robot needs.
    for (int leg = 0; leg < 4; ++leg) {
        const double tau = std::abs(w.torques()[static_cast<std::size_t>(anymal::link(leg, 2))]);
        CHECK(tau > 5.0);
        CHECK(tau < 40.0);
    }
}

TEST_CASE("physics: with zero PD gains the robot collapses and the episode resets") {
    const auto cfg = tasks::anymal_config::from_json(json{{"kp", 0.0}, {"kd", 0.0}});
    anymal w(cfg, anymal::make_spec(cfg));
    w.set_state(btVector3(0, 0, 0.62), btQuaternion::getIdentity(), default_angles());
    const std::array<float, 12> zero{};
    int steps = 0;
    float r = 0, s = 0;
    for (bool done = false; !done && steps < 150; ++steps) {
        w.step(zero.data());
        done = w.evaluate(nullptr, zero.data(), r, s);
    }
    MESSAGE("collapsed after " << steps << " steps, base height " << w.base_origin().z());
    CHECK(steps < 150);
    CHECK(w.base_origin().z() < 0.4);
    CHECK((w.base_contact_force() > 1.0 || w.knee_contact_force() > 1.0));
    // Through vec_env: done, and the world is back at 0.62 m.
    anymal_env env(cfg, {.num_envs = 1, .threads = 1, .seed = 4});
    env.reset();
    const Eigen::MatrixXf a = Eigen::MatrixXf::Zero(12, 1);
    bool ended = false;
    for (int t = 0; t < 150 && !ended; ++t) ended = env.step(a).done[0] && !env.last().timeout[0];
    CHECK(ended);
    CHECK(env.world(0).base_origin().z() == doctest::Approx(0.62));
}

TEST_CASE("determinism: same seed, same trajectory, and 1 and 2 threads agree") {
    auto run = [](int threads) {
        anymal_env env({}, {.num_envs = 4, .threads = threads, .seed = 7});
        env.reset();
        rng g(11);
        Eigen::MatrixXf a(12, 4);
        Eigen::MatrixXf last;
        double reward = 0;
        for (int t = 0; t < 60; ++t) {
            for (int i = 0; i < a.size(); ++i) a.data()[i] = uniform(g, -1, 1);
            const auto& b = env.step(a);
            reward += b.reward.sum();
            last = b.obs;
        }
        return std::make_pair(last, reward);
    };
    const auto a = run(1), b = run(1), c = run(2);
    CHECK(a.first == b.first);
    CHECK(a.second == b.second);
    CHECK(a.first == c.first);
    CHECK(a.second == c.second);
}

TEST_CASE("lean collision: the same steps to the bit as stepSimulation's full collision detection") {
    tasks::anymal_config lean, full;
    full.lean_collision = false;
    // Large random targets: the robot stumbles, its thighs and base hit the ground, episodes restart.
    const auto r = testing::same_steps<anymal>(lean, full, 4, 5, 300, [](rng& g) { return uniform(g, -3.0f, 3.0f); });
    CHECK(r.differing == 0);
    CHECK(r.dones > 0);
    CHECK_FALSE(tasks::anymal_config::from_json({{"lean_collision", false}}).lean_collision);
}

TEST_CASE("calibration: a uniform-random policy's success near the paper's Random row (-2.45)") {
    anymal_env env({}, {.num_envs = 32, .threads = 2, .seed = 42});
    env.reset();
    rng g(42);
    Eigen::MatrixXf a(12, 32);
    double success = 0;
    const int steps = 200;
    for (int t = 0; t < steps; ++t) {
        for (int i = 0; i < a.size(); ++i) a.data()[i] = uniform(g, -1, 1);
        success += env.step(a).success.mean();
    }
    success /= steps;
    MESSAGE("random policy: minus the velocity-tracking error " << success << " (paper: -2.45)");
    // A robot that tracks nothing scores -(E cmd_x^2 + E cmd_y^2 + E yaw^2) = -(4/3 + 1/3 + 1/3) = -2;
    // random flailing adds its own velocities.
    CHECK(success < -1.96);
    CHECK(success > -2.94); // within 20% of -2.45
    CHECK(env.last().blowups == 0);
}

TEST_CASE("sparse solver iterations: the same steps to the bit as Bullet's iterations") {
    // Stumbling steps: feet, knees and the base on the ground.
    testing::check_sparse_solve<tasks::anymal>(4, 5, 300, [](rng& g) { return uniform(g, -3.0f, 3.0f); });
}
