// Quadcopter stepping throughput, and the same robot in MuJoCo as a peer.
//
// `quadcopter_steps`: control steps per second of the vectorised Quadcopter
// (tasks/quadcopter/quadcopter.hpp: Bullet Featherstone, 2 physics steps of 0.005 s per 0.01 s
// control step, 8 implicit joint drives and 8 speculative limits in the solver, thrust per rotor
// along its disc normal every substep, the 21-dim observation, the ground-truth reward and resets),
// 64 worlds at 1 and 2 threads, actions uniform in [-1, 1] (the quadcopter tumbles and leaves the
// 3 m ball around the target every ~90 steps, so resets are included).
// `mujoco_quadcopter_steps` (built when libmujoco-dev is installed): benchmarks/quadcopter_mujoco.xml,
// the same morphology and masses, position actuators kp 1000 on the 8 hinges and a thrust motor per
// rotor, driven with the same actions integrated the same way (targets += 0.08 pi a clamped to
// +-30 deg, thrusts += 2 a clamped to [0, 2] N), mj_step twice at 0.005 s per control step, the same
// reset rule (more than 3 m from (0, 0, 1), below 0.3 m, or 500 steps; the same start ranges);
// physics only. The MuJoCo hinges carry armature 0.02 (see the XML: MuJoCo's explicit spring). items_per_second = control steps
// per wall second, per_cpu_s per CPU second (benchmarks/step_bench.hpp). The README's figures were
// taken on the project's 2-core VM.
#include "step_bench.hpp"

#include <tasks/quadcopter/quadcopter.hpp>

#include <algorithm>
#include <cmath>

using namespace elemental;
using namespace elemental::bench;

namespace {

constexpr int act_dim = 12;

void quadcopter_steps(benchmark::State& state) { vec_env_steps<tasks::quadcopter>(state); }
BENCHMARK(quadcopter_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);

#ifdef ELEMENTAL_HAVE_MUJOCO
/// The peer: hinge targets and thrusts integrated from the actions as the task does, two
/// 0.005 s steps per control step, the task's reset rule and start ranges.
class mujoco_quadcopter {
public:
    mujoco_quadcopter(int n, int threads) : pool_("quadcopter_mujoco.xml", n, threads) {
        pool_.for_each_world([this](int i) { reset(i); });
    }

    void step(const Eigen::MatrixXf& actions) {
        const mjModel* m = pool_.model();
        pool_.for_each_world([&](int i) {
            const double limit = 30 * M_PI / 180;
            mjData* d = pool_.data(i);
            for (int j = 0; j < 8; ++j) d->ctrl[j] = std::clamp(d->ctrl[j] + 0.08 * M_PI * actions(j, i), -limit, limit);
            for (int k = 0; k < 4; ++k) d->ctrl[8 + k] = std::clamp(d->ctrl[8 + k] + 2.0 * actions(8 + k, i), 0.0, 2.0);
            mj_step(m, d);
            mj_step(m, d);
            const double x = d->qpos[0], y = d->qpos[1], z = d->qpos[2];
            const double dist = std::sqrt(x * x + y * y + (z - 1) * (z - 1));
            if (dist > 3.0 || z < 0.3 || ++pool_.steps(i) >= 499) reset(i);
        });
    }

private:
    void reset(int i) {
        mjData* d = pool_.data(i);
        mj_resetData(pool_.model(), d);
        rng& g = pool_.rng_of(i);
        d->qpos[0] = uniform(g, -1.5f, 1.5f);
        d->qpos[1] = uniform(g, -1.5f, 1.5f);
        d->qpos[2] = 1.0 + uniform(g, -0.2f, 1.5f);
        for (int j = 0; j < 8; ++j) d->ctrl[j] = d->qpos[7 + j] = uniform(g, -0.2f, 0.2f);
        pool_.steps(i) = 0;
    }

    mujoco_pool pool_;
};

void mujoco_quadcopter_steps(benchmark::State& state) {
    const int n = static_cast<int>(state.range(0));
    mujoco_quadcopter sim(n, static_cast<int>(state.range(1)));
    time_steps(state, n, act_dim, [&](const Eigen::MatrixXf& a) { sim.step(a); });
}
BENCHMARK(mujoco_quadcopter_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);
#endif

} // namespace

int main(int argc, char** argv) {
    ratio_reporter reporter("quadcopter", "quadcopter_steps", "mujoco_quadcopter_steps");
    return run_benchmarks(argc, argv, reporter);
}
