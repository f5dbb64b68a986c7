#pragma once
// A toy problem with real (tiny) parts, shared by the loop and report tests: a 1-D point world, an
// optimiser that searches constant actions on the reward it is given, a scripted reflector and a
// builder that turns reply text into hand-written features.
#include <elemental/loop/elemental_loop.hpp>
#include <elemental/loop/reflector.hpp>

#include <filesystem>
#include <unistd.h>

namespace elemental::toy {

/// N points on a line; action moves x by 0.1 a; 20-step episodes; ground truth prefers x = 1;
/// success per step: x > 0.5.
class point_env {
public:
    explicit point_env(int n) : n_(n) {
        spec_.name = "point";
        spec_.description = "to reach x = 1";
        spec_.obs_dim = 1;
        spec_.act_dim = 1;
        spec_.max_episode_length = 21;
        spec_.success = success_kind::mean_per_step;
        spec_.success_name = "share of steps past 0.5";
        spec_.layout = {{"x", 0, 1, "position"}};
        b_.resize(1, n);
        x_.setZero(1, n);
    }
    const task_spec& spec() const { return spec_; }
    int num_envs() const { return n_; }
    std::string_view observation_source() const { return "obs_buf[0] = x;"; }
    const Eigen::MatrixXf& reset() {
        x_.setZero();
        t_ = 0;
        b_.obs = x_;
        return b_.obs;
    }
    const step_batch& step(const Eigen::MatrixXf& a) {
        x_ += 0.1f * a.cwiseMax(-1.0f).cwiseMin(1.0f);
        b_.next_obs = x_;
        ++t_;
        const bool end = t_ >= 20;
        for (int i = 0; i < n_; ++i) {
            b_.reward[i] = -std::abs(x_(0, i) - 1.0f);
            b_.success[i] = x_(0, i) > 0.5f ? 1.0f : 0.0f;
            b_.done[static_cast<std::size_t>(i)] = end;
            b_.timeout[static_cast<std::size_t>(i)] = end;
            b_.episode_length[static_cast<std::size_t>(i)] = t_;
        }
        if (end) {
            x_.setZero();
            t_ = 0;
        }
        b_.obs = x_;
        return b_;
    }

private:
    int n_, t_ = 0;
    task_spec spec_;
    step_batch b_;
    Eigen::MatrixXf x_;
};

/// Picks the constant action in {-1, -0.5, 0, 0.5, 1} with the highest given return.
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
                const auto& b = env.step(a);
                r(b, rew);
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
    float action() const { return action_; }

private:
    float action_ = 0;
};

/// Features named by the reply: "near_plus" = closeness to +1, "near_minus" = closeness to -1.
class two_features {
public:
    int num_features() const { return 2; }
    const std::vector<std::string>& names() const { return names_; }
    void compute(const Eigen::MatrixXf& obs, Eigen::MatrixXf& out) {
        out.resize(2, obs.cols());
        for (Eigen::Index i = 0; i < obs.cols(); ++i) {
            out(0, i) = 1.0f / (1.0f + 4.0f * (obs(0, i) - 1.0f) * (obs(0, i) - 1.0f));
            out(1, i) = 1.0f / (1.0f + 4.0f * (obs(0, i) + 1.0f) * (obs(0, i) + 1.0f));
        }
    }

private:
    std::vector<std::string> names_{"near_plus", "near_minus"};
};

struct scripted_reflector {
    std::vector<std::string> drafts{"bad", "good", "good"};
    int draft_calls = 0, reflect_calls = 0, repair_calls = 0;
    std::string last_repair_text;
    prompt_set prompts_ = prompt_set::load();
    const prompt_set& prompts() const { return prompts_; }
    std::vector<std::string> draft(const draft_context&, int n) {
        ++draft_calls;
        return {drafts.begin(), drafts.begin() + n};
    }
    std::vector<std::string> reflect(const draft_context&, const reflection_context& f, int n) {
        if (f.repair) {
            ++repair_calls;
            last_repair_text = f.feedback_text;
            return {"good"};
        }
        ++reflect_calls;
        return std::vector<std::string>(static_cast<std::size_t>(n), "good");
    }
};

inline demo_states point_demo() {
    demo_states d;
    for (int k = 0; k < 3; ++k) {
        Eigen::MatrixXf t(1, 20);
        for (int s = 0; s < 20; ++s) t(0, s) = std::min(1.0f, 0.1f * (s + 1));
        d.trajectories.push_back(t);
    }
    return d;
}

using toy_loop = elemental_loop<point_env, two_features, constant_action_search, scripted_reflector>;

inline toy_loop make_loop(const std::filesystem::path& dir, loop_config cfg) {
    static task_spec spec = point_env(1).spec();
    draft_context ctx;
    ctx.spec = &spec;
    auto builder = [](const std::string& reply) {
        feature_build<two_features> b;
        b.source = reply;
        if (reply == "good") b.features.emplace();
        else {
            b.tag = "elemental.compile.error";
            b.diagnostic = "feature.cpp:1: error: 'bad' was not declared";
        }
        return b;
    };
    toy_loop::parts parts{.reflector = scripted_reflector{},
                          .build = builder,
                          .make_env = [](int n, std::uint64_t) { return std::make_unique<point_env>(n); },
                          .make_optimizer = [](std::uint64_t) { return constant_action_search{}; }};
    loop_callbacks quiet;
    quiet.log = [](const std::string&) {};
    return toy_loop(cfg, std::move(parts), task_inputs{ctx, point_demo()}, run_dir(dir), quiet);
}

inline std::filesystem::path temp_dir(const char* name) {
    auto p = std::filesystem::temp_directory_path() / ("elemental_test_" + std::to_string(::getpid()) + "_" + name);
    std::filesystem::remove_all(p);
    return p;
}


} // namespace elemental::toy
