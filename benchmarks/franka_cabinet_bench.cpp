// FrankaCabinet stepping throughput.
//
// `franka_cabinet_steps`: control steps per second of the vectorised FrankaCabinet
// (tasks/franka_cabinet/franka_cabinet.hpp: Bullet Featherstone, one 1/60 s physics step per
// control step at 20 solver iterations over the 9 implicit drives, the speculative joint limits,
// the drawer's limit and damper, and the contacts of the arm, the cabinet and the 16 props resting
// in the drawer; the 23-dim observation, the ground-truth reward and resets), 64 worlds at 1 and
// 2 threads, actions uniform in [-1, 1] (500-step episodes: random actions never open the drawer,
// so every episode times out and resets). `franka_cabinet_steps_no_props`: the same without the
// 16 props (task.num_props 0), to show what they cost. No MuJoCo peer: MuJoCo 2.2.2's position
// actuator is explicit, and the fingers' 1e6 N/m on 0.022 kg needs dt < 0.3 ms (README, FrankaCabinet).
// items_per_second = control steps per wall second; per_cpu_s = control steps per CPU second of
// the process (the figure to read when the machine is shared). The README's figures were taken on
// the project's 2-core VM while other jobs ran.
#include "step_bench.hpp"

#include <tasks/franka_cabinet/franka_cabinet.hpp>

using namespace elemental;

namespace {

void franka_cabinet_steps(benchmark::State& state) { bench::vec_env_steps<tasks::franka_cabinet>(state); }
void franka_cabinet_steps_no_props(benchmark::State& state) {
    tasks::franka_cabinet::config c;
    c.num_props = 0;
    bench::vec_env_steps<tasks::franka_cabinet>(state, c);
}

} // namespace

BENCHMARK(franka_cabinet_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(franka_cabinet_steps_no_props)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);

/// `task.sparse_solve` false: Bullet's own solver iterations over every degree of freedom of each
/// row (the same numbers; #20's before/after).
void franka_cabinet_dense_solve_steps(benchmark::State& state) {
    tasks::franka_cabinet_config cfg;
    cfg.physics.sparse_solve = false;
    bench::vec_env_steps<tasks::franka_cabinet>(state, cfg);
}
BENCHMARK(franka_cabinet_dense_solve_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
