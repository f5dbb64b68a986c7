#pragma once
// `elemental run --method random|bc|irl|eureka|gt|elemental`: the paper's baselines on the same
// plumbing as the ELEMENTAL run (run.hpp: config, demonstrations, backend, JIT builder, PPO,
// renderer). Every method writes its run directory with config.json, demos/, summary.json in the
// shape of baselines/methods.hpp and summary.md; `--resume DIR` continues any of them.
//
// Budgets, so that methods compare at equal cost: one ELEMENTAL candidate trains PPO for
// m x k epochs (irl_iterations x policy_epochs); `gt` trains for the same (config "gt.epochs"
// overrides it), each EUREKA sample too ("eureka.policy_epochs"), `irl` runs one candidate of
// the same m and k. EUREKA asks for as many iterations and samples as ELEMENTAL.
#include "run.hpp"

#include <elemental/baselines/bc.hpp>
#include <elemental/baselines/eureka.hpp>
#include <elemental/baselines/methods.hpp>
#include <elemental/features/raw_observation.hpp>

#include <algorithm>
#include <chrono>
#include <sstream>

namespace elemental::cli {

/// PPO epochs one ELEMENTAL candidate spends (m x k): the budget of the single-policy methods.
inline int candidate_epochs(const loop_config& l) { return l.irl.iterations * l.policy_epochs; }

/// The IRL baseline's stand-in for a model: it answers every request with the same note, and
/// the builder turns any reply into the raw-observation features. No VLM is asked.
struct raw_features_reflector {
    static constexpr const char* reply = "(no model) IRL baseline: every observation index is a feature (raw_observation_features).";
    std::vector<std::string> draft(const draft_context&, int n) { return std::vector<std::string>(static_cast<std::size_t>(n), reply); }
    std::vector<std::string> reflect(const draft_context&, const reflection_context&, int n) { return draft({}, n); }
};

/// The parts every baseline reads from the resolved config.
template <class W>
struct method_parts {
    run_dir dir;
    typename W::config tcfg;
    task_spec spec;
    loop_config lcfg;
    ppo_config pcfg;
    json cfg;
    demo_set demos;

    method_parts(const fs::path& root, json c)
        : dir(root), tcfg(W::config::from_json(section(c, "task"))), spec(W::make_spec(tcfg)),
          lcfg(loop_config::from_json(section(c, "loop"))), pcfg(ppo_config::from_json(section(c, "ppo"))), cfg(std::move(c)) {
        demos = run_demos<W>(dir, tcfg, spec, lcfg.seed, cfg["run"].value("demo_input", "visual"));
    }
    [[nodiscard]] std::unique_ptr<vec_env<W>> make_env(int n, std::uint64_t seed) const {
        return std::make_unique<vec_env<W>>(tcfg, vec_env_options{.num_envs = n, .threads = lcfg.threads, .seed = seed});
    }
    [[nodiscard]] std::string render(const act_fn& act) const {
        demo::visual_options vo;
        return render::encode_png(demo::picture_of_policy<W>(tcfg, act, derive_seed(lcfg.seed, 0xDE40), vo));
    }
    [[nodiscard]] std::string variant() const {
        const json& t = section(cfg, "task");
        return t.is_object() ? t.value("variant", "original") : "original";
    }
    /// The summary's common part: what ran, on what.
    [[nodiscard]] json summary_head(const std::string& method) const {
        return {{"task", spec.name}, {"variant", variant()}, {"method", method}, {"seed", lcfg.seed},
                {"config", lcfg.to_json()}, {"success_name", spec.success_name},
                {"demo_success", demos.stats().mean_success}, {"demo_episode_length", demos.stats().mean_length}};
    }
};

inline json eval_json(const rollout_stats& st, bool with_correlation) {
    return {{"success", num_or_null(st.success)},
            {"episode_length", st.episode_length},
            {"reward_correlation", with_correlation ? num_or_null(st.reward_correlation) : json(nullptr)},
            {"gt_reward", st.gt_reward},
            {"episodes", static_cast<int>(st.lengths.size())}};
}

/// summary.md of a baseline (ELEMENTAL writes its own in run.hpp).
inline void write_method_md(const run_dir& dir, const json& s, const std::string& note) {
    std::ostringstream md;
    md << "# elemental run: " << s.value("task", "?") << " (method " << s.value("method", "?") << ")\n\n" << note << "\n\n";
    if (s.contains("vlm") && s["vlm"].is_object() && s["vlm"].contains("backend") && s["vlm"]["backend"] != "none") {
        md << "- backend: " << s["vlm"]["backend"].get<std::string>();
        if (!s["vlm"].value("is_language_model", true)) md << " (deterministic, **not a language model**)";
        md << "\n";
    }
    md << "- seed: " << s.value("seed", std::uint64_t{0}) << "\n";
    if (s.contains("best") && s["best"].is_object() && s["best"].contains("eval")) {
        const auto& e = s["best"]["eval"];
        md << "- " << s.value("success_name", std::string("success")) << ": " << feedback_number(num_from(e["success"]))
           << " (demonstrations: " << feedback_number(s.value("demo_success", 0.0)) << ")\n";
        if (e.contains("reward_correlation") && !e["reward_correlation"].is_null())
            md << "- reward correlation with the ground truth: " << feedback_number(num_from(e["reward_correlation"])) << "\n";
    } else {
        md << "- no usable result\n";
    }
    dir.write("summary.md", md.str());
    std::cout << md.str();
}

template <class W>
int run_random(const fs::path& root, json cfg) {
    method_parts<W> p(root, std::move(cfg));
    // Many episodes: the random policy's figure is a mean over short, noisy episodes.
    auto env = p.make_env(std::max(p.lcfg.eval_envs, 100), derive_seed(p.lcfg.seed, 2));
    const act_fn act = random_policy(derive_seed(p.lcfg.seed, 0x52));
    const rollout_stats st = evaluate_policy(*env, act, static_cast<raw_observation_features*>(nullptr), nullptr);
    json s = p.summary_head("random");
    s["best"] = {{"dir", "."}, {"eval", eval_json(st, false)}, {"env_steps", 0}};
    s["env_steps"] = 0;  // nothing is trained (env_steps counts training steps, as the paper's budgets)
    p.dir.write_json("summary.json", s);
    write_method_md(p.dir, s, "Uniformly random actions in [-1, 1] (the paper's lower bound).");
    return 0;
}

template <class W>
int run_gt(const fs::path& root, json cfg) {
    method_parts<W> p(root, std::move(cfg));
    config_reader r(section(p.cfg, "gt"), "gt");
    const int epochs = r.number("epochs", candidate_epochs(p.lcfg), 1, 10000000);
    r.finish();
    const std::uint64_t seed = derive_seed(p.lcfg.seed, 0x6774);
    auto train_env = p.make_env(p.lcfg.train_envs, derive_seed(seed, 1));
    auto eval_env = p.make_env(p.lcfg.eval_envs, derive_seed(seed, 2));
    ppo opt(p.spec.obs_dim, p.spec.act_dim, p.pcfg, derive_seed(seed, 3));
    std::cerr << "[gt] PPO on the task's reward for " << epochs << " epochs" << std::endl;
    const reward_fn gt = [](const step_batch& b, Eigen::VectorXf& out) { out = b.reward; };
    const train_report rep = opt.train(*train_env, gt, train_budget{epochs});
    const act_fn act = [&opt](const Eigen::MatrixXf& o, Eigen::MatrixXf& a) { opt.act(o, a); };
    const rollout_stats st = evaluate_policy(*eval_env, act, static_cast<raw_observation_features*>(nullptr), nullptr);
    p.dir.write_json("policy.json", opt.to_json());
    p.dir.write("policy.png", p.render(act));
    json s = p.summary_head("gt");
    s["best"] = {{"dir", "."},
                 {"eval", eval_json(st, false)},
                 {"train_final_success", num_or_null(rep.final_success)},
                 {"train_final_episode_length", rep.final_episode_length},
                 {"env_steps", rep.env_steps},
                 {"epochs", epochs},
                 {"diverged", rep.diverged}};
    s["epoch_success"] = rep.epoch_success;
    s["env_steps"] = rep.env_steps;
    p.dir.write_json("summary.json", s);
    write_method_md(p.dir, s, "PPO on the task's ground-truth reward (the paper's upper bound), " + std::to_string(epochs) +
                                  " epochs: the budget of one ELEMENTAL candidate.");
    return 0;
}

template <class W>
int run_bc(const fs::path& root, json cfg) {
    method_parts<W> p(root, std::move(cfg));
    const bc_config bcfg = bc_config::from_json(section(p.cfg, "bc"));
    int total = 0;
    for (const auto& t : p.demos.trajectories) total += t.length();
    Eigen::MatrixXf obs(p.spec.obs_dim, total), act(p.spec.act_dim, total);
    int at = 0;
    for (const auto& t : p.demos.trajectories) {
        obs.middleCols(at, t.length()) = t.obs;  // the state each action was taken in
        act.middleCols(at, t.length()) = t.actions;
        at += t.length();
    }
    ppo policy(p.spec.obs_dim, p.spec.act_dim, p.pcfg, derive_seed(p.lcfg.seed, 0xBC));
    std::cerr << "[bc] regressing " << total << " demonstration actions, " << bcfg.epochs << " epochs" << std::endl;
    const bc_report rep = behaviour_cloning(policy, obs, act, bcfg, p.lcfg.seed);
    auto eval_env = p.make_env(p.lcfg.eval_envs, derive_seed(p.lcfg.seed, 2));
    const act_fn actf = [&policy](const Eigen::MatrixXf& o, Eigen::MatrixXf& a) { policy.act(o, a); };
    const rollout_stats st = evaluate_policy(*eval_env, actf, static_cast<raw_observation_features*>(nullptr), nullptr);
    p.dir.write_json("policy.json", policy.to_json());
    p.dir.write("policy.png", p.render(actf));
    p.dir.write_json("bc.json", {{"config", bcfg.to_json()}, {"epoch_loss", rep.epoch_loss}, {"samples", rep.samples}});
    json s = p.summary_head("bc");
    s["best"] = {{"dir", "."}, {"eval", eval_json(st, false)}, {"final_loss", rep.epoch_loss.empty() ? 0.0 : rep.epoch_loss.back()}};
    s["env_steps"] = 0;  // BC learns from the demonstrations alone
    p.dir.write_json("summary.json", s);
    write_method_md(p.dir, s, "Behaviour cloning: PPO's actor network regressed on the demonstrations' actions (MSE, Adam).");
    return 0;
}

template <class W>
int run_irl(const fs::path& root, json cfg) {
    using env_t = vec_env<W>;
    method_parts<W> p(root, std::move(cfg));
    loop_config lcfg = p.lcfg;
    lcfg.iterations = 1;  // one candidate: the raw observation; nothing to reflect on
    lcfg.samples = 1;
    demo_states states;
    for (const auto& t : p.demos.trajectories) states.trajectories.push_back(t.next_obs);
    draft_context ctx;
    ctx.spec = &p.spec;
    const task_spec spec = p.spec;
    auto build = [spec](const std::string&) {
        feature_build<raw_observation_features> b;
        b.source = "// raw observation features: phi(s) = s\n";
        b.features.emplace(spec);
        return b;
    };
    auto make_env = [&p](int n, std::uint64_t seed) { return p.make_env(n, seed); };
    auto make_opt = [&p](std::uint64_t seed) { return ppo(p.spec.obs_dim, p.spec.act_dim, p.pcfg, seed); };
    elemental_loop<env_t, raw_observation_features, ppo, raw_features_reflector> loop(lcfg, make_env, make_opt, build, {},
                                                                                       ctx, states, p.dir);
    loop.on_render([&p](const act_fn& a) { return p.render(a); });
    json s = loop.run();
    s.update(p.summary_head("irl"));
    p.dir.write_json("summary.json", s);
    write_method_md(p.dir, s, "Approximate MaxEnt IRL (the same m, k, alpha and normalisations as ELEMENTAL) on the raw "
                              "observation: every observation index is a feature; no model is asked.");
    return s["best"].is_object() ? 0 : 1;
}

template <class W>
int run_eureka(const fs::path& root, json cfg) {
    using env_t = vec_env<W>;
    method_parts<W> p(root, std::move(cfg));
    const json run = p.cfg["run"];
    const std::string vlm_spec = run.value("vlm", "offline");
    // EUREKA's settings: ELEMENTAL's iterations and samples, one candidate's PPO budget per sample.
    json ej = {{"iterations", p.lcfg.iterations}, {"samples", p.lcfg.samples}, {"max_repairs", p.lcfg.max_repairs},
               {"policy_epochs", candidate_epochs(p.lcfg)}, {"train_envs", p.lcfg.train_envs},
               {"eval_envs", p.lcfg.eval_envs}, {"threads", p.lcfg.threads}, {"seed", p.lcfg.seed}};
    if (const json& e = section(p.cfg, "eureka"); e.is_object()) ej.update(e);
    const eureka_config ecfg = eureka_config::from_json(ej);

    const Eigen::MatrixXf demo_obs = p.demos.states();
    std::unique_ptr<vlm::backend> inner;
    if (vlm_spec == "offline") inner = std::make_unique<vlm::offline_backend>(p.spec, demo_obs);
    else inner = vlm::backend_registry::global().make(vlm_spec, section(p.cfg, "vlm"));
    const bool is_lm = inner->is_language_model();
    const std::string backend_name = inner->name();
    auto acct = std::make_shared<vlm::accounting>(run.value("max_cost", 0.0));
    if (p.dir.exists("vlm_usage.json")) acct->restore(p.dir.read_json("vlm_usage.json"));
    auto recorded = std::make_shared<vlm::recording_backend>(std::move(inner), p.dir.path(vlm::recording_subdir));
    const prompt_set prompts = prompt_set::load(data_root() / "prompts" / "eureka");
    // EUREKA sees the environment code and the task text, no demonstration.
    vlm_reflector reflector(recorded, prompts, demo_input::none);
    const run_dir& dir = p.dir;
    reflector.on_exchange([acct, &dir, backend_name](const vlm::conversation&, const vlm::reply_set& r) {
        acct->add(r, "", backend_name);
        dir.write_json("vlm_usage.json", acct->to_json());
        acct->ensure_budget();
    });
    draft_context ctx;
    ctx.spec = &p.spec;
    ctx.observation_source = std::string(W::observation_source());
    ctx.description = p.spec.description;

    // Probe states and actions: the demonstrations' and a random policy's.
    Eigen::MatrixXf probe_obs, probe_act;
    {
        rollout_options ro;
        ro.num_demos = 4;
        ro.seed = derive_seed(ecfg.seed, 0x9B0BE);
        const demo_set rnd = rollout_demos<W>(p.tcfg, random_policy(ro.seed), ro);
        int total = 0;
        for (const demo_set* set : {static_cast<const demo_set*>(&p.demos), &rnd})
            for (const auto& t : set->trajectories) total += t.length();
        probe_obs.resize(p.spec.obs_dim, total);
        probe_act.resize(p.spec.act_dim, total);
        int at = 0;
        for (const demo_set* set : {static_cast<const demo_set*>(&p.demos), &rnd})
            for (const auto& t : set->trajectories) {
                probe_obs.middleCols(at, t.length()) = t.next_obs;
                probe_act.middleCols(at, t.length()) = t.actions;
                at += t.length();
            }
    }
    auto jit = std::make_shared<jit_compiler>(jit_options{});
    const task_spec& spec = p.spec;
    auto build = [jit, &spec, probe_obs, probe_act](const std::string& reply) {
        feature_build<reward_module> b;
        auto c = build_reward(*jit, reply, spec, probe_obs, probe_act);
        b.source = c.source;
        if (c.ok()) b.features = std::move(c.module);
        else {
            b.tag = c.diag.tag;
            b.diagnostic = c.diag.str();
        }
        return b;
    };
    auto make_env = [&p](int n, std::uint64_t seed) { return p.make_env(n, seed); };
    auto make_opt = [&p](std::uint64_t seed) { return ppo(p.spec.obs_dim, p.spec.act_dim, p.pcfg, seed); };
    eureka_loop<env_t, reward_module, ppo, vlm_reflector> loop(ecfg, make_env, make_opt, build, std::move(reflector), prompts,
                                                               ctx, p.dir);
    loop.on_render([&p](const act_fn& a) { return p.render(a); });
    json s = loop.run();
    s.update(p.summary_head("eureka"));
    s["vlm"] = acct->to_json();
    s["vlm"]["backend"] = backend_name;
    s["vlm"]["is_language_model"] = is_lm;
    p.dir.write_json("summary.json", s);
    std::string note = "EUREKA: the model writes the reward in C++; PPO trains on it; fitness = ground-truth success.";
    if (!is_lm)
        note += " Rewards written by the offline reward engineer (deterministic, **not a language model**), which centres "
                "its terms on demonstration statistics (EUREKA itself sees no demonstration).";
    write_method_md(p.dir, s, note);
    return s["best"].is_object() ? 0 : 1;
}

/// Runs the method recorded in cfg.run.method (default elemental) and completes summary.json
/// to the shared shape (method, seed, wall time accumulated over resumptions, env steps).
template <class W>
int run_method(const run_options& o, const fs::path& root, json cfg) {
    const std::string method = cfg["run"].value("method", std::string("elemental"));
    check_method(method);
    const run_dir dir(root);
    const double before = dir.exists("wall.json") ? dir.read_json("wall.json").value("seconds", 0.0) : 0.0;
    const auto t0 = std::chrono::steady_clock::now();
    int rc = 1;
    if (method == "elemental") rc = run_elemental<W>(o, root, cfg);
    else if (method == "random") rc = run_random<W>(root, cfg);
    else if (method == "gt") rc = run_gt<W>(root, cfg);
    else if (method == "bc") rc = run_bc<W>(root, cfg);
    else if (method == "irl") rc = run_irl<W>(root, cfg);
    else rc = run_eureka<W>(root, cfg);
    const double total = before + std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    dir.write_json("wall.json", {{"seconds", total}});
    if (dir.exists("summary.json")) {
        const std::uint64_t seed = section(cfg, "loop").is_object() ? section(cfg, "loop").value("seed", o.seed) : o.seed;
        dir.write_json("summary.json", stamp_summary(dir.read_json("summary.json"), method, seed, total));
    }
    return rc;
}

} // namespace elemental::cli
