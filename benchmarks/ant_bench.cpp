// Ant stepping throughput, and the same ant in MuJoCo as a peer.
//
// `ant_steps`: control steps per second of the vectorised Ant (tasks/ant/ant.hpp: Bullet
// Featherstone, 2 physics substeps of 1/120 s per 1/60 s control step, joint limits, ground
// contacts, foot sensors, the 60-dim observation, the ground-truth reward and resets included),
// 64 worlds at 1 and 2 threads, actions uniform in [-1, 1] (so the ant flails, falls and resets,
// which exercises contacts and limits more than a trained gait does).
// `mujoco_ant_steps` (built when libmujoco-dev is installed): benchmarks/ant_mujoco.xml, the same
// morphology, masses, damping, armature, gear, friction and collision filter, stepped the same way
// (mj_step twice at 1/120 s per control step) with the same actions and the same reset rule (torso
// below 0.31 m or 1000 steps); physics only, so the comparison is conservative for Bullet. After the
// runs the program prints Bullet / MuJoCo per thread count. items_per_second = control steps per
// wall second; per_cpu_s = control steps per CPU second of the process (the rate of one busy core,
// the figure to read when the machine is shared; benchmarks/step_bench.hpp). The ratio line uses both.
// The README's figures were taken on the project's 2-core Debian 12 VM (see README, "Performance").
#include "step_bench.hpp"

#include <tasks/ant/ant.hpp>

#include <cmath>

using namespace elemental;
using namespace elemental::bench;

namespace {

void ant_steps(benchmark::State& state) { vec_env_steps<tasks::ant>(state); }
BENCHMARK(ant_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);

/// `ant_full_collision_steps`: ant_steps with `task.lean_collision` false, so every physics step
/// runs Bullet's bounding-box update and overlap search (the same numbers; #20's before/after).
void ant_full_collision_steps(benchmark::State& state) {
    tasks::ant_config cfg;
    cfg.lean_collision = false;
    vec_env_steps<tasks::ant>(state, cfg);
}
BENCHMARK(ant_full_collision_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);

/// `task.sparse_solve` false: Bullet's own solver iterations over every degree of freedom of each
/// row (the same numbers; #20's before/after).
void ant_dense_solve_steps(benchmark::State& state) {
    tasks::ant_config cfg;
    cfg.physics.sparse_solve = false;
    vec_env_steps<tasks::ant>(state, cfg);
}
BENCHMARK(ant_dense_solve_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);

/// The solver study (#20): `ant_solver/worlds:64/threads:1/iterations:N/residual:K`, Bullet's
/// Gauss-Seidel iterations per physics step (the task's default 10) and its residual threshold
/// (K = 0: off, Bullet's default; else 10^-K), the rest as ant_steps. Their effect on the expert
/// is measured with `elemental eval` (README, "Performance"). A fixed 400 control steps per run, so
/// that `valgrind --tool=callgrind` counts the same work in every case (this VM's timings drift by
/// a third within minutes; instruction counts do not).
void ant_solver(benchmark::State& state) {
    tasks::ant_config cfg;
    cfg.physics.solver_iterations = static_cast<int>(state.range(2));
    cfg.physics.residual_threshold = state.range(3) == 0 ? 0.0 : std::pow(10.0, -static_cast<double>(state.range(3)));
    vec_env_steps<tasks::ant>(state, cfg);
}
BENCHMARK(ant_solver)
    ->ArgNames({"worlds", "threads", "iterations", "residual"})
    ->Args({64, 1, 4, 0})
    ->Args({64, 1, 6, 0})
    ->Args({64, 1, 10, 0})
    ->Args({64, 1, 20, 0})
    ->Args({64, 1, 10, 6})
    ->Args({64, 1, 20, 6})
    ->Args({64, 1, 20, 4})
    ->Iterations(400)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

#ifdef ELEMENTAL_HAVE_MUJOCO
/// The peer: the actions as motor controls, two 1/120 s steps per control step, a reset when the
/// torso drops below 0.31 m or after 1000 steps.
class mujoco_ant {
public:
    mujoco_ant(int n, int threads) : pool_("ant_mujoco.xml", n, threads) {
        pool_.for_each_world([this](int i) { reset(i); });
    }

    void step(const Eigen::MatrixXf& actions) {
        const mjModel* m = pool_.model();
        pool_.for_each_world([&](int i) {
            mjData* d = pool_.data(i);
            for (int j = 0; j < 8; ++j) d->ctrl[j] = actions(j, i);
            mj_step(m, d);
            mj_step(m, d);
            if (d->qpos[2] < 0.31 || ++pool_.steps(i) >= 999) reset(i);
        });
    }

private:
    void reset(int i) {
        mjData* d = pool_.data(i);
        mj_resetData(pool_.model(), d);
        // Same initial pose as tasks/ant: ankles at the limit nearest zero (+-30 deg).
        const double a = 30.0 * M_PI / 180.0;
        const double ankles[4] = {a, -a, -a, a};
        for (int leg = 0; leg < 4; ++leg) d->qpos[7 + 2 * leg + 1] = ankles[leg];
        pool_.steps(i) = 0;
    }

    mujoco_pool pool_;
};

void mujoco_ant_steps(benchmark::State& state) {
    const int n = static_cast<int>(state.range(0));
    mujoco_ant sim(n, static_cast<int>(state.range(1)));
    time_steps(state, n, 8, [&](const Eigen::MatrixXf& a) { sim.step(a); });
}
BENCHMARK(mujoco_ant_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);
#endif

} // namespace

int main(int argc, char** argv) {
    ratio_reporter reporter("ant", "ant_steps", "mujoco_ant_steps", 60.0);
    return run_benchmarks(argc, argv, reporter);
}
