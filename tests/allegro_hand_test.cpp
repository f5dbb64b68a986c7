// AllegroHand: spec and layout, the model's pose against robots.md 7, the ground-truth reward
// against a hand computation, goal resampling, every reset condition (fall, max consecutive
// successes, timeout, blow-up), the consecutive-successes metric, determinism, and two physics
// sanity checks: the cube rests still on the open hand, and a scripted finger motion turns it.
#include <elemental/sim/vec_env.hpp>
#include <tasks/allegro_hand/allegro_hand.hpp>

#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <cstdio>

using namespace elemental;
using tasks::allegro_hand;
using allegro_env = vec_env<allegro_hand>;

namespace {

tasks::allegro_hand_config config_of(const json& j) { return tasks::allegro_hand_config::from_json(j); }

/// The open hand (every joint at 0, thumb_joint_0 at its lower limit) and the cube at the
/// reference's start pose, level: the state both physics checks start from.
void open_hand_start(allegro_hand& w) {
    std::array<double, 16> q{}, qd{};
    q[12] = allegro_hand::lower(12);
    w.set_state(q, qd, allegro_hand::object_start, btQuaternion::getIdentity(), btQuaternion::getIdentity());
}
/// The action that holds joint targets q.
std::array<float, 16> action_for(const std::array<double, 16>& q) {
    std::array<float, 16> a{};
    for (int j = 0; j < 16; ++j)
        a[static_cast<std::size_t>(j)] =
            static_cast<float>(2.0 * (q[static_cast<std::size_t>(j)] - allegro_hand::lower(j)) / (allegro_hand::upper(j) - allegro_hand::lower(j)) - 1.0);
    return a;
}
double angle_between(const btQuaternion& a, const btQuaternion& b) {
    const btQuaternion d = a * b.inverse();
    const double v = std::sqrt(d.x() * d.x() + d.y() * d.y() + d.z() * d.z());
    return 2.0 * std::asin(std::min(v, 1.0));
}

} // namespace

TEST_CASE("spec: 88 full_state observations in IsaacGym's named fields, 16 actions, 1/30 s control, source cut from the header") {
    const auto spec = allegro_hand::make_spec({});
    CHECK(spec.name == "allegro_hand");
    CHECK(spec.obs_dim == 88);
    CHECK(spec.act_dim == 16);
    CHECK(spec.max_episode_length == 600);
    CHECK(spec.substeps == 4);
    CHECK(spec.control_dt == doctest::Approx(0.03334));
    CHECK(spec.success == success_kind::consecutive_successes);
    CHECK(spec.success_av_factor == doctest::Approx(0.1));
    CHECK(spec.visual == visual_demo_kind::keyframes);
    CHECK(spec.description == "to make the hand spin the object to a target orientation");
    // compute_full_state: 16 dof pos, 16 dof vel, 16 dof force, 7 object pose, 3 linvel, 3 angvel,
    // 7 goal pose, 4 quat diff, 16 actions.
    const std::vector<std::pair<std::string, int>> expect = {
        {"dof_positions", 16},          {"dof_velocities", 16},         {"dof_forces", 16},
        {"object_position", 3},         {"object_orientation", 4},      {"object_linear_velocity", 3},
        {"object_angular_velocity", 3}, {"goal_position", 3},           {"goal_orientation", 4},
        {"object_to_goal_rotation", 4}, {"actions", 16}};
    REQUIRE(spec.layout.size() == expect.size());
    int at = 0;
    for (std::size_t k = 0; k < expect.size(); ++k) {
        CHECK(spec.layout[k].name == expect[k].first);
        CHECK(spec.layout[k].begin == at);
        CHECK(spec.layout[k].end - spec.layout[k].begin == expect[k].second);
        CHECK_FALSE(spec.layout[k].meaning.empty());
        at = spec.layout[k].end;
    }
    CHECK(at == 88);
    const std::string src(allegro_hand::observation_source());
    CHECK(src.find("void observe(float* obs_buf) const") != std::string::npos);
    CHECK(src.find("quat_conjugate(goal_rot)") != std::string::npos);
    CHECK(src.find("elemental:observation") == std::string::npos);
}

TEST_CASE("config: reference defaults, and a bad value throws with its name") {
    const tasks::allegro_hand_config c;
    CHECK(c.dist_reward_scale == -10.0);
    CHECK(c.rot_reward_scale == 1.0);
    CHECK(c.rot_eps == doctest::Approx(0.1));
    CHECK(c.action_penalty_scale == doctest::Approx(-0.0002));
    CHECK(c.reach_goal_bonus == 250.0);
    CHECK(c.fall_distance == doctest::Approx(0.24));
    CHECK(c.fall_penalty == 0.0);
    CHECK(c.success_tolerance == doctest::Approx(0.1));
    CHECK(c.max_consecutive_successes == 0);
    CHECK(config_of({{"friction", 0.5}}).friction == 0.5);
    CHECK_THROWS_WITH_AS(config_of({{"fall_distance", -1.0}}), doctest::Contains("task.fall_distance"), config_error);
    CHECK_THROWS_AS(config_of({{"no_such_key", 1}}), config_error);
}

TEST_CASE("model: the palm, the fingers and the thumb where robots.md 7.3 puts them; 16 links, masses of the URDF") {
    tasks::allegro_hand_config cfg;
    allegro_hand w(cfg, allegro_hand::make_spec(cfg));
    std::array<double, 16> q{}, qd{};
    w.set_state(q, qd, allegro_hand::object_start, btQuaternion::getIdentity(), btQuaternion::getIdentity());
    CHECK(w.hand().getNumLinks() == 16);
    CHECK(w.hand().getNumDofs() == 16);
    CHECK(w.hand().hasFixedBase());
    // 3 x (0.0119 + 0.065 + 0.0355 + 0.0306) + 0.0176 + 0.0119 + 0.038 + 0.0598
    CHECK(w.finger_mass() == doctest::Approx(0.5563).epsilon(1e-4));
    CHECK(w.object_mass() == doctest::Approx(400 * 0.065 * 0.065 * 0.065));
    auto near = [](const btVector3& p, double x, double y, double z, double tol) {
        CAPTURE(p.x());
        CAPTURE(p.y());
        CAPTURE(p.z());
        CHECK(std::abs(p.x() - x) < tol);
        CHECK(std::abs(p.y() - y) < tol);
        CHECK(std::abs(p.z() - z) < tol);
    };
    // palm origin (-0.0088, -0.0824, 0.5127); palm +x (fingers) -> (0, -0.996, -0.094); +z -> (0, -0.094, 0.996)
    near(w.link_point(-1, btVector3(0, 0, 0)), -0.0088, -0.0824, 0.5127, 2e-4);
    const btVector3 palm_x = w.link_point(-1, btVector3(1, 0, 0)) - w.link_point(-1, btVector3(0, 0, 0));
    const btVector3 palm_z = w.link_point(-1, btVector3(0, 0, 1)) - w.link_point(-1, btVector3(0, 0, 0));
    near(palm_x, 0, -0.996, -0.094, 2e-3);
    near(palm_z, 0, -0.094, 0.996, 2e-3);
    // zero-angle link_3 origins, world: index, middle, ring, thumb
    near(w.link_point(3, btVector3(0, 0, 0)), -0.053, -0.224, 0.488, 1.5e-3);
    near(w.link_point(7, btVector3(0, 0, 0)), 0.0, -0.227, 0.488, 1.5e-3);
    near(w.link_point(11, btVector3(0, 0, 0)), 0.053, -0.224, 0.488, 1.5e-3);
    near(w.link_point(15, btVector3(0, 0, 0)), -0.123, -0.034, 0.493, 1.5e-3);
    // joint axes in the palm frame: index 1 (-0.0873, -0.9962, 0), thumb 2 (0, 0, 1) (robots.md 7.2)
    const btVector3 a1 = w.link_direction(1, btVector3(0, 0, 1)), a14 = w.link_direction(14, btVector3(0, 0, 1));
    const btVector3 px = palm_x, py = (w.link_point(-1, btVector3(0, 1, 0)) - w.link_point(-1, btVector3(0, 0, 0))), pz = palm_z;
    CHECK(a1.dot(px) == doctest::Approx(-0.0873).epsilon(0.02));
    CHECK(a1.dot(py) == doctest::Approx(-0.9962).epsilon(1e-3));
    CHECK(std::abs(a1.dot(pz)) < 1e-3);
    CHECK(a14.dot(pz) == doctest::Approx(1.0).epsilon(1e-3));
}
