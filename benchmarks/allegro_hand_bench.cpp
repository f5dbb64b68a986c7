// AllegroHand stepping throughput.
//
// `allegro_hand_steps`: control steps per second of the vectorised AllegroHand
// (tasks/allegro_hand/allegro_hand.hpp: Bullet Featherstone, a fixed palm and 16 revolute links,
// 4 physics steps of 1/120 s per 1/30 s control step at the task's solver iterations over the 16
// implicit drives, the speculative joint limits and the cube's contacts with the finger boxes; the
// 88-dim full_state observation, the ground-truth reward, goal resampling and resets), 64 worlds
// at 1 and 2 threads, actions uniform in [-1, 1] (random targets fling the cube off the hand
// within tens of steps, so resets are frequent and included). `allegro_hand_steps_10_iterations`:
// the same at 10 solver iterations instead of 20, to show what the iterations cost.
// No MuJoCo peer: the hand's collision boxes, principal-frame links and implicit drives would
// need a hand-written MJCF of their own, not written yet.
// items_per_second = control steps per wall second; per_cpu_s = control steps per CPU second of
// the process (the figure to read when the machine is shared); resets_per_step = episodes ended
// per control step and world. The README's figures were taken on the project's 2-core VM while
// other jobs ran.
#include <elemental/sim/vec_env.hpp>
#include <tasks/allegro_hand/allegro_hand.hpp>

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
    std::vector<Eigen::MatrixXf> actions(num_action_sets, Eigen::MatrixXf(tasks::allegro_hand::act_dim, n));
    for (auto& a : actions)
        for (int i = 0; i < a.size(); ++i) a.data()[i] = uniform(g, -1.0f, 1.0f);
    return actions;
}

void run(benchmark::State& state, const tasks::allegro_hand::config& c) {
    const int n = static_cast<int>(state.range(0));
    vec_env<tasks::allegro_hand> env(c, {.num_envs = n, .threads = static_cast<int>(state.range(1)), .seed = 1});
    env.reset();
    const auto actions = random_actions(n);
    std::size_t k = 0;
    double resets = 0;
    const double cpu0 = process_cpu_seconds();
    for (auto _ : state) {
        const auto& b = env.step(actions[k++ % actions.size()]);
        for (auto d : b.done) resets += d;
        benchmark::DoNotOptimize(b.obs.data());
    }
    state.SetItemsProcessed(state.iterations() * n);
    state.counters["per_cpu_s"] = static_cast<double>(state.iterations() * n) / (process_cpu_seconds() - cpu0);
    state.counters["resets_per_step"] = resets / static_cast<double>(state.iterations() * n);
    state.counters["blowups"] = static_cast<double>(env.last().blowups);
}

void allegro_hand_steps(benchmark::State& state) { run(state, {}); }
void allegro_hand_steps_10_iterations(benchmark::State& state) {
    tasks::allegro_hand::config c;
    c.physics.solver_iterations = 10;
    run(state, c);
}

} // namespace

BENCHMARK(allegro_hand_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(allegro_hand_steps_10_iterations)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
