// Environment stepping throughput: control steps per second of the vectorised Cartpole
// (Bullet Featherstone, 2 physics substeps per control step, actions applied, observations,
// ground-truth reward and resets included) at 1 and 2 threads and several world counts.
// items_per_second = control steps (one world, one step) per second.
// The README's figures were taken on the project's 2-core Debian 12 VM (see README, "Performance").
#include <elemental/sim/vec_env.hpp>
#include <tasks/cartpole/cartpole.hpp>

#include <benchmark/benchmark.h>

using namespace elemental;

static void cartpole_steps(benchmark::State& state) {
    const int n = static_cast<int>(state.range(0));
    const int threads = static_cast<int>(state.range(1));
    vec_env<tasks::cartpole> env({}, {.num_envs = n, .threads = threads, .seed = 1});
    env.reset();
    rng g(3);
    std::vector<Eigen::MatrixXf> actions(16, Eigen::MatrixXf(1, n));
    for (auto& a : actions)
        for (int i = 0; i < n; ++i) a(0, i) = uniform(g, -0.3f, 0.3f);
    std::size_t k = 0;
    for (auto _ : state) {
        benchmark::DoNotOptimize(env.step(actions[k++ % actions.size()]).obs.data());
    }
    state.SetItemsProcessed(state.iterations() * n);
    state.counters["blowups"] = static_cast<double>(env.last().blowups);
}
BENCHMARK(cartpole_steps)
    ->ArgNames({"worlds", "threads"})
    ->Args({64, 1})->Args({512, 1})->Args({4096, 1})
    ->Args({64, 2})->Args({512, 2})->Args({4096, 2})
    ->UseRealTime()->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
