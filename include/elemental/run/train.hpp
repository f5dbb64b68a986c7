#pragma once
/// \file
/// Training a policy on a task's ground-truth reward (`elemental train`, and how every committed
/// expert was made): PPO with the task config's settings, a progress line per epoch (redrawn in
/// place on a terminal), and an output directory with policy.json (the weights, with "task",
/// obs_dim and act_dim so that eval and demos can refuse a policy of another task), metrics.jsonl
/// (one JSON object per epoch), config.json (every setting as resolved) and summary.json.
///
/// `keep_best` (an addition of ours, off by default): at every checkpoint the mean-action policy
/// is evaluated on that many fresh episodes (`evaluate_episodes`, its own seed stream, so the
/// training itself is unchanged) and the best so far by the task's success metric (ties: the
/// larger mean return) is kept as best.json. It exists because a ground-truth reward can pay
/// more for a behaviour its own success metric does not count: FrankaCabinet's reference reward
/// pays a drawer held just short of the 0.39 m that ends the episode (README, "FrankaCabinet").
#include <elemental/rl/ppo.hpp>
#include <elemental/run/config.hpp>
#include <elemental/run/evaluate.hpp>
#include <elemental/sim/vec_env.hpp>
#include <elemental/util/atomic_file.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>

namespace elemental {

struct train_options {
    std::string task = "cartpole";
    std::string variant; ///< sets task.variant (ant: reversed_obs, low_gravity, backward)
    std::string reward = "gt";
    std::string config;  ///< "" = tasks/<task>/config.json
    std::string out;     ///< "" = runs/train-<task>-<seed>
    std::uint64_t seed = 42;
    int epochs = 0;   ///< 0: the config's ppo.max_epochs
    int threads = 2;  ///< environment threads
    int num_envs = 0; ///< 0: the config's train.num_envs
    /// A policy.json or checkpoint.json to continue from (weights, normalisers, learning rate;
    /// Adam's moments start afresh). "" = a fresh policy from the seed.
    std::string init;
    int checkpoint_every = 20; ///< epochs between checkpoint.json writes (0: none)
    /// Episodes of the evaluation at each checkpoint that picks best.json (0: none; needs
    /// checkpoint_every > 0). The best starts afresh in a run continued with `init`.
    int keep_best = 0;
};

/// The stream of keep_best's evaluation worlds: not the training worlds' and not `elemental
/// eval`'s default seed, so that the episodes reported by eval did not pick the checkpoint.
inline std::uint64_t keep_best_seed(std::uint64_t seed) { return derive_seed(seed, 0x4245535445564Cull); } // "BESTEVL"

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

/// Trains as `o` says, printing progress to `progress` (in place when `tty`) and the result to
/// `out`; returns 0, or 1 when training diverged.
template <class W>
int train_policy(const train_options& o, std::ostream& progress, bool tty, std::ostream& out_text) {
    json cfg = load_task_config(o.task, o.config);
    if (!o.variant.empty()) cfg["task"]["variant"] = o.variant;
    const typename W::config tcfg = W::config::from_json(config_section(cfg, "task"));
    const ppo_config pcfg = ppo_config::from_json(config_section(cfg, "ppo"));
    config_reader tr(config_section(cfg, "train"), "train");
    int num_envs = tr.number("num_envs", 512, 1, 1 << 20);
    tr.finish();
    if (o.num_envs) num_envs = o.num_envs;
    if (num_envs < 1 || num_envs > (1 << 20))
        throw config_error("elemental.config.range", "--num-envs " + std::to_string(num_envs) + " is outside [1, 1048576]");
    if (o.threads < 1 || o.threads > 256)
        throw config_error("elemental.config.range", "--threads " + std::to_string(o.threads) + " is outside [1, 256]");
    if (o.epochs < 0) throw config_error("elemental.config.range", "--epochs " + std::to_string(o.epochs) + " must be >= 0");
    if (o.keep_best < 0 || o.keep_best > 100000)
        throw config_error("elemental.config.range", "--keep-best " + std::to_string(o.keep_best) + " is outside [0, 100000]");
    if (o.keep_best > 0 && o.checkpoint_every <= 0)
        throw config_error("elemental.config.range", "--keep-best " + std::to_string(o.keep_best) +
                                                         " evaluates at checkpoints, but --checkpoint-every is " +
                                                         std::to_string(o.checkpoint_every));
    const int epochs = o.epochs ? o.epochs : pcfg.max_epochs;
    const std::filesystem::path out = o.out.empty() ? std::filesystem::path("runs") / ("train-" + o.task + "-" + std::to_string(o.seed)) : std::filesystem::path(o.out);

    vec_env<W> env(tcfg, {.num_envs = num_envs, .threads = o.threads, .seed = o.seed});
    const task_spec& spec = env.spec();
    ppo agent = o.init.empty() ? ppo(spec.obs_dim, spec.act_dim, pcfg, o.seed) : ppo::from_json(read_json_file(o.init));
    if (agent.obs_dim() != spec.obs_dim || agent.act_dim() != spec.act_dim)
        throw config_error("elemental.config.init", "--init " + o.init + " is a " + std::to_string(agent.obs_dim()) +
                                                        " -> " + std::to_string(agent.act_dim()) + " policy; task " +
                                                        o.task + " needs " + std::to_string(spec.obs_dim) + " -> " +
                                                        std::to_string(spec.act_dim));
    // A continued run trains with this run's hyperparameters (config.json below says which);
    // the file gives the network, its weights, normalisers and learning rate.
    if (!o.init.empty()) agent.set_training_config(pcfg);

    json resolved = {{"task", config_section(cfg, "task").is_null() ? json::object() : config_section(cfg, "task")},
                     {"ppo", pcfg.to_json()},
                     {"train", {{"num_envs", num_envs}}}};
    write_file_atomic(out / "config.json", resolved.dump(2) + "\n");

    auto metrics = std::make_shared<std::string>();
    json best_eval = nullptr; // keep_best: what best.json scored
    agent.on_epoch([&, metrics](const epoch_stats& s) {
        json record = epoch_json(s);
        if (o.checkpoint_every > 0 && s.epoch % o.checkpoint_every == 0) {
            // A policy file `--init` (and eval, demos) can read, so an interrupted run continues.
            json ck = agent.to_json();
            ck["task"] = o.task;
            ck["checkpoint"] = {{"epoch", s.epoch}, {"env_steps", s.env_steps}, {"seed", o.seed}, {"init", o.init}};
            write_file_atomic(out / "checkpoint.json", ck.dump() + "\n");
            if (o.keep_best > 0) {
                // A copy read back from the checkpoint: what best.json holds is what was scored.
                ppo scored = ppo::from_json(ck);
                const policy_eval e = evaluate_episodes<W>(scored, tcfg, o.keep_best, o.threads, keep_best_seed(o.seed));
                record["eval_success"] = e.success;
                record["eval_return"] = e.mean_return;
                const bool better = best_eval.is_null() || e.success > best_eval.at("success").get<double>() ||
                                    (e.success == best_eval.at("success").get<double>() &&
                                     e.mean_return > best_eval.at("mean_return").get<double>());
                if (better) {
                    best_eval = {{"epoch", s.epoch}, {"env_steps", s.env_steps}, {"episodes", e.episodes},
                                 {"seed", keep_best_seed(o.seed)}, {"success_name", spec.success_name},
                                 {"success", e.success}, {"episode_length", e.episode_length},
                                 {"mean_return", e.mean_return}};
                    ck["best"] = best_eval;
                    write_file_atomic(out / "best.json", ck.dump() + "\n");
                }
            }
        }
        *metrics += record.dump() + "\n";
        if (s.epoch % 20 == 0) write_file_atomic(out / "metrics.jsonl", *metrics);
        const std::string line = progress_line(s, spec);
        if (tty) progress << "\r" << line << "\x1b[K" << std::flush;
        else progress << line << "\n";
    });
    const reward_fn gt = [](const step_batch& b, Eigen::VectorXf& r) { r = b.reward; };
    const train_report rep = agent.train(env, gt, {epochs});
    if (tty) progress << "\n";
    write_file_atomic(out / "metrics.jsonl", *metrics);

    json policy = agent.to_json();
    policy["task"] = o.task;
    policy["trained"] = {{"command", "elemental train"}, {"reward", o.reward}, {"seed", o.seed},
                         {"epochs", static_cast<int>(rep.epoch_reward.size())}, {"env_steps", rep.env_steps},
                         {"num_envs", num_envs}, {"threads", o.threads}, {"init", o.init}};
    write_file_atomic(out / "policy.json", policy.dump() + "\n");
    auto num = [](double x) { return std::isfinite(x) ? json(x) : json(nullptr); };
    // The run_summary keys (method, success_name, best, epoch_success ...) beside train's own, so
    // that `elemental report` reads this directory like any run's (run/summary.hpp).
    json best = {{"dir", "."}, {"train_final_success", num(rep.final_success)},
                 {"train_final_episode_length", num(rep.final_episode_length)}, {"env_steps", rep.env_steps},
                 {"epochs", static_cast<int>(rep.epoch_reward.size())}, {"diverged", rep.diverged}};
    json epoch_success = json::array();
    for (double x : rep.epoch_success) epoch_success.push_back(num(x));
    const json summary = {{"task", o.task},
                          {"method", "train"},
                          {"reward", o.reward},
                          {"best", best},
                          {"epoch_success", epoch_success},
                          {"seed", o.seed},
                          {"epochs", static_cast<int>(rep.epoch_reward.size())},
                          {"env_steps", rep.env_steps},
                          {"wall_seconds", rep.wall_seconds},
                          {"success_name", spec.success_name},
                          {"final_success", num(rep.final_success)},
                          {"final_episode_length", num(rep.final_episode_length)},
                          {"final_reward", num(rep.final_reward)},
                          {"diverged", rep.diverged},
                          {"keep_best", best_eval},
                          {"note", rep.note}};
    write_file_atomic(out / "summary.json", summary.dump(2) + "\n");

    out_text << "trained " << o.task << " (seed " << o.seed << "): " << rep.env_steps << " env steps in "
              << fixed(rep.wall_seconds, 1) << " s; final 100 steps: ";
    if (spec.success != success_kind::episode_length)
        out_text << spec.success_name << " " << fixed(rep.final_success, 3) << ", ";
    out_text << "mean episode length " << fixed(rep.final_episode_length, 1) << ", reward "
              << fixed(rep.final_reward, 3) << "/step\n"
              << "policy: " << (out / "policy.json").string() << "\n";
    if (!best_eval.is_null())
        out_text << "best of the checkpoints (" << o.keep_best << " episodes each): epoch " << best_eval.at("epoch").get<int>()
                 << ", " << spec.success_name << " " << fixed(best_eval.at("success").get<double>(), 3) << ": "
                 << (out / "best.json").string() << "\n";
    if (!rep.note.empty()) progress << "elemental: note: " << rep.note << "\n";
    if (rep.diverged) {
        progress << "elemental: [elemental.ppo.diverged] training stopped: " << rep.note << "\n";
        return 1;
    }
    return 0;
}

} // namespace elemental
