// FrankaCabinet: spec and layout, forward kinematics against the reference's numbers, the
// reward on hand-computed states, the resets (start noise, success, timeout), the drives and
// limits, physics sanity (a scripted grasp pulls the drawer open past 0.39 m; with open fingers
// the drawer stays shut; gravity is off for the robot only), keyframes, determinism.
#include "franka_cabinet_scripted.hpp"

#include <elemental/sim/vec_env.hpp>
#include <elemental/util/config.hpp>
#include <elemental/util/error.hpp>
#include <tasks/franka_cabinet/franka_cabinet.hpp>

#include <doctest/doctest.h>

#include "same_steps.hpp"

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>

using namespace elemental;
using tasks::franka_cabinet;
using fc_env = vec_env<franka_cabinet>;

namespace {

std::array<float, 23> observe(const franka_cabinet& w) {
    std::array<float, 23> o{};
    w.observe(o.data());
    return o;
}

franka_cabinet::config config_of(const json& j) { return franka_cabinet::config::from_json(j); }

/// A world at the default pose exactly (no start noise).
franka_cabinet default_pose_world() {
    static const auto c = config_of(json{{"start_noise", 0.0}});
    return franka_cabinet(c, franka_cabinet::make_spec(c));
}

void check_near(const btVector3& got, const btVector3& want, double tol) {
    INFO("got (" << got.x() << ", " << got.y() << ", " << got.z() << "), want (" << want.x() << ", " << want.y() << ", "
                 << want.z() << ")");
    CHECK((got - want).length() < tol);
}

struct script_result {
    double max_opening = 0;
    int steps = 0;
    bool ended = false;
    float ended_success = 0;
    bool grasped = false; ///< fingers around the handle when the pull began
};

/// Runs the scripted controller for up to `steps` control steps; stops at the task's end.
script_result run_script(franka_cabinet& w, bool close_fingers, int steps) {
    franka_script::controller ctl;
    ctl.close_fingers = close_fingers;
    script_result r;
    std::array<float, 9> a{};
    for (int t = 0; t < steps; ++t) {
        ctl.act(w, a.data());
        w.step(a.data());
        const auto o = observe(w);
        float rew = 0, s = 0;
        r.steps = t + 1;
        r.max_opening = std::max(r.max_opening, w.drawer_opening());
        if (ctl.stage == franka_script::phase::pull && ctl.in_stage == 1) r.grasped = w.fingers_around_handle();
        if (std::getenv("FRANKA_TRACE") && t % 10 == 0) {
            const btVector3 p = franka_script::controller::pad_point(w), h = franka_script::controller::handle_point(w);
            std::printf("t %d stage %d drawer %.3f pad (%.3f %.3f %.3f) handle (%.3f %.3f %.3f) fingers %.4f %.4f q %.2f %.2f %.2f %.2f %.2f %.2f %.2f\n", t,
                        static_cast<int>(ctl.stage), w.drawer_opening(), p.x(), p.y(), p.z(), h.x(), h.y(), h.z(),
                        w.robot().getJointPos(7), w.robot().getJointPos(8), w.robot().getJointPos(0), w.robot().getJointPos(1),
                        w.robot().getJointPos(2), w.robot().getJointPos(3), w.robot().getJointPos(4), w.robot().getJointPos(5), w.robot().getJointPos(6));
        }
        if (w.evaluate(o.data(), a.data(), rew, s)) {
            r.ended = true;
            r.ended_success = s;
            break;
        }
    }
    return r;
}

} // namespace

TEST_CASE("spec: 23 observations in IsaacGym's order, 9 actions, keyframes, drawer-open success") {
    const auto spec = franka_cabinet::make_spec({});
    CHECK(spec.name == "franka_cabinet");
    CHECK(spec.description == "to open the cabinet door"); // Eureka's task text, kept verbatim
    CHECK(spec.obs_dim == 23);
    CHECK(spec.act_dim == 9);
    CHECK(spec.max_episode_length == 500);
    CHECK(spec.control_dt == doctest::Approx(0.0166));
    CHECK(spec.substeps == 1);
    CHECK(spec.success == success_kind::episode_success);
    CHECK(spec.visual == visual_demo_kind::keyframes);
    const std::vector<std::tuple<std::string, int, int>> expect = {{"dof_positions", 0, 9},   {"dof_velocities", 9, 18},
                                                                   {"to_target", 18, 21},    {"drawer_position", 21, 22},
                                                                   {"drawer_velocity", 22, 23}};
    REQUIRE(spec.layout.size() == expect.size());
    for (std::size_t k = 0; k < expect.size(); ++k) {
        CHECK(spec.layout[k].name == std::get<0>(expect[k]));
        CHECK(spec.layout[k].begin == std::get<1>(expect[k]));
        CHECK(spec.layout[k].end == std::get<2>(expect[k]));
        CHECK_FALSE(spec.layout[k].meaning.empty());
    }
    const std::string src(franka_cabinet::observation_source());
    CHECK(src.find("void observe(float* obs_buf) const") != std::string::npos);
    CHECK(src.find("to_target") != std::string::npos);
    CHECK(src.find("<elemental:observation>") == std::string::npos);
}

TEST_CASE("config: reference defaults, bad values throw with the value") {
    const auto c = config_of(json::object());
    CHECK(c.arm_stiffness == 400.0);
    CHECK(c.arm_damping == 80.0);
    CHECK(c.finger_stiffness == 1.0e6);
    CHECK(c.finger_effort == 200.0);
    CHECK(c.open_reward_scale == 7.5);
    CHECK(c.num_props == 16);
    CHECK_THROWS_WITH_AS(config_of(json{{"num_props", 5}}), doctest::Contains("task.num_props = 5"), config_error);
    CHECK_THROWS_WITH_AS(config_of(json{{"friction", -1.0}}), doctest::Contains("task.friction"), config_error);
    CHECK_THROWS_WITH_AS(config_of(json{{"no_such_key", 1}}), doctest::Contains("no_such_key"), config_error);
}

TEST_CASE("kinematics: the default pose puts link7, the fingers and both grasp points where robots.md derives them") {
    auto w = default_pose_world();
    // robots.md 6.3, forward kinematics at the default dof positions (world frame).
    check_near(w.link_origin(6), {0.8306, -0.0813, 0.8118}, 2e-3);
    check_near(w.link_point(6, {0, 0, 0.1654}), {0.7583, 0.0664, 0.7940}, 2e-3);
    check_near(w.link_origin(franka_cabinet::left_finger), {0.7591, 0.0710, 0.8287}, 2e-3);
    check_near(w.link_origin(franka_cabinet::right_finger), {0.7576, 0.0618, 0.7593}, 2e-3);
    check_near(w.franka_grasp_position(), {0.7844, 0.0823, 0.8199}, 2e-3);
    check_near(w.drawer_grasp_position(), {0.3515, 0.01, 0.7172}, 1e-9);
    // link7 +z points (-0.437, 0.893, -0.108)
    check_near(w.link_rotation(6).getColumn(2), {-0.437, 0.893, -0.108}, 3e-3);
    // to_target in the observation is exactly the difference of the two grasp points
    const auto o = observe(w);
    const btVector3 d = w.drawer_grasp_position() - w.franka_grasp_position();
    for (int k = 0; k < 3; ++k) CHECK(o[18 + k] == doctest::Approx(d[k]).epsilon(1e-5));
    // dof positions scaled to [-1, 1]: finger 0.035 of 0 .. 0.04 -> 0.75
    CHECK(o[7] == doctest::Approx(0.75).epsilon(1e-5));
    CHECK(o[3] == doctest::Approx(2 * (-2.239 + 3.0718) / (-0.0698 + 3.0718) - 1).epsilon(1e-5));
    CHECK(o[21] == 0.0f);
}

TEST_CASE("physics sanity: a scripted grasp (approach, close fingers, pull) opens the drawer past 0.39 m") {
    // Checked from three start poses (the default and two noisy resets).
    const auto c = config_of(json::object());
    franka_cabinet w(c, franka_cabinet::make_spec(c));
    for (std::uint64_t seed : {0ull, 1ull, 2ull}) {
        rng g(seed);
        w.reset(g);
        const script_result r = run_script(w, true, 499);
        std::printf("scripted grasp, seed %llu: drawer %.3f m after %d steps, ended %d, success %.0f\n",
                    static_cast<unsigned long long>(seed), r.max_opening, r.steps, r.ended, r.ended_success);
        CHECK(r.grasped);
        CHECK(r.ended);
        CHECK(r.ended_success == 1.0f);
        CHECK(r.max_opening > 0.39);
        // the props ride along in the drawer (none thrown out)
        for (int i = 0; i < w.num_props(); ++i) CHECK(w.prop_position(i).z() > 0.6);
    }
}

TEST_CASE("physics sanity: the same script with open fingers leaves the drawer shut") {
    const auto c = config_of(json::object());
    franka_cabinet w(c, franka_cabinet::make_spec(c));
    for (std::uint64_t seed : {0ull, 1ull}) {
        rng g(seed);
        w.reset(g);
        const script_result r = run_script(w, false, 499);
        std::printf("open fingers, seed %llu: drawer at most %.4f m in %d steps\n", static_cast<unsigned long long>(seed),
                    r.max_opening, r.steps);
        CHECK_FALSE(r.ended);
        CHECK(r.max_opening < 0.01);
    }
}

TEST_CASE("reward: compute_franka_reward on hand-computed states") {
    const franka_cabinet::config c{};
    franka_cabinet::grasp_state s;
    s.drawer_grasp_pos = {0.5, 0.01, 0.72};
    s.franka_grasp_pos = s.drawer_grasp_pos + btVector3(0.1, 0, 0); // d = 0.1
    s.gripper_forward = {-1, 0, 0};                                  // aligned with the drawer's inward axis
    s.gripper_up = {0, 0, 1};                                        // aligned with its up axis
    s.lfinger_pos = s.drawer_grasp_pos + btVector3(0.1, 0, 0.02);    // above the handle by 2 cm
    s.rfinger_pos = s.drawer_grasp_pos + btVector3(0.1, 0, -0.03);   // below by 3 cm
    s.drawer_pos = 0.25;
    std::array<float, 9> a;
    a.fill(0.5f); // sum of squares 2.25
    // 2 (1/1.01)^2 + 0.5 x 1 + 0.25 x 0.5 + 7.5 x (0.25 x 0.5 + 0.25) + 5 x (0.02 + 0.01) - 0.01 x 2.25
    // + 0.5 (drawer > 0.01) + 0.5 (drawer > 0.2, around the handle)
    const double dist = 1.0 / (1.01 * 1.01);
    const double expect = 2 * dist + 0.5 + 0.125 + 7.5 * 0.375 + 5 * 0.03 - 0.0225 + 0.5 + 0.5;
    CHECK(franka_cabinet::reward_of(s, a.data(), c) == doctest::Approx(expect).epsilon(1e-9));

    SUBCASE("fingers not around the handle: no around, finger or grasped-open terms") {
        s.rfinger_pos.setZ(s.drawer_grasp_pos.z() + 0.001);
        CHECK(franka_cabinet::reward_of(s, a.data(), c) == doctest::Approx(2 * dist + 0.5 + 7.5 * 0.25 - 0.0225 + 0.5).epsilon(1e-9));
    }
    SUBCASE("within 2 cm the distance reward doubles; past 0.39 m the opening earns 2 x around more") {
        s.franka_grasp_pos = s.drawer_grasp_pos + btVector3(0.01, 0, 0);
        s.drawer_pos = 0.395;
        const double d2 = 2.0 / (1.0001 * 1.0001);
        const double e2 = 2 * d2 + 0.5 + 0.125 + 7.5 * (0.395 * 1.5) + 5 * 0.03 - 0.0225 + 0.5 + 0.5 + 1.0;
        CHECK(franka_cabinet::reward_of(s, a.data(), c) == doctest::Approx(e2).epsilon(1e-9));
    }
    SUBCASE("a gripper turned the wrong way: signed squares cancel") {
        s.gripper_forward = {1, 0, 0}; // dot1 = -1, dot2 = 1 -> rot 0
        CHECK(franka_cabinet::reward_of(s, a.data(), c) == doctest::Approx(expect - 0.5).epsilon(1e-9));
    }
    SUBCASE("bad style: a finger more than 4 cm past the handle towards the cabinet gives -1") {
        s.lfinger_pos.setX(s.drawer_grasp_pos.x() - 0.041);
        CHECK(franka_cabinet::reward_of(s, a.data(), c) == -1.0);
        s.lfinger_pos.setX(s.drawer_grasp_pos.x() - 0.039);
        CHECK(franka_cabinet::reward_of(s, a.data(), c) != -1.0);
    }
    SUBCASE("the scales come from the config") {
        franka_cabinet::config c2;
        c2.open_reward_scale = 0;
        CHECK(franka_cabinet::reward_of(s, a.data(), c2) == doctest::Approx(expect - 7.5 * 0.375).epsilon(1e-9));
    }
}

TEST_CASE("reward: the world's grasp state at the default pose (gripper forward along link7's z, fingers' origins)") {
    auto w = default_pose_world();
    const auto s = w.grasp();
    check_near(s.gripper_forward, {-0.437, 0.893, -0.108}, 3e-3); // hand z = link7 z
    check_near(s.drawer_inward, {-1, 0, 0}, 1e-9);
    check_near(s.drawer_up, {0, 0, 1}, 1e-9);
    // the default pose holds the gripper sideways: left finger above, right finger below the
    // handle height? robots.md: left 0.8287, right 0.7593, handle 0.7172 -> both above, not around
    CHECK_FALSE(w.fingers_around_handle());
    std::array<float, 9> zero{};
    float r = 0, succ = 0;
    const auto o = observe(w);
    CHECK_FALSE(w.evaluate(o.data(), zero.data(), r, succ));
    CHECK(r == doctest::Approx(franka_cabinet::reward_of(s, zero.data(), w.settings())).epsilon(1e-6));
    CHECK(succ == 0.0f);
}

TEST_CASE("resets: start noise within 0.125 of the default pose and clamped, drawer shut, props back, targets at the pose") {
    const auto c = config_of(json::object());
    franka_cabinet w(c, franka_cabinet::make_spec(c));
    std::array<double, 9> lo, hi;
    lo.fill(1e9);
    hi.fill(-1e9);
    for (std::uint64_t seed = 0; seed < 40; ++seed) {
        rng g(seed);
        w.reset(g);
        for (int j = 0; j < 9; ++j) {
            const double q = w.robot().getJointPos(j);
            CHECK(std::abs(q - franka_cabinet::default_dof_pos[j]) <= 0.125 + 1e-6);
            CHECK(q >= franka_cabinet::dof_lower[j]);
            CHECK(q <= franka_cabinet::dof_upper[j]);
            CHECK(w.drive_target(j) == q);
            CHECK(w.robot().getJointVel(j) == 0.0);
            lo[j] = std::min(lo[j], q);
            hi[j] = std::max(hi[j], q);
        }
        CHECK(w.drawer_opening() == 0.0);
        for (int i = 0; i < w.num_props(); ++i) CHECK(w.prop_position(i).z() == doctest::Approx(0.7172));
    }
    // the noise spans its range on the arm (U(-0.125, 0.125) over 40 draws)
    for (int j = 0; j < 7; ++j) CHECK(hi[j] - lo[j] > 0.15);
    // fingers: 0.035 + noise clamped at 0.04, so some resets sit exactly at the limit
    CHECK(hi[7] == 0.04);
}

TEST_CASE("resets: an opened drawer ends the episode as a success and the next reset shuts it") {
    const auto c = config_of(json::object());
    franka_cabinet w(c, franka_cabinet::make_spec(c));
    rng g(3);
    w.reset(g);
    std::array<float, 9> zero{};
    float r = 0, s = 0;
    w.set_drawer(0.385, 0.0);
    w.sync_transforms();
    w.step(zero.data());
    auto o = observe(w);
    CHECK(o[21] == doctest::Approx(0.385).epsilon(0.01)); // the props, left where the shut drawer held them, knock its back wall
    CHECK_FALSE(w.evaluate(o.data(), zero.data(), r, s));
    CHECK(s == 0.0f);
    w.set_drawer(0.395, 0.0);
    w.sync_transforms();
    w.step(zero.data());
    o = observe(w);
    CHECK(w.evaluate(o.data(), zero.data(), r, s));
    CHECK(s == 1.0f);
    w.reset(g);
    CHECK(observe(w)[21] == 0.0f);
}

TEST_CASE("resets: vec_env times an idle episode out at 499 steps with success 0, success is the drawer-open rate") {
    fc_env env(franka_cabinet::config{}, {.num_envs = 2, .threads = 1, .seed = 5});
    env.reset();
    Eigen::MatrixXf act = Eigen::MatrixXf::Zero(9, 2);
    int t = 0;
    for (; t < 600; ++t) {
        const auto& b = env.step(act);
        if (b.done[0]) {
            CHECK(b.timeout[0]);
            CHECK(b.episode_length[0] == 499);
            CHECK(b.success[0] == 0.0f);
            CHECK(step_success(env.spec(), b) == 0.0);
            break;
        }
        CHECK(std::isnan(step_success(env.spec(), b))); // no episode ended: no value
    }
    CHECK(t == 498);
}

TEST_CASE("success_signal: the training window's drawer-open value carries over the steps as IsaacGym's cs does") {
    // cs = where(reset, successes * reset, cs_prev).mean(), from 0: hand-computed for 4 worlds.
    task_spec spec = franka_cabinet::make_spec(franka_cabinet::config{});
    REQUIRE(spec.success == success_kind::episode_success);
    step_batch b;
    b.resize(spec.obs_dim, 4);
    success_signal sig;
    CHECK(sig.step(spec, b) == 0.0); // nothing ended: the initial 0 carries
    b.done = {1, 1, 0, 0};
    b.success << 1, 0, 0, 0;
    CHECK(sig.step(spec, b) == doctest::Approx(0.25)); // (1 + 0 + 2 x 0) / 4
    b.done = {0, 0, 0, 0};
    b.success.setZero();
    CHECK(sig.step(spec, b) == doctest::Approx(0.25)); // no episode ends: the last value repeats
    b.done = {0, 0, 1, 1};
    b.success << 0, 0, 1, 1;
    CHECK(sig.step(spec, b) == doctest::Approx(0.625)); // (2 x 0.25 + 1 + 1) / 4
    sig.reset();
    b.done = {0, 0, 0, 0};
    CHECK(sig.step(spec, b) == 0.0);
    // Other kinds are step_success unchanged (Cartpole's episode length, "else zeros").
    task_spec len_spec = spec;
    len_spec.success = success_kind::episode_length;
    CHECK(sig.step(len_spec, b) == 0.0);
    b.done = {1, 0, 0, 0};
    b.episode_length = {17, 0, 0, 0};
    CHECK(sig.step(len_spec, b) == doctest::Approx(17.0));
}

TEST_CASE("physics: gravity is off for the robot only, a held pose stays, the drives track a target step") {
    auto w = default_pose_world();
    std::array<float, 9> zero{};
    for (int t = 0; t < 120; ++t) w.step(zero.data());
    // two seconds at zero action: the arm holds its pose (gravity compensated; the PD alone would
    // sag ~ m g r / 400 ~ 0.2 rad at the shoulder under gravity)
    for (int j = 0; j < 7; ++j) CHECK(std::abs(w.robot().getJointPos(j) - franka_cabinet::default_dof_pos[j]) < 1e-3);
    // the props keep gravity: they rest on the drawer floor (bottom 4 mm above at start)
    for (int i = 0; i < w.num_props(); ++i) CHECK(w.prop_position(i).z() == doctest::Approx(0.6768 + 0.04).epsilon(2e-3));
    // joint 4 (index 3) target +0.125 rad per unit action: 4 steps of +1 move it 0.5 rad
    std::array<float, 9> a{};
    a[3] = 1.0f;
    for (int t = 0; t < 4; ++t) w.step(a.data());
    CHECK(w.drive_target(3) == doctest::Approx(-2.239 + 0.5));
    for (int t = 0; t < 60; ++t) w.step(zero.data());
    // kp 400, kd 80: tracks within a few mrad after a second
    CHECK(w.robot().getJointPos(3) == doctest::Approx(-1.739).epsilon(3e-3));
    // a target driven past the limit is clamped to it and the joint stops there (-0.0698)
    for (int t = 0; t < 30; ++t) w.step(a.data());
    CHECK(w.drive_target(3) == doctest::Approx(-0.0698));
    for (int t = 0; t < 60; ++t) w.step(zero.data());
    CHECK(w.robot().getJointPos(3) <= -0.0698 + 2e-3);
    CHECK(w.robot().getJointPos(3) >= -0.0698 - 5e-3);
    // fingers: speed scale 0.1, 0.0125 m per unit action; closing fully takes 3 steps from 0.035
    std::array<float, 9> close{};
    close[7] = close[8] = -1.0f;
    for (int t = 0; t < 3; ++t) w.step(close.data());
    CHECK(w.drive_target(7) == 0.0);
    for (int t = 0; t < 10; ++t) w.step(close.data());
    CHECK(w.robot().getJointPos(7) < 1e-3);
    CHECK(w.robot().getJointPos(8) < 1e-3);
}

TEST_CASE("keyframes: approach, grasp, pull and open picked from the scripted episode's progress, in order") {
    const auto c = config_of(json::object());
    franka_cabinet w(c, franka_cabinet::make_spec(c));
    rng g(0);
    w.reset(g);
    const script_result r = run_script(w, true, 499);
    REQUIRE(r.ended);
    w.reset(g); // the finished episode's progress is kept for the picture
    const auto k = w.keyframe_fractions();
    REQUIRE(k.size() == 4);
    std::printf("keyframes of a %d-step scripted episode: %.3f %.3f %.3f %.3f\n", r.steps, k[0], k[1], k[2], k[3]);
    CHECK(k[0] < k[1]);
    CHECK(k[1] < k[2]);
    CHECK(k[2] < k[3]);
    CHECK(k[3] == 1.0);
    // the grasp frame is before the drawer moves (the script closes its fingers from step ~130)
    CHECK(k[1] * r.steps > 100);
    CHECK(k[1] * r.steps < 160);
}

TEST_CASE("determinism: same seed, same trajectory, at 1 and 2 threads") {
    auto run = [](int threads) {
        fc_env env(franka_cabinet::config{}, {.num_envs = 4, .threads = threads, .seed = 11});
        env.reset();
        rng g(99);
        Eigen::MatrixXf act(9, 4);
        Eigen::MatrixXf last;
        double reward = 0;
        for (int t = 0; t < 60; ++t) {
            for (int i = 0; i < act.size(); ++i) act.data()[i] = uniform(g, -1.0f, 1.0f);
            const auto& b = env.step(act);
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

TEST_CASE("calibration: a uniform-random policy never opens the drawer (paper's Random row: 0.00)") {
    fc_env env(franka_cabinet::config{}, {.num_envs = 8, .threads = 1, .seed = 1});
    env.reset();
    rng g(7);
    Eigen::MatrixXf act(9, 8);
    double max_open = 0;
    int ended = 0, opened = 0;
    for (int t = 0; t < 499; ++t) {
        for (int i = 0; i < act.size(); ++i) act.data()[i] = uniform(g, -1.0f, 1.0f);
        const auto& b = env.step(act);
        for (int i = 0; i < 8; ++i) {
            max_open = std::max(max_open, static_cast<double>(b.next_obs(21, i)));
            if (b.done[static_cast<std::size_t>(i)]) {
                ++ended;
                opened += b.success[i] > 0.5f;
            }
        }
    }
    std::printf("random policy: %d episodes ended, %d opened the drawer; largest opening %.3f m; blow-ups %lld\n", ended,
                opened, max_open, static_cast<long long>(env.step(act).blowups));
    CHECK(ended == 8);
    CHECK(opened == 0);
    CHECK(max_open < 0.05);
}

TEST_CASE("sparse solver iterations: the same steps to the bit as Bullet's iterations") {
    // Random arm motion past the 499-step timeout.
    testing::check_sparse_solve<tasks::franka_cabinet>(2, 7, 520, [](rng& g) { return uniform(g, -1.0f, 1.0f); });
}
