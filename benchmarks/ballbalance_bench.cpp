// BallBalance stepping throughput, and the same robot in MuJoCo as a peer.
//
// `ballbalance_steps`: control steps per second of the vectorised BallBalance
// (tasks/ballbalance/ballbalance.hpp: Bullet Featherstone, 2 physics steps of 0.005 s per 0.01 s
// control step, 20 solver iterations over the three pinned feet, the implicit knee drives, the
// speculative limits and the ball's contacts, hip joint feedback, the 24-dim observation, the
// ground-truth reward and resets), 64 worlds at 1 and 2 threads, actions uniform in [-1, 1] (the
// tray swings hard and the ball falls off every ~85 steps, so resets and ball drops are included).
// `mujoco_ballbalance_steps` (built when libmujoco-dev is installed): benchmarks/ballbalance_mujoco.xml,
// the same morphology, masses, limits, knee gains, feet held by connect constraints and ball, with
// the same actions integrated into the knee targets the same way and the same reset rule (ball
// below 0.15 m or 500 steps, ball dropped as the task drops it); physics only. MuJoCo 2.2.2's
// position actuator is an explicit spring that diverges at 0.005 s on this loop, so the peer steps
// 4 x 0.0025 s per control step (the smallest stable multiple). items_per_second = control steps
// per wall second; per_cpu_s = control steps per CPU second of the process (the figure to read
// when the machine is shared). The README's figures were taken on the project's 2-core VM.
#include <elemental/sim/vec_env.hpp>
#include <elemental/util/thread_team.hpp>
#include <tasks/ballbalance/ballbalance.hpp>

#include <benchmark/benchmark.h>

#ifdef ELEMENTAL_HAVE_MUJOCO
#include <mujoco/mujoco.h>
#endif

#include <algorithm>
#include <cstdio>
#include <ctime>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

using namespace elemental;

namespace {

constexpr int num_action_sets = 16;
constexpr int act_dim = 3;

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

void ballbalance_steps(benchmark::State& state) {
    const int n = static_cast<int>(state.range(0));
    vec_env<tasks::ballbalance> env({}, {.num_envs = n, .threads = static_cast<int>(state.range(1)), .seed = 1});
    env.reset();
    const auto actions = random_actions(n);
    std::size_t k = 0;
    const double cpu0 = process_cpu_seconds();
    for (auto _ : state) benchmark::DoNotOptimize(env.step(actions[k++ % actions.size()]).obs.data());
    state.SetItemsProcessed(state.iterations() * n);
    state.counters["per_cpu_s"] = static_cast<double>(state.iterations() * n) / (process_cpu_seconds() - cpu0);
    state.counters["blowups"] = static_cast<double>(env.last().blowups);
}
BENCHMARK(ballbalance_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);

#ifdef ELEMENTAL_HAVE_MUJOCO
/// n mjData over one mjModel, split across a thread team like vec_env's worlds.
class mujoco_ballbalance {
public:
    mujoco_ballbalance(int n, int threads) : n_(n), team_(threads) {
        char err[1000] = "";
        const std::string path = std::string(ELEMENTAL_SOURCE_DIR) + "/benchmarks/ballbalance_mujoco.xml";
        model_ = mj_loadXML(path.c_str(), nullptr, err, sizeof err);
        if (!model_) throw std::runtime_error("mj_loadXML(" + path + "): " + err);
        data_.resize(static_cast<std::size_t>(n));
        steps_.assign(static_cast<std::size_t>(n), 0);
        rngs_.reserve(static_cast<std::size_t>(n));
        for (int i = 0; i < n; ++i) rngs_.emplace_back(derive_seed(1, static_cast<std::uint64_t>(i)));
        team_.run([this](int t) {
            for (int i = begin(t); i < begin(t + 1); ++i) {
                data_[static_cast<std::size_t>(i)] = mj_makeData(model_);
                reset(i);
            }
        });
    }
    ~mujoco_ballbalance() {
        for (auto* d : data_) mj_deleteData(d);
        mj_deleteModel(model_);
    }
    mujoco_ballbalance(const mujoco_ballbalance&) = delete;
    mujoco_ballbalance& operator=(const mujoco_ballbalance&) = delete;

    void step(const Eigen::MatrixXf& actions) {
        team_.run([&](int t) {
            const double lo = -70 * M_PI / 180, hi = 90 * M_PI / 180;
            for (int i = begin(t); i < begin(t + 1); ++i) {
                mjData* d = data_[static_cast<std::size_t>(i)];
                for (int j = 0; j < act_dim; ++j) d->ctrl[j] = std::clamp(d->ctrl[j] + 0.2 * actions(j, i), lo, hi);
                for (int s = 0; s < 4; ++s) mj_step(model_, d);
                const double ball_z = d->qpos[model_->nq - 5];
                if (ball_z < 0.15 || ++steps_[static_cast<std::size_t>(i)] >= 499) reset(i);
            }
        });
    }

private:
    int begin(int t) const { return static_cast<int>(static_cast<long long>(n_) * t / team_.size()); }
    void reset(int i) {
        mjData* d = data_[static_cast<std::size_t>(i)];
        mj_resetData(model_, d);
        rng& g = rngs_[static_cast<std::size_t>(i)];
        // The ball as tasks/ballbalance drops it (free joint of the last body: qpos x y z, qvel x y z).
        const double dist = uniform(g, 0.001f, 0.5f), heading = uniform(g, 0.0f, static_cast<float>(2 * M_PI));
        const double h = uniform(g, 1.0f, 2.0f), speed = (dist - 0.001) / 0.499 * uniform(g, 0.0f, 5.0f);
        double* q = d->qpos + model_->nq - 7;
        double* v = d->qvel + model_->nv - 6;
        q[0] = dist * std::cos(heading);
        q[1] = dist * std::sin(heading);
        q[2] = h;
        v[0] = -speed * std::cos(heading);
        v[1] = -speed * std::sin(heading);
        v[2] = -5.0;
        steps_[static_cast<std::size_t>(i)] = 0;
    }

    int n_;
    thread_team team_;
    mjModel* model_ = nullptr;
    std::vector<mjData*> data_;
    std::vector<int> steps_;
    std::vector<rng> rngs_;
};

void mujoco_ballbalance_steps(benchmark::State& state) {
    const int n = static_cast<int>(state.range(0));
    mujoco_ballbalance sim(n, static_cast<int>(state.range(1)));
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
BENCHMARK(mujoco_ballbalance_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);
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
            const auto b = rate_.find("ballbalance_steps" + args), m = rate_.find("mujoco_ballbalance_steps" + args);
            if (b == rate_.end() || m == rate_.end()) continue;
            const double bc = cpu_rate_.at(b->first), mc = cpu_rate_.at(m->first);
            std::printf("ballbalance, 64 worlds, %d thread%s: Bullet %.0f control steps/s, MuJoCo %.0f, Bullet / MuJoCo = "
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
