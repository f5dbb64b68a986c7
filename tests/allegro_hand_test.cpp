// AllegroHand: spec and layout, the model's pose against robots.md 7, the ground-truth reward
// against a hand computation, goal resampling, every reset condition (fall, max consecutive
// successes, timeout, blow-up), the consecutive-successes metric, determinism, and two physics
// sanity checks: the cube rests still on the open hand, and a scripted finger motion turns it.
#include <elemental/demo/dataset.hpp>
#include <elemental/eval/rollout.hpp>
#include <elemental/rl/ppo.hpp>
#include <elemental/sim/vec_env.hpp>
#include <elemental/util/config.hpp>
#include <tasks/allegro_hand/allegro_hand.hpp>

#include <doctest/doctest.h>

#include "same_steps.hpp"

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

TEST_CASE("config.json: AllegroHandPPO.yaml's settings (widths halved, 4 minibatches of horizon 8 x 256 worlds) parse") {
    const json j = read_json_file(std::string(ELEMENTAL_SOURCE_DIR) + "/tasks/allegro_hand/config.json");
    CHECK_NOTHROW(tasks::allegro_hand_config::from_json(j.at("task")));
    const ppo_config p = ppo_config::from_json(j.at("ppo"));
    CHECK(p.horizon == 8);
    CHECK(p.mini_epochs == 5);
    CHECK(p.kl_threshold == doctest::Approx(0.016));
    CHECK(p.learning_rate == doctest::Approx(5e-4));
    CHECK(p.schedule_type == "standard"); // the yaml's schedule_type: once per mini-epoch
    CHECK(j.at("train").at("num_envs").get<int>() * p.horizon == 4 * p.minibatch_size);
}

TEST_CASE("model: the palm, the fingers and the thumb where robots.md 7.3 puts them, 16 links, masses of the URDF") {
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

namespace {

struct rest_result {
    double drift = 0, turn = 0, speed = 0, z = 0;
    double settled_y = 0; ///< where the cube came to rest along the fingers (start: -0.2)
};
/// The cube dropped from the reference's start pose onto the open hand: settle 0.5 s, then the
/// drift and turn over the next 2 s and the speed at the end.
rest_result rest_on_open_hand(const tasks::allegro_hand_config& cfg) {
    allegro_hand w(cfg, allegro_hand::make_spec(cfg));
    open_hand_start(w);
    std::array<double, 16> q{};
    q[12] = allegro_hand::lower(12);
    const auto a = action_for(q);
    for (int t = 0; t < 15; ++t) w.step(a.data());
    const btVector3 p0 = w.object_position();
    const btQuaternion r0 = w.object_orientation();
    double drift = 0, turn = 0;
    for (int t = 0; t < 60; ++t) {
        w.step(a.data());
        drift = std::max(drift, static_cast<double>((w.object_position() - p0).length()));
        turn = std::max(turn, angle_between(w.object_orientation(), r0));
    }
    return {drift, turn, static_cast<double>(w.object_velocity().length()), static_cast<double>(w.object_position().z()),
            static_cast<double>(p0.y())};
}

} // namespace

TEST_CASE("physics: the cube dropped on the open hand (the reference's palm-up pose) rests still for 2 s") {
    // Settings measured here (the header's Contact paragraph). Bullet multiplies the two shapes'
    // frictions: per-shape 1.0 and 0.5 (contact 1.0, 0.25) hold the cube on the 5.4 deg downhill
    // fingers (tan 5.4 deg = 0.095) where it lands at 10 and 20 iterations; per-shape 0.3 (contact
    // 0.09) lets it slide downhill (-y) until the fingertip pads stop it.
    for (double friction : {1.0, 0.5, 0.3}) {
        for (int iterations : {10, 20}) {
            auto cfg = config_of({{"friction", friction}, {"solver_iterations", iterations}});
            const rest_result r = rest_on_open_hand(cfg);
            std::printf("rest: friction %.2f (contact %.3f), %d iterations: settled at y %.4f, then drift %.5f m, turn %.5f rad, "
                        "final speed %.5f m/s, z %.4f\n",
                        friction, friction * friction, iterations, r.settled_y, r.drift, r.turn, r.speed, r.z);
            if (friction >= 0.5) CHECK(r.settled_y > -0.205);
            else CHECK(r.settled_y < -0.21);
        }
    }
    const rest_result r = rest_on_open_hand({});
    CHECK(r.z > 0.5);        // on the fingers, not fallen through
    CHECK(r.drift < 1e-3);   // less than 1 mm in 2 s
    CHECK(r.turn < 0.01);    // less than 0.6 deg
    CHECK(r.speed < 1e-3);
}

TEST_CASE("physics: curling the three fingers under the cube turns it towards the palm") {
    const tasks::allegro_hand_config cfg;
    allegro_hand w(cfg, allegro_hand::make_spec(cfg));
    open_hand_start(w);
    std::array<double, 16> q{};
    q[12] = allegro_hand::lower(12);
    for (int t = 0; t < 15; ++t) w.step(action_for(q).data());
    const btQuaternion r0 = w.object_orientation();
    const btVector3 p0 = w.object_position();
    // 1 s: joints 1 and 2 of index, middle and ring ramp from 0 to 0.8 rad, then hold 0.5 s
    for (int t = 0; t < 45; ++t) {
        const double s = std::min(1.0, (t + 1) / 30.0);
        for (int f = 0; f < 3; ++f) {
            q[static_cast<std::size_t>(4 * f + 1)] = 0.8 * s;
            q[static_cast<std::size_t>(4 * f + 2)] = 0.8 * s;
        }
        w.step(action_for(q).data());
    }
    const double turned = angle_between(w.object_orientation(), r0);
    const btVector3 p1 = w.object_position();
    std::printf("curl: turned %.3f rad, moved (%.4f, %.4f, %.4f) m\n", turned, p1.x() - p0.x(), p1.y() - p0.y(), p1.z() - p0.z());
    CHECK(turned > 0.35);
}

TEST_CASE("reward: compute_hand_reward on hand-computed states (distance, rotation, action penalty, success bonus, fall)") {
    const tasks::allegro_hand_config cfg;
    allegro_hand w(cfg, allegro_hand::make_spec(cfg));
    std::array<double, 16> q{}, qd{};
    std::array<float, 88> obs{};
    std::array<float, 16> a{};
    a.fill(0.5f); // sum a^2 = 4

    // 3 cm beside the goal position, turned 0.5 rad about z from the goal
    w.set_state(q, qd, allegro_hand::goal_position + btVector3(0.03, 0, 0), btQuaternion(btVector3(0, 0, 1), 0.5),
                btQuaternion::getIdentity());
    w.observe(obs.data());
    CHECK(obs[48] == doctest::Approx(0.03));
    CHECK(obs[61] == doctest::Approx(0.0));
    CHECK(obs[62] == doctest::Approx(-0.2));
    CHECK(obs[63] == doctest::Approx(0.52));
    CHECK(obs[67] == doctest::Approx(1.0)); // goal quaternion w
    CHECK(obs[70] == doctest::Approx(std::sin(0.25)));
    auto t = allegro_hand::reward_terms(obs.data(), a.data(), cfg);
    CHECK(t.goal_dist == doctest::Approx(0.03));
    CHECK(t.rot_dist == doctest::Approx(0.5));
    CHECK(t.total == doctest::Approx(-10 * 0.03 + 1.0 / (0.5 + 0.1) - 0.0002 * 4));
    CHECK_FALSE(t.goal_reached);
    CHECK_FALSE(t.fell);
    float r = 0, s = 0;
    CHECK_FALSE(w.evaluate(obs.data(), a.data(), r, s));
    CHECK(r == doctest::Approx(t.total));
    CHECK(s == 0.0f);

    // goal about x by 1.0 rad, cube about x by 1.05 rad: 0.05 rad left, a success (+250)
    w.set_state(q, qd, allegro_hand::goal_position, btQuaternion(btVector3(1, 0, 0), 1.05), btQuaternion(btVector3(1, 0, 0), 1.0));
    w.observe(obs.data());
    t = allegro_hand::reward_terms(obs.data(), a.data(), cfg);
    CHECK(t.rot_dist == doctest::Approx(0.05).epsilon(1e-3));
    CHECK(t.goal_reached);
    CHECK(t.total == doctest::Approx(1.0 / (0.05 + 0.1) - 0.0008 + 250).epsilon(1e-4));

    // the cube 0.25 m below the goal position: fallen (fall_penalty 0 adds nothing), the episode ends
    w.set_state(q, qd, allegro_hand::goal_position - btVector3(0, 0, 0.25), btQuaternion::getIdentity(),
                btQuaternion(btVector3(0, 1, 0), 2.0));
    w.observe(obs.data());
    t = allegro_hand::reward_terms(obs.data(), a.data(), cfg);
    CHECK(t.fell);
    CHECK(t.rot_dist == doctest::Approx(2.0).epsilon(1e-4));
    CHECK(t.total == doctest::Approx(-2.5 + 1.0 / 2.1 - 0.0008).epsilon(1e-4));
    CHECK(w.evaluate(obs.data(), a.data(), r, s));
    auto penal = config_of({{"fall_penalty", -100.0}});
    CHECK(allegro_hand::reward_terms(obs.data(), a.data(), penal).total == doctest::Approx(t.total - 100.0));
}

TEST_CASE("observation: joint positions scaled to [-1, 1], actions echoed, the rotation left to do as quat(obj) conj(quat(goal))") {
    const tasks::allegro_hand_config cfg;
    allegro_hand w(cfg, allegro_hand::make_spec(cfg));
    std::array<double, 16> q{}, qd{};
    for (int j = 0; j < 16; ++j) q[static_cast<std::size_t>(j)] = allegro_hand::lower(j) + 0.25 * (allegro_hand::upper(j) - allegro_hand::lower(j));
    const btQuaternion obj(btVector3(0, 1, 0), 0.7), goal(btVector3(1, 0, 0), -0.4);
    w.set_state(q, qd, allegro_hand::object_start, obj, goal);
    std::array<float, 88> o{};
    w.observe(o.data());
    for (int j = 0; j < 16; ++j) CHECK(o[static_cast<std::size_t>(j)] == doctest::Approx(-0.5));
    const btQuaternion d = obj * goal.inverse();
    for (int k = 0; k < 4; ++k) CHECK(o[static_cast<std::size_t>(68 + k)] == doctest::Approx(d[k]));
    CHECK(o[52] == doctest::Approx(std::sin(0.35))); // object quaternion y
    CHECK(o[64] == doctest::Approx(std::sin(-0.2))); // goal quaternion x
    std::array<float, 16> a{};
    for (int j = 0; j < 16; ++j) a[static_cast<std::size_t>(j)] = -1.0f + 0.125f * static_cast<float>(j);
    w.step(a.data());
    w.observe(o.data());
    for (int j = 0; j < 16; ++j) {
        CHECK(o[static_cast<std::size_t>(72 + j)] == a[static_cast<std::size_t>(j)]);
        // absolute targets: scale(a, lower, upper)
        CHECK(w.drive_target(j) == doctest::Approx(allegro_hand::lower(j) + 0.5 * (a[static_cast<std::size_t>(j)] + 1.0) *
                                                                            (allegro_hand::upper(j) - allegro_hand::lower(j))));
        CHECK(std::abs(o[static_cast<std::size_t>(32 + j)]) <= 10 * 0.5 + 1e-4); // drive torque x 10, within the effort
    }
    for (float x : o) CHECK(std::abs(x) <= 5.0f);
}

TEST_CASE("goal: reached goals count, pay the bonus, and are replaced at the start of the next step") {
    allegro_env env(tasks::allegro_hand_config{}, {.num_envs = 1, .threads = 1, .seed = 3});
    env.reset();
    auto& w = env.world(0);
    open_hand_start(w); // cube level and the goal level: already reached
    std::array<double, 16> q{};
    q[12] = allegro_hand::lower(12);
    const auto hold = action_for(q);
    Eigen::MatrixXf a = Eigen::Map<const Eigen::VectorXf>(hold.data(), 16);
    const auto& b = env.step(a);
    CHECK(b.reward[0] > 250.0f);
    CHECK(b.success[0] == 1.0f);
    CHECK_FALSE(b.done[0]);
    CHECK(w.goal_reset_pending());
    CHECK(b.obs(67, 0) == doctest::Approx(1.0)); // the observation still shows the goal just reached
    const btQuaternion old_goal = w.goal_orientation();
    env.step(a);
    CHECK_FALSE(w.goal_reset_pending());
    CHECK(angle_between(w.goal_orientation(), old_goal) > 0.1); // a new one (fresh Rx(pi r0) Ry(pi r1))
    CHECK(env.last().success[0] == 1.0f);                         // the count carries through the episode
    CHECK(env.last().obs(67, 0) == doctest::Approx(w.goal_orientation().w()));
}

TEST_CASE("resets: a fall ends the episode, max_consecutive_successes ends it when > 0, the timeout at 599, a blow-up is counted") {
    std::array<double, 16> q{}, qd{};
    Eigen::MatrixXf zero = Eigen::MatrixXf::Zero(16, 1);
    {
        allegro_env env(tasks::allegro_hand_config{}, {.num_envs = 1, .threads = 1, .seed = 1});
        env.reset();
        env.world(0).set_state(q, qd, btVector3(0, -0.2, 0.27), btQuaternion::getIdentity(), btQuaternion::getIdentity());
        const auto& b = env.step(zero); // 0.25 m below the goal position
        CHECK(b.done[0]);
        CHECK_FALSE(b.timeout[0]);
        CHECK(b.next_obs(50, 0) < 0.28f);
        CHECK(b.obs(50, 0) > 0.5f); // reset: back on the hand
    }
    {
        allegro_env env(config_of({{"max_consecutive_successes", 1}}), {.num_envs = 1, .threads = 1, .seed = 1});
        env.reset();
        open_hand_start(env.world(0));
        std::array<double, 16> h{};
        h[12] = allegro_hand::lower(12);
        const auto hold = action_for(h);
        const auto& b = env.step(Eigen::Map<const Eigen::VectorXf>(hold.data(), 16));
        CHECK(b.done[0]);
        CHECK_FALSE(b.timeout[0]);
        CHECK(b.success[0] == 1.0f);
        CHECK(env.world(0).successes() == 0); // a new episode
    }
    {
        // the default never ends an episode on successes; a 600-step episode times out at 599
        allegro_env env(config_of({{"max_episode_length", 600}, {"random_object_rotation", false}}), {.num_envs = 1, .threads = 1, .seed = 1});
        env.reset();
        open_hand_start(env.world(0));
        std::array<double, 16> h{};
        h[12] = allegro_hand::lower(12);
        const auto hold = action_for(h);
        const Eigen::MatrixXf a = Eigen::Map<const Eigen::VectorXf>(hold.data(), 16);
        int ended_at = -1;
        for (int t = 1; t <= 600 && ended_at < 0; ++t)
            if (env.step(a).done[0]) ended_at = t;
        CHECK(ended_at == 599);
        CHECK(env.last().timeout[0]);
        CHECK(env.last().episode_length[0] == 599);
    }
    {
        allegro_env env(tasks::allegro_hand_config{}, {.num_envs = 1, .threads = 1, .seed = 1});
        env.reset();
        std::array<double, 16> bad{};
        bad[1] = allegro_hand::upper(1) + 2.0; // far past its limit: the model is broken
        env.world(0).set_state(bad, qd, allegro_hand::object_start, btQuaternion::getIdentity(), btQuaternion::getIdentity());
        const auto& b = env.step(zero);
        CHECK(b.done[0]);
        CHECK(b.blowups == 1);
        CHECK(b.reward[0] == 0.0f);
    }
}

TEST_CASE("reset: the cube within 1 cm of its start in a random Rx Ry orientation, joints at 0.2 U(lower, upper) clamped, at rest") {
    const tasks::allegro_hand_config cfg;
    allegro_hand w(cfg, allegro_hand::make_spec(cfg));
    rng g(11);
    double turned = 0;
    for (int e = 0; e < 20; ++e) {
        w.reset(g);
        const btVector3 d = w.object_position() - allegro_hand::object_start;
        CHECK(std::abs(d.x()) <= 0.01 + 1e-9);
        CHECK(std::abs(d.y()) <= 0.01 + 1e-9);
        CHECK(std::abs(d.z()) <= 0.01 + 1e-9);
        CHECK(w.object_velocity().length() == 0.0);
        turned = std::max(turned, angle_between(w.object_orientation(), btQuaternion::getIdentity()));
        for (int j = 0; j < 16; ++j) {
            const double qj = w.joint_position(j), lo = allegro_hand::lower(j), hi = allegro_hand::upper(j);
            CHECK(qj >= lo);
            CHECK(qj <= hi);
            CHECK(qj <= std::max(0.2 * hi, lo) + 1e-9);
            CHECK(qj >= std::max(0.2 * lo, lo) - 1e-9);
        }
        CHECK(w.successes() == 0);
    }
    CHECK(turned > 1.0);
}

TEST_CASE("metric: consecutive_successes is IsaacGym's running average (factor 0.1) over finished episodes, carried otherwise") {
    const task_spec spec = allegro_hand::make_spec({});
    step_batch b;
    b.resize(88, 4);
    success_signal sig;
    CHECK(sig.step(spec, b) == 0.0); // no episode ended
    CHECK(std::isnan(step_success(spec, b)));
    b.done = {1, 1, 0, 0};
    b.success << 2, 0, 7, 7;
    CHECK(sig.step(spec, b) == doctest::Approx(0.1 * 1.0)); // 0.1 (2 + 0) / 2 + 0.9 x 0
    CHECK(step_success(spec, b) == doctest::Approx(1.0));
    b.done = {0, 0, 0, 0};
    CHECK(sig.step(spec, b) == doctest::Approx(0.1));
    b.done = {0, 0, 1, 0};
    b.success << 0, 0, 5, 7;
    CHECK(sig.step(spec, b) == doctest::Approx(0.1 * 5 + 0.9 * 0.1));
}

TEST_CASE("metric: a demonstration's success is its goal count at the last step") {
    demo_set d;
    d.success = success_kind::consecutive_successes;
    demo_trajectory t;
    t.obs.setZero(88, 4);
    t.success.resize(4);
    t.success << 0, 1, 1, 2;
    d.trajectories.push_back(t);
    CHECK(d.success_of(0) == 2.0);
}

TEST_CASE("lean rows: limit and drive rows with one articulated-body pass give Bullet's numbers to the bit") {
    tasks::allegro_hand_config lean, bullet;
    bullet.lean_rows = false;
    // Full-range random targets: drives saturate, joints reach their limits, the object falls and resets.
    const auto r = testing::same_steps<tasks::allegro_hand>(lean, bullet, 4, 3, 150, [](rng& g) { return uniform(g, -1.0f, 1.0f); });
    CHECK(r.differing == 0);
    CHECK(r.dones > 0);
    CHECK_FALSE(tasks::allegro_hand_config::from_json({{"lean_rows", false}}).lean_rows);
}

TEST_CASE("determinism: the same seed gives the same trajectory at 2 threads, another seed another one") {
    auto run = [](std::uint64_t seed) {
        allegro_env env(tasks::allegro_hand_config{}, {.num_envs = 4, .threads = 2, .seed = seed});
        env.reset();
        rng g(5);
        Eigen::MatrixXf a(16, 4);
        Eigen::MatrixXf trace(88, 4 * 40);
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

TEST_CASE("calibration: a uniform-random policy reaches no goal (paper's Random row: 0.00) and drops the cube within tens of steps") {
    allegro_env env(tasks::allegro_hand_config{}, {.num_envs = 16, .threads = 1, .seed = 42});
    rng g(9);
    int episodes = 0;
    std::int64_t steps = 0;
    const double success = window_success(
        env,
        [&](const Eigen::MatrixXf&, Eigen::MatrixXf& a) {
            a.resize(16, 16);
            for (int i = 0; i < a.size(); ++i) a.data()[i] = uniform(g, -1, 1);
            for (auto d : env.last().done) episodes += d;
            ++steps;
        },
        240);
    const double mean_length = 16.0 * static_cast<double>(steps) / std::max(episodes, 1);
    std::printf("random policy, 16 worlds x 240 steps: consecutive successes %.4f over the final 100 steps, %d episodes "
                "(mean length about %.1f steps), %lld blow-ups\n",
                success, episodes, mean_length, static_cast<long long>(env.last().blowups));
    CHECK(success < 0.05);
    CHECK(episodes > 16);
    CHECK(env.last().blowups == 0);
}

TEST_CASE("physics: a joint driven across its range stops at its limit and moves no faster than the URDF's 6.283 rad/s") {
    const tasks::allegro_hand_config cfg;
    allegro_hand w(cfg, allegro_hand::make_spec(cfg));
    std::array<double, 16> q{}, qd{};
    q[12] = allegro_hand::lower(12);
    q[5] = allegro_hand::lower(5); // middle_joint_1 at its lower limit, the cube away (on the floor)
    w.set_state(q, qd, btVector3(0.3, 0.3, 0.04), btQuaternion::getIdentity(), btQuaternion::getIdentity());
    std::array<float, 16> a = action_for(q);
    a[5] = 1.0f; // target: the upper limit
    double fastest = 0;
    for (int t = 0; t < 30; ++t) {
        w.step(a.data());
        fastest = std::max(fastest, std::abs(w.hand().getJointVel(5)));
    }
    std::printf("middle_joint_1 from lower to upper limit: fastest %.3f rad/s, final %.4f rad (upper %.4f)\n", fastest,
                w.joint_position(5), allegro_hand::upper(5));
    CHECK(fastest <= 6.283 + 1e-6);
    CHECK(fastest > 3.0);
    CHECK(w.joint_position(5) == doctest::Approx(allegro_hand::upper(5)).epsilon(0.01));
}

TEST_CASE("sparse solver iterations: the same steps to the bit as Bullet's iterations") {
    // Random targets: fingers on the cube, the cube falls and resets.
    testing::check_sparse_solve<tasks::allegro_hand>(4, 3, 150, [](rng& g) { return uniform(g, -1.0f, 1.0f); });
}
