// BallBalance stepping throughput, and the same robot in MuJoCo as a peer.
//
// `ballbalance_steps`: control steps per second of the vectorised BallBalance
// (tasks/ballbalance/ballbalance.hpp: Bullet Featherstone, 2 physics steps of 0.005 s per 0.01 s
// control step, 20 solver iterations over the three pinned feet, the implicit knee drives, the
// speculative limits and the ball's contacts, hip joint feedback, the 24-dim observation, the
// ground-truth reward and resets), 64 worlds at 1 and 2 threads, actions uniform in [-1, 1] (the
// tray swings hard and the ball falls off every ~85 steps, so resets and ball drops are included).
// `mujoco_ballbalance_steps` (built when libmujoco-dev is installed): benchmarks/ballbalance_mujoco.xml,
// the same morphology, masses, limits, knee gains, feet held by connect constraints and ball, with
// the same actions integrated into the knee targets the same way and the same reset rule (ball
// below 0.15 m or 500 steps, ball dropped as the task drops it); physics only. MuJoCo 2.2.2's
// position actuator is an explicit spring that diverges at 0.005 s on this loop, so the peer steps
// 4 x 0.0025 s per control step (the smallest stable multiple). items_per_second = control steps
// per wall second, per_cpu_s per CPU second (benchmarks/step_bench.hpp). The README's figures were
// taken on the project's 2-core VM.
#include "step_bench.hpp"

#include <tasks/ballbalance/ballbalance.hpp>

#include <algorithm>
#include <cmath>

using namespace elemental;
using namespace elemental::bench;

namespace {

constexpr int act_dim = 3;

void ballbalance_steps(benchmark::State& state) { vec_env_steps<tasks::ballbalance>(state); }
BENCHMARK(ballbalance_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);

/// `task.sparse_solve` false: Bullet's own solver iterations over every degree of freedom of each
/// row (the same numbers; #20's before/after).
void ballbalance_dense_solve_steps(benchmark::State& state) {
    tasks::ballbalance_config cfg;
    cfg.physics.sparse_solve = false;
    vec_env_steps<tasks::ballbalance>(state, cfg);
}
BENCHMARK(ballbalance_dense_solve_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);

#ifdef ELEMENTAL_HAVE_MUJOCO
/// The peer: knee targets integrated from the actions as the task does, 4 x 0.0025 s per control
/// step, the ball dropped as the task drops it.
class mujoco_ballbalance {
public:
    mujoco_ballbalance(int n, int threads) : pool_("ballbalance_mujoco.xml", n, threads) {
        pool_.for_each_world([this](int i) { reset(i); });
    }

    void step(const Eigen::MatrixXf& actions) {
        const mjModel* m = pool_.model();
        pool_.for_each_world([&](int i) {
            const double lo = -70 * M_PI / 180, hi = 90 * M_PI / 180;
            mjData* d = pool_.data(i);
            for (int j = 0; j < act_dim; ++j) d->ctrl[j] = std::clamp(d->ctrl[j] + 0.2 * actions(j, i), lo, hi);
            for (int s = 0; s < 4; ++s) mj_step(m, d);
            const double ball_z = d->qpos[m->nq - 5];
            if (ball_z < 0.15 || ++pool_.steps(i) >= 499) reset(i);
        });
    }

private:
    void reset(int i) {
        const mjModel* m = pool_.model();
        mjData* d = pool_.data(i);
        mj_resetData(m, d);
        rng& g = pool_.rng_of(i);
        // The ball as tasks/ballbalance drops it (free joint of the last body: qpos x y z, qvel x y z).
        const double dist = uniform(g, 0.001f, 0.5f), heading = uniform(g, 0.0f, static_cast<float>(2 * M_PI));
        const double h = uniform(g, 1.0f, 2.0f), speed = (dist - 0.001) / 0.499 * uniform(g, 0.0f, 5.0f);
        double* q = d->qpos + m->nq - 7;
        double* v = d->qvel + m->nv - 6;
        q[0] = dist * std::cos(heading);
        q[1] = dist * std::sin(heading);
        q[2] = h;
        v[0] = -speed * std::cos(heading);
        v[1] = -speed * std::sin(heading);
        v[2] = -5.0;
        pool_.steps(i) = 0;
    }

    mujoco_pool pool_;
};

void mujoco_ballbalance_steps(benchmark::State& state) {
    const int n = static_cast<int>(state.range(0));
    mujoco_ballbalance sim(n, static_cast<int>(state.range(1)));
    time_steps(state, n, act_dim, [&](const Eigen::MatrixXf& a) { sim.step(a); });
}
BENCHMARK(mujoco_ballbalance_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);
#endif

} // namespace

int main(int argc, char** argv) {
    ratio_reporter reporter("ballbalance", "ballbalance_steps", "mujoco_ballbalance_steps");
    return run_benchmarks(argc, argv, reporter);
}
