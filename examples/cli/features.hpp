#pragma once
// `elemental features check --task T FILE`: the loop's own JIT path by hand. FILE is a feature
// function (a .cpp in the model's contract) or a whole model reply (Markdown around a ```cpp
// block). It is extracted, checked, compiled (or found in the cache), probed in the sandbox on
// states of random rollouts of the task, and summarised: each feature's name with its mean, min
// and max over those states. On any fault the diagnostic the model would get is printed and the
// exit status is non-zero (2); 0 means the loop could use the module.
#include "common.hpp"

#include <elemental/features/build.hpp>

#include <cstdio>
#include <memory>

namespace elemental::cli {

/// obs_dim x (envs * steps) post-step states of random-action rollouts of task W.
template <class W>
Eigen::MatrixXf random_rollout_states(const typename W::config& cfg, int states, std::uint64_t seed) {
    const int envs = std::min(16, states);
    const int steps = (states + envs - 1) / envs;
    vec_env<W> env(cfg, {.num_envs = envs, .threads = 1, .seed = seed});
    env.reset();
    rng g(derive_seed(seed, 0xfea7u));
    Eigen::MatrixXf act(env.spec().act_dim, envs), obs(env.spec().obs_dim, static_cast<Eigen::Index>(envs) * steps);
    for (int t = 0; t < steps; ++t) {
        for (Eigen::Index k = 0; k < act.size(); ++k) act.data()[k] = uniform(g, -1.0f, 1.0f);
        obs.middleCols(static_cast<Eigen::Index>(t) * envs, envs) = env.step(act).next_obs;
    }
    return obs.leftCols(states);
}

struct features_check_options {
    std::string task = "cartpole", file, config, compiler, cache_dir;
    int states = 1024;
    std::uint64_t seed = 1;
    bool no_native = false, no_seccomp = false;
};

/// `elemental features check` for task W.
template <class W>
void features_check_for(const features_check_options& o) {
    json j;
    if (!o.config.empty() || fs::exists(task_dir(o.task) / "config.json")) j = load_task_config(o.task, o.config);
    const typename W::config cfg = W::config::from_json(section(j, "task"));
    const task_spec spec = W::make_spec(cfg);
    const Eigen::MatrixXf states = random_rollout_states<W>(cfg, o.states, o.seed);
    jit_options jo;
    if (!o.compiler.empty()) jo.compiler = o.compiler;
    jo.cache_dir = o.cache_dir;
    jo.march_native = !o.no_native;
    jo.probe.seccomp = !o.no_seccomp;
    const jit_compiler jit(jo);
    const auto cand = build_features(jit, read_file(o.file), spec, states);
    std::cout << o.file << ": " << (cand.extraction_note.empty() ? "no code" : cand.extraction_note);
    if (!cand.key.empty())
        std::cout << ", module " << cand.key.substr(0, 12) << " ("
                  << (cand.cache_hit ? "cache hit" : "compiled in " + std::to_string(cand.compile_seconds).substr(0, 5) + " s")
                  << ")";
    std::cout << "\n";
    if (!cand.ok()) {
        std::cout << "NOT USABLE\n";
        const std::string& tag = cand.diag.tag;
        if (tag.rfind("elemental.compile.", 0) == 0) throw compile_error(tag, cand.diag.text);
        throw probe_error(tag, cand.diag.text);
    }
    std::cout << "probed on " << states.cols() << " " << spec.name << " states (random actions, seed " << o.seed
              << ") in " << std::to_string(cand.probe_seconds).substr(0, 5) << " s; sandbox: "
              << (cand.sandbox_note.empty() ? "rlimits + seccomp" : cand.sandbox_note) << "\n";
    std::size_t w = 4;
    for (const auto& n : cand.names) w = std::max(w, n.size());
    std::printf("  %3s  %-*s %12s %12s %12s\n", "#", static_cast<int>(w), "name", "mean", "min", "max");
    for (int k = 0; k < static_cast<int>(cand.names.size()); ++k) {
        const auto row = cand.probe_values.row(k);
        std::printf("  %3d  %-*s %12.5g %12.5g %12.5g\n", k + 1, static_cast<int>(w),
                    cand.names[static_cast<std::size_t>(k)].c_str(), static_cast<double>(row.mean()),
                    static_cast<double>(row.minCoeff()), static_cast<double>(row.maxCoeff()));
    }
    std::fflush(stdout);
    for (const auto& warn : cand.warnings) std::cout << "warning: " << warn << "\n";
    std::cout << "usable: " << cand.names.size() << " features\n";
}

inline void register_features(CLI::App& app) {
    auto o = std::make_shared<features_check_options>();
    auto* cmd = app.add_subcommand("features", "Model-written feature functions");
    cmd->require_subcommand(1);
    auto* check = cmd->add_subcommand("check", "Compile, sandbox-probe and summarise a feature function file");
    check->add_option("FILE", o->file, "A .cpp feature function, or a model reply containing one")
        ->required()
        ->check(CLI::ExistingFile);
    check->add_option("-t,--task", o->task, "Task whose states it is probed on (see `elemental tasks`)")->required();
    check->add_option("-c,--config", o->config, "Task config JSON (default: tasks/<task>/config.json if present)");
    check->add_option("-n,--states", o->states, "Number of probe states (random-action rollouts)")
        ->check(CLI::Range(1, 1000000));
    check->add_option("-s,--seed", o->seed, "Seed of the rollouts");
    check->add_option("--compiler", o->compiler, "C++ compiler (default g++)");
    check->add_option("--cache-dir", o->cache_dir, "Module cache (default $XDG_CACHE_HOME/elemental)");
    check->add_flag("--no-native", o->no_native, "Build without -march=native");
    check->add_flag("--no-seccomp", o->no_seccomp, "Probe under rlimits only");
    check->callback([o] { cli_task_named(o->task).features_check(*o); });
}

} // namespace elemental::cli
