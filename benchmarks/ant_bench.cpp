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
// the figure to read when the machine is shared). The ratio line uses both.
// The README's figures were taken on the project's 2-core Debian 12 VM (see README, "Performance").
#include <elemental/sim/vec_env.hpp>
#include <elemental/util/thread_team.hpp>
#include <tasks/ant/ant.hpp>

#include <benchmark/benchmark.h>

#ifdef ELEMENTAL_HAVE_MUJOCO
#include <mujoco/mujoco.h>
#endif

#include <cstdio>
#include <ctime>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

using namespace elemental;

namespace {

constexpr int num_action_sets = 16;

/// CPU seconds of the whole process (all threads): steps per CPU second is the rate of one
/// fully used core, which stays meaningful when other jobs share the machine.
double process_cpu_seconds() {
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

std::vector<Eigen::MatrixXf> random_actions(int n) {
    rng g(3);
    std::vector<Eigen::MatrixXf> actions(num_action_sets, Eigen::MatrixXf(8, n));
    for (auto& a : actions)
        for (int i = 0; i < a.size(); ++i) a.data()[i] = uniform(g, -1.0f, 1.0f);
    return actions;
}

void ant_steps(benchmark::State& state) {
    const int n = static_cast<int>(state.range(0));
    const int threads = static_cast<int>(state.range(1));
    vec_env<tasks::ant> env({}, {.num_envs = n, .threads = threads, .seed = 1});
    env.reset();
    const auto actions = random_actions(n);
    std::size_t k = 0;
    const double cpu0 = process_cpu_seconds();
    for (auto _ : state) benchmark::DoNotOptimize(env.step(actions[k++ % actions.size()]).obs.data());
    state.SetItemsProcessed(state.iterations() * n);
    state.counters["per_cpu_s"] = static_cast<double>(state.iterations() * n) / (process_cpu_seconds() - cpu0);
    state.counters["blowups"] = static_cast<double>(env.last().blowups);
}
BENCHMARK(ant_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);

#ifdef ELEMENTAL_HAVE_MUJOCO
/// 64 mjData over one mjModel, split across a thread team like vec_env's worlds.
class mujoco_ant {
public:
    mujoco_ant(int n, int threads) : n_(n), team_(threads) {
        char err[1000] = "";
        const std::string path = std::string(ELEMENTAL_SOURCE_DIR) + "/benchmarks/ant_mujoco.xml";
        model_ = mj_loadXML(path.c_str(), nullptr, err, sizeof err);
        if (!model_) throw std::runtime_error("mj_loadXML(" + path + "): " + err);
        data_.resize(static_cast<std::size_t>(n));
        steps_.assign(static_cast<std::size_t>(n), 0);
        team_.run([this](int t) {
            for (int i = begin(t); i < begin(t + 1); ++i) {
                data_[static_cast<std::size_t>(i)] = mj_makeData(model_);
                reset(i);
            }
        });
    }
    ~mujoco_ant() {
        for (auto* d : data_) mj_deleteData(d);
        mj_deleteModel(model_);
    }
    mujoco_ant(const mujoco_ant&) = delete;
    mujoco_ant& operator=(const mujoco_ant&) = delete;

    void step(const Eigen::MatrixXf& actions) {
        team_.run([&](int t) {
            for (int i = begin(t); i < begin(t + 1); ++i) {
                mjData* d = data_[static_cast<std::size_t>(i)];
                for (int j = 0; j < 8; ++j) d->ctrl[j] = actions(j, i);
                mj_step(model_, d);
                mj_step(model_, d);
                if (d->qpos[2] < 0.31 || ++steps_[static_cast<std::size_t>(i)] >= 999) reset(i);
            }
        });
    }
    [[nodiscard]] double torso_z(int i) const { return data_[static_cast<std::size_t>(i)]->qpos[2]; }

private:
    int begin(int t) const { return static_cast<int>(static_cast<long long>(n_) * t / team_.size()); }
    void reset(int i) {
        mjData* d = data_[static_cast<std::size_t>(i)];
        mj_resetData(model_, d);
        // Same initial pose as tasks/ant: ankles at the limit nearest zero (+-30 deg).
        const double a = 30.0 * M_PI / 180.0;
        const double ankles[4] = {a, -a, -a, a};
        for (int leg = 0; leg < 4; ++leg) d->qpos[7 + 2 * leg + 1] = ankles[leg];
        steps_[static_cast<std::size_t>(i)] = 0;
    }

    int n_;
    thread_team team_;
    mjModel* model_ = nullptr;
    std::vector<mjData*> data_;
    std::vector<int> steps_;
};

void mujoco_ant_steps(benchmark::State& state) {
    const int n = static_cast<int>(state.range(0));
    mujoco_ant sim(n, static_cast<int>(state.range(1)));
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
BENCHMARK(mujoco_ant_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);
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
            const auto b = rate_.find("ant_steps" + args), m = rate_.find("mujoco_ant_steps" + args);
            if (b == rate_.end() || m == rate_.end()) continue;
            const double bc = cpu_rate_.at(b->first), mc = cpu_rate_.at(m->first);
            std::printf("ant, 64 worlds, %d thread%s: Bullet %.0f control steps/s (%.0f simulated s/s), MuJoCo %.0f "
                        "(%.0f simulated s/s), Bullet / MuJoCo = %.2f; per CPU second: Bullet %.0f, MuJoCo %.0f, "
                        "ratio %.2f\n",
                        threads, threads > 1 ? "s" : "", b->second, b->second / 60.0, m->second, m->second / 60.0,
                        b->second / m->second, bc, mc, bc / mc);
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
