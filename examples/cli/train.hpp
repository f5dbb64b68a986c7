#pragma once
// `elemental train --task T --reward gt`: PPO on the task's ground-truth reward. Writes into
// --out (default runs/train-<task>-<seed>): policy.json (the weights, with "task", obs_dim and
// act_dim so that eval and demos can refuse a policy of another task), metrics.jsonl (one JSON
// object per epoch), config.json (every setting as resolved) and summary.json. This is the
// command that made the committed tasks/<task>/expert.json.
#include "common.hpp"

#include <elemental/rl/ppo.hpp>

#include <cmath>
#include <cstdio>
#include <iomanip>
#include <memory>
#include <sstream>
#include <string>

namespace elemental::cli {

struct train_options {
    std::string task = "cartpole";
    std::string variant; // sets task.variant (ant: reversed_obs, low_gravity, backward)
    std::string reward = "gt";
    std::string config;
    std::string out;
    std::uint64_t seed = 42;
    int epochs = 0;   // 0: the config's ppo.max_epochs
    int threads = 2;  // environment threads
    int num_envs = 0; // 0: the config's train.num_envs
};

/// 1234567 -> "1.23M", 98304 -> "98.3k".
inline std::string human_count(double x) {
    char buf[32];
    if (!std::isfinite(x)) return "-";
    if (std::abs(x) >= 1e6) std::snprintf(buf, sizeof buf, "%.2fM", x / 1e6);
    else if (std::abs(x) >= 1e3) std::snprintf(buf, sizeof buf, "%.1fk", x / 1e3);
    else std::snprintf(buf, sizeof buf, "%.0f", x);
    return buf;
}

inline std::string human_seconds(double s) {
    char buf[32];
    if (!std::isfinite(s)) return "-";
    if (s >= 3600) std::snprintf(buf, sizeof buf, "%dh%02dm", static_cast<int>(s / 3600), static_cast<int>(s / 60) % 60);
    else if (s >= 60) std::snprintf(buf, sizeof buf, "%dm%02ds", static_cast<int>(s / 60), static_cast<int>(s) % 60);
    else std::snprintf(buf, sizeof buf, "%.0fs", s);
    return buf;
}

inline std::string fixed(double x, int digits) {
    if (!std::isfinite(x)) return "-";
    char buf[48];
    std::snprintf(buf, sizeof buf, "%.*f", digits, x);
    return buf;
}

/// One progress line: epoch, steps, steps/s, reward, success, learning rate, ETA.
inline std::string progress_line(const epoch_stats& s, const task_spec& spec) {
    std::ostringstream o;
    o << "epoch " << s.epoch << "/" << s.epochs << "  steps " << human_count(static_cast<double>(s.env_steps)) << "  "
      << human_count(s.steps_per_second) << " steps/s  reward " << fixed(s.mean_reward, 3) << "  " << spec.success_name
      << " " << fixed(s.success, spec.success == success_kind::episode_length ? 1 : 3) << "  lr " << std::scientific
      << std::setprecision(1) << s.learning_rate << std::defaultfloat << "  ETA " << human_seconds(s.eta_seconds);
    return o.str();
}

inline json epoch_json(const epoch_stats& s) {
    auto num = [](double x) { return std::isfinite(x) ? json(x) : json(nullptr); };
    return {{"epoch", s.epoch},
            {"env_steps", s.env_steps},
            {"steps_per_second", num(s.steps_per_second)},
            {"mean_reward", num(s.mean_reward)},
            {"success", num(s.success)},
            {"episode_length", num(s.episode_length)},
            {"learning_rate", num(s.learning_rate)},
            {"kl", num(s.kl)}};
}

template <class W>
int train_task(const train_options& o) {
    json cfg = load_task_config(o.task, o.config);
    if (!cfg.is_object())
        throw config_error("elemental.config.type", "the config of " + o.task + " must be a JSON object");
    if (!o.variant.empty()) cfg["task"]["variant"] = o.variant;
    const typename W::config tcfg = W::config::from_json(section(cfg, "task"));
    const ppo_config pcfg = ppo_config::from_json(section(cfg, "ppo"));
    config_reader tr(section(cfg, "train"), "train");
    int num_envs = tr.number("num_envs", 512, 1, 1 << 20);
    tr.finish();
    if (o.num_envs) num_envs = o.num_envs;
    if (num_envs < 1 || num_envs > (1 << 20))
        throw config_error("elemental.config.range", "--num-envs " + std::to_string(num_envs) + " is outside [1, 1048576]");
    if (o.threads < 1 || o.threads > 256)
        throw config_error("elemental.config.range", "--threads " + std::to_string(o.threads) + " is outside [1, 256]");
    if (o.epochs < 0) throw config_error("elemental.config.range", "--epochs " + std::to_string(o.epochs) + " must be >= 0");
    const int epochs = o.epochs ? o.epochs : pcfg.max_epochs;
    const fs::path out = o.out.empty() ? fs::path("runs") / ("train-" + o.task + "-" + std::to_string(o.seed)) : fs::path(o.out);

    vec_env<W> env(tcfg, {.num_envs = num_envs, .threads = o.threads, .seed = o.seed});
    const task_spec& spec = env.spec();
    ppo agent(spec.obs_dim, spec.act_dim, pcfg, o.seed);

    json resolved = {{"task", section(cfg, "task").is_null() ? json::object() : section(cfg, "task")},
                     {"ppo", pcfg.to_json()},
                     {"train", {{"num_envs", num_envs}}}};
    write_file_atomic(out / "config.json", resolved.dump(2) + "\n");

    const bool tty = stderr_is_terminal();
    auto metrics = std::make_shared<std::string>();
    agent.on_epoch([&, metrics](const epoch_stats& s) {
        *metrics += epoch_json(s).dump() + "\n";
        if (s.epoch % 20 == 0) write_file_atomic(out / "metrics.jsonl", *metrics);
        const std::string line = progress_line(s, spec);
        if (tty) std::cerr << "\r" << line << "\x1b[K" << std::flush;
        else std::cerr << line << "\n";
    });
    const reward_fn gt = [](const step_batch& b, Eigen::VectorXf& r) { r = b.reward; };
    const train_report rep = agent.train(env, gt, {epochs});
    if (tty) std::cerr << "\n";
    write_file_atomic(out / "metrics.jsonl", *metrics);

    json policy = agent.to_json();
    policy["task"] = o.task;
    policy["trained"] = {{"command", "elemental train"}, {"reward", o.reward}, {"seed", o.seed},
                         {"epochs", static_cast<int>(rep.epoch_reward.size())}, {"env_steps", rep.env_steps},
                         {"num_envs", num_envs}, {"threads", o.threads}};
    write_file_atomic(out / "policy.json", policy.dump() + "\n");
    auto num = [](double x) { return std::isfinite(x) ? json(x) : json(nullptr); };
    const json summary = {{"task", o.task},
                          {"reward", o.reward},
                          {"seed", o.seed},
                          {"epochs", static_cast<int>(rep.epoch_reward.size())},
                          {"env_steps", rep.env_steps},
                          {"wall_seconds", rep.wall_seconds},
                          {"success_name", spec.success_name},
                          {"final_success", num(rep.final_success)},
                          {"final_episode_length", num(rep.final_episode_length)},
                          {"final_reward", num(rep.final_reward)},
                          {"diverged", rep.diverged},
                          {"note", rep.note}};
    write_file_atomic(out / "summary.json", summary.dump(2) + "\n");

    std::cout << "trained " << o.task << " (seed " << o.seed << "): " << rep.env_steps << " env steps in "
              << fixed(rep.wall_seconds, 1) << " s; final 100 steps: ";
    if (spec.success != success_kind::episode_length)
        std::cout << spec.success_name << " " << fixed(rep.final_success, 3) << ", ";
    std::cout << "mean episode length " << fixed(rep.final_episode_length, 1) << ", reward "
              << fixed(rep.final_reward, 3) << "/step\n"
              << "policy: " << (out / "policy.json").string() << "\n";
    if (!rep.note.empty()) std::cerr << "elemental: note: " << rep.note << "\n";
    if (rep.diverged) {
        std::cerr << "elemental: [elemental.ppo.diverged] training stopped: " << rep.note << "\n";
        return 1;
    }
    return 0;
}

inline void register_train(CLI::App& app) {
    auto o = std::make_shared<train_options>();
    auto* cmd = app.add_subcommand("train", "Train a PPO policy on a task's ground-truth reward");
    cmd->add_option("-t,--task", o->task, "Task (see `elemental tasks`)")->capture_default_str();
    cmd->add_option("--variant", o->variant, "Task variant (ant: reversed_obs, low_gravity, backward)");
    cmd->add_option("--reward", o->reward, "Reward to train on: gt (the task's ground truth)")
        ->check(CLI::IsMember({"gt"}))
        ->capture_default_str();
    cmd->add_option("-c,--config", o->config, "Config JSON (default tasks/<task>/config.json)");
    cmd->add_option("-s,--seed", o->seed, "Seed of the run")->capture_default_str();
    cmd->add_option("-e,--epochs", o->epochs, "PPO epochs (default: the config's ppo.max_epochs)");
    cmd->add_option("-j,--threads", o->threads, "Environment threads")->capture_default_str();
    cmd->add_option("-n,--num-envs", o->num_envs, "Parallel worlds (default: the config's train.num_envs)");
    cmd->add_option("-o,--out", o->out, "Output directory (default runs/train-<task>-<seed>)");
    cmd->callback([o] {
        const int rc = with_task(o->task, [&]<class W>(std::type_identity<W>) { return train_task<W>(*o); });
        if (rc != 0) throw CLI::RuntimeError(rc);
    });
}

} // namespace elemental::cli
