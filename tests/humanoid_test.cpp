// Humanoid: spec and layout, the model's masses and start pose against robots.md, the
// ground-truth reward against a hand computation, every reset condition (fall, timeout, blow-up),
// a joint stopping at its limit, the foot sensors, the paper's Box 1-4 indices, determinism.
#include <elemental/concepts.hpp>
#include <elemental/sim/vec_env.hpp>
#include <tasks/humanoid/humanoid.hpp>

#include <doctest/doctest.h>

#include "same_steps.hpp"

#include <array>
#include <cmath>
#include <tuple>

using namespace elemental;
using tasks::humanoid;
using humanoid_env = vec_env<humanoid>;
namespace hm = tasks::humanoid_model;

namespace {

tasks::humanoid_config config_of(const json& j) { return tasks::humanoid_config::from_json(j); }

/// Steps one world with a fixed pseudo-random action sequence; returns the last observation.
std::array<float, 108> roll(humanoid& w, int steps, std::uint64_t action_seed, std::array<float, 21>* last_action = nullptr) {
    rng g(action_seed);
    std::array<float, 21> a{};
    std::array<float, 108> obs{};
    for (int t = 0; t < steps; ++t) {
        for (auto& x : a) x = uniform(g, -1, 1);
        w.step(a.data());
    }
    w.observe(obs.data());
    if (last_action) *last_action = a;
    return obs;
}

} // namespace

TEST_CASE("spec: 108 observations in IsaacGym's named fields, 21 actions, source cut from the header") {
    const auto spec = humanoid::make_spec({});
    CHECK(spec.name == "humanoid");
    CHECK(spec.obs_dim == 108);
    CHECK(spec.act_dim == 21);
    CHECK(spec.max_episode_length == 1000);
    CHECK(spec.substeps == 2);
    CHECK(spec.control_dt == doctest::Approx(0.0166));
    CHECK(spec.success == success_kind::mean_per_step);
    CHECK(spec.description == "to make the humanoid run as fast as possible");
    // compute_humanoid_observations' shapes: 1, 3, 3, 1, 1, 1, 1, 1, 21, 21, 21 (dof forces), 12, 21.
    const std::vector<std::pair<std::string, int>> expect = {
        {"torso_height", 1},     {"torso_linear_velocity", 3}, {"torso_angular_velocity", 3}, {"yaw", 1},
        {"roll", 1},             {"angle_to_target", 1},       {"up_projection", 1},          {"heading_projection", 1},
        {"joint_positions", 21}, {"joint_velocities", 21},     {"joint_forces", 21},          {"foot_forces", 12},
        {"actions", 21}};
    REQUIRE(spec.layout.size() == expect.size());
    int at = 0;
    for (std::size_t k = 0; k < expect.size(); ++k) {
        CHECK(spec.layout[k].name == expect[k].first);
        CHECK(spec.layout[k].begin == at);
        CHECK(spec.layout[k].end - spec.layout[k].begin == expect[k].second);
        CHECK_FALSE(spec.layout[k].meaning.empty());
        at = spec.layout[k].end;
    }
    CHECK(at == 108);
    CHECK(spec.layout[0].fail_below == doctest::Approx(0.8));
    const std::string src(humanoid::observation_source());
    CHECK(src.find("void observe(float* obs_buf) const") != std::string::npos);
    CHECK(src.find("dof_vel * cfg_.dof_velocity_scale") != std::string::npos);
    CHECK(src.find("elemental:observation") == std::string::npos);
}

TEST_CASE("masses and inertias from the geoms match robots.md 4.2, and the Bullet model carries all 40.844 kg") {
    struct row {
        int body;
        double mass, cx, cy, cz, ixx, iyy, izz, ixy, ixz, iyz;
    };
    // robots.md 4.2 (MuJoCo 2.2.2's compiled values to the printed precision).
    const row table[] = {
        {0, 5.8538, -0.0039, 0, -0.0464, 0.05114, 0.03197, 0.03129, 0, -0.00167, 0},
        {1, 3.0536, 0, 0, 0, 0.009894, 0.009894, 0.009894, 0, 0, 0},
        {2, 2.2619, 0, 0, 0, 0.009853, 0.003746, 0.009853, 0, 0, 0},
        {3, 6.6162, -0.02, 0, 0, 0.05232, 0.02432, 0.05232, 0, 0, 0},
        {4, 4.7518, 0, 0.005, -0.17, 0.07495, 0.07489, 0.008285, 0, 0, 0.00196},
        {5, 2.7557, 0, 0, -0.15, 0.03261, 0.03261, 0.00319, 0, 0, 0},
        {6, 1.1311, 0.035, -0.01, 0, 0.000903, 0.005944, 0.006446, 0, 0, 0},
        {9, 1.1311, 0.035, 0.01, 0, 0.000903, 0.005944, 0.006446, 0, 0, 0},
        {10, 1.6611, 0.08, -0.08, -0.08, 0.01103, 0.01103, 0.01103, 0.00487, 0.00487, -0.00487},
        {11, 0.9615, 0.09, 0.09, 0.09, 0.005751, 0.005751, 0.005751, -0.00265, -0.00265, -0.00265},
        {12, 0.2681, 0, 0, 0, 0.0001716, 0.0001716, 0.0001716, 0, 0, 0},
        {13, 1.6611, 0.08, 0.08, -0.08, 0.01103, 0.01103, 0.01103, -0.00487, 0.00487, 0.00487},
        {14, 0.9615, 0.09, -0.09, 0.09, 0.005751, 0.005751, 0.005751, 0.00265, -0.00265, 0.00265},
    };
    for (const auto& r : table) {
        CAPTURE(hm::bodies[static_cast<std::size_t>(r.body)].name);
        const auto p = hm::mjcf_body_inertia(r.body);
        CHECK(p.mass == doctest::Approx(r.mass).epsilon(2e-4));
        CHECK(std::abs(p.com.x() - r.cx) < 1e-4);
        CHECK(std::abs(p.com.y() - r.cy) < 1e-4);
        CHECK(std::abs(p.com.z() - r.cz) < 1e-4);
        const double tol = 2e-3 * r.ixx;
        CHECK(std::abs(p.inertia(0, 0) - r.ixx) < tol);
        CHECK(std::abs(p.inertia(1, 1) - r.iyy) < 2e-3 * r.iyy);
        CHECK(std::abs(p.inertia(2, 2) - r.izz) < 2e-3 * r.izz);
        CHECK(std::abs(p.inertia(0, 1) - r.ixy) < tol + 1e-6);
        CHECK(std::abs(p.inertia(0, 2) - r.ixz) < tol + 1e-6);
        CHECK(std::abs(p.inertia(1, 2) - r.iyz) < tol + 1e-6);
    }
    double sum = 0;
    for (int b = 0; b < 16; ++b) sum += hm::mjcf_body_inertia(b).mass;
    CHECK(sum == doctest::Approx(40.844).epsilon(1e-4));
    const tasks::humanoid_config cfg;
    humanoid w(cfg, humanoid::make_spec(cfg));
    CHECK(w.total_mass() == doctest::Approx(40.844).epsilon(1e-4));
    CHECK(w.body().getNumLinks() == 21);
    CHECK(w.body().getNumDofs() == 21);
}

TEST_CASE("start pose: torso at 1.34 m, the anchors where robots.md puts them, the feet 5.5 cm above the ground") {
    auto cfg = config_of({{"init_pos_noise", 0.0}, {"init_vel_noise", 0.0}});
    humanoid w(cfg, humanoid::make_spec(cfg));
    rng g(1);
    w.reset(g);
    const btVector3 torso = w.torso_origin();
    CHECK(torso.x() == doctest::Approx(0.0).scale(1));
    CHECK(torso.z() == doctest::Approx(1.34));
    // robots.md 4.3's world anchors: knee (-0.0060, -0.09, 0.492) is the shin origin + (0, 0, 0.02);
    // the right ankle anchor (-0.0033, -0.09, 0.162) is the foot origin + (0, 0, 0.08).
    const btVector3 shin = w.body_origin(5), foot = w.body_origin(hm::right_foot), lfoot = w.body_origin(hm::left_foot);
    CHECK(std::abs(shin.x() - -0.0060) < 5e-4);
    CHECK(std::abs(shin.y() - -0.09) < 1e-6);
    CHECK(std::abs(shin.z() + 0.02 - 0.492) < 5e-4);
    CHECK(std::abs(foot.x() - -0.0033) < 1e-3); // the anchor 8 cm above, behind the 0.46 deg pelvis tilt
    CHECK(std::abs(foot.z() + 0.08 - 0.162) < 5e-4);
    CHECK(std::abs(lfoot.y() - 0.09) < 1e-6);
    // The foot capsules lie at z = 0 of the foot frame with radius 0.027: bottom 0.055 m.
    CHECK(foot.z() - 0.027 == doctest::Approx(0.055).epsilon(0.01));
    CHECK(std::abs(w.body_origin(hm::head).z() - (1.34 + 0.19)) < 1e-6);
    // The shoulder anchor (0, -0.17, 1.40) is the upper arm's origin.
    CHECK(std::abs(w.body_origin(10).z() - 1.40) < 1e-6);

    std::array<float, 108> obs{};
    w.observe(obs.data());
    CHECK(obs[0] == doctest::Approx(1.34));
    for (int k = 1; k < 12; ++k) {
        CAPTURE(k);
        const double expect = k >= 10 ? 1.0 : k == 9 ? std::atan2(-1.34, 1000.0) : 0.0;
        CHECK(std::abs(obs[k] - expect) < 1e-5);
    }
    // Every joint at 0 reads unscale(0) = -(upper + lower) / (upper - lower).
    for (int j = 0; j < 21; ++j)
        CHECK(obs[12 + j] == doctest::Approx(-(w.joint_upper(j) + w.joint_lower(j)) / (w.joint_upper(j) - w.joint_lower(j))));
}

TEST_CASE("joint signs follow nv_humanoid: a negative knee folds the shin back, a negative hip_y swings the leg forward") {
    const tasks::humanoid_config cfg;
    humanoid w(cfg, humanoid::make_spec(cfg));
    std::array<double, 21> q{};
    q[6] = -1.0; // right_knee, axis (0, -1, 0)
    w.set_state(btVector3(0, 0, 1.34), btQuaternion::getIdentity(), q);
    CHECK(w.body_origin(hm::right_foot).x() < w.body_origin(5).x() - 0.3); // 0.39 m below the knee, turned 1 rad
    CHECK(std::abs(w.body_origin(hm::left_foot).x() - w.body_origin(8).x()) < 5e-3); // 0.46 deg pelvis tilt
    q = {};
    q[11] = -1.0; // left_hip_y, axis (0, 1, 0): flexion
    w.set_state(btVector3(0, 0, 1.34), btQuaternion::getIdentity(), q);
    CHECK(w.body_origin(8).x() > 0.3);  // the left knee moved forward
    q = {};
    q[15] = 0.5; // right_shoulder1 turns the arm about (2, 1, 1): the hand moves by 0.5 rad x its lever
    w.set_state(btVector3(0, 0, 1.34), btQuaternion::getIdentity(), q);
    const btVector3 axis = btVector3(2, 1, 1).normalized(), shoulder = w.body_origin(10);
    const btVector3 rest_hand = btVector3(0.36, -0.17, 1.40) - shoulder; // robots.md: hand at shoulder + (0.36, 0, 0)
    const btVector3 expect = shoulder + rest_hand.rotate(axis, 0.5);
    CHECK((w.body_origin(hm::right_hand) - expect).length() < 1e-6);
}

TEST_CASE("reset: the reference initial state, every observation in its range") {
    humanoid_env env({}, {.num_envs = 8, .threads = 1, .seed = 4});
    const Eigen::MatrixXf obs = env.reset();
    const auto& w = env.world(0);
    for (int i = 0; i < 8; ++i) {
        CHECK(obs(0, i) == doctest::Approx(1.34));
        for (int k = 1; k < 7; ++k) CHECK(std::abs(obs(k, i)) < 1e-5f); // torso at rest
        CHECK(obs(10, i) == doctest::Approx(1.0));
        CHECK(obs(11, i) == doctest::Approx(1.0));
        for (int j = 0; j < 21; ++j) {
            const double range = w.joint_upper(j) - w.joint_lower(j);
            const double at_zero = -(w.joint_upper(j) + w.joint_lower(j)) / range;
            CHECK(std::abs(obs(12 + j, i) - at_zero) <= 2 * 0.2 / range + 1e-5);
            CHECK(std::abs(obs(33 + j, i)) <= 0.1f * 0.1f + 1e-6f);
        }
        for (int k = 75; k < 108; ++k) CHECK(obs(k, i) == 0.0f);
    }
}

TEST_CASE("reward terms against a hand computation on a state") {
    const tasks::humanoid_config cfg;
    humanoid w(cfg, humanoid::make_spec(cfg));
    rng g(9);
    w.reset(g);
    roll(w, 10, 1);
    const btVector3 before = w.torso_origin();
    std::array<float, 21> a{};
    const auto obs = roll(w, 1, 2, &a);
    const btVector3 after = w.torso_origin();
    float reward = 0, success = 0;
    const bool fell = w.evaluate(obs.data(), a.data(), reward, success);
    REQUIRE_FALSE(fell);

    const double dt = 0.0166;
    const double progress = (std::hypot(1000.0 - before.x(), before.y()) - std::hypot(1000.0 - after.x(), after.y())) / dt;
    const double heading = obs[11] > 0.8f ? 0.5 : 0.5 * obs[11] / 0.8;
    const double up = obs[10] > 0.93f ? 0.1 : 0.0;
    double actions_cost = 0, electricity = 0, at_limit = 0;
    for (int j = 0; j < 21; ++j) {
        const double ratio = hm::joints[static_cast<std::size_t>(j)].gear / 135.0;
        actions_cost += a[j] * a[j];
        electricity += std::abs(a[j] * obs[33 + j]) * ratio;
        if (std::abs(obs[12 + j]) > 0.98f) at_limit += 0.25 * (std::abs(obs[12 + j]) - 0.98) / 0.02 * ratio;
    }
    const double expect = progress + 2.0 + up + heading - 0.01 * actions_cost - 0.05 * electricity - at_limit;
    CHECK(success == doctest::Approx(progress).epsilon(1e-5));
    CHECK(reward == doctest::Approx(expect).epsilon(1e-5));
    CHECK(obs[0] == doctest::Approx(after.z()));
    for (int j = 0; j < 21; ++j) CHECK(obs[87 + j] == a[j]);
    for (int j = 0; j < 21; ++j) CHECK(obs[33 + j] == doctest::Approx(0.1 * w.body().getJointVel(j)));

    // A hand-built observation checks each term, the joint-limit cost with its effort ratio.
    std::array<float, 108> o{};
    o[0] = 1.2f;
    o[10] = 0.95f; // up
    o[11] = 0.4f;  // heading below 0.8: 0.5 * 0.4 / 0.8
    o[12 + 5] = 0.99f;  // right_hip_y (gear 135, ratio 1): 0.25 * 0.01 / 0.02 = 0.125
    o[12 + 6] = -1.0f;  // right_knee (gear 90, ratio 2/3): 0.25 * 1 * 2/3
    o[12 + 7] = 0.975f; // below 0.98: no cost
    o[33 + 0] = 2.0f;   // abdomen_z velocity, ratio 0.5
    std::array<float, 21> act{};
    act[0] = 1.0f;
    act[1] = 0.5f;
    const auto t = w.reward_terms(o.data(), act.data(), 0.25);
    CHECK(t.heading == doctest::Approx(0.25));
    CHECK(t.up == doctest::Approx(0.1));
    CHECK(t.alive == doctest::Approx(2.0));
    CHECK(t.dof_at_limit_cost == doctest::Approx(0.125 + 0.25 * 2.0 / 3.0).epsilon(1e-4));
    CHECK(t.actions_cost == doctest::Approx(1.25));
    CHECK(t.electricity_cost == doctest::Approx(2.0 * 0.5));
    CHECK(t.total == doctest::Approx(0.25 + 2.0 + 0.1 + 0.25 - 0.01 * 1.25 - 0.05 * 1.0 - (0.125 + 0.25 * 2.0 / 3.0)).epsilon(1e-4));
}

TEST_CASE("the torso below 0.8 m ends the episode with the death cost -1") {
    const tasks::humanoid_config cfg;
    humanoid w(cfg, humanoid::make_spec(cfg));
    rng g(1);
    w.reset(g);
    std::array<float, 108> obs{};
    const std::array<float, 21> a{};
    float r = 0, s = 0;
    w.set_state(btVector3(0, 0, 0.81), btQuaternion::getIdentity(), {});
    w.observe(obs.data());
    CHECK_FALSE(w.evaluate(obs.data(), a.data(), r, s));
    CHECK(r > 1.0f);
    w.set_state(btVector3(0, 0, 0.79), btQuaternion::getIdentity(), {});
    w.observe(obs.data());
    CHECK(w.evaluate(obs.data(), a.data(), r, s));
    CHECK(r == -1.0f);
}

TEST_CASE("a passive humanoid falls, the episode ends with the death cost and the world resets") {
    humanoid_env env({}, {.num_envs = 3, .threads = 1, .seed = 2});
    env.reset();
    const Eigen::MatrixXf zero = Eigen::MatrixXf::Zero(21, 3);
    std::array<int, 3> fell_at{-1, -1, -1};
    for (int t = 0; t < 400; ++t) {
        const auto& b = env.step(zero);
        for (int i = 0; i < 3; ++i)
            if (b.done[i] && fell_at[i] < 0) {
                fell_at[i] = t + 1;
                CHECK(b.reward[i] == -1.0f);
                CHECK(b.next_obs(0, i) < 0.8f);
                CHECK_FALSE(b.timeout[i]);
                CHECK(b.obs(0, i) == doctest::Approx(1.34)); // post-reset observation
            }
        CHECK(b.blowups == 0);
    }
    for (int i = 0; i < 3; ++i) {
        MESSAGE("world " << i << " fell after " << fell_at[i] << " steps");
        CHECK(fell_at[i] > 10);  // not before the feet even touch
        CHECK(fell_at[i] < 400); // but within 6.6 s
    }
}

TEST_CASE("an episode that does not fail ends at max_episode_length - 1 as a timeout") {
    humanoid_env env(config_of({{"max_episode_length", 6}}), {.num_envs = 2, .threads = 1, .seed = 3});
    env.reset();
    const Eigen::MatrixXf zero = Eigen::MatrixXf::Zero(21, 2);
    for (int t = 1; t <= 5; ++t) {
        const auto& b = env.step(zero);
        for (int i = 0; i < 2; ++i) {
            CHECK(static_cast<bool>(b.done[i]) == (t == 5));
            CHECK(static_cast<bool>(b.timeout[i]) == (t == 5));
            if (t == 5) CHECK(b.episode_length[i] == 5);
        }
    }
}

TEST_CASE("a state outside the physical range is reported as a blow-up and reset") {
    humanoid_env env({}, {.num_envs = 2, .threads = 1, .seed = 6});
    env.reset();
    env.world(1).body().setJointVel(17, 5000.0); // far beyond max_joint_speed
    const Eigen::MatrixXf zero = Eigen::MatrixXf::Zero(21, 2);
    const auto& b = env.step(zero);
    CHECK(b.blowups == 1);
    CHECK(b.done[1]);
    CHECK_FALSE(b.done[0]);
    CHECK(b.reward[1] == 0.0f);
    CHECK(b.obs(0, 1) == doctest::Approx(1.34));
    CHECK(b.obs.allFinite());
}

TEST_CASE("a joint driven into its limit stops there, and its joint force reads the balance") {
    // No gravity: only the motors act. The right knee is driven to its lower limit (-160 deg), the
    // right elbow to its upper one (50 deg). Without self-collision: with it, the heel meets the
    // thigh at -155 deg first (as in MuJoCo, which excludes only parent-child pairs).
    auto cfg = config_of({{"gravity_z", 0.0}, {"init_pos_noise", 0.0}, {"init_vel_noise", 0.0}, {"self_collision", false}});
    humanoid w(cfg, humanoid::make_spec(cfg));
    rng g(1);
    w.reset(g);
    std::array<float, 21> a{};
    a[6] = -1.0f; // right_knee, axis (0, -1, 0): negative bends the knee
    a[17] = 1.0f; // right_elbow
    double worst_over = 0;
    for (int t = 0; t < 180; ++t) {
        w.step(a.data());
        worst_over = std::max({worst_over, w.joint_lower(6) - w.body().getJointPos(6), w.body().getJointPos(17) - w.joint_upper(17)});
    }
    MESSAGE("deepest limit violation " << worst_over << " rad");
    CHECK(w.body().getJointPos(6) == doctest::Approx(w.joint_lower(6)).epsilon(0.01));
    CHECK(w.body().getJointPos(17) == doctest::Approx(w.joint_upper(17)).epsilon(0.02));
    CHECK(worst_over < 0.1);
    CHECK(std::abs(w.body().getJointVel(6)) < 0.05);
    // At rest against the limit, the motor's -90 N m, the spring and the limit's reaction sum to
    // about zero: the joint force observation reads the net torque, not the motor's alone.
    std::array<float, 108> obs{};
    w.observe(obs.data());
    MESSAGE("knee joint force x 0.01: " << obs[54 + 6] << ", elbow: " << obs[54 + 17]);
    CHECK(std::abs(obs[54 + 6]) < 0.1f * 0.9f);
    // An unconstrained joint reads its motor and spring (abdomen_z, no action, near 0).
    CHECK(std::abs(obs[54 + 0]) < 0.2f);
}

TEST_CASE("foot sensors: after landing, the feet carry the body's weight upwards") {
    auto cfg = config_of({{"init_pos_noise", 0.0}, {"init_vel_noise", 0.0}});
    humanoid w(cfg, humanoid::make_spec(cfg));
    rng g(3);
    w.reset(g);
    const std::array<float, 21> zero{};
    double fz_sum = 0;
    int steps = 0;
    std::array<float, 108> obs{};
    // The drop of 5.5 cm takes ~0.1 s; the body then sags for a while before it tips over.
    for (int t = 0; t < 40; ++t) {
        w.step(zero.data());
        w.observe(obs.data());
        if (t >= 10 && t < 30) {
            fz_sum += (obs[75 + 2] + obs[81 + 2]) / 0.01;
            ++steps;
        }
    }
    const double weight = w.total_mass() * 9.81;
    MESSAGE("mean vertical foot force over steps 10-30: " << fz_sum / steps << " N (weight " << weight << " N)");
    CHECK(fz_sum / steps > 0.5 * weight);
    CHECK(fz_sum / steps < 2.0 * weight);
}

TEST_CASE("the paper's Box 1-4 indices: obs[1] forward velocity, obs[2] lateral velocity, obs[10] uprightness, obs[11] heading") {
    auto cfg = config_of({{"init_pos_noise", 0.0}, {"init_vel_noise", 0.0}});
    humanoid w(cfg, humanoid::make_spec(cfg));
    rng g(3);
    w.reset(g);
    // Turned 30 deg to the left (yaw) and tilted 20 deg forward (pitch), moving along world x.
    const btQuaternion yaw(btVector3(0, 0, 1), M_PI / 6), pitch(btVector3(0, 1, 0), M_PI / 9);
    w.set_state(btVector3(0, 0, 1.3), yaw * pitch, {});
    w.body().setBaseVel(btVector3(1.5, 0.0, 0.0));
    std::array<float, 108> obs{};
    w.observe(obs.data());
    const btVector3 v_loc = quatRotate((yaw * pitch).inverse(), btVector3(1.5, 0, 0));
    CHECK(obs[1] == doctest::Approx(v_loc.x()).epsilon(1e-4)); // forward (torso x)
    CHECK(obs[2] == doctest::Approx(v_loc.y()).epsilon(1e-4)); // lateral (torso y), negative: moving to its right
    CHECK(obs[2] < 0.0f);
    CHECK(obs[10] == doctest::Approx(std::cos(M_PI / 9)).epsilon(1e-4)); // up_proj
    CHECK(obs[11] == doctest::Approx(std::cos(M_PI / 9) * std::cos(M_PI / 6)).epsilon(1e-4)); // heading_proj
    CHECK(obs[7] == doctest::Approx(M_PI / 6).epsilon(1e-4)); // yaw
}

TEST_CASE("lean joint-limit and spring-damper rows: the same steps to the bit as Bullet's own row setup") {
    tasks::humanoid_config lean, bullet;
    bullet.lean_limit_rows = false;
    const auto r = testing::same_steps<tasks::humanoid>(lean, bullet, 4, 21, 150, [](rng& g) { return uniform(g, -1.0f, 1.0f) < 0 ? -1.0f : 1.0f; });
    CHECK(r.differing == 0);
    CHECK(r.dones > 0);
    CHECK_FALSE(tasks::humanoid_config::from_json({{"lean_limit_rows", false}}).lean_limit_rows);
}

TEST_CASE("same seed gives identical trajectories whatever the thread count") {
    auto run = [](int threads) {
        humanoid_env env({}, {.num_envs = 5, .threads = threads, .seed = 13});
        env.reset();
        Eigen::MatrixXf a(21, 5);
        rng g(5);
        Eigen::MatrixXf acc = Eigen::MatrixXf::Zero(108, 5);
        double rew = 0;
        int done = 0;
        for (int t = 0; t < 150; ++t) {
            for (int i = 0; i < a.size(); ++i) a.data()[i] = uniform(g, -1, 1);
            const auto& b = env.step(a);
            acc += b.obs;
            rew += b.reward.sum();
            for (int i = 0; i < 5; ++i) done += b.done[i];
        }
        return std::make_tuple(acc, rew, done, env.last().blowups);
    };
    const auto [o1, r1, d1, b1] = run(1);
    const auto [o2, r2, d2, b2] = run(2);
    const auto [o3, r3, d3, b3] = run(1);
    CHECK((o1 - o2).cwiseAbs().maxCoeff() == 0.0f);
    CHECK((o1 - o3).cwiseAbs().maxCoeff() == 0.0f);
    CHECK(r1 == r2);
    CHECK(d1 == d2);
    CHECK(d1 > 0); // random actions make it fall within 150 steps
    CHECK(b1 == 0);
    CHECK(o1.allFinite());
}

static_assert(Environment<humanoid_env>, "vec_env<humanoid> is an Environment");

TEST_CASE("config: defaults, overrides and bad values") {
    CHECK(config_of(json::object()).termination_height == doctest::Approx(0.8));
    CHECK_FALSE(config_of({{"passive_joint_forces", false}}).passive_joint_forces);
    auto tag_of = [](const json& j) {
        try {
            config_of(j);
        } catch (const config_error& e) {
            return e.tag();
        }
        return std::string("none");
    };
    CHECK(tag_of({{"gravity", -5.0}}) == "elemental.config.unknown_key");
    CHECK(tag_of({{"implicit_damping_threshold", -1.0}}) == "elemental.config.range");
    // The spring-dampers near the explicit stability limit are solver rows: hip_z (I_eff 0.03
    // kg m^2, d 5), the ankles (0.02, d 1); the knee (d 0.1) and hip_y (I_eff 1.4) are torques.
    const tasks::humanoid_config def;
    humanoid w(def, humanoid::make_spec(def));
    CHECK(w.effective_inertia(4) == doctest::Approx(0.029).epsilon(0.05));
    CHECK(w.implicit_passive(4));
    CHECK(w.implicit_passive(10));
    CHECK(w.implicit_passive(7));
    CHECK_FALSE(w.implicit_passive(6));
    CHECK_FALSE(w.implicit_passive(5));
    const auto all_rows = config_of({{"implicit_damping_threshold", 0.0}});
    humanoid v(all_rows, humanoid::make_spec(all_rows));
    for (int j = 0; j < 21; ++j) CHECK(v.implicit_passive(j));
    CHECK(tag_of({{"termination_height", -1.0}}) == "elemental.config.range");
    CHECK(tag_of({{"target_x", 0.0}}) == "elemental.config.range");
}

TEST_CASE("sparse solver iterations: the same steps to the bit as Bullet's iterations") {
    // Bang-bang actions: falls, self-collision, limit and spring rows.
    testing::check_sparse_solve<tasks::humanoid>(4, 21, 150, [](rng& g) { return uniform(g, -1.0f, 1.0f) < 0 ? -1.0f : 1.0f; });
}
