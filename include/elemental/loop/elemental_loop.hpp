#pragma once
/// \file
/// `elemental_loop<Environment, FeatureFn, PolicyOptimizer, Reflector>` (alias `ElementalLoop`):
/// the paper's three phases (DESIGN.md, "The shape").
///
///   phase 1  the Reflector drafts n replies; each is built into a FeatureFn (JIT compile + probe),
///            re-prompted with the diagnostic up to `max_repairs` times when it is not usable;
///   phase 2  approximate MaxEnt IRL per usable candidate (Algorithm 1): theta uniform; m times
///            { k PPO epochs on R(s) = theta . phi(s); policy feature counts; Eq. 4-6 update };
///   phase 3  Box 2 feedback on the best candidate -> the Reflector -> n new replies.
///
/// Every reply, source, diagnostic, weight history and result is written to the run directory
/// as it is made; a candidate whose result.json exists is never recomputed, and recorded replies
/// are never asked for again, so `--resume` after a kill gives the same summary.
#include <elemental/concepts.hpp>
#include <elemental/eval/rollout.hpp>
#include <elemental/irl/maxent.hpp>
#include <elemental/loop/feedback.hpp>
#include <elemental/loop/run_dir.hpp>
#include <elemental/util/config.hpp>
#include <elemental/util/rng.hpp>

#include <Eigen/Core>

#include <chrono>
#include <functional>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

namespace elemental {

/// Settings of the loop (paper, hyperparameter table: 3 iterations, 3 samples, m 5, alpha 1).
struct loop_config {
    int iterations = 3;
    int samples = 3;
    int max_repairs = 3;
    std::string selection = "demo_match"; ///< or "gt_success" (the oracle EUREKA uses)
    irl_options irl{};
    int policy_epochs = 30;               ///< k: PPO epochs per IRL iteration
    bool counts_from_training = false;    ///< policy counts from the training rollouts (else evaluation rollouts)
    int train_envs = 512;
    int eval_envs = 32;
    int threads = 2;
    int feedback_steps = 100;             ///< Box 2: means over the policy's last steps of training
    bool reflection = true;               ///< false: the no-self-reflection ablation (see reflector.hpp)
    std::uint64_t seed = 42;

    static loop_config from_json(const json& j) {
        loop_config c;
        config_reader r(j, "loop");
        c.iterations = r.number("iterations", c.iterations, 1, 100);
        c.samples = r.number("samples", c.samples, 1, 64);
        c.max_repairs = r.number("max_repairs", c.max_repairs, 0, 10);
        c.selection = r.string("selection", c.selection, {"demo_match", "gt_success"});
        c.irl.iterations = r.number("irl_iterations", c.irl.iterations, 1, 1000);
        c.irl.alpha = r.number("alpha", c.irl.alpha, 1e-6, 1e3);
        c.irl.normalize_gradient = r.boolean("normalize_gradient", c.irl.normalize_gradient);
        c.irl.normalize_weights = r.boolean("normalize_weights", c.irl.normalize_weights);
        const auto counts = r.string("feature_counts", "trajectory_sum", {"trajectory_sum", "step_mean"});
        c.irl.counts = counts == "step_mean" ? feature_count_mode::step_mean : feature_count_mode::trajectory_sum;
        c.irl.noise_z = r.number("gradient_noise_z", c.irl.noise_z, 0.0, 100.0);
        c.irl.match_tolerance = r.number("gradient_match_tolerance", c.irl.match_tolerance, 0.0, 100.0);
        c.policy_epochs = r.number("policy_epochs", c.policy_epochs, 1, 100000);
        c.counts_from_training = r.boolean("counts_from_training", c.counts_from_training);
        c.train_envs = r.number("train_envs", c.train_envs, 1, 65536);
        c.eval_envs = r.number("eval_envs", c.eval_envs, 1, 65536);
        c.threads = r.number("threads", c.threads, 1, 256);
        c.feedback_steps = r.number("feedback_steps", c.feedback_steps, 1, 100000);
        c.reflection = r.boolean("reflection", c.reflection);
        c.seed = r.number<std::uint64_t>("seed", c.seed, 0, ~0ull);
        r.finish();
        return c;
    }
    [[nodiscard]] json to_json() const {
        return {{"iterations", iterations}, {"samples", samples}, {"max_repairs", max_repairs},
                {"selection", selection}, {"irl_iterations", irl.iterations}, {"alpha", irl.alpha},
                {"normalize_gradient", irl.normalize_gradient}, {"normalize_weights", irl.normalize_weights},
                {"feature_counts", irl.counts == feature_count_mode::step_mean ? "step_mean" : "trajectory_sum"},
                {"gradient_noise_z", irl.noise_z}, {"gradient_match_tolerance", irl.match_tolerance},
                {"policy_epochs", policy_epochs}, {"counts_from_training", counts_from_training},
                {"train_envs", train_envs}, {"eval_envs", eval_envs}, {"threads", threads},
                {"feedback_steps", feedback_steps}, {"reflection", reflection}, {"seed", seed}};
    }
};

/// The result of building one reply into features: usable features, or the diagnostic that
/// goes back to the model.
template <class F>
struct feature_build {
    std::optional<F> features;
    std::string source;     ///< the extracted source (may be empty when extraction failed)
    std::string tag;        ///< stable error tag of the diagnostic
    std::string diagnostic; ///< short text for the re-prompt
};

/// Demonstration states: one obs_dim x T matrix per trajectory (the states the steps reached).
struct demo_states {
    std::vector<Eigen::MatrixXf> trajectories;

    [[nodiscard]] Eigen::MatrixXf all() const {
        Eigen::Index cols = 0;
        for (const auto& t : trajectories) cols += t.cols();
        Eigen::MatrixXf out(trajectories.empty() ? 0 : trajectories[0].rows(), cols);
        Eigen::Index at = 0;
        for (const auto& t : trajectories) {
            out.middleCols(at, t.cols()) = t;
            at += t.cols();
        }
        return out;
    }
    [[nodiscard]] double mean_length() const {
        double s = 0;
        for (const auto& t : trajectories) s += static_cast<double>(t.cols());
        return trajectories.empty() ? 0 : s / static_cast<double>(trajectories.size());
    }
};

inline json to_json_vec(const Eigen::VectorXd& v) { return std::vector<double>(v.data(), v.data() + v.size()); }
inline Eigen::VectorXd from_json_vec(const json& j) {
    const auto v = j.get<std::vector<double>>();
    return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}
/// JSON cannot hold NaN: store it as null, read null back as NaN.
inline json num_or_null(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }
inline double num_from(const json& j) { return j.is_number() ? j.get<double>() : std::numeric_limits<double>::quiet_NaN(); }

namespace detail {

/// Pieces ElementalLoop and the EUREKA baseline (baselines/eureka.hpp) share: where a model
/// reply comes from and how a reply is built with repairs, both replayed from the run directory.
using log_fn = std::function<void(const std::string&)>;

/// The n replies of iteration `it`: from DIR/iter_<it>/replies.json when recorded, else drafted
/// (first iteration, or nothing to reflect on) or reflected on `best_reply` with its feedback;
/// recorded before they are returned. `what` names the lines of progress.
template <class Reflector>
std::vector<std::string> replies_for(const run_dir& dir, Reflector& reflector, const draft_context& ctx, int it,
                                     int samples, const std::string& best_reply, const std::string& best_feedback,
                                     const log_fn& log, const std::string& draft_line, const std::string& reflect_line) {
    const std::string file = "iter_" + std::to_string(it) + "/replies.json";
    if (dir.exists(file)) {
        auto v = dir.read_json(file).at("replies").get<std::vector<std::string>>();
        if (static_cast<int>(v.size()) >= samples) return v;
    }
    std::vector<std::string> v;
    if (it == 0 || best_reply.empty()) {
        log(draft_line);
        v = reflector.draft(ctx, samples);
    } else {
        log(reflect_line);
        v = reflector.reflect(ctx, reflection_context{best_reply, best_feedback, false}, samples);
    }
    if (static_cast<int>(v.size()) < samples)
        throw vlm_error("elemental.vlm.too_few_replies",
                        "asked for " + std::to_string(samples) + " replies, got " + std::to_string(v.size()));
    v.resize(static_cast<std::size_t>(samples));
    dir.write_json(file, {{"replies", v}});
    return v;
}

/// Builds `reply` with `build`, re-prompting the reflector with the diagnostic up to
/// `max_repairs` times; every attempt's reply, source and diagnostic is written under `cdir`
/// and a recorded next attempt is read back instead of asked for again. Returns the built
/// object (and its source, final reply) or nothing when every attempt failed.
template <class T, class Reflector, class Build>
std::optional<T> build_with_repairs(const run_dir& dir, Reflector& reflector, const draft_context& ctx,
                                    const prompt_set& prompts, Build& build, int max_repairs, const std::string& cdir,
                                    std::string reply, json& attempts, std::string& final_reply, std::string& source,
                                    const log_fn& log) {
    for (int a = 0; a <= max_repairs; ++a) {
        const std::string adir = cdir + "/attempt_" + std::to_string(a);
        dir.write(adir + "/reply.txt", reply);
        auto b = build(reply);
        dir.write(adir + "/source.cpp", b.source);
        if (b.features) {
            attempts.push_back({{"attempt", a}, {"usable", true}});
            final_reply = reply;
            source = b.source;
            return std::move(b.features);
        }
        dir.write(adir + "/diagnostic.txt", "[" + b.tag + "] " + b.diagnostic + "\n");
        attempts.push_back({{"attempt", a}, {"usable", false}, {"tag", b.tag}, {"diagnostic", b.diagnostic}});
        log("  attempt " + std::to_string(a + 1) + ": [" + b.tag + "] " + b.diagnostic.substr(0, 200));
        if (a == max_repairs) break;
        const std::string next = cdir + "/attempt_" + std::to_string(a + 1) + "/reply.txt";
        if (dir.exists(next)) {
            reply = dir.read(next);
            continue;
        }
        auto fixed = reflector.reflect(ctx, reflection_context{reply, repair_text(prompts, b.diagnostic), true}, 1);
        if (fixed.empty()) break;
        reply = fixed[0];
    }
    final_reply = reply;
    return std::nullopt;
}

/// The protocol both loops run: per iteration, n replies (drafted, or reflected on the previous
/// iteration's best and its feedback), one result per reply, the best usable one by `better`,
/// the code execution rates; each iteration's summary is written to iter_<it>/summary.json.
/// Returns the iterations and the best result over all of them (null when none was usable).
template <class Replies, class Candidate, class Better>
std::pair<json, json> run_iterations(const run_dir& dir, int iterations, int samples, Replies&& replies_for,
                                     Candidate&& candidate, Better&& better) {
    json out = json::array(), best_overall;
    std::string best_reply, best_feedback;
    for (int it = 0; it < iterations; ++it) {
        const std::string idir = "iter_" + std::to_string(it);
        const std::vector<std::string> replies = replies_for(it, best_reply, best_feedback);
        json cands = json::array();
        int usable = 0, usable_first = 0, best = -1;
        for (int s = 0; s < samples; ++s) {
            json res = candidate(it, s, replies[static_cast<std::size_t>(s)]);
            if (res.value("usable", false)) {
                ++usable;
                if (best < 0 || better(res, cands[static_cast<std::size_t>(best)])) best = s;
            }
            if (res.value("usable_first_try", false)) ++usable_first;
            cands.push_back(std::move(res));
        }
        json summary = {{"iteration", it},
                        {"candidates", cands},
                        {"best_sample", best},
                        {"code_execution_rate", static_cast<double>(usable) / samples},
                        {"code_execution_rate_first_try", static_cast<double>(usable_first) / samples}};
        if (best >= 0) {
            const json& b = cands[static_cast<std::size_t>(best)];
            best_reply = dir.read(idir + "/sample_" + std::to_string(best) + "/reply.txt");
            best_feedback = dir.read(idir + "/sample_" + std::to_string(best) + "/feedback.txt");
            if (best_overall.is_null() || better(b, best_overall)) best_overall = b;
        }
        dir.write_json(idir + "/summary.json", summary);
        out.push_back(std::move(summary));
    }
    return {std::move(out), std::move(best_overall)};
}

} // namespace detail

template <class Env, class FeatureFn, class PolicyOptimizer, class Reflector>
class elemental_loop {
    static_assert(check_environment<Env>());
    static_assert(check_feature_fn<FeatureFn>());
    static_assert(check_policy_optimizer<PolicyOptimizer, Env>());
    static_assert(check_reflector<Reflector>());

public:
    /// Makes an environment with `num_envs` worlds seeded with `seed`.
    using env_factory = std::function<std::unique_ptr<Env>(int num_envs, std::uint64_t seed)>;
    /// Makes a fresh policy optimiser (one per candidate) seeded with `seed`.
    using optimizer_factory = std::function<PolicyOptimizer(std::uint64_t seed)>;
    /// Builds a reply into features (never throws for faults of the model's code).
    using feature_builder = std::function<feature_build<FeatureFn>(const std::string& reply)>;
    /// Draws a policy's behaviour (PNG bytes); optional.
    using policy_renderer = std::function<std::string(const act_fn&)>;

    elemental_loop(loop_config cfg, env_factory make_env, optimizer_factory make_optimizer, feature_builder build,
                   Reflector reflector, draft_context context, demo_states demos, run_dir dir)
        : cfg_(std::move(cfg)), make_env_(std::move(make_env)), make_optimizer_(std::move(make_optimizer)),
          build_(std::move(build)), reflector_(std::move(reflector)), ctx_(std::move(context)),
          demos_(std::move(demos)), dir_(std::move(dir)) {
        if (demos_.trajectories.empty())
            throw config_error("elemental.loop.no_demos", "the loop needs at least one demonstration trajectory");
        observation_stats(demos_.all(), demo_obs_mean_, demo_obs_sd_);
    }

    [[nodiscard]] Reflector& reflector() { return reflector_; }
    [[nodiscard]] const loop_config& config() const { return cfg_; }
    void on_render(policy_renderer r) { render_ = std::move(r); }
    /// Lines of progress go here (std::cerr by default; nullptr silences them).
    void set_log(std::ostream* os) { log_ = os; }

    /// Runs (or resumes) the whole protocol; returns the summary also written to summary.json.
    json run() {
        dir_.remove_stale_temporaries();
        // Each iteration's best by the configured selection; the next iteration reflects on it.
        json iterations, best_overall;
        std::tie(iterations, best_overall) = detail::run_iterations(
            dir_, cfg_.iterations, cfg_.samples,
            [this](int it, const std::string& r, const std::string& f) { return replies_for(it, r, f); },
            [this](int it, int s, const std::string& reply) { return candidate(it, s, reply); },
            [this](const json& a, const json& b) { return better(a, b); });
        json summary = {{"task", ctx_.spec->name},
                        {"selection", cfg_.selection},
                        {"config", cfg_.to_json()},
                        {"iterations", iterations},
                        {"best", best_overall},
                        {"demo_episode_length", demos_.mean_length()}};
        if (!best_overall.is_null()) {
            const std::string from = best_overall["dir"].get<std::string>();
            if (dir_.exists(from + "/policy.json")) dir_.write("policy.json", dir_.read(from + "/policy.json"));
            if (dir_.exists(from + "/policy.png")) dir_.write("policy.png", dir_.read(from + "/policy.png"));
        }
        dir_.write_json("summary.json", summary);
        return summary;
    }

private:
    bool better(const json& a, const json& b) const {
        if (cfg_.selection == "gt_success") return num_from(a["eval"]["success"]) > num_from(b["eval"]["success"]);
        return num_from(a["eval"]["demo_match"]) < num_from(b["eval"]["demo_match"]);
    }

    void log(const std::string& line) {
        if (log_) *log_ << line << std::endl;
    }

    /// The n replies of iteration `it`, from the run directory when recorded, else from the Reflector.
    std::vector<std::string> replies_for(int it, const std::string& best_reply, const std::string& best_feedback) {
        return detail::replies_for(dir_, reflector_, ctx_, it, cfg_.samples, best_reply, best_feedback, log_fn(),
                                   "[iteration " + std::to_string(it + 1) + "] drafting " + std::to_string(cfg_.samples) +
                                       " feature functions",
                                   "[iteration " + std::to_string(it + 1) + "] reflecting on the best candidate");
    }

    /// Builds a reply, re-prompting with the diagnostic up to max_repairs times; records every attempt.
    std::optional<FeatureFn> build_with_repairs(const std::string& cdir, std::string reply, json& attempts,
                                                std::string& final_reply) {
        std::string source;
        return detail::build_with_repairs<FeatureFn>(dir_, reflector_, ctx_, reflector_prompts(), build_, cfg_.max_repairs,
                                                     cdir, std::move(reply), attempts, final_reply, source, log_fn());
    }

    detail::log_fn log_fn() {
        return [this](const std::string& line) { log(line); };
    }

    const prompt_set& reflector_prompts() {
        if constexpr (requires { reflector_.prompts(); }) return reflector_.prompts();
        else if constexpr (requires { reflector_.inner().prompts(); }) return reflector_.inner().prompts();
        else {
            static const prompt_set p = prompt_set::load();
            return p;
        }
    }

    /// One candidate: build, IRL, evaluate, feedback. Skipped (loaded) when already completed.
    json candidate(int it, int s, const std::string& reply) {
        const std::string cdir = "iter_" + std::to_string(it) + "/sample_" + std::to_string(s);
        if (dir_.exists(cdir + "/result.json")) {
            log("[iteration " + std::to_string(it + 1) + " sample " + std::to_string(s + 1) + "] done before, loaded");
            return dir_.read_json(cdir + "/result.json");
        }
        log("[iteration " + std::to_string(it + 1) + " sample " + std::to_string(s + 1) + "] building features");
        const auto t0 = std::chrono::steady_clock::now();
        json attempts = json::array();
        std::string final_reply;
        auto features = build_with_repairs(cdir, reply, attempts, final_reply);
        dir_.write(cdir + "/reply.txt", final_reply);
        json res = {{"iteration", it}, {"sample", s}, {"dir", cdir}, {"attempts", attempts},
                    {"usable", features.has_value()},
                    {"usable_first_try", features.has_value() && attempts.size() == 1}};
        if (!features) {
            dir_.write(cdir + "/feedback.txt", "");
            dir_.write_json(cdir + "/result.json", res);
            return res;
        }
        FeatureFn& phi = *features;
        res["features"] = phi.names();
        try {
            irl_candidate(phi, it, s, cdir, res);
        } catch (const error& e) {
            // The module passed its probe but failed on a later batch (e.g. names changed): the
            // candidate is not usable; the run goes on.
            res["usable"] = false;
            res["runtime_error"] = e.what();
            log(std::string("  failed at run time: ") + e.what());
            if (!dir_.exists(cdir + "/feedback.txt")) dir_.write(cdir + "/feedback.txt", "");
        }
        // Timing lives beside the result, not in it: a resumed run's summary equals an uninterrupted one's.
        dir_.write_json(cdir + "/timing.json",
                        {{"wall_seconds", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()}});
        dir_.write_json(cdir + "/result.json", res);
        return res;
    }

    void irl_candidate(FeatureFn& phi, int it, int s, const std::string& cdir, json& res) {
        const int nf = phi.num_features();
        const std::uint64_t cseed = derive_seed(cfg_.seed, 1000ull * static_cast<std::uint64_t>(it) + static_cast<std::uint64_t>(s));
        auto train_env = make_env_(cfg_.train_envs, derive_seed(cseed, 1));
        auto eval_env = make_env_(cfg_.eval_envs, derive_seed(cseed, 2));
        PolicyOptimizer opt = make_optimizer_(derive_seed(cseed, 3));

        // Demonstration feature counts (Eq. 4) and per-step means (Box 2).
        Eigen::MatrixXd demo_sums(nf, static_cast<Eigen::Index>(demos_.trajectories.size()));
        std::vector<int> demo_len;
        Eigen::VectorXd demo_step_sum = Eigen::VectorXd::Zero(nf), demo_step_sq = Eigen::VectorXd::Zero(nf);
        double demo_steps = 0;
        Eigen::MatrixXf buf;
        for (std::size_t j = 0; j < demos_.trajectories.size(); ++j) {
            phi.compute(demos_.trajectories[j], buf);
            demo_sums.col(static_cast<Eigen::Index>(j)) = buf.cast<double>().rowwise().sum();
            demo_step_sum += buf.cast<double>().rowwise().sum();
            demo_step_sq += buf.cast<double>().array().square().matrix().rowwise().sum();
            demo_steps += static_cast<double>(buf.cols());
            demo_len.push_back(static_cast<int>(buf.cols()));
        }
        const Eigen::VectorXd demo_counts = feature_counts(demo_sums, demo_len, cfg_.irl.counts);
        const Eigen::VectorXd demo_stderr = feature_count_stderr(demo_sums, demo_len, cfg_.irl.counts);
        // A gap below match_tolerance x the features' typical per-step spread over the
        // demonstrations is matched. One floor for all features: Eq. 5 compares raw gaps across
        // features, so the floor is on that common scale (a nearly flat feature's tiny gap is not
        // blown up into a full-size step).
        const Eigen::VectorXd demo_means = demo_step_sum / std::max(demo_steps, 1.0);
        const Eigen::VectorXd demo_step_sd =
            (demo_step_sq / std::max(demo_steps, 1.0) - demo_means.cwiseProduct(demo_means)).cwiseMax(0.0).cwiseSqrt();
        const Eigen::VectorXd matched = Eigen::VectorXd::Constant(
            nf, cfg_.irl.match_tolerance * (nf > 0 ? demo_step_sd.mean() : 0.0) *
                    (cfg_.irl.counts == feature_count_mode::trajectory_sum ? demos_.mean_length() : 1.0));

        Eigen::VectorXd theta = uniform_weights(nf);
        Eigen::VectorXf theta_f = theta.cast<float>();
        // Last `feedback_steps` steps of training: per-step feature means and IRL reward.
        const int keep = cfg_.feedback_steps;
        Eigen::MatrixXd recent(nf, keep);
        Eigen::VectorXd recent_reward(keep);
        long recent_n = 0;
        episode_feature_accumulator train_acc(nf, cfg_.train_envs);
        pearson train_corr;  // learned vs ground-truth reward on the last IRL iteration's training states
        pearson learning_corr; // ... on every training state of every IRL iteration
        Eigen::MatrixXf phi_buf;
        const reward_fn learned = [&](const step_batch& b, Eigen::VectorXf& out) {
            phi.compute(b.next_obs, phi_buf);
            out.noalias() = phi_buf.transpose() * theta_f;  // R(s) = theta . phi(s)
            const auto slot = static_cast<Eigen::Index>(recent_n % keep);
            recent.col(slot) = phi_buf.cast<double>().rowwise().mean();
            recent_reward(slot) = static_cast<double>(out.mean());
            ++recent_n;
            if (cfg_.counts_from_training) train_acc.add(phi_buf, b.done);
            for (Eigen::Index i = 0; i < out.size(); ++i) {
                train_corr.add(out[i], b.reward[i]);
                learning_corr.add(out[i], b.reward[i]);
            }
        };
        const act_fn act = [&opt](const Eigen::MatrixXf& o, Eigen::MatrixXf& a) { opt.act(o, a); };

        json history = json::array();
        train_report last_report;
        for (int m = 0; m < cfg_.irl.iterations; ++m) {
            recent_n = 0;
            train_acc.reset(nf, cfg_.train_envs);
            train_corr = pearson{};
            last_report = opt.train(*train_env, learned, train_budget{cfg_.policy_epochs});
            Eigen::MatrixXd pol_sums;
            std::vector<int> pol_len;
            double pol_episode_length = 0, pol_success = std::numeric_limits<double>::quiet_NaN();
            if (cfg_.counts_from_training && train_acc.num_completed() > 0) {
                // The training rollouts' completed episodes stand in for the evaluation rollouts,
                // which are skipped: that is what this option saves.
                pol_sums = train_acc.sums(cfg_.eval_envs * 4);
                pol_len = train_acc.last_lengths(cfg_.eval_envs * 4);
                for (int l : pol_len) pol_episode_length += l;
                pol_episode_length /= static_cast<double>(pol_len.size());
                pol_success = last_report.final_success;
            } else {
                rollout_stats st = evaluate_policy(*eval_env, act, &phi, &theta);
                pol_sums = std::move(st.feature_sums);
                pol_len = std::move(st.lengths);
                pol_episode_length = st.episode_length;
                pol_success = st.success;
            }
            const Eigen::VectorXd pol_counts = feature_counts(pol_sums, pol_len, cfg_.irl.counts);
            const Eigen::VectorXd theta_before = theta;
            const Eigen::VectorXd pol_stderr = feature_count_stderr(pol_sums, pol_len, cfg_.irl.counts);
            const Eigen::VectorXd grad = irl_gradient(demo_counts, pol_counts);
            const Eigen::VectorXd applied =
                irl_update(theta, significant_gradient(grad, demo_stderr, pol_stderr, cfg_.irl.noise_z, matched), cfg_.irl);
            theta_f = theta.cast<float>();
            history.push_back({{"irl_step", m},
                               {"theta_before", to_json_vec(theta_before)},
                               {"gradient", to_json_vec(grad)},
                               {"demo_counts_stderr", to_json_vec(demo_stderr)},
                               {"policy_counts_stderr", to_json_vec(pol_stderr)},
                               {"applied", to_json_vec(applied)},
                               {"theta", to_json_vec(theta)},
                               {"demo_counts", to_json_vec(demo_counts)},
                               {"policy_counts", to_json_vec(pol_counts)},
                               {"policy_episode_length", pol_episode_length},
                               {"success", num_or_null(pol_success)},
                               {"train_final_success", num_or_null(last_report.final_success)},
                               {"train_final_episode_length", last_report.final_episode_length},
                               {"env_steps", last_report.env_steps},
                               {"diverged", last_report.diverged},
                               {"epoch_success", last_report.epoch_success},
                               {"epoch_reward", last_report.epoch_reward}});
            log("  IRL step " + std::to_string(m + 1) + "/" + std::to_string(cfg_.irl.iterations) + ": policy episode length " +
                feedback_number(pol_episode_length) + ", success " + feedback_number(pol_success) +
                ", |grad|_1 " + feedback_number(grad.lpNorm<1>()));
            dir_.write_json(cdir + "/irl.json", {{"names", phi.names()}, {"match_floor", to_json_vec(matched)}, {"history", history}});
            if (last_report.diverged) break;
        }

        // Final evaluation with the learned reward; Box 2 feedback for the reflection.
        rollout_stats fin = evaluate_policy(*eval_env, act, &phi, &theta);
        const double match = demo_match_distance(demo_obs_mean_, demo_obs_sd_, demos_.mean_length(), fin.obs_mean, fin.obs_sd,
                                                 fin.episode_length);
        feedback_data fb;
        fb.names = phi.names();
        fb.demo_means = demo_means;
        fb.demo_episode_length = demos_.mean_length();
        const long have = std::min<long>(recent_n, keep);
        fb.policy_means = have ? Eigen::VectorXd(recent.leftCols(have).rowwise().mean()) : fin.feature_step_mean;
        fb.policy_irl_reward = have ? recent_reward.head(have).mean() : fin.irl_reward;
        fb.policy_episode_length = last_report.final_episode_length > 0 ? last_report.final_episode_length : fin.episode_length;
        fb.weights = theta;
        fb.eval_steps = keep;
        if constexpr (requires { phi.non_finite_counts(); }) {
            const auto& c = phi.non_finite_counts();
            fb.nonfinite.assign(c.begin(), c.end());
        }
        const std::string feedback = format_feedback(reflector_prompts(), fb);
        dir_.write(cdir + "/feedback.txt", feedback);
        if constexpr (requires { opt.to_json(); }) dir_.write_json(cdir + "/policy.json", opt.to_json());
        if (render_) dir_.write(cdir + "/policy.png", render_(act));

        res["weights"] = to_json_vec(theta);
        res["demo_feature_means"] = to_json_vec(demo_means);
        res["policy_feature_means"] = to_json_vec(fb.policy_means);
        res["nonfinite"] = fb.nonfinite;
        res["eval"] = {{"success", num_or_null(fin.success)},
                       {"episode_length", fin.episode_length},
                       {"reward_correlation", num_or_null(fin.reward_correlation)},
                       {"reward_correlation_training", num_or_null(train_corr.value())},
                       {"reward_correlation_learning", num_or_null(learning_corr.value())},
                       {"irl_reward", fin.irl_reward},
                       {"gt_reward", fin.gt_reward},
                       {"demo_match", match},
                       {"episodes", static_cast<int>(fin.lengths.size())}};
        res["train_final_success"] = num_or_null(last_report.final_success);
        res["train_final_episode_length"] = last_report.final_episode_length;
        std::int64_t steps = 0;
        for (const auto& h : history) steps += h["env_steps"].get<std::int64_t>();
        res["env_steps"] = steps;
        log("  result: success " + feedback_number(fin.success) + ", demo_match " + feedback_number(match) +
            ", reward correlation " + feedback_number(fin.reward_correlation));
    }

    loop_config cfg_;
    env_factory make_env_;
    optimizer_factory make_optimizer_;
    feature_builder build_;
    Reflector reflector_;
    draft_context ctx_;
    demo_states demos_;
    run_dir dir_;
    policy_renderer render_;
    std::ostream* log_ = &std::cerr;
    Eigen::VectorXd demo_obs_mean_, demo_obs_sd_;
};

/// The name DESIGN.md uses.
template <class Env, class FeatureFn, class PolicyOptimizer, class Reflector>
using ElementalLoop = elemental_loop<Env, FeatureFn, PolicyOptimizer, Reflector>;

} // namespace elemental
