// Anymal stepping throughput, and the same robot in MuJoCo as a peer.
//
// `anymal_steps`: control steps per second of the vectorised Anymal (tasks/anymal/anymal.hpp:
// Bullet Featherstone, 13 bodies, 2 physics steps of 0.01 s per 0.02 s control step, explicit PD
// on 12 hinges, 30 solver iterations, the 48-dim observation, the ground-truth reward and the
// contact resets), 64 worlds at 1 and 2 threads, actions uniform in [-1, 1] (the robot stumbles;
// a base or thigh contact ends an episode every ~140 steps, so resets are included).
// `mujoco_anymal_steps` (built when libmujoco-dev is installed): benchmarks/anymal_mujoco.xml, the
// same bodies, masses, inertias and primitives, position actuators kp 85 with joint damping 2,
// driven with the same targets (0.5 a + default angle), mj_step twice at 0.01 s per control step,
// the same reset rule (a contact on the base or a thigh, or 2500 steps; the same start ranges);
// physics only. items_per_second = control steps per wall second, per_cpu_s per CPU second
// (benchmarks/step_bench.hpp). The README's figures were taken on the project's 2-core VM.
#include "step_bench.hpp"

#include <tasks/anymal/anymal.hpp>

#include <algorithm>
#include <array>
#include <string>
#include <vector>

using namespace elemental;
using namespace elemental::bench;

namespace {

constexpr int act_dim = 12;

void anymal_steps(benchmark::State& state) { vec_env_steps<tasks::anymal>(state); }
BENCHMARK(anymal_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);

/// `anymal_full_collision_steps`: anymal_steps with `task.lean_collision` false (Bullet's
/// bounding-box update and overlap search every physics step; the same numbers).
void anymal_full_collision_steps(benchmark::State& state) {
    tasks::anymal_config cfg;
    cfg.lean_collision = false;
    vec_env_steps<tasks::anymal>(state, cfg);
}
BENCHMARK(anymal_full_collision_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);

/// `task.sparse_solve` false: Bullet's own solver iterations over every degree of freedom of each
/// row (the same numbers; #20's before/after).
void anymal_dense_solve_steps(benchmark::State& state) {
    tasks::anymal_config cfg;
    cfg.physics.sparse_solve = false;
    vec_env_steps<tasks::anymal>(state, cfg);
}
BENCHMARK(anymal_dense_solve_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);

#ifdef ELEMENTAL_HAVE_MUJOCO
/// The peer: PD targets 0.5 a + the default angles, two 0.01 s steps per control step, a reset on
/// a base or thigh contact or after 2500 steps, the task's start ranges.
class mujoco_anymal {
public:
    mujoco_anymal(int n, int threads) : pool_("anymal_mujoco.xml", n, threads) {
        base_ = mj_name2id(pool_.model(), mjOBJ_BODY, "base");
        for (const char* leg : {"LF", "LH", "RF", "RH"})
            thighs_.push_back(mj_name2id(pool_.model(), mjOBJ_BODY, (std::string(leg) + "_THIGH").c_str()));
        pool_.for_each_world([this](int i) { reset(i); });
    }

    void step(const Eigen::MatrixXf& actions) {
        const mjModel* m = pool_.model();
        pool_.for_each_world([&](int i) {
            mjData* d = pool_.data(i);
            for (int j = 0; j < act_dim; ++j) d->ctrl[j] = 0.5 * actions(j, i) + default_angles_[static_cast<std::size_t>(j)];
            mj_step(m, d);
            mj_step(m, d);
            bool touched = false;
            for (int c = 0; c < d->ncon && !touched; ++c)
                for (int g : {d->contact[c].geom1, d->contact[c].geom2}) {
                    const int b = m->geom_bodyid[g];
                    touched = touched || b == base_ || std::find(thighs_.begin(), thighs_.end(), b) != thighs_.end();
                }
            if (touched || ++pool_.steps(i) >= 2499) reset(i);
        });
    }

private:
    void reset(int i) {
        mjData* d = pool_.data(i);
        mj_resetData(pool_.model(), d);
        rng& g = pool_.rng_of(i);
        for (int j = 0; j < act_dim; ++j) {
            const double q0 = default_angles_[static_cast<std::size_t>(j)];
            d->qpos[7 + j] = q0 * uniform(g, 0.5f, 1.5f);
            d->qvel[6 + j] = uniform(g, -0.1f, 0.1f);
            d->ctrl[j] = q0;
        }
        pool_.steps(i) = 0;
    }

    mujoco_pool pool_;
    int base_ = -1;
    std::vector<int> thighs_;
    std::array<double, act_dim> default_angles_ = tasks::anymal_config{}.default_angles;
};

void mujoco_anymal_steps(benchmark::State& state) {
    const int n = static_cast<int>(state.range(0));
    mujoco_anymal sim(n, static_cast<int>(state.range(1)));
    time_steps(state, n, act_dim, [&](const Eigen::MatrixXf& a) { sim.step(a); });
}
BENCHMARK(mujoco_anymal_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);
#endif

} // namespace

int main(int argc, char** argv) {
    ratio_reporter reporter("anymal", "anymal_steps", "mujoco_anymal_steps");
    return run_benchmarks(argc, argv, reporter);
}
