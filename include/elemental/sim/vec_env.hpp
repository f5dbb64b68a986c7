#pragma once
/// \file
/// `vec_env<World>`: N worlds of one task stepped across a thread team (EnvPool's shape: a
/// compile-time spec beside a runtime config, a seeded generator per world). Each thread builds
/// and alone touches its own contiguous slice of worlds. A `World` is one simulated instance;
/// its members are the `World` concept in sim/world.hpp, checked here at entry so that a missing
/// member is named in a sentence.
///
/// This header does not include Bullet: the physics lives in the World.
#include <elemental/sim/task_spec.hpp>
#include <elemental/sim/world.hpp>
#include <elemental/util/error.hpp>
#include <elemental/util/rng.hpp>
#include <elemental/util/thread_team.hpp>

#include <Eigen/Core>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <memory>
#include <string_view>
#include <vector>

namespace elemental {

/// Runtime settings of the vectorised environment itself (not of the task).
struct vec_env_options {
    int num_envs = 512;
    int threads = 1;
    std::uint64_t seed = 42;
};

template <class World>
class vec_env {
    static_assert(check_world<World>());

public:
    using world_type = World;
    using config = typename World::config;

    vec_env(const config& cfg, const vec_env_options& opt)
        : cfg_(cfg), spec_(World::make_spec(cfg)), n_(opt.num_envs),
          team_(std::min(opt.threads, std::max(1, opt.num_envs))), seed_(opt.seed) {
        if (n_ < 1) throw config_error("elemental.config.range", "num_envs = " + std::to_string(n_) + " must be >= 1");
        batch_.resize(spec_.obs_dim, n_);
        actions_.setZero(spec_.act_dim, n_);
        worlds_.resize(static_cast<std::size_t>(n_));
        progress_.assign(static_cast<std::size_t>(n_), 0);
        rngs_.reserve(static_cast<std::size_t>(n_));
        for (int i = 0; i < n_; ++i) rngs_.emplace_back(derive_seed(seed_, static_cast<std::uint64_t>(i)));
        // Each member builds its own worlds, so their memory is first touched by that thread.
        team_.run([this](int t) {
            const auto [b, e] = slice(t);
            for (int i = b; i < e; ++i) worlds_[static_cast<std::size_t>(i)] = std::make_unique<World>(cfg_, spec_);
        });
    }

    [[nodiscard]] const task_spec& spec() const noexcept { return spec_; }
    [[nodiscard]] int num_envs() const noexcept { return n_; }
    [[nodiscard]] int threads() const noexcept { return team_.size(); }
    [[nodiscard]] static std::string_view observation_source() { return World::observation_source(); }
    [[nodiscard]] const config& task_config() const noexcept { return cfg_; }
    /// World i, for rendering and inspection between steps (never during one).
    [[nodiscard]] const World& world(int i) const { return *worlds_[static_cast<std::size_t>(i)]; }
    [[nodiscard]] World& world(int i) { return *worlds_[static_cast<std::size_t>(i)]; }
    [[nodiscard]] const step_batch& last() const noexcept { return batch_; }
    /// Control steps since each world's episode began.
    [[nodiscard]] int progress(int i) const { return progress_[static_cast<std::size_t>(i)]; }

    /// Starts new episodes in every world; returns the obs_dim x N observations.
    const Eigen::MatrixXf& reset() {
        team_.run([this](int t) {
            const auto [b, e] = slice(t);
            for (int i = b; i < e; ++i) reset_world(i);
        });
        batch_.next_obs = batch_.obs;
        std::fill(batch_.done.begin(), batch_.done.end(), 0);
        std::fill(batch_.timeout.begin(), batch_.timeout.end(), 0);
        return batch_.obs;
    }

    /// Applies an act_dim x N action block (clamped to [-1, 1], as IsaacGym's clipActions).
    const step_batch& step(const Eigen::MatrixXf& actions) {
        if (actions.rows() != spec_.act_dim || actions.cols() != n_)
            throw config_error("elemental.env.action_shape",
                               "actions are " + std::to_string(actions.rows()) + "x" + std::to_string(actions.cols()) +
                                   ", expected " + std::to_string(spec_.act_dim) + "x" + std::to_string(n_));
        actions_ = actions.cwiseMax(-1.0f).cwiseMin(1.0f);
        team_.run([this](int t) {
            const auto [b, e] = slice(t);
            for (int i = b; i < e; ++i) step_world(i);
        });
        batch_.blowups = blowups_.load(std::memory_order_relaxed);
        return batch_;
    }

private:
    std::pair<int, int> slice(int t) const {
        const int T = team_.size();
        return {static_cast<int>(static_cast<long long>(n_) * t / T),
                static_cast<int>(static_cast<long long>(n_) * (t + 1) / T)};
    }

    void reset_world(int i) {
        auto& w = *worlds_[static_cast<std::size_t>(i)];
        w.reset(rngs_[static_cast<std::size_t>(i)]);
        w.observe(batch_.obs.col(i).data());
        progress_[static_cast<std::size_t>(i)] = 0;
    }

    void step_world(int i) {
        const auto si = static_cast<std::size_t>(i);
        auto& w = *worlds_[si];
        w.step(actions_.col(i).data());
        float* next = batch_.next_obs.col(i).data();
        w.observe(next);
        const int len = ++progress_[si];
        float r = 0, s = 0;
        bool terminated = w.evaluate(next, actions_.col(i).data(), r, s);
        bool finite = std::isfinite(r) && std::isfinite(s);
        for (int k = 0; k < spec_.obs_dim && finite; ++k) finite = std::isfinite(next[k]);
        if (!finite) {
            // A physics blow-up: count it, end the episode as a failure with a neutral reward
            // and a zeroed terminal observation so no NaN reaches a network or a feature count.
            blowups_.fetch_add(1, std::memory_order_relaxed);
            std::fill(next, next + spec_.obs_dim, 0.0f);
            r = 0;
            s = 0;
            terminated = true;
        }
        const bool timeout = !terminated && len >= spec_.max_episode_length - 1;
        batch_.reward[i] = r;
        batch_.success[i] = s;
        batch_.done[si] = terminated || timeout;
        batch_.timeout[si] = timeout;
        batch_.episode_length[si] = len;
        if (batch_.done[si]) reset_world(i);
        else batch_.obs.col(i) = batch_.next_obs.col(i);
    }

    config cfg_;
    task_spec spec_;
    int n_;
    thread_team team_;
    std::uint64_t seed_;
    std::vector<std::unique_ptr<World>> worlds_;
    std::vector<rng> rngs_;
    std::vector<int> progress_;
    step_batch batch_;
    Eigen::MatrixXf actions_;
    std::atomic<std::int64_t> blowups_{0};
};

} // namespace elemental
