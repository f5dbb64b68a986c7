#pragma once
// What the task stepping benchmarks share (benchmarks/<task>_bench.cpp): the cycled random
// actions, the timing loop with its per-CPU-second counter, the vectorised Bullet task, a pool of
// MuJoCo worlds split across a thread team the way vec_env splits its worlds, and the reporter
// that prints the Bullet / MuJoCo ratio lines the README quotes.
//
// items_per_second = control steps per wall second; per_cpu_s = control steps per CPU second of
// the process (the figure to read when the machine is shared).
#include <elemental/sim/vec_env.hpp>
#include <elemental/util/thread_team.hpp>

#include <benchmark/benchmark.h>

#ifdef ELEMENTAL_HAVE_MUJOCO
#include <mujoco/mujoco.h>
#endif

#include <cstdio>
#include <ctime>
#include <functional>
#include <map>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace elemental::bench {

/// CPU seconds this process has used (all its threads).
inline double process_cpu_seconds() {
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

/// 16 act_dim x n blocks of actions uniform in [-1, 1] (seed 3), cycled through by every
/// stepping benchmark so Bullet and its peer see the same actions.
inline std::vector<Eigen::MatrixXf> random_actions(int act_dim, int n) {
    rng g(3);
    std::vector<Eigen::MatrixXf> actions(16, Eigen::MatrixXf(act_dim, n));
    for (auto& a : actions)
        for (int i = 0; i < a.size(); ++i) a.data()[i] = uniform(g, -1.0f, 1.0f);
    return actions;
}

/// Times `step(actions)` over n worlds, one control step per iteration.
template <class Step>
void time_steps(benchmark::State& state, int n, int act_dim, Step&& step) {
    const auto actions = random_actions(act_dim, n);
    std::size_t k = 0;
    const double cpu0 = process_cpu_seconds();
    for (auto _ : state) {
        step(actions[k++ % actions.size()]);
        benchmark::ClobberMemory();
    }
    state.SetItemsProcessed(state.iterations() * n);
    state.counters["per_cpu_s"] = static_cast<double>(state.iterations() * n) / (process_cpu_seconds() - cpu0);
}

/// The task W as `vec_env` steps it (physics, observation, reward, resets), config `cfg`; the
/// benchmark's arguments are {worlds, threads}.
template <class W>
void vec_env_steps(benchmark::State& state, const typename W::config& cfg = {}) {
    const int n = static_cast<int>(state.range(0));
    vec_env<W> env(cfg, {.num_envs = n, .threads = static_cast<int>(state.range(1)), .seed = 1});
    env.reset();
    time_steps(state, n, env.spec().act_dim,
               [&](const Eigen::MatrixXf& a) { benchmark::DoNotOptimize(env.step(a).obs.data()); });
    state.counters["blowups"] = static_cast<double>(env.last().blowups);
}

#ifdef ELEMENTAL_HAVE_MUJOCO
/// n mjData over one mjModel (benchmarks/<xml> in the source tree, or a model given), each with its own rng
/// (derive_seed(1, i)) and step count, split across a thread team like vec_env's worlds.
class mujoco_pool {
public:
    mujoco_pool(const std::string& xml, int n, int threads) : mujoco_pool(load(xml), n, threads) {}
    /// Over `model` (the pool deletes it).
    mujoco_pool(mjModel* model, int n, int threads) : n_(n), team_(threads), model_(model) {
        data_.resize(static_cast<std::size_t>(n));
        steps_.assign(static_cast<std::size_t>(n), 0);
        rngs_.reserve(static_cast<std::size_t>(n));
        for (int i = 0; i < n; ++i) rngs_.emplace_back(derive_seed(1, static_cast<std::uint64_t>(i)));
        for_each_world([this](int i) { data_[static_cast<std::size_t>(i)] = mj_makeData(model_); });
    }
    ~mujoco_pool() {
        for (auto* d : data_) mj_deleteData(d);
        mj_deleteModel(model_);
    }
    mujoco_pool(const mujoco_pool&) = delete;
    mujoco_pool& operator=(const mujoco_pool&) = delete;

    /// f(i) for every world i, each thread of the team taking a contiguous block.
    template <class F>
    void for_each_world(F&& f) {
        team_.run([&](int t) {
            for (int i = begin(t); i < begin(t + 1); ++i) f(i);
        });
    }

    [[nodiscard]] const mjModel* model() const noexcept { return model_; }
    [[nodiscard]] mjData* data(int i) noexcept { return data_[static_cast<std::size_t>(i)]; }
    [[nodiscard]] rng& rng_of(int i) noexcept { return rngs_[static_cast<std::size_t>(i)]; }
    /// Control steps since world i's last reset.
    [[nodiscard]] int& steps(int i) noexcept { return steps_[static_cast<std::size_t>(i)]; }

private:
    static mjModel* load(const std::string& xml) {
        char err[1000] = "";
        const std::string path = std::string(ELEMENTAL_SOURCE_DIR) + "/benchmarks/" + xml;
        mjModel* m = mj_loadXML(path.c_str(), nullptr, err, sizeof err);
        if (!m) throw std::runtime_error("mj_loadXML(" + path + "): " + err);
        return m;
    }
    [[nodiscard]] int begin(int t) const { return static_cast<int>(static_cast<long long>(n_) * t / team_.size()); }

    int n_;
    thread_team team_;
    mjModel* model_ = nullptr;
    std::vector<mjData*> data_;
    std::vector<int> steps_;
    std::vector<rng> rngs_;
};
#endif

/// The console reporter, remembering items/s and per_cpu_s per run so that it can print one
/// ratio line per thread count: "<task>, 64 worlds, T threads: Bullet ..., MuJoCo ..., ratio".
class ratio_reporter : public benchmark::ConsoleReporter {
public:
    /// `bullet` and `mujoco`: the two benchmarks' names; `control_hz` > 0 adds simulated seconds
    /// per second to the line.
    ratio_reporter(std::string task, std::string bullet, std::string mujoco, double control_hz = 0)
        : task_(std::move(task)), bullet_(std::move(bullet)), mujoco_(std::move(mujoco)), hz_(control_hz) {}

    void ReportRuns(const std::vector<Run>& runs) override {
        for (const auto& r : runs) {
            if (const auto it = r.counters.find("items_per_second"); it != r.counters.end())
                rate_[r.benchmark_name()] = it->second.value;
            if (const auto it = r.counters.find("per_cpu_s"); it != r.counters.end())
                cpu_rate_[r.benchmark_name()] = it->second.value;
        }
        ConsoleReporter::ReportRuns(runs);
    }

    void print_ratios() const {
        for (int threads : {1, 2}) {
            const std::string args = "/worlds:64/threads:" + std::to_string(threads) + "/real_time";
            const auto b = rate_.find(bullet_ + args), m = rate_.find(mujoco_ + args);
            if (b == rate_.end() || m == rate_.end()) continue;
            const double bc = cpu_rate_.at(b->first), mc = cpu_rate_.at(m->first);
            char sim_b[64] = "", sim_m[64] = "";
            if (hz_ > 0) {
                std::snprintf(sim_b, sizeof sim_b, " (%.0f simulated s/s)", b->second / hz_);
                std::snprintf(sim_m, sizeof sim_m, " (%.0f simulated s/s)", m->second / hz_);
            }
            std::printf("%s, 64 worlds, %d thread%s: Bullet %.0f control steps/s%s, MuJoCo %.0f%s, Bullet / MuJoCo = "
                        "%.2f; per CPU second: Bullet %.0f, MuJoCo %.0f, ratio %.2f\n",
                        task_.c_str(), threads, threads > 1 ? "s" : "", b->second, sim_b, m->second, sim_m, b->second / m->second, bc, mc, bc / mc);
        }
    }

private:
    std::string task_, bullet_, mujoco_;
    double hz_;
    std::map<std::string, double> rate_, cpu_rate_;
};

/// Google Benchmark's main with `reporter`, then its ratio lines; `before` runs once the
/// arguments are parsed, before the benchmarks (a model cross-check, say).
inline int run_benchmarks(int argc, char** argv, ratio_reporter& reporter, const std::function<void()>& before = {}) {
    benchmark::Initialize(&argc, argv);
    if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
    if (before) before();
    benchmark::RunSpecifiedBenchmarks(&reporter);
    reporter.print_ratios();
    benchmark::Shutdown();
    return 0;
}

} // namespace elemental::bench
