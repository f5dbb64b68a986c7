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
#include <elemental/sim/vec_env.hpp>
#include <tasks/franka_cabinet/franka_cabinet.hpp>

#include <benchmark/benchmark.h>

#include <ctime>
#include <vector>

using namespace elemental;

namespace {

constexpr int num_action_sets = 16;

double process_cpu_seconds() {
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

std::vector<Eigen::MatrixXf> random_actions(int n) {
    rng g(3);
    std::vector<Eigen::MatrixXf> actions(num_action_sets, Eigen::MatrixXf(tasks::franka_cabinet::act_dim, n));
    for (auto& a : actions)
        for (int i = 0; i < a.size(); ++i) a.data()[i] = uniform(g, -1.0f, 1.0f);
    return actions;
}

void run(benchmark::State& state, const tasks::franka_cabinet::config& c) {
    const int n = static_cast<int>(state.range(0));
    vec_env<tasks::franka_cabinet> env(c, {.num_envs = n, .threads = static_cast<int>(state.range(1)), .seed = 1});
    env.reset();
    const auto actions = random_actions(n);
    std::size_t k = 0;
    const double cpu0 = process_cpu_seconds();
    for (auto _ : state) benchmark::DoNotOptimize(env.step(actions[k++ % actions.size()]).obs.data());
    state.SetItemsProcessed(state.iterations() * n);
    state.counters["per_cpu_s"] = static_cast<double>(state.iterations() * n) / (process_cpu_seconds() - cpu0);
    state.counters["blowups"] = static_cast<double>(env.last().blowups);
}

void franka_cabinet_steps(benchmark::State& state) { run(state, {}); }
void franka_cabinet_steps_no_props(benchmark::State& state) {
    tasks::franka_cabinet::config c;
    c.num_props = 0;
    run(state, c);
}

} // namespace

BENCHMARK(franka_cabinet_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(franka_cabinet_steps_no_props)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
