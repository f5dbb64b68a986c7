// BallBalance: spec and layout, the start pose against the reference's geometry, the reward on
// hand-computed states, the fall and timeout resets, the tray sensors, the knee drive (implicit
// against explicit PD), physics sanity (a centred ball stays, a tilted tray rolls it downhill),
// determinism across runs and thread counts.
#include <elemental/sim/vec_env.hpp>
#include <elemental/util/config.hpp>
#include <elemental/util/error.hpp>
#include <tasks/ballbalance/ballbalance.hpp>

#include <doctest/doctest.h>

#include "same_steps.hpp"

#include <array>
#include <cmath>
#include <cstdio>

using namespace elemental;
using tasks::ballbalance;
using bb_env = vec_env<ballbalance>;

namespace {

std::array<float, 24> observe(const ballbalance& w) {
    std::array<float, 24> o{};
    w.observe(o.data());
    return o;
}

tasks::ballbalance_config config_of(const json& j) { return tasks::ballbalance_config::from_json(j); }

/// Steps with zero actions for `steps` control steps (targets stay where they are).
void hold(ballbalance& w, int steps) {
    const std::array<float, 3> zero{};
    for (int t = 0; t < steps; ++t) w.step(zero.data());
}

} // namespace

TEST_CASE("spec: 24 observations in IsaacGym's order, 3 actions, the observation source cut from the header") {
    const auto spec = ballbalance::make_spec({});
    CHECK(spec.name == "ballbalance");
    CHECK(spec.description == "to keep the ball on the table top without falling");
    CHECK(spec.obs_dim == 24);
    CHECK(spec.act_dim == 3);
    CHECK(spec.max_episode_length == 500);
    CHECK(spec.control_dt == doctest::Approx(0.01));
    CHECK(spec.substeps == 2); // IsaacGym: 1 (see the header)
    CHECK(spec.success == success_kind::episode_length);
    CHECK(spec.visual == visual_demo_kind::keyframes);
    // ball_balance.py's comment: 0:3 dof positions, 3:6 velocities, 6:9 ball position, 9:12 ball
    // velocity, 12:15 sensor force, 15:18 / 18:21 / 21:24 sensor torques.
    const std::vector<std::pair<std::string, int>> expect = {
        {"knee_positions", 0},  {"knee_velocities", 3},  {"ball_position", 6},    {"ball_velocity", 9},
        {"sensor_forces_x", 12}, {"sensor_torques_x", 15}, {"sensor_torques_y", 18}, {"sensor_torques_z", 21}};
    REQUIRE(spec.layout.size() == expect.size());
    for (std::size_t k = 0; k < expect.size(); ++k) {
        CHECK(spec.layout[k].name == expect[k].first);
        CHECK(spec.layout[k].begin == expect[k].second);
        CHECK(spec.layout[k].end == expect[k].second + 3);
        CHECK_FALSE(spec.layout[k].meaning.empty());
    }
    const std::string src(ballbalance::observation_source());
    CHECK(src.find("void observe(float* obs_buf) const") != std::string::npos);
    CHECK(src.find("obs_buf[21 + leg]") != std::string::npos);
    CHECK(src.find("elemental:observation") == std::string::npos);
}

TEST_CASE("config: reference defaults, range errors name the key and the value") {
    const auto c = tasks::ballbalance_config::from_json(json::object());
    CHECK(c.kp == 4000.0);
    CHECK(c.kd == 100.0);
    CHECK(c.action_speed_scale == 20.0);
    CHECK_THROWS_WITH_AS(tasks::ballbalance_config::from_json(json{{"kp", -1}}),
                         doctest::Contains("task.kp"), config_error);
    CHECK_THROWS_WITH_AS(tasks::ballbalance_config::from_json(json{{"ball_min_dist", 0.4}, {"ball_max_dist", 0.3}}),
                         doctest::Contains("ball_min_dist"), config_error);
    CHECK_THROWS_AS(tasks::ballbalance_config::from_json(json{{"no_such_key", 1}}), config_error);
}

TEST_CASE("model: the reference's masses and start geometry, feet on their anchors") {
    const tasks::ballbalance_config cfg;
    ballbalance w(cfg, ballbalance::make_spec(cfg));
    CHECK(w.robot_mass() == doctest::Approx(4.4862).epsilon(1e-3));
    CHECK(w.ball().getBaseMass() == doctest::Approx(0.83776).epsilon(1e-4));
    CHECK(ballbalance::tray_height == doctest::Approx(0.559117).epsilon(1e-5));
    CHECK(w.foot_error() < 1e-9);
    for (int leg = 0; leg < 3; ++leg) {
        const double a = ballbalance::leg_angle(leg);
        // Knee hinge at radius 0.145442, tray-frame z -0.284558 (robots.md 3.3).
        const btVector3 knee = w.robot().localPosToWorld(2 * leg + 1, btVector3(0, 0, -0.18));
        CHECK(knee.x() == doctest::Approx(0.145442 * std::cos(a)).epsilon(1e-4));
        CHECK(knee.y() == doctest::Approx(0.145442 * std::sin(a)).epsilon(1e-4));
        CHECK(knee.z() == doctest::Approx(0.559117 - 0.284558).epsilon(1e-5));
        const btVector3 hip = w.robot().localPosToWorld(2 * leg, btVector3(0, 0, -0.18));
        CHECK(hip.z() == doctest::Approx(0.559117 - 0.03).epsilon(1e-6));
        CHECK(std::hypot(hip.x(), hip.y()) == doctest::Approx(0.4).epsilon(1e-6));
    }
}

TEST_CASE("physics: a ball at the centre of the level tray stays within a few mm for 2 s") {
    const tasks::ballbalance_config cfg;
    ballbalance w(cfg, ballbalance::make_spec(cfg));
    hold(w, 50); // let the robot settle under its own weight
    const double tray_top = w.robot().getBasePos().z() + 0.5 * ballbalance::tray_thickness;
    w.place_ball(btVector3(0, 0, tray_top + ballbalance::ball_radius), btVector3(0, 0, 0));
    double max_drift = 0;
    for (int t = 0; t < 200; ++t) {
        hold(w, 1);
        const btVector3 p = w.ball().getBasePos();
        max_drift = std::max(max_drift, std::hypot(p.x(), p.y()));
    }
    const btVector3 p = w.ball().getBasePos();
    MESSAGE("centred ball: max horizontal drift " << max_drift << " m, z " << p.z() << ", foot error " << w.foot_error());
    CHECK(max_drift < 0.003);
    CHECK(p.z() == doctest::Approx(tray_top + ballbalance::ball_radius).epsilon(0.01));
    CHECK(w.foot_error() < 1e-3);
}

TEST_CASE("physics: a tilted tray rolls the ball downhill, at about 5/7 g sin(tilt)") {
    const tasks::ballbalance_config cfg;
    ballbalance w(cfg, ballbalance::make_spec(cfg));
    // Raise knee 1's target: that leg's side moves, the tray tilts; hold it there.
    const std::array<float, 3> raise{1.0f, 0.0f, 0.0f};
    for (int t = 0; t < 2; ++t) w.step(raise.data());
    hold(w, 100);
    const btVector3 n = quatRotate(w.robot().getWorldToBaseRot().inverse(), btVector3(0, 0, 1));
    const double tilt = std::acos(std::clamp(n.z(), -1.0, 1.0));
    MESSAGE("knee 1 target " << w.knee_target(0) << " rad: tray tilt " << tilt << " rad, normal " << n.x() << " " << n.y());
    REQUIRE(tilt > 0.02);
    const btVector3 centre = w.robot().getBasePos();
    const btVector3 start = centre + n * (0.5 * ballbalance::tray_thickness + ballbalance::ball_radius + 1e-4);
    w.place_ball(start, btVector3(0, 0, 0));
    const double T = 0.3;
    hold(w, static_cast<int>(T / cfg.control_dt));
    const btVector3 moved = w.ball().getBasePos() - start;
    const btVector3 downhill = btVector3(n.x(), n.y(), 0).normalized();
    const double along = moved.x() * downhill.x() + moved.y() * downhill.y();
    const double across = std::abs(moved.x() * downhill.y() - moved.y() * downhill.x());
    const double expect = 0.5 * 5.0 / 7.0 * 9.81 * std::sin(tilt) * T * T;
    MESSAGE("ball moved " << along << " m downhill in " << T << " s (rolling without slip: " << expect << "), " << across << " across");
    CHECK(along > 0);
    CHECK(along == doctest::Approx(expect).epsilon(0.1));
    CHECK(across < 0.2 * along);
}

TEST_CASE("reset: the robot at its start pose, the ball dropped towards the centre within the reference's ranges") {
    bb_env env({}, {.num_envs = 64, .threads = 1, .seed = 11});
    const Eigen::MatrixXf obs = env.reset();
    for (int i = 0; i < 64; ++i) {
        for (int k = 0; k < 6; ++k) CHECK(obs(k, i) == 0.0f); // knees at 0, at rest
        for (int k = 12; k < 24; ++k) CHECK(obs(k, i) == 0.0f); // no reading before the first step
        const double x = obs(6, i), y = obs(7, i), z = obs(8, i);
        const double d = std::hypot(x, y);
        CHECK(d >= 0.001 - 1e-6);
        CHECK(d <= 0.5 + 1e-6);
        CHECK(z >= 1.0);
        CHECK(z <= 2.0);
        const double vx = obs(9, i), vy = obs(10, i);
        CHECK(obs(11, i) == doctest::Approx(-5.0));
        // Towards the centre, at most 5 m/s scaled by the distance.
        CHECK(vx * x + vy * y <= 1e-6);
        CHECK(std::hypot(vx, vy) <= 5.0 * (d - 0.001) / 0.499 + 1e-4);
        CHECK(std::abs(vx * y - vy * x) < 1e-4);
        const auto& w = env.world(i);
        for (int leg = 0; leg < 3; ++leg) CHECK(w.knee_target(leg) == 0.0);
        CHECK(w.robot().getBasePos().z() == doctest::Approx(ballbalance::tray_height));
    }
}

TEST_CASE("reward: 1 / (1 + distance to (0, 0, 0.7)) x 1 / (1 + ball speed), on hand-built observations") {
    const tasks::ballbalance_config cfg;
    ballbalance w(cfg, ballbalance::make_spec(cfg));
    std::array<float, 24> o{};
    float r = 0, s = 0;
    o[8] = 0.7f;
    CHECK_FALSE(w.evaluate(o.data(), nullptr, r, s));
    CHECK(r == doctest::Approx(1.0));
    o[6] = 0.3f;
    o[7] = 0.4f; // distance 0.5
    o[10] = 3.0f;
    o[11] = 4.0f; // speed 5
    CHECK_FALSE(w.evaluate(o.data(), nullptr, r, s));
    CHECK(r == doctest::Approx(1.0 / 1.5 / 6.0));
    o = {};
    o[8] = 0.7f + 2.0f; // 2 m above the target, at rest
    o[9] = 1.0f;        // 1 m/s
    CHECK(w.reward_of(o.data()) == doctest::Approx(1.0 / 3.0 / 2.0));
    // The knees, their speeds and the sensors do not enter the reward.
    for (int k : {0, 1, 2, 3, 4, 5, 12, 15, 18, 23}) o[static_cast<std::size_t>(k)] = 3.0f;
    CHECK(w.reward_of(o.data()) == doctest::Approx(1.0 / 3.0 / 2.0));
}

TEST_CASE("termination: the ball centre below 1.5 radii (0.15 m) ends the episode, a timeout at step 499") {
    const tasks::ballbalance_config cfg;
    ballbalance w(cfg, ballbalance::make_spec(cfg));
    std::array<float, 24> o{};
    float r = 0, s = 0;
    o[8] = 0.151f;
    CHECK_FALSE(w.evaluate(o.data(), nullptr, r, s));
    o[8] = 0.149f;
    CHECK(w.evaluate(o.data(), nullptr, r, s));
    // A ball beside the tray falls through z = 0.15 and ends the episode (no ground in the physics).
    w.place_ball(btVector3(1.0, 0.0, 0.6), btVector3(0, 0, 0));
    int steps = 0;
    for (bool done = false; !done && steps < 100; ++steps) {
        hold(w, 1);
        const auto obs = observe(w);
        done = w.evaluate(obs.data(), nullptr, r, s);
        REQUIRE(std::isfinite(r));
    }
    // Free fall from 0.6 m to 0.15 m takes sqrt(2 x 0.45 / 9.81) = 0.30 s = 30 control steps.
    CHECK(steps == doctest::Approx(31).epsilon(0.05));

    // A ball dropped at the centre with no horizontal speed stays: the episode times out at step 499.
    const auto still = config_of(json{{"ball_max_dist", 0.001}, {"ball_max_horizontal_speed", 0.0}});
    vec_env<ballbalance> env(still, {.num_envs = 4, .threads = 1, .seed = 3});
    env.reset();
    const Eigen::MatrixXf zero = Eigen::MatrixXf::Zero(3, 4);
    for (int t = 1; t < 499; ++t) {
        const auto& b = env.step(zero);
        for (int i = 0; i < 4; ++i) REQUIRE_FALSE(b.done[static_cast<std::size_t>(i)]);
    }
    const auto& b = env.step(zero);
    for (int i = 0; i < 4; ++i) {
        CHECK(b.done[static_cast<std::size_t>(i)]);
        CHECK(b.timeout[static_cast<std::size_t>(i)]);
        CHECK(b.episode_length[static_cast<std::size_t>(i)] == 499);
        CHECK(b.next_obs(8, i) == doctest::Approx(0.669).epsilon(0.003)); // still resting on the tray
        CHECK(b.reward(i) > 0.95f);
    }
    CHECK(b.blowups == 0);
}

TEST_CASE("actions: knee targets move 0.2 rad per step at full action and stop at the knee limits") {
    const tasks::ballbalance_config cfg;
    ballbalance w(cfg, ballbalance::make_spec(cfg));
    const std::array<float, 3> a{1.0f, -1.0f, 0.5f};
    w.step(a.data());
    CHECK(w.knee_target(0) == doctest::Approx(0.2));
    CHECK(w.knee_target(1) == doctest::Approx(-0.2));
    CHECK(w.knee_target(2) == doctest::Approx(0.1));
    for (int t = 0; t < 10; ++t) w.step(a.data());
    CHECK(w.knee_target(0) == doctest::Approx(90.0 * M_PI / 180.0));
    CHECK(w.knee_target(1) == doctest::Approx(-70.0 * M_PI / 180.0));
    CHECK(w.knee_target(2) == doctest::Approx(1.1));
}

TEST_CASE("knee drive: the implicit PD holds and tracks a target, the same gains as an explicit torque explode") {
    tasks::ballbalance_config cfg;
    ballbalance w(cfg, ballbalance::make_spec(cfg));
    w.place_ball(btVector3(5, 0, -5), btVector3(0, 0, 0)); // out of the way
    // All knees to +0.2 rad: the tray moves straight up or down, the drives track the target.
    const std::array<float, 3> up{1.0f, 1.0f, 1.0f};
    w.step(up.data());
    hold(w, 49);
    for (int leg = 0; leg < 3; ++leg) {
        CHECK(w.robot().getJointPos(2 * leg + 1) == doctest::Approx(0.2).epsilon(0.02));
        CHECK(std::abs(w.robot().getJointVel(2 * leg + 1)) < 1e-3);
    }
    CHECK(w.foot_error() < 1e-4);
    // Explicit kp (target - q) - kd qdot at one or two substeps of the 0.01 s step: a blow-up.
    for (int substeps : {1, 2}) {
        cfg.explicit_pd = true;
        cfg.substeps = substeps;
        ballbalance e(cfg, ballbalance::make_spec(cfg));
        e.place_ball(btVector3(5, 0, -5), btVector3(0, 0, 0));
        bool blown = false;
        for (int t = 0; t < 20 && !blown; ++t) {
            hold(e, 1);
            const auto o = observe(e);
            float r = 0, s = 0;
            e.evaluate(o.data(), nullptr, r, s);
            blown = !std::isfinite(r);
        }
        MESSAGE("explicit PD, " << substeps << " substep(s): blow-up within 20 steps: " << blown);
        CHECK(blown);
    }
}

TEST_CASE("tray sensors: the hips carry the tray and the ball, leg by leg, in the tray's frame") {
    const tasks::ballbalance_config cfg;
    ballbalance w(cfg, ballbalance::make_spec(cfg));
    hold(w, 30);
    const double tray_top = w.robot().getBasePos().z() + 0.5 * ballbalance::tray_thickness;
    w.place_ball(btVector3(0, 0, tray_top + ballbalance::ball_radius), btVector3(0, 0, 0));
    hold(w, 50);
    const double tray_mass = 100 * M_PI * 0.25 * 0.02;
    const double load = (tray_mass + w.ball().getBaseMass()) * 9.81;
    double fz = 0;
    for (int leg = 0; leg < 3; ++leg) {
        const auto& s = w.sensor(leg);
        fz += s.force.z();
        CHECK(s.force.z() == doctest::Approx(load / 3).epsilon(0.02)); // symmetric
    }
    CHECK(fz == doctest::Approx(load).epsilon(0.01)); // the legs hold up the tray and the ball
    const auto o = observe(w);
    for (int leg = 0; leg < 3; ++leg) {
        CHECK(o[static_cast<std::size_t>(12 + leg)] == doctest::Approx(w.sensor(leg).force.x() / 20).epsilon(1e-5));
        CHECK(o[static_cast<std::size_t>(15 + leg)] == doctest::Approx(w.sensor(leg).torque.x() / 20).epsilon(1e-5));
        CHECK(o[static_cast<std::size_t>(18 + leg)] == doctest::Approx(w.sensor(leg).torque.y() / 20).epsilon(1e-5));
        CHECK(o[static_cast<std::size_t>(21 + leg)] == doctest::Approx(w.sensor(leg).torque.z() / 20).epsilon(1e-5));
    }
    // Leg 1 (heading 0) pushes the tray's rim up at +x: the moment of that force about the hip
    // hinge is zero along the hinge (tangential, y) for a passive hip.
    CHECK(std::abs(w.sensor(0).torque.y()) < 0.05);
}

TEST_CASE("physics: a ball dropped onto the tray's centre at 5 m/s lands and stays (restitution 0)") {
    const tasks::ballbalance_config cfg;
    ballbalance w(cfg, ballbalance::make_spec(cfg));
    w.place_ball(btVector3(0, 0, 1.5), btVector3(0, 0, -5));
    double lowest = 10, highest_after = 0;
    bool landed = false;
    for (int t = 0; t < 150; ++t) {
        hold(w, 1);
        const double z = w.ball().getBasePos().z();
        if (z < 0.7) landed = true;
        if (landed) {
            lowest = std::min(lowest, z);
            highest_after = std::max(highest_after, z);
        }
    }
    const btVector3 p = w.ball().getBasePos();
    MESSAGE("dropped ball: lowest " << lowest << ", highest after landing " << highest_after << ", end " << p.x() << " " << p.y() << " " << p.z());
    CHECK(landed);
    CHECK(highest_after < 0.70); // no bounce worth the name
    CHECK(lowest > 0.6);         // and no sinking through the tray
    CHECK(std::hypot(p.x(), p.y()) < 0.01);
    CHECK(w.foot_error() < 1e-3);
}

TEST_CASE("determinism: the same seed gives the same trajectory, at 1 and 2 threads") {
    auto run = [](int threads) {
        bb_env env({}, {.num_envs = 8, .threads = threads, .seed = 5});
        env.reset();
        rng g(9);
        Eigen::MatrixXf a(3, 8);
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

TEST_CASE("calibration: uniform random actions keep the ball about as long as in IsaacGym (paper: 87.4 steps)") {
    bb_env env({}, {.num_envs = 64, .threads = 2, .seed = 1});
    env.reset();
    rng g(7);
    Eigen::MatrixXf a(3, 64);
    double sum = 0;
    int n = 0;
    for (int t = 0; t < 400; ++t) {
        for (int i = 0; i < a.size(); ++i) a.data()[i] = uniform(g, -1, 1);
        const auto& b = env.step(a);
        for (int i = 0; i < 64; ++i)
            if (b.done[static_cast<std::size_t>(i)]) {
                sum += b.episode_length[static_cast<std::size_t>(i)];
                ++n;
            }
    }
    const double mean = sum / n;
    MESSAGE("random policy: " << n << " episodes, mean length " << mean << ", blow-ups " << env.last().blowups);
    CHECK(mean > 87.39 * 0.8);
    CHECK(mean < 87.39 * 1.2);
    CHECK(env.last().blowups <= n / 100);
}

TEST_CASE("sparse solver iterations: the same steps to the bit as Bullet's iterations") {
    // Random knee motion: the ball rolls off and resets.
    testing::check_sparse_solve<tasks::ballbalance>(4, 9, 200, [](rng& g) { return uniform(g, -1.0f, 1.0f); });
}
