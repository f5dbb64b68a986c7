#pragma once
// `elemental demos --task T --out DIR`: rolls out demonstrations from the task's expert and
// writes them with their pictures:
//   DIR/demos.json + *.npy       the dataset (include/elemental/demo/dataset.hpp documents it)
//   DIR/visual_demo.png          the visual demonstration (superimposed or keyframes, per task)
//   DIR/random_visual_demo.png   the same picture of a random policy (ablation)
//   DIR/text_demo.txt            ten subsampled observations as text (ablation)
// The same seed gives the same bytes in every file.
#include "common.hpp"

#include <elemental/demo/dataset.hpp>
#include <elemental/demo/rollout.hpp>
#include <elemental/demo/text_demo.hpp>
#include <elemental/demo/visual_demo.hpp>
#if __has_include(<elemental/rl/ppo.hpp>)
#include <elemental/rl/ppo.hpp>
#define ELEMENTAL_CLI_HAS_PPO 1
#endif

#include <chrono>
#include <sstream>

namespace elemental::cli {

/// The policy named on the command line: "random", "linear:k0,k1,..." (a = clamp(K obs), K
/// act_dim x obs_dim row-major: a hand-written controller), or a policy file written by PPO.
inline policy_fn policy_from_argument(const std::string& arg, const task_spec& spec, const std::string& actions,
                                      std::uint64_t seed) {
    if (arg == "random") return random_policy(seed);
    if (arg.rfind("linear:", 0) == 0) {
        std::vector<float> k;
        std::stringstream ss(arg.substr(7));
        for (std::string item; std::getline(ss, item, ',');) {
            try {
                k.push_back(std::stof(item));
            } catch (const std::exception&) {
                throw config_error("elemental.config.policy", "--policy " + arg + ": \"" + item + "\" is not a number");
            }
        }
        if (static_cast<int>(k.size()) != spec.act_dim * spec.obs_dim)
            throw config_error("elemental.config.policy", "--policy " + arg + " has " + std::to_string(k.size()) +
                                                              " gains; task " + spec.name + " needs act_dim x obs_dim = " +
                                                              std::to_string(spec.act_dim * spec.obs_dim));
        const Eigen::MatrixXf K = Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
            k.data(), spec.act_dim, spec.obs_dim);
        return [K](const Eigen::MatrixXf& obs, Eigen::MatrixXf& a) { a = (K * obs).cwiseMax(-1.0f).cwiseMin(1.0f); };
    }
#ifdef ELEMENTAL_CLI_HAS_PPO
    if (!fs::exists(arg))
        throw io_error("elemental.io.missing", "policy file " + arg +
                                                   " does not exist (train an expert first, or pass --policy random | "
                                                   "linear:<gains> | FILE)");
    ppo p = ppo::from_json(read_json_file(arg));
    if (p.obs_dim() != spec.obs_dim || p.act_dim() != spec.act_dim)
        throw io_error("elemental.io.policy", arg + ": policy is " + std::to_string(p.obs_dim()) + " -> " +
                                                  std::to_string(p.act_dim()) + ", task " + spec.name + " is " +
                                                  std::to_string(spec.obs_dim) + " -> " + std::to_string(spec.act_dim));
    return policy_from(std::move(p), actions, seed);
#else
    throw config_error("elemental.config.policy",
                       "--policy " + arg + ": this build has no PPO policy reader; use random or linear:<gains>");
#endif
}

struct demos_options {
    std::string task, out, config, policy;
    std::string actions = "mean";
    int num = 5, width = 512, height = 512, frames = 8, supersample = 2;
    int best_of = 0; ///< roll out this many and keep the `num` most successful (0: off)
    std::string picture_of = "0"; ///< a trajectory index, first, best or longest (demo::picture_choice)
    std::uint64_t seed = 1;
    bool no_random = false;
};

/// `elemental demos` for task W.
template <class W>
void demos_for(const demos_options& o) {
    const auto t0 = std::chrono::steady_clock::now();
    json j;
    if (!o.config.empty() || fs::exists(task_dir(o.task) / "config.json")) j = load_task_config(o.task, o.config);
    const typename W::config cfg = W::config::from_json(section(j, "task"));
    const task_spec spec = W::make_spec(cfg);
    const std::string policy_arg =
        o.policy.empty() ? (task_dir(o.task) / "expert.json").string() : o.policy;
    rollout_options ro;
    ro.num_demos = o.num;
    ro.seed = o.seed;
    ro.action_mode = o.actions;
    ro.best_of = o.best_of;
    if (o.best_of != 0 && o.best_of < o.num)
        throw config_error("elemental.config.range", "--best-of " + std::to_string(o.best_of) +
                                                         " must be 0 (off) or at least --num " + std::to_string(o.num));
    ro.policy_name = o.policy.empty() ? "tasks/" + o.task + "/expert.json" : o.policy;
    const demo::picture_choice choice = demo::picture_choice::parse(o.picture_of, "--picture-of");
    if (choice.kind == demo::picture_choice::index && choice.which >= o.num)
        throw config_error("elemental.config.range", "--picture-of " + o.picture_of + " must be below --num " + std::to_string(o.num));
    demo::visual_options vo;
    vo.width = o.width;
    vo.height = o.height;
    vo.frames = o.frames;
    vo.supersample = o.supersample;

    const policy_fn policy = policy_from_argument(policy_arg, spec, o.actions, o.seed);
    const auto rec = demo::record_demos<W>(cfg, policy, ro, vo, choice);
    const fs::path out(o.out);
    save_demos(out, rec.demos);
    render::write_png(out / "visual_demo.png", rec.picture);
    write_file_atomic(out / "text_demo.txt", demo::text_demo(rec.demos, rec.pictured));
    if (!o.no_random)
        render::write_png(out / "random_visual_demo.png",
                          demo::picture_of_policy<W>(cfg, random_policy(o.seed), o.seed, vo));
    const auto st = rec.demos.stats();
    std::cout << "wrote " << rec.demos.size() << " demonstrations of " << spec.name << " to " << out.string()
              << " (policy " << ro.policy_name << ", " << o.actions << " actions, seed " << o.seed << ")\n";
    if (o.best_of > 0)
        std::cout << "  the " << rec.demos.size() << " most successful of " << o.best_of << " episodes (--best-of)\n";
    std::cout << "  episode lengths:";
    for (int l : st.lengths) std::cout << " " << l;
    std::cout << "\n  mean return " << st.mean_return << ", " << spec.success_name << " " << st.mean_success
              << "\n  visual demo: " << (out / "visual_demo.png").string() << " ("
              << (spec.visual == visual_demo_kind::superimposed ? "superimposed" : "keyframes") << ", trajectory "
              << rec.pictured << ")\n  "
              << std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() << " s\n";
}

inline void register_demos(CLI::App& app) {
    auto o = std::make_shared<demos_options>();
    auto* cmd = app.add_subcommand("demos", "Roll out demonstrations from a task's expert and draw the visual demo");
    cmd->add_option("-t,--task", o->task, "Task name (see `elemental tasks`)")->required();
    cmd->add_option("-o,--out", o->out, "Output directory")->required();
    cmd->add_option("-c,--config", o->config, "Task config JSON (default: tasks/<task>/config.json if present)");
    cmd->add_option("-p,--policy", o->policy,
                    "Policy: a PPO policy file (default tasks/<task>/expert.json), random, or linear:k0,k1,...");
    cmd->add_option("--actions", o->actions, "mean (deterministic) or sample")->check(CLI::IsMember({"mean", "sample"}));
    cmd->add_option("-n,--num", o->num, "Number of demonstrations")->check(CLI::Range(1, 10000));
    cmd->add_option("--best-of", o->best_of,
                    "Addition of ours: roll out this many episodes and keep the --num most successful by the task's "
                    "metric (0: off, every episode kept; recorded in demos.json)")
        ->check(CLI::Range(0, 100000));
    cmd->add_option("-s,--seed", o->seed, "Seed");
    cmd->add_option("--picture-of", o->picture_of,
                    "Which demonstration the visual demo shows: an index (default 0), first, best (highest success) or longest");
    cmd->add_option("--width", o->width, "Picture width (px)")->check(CLI::Range(16, 4096));
    cmd->add_option("--height", o->height, "Picture height (px)")->check(CLI::Range(16, 4096));
    cmd->add_option("--frames", o->frames, "Poses in a superimposed picture")->check(CLI::Range(1, 64));
    cmd->add_option("--supersample", o->supersample, "Per-axis supersampling")->check(CLI::Range(1, 4));
    cmd->add_flag("--no-random-demo", o->no_random, "Skip random_visual_demo.png");
    cmd->callback([o] { cli_task_named(o->task).demos(*o); });
}

} // namespace elemental::cli
