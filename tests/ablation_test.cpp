// Each ablation of the paper changes exactly the part it names.
//
// 1. On the loop with toy parts (a 1-D point world, an optimiser that searches constant
//    actions, scripted replies): no gradient normalisation (Eq. 5) and no weight normalisation
//    (Eq. 6) leave the replies, the demonstration counts and the first policy training alone and
//    change theta from the first update on; no self-reflection never hands feedback to the
//    model (repairs still get their diagnostic).
// 2. Through `elemental run` on Cartpole (tiny budget): each flag changes exactly one key of
//    the resolved config; --demo-input none sends no image, text sends the text demonstration
//    instead, random_visual sends the random policy's picture; the same flags change real PPO
//    runs as in (1); and the offline engineer, which reads neither image nor text demo, gives
//    the same replies and results for all demo inputs (why `elemental table` does not rerun them).
#include <elemental/util/sha256.hpp>
#include <elemental/loop/elemental_loop.hpp>
#include <elemental/loop/reflector.hpp>

#include "toy_problem.hpp"

#include <doctest/doctest.h>

#include <cstdlib>
#include <filesystem>
#include <unistd.h>

using namespace elemental;
namespace fs = std::filesystem;

namespace {

fs::path temp_dir(const std::string& name) {
    auto p = fs::temp_directory_path() / ("elemental_ablation_test_" + std::to_string(::getpid()) + "_" + name);
    fs::remove_all(p);
    return p;
}

using toy::point_env;

/// Picks the best constant action on the given reward, and records the rewards it was given.
class constant_action_search {
public:
    template <class E>
    train_report train(E& env, const reward_fn& r, train_budget) {
        double best = -1e300;
        Eigen::VectorXf rew;
        for (float c : {-1.0f, -0.5f, 0.0f, 0.5f, 1.0f}) {
            env.reset();
            Eigen::MatrixXf a = Eigen::MatrixXf::Constant(1, env.num_envs(), c);
            double ret = 0;
            for (int t = 0; t < 20; ++t) {
                r(env.step(a), rew);
                ret += rew.sum();
            }
            if (ret > best + 1e-9) {
                best = ret;
                action_ = c;
            }
        }
        train_report rep;
        rep.env_steps = 100 * env.num_envs();
        rep.final_episode_length = 20;
        return rep;
    }
    void act(const Eigen::MatrixXf& obs, Eigen::MatrixXf& a) { a = Eigen::MatrixXf::Constant(1, obs.cols(), action_); }

private:
    float action_ = 0;
};

using toy::two_features;

/// Records what the loop hands it.
struct counting_reflector {
    int drafts = 0, feedback_reflections = 0, repairs = 0;
    std::vector<std::string> script{"bad", "good"};
    prompt_set prompts_ = prompt_set::load();
    const prompt_set& prompts() const { return prompts_; }
    std::vector<std::string> draft(const draft_context&, int n) {
        ++drafts;
        return {script.begin(), script.begin() + n};
    }
    std::vector<std::string> reflect(const draft_context&, const reflection_context& f, int n) {
        if (f.repair) ++repairs;
        else ++feedback_reflections;
        return std::vector<std::string>(static_cast<std::size_t>(n), "good");
    }
};

demo_states point_demo() {
    demo_states d;
    for (int k = 0; k < 3; ++k) {
        Eigen::MatrixXf t(1, 20);
        for (int s = 0; s < 20; ++s) t(0, s) = std::min(1.0f, 0.1f * (s + 1));
        d.trajectories.push_back(t);
    }
    return d;
}

template <class R>
json run_toy(const fs::path& dir, loop_config cfg, R reflector, R** out = nullptr) {
    static task_spec spec = point_env(1).spec();
    draft_context ctx;
    ctx.spec = &spec;
    auto builder = [](const std::string& reply) {
        feature_build<two_features> b;
        b.source = reply;
        if (reply == "good") b.features.emplace();
        else {
            b.tag = "elemental.compile.error";
            b.diagnostic = "error";
        }
        return b;
    };
    using loop_t = elemental_loop<point_env, two_features, constant_action_search, R>;
    typename loop_t::parts parts{.reflector = std::move(reflector),
                                 .build = builder,
                                 .make_env = [](int n, std::uint64_t) { return std::make_unique<point_env>(n); },
                                 .make_optimizer = [](std::uint64_t) { return constant_action_search{}; }};
    loop_callbacks quiet;
    quiet.log = [](const std::string&) {};
    loop_t loop(cfg, std::move(parts), task_inputs{ctx, point_demo()}, run_dir(dir), quiet);
    json s = loop.run().to_json();
    if (out) **out = loop.reflector();
    return s;
}

loop_config toy_config() {
    loop_config c;
    c.iterations = 2;
    c.samples = 1;
    c.train_envs = 2;
    c.eval_envs = 2;
    c.irl.iterations = 3;
    return c;
}

json irl_history(const fs::path& dir) { return read_json_file(dir / "iter_0/sample_0/irl.json")["history"]; }

std::string slurp(const fs::path& p) { return read_file(p); }

/// Paths (a/b/c) of the leaves where two JSON documents differ.
void json_diff(const json& a, const json& b, const std::string& at, std::vector<std::string>& out) {
    if (a.is_object() && b.is_object()) {
        for (const auto& [k, v] : a.items()) json_diff(v, b.contains(k) ? b[k] : json(), at + "/" + k, out);
        for (const auto& [k, v] : b.items())
            if (!a.contains(k)) out.push_back(at + "/" + k);
        return;
    }
    if (a != b) out.push_back(at);
}

} // namespace

TEST_CASE("toy loop: no gradient normalisation changes only the update of theta (Eq. 5)") {
    const auto da = temp_dir("gn_on"), db = temp_dir("gn_off");
    loop_config on = toy_config(), off = toy_config();
    off.irl.normalize_gradient = false;
    run_toy(da, on, counting_reflector{});
    run_toy(db, off, counting_reflector{});
    CHECK(slurp(da / "iter_0/replies.json") == slurp(db / "iter_0/replies.json"));  // same replies
    const json ha = irl_history(da), hb = irl_history(db);
    // Same demonstration counts, same first training (theta starts uniform), same gradient...
    CHECK(ha[0]["theta_before"] == hb[0]["theta_before"]);
    CHECK(ha[0]["demo_counts"] == hb[0]["demo_counts"]);
    CHECK(ha[0]["policy_counts"] == hb[0]["policy_counts"]);
    CHECK(ha[0]["gradient"] == hb[0]["gradient"]);
    // ... and a different step: normalised to |step|_1 = alpha = 1, or the raw gradient.
    const auto ga = from_json_vec(ha[0]["applied"]), gb = from_json_vec(hb[0]["applied"]);
    CHECK(ga.lpNorm<1>() == doctest::Approx(1.0));
    CHECK(gb.lpNorm<1>() == doctest::Approx(from_json_vec(hb[0]["gradient"]).lpNorm<1>()));
    CHECK(ha[0]["theta"] != hb[0]["theta"]);
    // Weights are L1-normalised in both (that is the other ablation).
    CHECK(from_json_vec(hb[0]["theta"]).lpNorm<1>() == doctest::Approx(1.0));
    fs::remove_all(da);
    fs::remove_all(db);
}

TEST_CASE("toy loop: no weight normalisation changes only the renormalisation of theta (Eq. 6)") {
    const auto da = temp_dir("wn_on"), db = temp_dir("wn_off");
    loop_config on = toy_config(), off = toy_config();
    off.irl.normalize_weights = false;
    run_toy(da, on, counting_reflector{});
    run_toy(db, off, counting_reflector{});
    CHECK(slurp(da / "iter_0/replies.json") == slurp(db / "iter_0/replies.json"));
    const json ha = irl_history(da), hb = irl_history(db);
    CHECK(ha[0]["policy_counts"] == hb[0]["policy_counts"]);
    CHECK(ha[0]["applied"] == hb[0]["applied"]);  // the gradient step itself is the same
    CHECK(from_json_vec(ha[0]["theta"]).lpNorm<1>() == doctest::Approx(1.0));
    const Eigen::VectorXd tb = from_json_vec(hb[0]["theta"]);
    // theta = uniform + step, not rescaled.
    CHECK((tb - (from_json_vec(hb[0]["theta_before"]) + from_json_vec(hb[0]["applied"]))).cwiseAbs().maxCoeff() < 1e-12);
    CHECK(tb.lpNorm<1>() != doctest::Approx(1.0));
    fs::remove_all(da);
    fs::remove_all(db);
}

TEST_CASE("toy loop: no self-reflection never hands the feedback to the model, repairs still happen") {
    const auto da = temp_dir("refl_on"), db = temp_dir("refl_off");
    counting_reflector with, without_inner;
    counting_reflector* pw = &with;
    run_toy(da, toy_config(), counting_reflector{}, &pw);
    CHECK(with.feedback_reflections == 1);  // iteration 2 reflects on iteration 1's best
    CHECK(with.drafts == 1);

    no_reflection<counting_reflector> nr{counting_reflector{}};
    no_reflection<counting_reflector>* pn = &nr;
    run_toy(db, toy_config(), no_reflection<counting_reflector>{counting_reflector{}}, &pn);
    CHECK(nr.inner().feedback_reflections == 0);
    CHECK(nr.inner().drafts == 2);   // iteration 2 drafts afresh from the context alone
    CHECK(nr.inner().repairs == 2);  // the "bad" first draft is repaired in both iterations
    CHECK(with.repairs == 1);
    fs::remove_all(da);
    fs::remove_all(db);
}

#ifdef ELEMENTAL_CLI_PATH
TEST_CASE("elemental run: each ablation flag changes exactly what it names (Cartpole, tiny budget)") {
    const std::string cli = ELEMENTAL_CLI_PATH;
    REQUIRE_FALSE(cli.empty());
    const fs::path root = temp_dir("cli");
    fs::create_directories(root);
    auto run = [&](const std::string& name, const std::string& flags) {
        const fs::path out = root / name;
        const std::string cmd = cli + " run --task cartpole --iterations 2 --samples 1 --irl-iterations 2 --policy-epochs 1 --seed 5 --out " +
                                out.string() + " " + flags + " > " + (root / (name + ".log")).string() + " 2>&1";
        const int rc = std::system(cmd.c_str());
        CAPTURE(read_file(root / (name + ".log")));
        REQUIRE(rc == 0);
        return out;
    };
    const fs::path base = run("visual", "");
    const json base_cfg = read_json_file(base / "config.json");

    /// The first request of the run (the draft), as recorded in RUN/vlm.
    auto first_request = [](const fs::path& dir) {
        json found;
        for (const auto& e : fs::directory_iterator(dir / "vlm/exchanges")) {
            const json j = read_json_file(e.path());
            const auto& msgs = j["request"]["messages"];
            bool has_assistant = false;
            for (const auto& m : msgs) has_assistant = has_assistant || m["role"] == "assistant";
            if (!has_assistant) found = j["request"];
        }
        REQUIRE(found.is_object());
        return found;
    };
    auto user_parts = [](const json& request) { return request["messages"][1]["content"]; };
    auto image_sha = [&](const json& request) {
        for (const auto& p : user_parts(request))
            if (p["type"] == "image") return p["sha256"].get<std::string>();
        return std::string();
    };
    auto user_text = [&](const json& request) {
        std::string t;
        for (const auto& p : user_parts(request))
            if (p["type"] == "text") t += p["text"].get<std::string>();
        return t;
    };
    auto changed = [&](const fs::path& dir) {
        std::vector<std::string> d;
        json_diff(base_cfg, read_json_file(dir / "config.json"), "", d);
        return d;
    };

    const json base_req = first_request(base);
    CHECK(image_sha(base_req) == sha256_hex(read_file(base / "demo.png")));

    {  // --demo-input none: no image, no demonstration sentence
        const fs::path d = run("none", "--demo-input none");
        CHECK(changed(d) == std::vector<std::string>{"/run/demo_input"});
        const json req = first_request(d);
        CHECK(image_sha(req).empty());
        CHECK(user_text(req).find("shown in the image") == std::string::npos);
        CHECK(user_text(base_req).find("shown in the image") != std::string::npos);
        // The offline engineer reads neither: same replies, same result.
        CHECK(read_file(d / "iter_0/replies.json") == read_file(base / "iter_0/replies.json"));
        CHECK(read_json_file(d / "summary.json")["best"]["eval"] == read_json_file(base / "summary.json")["best"]["eval"]);
    }
    {  // --demo-input text: the text demonstration instead of the image
        const fs::path d = run("text", "--demo-input text");
        CHECK(changed(d) == std::vector<std::string>{"/run/demo_input"});
        const json req = first_request(d);
        CHECK(image_sha(req).empty());
        const std::string listing = read_file(d / "text_demo.txt");
        REQUIRE(listing.size() > 20);
        CHECK(user_text(req).find(listing.substr(0, listing.size() - 1)) != std::string::npos);
        CHECK(user_text(base_req).find(listing.substr(0, listing.size() - 1)) == std::string::npos);
        CHECK(read_json_file(d / "summary.json")["best"]["eval"] == read_json_file(base / "summary.json")["best"]["eval"]);
    }
    {  // --demo-input random_visual: the random policy's picture instead of the demonstration's
        const fs::path d = run("random_visual", "--demo-input random_visual");
        CHECK(changed(d) == std::vector<std::string>{"/run/demo_input"});
        const json req = first_request(d);
        CHECK(image_sha(req) == sha256_hex(read_file(d / "random_demo.png")));
        CHECK(image_sha(req) != image_sha(base_req));
        CHECK(user_text(req) == user_text(base_req));  // the prompt text is the visual one
        // The IRL still matches the expert's demonstrations.
        CHECK(read_file(d / "demos/observations.npy") == read_file(base / "demos/observations.npy"));
    }
    {  // --no-reflection: iteration 2 drafts afresh (no assistant turn, no feedback)
        const fs::path d = run("no_reflection", "--no-reflection");
        CHECK(changed(d) == std::vector<std::string>{"/loop/reflection"});
        int with_feedback = 0, drafts = 0;
        for (const auto& e : fs::directory_iterator(d / "vlm/exchanges")) {
            const json j = read_json_file(e.path());
            bool asst = false;
            for (const auto& m : j["request"]["messages"]) asst = asst || m["role"] == "assistant";
            (asst ? with_feedback : drafts) += static_cast<int>(j["replies"].size());
        }
        CHECK(with_feedback == 0);
        CHECK(drafts == 2);
        int base_feedback = 0;
        for (const auto& e : fs::directory_iterator(base / "vlm/exchanges")) {
            const json j = read_json_file(e.path());
            for (const auto& m : j["request"]["messages"]) base_feedback += m["role"] == "assistant" ? 1 : 0;
        }
        CHECK(base_feedback == 1);
    }
    {  // --no-grad-norm and --no-weight-norm: same replies and first PPO training, different theta
        for (const auto& [name, key] : {std::pair<std::string, std::string>{"no-grad-norm", "/loop/normalize_gradient"},
                                        {"no-weight-norm", "/loop/normalize_weights"}}) {
            CAPTURE(name);
            const fs::path d = run(name, "--" + name);
            CHECK(changed(d) == std::vector<std::string>{key});
            CHECK(read_file(d / "iter_0/replies.json") == read_file(base / "iter_0/replies.json"));
            const json ha = irl_history(base), hb = irl_history(d);
            CHECK(ha[0]["policy_counts"] == hb[0]["policy_counts"]);  // bit-identical first PPO training
            CHECK(ha[0]["gradient"] == hb[0]["gradient"]);
            CHECK(ha[0]["theta"] != hb[0]["theta"]);
            CHECK(ha[1]["policy_counts"] != hb[1]["policy_counts"]);  // and the second training follows theta
        }
    }
    fs::remove_all(root);
}
#endif
