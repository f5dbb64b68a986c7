// The loop's bookkeeping and the IRL direction on the toy problem of toy_problem.hpp.
#include <elemental/rl/ppo.hpp>

#include "toy_problem.hpp"

#include <doctest/doctest.h>

using namespace elemental;
using namespace elemental::toy;

TEST_CASE("an IRL step moves the policy's feature counts towards the demonstration's") {
    const auto dir = temp_dir("irl");
    loop_config cfg;
    cfg.iterations = 1;
    cfg.samples = 2;
    cfg.train_envs = 4;
    cfg.eval_envs = 4;
    cfg.irl.iterations = 3;
    auto loop = make_loop(dir, cfg);
    loop.reflector().drafts = {"good", "good"};
    const json s = loop.run().to_json();
    const json irl = read_json_file(dir / "iter_0/sample_0/irl.json");
    const auto& h = irl["history"];
    REQUIRE(h.size() == 3);
    auto gap = [](const json& step) {
        const auto d = from_json_vec(step["demo_counts"]);
        const auto p = from_json_vec(step["policy_counts"]);
        return (d - p).lpNorm<1>();
    };
    // Uniform theta rewards both features alike; the update shifts weight to near_plus, the
    // policy follows the demonstration towards +1, and the gap shrinks.
    CHECK(gap(h[1]) < gap(h[0]));
    const auto theta = from_json_vec(h[0]["theta"]);
    CHECK(theta(0) > theta(1));
    CHECK(theta.lpNorm<1>() == doctest::Approx(1.0));
    CHECK(s["best"]["eval"]["reward_correlation"].get<double>() > 0.5);
    std::filesystem::remove_all(dir);
}

TEST_CASE("counts from the training rollouts: the IRL step uses them instead of evaluation rollouts and still moves") {
    const auto dir = temp_dir("irl_train_counts");
    loop_config cfg;
    cfg.iterations = 1;
    cfg.samples = 1;
    cfg.train_envs = 4;
    cfg.eval_envs = 4;
    cfg.irl.iterations = 3;
    cfg.counts_from_training = true;
    auto loop = make_loop(dir, cfg);
    loop.reflector().drafts = {"good"};
    const json s = loop.run().to_json();
    const json irl = read_json_file(dir / "iter_0/sample_0/irl.json");
    const auto& h = irl["history"];
    REQUIRE(h.size() == 3);
    for (const auto& step : h) {
        // No evaluation rollout was made: the step's success is the training rollouts'.
        CHECK(step["success"] == step["train_final_success"]);
        CHECK(step["policy_episode_length"].get<double>() > 0);
    }
    CHECK(from_json_vec(h[0]["theta"])(0) > from_json_vec(h[0]["theta"])(1));
    CHECK(s["best"]["eval"]["episodes"].get<int>() == 4);  // the final evaluation still runs
    std::filesystem::remove_all(dir);
}

TEST_CASE("a failed check is re-prompted with its diagnostic, and everything lands in the run directory") {
    const auto dir = temp_dir("repair");
    loop_config cfg;
    cfg.iterations = 2;
    cfg.samples = 3;
    cfg.train_envs = 2;
    cfg.eval_envs = 2;
    cfg.irl.iterations = 2;
    auto loop = make_loop(dir, cfg);
    const json s = loop.run().to_json();
    CHECK(loop.reflector().draft_calls == 1);
    CHECK(loop.reflector().reflect_calls == 1);  // iteration 2 reflects on iteration 1's best
    CHECK(loop.reflector().repair_calls == 1);   // sample 0 was "bad" once
    CHECK(loop.reflector().last_repair_text.find("'bad' was not declared") != std::string::npos);
    const auto& c0 = s["iterations"][0]["candidates"][0];
    CHECK(c0["usable"].get<bool>());
    CHECK_FALSE(c0["usable_first_try"].get<bool>());
    CHECK(s["iterations"][0]["code_execution_rate_first_try"].get<double>() == doctest::Approx(2.0 / 3.0));
    CHECK(s["iterations"][0]["code_execution_rate"].get<double>() == doctest::Approx(1.0));
    CHECK(std::filesystem::exists(dir / "iter_0/sample_0/attempt_0/diagnostic.txt"));
    CHECK(std::filesystem::exists(dir / "iter_0/sample_0/attempt_1/reply.txt"));
    CHECK(std::filesystem::exists(dir / "iter_1/replies.json"));
    CHECK(read_file(dir / "iter_0/sample_1/feedback.txt").find("IRL feature weights: {'near_plus'") != std::string::npos);

    SUBCASE("a resumed run recomputes nothing and asks the reflector nothing") {
        auto again = make_loop(dir, cfg);
        const json s2 = again.run().to_json();
        CHECK(again.reflector().draft_calls == 0);
        CHECK(again.reflector().reflect_calls == 0);
        CHECK(again.reflector().repair_calls == 0);
        CHECK(s2 == s);
    }
    std::filesystem::remove_all(dir);
}

TEST_CASE("loop config: bad values name the key") {
    CHECK_THROWS_WITH(loop_config::from_json(json{{"selection", "best"}}),
                      doctest::Contains("[elemental.config.choice] loop.selection = \"best\""));
    CHECK_THROWS_WITH(loop_config::from_json(json{{"samples", 0}}), doctest::Contains("loop.samples = 0 is outside"));
}

TEST_CASE("Table 1's metric: per-step success over the final 100 steps, a step with no ended episode counting 0") {
    // 20-step episodes, all worlds in step: over steps 101..200 five steps end an episode (of
    // length 20) and 95 end none, so the reference's episode-length metric reads 5 x 20 / 100 = 1.
    toy::point_env env(3);
    task_spec& spec = const_cast<task_spec&>(env.spec());
    spec.success = success_kind::episode_length;
    const act_fn forward = [](const Eigen::MatrixXf& o, Eigen::MatrixXf& a) { a.setConstant(1, o.cols(), 1.0f); };
    CHECK(window_success(env, forward, 200) == doctest::Approx(1.0));
    // A per-step signal (x > 0.5: steps 6..20 of each episode) averages as it is: 75 / 100.
    spec.success = success_kind::mean_per_step;
    CHECK(window_success(env, forward, 200) == doctest::Approx(0.75));
    // step_success itself: no ended episode -> 0; else the mean length of those that ended.
    step_batch b;
    b.resize(1, 3);
    spec.success = success_kind::episode_length;
    CHECK(step_success(spec, b) == 0.0);
    b.done = {1, 0, 1};
    b.episode_length = {10, 99, 20};
    CHECK(step_success(spec, b) == doctest::Approx(15.0));
}

namespace {
/// The toy world, counting its resets.
struct counting_env : toy::point_env {
    using toy::point_env::point_env;
    int resets = 0;
    const Eigen::MatrixXf& reset() {
        ++resets;
        return toy::point_env::reset();
    }
};
} // namespace

TEST_CASE("PPO continues the episodes of its previous call when asked (one candidate = one training run)") {
    counting_env env(8);
    ppo_config cfg;
    cfg.hidden = {8};
    cfg.horizon = 7;  // 2 epochs = 14 steps: the 20-step episodes run on across calls
    cfg.minibatch_size = 8;
    ppo p(1, 1, cfg, 5);
    const reward_fn r = [](const step_batch& b, Eigen::VectorXf& out) { out = b.reward; };
    p.train(env, r, train_budget{2});
    CHECK(env.resets == 1);
    const train_report cont = p.train(env, r, train_budget{2, true});
    CHECK(env.resets == 1);  // no reset: the worlds went on from step 14
    // Steps 15..28 of the episodes: one ends at step 20 in every world.
    CHECK(cont.final_episode_length == doctest::Approx(20.0));
    p.train(env, r, train_budget{2});
    CHECK(env.resets == 2);  // the default starts from a reset
}
