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
#include <elemental/eval/reward_probe.hpp>
#include <elemental/eval/rollout.hpp>
#include <elemental/irl/algorithm1.hpp>
#include <elemental/irl/maxent.hpp>
#include <elemental/loop/feedback.hpp>
#include <elemental/loop/human_note.hpp>
#include <elemental/loop/protocol.hpp>
#include <elemental/loop/results.hpp>
#include <elemental/util/config.hpp>
#include <elemental/util/config_fields.hpp>
#include <elemental/util/rng.hpp>
#include <elemental/util/run_dir.hpp>

#include <Eigen/Core>

#include <atomic>
#include <chrono>
#include <exception>
#include <functional>
#include <map>
#include <mutex>
#include <thread>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

namespace elemental {

/// Settings of the loop (paper, hyperparameter table: 3 iterations, 3 samples, m 5, alpha 1).
/// Its keys, ranges and command-line options are one table (`fields()`), which reads and writes
/// the `loop` section and gives `elemental run` its options.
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
    int candidate_threads = 1;            ///< candidates of an iteration trained side by side (results unchanged)
    int feedback_steps = 100;             ///< Box 2: means over the policy's last steps of training
    bool reflection = true;               ///< false: the no-self-reflection ablation (see reflector.hpp)
    std::uint64_t seed = 42;

    static const config_fields<loop_config>& fields() {
        using C = loop_config;
        static const config_fields<C> f{
            number_field<C>("iterations", &C::iterations, 1, 100, "Reflection iterations (default 3)", "iterations"),
            number_field<C>("samples", &C::samples, 1, 64, "Feature-function samples per iteration (default 3)", "samples"),
            number_field<C>("max_repairs", &C::max_repairs, 0, 10, "Re-prompts with the diagnostic per sample (default 3)"),
            string_field<C>("selection", &C::selection, {"demo_match", "gt_success"}, "demo_match (default) or gt_success",
                            "selection"),
            number_field_at<C, int>("irl_iterations", [](C& c) -> int& { return c.irl.iterations; }, 1, 1000,
                                    "IRL iterations m per candidate (default 5)", "irl-iterations"),
            number_field_at<C, double>("alpha", [](C& c) -> double& { return c.irl.alpha; }, 1e-6, 1e3, "IRL step size alpha"),
            bool_field_at<C>("normalize_gradient", [](C& c) -> bool& { return c.irl.normalize_gradient; },
                             "Ablation: no L1 normalisation of the IRL gradient (Eq. 5)", "no-grad-norm", true),
            bool_field_at<C>("normalize_weights", [](C& c) -> bool& { return c.irl.normalize_weights; },
                             "Ablation: no L1 normalisation of the weights (Eq. 6)", "no-weight-norm", true),
            feature_counts_field(),
            bool_field_at<C>("irl_noise_floor", [](C& c) -> bool& { return c.irl.noise_floor; },
                             "Addition of ours: zero IRL gradient components within sampling noise before Eq. 5",
                             "irl-noise-floor"),
            number_field_at<C, double>("gradient_noise_z", [](C& c) -> double& { return c.irl.noise_z; }, 0.0, 100.0,
                                       "Noise floor (with irl_noise_floor): zero gradient components within z standard errors"),
            number_field_at<C, double>("gradient_match_tolerance", [](C& c) -> double& { return c.irl.match_tolerance; }, 0.0,
                                       100.0, "Noise floor (with irl_noise_floor): zero gaps below this share of the demonstrations' spread"),
            number_field<C>("policy_epochs", &C::policy_epochs, 1, 100000, "PPO epochs k per IRL iteration (default: the task's)",
                            "policy-epochs"),
            bool_field<C>("counts_from_training", &C::counts_from_training,
                          "Policy feature counts from the training rollouts instead of evaluation rollouts", "counts-from-training"),
            number_field<C>("train_envs", &C::train_envs, 1, 65536, "Training worlds per candidate"),
            number_field<C>("eval_envs", &C::eval_envs, 1, 65536, "Evaluation worlds per candidate"),
            number_field<C>("threads", &C::threads, 1, 256, "Environment threads", "threads"),
            number_field<C>("candidate_threads", &C::candidate_threads, 1, 64,
                            "Candidates of an iteration trained side by side (each with its own environment threads); "
                            "the results are those of one at a time",
                            "candidate-threads"),
            number_field<C>("feedback_steps", &C::feedback_steps, 1, 100000, "Box 2: steps of training the policy means cover"),
            bool_field<C>("reflection", &C::reflection, "Ablation: draft afresh instead of self-reflecting", "no-reflection", true),
            number_field<C, std::uint64_t>("seed", &C::seed, 0, ~0ull, "Seed of the run"),
        };
        return f;
    }
    static loop_config from_json(const json& j) { return fields().read(j, "loop"); }
    [[nodiscard]] json to_json() const { return fields().write(*this); }

private:
    static config_field<loop_config> feature_counts_field() {
        config_field<loop_config> f;
        f.key = "feature_counts";
        f.help = "trajectory_sum (Eq. 4 as written) or step_mean";
        f.read = [](config_reader& r, loop_config& c) {
            const auto s = r.string("feature_counts", c.irl.counts == feature_count_mode::step_mean ? "step_mean" : "trajectory_sum",
                                    {"trajectory_sum", "step_mean"});
            c.irl.counts = s == "step_mean" ? feature_count_mode::step_mean : feature_count_mode::trajectory_sum;
        };
        f.write = [](const loop_config& c, json& j) {
            j["feature_counts"] = c.irl.counts == feature_count_mode::step_mean ? "step_mean" : "trajectory_sum";
        };
        f.from_text = [](const std::string& t) { return json(t); };
        return f;
    }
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


/// What the loop learns from: the context the model drafts from and the demonstrations.
struct task_inputs {
    draft_context context;
    demo_states demos;
};

/// Optional hooks of a loop (each may be left empty), in the spirit of ensmallen's callbacks.
struct loop_callbacks {
    /// Draws a policy's behaviour (PNG bytes) for policy.png.
    std::function<std::string(const act_fn&)> render_policy;
    /// Lines of progress; empty: std::cerr. Silence with a function that drops them.
    log_fn log;
    /// Called after each candidate, finished or loaded from the run directory.
    std::function<void(const candidate_result&)> on_candidate;
    /// A person's note before each reflection not recorded yet (loop/human_note.hpp); empty: none.
    note_provider human_note;
};

template <class Env, class FeatureFn, class PolicyOptimizer, class Reflector>
class elemental_loop {
    static_assert(check_environment<Env>());
    static_assert(check_feature_fn<FeatureFn>());
    static_assert(check_policy_optimizer<PolicyOptimizer, Env>());
    static_assert(check_reflector<Reflector>());

public:
    /// Makes an environment with `num_envs` worlds seeded with `seed` (two per candidate).
    using env_factory = std::function<std::unique_ptr<Env>(int num_envs, std::uint64_t seed)>;
    /// Makes a fresh policy optimiser (one per candidate) seeded with `seed`.
    using optimizer_factory = std::function<PolicyOptimizer(std::uint64_t seed)>;
    /// Builds a reply into features (never throws for faults of the model's code).
    using feature_builder = std::function<feature_build<FeatureFn>(const std::string& reply)>;

    /// The loop's policy objects, ready-built and owned by the loop: the Reflector itself, and
    /// the sources of the per-candidate objects (features from replies, fresh environments and
    /// optimisers with the candidate's seeds).
    struct parts {
        Reflector reflector;
        feature_builder build;
        env_factory make_env;
        optimizer_factory make_optimizer;
    };

    elemental_loop(loop_config cfg, parts p, task_inputs inputs, run_dir dir, loop_callbacks hooks = {})
        : cfg_(std::move(cfg)), parts_(std::move(p)), in_(std::move(inputs)), dir_(std::move(dir)), hooks_(std::move(hooks)),
          selection_{cfg_.selection} {
        if (in_.demos.trajectories.empty())
            throw config_error("elemental.loop.no_demos", "the loop needs at least one demonstration trajectory");
        if (!parts_.build || !parts_.make_env || !parts_.make_optimizer)
            throw config_error("elemental.loop.parts", "the loop needs a feature builder, an environment factory and an optimiser factory");
        observation_stats(in_.demos.all(), demo_obs_mean_, demo_obs_sd_);
    }

    [[nodiscard]] Reflector& reflector() { return parts_.reflector; }
    [[nodiscard]] const loop_config& config() const { return cfg_; }
    [[nodiscard]] const task_inputs& inputs() const { return in_; }
    [[nodiscard]] const run_dir& dir() const { return dir_; }
    [[nodiscard]] loop_callbacks& callbacks() { return hooks_; }

    /// Runs (or resumes) the whole protocol. The loop writes its iterations, candidates and the
    /// best candidate's policy files; the run's summary is written by its method (run/).
    protocol_result run() {
        // Jobs of one run that run side by side (unit_scope) would delete each other's temporaries.
        if (!unit_scope::current().active()) dir_.remove_stale_temporaries();
        // Each iteration's best by the configured selection; the next iteration reflects on it.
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
            [this](const candidate_result& a, const candidate_result& b) { return selection_.better(a, b); }, hooks_.human_note,
            [this](int it, const std::vector<std::string>& rs) { prepare(it, rs); });
        if (r.best)
            for (const char* f : {"policy.json", "policy.png"})
                if (dir_.exists(r.best->dir + "/" + f)) dir_.write(f, dir_.read(r.best->dir + "/" + f));
        return r;
    }

private:
    void log(const std::string& line) {
        if (std::vector<std::string>* held = held_lines()) held->push_back(line);
        else if (hooks_.log) hooks_.log(line);
        else std::cerr << line << std::endl;
    }
    /// Where this thread's lines go instead, while it trains a candidate side by side with
    /// others: they are printed in sample order once the candidate is collected.
    static std::vector<std::string>*& held_lines() {
        static thread_local std::vector<std::string>* held = nullptr;
        return held;
    }
    log_fn logger() {
        return [this](const std::string& line) { log(line); };
    }

    /// The n replies of iteration `it`, from the run directory when recorded, else from the Reflector.
    std::vector<std::string> replies(int it, const std::string& best_reply, const std::string& best_feedback) {
        return replies_for(dir_, parts_.reflector, in_.context, it, cfg_.samples, best_reply, best_feedback, logger(),
                           "[" + unit_name(it) + "] drafting " + std::to_string(cfg_.samples) + " feature functions",
                           "[" + unit_name(it) + "] reflecting on the best candidate");
    }

    /// A candidate computed ahead by `prepare`, waiting for `candidate` to collect it.
    struct prepared_candidate {
        std::optional<FeatureFn> phi;
        candidate_result res;
        std::vector<std::string> lines; ///< its lines of progress while it trained
        std::chrono::steady_clock::time_point t0, t1;
        std::exception_ptr failure;     ///< anything but a fault of the model's code, rethrown when collected
    };

    /// One candidate: build, IRL, evaluate, feedback. Skipped (loaded) when already completed;
    /// collected when `prepare` computed it.
    candidate_result candidate(int it, int s, const std::string& reply) {
        const std::string cdir = unit_name(it, s);
        if (dir_.exists(cdir + "/result.json")) {
            log("[" + cdir + "] done before, loaded");
            return candidate_result::from_json(dir_.read_json(cdir + "/result.json"));
        }
        if (auto p = prepared_.find(s); prepared_it_ == it && p != prepared_.end()) {
            prepared_candidate c = std::move(p->second);
            prepared_.erase(p);
            for (const auto& line : c.lines) log(line);
            if (c.failure) std::rethrow_exception(c.failure);
            if (c.phi) finish_candidate(cdir, c.res, c.t0, c.t1);
            return c.res;
        }
        const auto t0 = std::chrono::steady_clock::now();
        candidate_result res;
        std::optional<FeatureFn> phi = build_candidate(it, s, reply, res);
        if (!phi) return res;
        train_candidate(*phi, it, s, cdir, res);
        finish_candidate(cdir, res, t0, std::chrono::steady_clock::now());
        return res;
    }

    /// Builds the reply into features with repairs; not usable: records the result and gives nothing.
    std::optional<FeatureFn> build_candidate(int it, int s, const std::string& reply, candidate_result& res) {
        const std::string cdir = unit_name(it, s);
        log("[" + cdir + "] building features");
        auto b = build_with_repairs<FeatureFn>(dir_, parts_.reflector, in_.context, parts_.build, cfg_.max_repairs, cdir, reply,
                                               logger());
        dir_.write(cdir + "/reply.txt", b.final_reply);
        res.iteration = it;
        res.sample = s;
        res.dir = cdir;
        res.attempts = b.attempts;
        res.usable = b.built.has_value();
        res.usable_first_try = b.built.has_value() && b.attempts.size() == 1;
        if (!b.built) {
            dir_.write(cdir + "/feedback.txt", "");
            dir_.write_json(cdir + "/result.json", res.to_json());
            return std::nullopt;
        }
        res.features = b.built->names();
        return std::move(b.built);
    }

    /// IRL, evaluation and feedback of a built candidate.
    void train_candidate(FeatureFn& phi, int it, int s, const std::string& cdir, candidate_result& res) {
        try {
            irl_candidate(phi, it, s, cdir, res);
        } catch (const error& e) {
            // The module passed its probe but failed on a later batch (e.g. names changed): the
            // candidate is not usable; the run goes on.
            res.usable = false;
            res.runtime_error = e.what();
            log(std::string("  failed at run time: ") + e.what());
            dir_.write(cdir + "/feedback.txt", runtime_failure_feedback(e.what()));
        }
    }

    void finish_candidate(const std::string& cdir, const candidate_result& res, std::chrono::steady_clock::time_point t0,
                          std::chrono::steady_clock::time_point t1) {
        // Timing lives beside the result, not in it: a resumed run's summary equals an uninterrupted one's.
        dir_.write_json(cdir + "/timing.json", {{"wall_seconds", std::chrono::duration<double>(t1 - t0).count()}});
        dir_.write_json(cdir + "/result.json", res.to_json());
    }

    /// With candidate_threads > 1: builds the iteration's candidates in sample order (the model is
    /// asked for repairs one at a time, as without), then trains the built ones side by side.
    /// Each has its own seeds, environments, optimiser and feature worker, so its result is the
    /// one it would have alone; `candidate` collects them in sample order.
    void prepare(int it, const std::vector<std::string>& rs) {
        prepared_.clear();
        prepared_it_ = it;
        if (cfg_.candidate_threads <= 1) return;
        std::vector<int> to_train;
        for (int s = 0; s < static_cast<int>(rs.size()); ++s) {
            if (dir_.exists(unit_name(it, s) + "/result.json")) continue;
            prepared_candidate& c = prepared_[s];
            c.t0 = std::chrono::steady_clock::now();
            try {
                c.phi = build_candidate(it, s, rs[static_cast<std::size_t>(s)], c.res);
            } catch (...) {
                // E.g. the cost cap reached in a repair: the candidates before it are still trained,
                // and collecting this one throws, as one at a time would.
                c.failure = std::current_exception();
                break;
            }
            if (c.phi) to_train.push_back(s);
        }
        std::atomic<std::size_t> next{0};
        const auto work = [&] {
            for (std::size_t i; (i = next.fetch_add(1)) < to_train.size();) {
                prepared_candidate& c = prepared_.at(to_train[i]);
                held_lines() = &c.lines;
                try {
                    train_candidate(*c.phi, it, to_train[i], unit_name(it, to_train[i]), c.res);
                } catch (...) {
                    c.failure = std::current_exception();
                }
                c.t1 = std::chrono::steady_clock::now();
                held_lines() = nullptr;
            }
        };
        std::vector<std::thread> team;
        const auto n = std::min<std::size_t>(static_cast<std::size_t>(cfg_.candidate_threads), to_train.size());
        for (std::size_t t = 1; t < n; ++t) team.emplace_back(work);
        work();
        for (auto& t : team) t.join();
    }

    void irl_candidate(FeatureFn& phi, int it, int s, const std::string& cdir, candidate_result& res) {
        const int nf = phi.num_features();
        const std::uint64_t cseed = derive_seed(cfg_.seed, 1000ull * static_cast<std::uint64_t>(it) + static_cast<std::uint64_t>(s));
        auto train_env = parts_.make_env(cfg_.train_envs, derive_seed(cseed, 1));
        auto eval_env = parts_.make_env(cfg_.eval_envs, derive_seed(cseed, 2));
        PolicyOptimizer opt = parts_.make_optimizer(derive_seed(cseed, 3));
        const auto& demos = in_.demos.trajectories;

        // Demonstration feature counts (Eq. 4) and per-step means and spread (Box 2, match floor).
        Eigen::MatrixXd demo_sums(nf, static_cast<Eigen::Index>(demos.size()));
        std::vector<int> demo_len;
        Eigen::VectorXd demo_step_sum = Eigen::VectorXd::Zero(nf), demo_step_sq = Eigen::VectorXd::Zero(nf);
        double demo_steps = 0;
        Eigen::MatrixXf buf;
        for (std::size_t j = 0; j < demos.size(); ++j) {
            phi.compute(demos[j], buf);
            demo_sums.col(static_cast<Eigen::Index>(j)) = buf.cast<double>().rowwise().sum();
            demo_step_sum += buf.cast<double>().rowwise().sum();
            demo_step_sq += buf.cast<double>().array().square().matrix().rowwise().sum();
            demo_steps += static_cast<double>(buf.cols());
            demo_len.push_back(static_cast<int>(buf.cols()));
        }
        const Eigen::VectorXd demo_means = demo_step_sum / std::max(demo_steps, 1.0);
        const Eigen::VectorXd demo_step_sd =
            (demo_step_sq / std::max(demo_steps, 1.0) - demo_means.cwiseProduct(demo_means)).cwiseMax(0.0).cwiseSqrt();
        maxent_irl irl(cfg_.irl, demo_sums, demo_len, demo_step_sd);  // Algorithm 1

        Eigen::VectorXf theta_f = irl.theta().cast<float>();
        reward_probe probe(nf, cfg_.feedback_steps, cfg_.train_envs, cfg_.counts_from_training);
        Eigen::MatrixXf phi_buf;
        const reward_fn learned = [&](const step_batch& b, Eigen::VectorXf& out) {
            phi.compute(b.next_obs, phi_buf);
            out.noalias() = phi_buf.transpose() * theta_f;  // R(s) = theta . phi(s)
            probe.observe(phi_buf, out, b);
        };
        const act_fn act = [&opt](const Eigen::MatrixXf& o, Eigen::MatrixXf& a) { opt.act(o, a); };

        json history = json::array();
        train_report last_report;
        std::int64_t steps = 0;
        for (int m = 0; m < cfg_.irl.iterations; ++m) {
            probe.begin_step();
            // One training run per candidate: the worlds' episodes continue across IRL steps.
            last_report = opt.train(*train_env, learned, train_budget{cfg_.policy_epochs, m > 0});
            steps += last_report.env_steps;
            Eigen::MatrixXd pol_sums;
            std::vector<int> pol_len;
            double pol_episode_length = 0, pol_success = std::numeric_limits<double>::quiet_NaN();
            if (cfg_.counts_from_training && probe.episodes().num_completed() > 0) {
                // The training rollouts' completed episodes stand in for the evaluation rollouts,
                // which are skipped: that is what this option saves.
                pol_sums = probe.episodes().sums(cfg_.eval_envs * 4);
                pol_len = probe.episodes().last_lengths(cfg_.eval_envs * 4);
                for (int l : pol_len) pol_episode_length += l;
                pol_episode_length /= static_cast<double>(pol_len.size());
                pol_success = last_report.final_success;
            } else {
                const Eigen::VectorXd theta = irl.theta();
                rollout_stats st = evaluate_policy(*eval_env, act, &phi, &theta);
                pol_sums = std::move(st.feature_sums);
                pol_len = std::move(st.lengths);
                pol_episode_length = st.episode_length;
                pol_success = st.success;
            }
            const irl_step_record& r = irl.step(pol_sums, pol_len);
            theta_f = irl.theta().cast<float>();
            history.push_back({{"irl_step", r.irl_step},
                               {"theta_before", to_json_vec(r.theta_before)},
                               {"gradient", to_json_vec(r.gradient)},
                               {"demo_counts_stderr", to_json_vec(r.demo_counts_stderr)},
                               {"policy_counts_stderr", to_json_vec(r.policy_counts_stderr)},
                               {"applied", to_json_vec(r.applied)},
                               {"theta", to_json_vec(r.theta)},
                               {"demo_counts", to_json_vec(r.demo_counts)},
                               {"policy_counts", to_json_vec(r.policy_counts)},
                               {"policy_episode_length", pol_episode_length},
                               {"success", num_or_null(pol_success)},
                               {"train_final_success", num_or_null(last_report.final_success)},
                               {"train_final_episode_length", last_report.final_episode_length},
                               {"env_steps", last_report.env_steps},
                               {"diverged", last_report.diverged},
                               {"epoch_success", last_report.epoch_success},
                               {"epoch_reward", last_report.epoch_reward}});
            log("  IRL step " + std::to_string(m) + " of " + std::to_string(cfg_.irl.iterations) + ": policy episode length " +
                feedback_number(pol_episode_length) + ", success " + feedback_number(pol_success) + ", |grad|_1 " +
                feedback_number(r.gradient.lpNorm<1>()));
            dir_.write_json(cdir + "/irl.json",
                            {{"names", phi.names()}, {"match_floor", to_json_vec(irl.match_floor())}, {"history", history}});
            if (last_report.diverged) break;
        }

        // Final evaluation with the learned reward; Box 2 feedback for the reflection.
        const Eigen::VectorXd theta = irl.theta();
        rollout_stats fin = evaluate_policy(*eval_env, act, &phi, &theta);
        const double match = demo_match_distance(demo_obs_mean_, demo_obs_sd_, in_.demos.mean_length(), fin.obs_mean, fin.obs_sd,
                                                 fin.episode_length);
        feedback_data fb;
        fb.names = phi.names();
        fb.demo_means = demo_means;
        fb.demo_episode_length = in_.demos.mean_length();
        const bool have = probe.window_steps() > 0;
        fb.policy_means = have ? probe.window_feature_means() : fin.feature_step_mean;
        fb.policy_irl_reward = have ? probe.window_reward() : fin.irl_reward;
        fb.policy_episode_length = last_report.final_episode_length > 0 ? last_report.final_episode_length : fin.episode_length;
        fb.weights = theta;
        fb.eval_steps = cfg_.feedback_steps;
        if constexpr (requires { phi.non_finite_counts(); }) {
            const auto& c = phi.non_finite_counts();
            fb.nonfinite.assign(c.begin(), c.end());
        }
        dir_.write(cdir + "/feedback.txt", format_feedback(parts_.reflector.prompts(), fb));
        if constexpr (requires { opt.to_json(); }) dir_.write_json(cdir + "/policy.json", opt.to_json());
        if (hooks_.render_policy) {
            // One picture at a time: candidates trained side by side share the renderer.
            const std::lock_guard<std::mutex> lock(*render_mu_);
            dir_.write(cdir + "/policy.png", hooks_.render_policy(act));
        }

        res.weights = theta;
        res.demo_feature_means = demo_means;
        res.policy_feature_means = fb.policy_means;
        res.nonfinite = fb.nonfinite;
        eval_result e;
        e.success = fin.success;
        e.episode_length = fin.episode_length;
        e.reward_correlation = fin.reward_correlation;
        e.reward_correlation_training = probe.step_correlation();
        e.reward_correlation_learning = probe.all_correlation();
        e.irl_reward = fin.irl_reward;
        e.gt_reward = fin.gt_reward;
        e.demo_match = match;
        e.episodes = static_cast<int>(fin.lengths.size());
        res.eval = e;
        res.train_final_success = last_report.final_success;
        res.train_final_episode_length = last_report.final_episode_length;
        res.env_steps = steps;
        log("  result: success " + feedback_number(fin.success) + ", demo_match " + feedback_number(match) +
            ", reward correlation " + feedback_number(fin.reward_correlation));
    }

    loop_config cfg_;
    parts parts_;
    task_inputs in_;
    run_dir dir_;
    loop_callbacks hooks_;
    selection_rule selection_;
    Eigen::VectorXd demo_obs_mean_, demo_obs_sd_;
    std::map<int, prepared_candidate> prepared_; ///< by sample, of iteration prepared_it_
    int prepared_it_ = -1;
    std::shared_ptr<std::mutex> render_mu_ = std::make_shared<std::mutex>();
};

/// The name DESIGN.md uses.
template <class Env, class FeatureFn, class PolicyOptimizer, class Reflector>
using ElementalLoop = elemental_loop<Env, FeatureFn, PolicyOptimizer, Reflector>;

} // namespace elemental
