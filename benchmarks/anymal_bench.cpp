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
// physics only. items_per_second = control steps per wall second; per_cpu_s = control steps per
// CPU second of the process (the figure to read when the machine is shared). The README's figures
// were taken on the project's 2-core VM.
#include <elemental/sim/vec_env.hpp>
#include <elemental/util/thread_team.hpp>
#include <tasks/anymal/anymal.hpp>

#include <benchmark/benchmark.h>

#ifdef ELEMENTAL_HAVE_MUJOCO
#include <mujoco/mujoco.h>
#endif

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

using namespace elemental;

namespace {

constexpr int num_action_sets = 16;
constexpr int act_dim = 12;

double process_cpu_seconds() {
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

std::vector<Eigen::MatrixXf> random_actions(int n) {
    rng g(3);
    std::vector<Eigen::MatrixXf> actions(num_action_sets, Eigen::MatrixXf(act_dim, n));
    for (auto& a : actions)
        for (int i = 0; i < a.size(); ++i) a.data()[i] = uniform(g, -1.0f, 1.0f);
    return actions;
}

void anymal_steps(benchmark::State& state) {
    const int n = static_cast<int>(state.range(0));
    vec_env<tasks::anymal> env({}, {.num_envs = n, .threads = static_cast<int>(state.range(1)), .seed = 1});
    env.reset();
    const auto actions = random_actions(n);
    std::size_t k = 0;
    const double cpu0 = process_cpu_seconds();
    for (auto _ : state) benchmark::DoNotOptimize(env.step(actions[k++ % actions.size()]).obs.data());
    state.SetItemsProcessed(state.iterations() * n);
    state.counters["per_cpu_s"] = static_cast<double>(state.iterations() * n) / (process_cpu_seconds() - cpu0);
    state.counters["blowups"] = static_cast<double>(env.last().blowups);
}
BENCHMARK(anymal_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);

#ifdef ELEMENTAL_HAVE_MUJOCO
/// n mjData over one mjModel, split across a thread team like vec_env's worlds.
class mujoco_anymal {
public:
    mujoco_anymal(int n, int threads) : n_(n), team_(threads) {
        char err[1000] = "";
        const std::string path = std::string(ELEMENTAL_SOURCE_DIR) + "/benchmarks/anymal_mujoco.xml";
        model_ = mj_loadXML(path.c_str(), nullptr, err, sizeof err);
        if (!model_) throw std::runtime_error("mj_loadXML(" + path + "): " + err);
        data_.resize(static_cast<std::size_t>(n));
        steps_.assign(static_cast<std::size_t>(n), 0);
        rngs_.reserve(static_cast<std::size_t>(n));
        for (int i = 0; i < n; ++i) rngs_.emplace_back(derive_seed(1, static_cast<std::uint64_t>(i)));
        base_ = mj_name2id(model_, mjOBJ_BODY, "base");
        for (const char* leg : {"LF", "LH", "RF", "RH"})
            thighs_.push_back(mj_name2id(model_, mjOBJ_BODY, (std::string(leg) + "_THIGH").c_str()));
        team_.run([this](int t) {
            for (int i = begin(t); i < begin(t + 1); ++i) {
                data_[static_cast<std::size_t>(i)] = mj_makeData(model_);
                reset(i);
            }
        });
    }
    ~mujoco_anymal() {
        for (auto* d : data_) mj_deleteData(d);
        mj_deleteModel(model_);
    }
    mujoco_anymal(const mujoco_anymal&) = delete;
    mujoco_anymal& operator=(const mujoco_anymal&) = delete;

    void step(const Eigen::MatrixXf& actions) {
        team_.run([&](int t) {
            for (int i = begin(t); i < begin(t + 1); ++i) {
                mjData* d = data_[static_cast<std::size_t>(i)];
                for (int j = 0; j < act_dim; ++j) d->ctrl[j] = 0.5 * actions(j, i) + default_angles_[static_cast<std::size_t>(j)];
                mj_step(model_, d);
                mj_step(model_, d);
                bool touched = false;
                for (int c = 0; c < d->ncon && !touched; ++c)
                    for (int g : {d->contact[c].geom1, d->contact[c].geom2}) {
                        const int b = model_->geom_bodyid[g];
                        touched = touched || b == base_ || std::find(thighs_.begin(), thighs_.end(), b) != thighs_.end();
                    }
                if (touched || ++steps_[static_cast<std::size_t>(i)] >= 2499) reset(i);
            }
        });
    }

private:
    int begin(int t) const { return static_cast<int>(static_cast<long long>(n_) * t / team_.size()); }
    void reset(int i) {
        mjData* d = data_[static_cast<std::size_t>(i)];
        mj_resetData(model_, d);
        rng& g = rngs_[static_cast<std::size_t>(i)];
        for (int j = 0; j < act_dim; ++j) {
            const double q0 = default_angles_[static_cast<std::size_t>(j)];
            d->qpos[7 + j] = q0 * uniform(g, 0.5f, 1.5f);
            d->qvel[6 + j] = uniform(g, -0.1f, 0.1f);
            d->ctrl[j] = q0;
        }
        steps_[static_cast<std::size_t>(i)] = 0;
    }

    int n_;
    thread_team team_;
    mjModel* model_ = nullptr;
    std::vector<mjData*> data_;
    std::vector<int> steps_;
    std::vector<rng> rngs_;
    int base_ = -1;
    std::vector<int> thighs_;
    std::array<double, act_dim> default_angles_ = tasks::anymal_config{}.default_angles;
};

void mujoco_anymal_steps(benchmark::State& state) {
    const int n = static_cast<int>(state.range(0));
    mujoco_anymal sim(n, static_cast<int>(state.range(1)));
    const auto actions = random_actions(n);
    std::size_t k = 0;
    const double cpu0 = process_cpu_seconds();
    for (auto _ : state) {
        sim.step(actions[k++ % actions.size()]);
        benchmark::ClobberMemory();
    }
    state.SetItemsProcessed(state.iterations() * n);
    state.counters["per_cpu_s"] = static_cast<double>(state.iterations() * n) / (process_cpu_seconds() - cpu0);
}
BENCHMARK(mujoco_anymal_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);
#endif

/// The console reporter, also remembering items/s per run name for the ratio line.
class ratio_reporter : public benchmark::ConsoleReporter {
public:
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
            const auto b = rate_.find("anymal_steps" + args), m = rate_.find("mujoco_anymal_steps" + args);
            if (b == rate_.end() || m == rate_.end()) continue;
            const double bc = cpu_rate_.at(b->first), mc = cpu_rate_.at(m->first);
            std::printf("anymal, 64 worlds, %d thread%s: Bullet %.0f control steps/s, MuJoCo %.0f, Bullet / MuJoCo = "
                        "%.2f; per CPU second: Bullet %.0f, MuJoCo %.0f, ratio %.2f\n",
                        threads, threads > 1 ? "s" : "", b->second, m->second, b->second / m->second, bc, mc, bc / mc);
        }
    }

private:
    std::map<std::string, double> rate_, cpu_rate_;
};

} // namespace

int main(int argc, char** argv) {
    benchmark::Initialize(&argc, argv);
    if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
    ratio_reporter reporter;
    benchmark::RunSpecifiedBenchmarks(&reporter);
    reporter.print_ratios();
    benchmark::Shutdown();
    return 0;
}
