#pragma once
/// The tests' check that two configurations of one task step the same to the bit (the lean
/// physics paths against Bullet's own: tests/{ant,anymal,humanoid,allegro_hand,shadow_hand,franka_cabinet,ballbalance}_test.cpp).
#include <elemental/sim/vec_env.hpp>
#include <elemental/util/rng.hpp>

#include <doctest/doctest.h>

#include <cstdint>

namespace elemental::testing {

/// What `same_steps` saw.
struct step_comparison {
    int differing = 0; ///< steps at which an observation, next observation, reward or done flag differed
    int dones = 0;     ///< episodes that ended in the first configuration's rollout (resets were compared too)
};

/// Steps `worlds` worlds of task W under configuration `a` and under `b` for `steps` control steps
/// with the same seed and the same actions, each entry drawn by `action(g)` from one rng.
template <class W, class Action>
step_comparison same_steps(const typename W::config& a, const typename W::config& b, int worlds, std::uint64_t seed,
                           int steps, Action action) {
    vec_env<W> ea(a, {.num_envs = worlds, .threads = 1, .seed = seed});
    vec_env<W> eb(b, {.num_envs = worlds, .threads = 1, .seed = seed});
    ea.reset();
    eb.reset();
    rng g(seed + 1);
    Eigen::MatrixXf act(ea.spec().act_dim, worlds);
    step_comparison r;
    for (int t = 0; t < steps; ++t) {
        for (int i = 0; i < act.size(); ++i) act.data()[i] = action(g);
        const auto& sa = ea.step(act);
        const auto& sb = eb.step(act);
        const bool same = sa.obs == sb.obs && sa.next_obs == sb.next_obs && sa.reward == sb.reward && sa.done == sb.done;
        r.differing += same ? 0 : 1;
        for (int i = 0; i < worlds; ++i) r.dones += sa.done[static_cast<std::size_t>(i)] ? 1 : 0;
    }
    return r;
}

/// Task W's default configuration (the sparse solver iterations) against `task.sparse_solve` false
/// (Bullet's iterations), by `same_steps`: every step the same, episodes ended along the way, the
/// default on and the key read.
template <class W, class Action>
void check_sparse_solve(int worlds, std::uint64_t seed, int steps, Action action) {
    typename W::config sparse, bullet;
    bullet.physics.sparse_solve = false;
    const auto r = same_steps<W>(sparse, bullet, worlds, seed, steps, action);
    CHECK(r.differing == 0);
    CHECK(r.dones > 0);
    CHECK(sparse.physics.sparse_solve);
    CHECK_FALSE(W::config::from_json({{"sparse_solve", false}}).physics.sparse_solve);
}

} // namespace elemental::testing
