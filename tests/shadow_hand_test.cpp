// ShadowHand: spec and layout, the model's pose against robots.md 8, the tendon couplings' ratio
// and sign, the ground-truth reward against a hand computation (pen and block), goal resampling,
// every reset condition (fall, max consecutive successes, timeout, blow-up), the reset
// distribution, determinism, the random policy's calibration, and physics checks: the object rests
// on the open hand, a scripted finger motion turns it, a joint stops at its limit.
#include <elemental/eval/rollout.hpp>
#include <elemental/rl/ppo.hpp>
#include <elemental/sim/vec_env.hpp>
#include <elemental/util/config.hpp>
#include <tasks/shadow_hand/shadow_hand.hpp>

#include <doctest/doctest.h>

#include "same_steps.hpp"

#include <array>
#include <cmath>
#include <cstdio>

using namespace elemental;
using tasks::shadow_hand;
using shadow_env = vec_env<shadow_hand>;
namespace sm = tasks::shadow_model;

namespace {

tasks::shadow_hand_config config_of(const json& j) { return tasks::shadow_hand_config::from_json(j); }

/// The action that holds the driven joints' targets at q.
std::array<float, 20> action_for(const std::array<double, 24>& q) {
    std::array<float, 20> a{};
    for (int k = 0; k < 20; ++k) {
        const int j = sm::actuated[static_cast<std::size_t>(k)];
        a[static_cast<std::size_t>(k)] = static_cast<float>(
            2.0 * (q[static_cast<std::size_t>(j)] - shadow_hand::lower(j)) / (shadow_hand::upper(j) - shadow_hand::lower(j)) - 1.0);
    }
    return a;
}
double angle_between(const btQuaternion& a, const btQuaternion& b) {
    const btQuaternion d = a * b.inverse();
    const double v = std::sqrt(d.x() * d.x() + d.y() * d.y() + d.z() * d.z());
    return 2.0 * std::asin(std::min(v, 1.0));
}
/// The open hand (every joint at 0) and the object at its start pose (the pen along the hand,
/// Rx(pi/2); the block level), the goal at `goal`.
void open_hand_start(shadow_hand& w, const btQuaternion& goal = btQuaternion::getIdentity()) {
    std::array<double, 24> q{}, qd{};
    const auto& c = w.settings();
    w.set_state(q, qd, shadow_hand::object_start(c), c.pen() ? shadow_hand::randomize_rotation_pen(0) : btQuaternion::getIdentity(),
                goal);
}
void near(const btVector3& p, double x, double y, double z, double tol) {
    CAPTURE(p.x());
    CAPTURE(p.y());
    CAPTURE(p.z());
    CHECK(std::abs(p.x() - x) < tol);
    CHECK(std::abs(p.y() - y) < tol);
    CHECK(std::abs(p.z() - z) < tol);
}

} // namespace

TEST_CASE("spec: 211 full_state observations in IsaacGym's named fields, 20 actions, 1/60 s control, source cut from the header") {
    const task_spec s = shadow_hand::make_spec({});
    CHECK(s.name == "shadow_hand");
    CHECK(s.obs_dim == 211);
    CHECK(s.act_dim == 20);
    CHECK(s.max_episode_length == 600);
    CHECK(s.control_dt == doctest::Approx(0.01667));
    CHECK(s.substeps == 2);
    CHECK(s.success == success_kind::consecutive_successes);
    CHECK(s.visual == visual_demo_kind::keyframes);
    // contiguous fields covering [0, 211) in the reference's order
    int at = 0;
    for (const auto& f : s.layout) {
        CHECK(f.begin == at);
        at = f.end;
    }
    CHECK(at == 211);
    const std::vector<std::pair<std::string, std::array<int, 2>>> expect = {
        {"dof_positions", {0, 24}},       {"dof_velocities", {24, 48}},          {"dof_forces", {48, 72}},
        {"object_position", {72, 75}},    {"object_orientation", {75, 79}},      {"object_linear_velocity", {79, 82}},
        {"object_angular_velocity", {82, 85}}, {"goal_position", {85, 88}},      {"goal_orientation", {88, 92}},
        {"object_to_goal_rotation", {92, 96}}, {"fingertip_states", {96, 161}},  {"fingertip_force_torques", {161, 191}},
        {"actions", {191, 211}}};
    REQUIRE(s.layout.size() == expect.size());
    for (std::size_t i = 0; i < expect.size(); ++i) {
        CHECK(s.layout[i].name == expect[i].first);
        CHECK(s.layout[i].begin == expect[i].second[0]);
        CHECK(s.layout[i].end == expect[i].second[1]);
    }
    // the tolerance the layout states: doubled for the pen
    CHECK(s.layout[9].meaning.find("0.2 rad") != std::string::npos);
    CHECK(shadow_hand::make_spec(config_of({{"object_type", "block"}})).layout[9].meaning.find("0.1 rad") != std::string::npos);
    const std::string src(shadow_hand::observation_source());
    CHECK(src.find("void observe(float* obs_buf) const") != std::string::npos);
    CHECK(src.find("fingertip(tip)") != std::string::npos);
    CHECK(src.find("<elemental:observation>") == std::string::npos);
}

TEST_CASE("config: reference defaults (the pen, as Eureka's ShadowHandGPT.yaml), and a bad value throws with its name") {
    const tasks::shadow_hand_config c;
    CHECK(c.object_type == "pen");
    CHECK(c.tolerance() == doctest::Approx(0.2));
    CHECK(c.tendon_ratio == doctest::Approx(1.1418).epsilon(1e-4));
    CHECK(c.tendon_slack == doctest::Approx(0.1418).epsilon(1e-3));
    CHECK(config_of({{"object_type", "block"}}).tolerance() == doctest::Approx(0.1));
    try {
        config_of({{"object_type", "egg"}});
        FAIL("an unknown object type must throw");
    } catch (const config_error& e) {
        CHECK(std::string(e.what()).find("object_type") != std::string::npos);
        CHECK(std::string(e.what()).find("egg") != std::string::npos);
    }
    CHECK_THROWS_AS(config_of({{"tendon_ratio", -1.0}}), config_error);
    CHECK_THROWS_AS(config_of({{"no_such_key", 1}}), config_error);
}

TEST_CASE("config.json: ShadowHandPPO.yaml's settings (widths halved, 4 minibatches of horizon 8 x 256 worlds) parse") {
    const json j = read_json_file(std::string(ELEMENTAL_SOURCE_DIR) + "/tasks/shadow_hand/config.json");
    CHECK_NOTHROW(tasks::shadow_hand_config::from_json(j.at("task")));
    const ppo_config p = ppo_config::from_json(j.at("ppo"));
    CHECK(p.horizon == 8);
    CHECK(p.mini_epochs == 5);
    CHECK(p.kl_threshold == doctest::Approx(0.016));
    CHECK(p.learning_rate == doctest::Approx(5e-4));
    CHECK(p.schedule_type == "standard"); // the yaml's schedule_type: once per mini-epoch
    CHECK(p.hidden.size() == 4);
    CHECK(j.at("train").at("num_envs").get<int>() * p.horizon == 4 * p.minibatch_size);
}

TEST_CASE("model: wrist, knuckles, fingertips and joint axes where robots.md 8.7 puts them, 24 links, masses of the MJCF") {
    const tasks::shadow_hand_config cfg;
    shadow_hand w(cfg, shadow_hand::make_spec(cfg));
    open_hand_start(w);
    CHECK(w.hand().getNumLinks() == 24);
    CHECK(w.hand().getNumDofs() == 24);
    CHECK(w.hand().hasFixedBase());
    CHECK(w.hand_mass() == doctest::Approx(0.911).epsilon(1e-4)); // the moving part, wrist onward (robots.md 8.2)
    // pen: capsule r 0.008, 0.2 between cap centres, density 1000 (robots.md 8.6: 0.04236 kg)
    CHECK(w.object_mass() == doctest::Approx(0.04236).epsilon(1e-3));
    shadow_hand block(config_of({{"object_type", "block"}}), shadow_hand::make_spec({}));
    CHECK(block.object_mass() == doctest::Approx(567 * 0.05 * 0.05 * 0.05));
    // joints at zero angles, world (robots.md 8.7)
    near(w.body_point(0, btVector3(0, 0, 0)), 0, -0.256, 0.49, 1e-4);   // WRJ1
    near(w.body_point(1, btVector3(0, 0, 0)), 0, -0.29, 0.49, 1e-4);    // WRJ0
    near(w.body_point(2, btVector3(0, 0, 0)), -0.033, -0.385, 0.49, 1e-4); // FF knuckle
    near(w.body_point(6, btVector3(0, 0, 0)), -0.011, -0.389, 0.49, 1e-4); // MF
    near(w.body_point(10, btVector3(0, 0, 0)), 0.011, -0.385, 0.49, 1e-4); // RF
    near(w.body_point(14, btVector3(0, 0, 0)), 0.017, -0.334, 0.49, 1e-4); // LF metacarpal
    near(w.body_point(15, btVector3(0, 0, 0)), 0.034, -0.378, 0.49, 1e-4); // LF knuckle
    near(w.body_point(19, btVector3(0, 0, 0)), -0.034, -0.319, 0.499, 1e-4); // thumb base
    // fingertip bodies (distal origins), as the observation reports them
    const double tips[5][3] = {{-0.033, -0.455, 0.49}, {-0.011, -0.459, 0.49}, {0.011, -0.455, 0.49}, {0.034, -0.448, 0.49},
                               {-0.0835, -0.3685, 0.499}};
    std::array<float, 211> o{};
    w.observe(o.data());
    for (int i = 0; i < 5; ++i) {
        CAPTURE(i);
        near(w.fingertip(i).position, tips[i][0], tips[i][1], tips[i][2], 2e-4);
        for (int k = 0; k < 3; ++k) CHECK(o[static_cast<std::size_t>(96 + 13 * i + k)] == doctest::Approx(tips[i][k]).epsilon(1e-3));
    }
    // joint axes, world (robots.md 8.7): the hinge axis of body j in the world
    auto axis = [&](int j) { return w.body_direction(j, btVector3(sm::bodies[static_cast<std::size_t>(j)].axis[0], sm::bodies[static_cast<std::size_t>(j)].axis[1], sm::bodies[static_cast<std::size_t>(j)].axis[2]).normalized()); };
    for (int j : {0, 2, 6, 10, 15, 22, 23}) near(axis(j), 0, 0, -1, 2e-3);
    for (int j : {1, 3, 4, 5, 7, 8, 9, 16, 17, 18}) near(axis(j), -1, 0, 0, 2e-3);
    near(axis(14), -0.571, -0.821, 0, 2e-3);
    near(axis(19), 0.707, 0.707, 0, 2e-3);
    near(axis(20), -0.707, 0.707, 0, 2e-3);
    near(axis(21), -0.707, 0.707, 0, 2e-3);
    // the palm faces up: palm -y is world +z
    near(w.body_direction(1, btVector3(0, -1, 0)), 0, 0, 1, 1e-6);
}

namespace {

/// Drives FFJ1 (DOF 4) from `from` to `target` in 0.5 s and holds 1.5 s, the object away on the floor;
/// returns (q(FFJ1), q(FFJ0)) at the end.
std::array<double, 2> drive_middle_joint(const tasks::shadow_hand_config& cfg, double from, double target) {
    shadow_hand w(cfg, shadow_hand::make_spec(cfg));
    std::array<double, 24> q{}, qd{};
    q[4] = from;
    q[5] = std::clamp(cfg.tendon_ratio * from, 0.0, shadow_hand::upper(5));
    w.set_state(q, qd, btVector3(0.4, 0.4, 0.02), btQuaternion::getIdentity(), btQuaternion::getIdentity());
    for (int t = 0; t < 120; ++t) {
        q[4] = from + (target - from) * std::min(1.0, (t + 1) / 30.0);
        w.step(action_for(q).data());
    }
    return {w.joint_position(4), w.joint_position(5)};
}

} // namespace

TEST_CASE("tendons: each distal joint follows its middle joint at q(J0) = 1.1418 q(J1) +- 0.1418, the same sign, in both directions") {
    const tasks::shadow_hand_config cfg;
    // curling: J0 starts at 0 and is dragged along, to the window's lower edge 1.1418 q1 - 0.1418
    const auto up = drive_middle_joint(cfg, 0.0, 1.0);
    std::printf("tendon: FFJ1 0 -> %.4f, FFJ0 follows to %.4f (window %.4f .. %.4f)\n", up[0], up[1], cfg.tendon_ratio * up[0] - cfg.tendon_slack,
                cfg.tendon_ratio * up[0] + cfg.tendon_slack);
    CHECK(up[0] == doctest::Approx(1.0).epsilon(0.02));
    CHECK(up[1] == doctest::Approx(cfg.tendon_ratio * up[0] - cfg.tendon_slack).epsilon(0.02));
    // straightening: J0 starts at 1.1418 and is pushed back, to the upper edge
    const auto down = drive_middle_joint(cfg, 1.0, 0.2);
    std::printf("tendon: FFJ1 1 -> %.4f, FFJ0 follows to %.4f\n", down[0], down[1]);
    CHECK(down[1] == doctest::Approx(cfg.tendon_ratio * down[0] + cfg.tendon_slack).epsilon(0.02));
    // without the tendon (a window wider than the joint's range) the distal joint stays where it was
    const auto free_up = drive_middle_joint(config_of({{"tendon_slack", 3.0}}), 0.0, 1.0);
    CHECK(std::abs(free_up[1]) < 0.05);
    // a gear: no slack, J0 = 1.1418 J1 exactly (to the solver's tolerance)
    const auto gear = drive_middle_joint(config_of({{"tendon_slack", 0.0}}), 0.0, 1.0);
    CHECK(gear[1] == doctest::Approx(cfg.tendon_ratio * gear[0]).epsilon(0.01));
    // every finger's coupling is the same
    shadow_hand w(cfg, shadow_hand::make_spec(cfg));
    for (int f = 0; f < 4; ++f) {
        CHECK(w.tendon(f).ratio() == doctest::Approx(cfg.tendon_ratio));
        CHECK(w.tendon(f).lower() == doctest::Approx(-cfg.tendon_slack));
        CHECK(w.tendon(f).upper() == doctest::Approx(cfg.tendon_slack));
    }
}

TEST_CASE("reward: compute_hand_reward on hand-computed states (distance, rotation, action penalty, the pen's doubled tolerance, fall)") {
    const tasks::shadow_hand_config cfg;
    shadow_hand w(cfg, shadow_hand::make_spec(cfg));
    std::array<double, 24> q{}, qd{};
    std::array<float, 211> obs{};
    std::array<float, 20> a{};
    a.fill(0.5f); // sum a^2 = 5
    const btVector3 goal = shadow_hand::goal_position(cfg);
    CHECK(goal.z() == doctest::Approx(0.48)); // the pen's start z 0.52 - 0.04

    // 3 cm beside the goal position, turned 0.5 rad about z from the goal
    w.set_state(q, qd, goal + btVector3(0.03, 0, 0), btQuaternion(btVector3(0, 0, 1), 0.5), btQuaternion::getIdentity());
    w.observe(obs.data());
    CHECK(obs[72] == doctest::Approx(0.03));
    CHECK(obs[86] == doctest::Approx(-0.39));
    CHECK(obs[87] == doctest::Approx(0.48));
    CHECK(obs[91] == doctest::Approx(1.0)); // goal quaternion w
    CHECK(obs[94] == doctest::Approx(std::sin(0.25)));
    auto t = shadow_hand::reward_terms(obs.data(), a.data(), cfg);
    CHECK(t.goal_dist == doctest::Approx(0.03));
    CHECK(t.rot_dist == doctest::Approx(0.5));
    CHECK(t.total == doctest::Approx(-10 * 0.03 + 1.0 / (0.5 + 0.1) - 0.0002 * 5));
    CHECK_FALSE(t.goal_reached);
    float r = 0, s = 0;
    CHECK_FALSE(w.evaluate(obs.data(), a.data(), r, s));
    CHECK(r == doctest::Approx(t.total));
    CHECK(s == 0.0f);

    // 0.15 rad left: a success for the pen (tolerance 2 x 0.1), not for the block
    w.set_state(q, qd, goal, btQuaternion(btVector3(1, 0, 0), 1.15), btQuaternion(btVector3(1, 0, 0), 1.0));
    w.observe(obs.data());
    t = shadow_hand::reward_terms(obs.data(), a.data(), cfg);
    CHECK(t.rot_dist == doctest::Approx(0.15).epsilon(1e-3));
    CHECK(t.goal_reached);
    CHECK(t.total == doctest::Approx(1.0 / (0.15 + 0.1) - 0.001 + 250).epsilon(1e-4));
    const auto block_cfg = config_of({{"object_type", "block"}});
    CHECK_FALSE(shadow_hand::reward_terms(obs.data(), a.data(), block_cfg).goal_reached);

    // 0.25 m below the goal position: fallen (fall_penalty 0 adds nothing), the episode ends
    w.set_state(q, qd, goal - btVector3(0, 0, 0.25), btQuaternion::getIdentity(), btQuaternion(btVector3(0, 1, 0), 2.0));
    w.observe(obs.data());
    t = shadow_hand::reward_terms(obs.data(), a.data(), cfg);
    CHECK(t.fell);
    CHECK(t.total == doctest::Approx(-2.5 + 1.0 / 2.1 - 0.001).epsilon(1e-4));
    CHECK(w.evaluate(obs.data(), a.data(), r, s));
    auto penal = config_of({{"fall_penalty", -100.0}});
    CHECK(shadow_hand::reward_terms(obs.data(), a.data(), penal).total == doctest::Approx(t.total - 100.0));
}

TEST_CASE("observation: joints scaled to [-1, 1], actions echoed in actuator order, targets scaled, fingertip states and wrenches in place") {
    const tasks::shadow_hand_config cfg;
    shadow_hand w(cfg, shadow_hand::make_spec(cfg));
    std::array<double, 24> q{}, qd{};
    for (int j = 0; j < 24; ++j) q[static_cast<std::size_t>(j)] = shadow_hand::lower(j) + 0.25 * (shadow_hand::upper(j) - shadow_hand::lower(j));
    const btQuaternion obj(btVector3(0, 1, 0), 0.7), goal(btVector3(1, 0, 0), -0.4);
    w.set_state(q, qd, shadow_hand::object_start(cfg), obj, goal);
    std::array<float, 211> o{};
    w.observe(o.data());
    for (int j = 0; j < 24; ++j) CHECK(o[static_cast<std::size_t>(j)] == doctest::Approx(-0.5));
    const btQuaternion d = obj * goal.inverse();
    for (int k = 0; k < 4; ++k) CHECK(o[static_cast<std::size_t>(92 + k)] == doctest::Approx(d[k]));
    CHECK(o[76] == doctest::Approx(std::sin(0.35))); // object quaternion y
    CHECK(o[88] == doctest::Approx(std::sin(-0.2))); // goal quaternion x
    for (int i = 0; i < 5; ++i) {
        const auto f = w.fingertip(i);
        for (int k = 0; k < 4; ++k) CHECK(o[static_cast<std::size_t>(96 + 13 * i + 3 + k)] == doctest::Approx(f.orientation[k]).epsilon(1e-5));
    }
    std::array<float, 20> a{};
    for (int k = 0; k < 20; ++k) a[static_cast<std::size_t>(k)] = -1.0f + 0.1f * static_cast<float>(k);
    w.step(a.data());
    w.observe(o.data());
    for (int k = 0; k < 20; ++k) {
        const int j = sm::actuated[static_cast<std::size_t>(k)];
        CHECK(o[static_cast<std::size_t>(191 + k)] == a[static_cast<std::size_t>(k)]);
        CHECK(w.drive_target(j) == doctest::Approx(shadow_hand::lower(j) + 0.5 * (a[static_cast<std::size_t>(k)] + 1.0) *
                                                                          (shadow_hand::upper(j) - shadow_hand::lower(j))));
        // drive torque x 10, within the actuator's forcerange
        CHECK(std::abs(o[static_cast<std::size_t>(48 + j)]) <= std::min(5.0, 10 * sm::bodies[static_cast<std::size_t>(j)].effort) + 1e-4);
    }
    // a fingertip's velocity in the observation is the body origin's (finite difference of its position)
    const btVector3 p0 = w.fingertip(0).position;
    w.step(a.data());
    const btVector3 p1 = w.fingertip(0).position, v1 = w.fingertip(0).linear_velocity;
    const btVector3 fd = (p1 - p0) / cfg.control_dt;
    CHECK((fd - v1).length() < 0.3 * std::max(0.05, static_cast<double>(fd.length())));
    for (float x : o) CHECK(std::abs(x) <= 5.0f);
}

TEST_CASE("goal: reached goals count, pay the bonus, and are replaced at the start of the next step") {
    shadow_env env(tasks::shadow_hand_config{}, {.num_envs = 1, .threads = 1, .seed = 3});
    env.reset();
    auto& w = env.world(0);
    open_hand_start(w, shadow_hand::randomize_rotation_pen(0)); // the goal is the pen's start orientation: reached
    std::array<double, 24> q{};
    const auto hold = action_for(q);
    Eigen::MatrixXf a = Eigen::Map<const Eigen::VectorXf>(hold.data(), 20);
    const auto& b = env.step(a);
    CHECK(b.reward[0] > 250.0f);
    CHECK(b.success[0] == 1.0f);
    CHECK_FALSE(b.done[0]);
    CHECK(w.goal_reset_pending());
    const btQuaternion old_goal = w.goal_orientation();
    CHECK(b.obs(91, 0) == doctest::Approx(old_goal.w())); // the observation still shows the goal just reached
    env.step(a);
    CHECK_FALSE(w.goal_reset_pending());
    CHECK(angle_between(w.goal_orientation(), old_goal) > 0.1); // a new one (fresh Rx(pi r0) Ry(pi r1))
    CHECK(env.last().success[0] == 1.0f);                         // the count carries through the episode
}

TEST_CASE("resets: a fall ends the episode, max_consecutive_successes ends it when > 0, the timeout at 599, a blow-up is counted") {
    std::array<double, 24> q{}, qd{};
    Eigen::MatrixXf zero = Eigen::MatrixXf::Zero(20, 1);
    {
        shadow_env env(tasks::shadow_hand_config{}, {.num_envs = 1, .threads = 1, .seed = 1});
        env.reset();
        env.world(0).set_state(q, qd, btVector3(0, -0.39, 0.23), btQuaternion::getIdentity(), btQuaternion::getIdentity());
        const auto& b = env.step(zero); // 0.25 m below the goal position
        CHECK(b.done[0]);
        CHECK_FALSE(b.timeout[0]);
        CHECK(b.next_obs(74, 0) < 0.24f);
        CHECK(b.obs(74, 0) > 0.5f); // reset: back on the hand
    }
    {
        shadow_env env(config_of({{"max_consecutive_successes", 1}}), {.num_envs = 1, .threads = 1, .seed = 1});
        env.reset();
        open_hand_start(env.world(0), shadow_hand::randomize_rotation_pen(0));
        std::array<double, 24> h{};
        const auto hold = action_for(h);
        const auto& b = env.step(Eigen::Map<const Eigen::VectorXf>(hold.data(), 20));
        CHECK(b.done[0]);
        CHECK_FALSE(b.timeout[0]);
        CHECK(b.success[0] == 1.0f);
        CHECK(env.world(0).successes() == 0); // a new episode
    }
    {
        // the default never ends an episode on successes; a 600-step episode times out at 599
        // (the pen lies still on the open hand, far from an unreachable goal: no fall, no success)
        shadow_env env(config_of({{"max_episode_length", 600}}), {.num_envs = 1, .threads = 1, .seed = 1});
        env.reset();
        open_hand_start(env.world(0), btQuaternion(btVector3(0, 1, 0), 3.0));
        std::array<double, 24> h{};
        const auto hold = action_for(h);
        const Eigen::MatrixXf a = Eigen::Map<const Eigen::VectorXf>(hold.data(), 20);
        int ended_at = -1;
        for (int t = 1; t <= 600 && ended_at < 0; ++t)
            if (env.step(a).done[0]) ended_at = t;
        CHECK(ended_at == 599);
        CHECK(env.last().timeout[0]);
        CHECK(env.last().episode_length[0] == 599);
    }
    {
        shadow_env env(tasks::shadow_hand_config{}, {.num_envs = 1, .threads = 1, .seed = 1});
        env.reset();
        std::array<double, 24> bad{};
        bad[3] = shadow_hand::upper(3) + 2.0; // far past its limit: the model is broken
        env.world(0).set_state(bad, qd, shadow_hand::object_start({}), btQuaternion::getIdentity(), btQuaternion::getIdentity());
        const auto& b = env.step(zero);
        CHECK(b.done[0]);
        CHECK(b.blowups == 1);
        CHECK(b.reward[0] == 0.0f);
    }
}

TEST_CASE("reset: the object within 1 cm of its start (the pen along the hand, tilted at most 0.3 rad), joints at 0.2 U(lower, upper) in their tendon windows") {
    for (const std::string object : {"pen", "block"}) {
        CAPTURE(object);
        const auto cfg = config_of({{"object_type", object}});
        shadow_hand w(cfg, shadow_hand::make_spec(cfg));
        rng g(11);
        double turned = 0;
        for (int e = 0; e < 20; ++e) {
            w.reset(g);
            const btVector3 d = w.object_position() - shadow_hand::object_start(cfg);
            CHECK(std::abs(d.x()) <= 0.01 + 1e-9);
            CHECK(std::abs(d.y()) <= 0.01 + 1e-9);
            CHECK(std::abs(d.z()) <= 0.01 + 1e-9);
            CHECK(w.object_velocity().length() == 0.0);
            if (cfg.pen()) {
                // randomize_rotation_pen: the pen's axis along -y, tilted by 0.3 r0 about x
                const btVector3 axis = quatRotate(w.object_orientation(), btVector3(0, 0, 1));
                CHECK(-axis.y() >= std::cos(0.3) - 1e-6);
            }
            turned = std::max(turned, angle_between(w.object_orientation(), btQuaternion::getIdentity()));
            for (int j = 0; j < 24; ++j) {
                const double qj = w.joint_position(j), lo = shadow_hand::lower(j), hi = shadow_hand::upper(j);
                CHECK(qj >= lo);
                CHECK(qj <= hi);
                CHECK(qj <= std::max(0.2 * hi, lo) + 1e-9);
                CHECK(qj >= std::max(0.2 * lo, lo) - 1e-9);
            }
            for (int f = 0; f < 4; ++f) {
                CHECK(w.tendon(f).combination() >= w.tendon(f).lower() - 1e-9);
                CHECK(w.tendon(f).combination() <= w.tendon(f).upper() + 1e-9);
            }
            CHECK(w.successes() == 0);
        }
        CHECK(turned > 1.0);
    }
}

TEST_CASE("lean rows: limit and drive rows with one articulated-body pass give Bullet's numbers to the bit") {
    tasks::shadow_hand_config lean, bullet;
    bullet.lean_rows = false;
    // Full-range random targets: drives saturate, joints reach their limits, the object falls and resets.
    const auto r = testing::same_steps<tasks::shadow_hand>(lean, bullet, 4, 3, 150, [](rng& g) { return uniform(g, -1.0f, 1.0f); });
    CHECK(r.differing == 0);
    CHECK(r.dones > 0);
    CHECK_FALSE(tasks::shadow_hand_config::from_json({{"lean_rows", false}}).lean_rows);
}

TEST_CASE("determinism: the same seed gives the same trajectory at 2 threads, another seed another one") {
    auto run = [](std::uint64_t seed) {
        shadow_env env(tasks::shadow_hand_config{}, {.num_envs = 4, .threads = 2, .seed = seed});
        env.reset();
        rng g(5);
        Eigen::MatrixXf a(20, 4);
        Eigen::MatrixXf trace(211, 4 * 40);
        for (int t = 0; t < 40; ++t) {
            for (int i = 0; i < a.size(); ++i) a.data()[i] = uniform(g, -1, 1);
            trace.middleCols(4 * t, 4) = env.step(a).next_obs;
        }
        return trace;
    };
    const Eigen::MatrixXf x = run(7), y = run(7), z = run(8);
    CHECK((x.array() == y.array()).all());
    CHECK_FALSE((x.array() == z.array()).all());
    CHECK(x.allFinite());
}

TEST_CASE("calibration: a uniform-random policy's consecutive successes near the paper's Random row (0.02), no blow-up") {
    shadow_env env(tasks::shadow_hand_config{}, {.num_envs = 32, .threads = 2, .seed = 42});
    rng g(9);
    int episodes = 0;
    std::int64_t steps = 0;
    const double success = window_success(
        env,
        [&](const Eigen::MatrixXf&, Eigen::MatrixXf& a) {
            a.resize(20, 32);
            for (int i = 0; i < a.size(); ++i) a.data()[i] = uniform(g, -1, 1);
            for (auto d : env.last().done) episodes += d;
            ++steps;
        },
        650);
    const double mean_length = 32.0 * static_cast<double>(steps) / std::max(episodes, 1);
    std::printf("shadow_hand random policy, 32 worlds x 650 steps: consecutive successes %.4f over the final 100 steps, %d episodes "
                "(mean length about %.1f steps), %lld blow-ups\n",
                success, episodes, mean_length, static_cast<long long>(env.last().blowups));
    // Every world finishes at least one episode (timeouts at 599); the pen rarely falls off the palm.
    CHECK(success < 0.3);
    CHECK(episodes >= 32);
    CHECK(env.last().blowups == 0);
}

namespace {

struct rest_result {
    double drift = 0, turn = 0, speed = 0, z = 0;
};
/// The object dropped from its start pose onto the open hand: settle 0.5 s, then its drift and
/// turn over the next 2 s and its speed at the end.
rest_result rest_on_open_hand(const tasks::shadow_hand_config& cfg) {
    shadow_hand w(cfg, shadow_hand::make_spec(cfg));
    open_hand_start(w);
    const std::array<double, 24> q{};
    const auto a = action_for(q);
    for (int t = 0; t < 30; ++t) w.step(a.data());
    const btVector3 p0 = w.object_position();
    const btQuaternion r0 = w.object_orientation();
    double drift = 0, turn = 0;
    for (int t = 0; t < 120; ++t) {
        w.step(a.data());
        drift = std::max(drift, static_cast<double>((w.object_position() - p0).length()));
        turn = std::max(turn, angle_between(w.object_orientation(), r0));
    }
    return {drift, turn, static_cast<double>(w.object_velocity().length()), static_cast<double>(w.object_position().z())};
}

} // namespace

TEST_CASE("physics: the pen and the block dropped on the open hand rest still for 2 s") {
    for (const std::string object : {"pen", "block"}) {
        CAPTURE(object);
        const rest_result r = rest_on_open_hand(config_of({{"object_type", object}}));
        std::printf("rest (%s): z %.4f, then drift %.5f m, turn %.5f rad in 2 s, final speed %.5f m/s\n", object.c_str(), r.z, r.drift,
                    r.turn, r.speed);
        CHECK(r.z > 0.49);      // on the hand, not fallen through
        CHECK(r.drift < 2e-3);  // less than 2 mm in 2 s
        CHECK(r.turn < 0.02);   // about a degree
        CHECK(r.speed < 2e-3);
    }
}

TEST_CASE("physics: curling the fingers under the pen lifts its far end, turning it about the hand's cross axis") {
    const tasks::shadow_hand_config cfg;
    shadow_hand w(cfg, shadow_hand::make_spec(cfg));
    open_hand_start(w);
    std::array<double, 24> q{};
    for (int t = 0; t < 30; ++t) w.step(action_for(q).data());
    const btQuaternion r0 = w.object_orientation();
    const btVector3 p0 = w.object_position();
    // 1 s: J2 and J1 of the four fingers ramp to 0.8 rad, then hold 0.5 s
    for (int t = 0; t < 90; ++t) {
        const double s = std::min(1.0, (t + 1) / 60.0);
        for (int j : {3, 4, 7, 8, 11, 12, 16, 17}) q[static_cast<std::size_t>(j)] = 0.8 * s;
        w.step(action_for(q).data());
    }
    const double turned = angle_between(w.object_orientation(), r0);
    const btVector3 p1 = w.object_position();
    std::printf("curl: turned %.3f rad, moved (%.4f, %.4f, %.4f) m\n", turned, p1.x() - p0.x(), p1.y() - p0.y(), p1.z() - p0.z());
    CHECK(turned > 0.2);
}

TEST_CASE("physics: a joint driven across its range stops at its limit") {
    const tasks::shadow_hand_config cfg;
    shadow_hand w(cfg, shadow_hand::make_spec(cfg));
    std::array<double, 24> q{}, qd{};
    q[2] = shadow_hand::lower(2); // FFJ3 at its lower limit, the object away (on the floor)
    w.set_state(q, qd, btVector3(0.4, 0.4, 0.02), btQuaternion::getIdentity(), btQuaternion::getIdentity());
    std::array<float, 20> a = action_for(q);
    a[2] = 1.0f; // target: the upper limit
    double past = 0;
    for (int t = 0; t < 60; ++t) {
        w.step(a.data());
        past = std::max(past, w.joint_position(2) - shadow_hand::upper(2));
    }
    std::printf("FFJ3 from lower to upper limit: final %.4f rad (upper %.4f), at most %.5f rad past it\n", w.joint_position(2),
                shadow_hand::upper(2), past);
    CHECK(w.joint_position(2) == doctest::Approx(shadow_hand::upper(2)).epsilon(0.01));
    CHECK(past < 0.01);
    // thrown at the limit at 20 rad/s, it stops there
    q[2] = 0.3;
    qd[2] = 20.0;
    w.set_state(q, qd, btVector3(0.4, 0.4, 0.02), btQuaternion::getIdentity(), btQuaternion::getIdentity());
    past = 0;
    for (int t = 0; t < 10; ++t) {
        w.step(a.data());
        past = std::max(past, w.joint_position(2) - shadow_hand::upper(2));
    }
    CHECK(past < 0.02);
}

TEST_CASE("sparse solver iterations: the same steps to the bit as Bullet's iterations") {
    // Random targets: fingers and tendons on the block, falls and resets.
    testing::check_sparse_solve<tasks::shadow_hand>(4, 3, 150, [](rng& g) { return uniform(g, -1.0f, 1.0f); });
}
