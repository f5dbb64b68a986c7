#pragma once
// `elemental run --task T`: the full ELEMENTAL loop (DESIGN.md, "The shape") with the offline
// feature engineer by default, `--vlm openai[:MODEL]` for any OpenAI-compatible server, or
// `--vlm replay:DIR` to replay a recorded run with no network. `--resume DIR` continues a run
// that was interrupted, recomputing nothing that was completed.
//
// A run directory holds: config.json (everything resolved), demos/ (the demonstrations),
// demo.png, vlm/ (every exchange, content-addressed), iter_<i>/replies.json,
// iter_<i>/sample_<s>/{attempt_<a>/{reply.txt,source.cpp,diagnostic.txt}, irl.json,
// feedback.txt, policy.json, policy.png, result.json}, summary.json and summary.md.
#include "common.hpp"

#include <elemental/baselines/methods.hpp>
#include <elemental/demo/dataset.hpp>
#include <elemental/demo/rollout.hpp>
#include <elemental/demo/text_demo.hpp>
#include <elemental/demo/visual_demo.hpp>
#include <elemental/features/build.hpp>
#include <elemental/loop/elemental_loop.hpp>
#include <elemental/loop/jit_features.hpp>
#include <elemental/loop/reflector.hpp>
#include <elemental/render/image.hpp>
#include <elemental/rl/ppo.hpp>
#include <elemental/vlm/accounting.hpp>
#include <elemental/vlm/cache.hpp>
#include <elemental/vlm/factory.hpp>
#include <elemental/vlm/offline.hpp>

#include <chrono>
#include <memory>
#include <sstream>

namespace elemental::cli {

struct run_options {
    std::string task = "cartpole", variant, vlm = "offline", config, out, resume, selection, demo_input = "visual";
    std::string method = "elemental"; ///< random | bc | irl | eureka | gt | elemental (methods.hpp)
    std::uint64_t seed = 42;
    int iterations = 0, samples = 0, irl_iterations = 0, policy_epochs = 0, threads = 0;
    bool no_reflection = false, no_grad_norm = false, no_weight_norm = false, counts_from_training = false;
    double max_cost = 0;
};

/// The resolved configuration of a run: the task's config file with the command line applied.
inline json resolve_run_config(const run_options& o) {
    json cfg = load_task_config(o.task, o.config);
    if (!cfg.is_object()) throw config_error("elemental.config.type", "the config of " + o.task + " must be a JSON object");
    json& loop = cfg["loop"];
    if (loop.is_null()) loop = json::object();
    if (!o.variant.empty()) cfg["task"]["variant"] = o.variant;
    if (o.iterations) loop["iterations"] = o.iterations;
    if (o.samples) loop["samples"] = o.samples;
    if (o.irl_iterations) loop["irl_iterations"] = o.irl_iterations;
    if (o.policy_epochs) loop["policy_epochs"] = o.policy_epochs;
    if (o.threads) loop["threads"] = o.threads;
    if (!o.selection.empty()) loop["selection"] = o.selection;
    if (o.no_reflection) loop["reflection"] = false;
    if (o.no_grad_norm) loop["normalize_gradient"] = false;
    if (o.no_weight_norm) loop["normalize_weights"] = false;
    if (o.counts_from_training) loop["counts_from_training"] = true;
    loop["seed"] = o.seed;
    cfg["run"] = {{"task", o.task}, {"vlm", o.vlm}, {"demo_input", o.demo_input}, {"max_cost", o.max_cost}, {"method", o.method}};
    return cfg;
}

inline demo_input parse_demo_input(const std::string& s) {
    if (s == "visual") return demo_input::visual;
    if (s == "none") return demo_input::none;
    if (s == "text") return demo_input::text;
    if (s == "random_visual") return demo_input::random_visual;
    throw config_error("elemental.config.choice", "--demo-input \"" + s + "\" is not one of: visual, none, text, random_visual");
}

/// The demonstrations of a run: loaded from DIR/demos when present (resume), else rolled out
/// from the task's committed expert and saved there, with the visual demo beside them.
template <class W>
demo_set run_demos(const run_dir& dir, const typename W::config& tcfg, const task_spec& spec, std::uint64_t seed,
                   const std::string& input) {
    if (dir.exists("demos/demos.json")) return load_demos(dir.path("demos"), spec);
    // A variant's own expert (tasks/<task>/expert_<variant>.json) when there is one: the paper's
    // Ant variants are demonstrated in the variant itself (running backward, reversed inputs).
    fs::path expert = task_dir(spec.name) / "expert.json";
    if constexpr (requires { tcfg.variant; })
        if (const fs::path v = task_dir(spec.name) / ("expert_" + tcfg.variant + ".json"); fs::exists(v)) expert = v;
    if (!fs::exists(expert))
        throw io_error("elemental.io.missing", "no expert for task " + spec.name + " at " + expert.string() +
                                                   " (train one: elemental train --task " + spec.name + " --reward gt)");
    ppo p = ppo::from_json(read_json_file(expert));
    if (p.obs_dim() != spec.obs_dim || p.act_dim() != spec.act_dim)
        throw io_error("elemental.io.policy", expert.string() + " is a policy for another task (" + std::to_string(p.obs_dim()) +
                                                  " -> " + std::to_string(p.act_dim()) + ")");
    rollout_options ro;
    ro.seed = derive_seed(seed, 0xDE40);
    ro.policy_name = expert.string();
    demo::visual_options vo;
    auto rec = demo::record_demos<W>(tcfg, policy_from(std::move(p), "mean", ro.seed), ro, vo);
    save_demos(dir.path("demos"), rec.demos);
    dir.write("demo.png", render::encode_png(rec.picture));
    dir.write("random_demo.png", render::encode_png(demo::picture_of_policy<W>(tcfg, random_policy(ro.seed), ro.seed, vo)));
    dir.write("text_demo.txt", demo::text_demo(rec.demos));
    (void)input;
    return rec.demos;
}

template <class W>
int run_elemental(const run_options& o, const fs::path& root, json cfg) {
    using env_t = vec_env<W>;
    const run_dir dir(root);
    const typename W::config tcfg = W::config::from_json(section(cfg, "task"));
    const task_spec spec = W::make_spec(tcfg);
    const loop_config lcfg = loop_config::from_json(section(cfg, "loop"));
    const ppo_config pcfg = ppo_config::from_json(section(cfg, "ppo"));
    const json run = cfg["run"];
    const std::string vlm_spec = run.value("vlm", "offline");
    const demo_input input = parse_demo_input(run.value("demo_input", "visual"));

    const demo_set demos = run_demos<W>(dir, tcfg, spec, lcfg.seed, run.value("demo_input", "visual"));
    demo_states states;
    for (const auto& t : demos.trajectories) states.trajectories.push_back(t.next_obs);

    draft_context ctx;
    ctx.spec = &spec;
    ctx.observation_source = std::string(W::observation_source());
    ctx.description = spec.description;
    ctx.demo_obs = demos.states();
    ctx.text_demo = demo::text_demo(demos);
    if (input == demo_input::visual) ctx.demo_image_png = dir.read("demo.png");
    if (input == demo_input::random_visual) ctx.demo_image_png = dir.read("random_demo.png");

    // The backend, recorded into RUN/vlm so that every exchange is kept and a run can be replayed.
    std::unique_ptr<vlm::backend> inner;
    if (vlm_spec == "offline") inner = std::make_unique<vlm::offline_backend>(spec, states.trajectories);
    else inner = vlm::backend_registry::global().make(vlm_spec, section(cfg, "vlm"));
    const bool is_lm = inner->is_language_model();
    const std::string backend_name = inner->name();
    auto acct = std::make_shared<vlm::accounting>(run.value("max_cost", 0.0));
    if (dir.exists("vlm_usage.json")) acct->restore(dir.read_json("vlm_usage.json"));
    auto recorded = std::make_shared<vlm::recording_backend>(std::move(inner), dir.path(vlm::recording_subdir));

    vlm_reflector reflector(recorded, prompt_set::load(), input);
    reflector.on_exchange([acct, &dir, backend_name](const vlm::conversation&, const vlm::reply_set& r) {
        acct->add(r, "", backend_name);
        dir.write_json("vlm_usage.json", acct->to_json());
        acct->ensure_budget();
    });

    // Probe states: the demonstrations' plus a random policy's (so a feature is also checked on
    // states the demonstration never visits).
    Eigen::MatrixXf probe = ctx.demo_obs;
    {
        rollout_options ro;
        ro.num_demos = 4;
        ro.seed = derive_seed(lcfg.seed, 0x9B0BE);
        const demo_set rnd = rollout_demos<W>(tcfg, random_policy(ro.seed), ro);
        const Eigen::MatrixXf r = rnd.states();
        Eigen::MatrixXf both(probe.rows(), probe.cols() + r.cols());
        both << probe, r;
        probe = std::move(both);
    }
    const auto build = jit_feature_builder(std::make_shared<const jit_compiler>(jit_options{}), spec, std::move(probe));
    const int threads = lcfg.threads;
    auto make_env = [tcfg, threads](int n, std::uint64_t seed) {
        return std::make_unique<env_t>(tcfg, vec_env_options{.num_envs = n, .threads = threads, .seed = seed});
    };
    auto make_opt = [&spec, pcfg](std::uint64_t seed) { return ppo(spec.obs_dim, spec.act_dim, pcfg, seed); };
    auto render = [tcfg, seed = lcfg.seed](const act_fn& act) {
        demo::visual_options vo;
        return render::encode_png(demo::picture_of_policy<W>(tcfg, act, derive_seed(seed, 0xDE40), vo));
    };

    auto go = [&](auto refl) {
        elemental_loop<env_t, feature_module, ppo, decltype(refl)> loop(lcfg, make_env, make_opt, build, std::move(refl), ctx,
                                                                        states, dir);
        loop.on_render(render);
        return loop.run();
    };
    json summary = lcfg.reflection ? go(std::move(reflector)) : go(no_reflection<vlm_reflector>(std::move(reflector)));
    summary["method"] = "elemental";
    const json& task_section = section(cfg, "task");
    summary["variant"] = task_section.is_object() ? task_section.value("variant", "original") : "original";
    summary["vlm"] = acct->to_json();
    summary["vlm"]["backend"] = backend_name;
    summary["vlm"]["is_language_model"] = is_lm;
    summary["demo_input"] = run.value("demo_input", "visual");
    summary["demo_success"] = demos.stats().mean_success;
    dir.write_json("summary.json", summary);

    std::ostringstream md;
    md << "# elemental run: " << spec.name << "\n\n";
    if (!is_lm)
        md << "Features written by the offline feature engineer (deterministic, **not a language model**).\n\n";
    md << "- backend: " << backend_name << "\n- selection: " << lcfg.selection << "\n- seed: " << lcfg.seed << "\n";
    if (summary["best"].is_object() && summary["best"].contains("eval")) {
        const auto& e = summary["best"]["eval"];
        md << "- best candidate: " << summary["best"]["dir"].get<std::string>() << "\n- " << spec.success_name << ": "
           << feedback_number(num_from(e["success"])) << " (demonstrations: " << feedback_number(demos.stats().mean_success)
           << ")\n- reward correlation with the ground truth: " << feedback_number(num_from(e["reward_correlation"])) << "\n";
    } else {
        md << "- no candidate was usable\n";
    }
    dir.write("summary.md", md.str());
    std::cout << md.str();
    return summary["best"].is_object() ? 0 : 1;
}

template <class W>
int run_method(const run_options& o, const fs::path& root, json cfg); // methods.hpp

inline void register_run(CLI::App& app) {
    auto o = std::make_shared<run_options>();
    auto* cmd = app.add_subcommand("run", "Run ELEMENTAL on a task (offline feature engineer by default)");
    cmd->add_option("-t,--task", o->task, "Task name (see `elemental tasks`)");
    cmd->add_option("--variant", o->variant, "Task variant (ant: reversed_obs, low_gravity, backward)");
    cmd->add_option("--vlm", o->vlm, "offline (default) | openai | openai:MODEL | replay:DIR");
    cmd->add_option("--method", o->method, "elemental (default) | random | bc | irl | eureka | gt (the paper's baselines)");
    cmd->add_option("-c,--config", o->config, "Config JSON (default tasks/<task>/config.json)");
    cmd->add_option("-s,--seed", o->seed, "Seed of the run");
    cmd->add_option("-o,--out", o->out, "Run directory (default runs/<task>-seed<seed>)");
    cmd->add_option("--resume", o->resume, "Continue the run in this directory (its config.json is used)");
    cmd->add_option("--iterations", o->iterations, "Reflection iterations (default 3)");
    cmd->add_option("--samples", o->samples, "Feature-function samples per iteration (default 3)");
    cmd->add_option("--irl-iterations", o->irl_iterations, "IRL iterations m per candidate (default 5)");
    cmd->add_option("--policy-epochs", o->policy_epochs, "PPO epochs k per IRL iteration (default: the task's)");
    cmd->add_option("--threads", o->threads, "Environment threads");
    cmd->add_option("--selection", o->selection, "demo_match (default) or gt_success");
    cmd->add_option("--demo-input", o->demo_input, "visual (default) | none | text | random_visual (ablations)");
    cmd->add_flag("--no-reflection", o->no_reflection, "Ablation: draft afresh instead of self-reflecting");
    cmd->add_flag("--no-grad-norm", o->no_grad_norm, "Ablation: no L1 normalisation of the IRL gradient (Eq. 5)");
    cmd->add_flag("--no-weight-norm", o->no_weight_norm, "Ablation: no L1 normalisation of the weights (Eq. 6)");
    cmd->add_flag("--counts-from-training", o->counts_from_training,
                  "Policy feature counts from the training rollouts instead of evaluation rollouts");
    cmd->add_option("--max-cost", o->max_cost, "Stop cleanly once the VLM's estimated cost reaches this many USD (0 = no cap)");
    cmd->callback([o] {
        json cfg;
        fs::path root;
        run_options eff = *o;
        if (!o->resume.empty()) {
            root = o->resume;
            if (!fs::exists(root / "config.json"))
                throw io_error("elemental.run.resume", "--resume " + o->resume + ": no config.json there (not a run directory)");
            cfg = read_json_file(root / "config.json");
            eff.task = cfg.at("run").at("task").get<std::string>();
        } else {
            parse_demo_input(o->demo_input);
            check_method(o->method);
            cfg = resolve_run_config(*o);
            root = o->out.empty() ? fs::path("runs") / (o->task + "-seed" + std::to_string(o->seed)) : fs::path(o->out);
            if (fs::exists(root / "config.json")) {
                // The same command again continues (or just re-reports) its own run; a different
                // configuration never overwrites one.
                if (read_json_file(root / "config.json") != cfg)
                    throw io_error("elemental.run.exists", root.string() + " holds a run with another configuration: use --resume " +
                                                               root.string() + " to continue it, or --out for a new directory");
                std::cerr << "elemental: " << root.string() << " holds this run already: resuming it\n";
            } else {
                run_dir(root).write_json("config.json", cfg);
            }
        }
        const int rc = with_task(eff.task, [&]<class W>(std::type_identity<W>) { return run_method<W>(eff, root, cfg); });
        std::cout << "run directory: " << root.string() << "\n";
        if (rc != 0) throw error("elemental.run.no_candidate", "no candidate feature function was usable (see " + root.string() + ")");
    });
}

} // namespace elemental::cli

#include "methods.hpp"
