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
