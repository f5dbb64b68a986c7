// The baselines' parts: behaviour cloning on PPO's actor, the EUREKA loop on toy parts (fitness
// = ground-truth success, reward reflection along training, repairs, resume), the action
// recording the reward contract needs, the offline reward engineer (compiled through the real
// JIT path, fixed equal weights, EUREKA's tips applied mechanically) and the shared summary
// shape. Seeds are fixed (printed where they matter).
#include <elemental/rl/behaviour_cloning.hpp>
#include <elemental/loop/eureka_loop.hpp>
#include <elemental/run/methods.hpp>
#include <elemental/vlm/offline/rewards.hpp>
#include <elemental/features/build.hpp>
#include <elemental/vlm/offline/features.hpp>

#include "toy_problem.hpp"

#include <doctest/doctest.h>

#include <filesystem>
#include <unistd.h>

using namespace elemental;
namespace fs = std::filesystem;

namespace {

fs::path temp_dir(const char* name) {
    auto p = fs::temp_directory_path() / ("elemental_baselines_test_" + std::to_string(::getpid()) + "_" + name);
    fs::remove_all(p);
    return p;
}

using toy::point_env;

/// Picks the constant action in {-1, -0.5, 0, 0.5, 1} with the highest given return.
class constant_action_search {
public:
    template <class E>
    train_report train(E& env, const reward_fn& r, train_budget) {
        double best = -1e300;
        Eigen::VectorXf rew;
        train_report rep;
        for (float c : {-1.0f, -0.5f, 0.0f, 0.5f, 1.0f}) {
            env.reset();
            Eigen::MatrixXf a = Eigen::MatrixXf::Constant(1, env.num_envs(), c);
            double ret = 0, succ = 0;
            for (int t = 0; t < 20; ++t) {
                const auto& b = env.step(a);
                r(b, rew);
                ret += rew.sum();
                succ += b.success.mean();
            }
            rep.epoch_success.push_back(succ / 20);
            rep.epoch_episode_length.push_back(20);
            if (ret > best + 1e-9) {
                best = ret;
                action_ = c;
            }
        }
        rep.env_steps = 100 * env.num_envs();
        rep.final_episode_length = 20;
        return rep;
    }
    void act(const Eigen::MatrixXf& obs, Eigen::MatrixXf& a) { a = Eigen::MatrixXf::Constant(1, obs.cols(), action_); }

private:
    float action_ = 0;
};

/// A written reward over (x', a): "plus" rewards x near +1, "minus" near -1; both name an
/// "effort" term a^2 that only the recorded action can give.
class toy_reward {
public:
    explicit toy_reward(float target) : target_(target) {}
    const std::vector<std::string>& names() const { return names_; }
    void compute(const Eigen::MatrixXf& obs, const Eigen::MatrixXf& act, Eigen::MatrixXf& out) {
        out.resize(3, obs.cols());
        for (Eigen::Index i = 0; i < obs.cols(); ++i) {
            out(1, i) = -std::abs(obs(0, i) - target_);
            out(2, i) = act(0, i) * act(0, i);
            out(0, i) = out(1, i) - 0.01f * out(2, i);
        }
    }

private:
    float target_;
    std::vector<std::string> names_{"reward", "distance", "effort"};
};
static_assert(RewardFn<toy_reward>);
static_assert(RewardFn<reward_module>);

struct scripted_reflector {
    std::vector<std::string> drafts{"bad", "minus", "plus"};
    int draft_calls = 0, reflect_calls = 0, repair_calls = 0;
    std::string last_best_reply, last_feedback;
    prompt_set prompts_;
    const prompt_set& prompts() const { return prompts_; }
    std::vector<std::string> draft(const draft_context&, int n) {
        ++draft_calls;
        return {drafts.begin(), drafts.begin() + n};
    }
    std::vector<std::string> reflect(const draft_context&, const reflection_context& f, int n) {
        if (f.repair) {
            ++repair_calls;
            return {"plus"};
        }
        ++reflect_calls;
        last_best_reply = f.best_reply;
        last_feedback = f.feedback_text;
        return std::vector<std::string>(static_cast<std::size_t>(n), "minus");
    }
};

using toy_eureka = eureka_loop<point_env, toy_reward, constant_action_search, scripted_reflector>;

toy_eureka make_eureka(const fs::path& dir, eureka_config cfg) {
    static task_spec spec = point_env(1).spec();
    draft_context ctx;
    ctx.spec = &spec;
    auto builder = [](const std::string& reply) {
        feature_build<toy_reward> b;
        b.source = reply;
        if (reply == "plus") b.features.emplace(1.0f);
        else if (reply == "minus") b.features.emplace(-1.0f);
        else {
            b.tag = "elemental.compile.error";
            b.diagnostic = "feature.cpp:1: error: 'bad' was not declared";
        }
        return b;
    };
    prompt_set p;
    p.reflection = "Along training ({num_checkpoints} points):\n{policy_feedback}\n";
    p.code_output = "Write the reward.";
    p.repair = "Fix: {diagnostic}";
    scripted_reflector r;
    r.prompts_ = p;
    toy_eureka::parts parts{.reflector = std::move(r),
                            .build = builder,
                            .make_env = [](int n, std::uint64_t) { return std::make_unique<point_env>(n); },
                            .make_optimizer = [](std::uint64_t) { return constant_action_search{}; }};
    loop_callbacks quiet;
    quiet.log = [](const std::string&) {};
    return toy_eureka(cfg, std::move(parts), ctx, run_dir(dir), quiet);
}

task_spec four_dim_spec() {
    task_spec s;
    s.name = "toy4";
    s.obs_dim = 4;
    s.act_dim = 1;
    s.max_episode_length = 100;
    s.layout = {{"cart_position", 0, 1, "m"}, {"cart_velocity", 1, 2, "m/s"}, {"pole_angle", 2, 3, "rad"},
                {"pole_angular_velocity", 3, 4, "rad/s"}};
    return s;
}

} // namespace

TEST_CASE("behaviour cloning fits PPO's actor to the demonstration actions") {
    const std::uint64_t seed = 11;
    MESSAGE("seed " << seed);
    rng g(seed);
    Eigen::MatrixXf obs(4, 600), act(1, 600);
    for (int i = 0; i < 600; ++i) {
        for (int k = 0; k < 4; ++k) obs(k, i) = uniform(g, -1.0f, 1.0f) * (k + 1.0f);
        act(0, i) = std::clamp(0.8f * obs(0, i) - 0.3f * obs(2, i), -1.0f, 1.0f);
    }
    ppo_config pc;
    pc.hidden = {16, 16};
    ppo policy(4, 1, pc, seed);
    Eigen::MatrixXf before;
    policy.act(obs, before);
    const double var = (act.array() - act.mean()).square().mean();
    const double mse_before = (before - act).squaredNorm() / 600.0;
    bc_config bc;
    bc.epochs = 150;
    bc.minibatch_size = 64;
    const bc_report rep = behaviour_cloning(policy, obs, act, bc, seed);
    Eigen::MatrixXf after;
    policy.act(obs, after);
    const double mse_after = (after - act).squaredNorm() / 600.0;
    CHECK(rep.samples == 600);
    CHECK(rep.epoch_loss.back() < 0.2 * rep.epoch_loss.front());
    CHECK(mse_after < 0.1 * var);
    CHECK(mse_after < 0.2 * mse_before);
    // The same seed gives the same network.
    ppo again(4, 1, pc, seed);
    behaviour_cloning(again, obs, act, bc, seed);
    CHECK(again.actor().params() == policy.actor().params());
    CHECK_THROWS_WITH(behaviour_cloning(policy, obs, Eigen::MatrixXf(2, 600), bc, seed), doctest::Contains("[elemental.bc.shape]"));
    CHECK_THROWS_WITH(bc_config::from_json(json{{"epochs", 0}}), doctest::Contains("bc.epochs = 0 is outside"));
}

TEST_CASE("the reward contract sees the applied action: action_recording_env and reward_as_feature") {
    action_recording_env<point_env> env(std::make_unique<point_env>(3));
    env.reset();
    Eigen::MatrixXf a(1, 3);
    a << 0.5f, -3.0f, 2.0f;
    const step_batch& b = env.step(a);
    CHECK(env.last_actions()(0, 0) == 0.5f);
    CHECK(env.last_actions()(0, 1) == -1.0f);  // clamped as the task applies it
    toy_reward r(1.0f);
    reward_as_feature<toy_reward, point_env> f(r, env);
    Eigen::MatrixXf out;
    f.compute(b.next_obs, out);
    REQUIRE(out.rows() == 1);
    CHECK(out(0, 0) == doctest::Approx(-std::abs(0.05f - 1.0f) - 0.01f * 0.25f));
    CHECK(out(0, 2) == doctest::Approx(-std::abs(0.1f - 1.0f) - 0.01f * 1.0f));
}

TEST_CASE("checkpoint means and the reward-reflection lines") {
    const auto m = checkpoint_means({1, 2, 3, 4, 5, 6}, 3);
    REQUIRE(m.size() == 3);
    CHECK(m[0] == doctest::Approx(1.5));
    CHECK(m[2] == doctest::Approx(5.5));
    CHECK(checkpoint_means({1, 2}, 10).size() == 2);
    CHECK(reflection_line("upright", {0.5, 1.0}) == "upright: [0.5, 1], Max: 1, Mean: 0.75, Min: 0.5");
    // The offline engineer reads back what the loop writes.
    prompt_set p;
    p.reflection = "At {num_checkpoints} points:\n{policy_feedback}\nTips.";
    p.code_output = "Code.";
    const std::string text = format_reward_reflection(p, {{"upright", {0.5, 1.0}}, {"reward", {0.2, 0.4}}}, {10, 20}, {10, 20}, 2);
    const auto fb = vlm::parse_reward_feedback(text);
    REQUIRE(fb.ok);
    CHECK(fb.series.at("upright") == std::vector<double>{0.5, 1.0});
    CHECK(fb.series.at("task_success") == std::vector<double>{10, 20});
    CHECK(fb.series.count("episode_length") == 1);
}

TEST_CASE("EUREKA loop: fitness is ground-truth success, reflection gets the fittest reward and its training trace") {
    const auto dir = temp_dir("eureka");
    eureka_config cfg;
    cfg.iterations = 2;
    cfg.samples = 3;
    cfg.train_envs = 2;
    cfg.eval_envs = 2;
    cfg.checkpoints = 5;
    auto loop = make_eureka(dir, cfg);
    const json s = loop.run().to_json();
    // Iteration 1: "bad" is repaired into "plus"; "minus" drives the points away from x > 0.5.
    CHECK(loop.reflector().draft_calls == 1);
    CHECK(loop.reflector().repair_calls == 1);
    CHECK(loop.reflector().reflect_calls == 1);
    const auto& it0 = s["iterations"][0];
    CHECK(it0["code_execution_rate_first_try"].get<double>() == doctest::Approx(2.0 / 3.0));
    CHECK(it0["code_execution_rate"].get<double>() == doctest::Approx(1.0));
    CHECK(it0["candidates"][1]["eval"]["success"].get<double>() == doctest::Approx(0.0));
    // a = 0.5: past 0.5 from step 10 or 11 (float rounding decides step 10)
    CHECK(it0["candidates"][2]["eval"]["success"].get<double>() > 0.45);
    CHECK(it0["candidates"][2]["eval"]["success"].get<double>() < 0.6);
    CHECK(it0["best_sample"].get<int>() == 0);  // the repaired "plus" comes first among the fittest
    CHECK(loop.reflector().last_best_reply == "plus");
    // The reflection lists each component along training (5 checkpoints), then success.
    CHECK(loop.reflector().last_feedback.find("distance: [") != std::string::npos);
    CHECK(loop.reflector().last_feedback.find("effort: [") != std::string::npos);
    CHECK(loop.reflector().last_feedback.find("task_success: [") != std::string::npos);
    CHECK(loop.reflector().last_feedback.find("Along training (5 points)") != std::string::npos);
    // Iteration 2 only wrote "minus": the best overall stays iteration 1's.
    CHECK(s["best"]["iteration"].get<int>() == 0);
    CHECK(s["best"]["eval"]["reward_correlation"].get<double>() > 0.9);
    CHECK(fs::exists(dir / "iter_0/sample_0/attempt_0/diagnostic.txt"));
    CHECK(fs::exists(dir / "iter_0/sample_2/training.json"));
    std::int64_t steps = 0;
    for (const auto& it : s["iterations"])
        for (const auto& c : it["candidates"]) steps += c.value("env_steps", std::int64_t{0});
    CHECK(steps == 6 * 100 * 2);

    SUBCASE("a resumed run asks nothing and gives the same summary") {
        auto again = make_eureka(dir, cfg);
        const json s2 = again.run().to_json();
        CHECK(again.reflector().draft_calls + again.reflector().reflect_calls + again.reflector().repair_calls == 0);
        CHECK(s2 == s);
    }
    fs::remove_all(dir);
}

TEST_CASE("the offline backend answers the EUREKA contract with rewards that compile, weighted by a fixed rule") {
    const task_spec spec = four_dim_spec();
    rng g(3);
    Eigen::MatrixXf demo(4, 200), act(1, 200);
    for (int i = 0; i < 200; ++i) {
        demo(0, i) = 0.5f + 0.1f * uniform(g, -1, 1);  // held away from zero: "directional"
        for (int k = 1; k < 4; ++k) demo(k, i) = 0.05f * uniform(g, -1, 1);
        act(0, i) = uniform(g, -1, 1);
    }
    vlm::offline_backend backend(spec, demo);
    vlm::conversation reward_conv = {vlm::text_message("system", "float compute_reward(const float* obs_buf, ...)"),
                                     vlm::text_message("user", "Write a reward function.")};
    vlm::conversation feature_conv = {vlm::text_message("system", "void compute_feature(const float* obs_buf, ...)"),
                                      vlm::text_message("user", "Write a feature function.")};
    CHECK(vlm::is_reward_conversation(reward_conv));
    CHECK_FALSE(vlm::is_reward_conversation(feature_conv));
    CHECK(backend.complete(feature_conv, 1).choices[0].text.find("compute_feature") != std::string::npos);
    const auto replies = backend.complete(reward_conv, 3);
    REQUIRE(replies.choices.size() == 3);
    const jit_compiler jit;
    for (int k = 0; k < 3; ++k) {
        CAPTURE(k);
        const std::string& text = replies.choices[static_cast<std::size_t>(k)].text;
        CHECK(text.find("not a language model") != std::string::npos);
        auto c = build_reward(jit, text, spec, demo, act);
        REQUIRE_MESSAGE(c.ok(), c.diag.str());
        const auto terms = vlm::parse_offline_reward_spec(text);
        REQUIRE(c.module->names().size() == terms.size() + 1);
        CHECK(c.module->names()[0] == "reward");
        // The fixed rule: every term weighs 1/K, so the reward is the terms' mean.
        Eigen::MatrixXf out;
        c.module->compute(demo, act, out);
        const Eigen::VectorXf mean_terms = out.bottomRows(out.rows() - 1).colwise().mean().transpose();
        CHECK((out.row(0).transpose() - mean_terms).cwiseAbs().maxCoeff() < 1e-4f);
    }
    // No demonstration is read: the quantity the demonstration holds away from zero gets no
    // progress term (the task text asks for no direction).
    CHECK(replies.choices[1].text.find("cart_position_progress") == std::string::npos);
}

TEST_CASE("the offline EUREKA stand-in never reads the demonstrations: other demonstrations, the same bytes") {
    const task_spec spec = four_dim_spec();
    rng g(5);
    Eigen::MatrixXf a(4, 300), b(4, 50);
    for (int i = 0; i < 300; ++i)
        for (int k = 0; k < 4; ++k) a(k, i) = 0.5f + 0.1f * uniform(g, -1, 1);
    for (int i = 0; i < 50; ++i)
        for (int k = 0; k < 4; ++k) b(k, i) = -3.0f + 2.0f * uniform(g, -1, 1);
    vlm::offline_backend with_a(spec, a), with_b(spec, b);
    const vlm::conversation draft = {vlm::text_message("system", "float compute_reward(const float* obs_buf, ...)"),
                                     vlm::text_message("user", "Write a reward function.")};
    const auto ra = with_a.complete(draft, 3), rb = with_b.complete(draft, 3);
    REQUIRE(ra.choices.size() == 3);
    for (std::size_t k = 0; k < 3; ++k) CHECK(ra.choices[k].text == rb.choices[k].text);
    // ... and the reflection on the same feedback too.
    vlm::conversation reflect = draft;
    reflect.push_back(vlm::text_message("assistant", ra.choices[0].text));
    reflect.push_back(vlm::text_message("user", "cart_position_smallness: [0.9, 0.9, 0.9], Max: 0.9\n"
                                                "task_success: [10, 20, 30], Max: 30\n"));
    const auto fa = with_a.complete(reflect, 3), fb = with_b.complete(reflect, 3);
    for (std::size_t k = 0; k < 3; ++k) CHECK(fa.choices[k].text == fb.choices[k].text);
    CHECK(fa.choices[0].text != ra.choices[0].text);  // the reflection did change the reward
}

TEST_CASE("the offline EUREKA stand-in reads a direction from the task text, and limits from the layout") {
    task_spec spec = four_dim_spec();
    spec.layout[1].meaning = "velocity (m/s), x forward, y left";
    spec.layout[2].fail_below = -0.5;
    spec.layout[2].fail_above = 0.5;
    spec.description = "to make the cart run forward as fast as possible";
    std::string prose;
    const auto fwd = vlm::offline_reward_engineer(spec).draft(0, prose);
    spec.description = "to make the cart run backward as fast as possible";
    const auto bwd = vlm::offline_reward_engineer(spec).draft(0, prose);
    spec.description = "to balance the pole";
    const auto none = vlm::offline_reward_engineer(spec).draft(0, prose);
    auto find = [](const std::vector<vlm::offline_reward_term>& ts, const std::string& name) {
        for (const auto& t : ts)
            if (t.name == name) return t;
        return vlm::offline_reward_term{};
    };
    REQUIRE(find(fwd, "cart_velocity_progress").index.size() == 1);
    CHECK(find(fwd, "cart_velocity_progress").scale[0] > 0);
    CHECK(find(bwd, "cart_velocity_progress").scale[0] < 0);
    CHECK(find(none, "cart_velocity_progress").index.empty());
    // The pole angle: centred between its failure limits, scaled by half their distance.
    const auto pole = find(none, "pole_angle_smallness");
    REQUIRE(pole.index.size() == 1);
    CHECK(pole.center[0] == doctest::Approx(0.0));
    CHECK(pole.scale[0] == doctest::Approx(0.5));
}

TEST_CASE("offline reward reflection applies EUREKA's tips mechanically") {
    vlm::offline_reward_engineer eng(four_dim_spec());
    std::string prose;
    const auto prev = eng.draft(0, prose);
    REQUIRE(prev.size() == 4);
    vlm::parsed_reward_feedback fb;
    fb.series["cart_position_smallness"] = {0.9, 0.9, 0.9};  // flat and saturated
    fb.series["cart_velocity_smallness"] = {0.1, 0.5, 0.8};
    fb.series["pole_angle_smallness"] = {0.2, 0.4, 0.6};
    fb.series["pole_angular_velocity_smallness"] = {0.05, 0.07, 0.09};
    fb.series["task_success"] = {10, 50, 90};
    fb.ok = true;
    const auto v0 = eng.reflect(prev, fb, 0, prose);  // tip 2a: temperature of the flat term only
    REQUIRE(v0.size() == 4);
    CHECK(v0[0].scale[0] == doctest::Approx(prev[0].scale[0] * 0.5f));
    CHECK(v0[1].scale[0] == doctest::Approx(prev[1].scale[0]));
    const auto v1 = eng.reflect(prev, fb, 1, prose);  // tip 3: weights ~ 1/mean, summing to 1
    float sum = 0;
    for (const auto& t : v1) sum += t.weight;
    CHECK(sum == doctest::Approx(1.0f));
    CHECK(v1[3].weight > v1[0].weight);
    const auto v2 = eng.reflect(prev, fb, 2, prose);  // tip 2c: the flat term is dropped
    CHECK(v2.size() == 3);
    CHECK(v2[0].name == "cart_velocity_smallness");
    fb.series["task_success"] = {0, 0, 0};  // tip 1: rewrite the whole reward
    const auto r = eng.reflect(prev, fb, 0, prose);
    CHECK(r.front().kind != prev.front().kind);
    CHECK(prose.find("tip 1") != std::string::npos);
}

TEST_CASE("run_summary: one typed shape for every method, written and read back unchanged") {
    run_summary s;
    s.task = "cartpole";
    s.method = "eureka";
    s.seed = 7;
    s.wall_seconds = 12.5;
    iteration_result it;
    candidate_result a, b;
    a.dir = "iter_0/sample_0";
    a.env_steps = 10;
    a.usable = true;
    a.eval = eval_result{};
    a.eval->success = 3.0;
    b.dir = "iter_0/sample_1";
    b.env_steps = 5;
    it.candidates = {a, b};
    it.code_execution_rate = 0.5;
    it.code_execution_rate_first_try = 0.25;
    s.iterations = std::vector<iteration_result>{it};
    s.best = a;
    s.env_steps = s.candidate_env_steps();
    CHECK(s.env_steps == 15);
    const json j = s.to_json();
    CHECK(j["vlm"]["backend"] == "none");
    CHECK(j["best"]["eval"]["success"] == 3.0);
    CHECK(j["best"]["eval"]["reward_correlation"].is_null());  // NaN is written as null
    const run_summary back = run_summary::from_json(j);
    CHECK(back.to_json() == j);
    CHECK(back.code_execution_rates() == std::vector<double>{0.5});
    CHECK(back.code_execution_rates(true) == std::vector<double>{0.25});
    // A summary without a usable candidate keeps "best": null.
    run_summary none;
    CHECK(none.to_json()["best"].is_null());
    CHECK_FALSE(run_summary::from_json(none.to_json()).best.has_value());
    CHECK_THROWS_WITH(check_method("dagger"), doctest::Contains("[elemental.config.choice] --method \"dagger\""));
}
