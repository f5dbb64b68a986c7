#pragma once
/// \file
/// The EUREKA baseline (Ma et al. 2024, as the ELEMENTAL paper compares against it): the model
/// writes the *reward* itself, in C++ (the reward contract of features/contract.hpp, built by the
/// same JIT path through `build_reward`), and PPO trains on it directly; there is no IRL.
///
///   per iteration: n samples (EUREKA's sampling) -> each built (compile + probe, re-prompted
///                  with the diagnostic up to max_repairs times) -> PPO for `policy_epochs`
///                  epochs on the written reward -> fitness = the task's ground-truth success of
///                  the trained policy (EUREKA's oracle) -> the fittest sample's reward and its
///                  reward reflection (each component's values at checkpoints along training,
///                  with max, mean and min; success and episode lengths alike) -> the model ->
///                  n new samples.
///
/// The run directory mirrors ELEMENTAL's (loop/elemental_loop.hpp): iter_<i>/replies.json,
/// iter_<i>/sample_<s>/{attempt_<a>/..., reply.txt, feedback.txt, policy.json, result.json},
/// iter_<i>/summary.json (with the code execution rate) and summary.json; a sample whose
/// result.json exists is never recomputed and recorded replies are never asked for again.
///
/// The candidate's reward is also evaluated on the final policy's states against the ground
/// truth (Pearson correlation, the paper's Table 2), through `reward_as_feature`.
#include <elemental/concepts.hpp>
#include <elemental/eval/rollout.hpp>
#include <elemental/loop/elemental_loop.hpp>
#include <elemental/loop/feedback.hpp>
#include <elemental/loop/prompts.hpp>
#include <elemental/loop/protocol.hpp>
#include <elemental/loop/results.hpp>
#include <elemental/util/run_dir.hpp>
#include <elemental/util/config.hpp>
#include <elemental/util/rng.hpp>

#include <Eigen/Core>

#include <chrono>
#include <functional>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace elemental {

// ---------------------------------------------------------------------------------------------
// RewardFn: what the model's reward module is to the EUREKA loop. `names()` is "reward" then the
// component names; `compute(obs, actions, out)` fills (1 + components) x N, row 0 the reward.
// `reward_module` (features/module.hpp) is one; tests use hand-written ones.
// ---------------------------------------------------------------------------------------------
template <class R>
concept RewardFn = requires(R& r, const R& cr, const Eigen::MatrixXf& obs, const Eigen::MatrixXf& act, Eigen::MatrixXf& out) {
    { cr.names() } -> std::convertible_to<const std::vector<std::string>&>;
    r.compute(obs, act, out);
};

/// An Environment that remembers the actions of its last step, so a reward over (s', a) can be
/// computed from inside a `reward_fn` (which sees only the step's batch).
template <class Env>
class action_recording_env {
    static_assert(check_environment<Env>());

public:
    explicit action_recording_env(std::unique_ptr<Env> env) : env_(std::move(env)) {}
    [[nodiscard]] const task_spec& spec() const { return env_->spec(); }
    [[nodiscard]] int num_envs() const { return env_->num_envs(); }
    [[nodiscard]] std::string_view observation_source() const { return env_->observation_source(); }
    const Eigen::MatrixXf& reset() { return env_->reset(); }
    const step_batch& step(const Eigen::MatrixXf& actions) {
        last_actions_ = actions.cwiseMax(-1.0f).cwiseMin(1.0f);  // as applied (the tasks clamp too)
        return env_->step(actions);
    }
    /// act_dim x N: the actions of the last step, clamped to [-1, 1] as the task applies them.
    [[nodiscard]] const Eigen::MatrixXf& last_actions() const { return last_actions_; }
    [[nodiscard]] Env& inner() { return *env_; }

private:
    std::unique_ptr<Env> env_;
    Eigen::MatrixXf last_actions_;
};

/// A written reward seen as a one-feature FeatureFn (its total reward), over the actions of an
/// `action_recording_env`: with theta = [1], `evaluate_policy` then reports the reward's
/// correlation with the ground truth on the policy's states.
template <RewardFn R, class Env>
class reward_as_feature {
public:
    reward_as_feature(R& reward, const action_recording_env<Env>& env) : reward_(&reward), env_(&env) {}
    [[nodiscard]] int num_features() const { return 1; }
    [[nodiscard]] const std::vector<std::string>& names() const { return names_; }
    void compute(const Eigen::MatrixXf& obs, Eigen::MatrixXf& out) {
        reward_->compute(obs, env_->last_actions(), buf_);
        out = buf_.topRows(1);
    }

private:
    R* reward_;
    const action_recording_env<Env>* env_;
    Eigen::MatrixXf buf_;
    std::vector<std::string> names_{"reward"};
};

/// Settings of the EUREKA baseline (the "eureka" section of a config). Defaults follow the
/// ELEMENTAL paper's comparison: as many iterations and samples as ELEMENTAL, and per sample as
/// many PPO epochs as one ELEMENTAL candidate spends (m x k).
struct eureka_config {
    int iterations = 3;
    int samples = 3;
    int max_repairs = 3;
    int policy_epochs = 150;  ///< PPO epochs per sample
    int checkpoints = 10;     ///< points along training in the reward reflection
    int train_envs = 512;
    int eval_envs = 32;
    int threads = 2;
    std::uint64_t seed = 42;

    static const config_fields<eureka_config>& fields() {
        using C = eureka_config;
        static const config_fields<C> f{
            number_field<C>("iterations", &C::iterations, 1, 100, "EUREKA iterations"),
            number_field<C>("samples", &C::samples, 1, 64, "reward samples per iteration"),
            number_field<C>("max_repairs", &C::max_repairs, 0, 10, "re-prompts with the diagnostic per sample"),
            number_field<C>("policy_epochs", &C::policy_epochs, 1, 1000000, "PPO epochs per sample"),
            number_field<C>("checkpoints", &C::checkpoints, 1, 1000, "points along training in the reward reflection"),
            number_field<C>("train_envs", &C::train_envs, 1, 65536, "training worlds per sample"),
            number_field<C>("eval_envs", &C::eval_envs, 1, 65536, "evaluation worlds per sample"),
            number_field<C>("threads", &C::threads, 1, 256, "environment threads"),
            number_field<C, std::uint64_t>("seed", &C::seed, 0, ~0ull, "seed"),
        };
        return f;
    }
    static eureka_config from_json(const json& j) { return fields().read(j, "eureka"); }
    [[nodiscard]] json to_json() const { return fields().write(*this); }
};

/// Means of `values` (one per call or epoch) over `k` equal segments: the "values along
/// training" of the reward reflection. Non-finite entries are skipped; an empty segment is NaN.
inline std::vector<double> checkpoint_means(const std::vector<double>& values, int k) {
    std::vector<double> out;
    const auto n = values.size();
    if (n == 0 || k < 1) return out;
    const std::size_t segs = std::min<std::size_t>(static_cast<std::size_t>(k), n);
    for (std::size_t s = 0; s < segs; ++s) {
        const std::size_t a = s * n / segs, b = (s + 1) * n / segs;
        double sum = 0;
        int cnt = 0;
        for (std::size_t i = a; i < b; ++i)
            if (std::isfinite(values[i])) {
                sum += values[i];
                ++cnt;
            }
        out.push_back(cnt ? sum / cnt : std::numeric_limits<double>::quiet_NaN());
    }
    return out;
}

/// One line of the reward reflection: `name: [v0, v1, ...], Max: x, Mean: y, Min: z`.
inline std::string reflection_line(const std::string& name, const std::vector<double>& v) {
    double lo = INFINITY, hi = -INFINITY, sum = 0;
    int n = 0;
    std::string s = name + ": [";
    for (std::size_t i = 0; i < v.size(); ++i) {
        s += (i ? ", " : "") + feedback_number(v[i]);
        if (std::isfinite(v[i])) {
            lo = std::min(lo, v[i]);
            hi = std::max(hi, v[i]);
            sum += v[i];
            ++n;
        }
    }
    const double nan = std::numeric_limits<double>::quiet_NaN();
    s += "], Max: " + feedback_number(n ? hi : nan) + ", Mean: " + feedback_number(n ? sum / n : nan) +
         ", Min: " + feedback_number(n ? lo : nan);
    return s;
}

/// The whole reward-reflection message (the EUREKA prompts' reflection.txt, then the code-output
/// instruction). `components` are the reward's terms and the total, in order.
inline std::string format_reward_reflection(const prompt_set& p,
                                            const std::vector<std::pair<std::string, std::vector<double>>>& components,
                                            const std::vector<double>& success, const std::vector<double>& episode_length,
                                            int checkpoints) {
    std::string body;
    for (const auto& [name, v] : components) body += reflection_line(name, v) + "\n";
    body += reflection_line("task_success", success) + "\n";
    body += reflection_line("episode_length", episode_length);
    return fill_template(p.reflection, {{"num_checkpoints", std::to_string(checkpoints)}, {"policy_feedback", body}},
                         "eureka/reflection.txt") +
           "\n" + fill_template(p.code_output, {}, "eureka/code_output.txt");
}

/// The EUREKA baseline over compile-time parts, as `elemental_loop`: the Environment, the
/// model's RewardFn, the PolicyOptimizer and a Reflector (a `vlm_reflector` over the EUREKA
/// prompts in `elemental run --method eureka`).
template <class Env, RewardFn Reward, class PolicyOptimizer, class Reflector>
class eureka_loop {
    static_assert(check_environment<Env>());
    static_assert(check_policy_optimizer<PolicyOptimizer, action_recording_env<Env>>());
    static_assert(check_reflector<Reflector>());

public:
    using env_factory = std::function<std::unique_ptr<Env>(int num_envs, std::uint64_t seed)>;
    using optimizer_factory = std::function<PolicyOptimizer(std::uint64_t seed)>;
    /// Builds a reply into a reward (never throws for faults of the model's code).
    using reward_builder = std::function<feature_build<Reward>(const std::string& reply)>;

    /// Ready-built policy objects and per-candidate sources, owned by the loop.
    struct parts {
        Reflector reflector;
        reward_builder build;
        env_factory make_env;
        optimizer_factory make_optimizer;
    };

    eureka_loop(eureka_config cfg, parts p, draft_context context, run_dir dir, loop_callbacks hooks = {})
        : cfg_(std::move(cfg)), parts_(std::move(p)), ctx_(std::move(context)), dir_(std::move(dir)), hooks_(std::move(hooks)) {}

    [[nodiscard]] Reflector& reflector() { return parts_.reflector; }
    [[nodiscard]] const eureka_config& config() const { return cfg_; }
    [[nodiscard]] loop_callbacks& callbacks() { return hooks_; }

    /// Runs (or resumes) the baseline; the best sample's policy and reward are copied to the
    /// run directory's top level.
    protocol_result run() {
        // EUREKA reflects on the fittest sample of the current iteration.
        protocol_result r = run_iterations(
            dir_, cfg_.iterations, cfg_.samples,
            [this](int it, const std::string& rep, const std::string& f, const std::string& note) {
                return replies(it, rep, with_human_note(parts_.reflector.prompts(), f, note));
            },
            [this](int it, int s, const std::string& reply) {
                candidate_result c = candidate(it, s, reply);
                if (hooks_.on_candidate) hooks_.on_candidate(c);
                return c;
            },
            [](const candidate_result& a, const candidate_result& b) { return select_by_gt_success::better(a, b); },
            hooks_.human_note);
        if (r.best)
            for (const char* f : {"policy.json", "policy.png", "reward.cpp"})
                if (dir_.exists(r.best->dir + "/" + f)) dir_.write(f, dir_.read(r.best->dir + "/" + f));
        return r;
    }

private:
    void log(const std::string& line) {
        if (hooks_.log) hooks_.log(line);
        else std::cerr << line << std::endl;
    }
    log_fn logger() {
        return [this](const std::string& line) { log(line); };
    }

    std::vector<std::string> replies(int it, const std::string& best_reply, const std::string& best_feedback) {
        return replies_for(dir_, parts_.reflector, ctx_, it, cfg_.samples, best_reply, best_feedback, logger(),
                           "[eureka " + unit_name(it) + "] drafting " + std::to_string(cfg_.samples) + " reward functions",
                           "[eureka " + unit_name(it) + "] reward reflection on the fittest sample");
    }

    candidate_result candidate(int it, int s, const std::string& reply) {
        const std::string cdir = unit_name(it, s);
        if (dir_.exists(cdir + "/result.json")) {
            log("[eureka " + cdir + "] done before, loaded");
            return candidate_result::from_json(dir_.read_json(cdir + "/result.json"));
        }
        log("[eureka " + cdir + "] building the reward");
        const auto t0 = std::chrono::steady_clock::now();
        auto b = build_with_repairs<Reward>(dir_, parts_.reflector, ctx_, parts_.build, cfg_.max_repairs, cdir, reply, logger());
        dir_.write(cdir + "/reply.txt", b.final_reply);
        candidate_result res;
        res.iteration = it;
        res.sample = s;
        res.dir = cdir;
        res.attempts = b.attempts;
        res.usable = b.built.has_value();
        res.usable_first_try = b.built.has_value() && b.attempts.size() == 1;
        if (b.built) {
            dir_.write(cdir + "/reward.cpp", b.source);
            try {
                train_candidate(*b.built, it, s, cdir, res);
            } catch (const error& e) {
                res.usable = false;
                res.runtime_error = e.what();
                log(std::string("  failed at run time: ") + e.what());
            }
        }
        if (!dir_.exists(cdir + "/feedback.txt")) dir_.write(cdir + "/feedback.txt", "");
        res.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        dir_.write_json(cdir + "/result.json", res.to_json());
        return res;
    }

    void train_candidate(Reward& reward, int it, int s, const std::string& cdir, candidate_result& res) {
        using wrapped = action_recording_env<Env>;
        const std::uint64_t cseed = derive_seed(cfg_.seed, 1000ull * static_cast<std::uint64_t>(it) + static_cast<std::uint64_t>(s));
        wrapped train_env(parts_.make_env(cfg_.train_envs, derive_seed(cseed, 1)));
        wrapped eval_env(parts_.make_env(cfg_.eval_envs, derive_seed(cseed, 2)));
        PolicyOptimizer opt = parts_.make_optimizer(derive_seed(cseed, 3));
        const std::vector<std::string> names = reward.names();
        const std::size_t nout = names.size();
        // Per reward call: the mean over worlds of the reward and of each component.
        std::vector<std::vector<double>> trace(nout);
        Eigen::MatrixXf buf;
        const reward_fn written = [&](const step_batch& b, Eigen::VectorXf& out) {
            reward.compute(b.next_obs, train_env.last_actions(), buf);
            out = buf.row(0).transpose();
            const Eigen::VectorXf m = buf.rowwise().mean();
            for (std::size_t k = 0; k < nout && k < static_cast<std::size_t>(m.size()); ++k)
                trace[k].push_back(static_cast<double>(m(static_cast<Eigen::Index>(k))));
        };
        const train_report rep = opt.train(train_env, written, train_budget{cfg_.policy_epochs});
        const act_fn act = [&opt](const Eigen::MatrixXf& o, Eigen::MatrixXf& a) { opt.act(o, a); };

        reward_as_feature<Reward, Env> as_feature(reward, eval_env);
        const Eigen::VectorXd one = Eigen::VectorXd::Ones(1);
        const rollout_stats fin = evaluate_policy(eval_env, act, &as_feature, &one);

        // Reward reflection: components first (EUREKA lists them), then the total.
        std::vector<std::pair<std::string, std::vector<double>>> comps;
        for (std::size_t k = 1; k < nout; ++k) comps.emplace_back(names[k], checkpoint_means(trace[k], cfg_.checkpoints));
        comps.emplace_back("reward", checkpoint_means(trace[0], cfg_.checkpoints));
        const auto succ = checkpoint_means(rep.epoch_success, cfg_.checkpoints);
        const auto len = checkpoint_means(rep.epoch_episode_length, cfg_.checkpoints);
        dir_.write(cdir + "/feedback.txt", format_reward_reflection(parts_.reflector.prompts(), comps, succ, len, cfg_.checkpoints));
        json trace_json = json::object();
        for (const auto& [n, v] : comps) {
            json a = json::array();
            for (double x : v) a.push_back(num_or_null(x));
            trace_json[n] = a;
        }
        dir_.write_json(cdir + "/training.json", {{"components", trace_json},
                                                  {"epoch_success", rep.epoch_success},
                                                  {"epoch_episode_length", rep.epoch_episode_length},
                                                  {"epoch_reward", rep.epoch_reward}});
        if constexpr (requires { opt.to_json(); }) dir_.write_json(cdir + "/policy.json", opt.to_json());
        if (hooks_.render_policy) dir_.write(cdir + "/policy.png", hooks_.render_policy(act));

        std::vector<std::int64_t> nonfinite;
        if constexpr (requires { reward.non_finite_counts(); }) nonfinite.assign(reward.non_finite_counts().begin(), reward.non_finite_counts().end());
        res.components = std::vector<std::string>(names.begin() + (nout ? 1 : 0), names.end());
        res.nonfinite = nonfinite;
        eval_result e;
        e.success = fin.success;
        e.episode_length = fin.episode_length;
        e.reward_correlation = fin.reward_correlation;
        e.written_reward = fin.irl_reward;
        e.gt_reward = fin.gt_reward;
        e.episodes = static_cast<int>(fin.lengths.size());
        res.eval = e;
        res.train_final_success = rep.final_success;
        res.train_final_episode_length = rep.final_episode_length;
        res.env_steps = rep.env_steps;
        res.diverged = rep.diverged;
        log("  result: success " + feedback_number(fin.success) + ", reward correlation " +
            feedback_number(fin.reward_correlation) + (rep.diverged ? " (training diverged: " + rep.note + ")" : ""));
    }

    eureka_config cfg_;
    parts parts_;
    draft_context ctx_;
    run_dir dir_;
    loop_callbacks hooks_;
};

} // namespace elemental
