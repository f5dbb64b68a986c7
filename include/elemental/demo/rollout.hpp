#pragma once
/// \file
/// Rolling out demonstrations: N worlds of a task, each run for exactly one episode under a
/// policy, recorded as a `demo_set`. The policy is any callable on a batch of observations
/// (`policy_fn`), so the shipped PPO expert, a hand-written controller or a random policy all
/// plug in; `policy_from` adapts an object with `act(obs, actions)` (mean actions) and
/// optionally `sample(obs, actions, rng&)` (sampled actions).
///
/// Seeding: world i's episode depends only on (seed, i) through `vec_env`'s per-world
/// generators, and a sampling policy draws from its own generator derived from the seed, so the
/// same seed gives the same demonstrations. An optional observer is called for each world still
/// in its first episode whenever that world holds state s_t (before the action), which is when a
/// renderer can take a snapshot. This header does not include Bullet.
#include <elemental/demo/dataset.hpp>
#include <elemental/sim/vec_env.hpp>
#include <elemental/util/rng.hpp>

#include <Eigen/Core>

#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <type_traits>
#include <vector>

namespace elemental {

/// A policy over a batch: fills `actions` (act_dim x N, already sized) from `obs` (obs_dim x N).
using policy_fn = std::function<void(const Eigen::MatrixXf& obs, Eigen::MatrixXf& actions)>;

/// How demonstrations are rolled out.
struct rollout_options {
    int num_demos = 5;       ///< trajectories (one world each)
    std::uint64_t seed = 1;  ///< the run's seed (worlds derive theirs from it)
    int threads = 1;         ///< stepping threads (results do not depend on it)
    std::string policy_name; ///< recorded in the header: where the actions came from
    std::string action_mode = "mean"; ///< recorded: "mean" or "sample"
    /// An option of ours (0: off, the paper's way): roll out this many episodes and keep the
    /// `num_demos` most successful by the task's metric (demo_set::most_successful), so that a
    /// partly trained expert's demonstrations are its successful episodes. The header records it.
    int best_of = 0;

    /// Episodes to roll out: `best_of` when set, else `num_demos`.
    [[nodiscard]] int episodes() const { return best_of > 0 ? best_of : num_demos; }
    /// `best_of` is 0 or at least `num_demos`.
    void check() const {
        if (num_demos < 1)
            throw config_error("elemental.config.range", "demos.num_demos = " + std::to_string(num_demos) + " must be >= 1");
        if (best_of != 0 && best_of < num_demos)
            throw config_error("elemental.config.range", "demos.best_of = " + std::to_string(best_of) +
                                                             " must be 0 (off) or at least num_demos = " + std::to_string(num_demos));
    }

    static rollout_options from_json(const json& j) {
        rollout_options o;
        config_reader r(j, "demos");
        o.num_demos = r.number("num_demos", o.num_demos, 1, 10000);
        o.best_of = r.number("best_of", o.best_of, 0, 100000);
        o.seed = r.number<std::uint64_t>("seed", o.seed, 0, std::numeric_limits<std::uint64_t>::max());
        o.threads = r.number("threads", o.threads, 1, 256);
        o.action_mode = r.string("actions", o.action_mode, {"mean", "sample"});
        r.finish();
        o.check();
        return o;
    }
};

/// Called with (env, world index, t) when world `i` holds s_t of its first episode.
template <class World>
using state_observer = std::function<void(const vec_env<World>&, int, int)>;

/// Rolls out one episode in each world of `env` under `policy` (so `env.num_envs()` episodes;
/// `o.num_demos` is not read here). Use this overload when the worlds must outlive the rollout,
/// e.g. to render snapshots taken by `on_state`.
template <class World>
demo_set rollout_demos(vec_env<World>& env, const policy_fn& policy, const rollout_options& o,
                       const std::type_identity_t<state_observer<World>>& on_state = {}) {
    const task_spec& spec = env.spec();
    const int N = env.num_envs(), D = spec.obs_dim, A = spec.act_dim;

    demo_set d;
    d.task = spec.name;
    d.obs_dim = D;
    d.act_dim = A;
    d.layout = spec.layout;
    d.success = spec.success;
    d.success_name = spec.success_name;
    d.policy = o.policy_name;
    d.action_mode = o.action_mode;
    d.seed = o.seed;

    struct record {
        std::vector<float> obs, next, act, rew, suc;
        bool active = true, timeout = false;
    };
    std::vector<record> rec(static_cast<std::size_t>(N));
    Eigen::MatrixXf obs = env.reset();
    Eigen::MatrixXf act(A, N);
    int active = N;
    // vec_env ends every episode by max_episode_length - 1; the bound only guards a broken World.
    for (int t = 0; active > 0 && t < spec.max_episode_length + 1; ++t) {
        if (on_state)
            for (int i = 0; i < N; ++i)
                if (rec[static_cast<std::size_t>(i)].active) on_state(env, i, t);
        act.setZero();
        policy(obs, act);
        if (act.rows() != A || act.cols() != N)
            throw config_error("elemental.demo.policy_shape", "the policy returned " + std::to_string(act.rows()) + "x" +
                                                                  std::to_string(act.cols()) + " actions, expected " +
                                                                  std::to_string(A) + "x" + std::to_string(N));
        const Eigen::MatrixXf applied = act.cwiseMax(-1.0f).cwiseMin(1.0f); // what vec_env applies
        const step_batch& b = env.step(applied);
        for (int i = 0; i < N; ++i) {
            auto& r = rec[static_cast<std::size_t>(i)];
            if (!r.active) continue;
            r.obs.insert(r.obs.end(), obs.col(i).data(), obs.col(i).data() + D);
            r.act.insert(r.act.end(), applied.col(i).data(), applied.col(i).data() + A);
            r.next.insert(r.next.end(), b.next_obs.col(i).data(), b.next_obs.col(i).data() + D);
            r.rew.push_back(b.reward[i]);
            r.suc.push_back(b.success[i]);
            if (b.done[static_cast<std::size_t>(i)]) {
                r.active = false;
                r.timeout = b.timeout[static_cast<std::size_t>(i)] != 0;
                --active;
            }
        }
        obs = b.obs;
    }
    for (auto& r : rec) {
        demo_trajectory t;
        const int L = static_cast<int>(r.rew.size());
        t.obs = Eigen::Map<const Eigen::MatrixXf>(r.obs.data(), D, L);
        t.next_obs = Eigen::Map<const Eigen::MatrixXf>(r.next.data(), D, L);
        t.actions = Eigen::Map<const Eigen::MatrixXf>(r.act.data(), A, L);
        t.rewards = Eigen::Map<const Eigen::VectorXf>(r.rew.data(), L);
        t.success = Eigen::Map<const Eigen::VectorXf>(r.suc.data(), L);
        t.timeout = r.timeout;
        d.trajectories.push_back(std::move(t));
    }
    return d;
}

/// Rolls out `o.num_demos` episodes of `World` (config `cfg`) under `policy` (with `o.best_of`,
/// that many, keeping the `o.num_demos` most successful; `on_state` sees every episode).
template <class World>
demo_set rollout_demos(const typename World::config& cfg, const policy_fn& policy, const rollout_options& o,
                       const std::type_identity_t<state_observer<World>>& on_state = {}) {
    o.check();
    vec_env<World> env(cfg, {.num_envs = o.episodes(), .threads = o.threads, .seed = o.seed});
    demo_set d = rollout_demos(env, policy, o, on_state);
    if (o.best_of > 0) d.keep_only(d.most_successful(o.num_demos));
    return d;
}

/// A policy that acts uniformly at random in [-1, 1] (the random visual demo's policy).
inline policy_fn random_policy(std::uint64_t seed) {
    auto g = std::make_shared<rng>(derive_seed(seed, 0x52414E444F4Dull)); // stream "RANDOM"
    return [g](const Eigen::MatrixXf&, Eigen::MatrixXf& a) {
        for (Eigen::Index j = 0; j < a.cols(); ++j)
            for (Eigen::Index i = 0; i < a.rows(); ++i) a(i, j) = uniform(*g, -1.0f, 1.0f);
    };
}

/// Adapts a policy object: mean actions through `p.act(obs, actions)`, or, for
/// `action_mode == "sample"`, `p.sample(obs, actions, rng&)` with a generator derived from `seed`.
template <class P>
policy_fn policy_from(P p, const std::string& action_mode, std::uint64_t seed) {
    auto shared = std::make_shared<P>(std::move(p));
    if (action_mode == "mean")
        return [shared](const Eigen::MatrixXf& obs, Eigen::MatrixXf& a) { shared->act(obs, a); };
    if (action_mode == "sample") {
        if constexpr (requires(P& q, const Eigen::MatrixXf& o, Eigen::MatrixXf& a, rng& g) { q.sample(o, a, g); }) {
            auto g = std::make_shared<rng>(derive_seed(seed, 0x53414D504C45ull)); // stream "SAMPLE"
            return [shared, g](const Eigen::MatrixXf& obs, Eigen::MatrixXf& a) { shared->sample(obs, a, *g); };
        } else {
            throw config_error("elemental.config.choice", "demos.actions = \"sample\" but this policy has no sample()");
        }
    }
    throw config_error("elemental.config.choice", "demos.actions = \"" + action_mode + "\" is not one of: mean, sample");
}

} // namespace elemental
