// Ant: spec and layout, reset state, the ground-truth reward against a hand computation, the
// termination height, the foot sensors, the three variants, determinism across thread counts.
#include <elemental/rl/ppo.hpp>
#include <elemental/sim/vec_env.hpp>
#include <tasks/ant/ant.hpp>

#include <doctest/doctest.h>

#include "same_steps.hpp"

#include <array>
#include <cmath>

using namespace elemental;
using tasks::ant;
using ant_env = vec_env<ant>;

namespace {

tasks::ant_config config_of(const json& j) { return tasks::ant_config::from_json(j); }

/// Steps one world with a fixed pseudo-random action sequence; returns the last observation.
std::array<float, 60> roll(ant& w, int steps, std::uint64_t action_seed, std::array<float, 8>* last_action = nullptr) {
    rng g(action_seed);
    std::array<float, 8> a{};
    std::array<float, 60> obs{};
    for (int t = 0; t < steps; ++t) {
        for (auto& x : a) x = uniform(g, -1, 1);
        w.step(a.data());
    }
    w.observe(obs.data());
    if (last_action) *last_action = a;
    return obs;
}

} // namespace

TEST_CASE("spec: 60 observations in IsaacGym's named fields, 8 actions, source cut from the header") {
    const auto spec = ant::make_spec({});
    CHECK(spec.name == "ant");
    CHECK(spec.obs_dim == 60);
    CHECK(spec.act_dim == 8);
    CHECK(spec.max_episode_length == 1000);
    CHECK(spec.substeps == 2);
    CHECK(spec.control_dt == doctest::Approx(1.0 / 60.0));
    CHECK(spec.success == success_kind::mean_per_step);
    CHECK(spec.description == "to make the ant run forward as fast as possible");
    // The code comment of IsaacGym's compute_ant_observations: shapes 1,3,3,1,1,1,1,1,8,8,24,8.
    const std::vector<std::pair<std::string, int>> expect = {
        {"torso_height", 1},     {"torso_linear_velocity", 3}, {"torso_angular_velocity", 3}, {"yaw", 1},
        {"roll", 1},             {"angle_to_target", 1},       {"up_projection", 1},          {"heading_projection", 1},
        {"joint_positions", 8},  {"joint_velocities", 8},      {"foot_forces", 24},           {"previous_actions", 8}};
    REQUIRE(spec.layout.size() == expect.size());
    int at = 0;
    for (std::size_t k = 0; k < expect.size(); ++k) {
        CHECK(spec.layout[k].name == expect[k].first);
        CHECK(spec.layout[k].begin == at);
        CHECK(spec.layout[k].end - spec.layout[k].begin == expect[k].second);
        CHECK_FALSE(spec.layout[k].meaning.empty());
        at = spec.layout[k].end;
    }
    CHECK(at == 60);
    const std::string src(ant::observation_source());
    CHECK(src.find("void observe(float* obs_buf) const") != std::string::npos);
    CHECK(src.find("cfg_.reverse_observations ? o[59 - i] : o[i]") != std::string::npos);
    CHECK(src.find("elemental:observation") == std::string::npos);
}

TEST_CASE("reset: the reference initial state, every observation in its range") {
    ant_env env({}, {.num_envs = 16, .threads = 1, .seed = 4});
    const Eigen::MatrixXf obs = env.reset();
    for (int i = 0; i < 16; ++i) {
        CHECK(obs(0, i) == doctest::Approx(0.44));
        for (int k = 1; k < 7; ++k) CHECK(obs(k, i) == 0.0f); // torso at rest
        CHECK(obs(7, i) == 0.0f);                            // yaw
        CHECK(obs(8, i) == 0.0f);                            // roll
        CHECK(std::abs(obs(9, i)) < 1e-3f);                  // atan2(-0.44, 1000)
        CHECK(obs(10, i) == doctest::Approx(1.0));
        CHECK(obs(11, i) == doctest::Approx(1.0));
        for (int k = 12; k < 20; ++k) CHECK(std::abs(obs(k, i)) <= 1.0f);
        for (int k = 20; k < 28; ++k) CHECK(std::abs(obs(k, i)) <= 0.1f * 0.2f + 1e-6f);
        for (int k = 28; k < 60; ++k) CHECK(obs(k, i) == 0.0f);
    }
    // Ankles start at the limit nearest zero (+-30 deg) plus U(-0.2, 0.2): legs 1 and 4 near -1
    // of their scaled range, legs 2 and 3 near +1; hips near 0.
    const auto& w = env.world(0);
    const double ankle_range = w.joint_upper(1) - w.joint_lower(1);
    for (int i = 0; i < 16; ++i) {
        CHECK(obs(13, i) <= -1.0f + 2 * 0.2 / ankle_range + 1e-5);
        CHECK(obs(15, i) >= 1.0f - 2 * 0.2 / ankle_range - 1e-5);
        CHECK(std::abs(obs(12, i)) <= 2 * 0.2 / (w.joint_upper(0) - w.joint_lower(0)) + 1e-5);
    }
    CHECK(w.total_mass() == doctest::Approx(0.911).epsilon(0.01)); // nv_ant.xml at density 5
}

TEST_CASE("reward terms against a hand computation on a state") {
    const tasks::ant_config cfg;
    ant w(cfg, ant::make_spec(cfg));
    rng g(9);
    w.reset(g);
    roll(w, 40, 1);
    const btVector3 before = w.body().getBasePos();
    std::array<float, 8> a{};
    const auto obs = roll(w, 1, 2, &a);
    const btVector3 after = w.body().getBasePos();
    float reward = 0, success = 0;
    const bool fell = w.evaluate(obs.data(), a.data(), reward, success);
    REQUIRE_FALSE(fell);

    const double dt = 1.0 / 60.0;
    const double progress = (std::hypot(1000.0 - before.x(), before.y()) - std::hypot(1000.0 - after.x(), after.y())) / dt;
    const double heading = obs[11] > 0.8f ? 0.5 : 0.5 * obs[11] / 0.8;
    const double up = obs[10] > 0.93f ? 0.1 : 0.0;
    double actions_cost = 0, electricity = 0, at_limit = 0;
    for (int j = 0; j < 8; ++j) {
        actions_cost += a[j] * a[j];
        electricity += std::abs(a[j] * obs[20 + j]);
        at_limit += obs[12 + j] > 0.99f;
    }
    const double expect = progress + 0.5 + up + heading - 0.005 * actions_cost - 0.05 * electricity - 0.1 * at_limit;
    CHECK(success == doctest::Approx(progress).epsilon(1e-5));
    CHECK(reward == doctest::Approx(expect).epsilon(1e-5));
    // The observation's own pieces agree with the state they come from.
    CHECK(obs[0] == doctest::Approx(after.z()));
    for (int j = 0; j < 8; ++j) CHECK(obs[52 + j] == a[j]);
    for (int j = 0; j < 8; ++j)
        CHECK(obs[20 + j] == doctest::Approx(0.2 * w.body().getJointVel(j)));

    // A state at a joint limit pays the limit cost; a hand-built observation checks each term.
    std::array<float, 60> o{};
    o[0] = 0.5f;
    o[10] = 0.95f; // up
    o[11] = 0.4f;  // heading below 0.8: 0.5 * 0.4 / 0.8
    o[12] = 1.0f;  // one joint at its upper limit
    o[13] = 0.995f;
    o[20] = 2.0f;
    const std::array<float, 8> act = {1.0f, 0.5f, 0, 0, 0, 0, 0, 0};
    const auto t = w.reward_terms(o.data(), act.data(), 0.25);
    CHECK(t.heading == doctest::Approx(0.25));
    CHECK(t.up == doctest::Approx(0.1));
    CHECK(t.dof_at_limit == 2);
    CHECK(t.actions_cost == doctest::Approx(1.25));
    CHECK(t.electricity_cost == doctest::Approx(2.0));
    CHECK(t.total == doctest::Approx(0.25 + 0.5 + 0.1 + 0.25 - 0.005 * 1.25 - 0.05 * 2.0 - 0.1 * 2));
}

TEST_CASE("the torso below 0.31 m ends the episode with the death cost") {
    const tasks::ant_config cfg;
    ant w(cfg, ant::make_spec(cfg));
    rng g(1);
    w.reset(g);
    std::array<float, 60> obs{};
    const std::array<float, 8> a{};
    float r = 0, s = 0;
    w.body().setBasePos(btVector3(0, 0, 0.32));
    w.observe(obs.data());
    CHECK_FALSE(w.evaluate(obs.data(), a.data(), r, s));
    CHECK(r > 0.0f);
    w.body().setBasePos(btVector3(0, 0, 0.30));
    w.observe(obs.data());
    CHECK(w.evaluate(obs.data(), a.data(), r, s));
    CHECK(r == -2.0f);

    // Through the vectorised env: an ant turned on its back falls onto its torso sphere
    // (r 0.25). Upright it cannot get that low: the ankles' 30 deg limit keeps it above 0.36 m.
    ant_env env({}, {.num_envs = 4, .threads = 1, .seed = 2});
    env.reset();
    for (int i = 0; i < 4; ++i) {
        env.world(i).body().setWorldToBaseRot(btQuaternion(btVector3(1, 0, 0), M_PI));
        env.world(i).sync_transforms();
    }
    const Eigen::MatrixXf zero = Eigen::MatrixXf::Zero(8, 4);
    int fell = 0;
    for (int t = 0; t < 120 && fell < 4; ++t) {
        const auto& b = env.step(zero);
        for (int i = 0; i < 4; ++i)
            if (b.done[i]) {
                ++fell;
                CHECK(b.reward[i] == -2.0f);
                CHECK(b.next_obs(0, i) < 0.31f);
                CHECK(b.next_obs(10, i) < 0.0f); // upside down
                CHECK_FALSE(b.timeout[i]);
                CHECK(b.obs(0, i) == doctest::Approx(0.44)); // post-reset observation
            }
    }
    CHECK(fell == 4);
}

TEST_CASE("foot sensors: standing still, the vertical contact forces carry the body weight") {
    const tasks::ant_config cfg;
    ant w(cfg, ant::make_spec(cfg));
    rng g(3);
    w.reset(g);
    const std::array<float, 8> zero{};
    for (int t = 0; t < 180; ++t) w.step(zero.data());
    std::array<float, 60> obs{};
    w.observe(obs.data());
    double fz = 0, fxy = 0;
    for (int f = 0; f < 4; ++f) {
        fz += obs[28 + 6 * f + 2] / 0.1;
        fxy += std::hypot(obs[28 + 6 * f], obs[28 + 6 * f + 1]) / 0.1;
        CHECK(obs[28 + 6 * f + 2] > 0.0f); // every foot on the ground
    }
    CHECK(fz == doctest::Approx(w.total_mass() * 9.81).epsilon(0.03));
    CHECK(fxy < 0.5 * fz);
    CHECK(std::abs(obs[1]) < 0.05f); // at rest
}

TEST_CASE("pushing the shins down lifts the torso (action signs follow nv_ant.xml)") {
    const tasks::ant_config cfg;
    ant w(cfg, ant::make_spec(cfg));
    rng g(5);
    w.reset(g);
    std::array<float, 8> a{};
    for (int t = 0; t < 60; ++t) w.step(a.data());
    const double z0 = w.body().getBasePos().z();
    for (int leg = 0; leg < 4; ++leg) a[2 * leg + 1] = (leg == 0 || leg == 3) ? 0.5f : -0.5f;
    for (int t = 0; t < 30; ++t) w.step(a.data());
    CHECK(w.body().getBasePos().z() > z0 + 0.1);
}

TEST_CASE("variant keys: defaults, overrides and bad values") {
    CHECK(config_of(json::object()).physics.gravity_z == doctest::Approx(-9.81));
    CHECK(config_of({{"variant", "low_gravity"}}).physics.gravity_z == doctest::Approx(-5.0));
    CHECK(config_of({{"variant", "reversed_obs"}}).reverse_observations);
    CHECK(config_of({{"variant", "backward"}}).target_x == doctest::Approx(-1000.0));
    CHECK(config_of({{"variant", "low_gravity"}, {"gravity_z", -3.0}}).physics.gravity_z == doctest::Approx(-3.0));
    auto tag_of = [](const json& j) {
        try {
            config_of(j);
        } catch (const config_error& e) {
            return e.tag();
        }
        return std::string("none");
    };
    CHECK(tag_of({{"variant", "upside_down"}}) == "elemental.config.choice");
    CHECK(tag_of({{"gravity", -5.0}}) == "elemental.config.unknown_key");
    CHECK(tag_of({{"termination_height", -1.0}}) == "elemental.config.range");
    CHECK(tag_of({{"target_x", 0.0}}) == "elemental.config.range");
    CHECK(ant::make_spec(config_of({{"variant", "backward"}})).description ==
          "to make the ant run backward as fast as possible");
}

TEST_CASE("solver settings: the config keys reach Bullet's solver, and the residual threshold ends iterations early") {
    CHECK(config_of(json::object()).physics.residual_threshold == 0.0);
    const tasks::ant_config c = config_of({{"solver_iterations", 20}, {"solver_residual_threshold", 1e-4}});
    CHECK(c.physics.solver_iterations == 20);
    CHECK(c.physics.residual_threshold == doctest::Approx(1e-4));
    const ant w(c, ant::make_spec(c));
    const btContactSolverInfo& info = w.physics().dynamics().getSolverInfo();
    CHECK(info.m_numIterations == 20);
    CHECK(info.m_leastSquaresResidualThreshold == doctest::Approx(1e-4));
    try {
        config_of({{"solver_residual_threshold", 2.0}});
        FAIL("a threshold above 1 was accepted");
    } catch (const config_error& e) {
        CHECK(e.tag() == "elemental.config.range");
        CHECK(std::string(e.what()).find("solver_residual_threshold") != std::string::npos);
    }
    // With a loose threshold the solver stops before its iterations: the same worlds under the
    // same actions then take another path than with every iteration run.
    auto roll = [](double threshold) {
        tasks::ant_config cfg;
        cfg.physics.residual_threshold = threshold;
        vec_env<ant> env(cfg, {.num_envs = 4, .threads = 1, .seed = 5});
        env.reset();
        rng g(8);
        Eigen::MatrixXf a(8, 4);
        for (int t = 0; t < 60; ++t) {
            for (int i = 0; i < a.size(); ++i) a.data()[i] = uniform(g, -1.0f, 1.0f);
            env.step(a);
        }
        return Eigen::MatrixXf(env.last().obs);
    };
    const Eigen::MatrixXf full = roll(0.0);
    CHECK(roll(0.0) == full);
    CHECK((roll(1e-2) - full).cwiseAbs().maxCoeff() > 1e-4f);
}

TEST_CASE("lean joint-limit rows: the same steps to the bit as Bullet's own row setup") {
    tasks::ant_config lean, bullet;
    bullet.lean_limit_rows = false;
    // Bang-bang actions drive the joints into their limits, so limit rows are made.
    const auto r = testing::same_steps<ant>(lean, bullet, 8, 11, 300, [](rng& g) { return uniform(g, -1.0f, 1.0f) < 0 ? -1.0f : 1.0f; });
    CHECK(r.differing == 0);
    CHECK(r.dones > 0); // resets were part of the comparison
    CHECK(config_of({{"lean_limit_rows", false}}).lean_limit_rows == false);
    CHECK(config_of(json::object()).lean_limit_rows);
}

TEST_CASE("lean collision: the same steps to the bit as stepSimulation's full collision detection") {
    tasks::ant_config lean, full;
    full.lean_collision = false;
    // Bang-bang actions: feet strike and leave the ground, torsos fall and episodes restart.
    const auto r = testing::same_steps<ant>(lean, full, 8, 13, 400, [](rng& g) { return uniform(g, -1.0f, 1.0f) < 0 ? -1.0f : 1.0f; });
    CHECK(r.differing == 0);
    CHECK(r.dones > 0);
    CHECK(config_of({{"lean_collision", false}}).lean_collision == false);
    CHECK(config_of(json::object()).lean_collision);
}

TEST_CASE("reversed_obs: the reverse permutation of the normal observation on the same state") {
    const auto normal_cfg = config_of(json::object());
    const auto rev_cfg = config_of({{"variant", "reversed_obs"}});
    ant a(normal_cfg, ant::make_spec(normal_cfg)), b(rev_cfg, ant::make_spec(rev_cfg));
    rng ga(7), gb(7);
    a.reset(ga);
    b.reset(gb);
    std::array<float, 8> act{};
    const auto oa = roll(a, 50, 3, &act);
    const auto ob = roll(b, 50, 3);
    for (int i = 0; i < 60; ++i) CHECK(ob[i] == oa[59 - i]);
    float ra = 0, sa = 0, rb = 0, sb = 0;
    CHECK(a.evaluate(oa.data(), act.data(), ra, sa) == b.evaluate(ob.data(), act.data(), rb, sb));
    CHECK(ra == rb);
    CHECK(sa == sb);
    // The layout follows: same fields, mirrored ranges, listed by position.
    const auto sn = ant::make_spec(normal_cfg), sr = ant::make_spec(rev_cfg);
    REQUIRE(sr.layout.size() == sn.layout.size());
    CHECK(sr.layout.front().name == "previous_actions");
    CHECK(sr.layout.front().begin == 0);
    for (const auto& f : sn.layout) {
        const auto it = std::find_if(sr.layout.begin(), sr.layout.end(), [&](const obs_field& g) { return g.name == f.name; });
        REQUIRE(it != sr.layout.end());
        CHECK(it->begin == 60 - f.end);
        CHECK(it->end == 60 - f.begin);
    }
    CHECK(sr.field_of(59)->name == "torso_height");
}

TEST_CASE("low_gravity: the ant falls slower") {
    auto drop = [](const json& j) {
        auto cfg = config_of(j);
        cfg.start_height = 2.0; // free fall for the whole measurement
        ant w(cfg, ant::make_spec(cfg));
        rng g(1);
        w.reset(g);
        const std::array<float, 8> zero{};
        for (int t = 0; t < 20; ++t) w.step(zero.data());
        return 2.0 - w.body().getBasePos().z();
    };
    const double t = 20.0 / 60.0;
    const double normal = drop(json::object()), low = drop({{"variant", "low_gravity"}});
    CHECK(normal == doctest::Approx(0.5 * 9.81 * t * t).epsilon(0.05));
    CHECK(low == doctest::Approx(0.5 * 5.0 * t * t).epsilon(0.05));
    CHECK(low < 0.6 * normal);
}

TEST_CASE("backward: the target lies behind, progress and heading flip sign on the same motion") {
    const auto fwd_cfg = config_of(json::object());
    const auto back_cfg = config_of({{"variant", "backward"}});
    ant a(fwd_cfg, ant::make_spec(fwd_cfg)), b(back_cfg, ant::make_spec(back_cfg));
    rng ga(11), gb(11);
    a.reset(ga);
    b.reset(gb);
    std::array<float, 8> act{};
    double moved = 0;
    for (int k = 0; k < 20; ++k) {
        const auto oa = roll(a, 5, 100 + k, &act);
        const auto ob = roll(b, 5, 100 + k);
        // Identical physics: the variant changes only what is measured.
        CHECK(oa[0] == ob[0]);
        CHECK(oa[1] == ob[1]);
        // Equal and opposite up to the sideways drift y seen from 1000 m: O(|y| / 1000).
        CHECK(std::abs(ob[11] + oa[11]) < 5e-3f);
        float r = 0, sa = 0, sb = 0;
        a.evaluate(oa.data(), act.data(), r, sa);
        b.evaluate(ob.data(), act.data(), r, sb);
        CHECK(std::abs(sb + sa) < 1e-2f);
        moved += std::abs(sa);
    }
    CHECK(moved > 0.1); // the ant did move, so the sign check meant something
}

TEST_CASE("same seed gives identical trajectories whatever the thread count") {
    auto run = [](int threads) {
        ant_env env({}, {.num_envs = 9, .threads = threads, .seed = 13});
        env.reset();
        Eigen::MatrixXf a(8, 9);
        rng g(5);
        Eigen::MatrixXf acc = Eigen::MatrixXf::Zero(60, 9);
        double rew = 0;
        int done = 0;
        for (int t = 0; t < 200; ++t) {
            for (int i = 0; i < a.size(); ++i) a.data()[i] = uniform(g, -1, 1);
            const auto& b = env.step(a);
            acc += b.obs;
            rew += b.reward.sum();
            for (int i = 0; i < 9; ++i) done += b.done[i];
        }
        return std::make_tuple(acc, rew, done);
    };
    const auto [o1, r1, d1] = run(1);
    const auto [o2, r2, d2] = run(2);
    CHECK((o1 - o2).cwiseAbs().maxCoeff() == 0.0f);
    CHECK(r1 == r2);
    CHECK(d1 == d2);
    CHECK(o1.allFinite());
}

static_assert(Environment<ant_env>, "vec_env<ant> is an Environment");

TEST_CASE("a state outside the physical range is reported as a blow-up and reset") {
    ant_env env({}, {.num_envs = 2, .threads = 1, .seed = 6});
    env.reset();
    env.world(1).body().setJointVel(3, 5000.0); // far beyond max_joint_speed
    const Eigen::MatrixXf zero = Eigen::MatrixXf::Zero(8, 2);
    const auto& b = env.step(zero);
    CHECK(b.blowups == 1);
    CHECK(b.done[1]);
    CHECK_FALSE(b.done[0]);
    CHECK(b.reward[1] == 0.0f);
    CHECK(b.obs(0, 1) == doctest::Approx(0.44)); // reset
    CHECK(b.obs.allFinite());
}

TEST_CASE("the committed experts: forward running, and the reversed_obs expert is its exact re-indexing") {
    const std::string dir = std::string(ELEMENTAL_SOURCE_DIR) + "/tasks/ant/";
    ppo expert = ppo::from_json(read_json_file(dir + "expert.json"));
    ppo reversed = ppo::from_json(read_json_file(dir + "expert_reversed_obs.json"));
    ant_env normal_env({}, {.num_envs = 2, .threads = 1, .seed = 21});
    ant_env rev_env(config_of({{"variant", "reversed_obs"}}), {.num_envs = 2, .threads = 1, .seed = 21});
    Eigen::MatrixXf on = normal_env.reset(), orv = rev_env.reset(), an(8, 2), ar(8, 2);
    double progress = 0, max_diff = 0;
    const int steps = 300;
    for (int t = 0; t < steps; ++t) {
        expert.act(on, an);
        reversed.act(orv, ar);
        max_diff = std::max(max_diff, static_cast<double>((an - ar).cwiseAbs().maxCoeff()));
        on = normal_env.step(an).obs;
        progress += normal_env.last().success.mean();
        orv = rev_env.step(an).obs; // same actions: the two worlds stay in the same state
    }
    CHECK(max_diff < 1e-4);
    MESSAGE("expert mean progress over " << steps << " steps: " << progress / steps << " m/s");
    CHECK(progress / steps > 1.0);
}

TEST_CASE("sparse solver iterations: the same steps to the bit as Bullet's iterations") {
    // Bang-bang actions: limit rows and four feet on the ground.
    testing::check_sparse_solve<tasks::ant>(8, 11, 300, [](rng& g) { return uniform(g, -1.0f, 1.0f) < 0 ? -1.0f : 1.0f; });
}
