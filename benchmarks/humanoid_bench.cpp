// Humanoid stepping throughput, MuJoCo on the same humanoid as a peer, and a cross-check of our
// model against Debian's humanoid.xml.
//
// `humanoid_steps`: control steps per second of the vectorised Humanoid (tasks/humanoid/humanoid.hpp:
// Bullet Featherstone, 13 rigid parts on 21 hinges, 2 physics substeps of 8.3 ms per 0.0166 s
// control step, speculative joint limits, implicit passive springs/dampers, self-collision, foot
// sensors, the 108-dim observation, the ground-truth reward and resets included), 64 worlds at 1
// and 2 threads, actions uniform in [-1, 1] (the humanoid falls within ~0.5 s and resets, which
// exercises contacts and limits more than a trained gait does).
// `mujoco_humanoid_steps` (built when libmujoco-dev is installed; needs libmujoco-samples, see
// scripts/install-bench-deps.sh): Debian's model/humanoid/humanoid.xml (same bodies, geoms, anchors
// and axes as nv_humanoid) with nv_humanoid's numbers written into the loaded mjModel: gears,
// joint ranges, stiffness, damping, armature, the ankle_x anchor (Debian 0.04, nv 0.08), geom
// friction 1.0 and a timestep of 0.0083 s (robots.md 4.6); the 0.23 deg waist and pelvis tilts are
// not applied. Stepped the same way (mj_step twice per control step) with the same actions, the
// same start (torso at 1.34 m, joints U(-0.2, 0.2), velocities U(-0.1, 0.1)) and reset rule
// (torso below 0.8 m or 1000 steps); physics only, so the comparison is conservative for Bullet.
// `mujoco_debian_humanoid_steps`: the same with Debian's file as it is (its weaker gears, its
// timestep 0.005 s, still stepped twice per control step), for scale.
// Before the runs the program prints the cross-check: the 16 body masses of Debian's compiled
// model against ours from the geoms, and every joint whose range, stiffness, damping, armature,
// anchor, axis or gear differs from nv_humanoid's (robots.md 4.6 lists the expected ones), and the
// largest distance between our body origins and MuJoCo's at 20 random joint configurations.
// items_per_second = control steps per wall second; per_cpu_s = control steps per CPU second of
// the process (the rate of one busy core, the figure to read when the machine is shared).
#include <elemental/sim/vec_env.hpp>
#include <elemental/util/thread_team.hpp>
#include <tasks/humanoid/humanoid.hpp>

#include <benchmark/benchmark.h>

#ifdef ELEMENTAL_HAVE_MUJOCO
#include <mujoco/mujoco.h>
#endif

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <array>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

using namespace elemental;
namespace hm = elemental::tasks::humanoid_model;

namespace {

constexpr int num_action_sets = 16;
constexpr int act_dim = 21;
constexpr const char* debian_humanoid = "/usr/share/mujoco/model/humanoid/humanoid.xml";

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

void humanoid_steps(benchmark::State& state) {
    const int n = static_cast<int>(state.range(0));
    const int threads = static_cast<int>(state.range(1));
    vec_env<tasks::humanoid> env({}, {.num_envs = n, .threads = threads, .seed = 1});
    env.reset();
    const auto actions = random_actions(n);
    std::size_t k = 0;
    std::int64_t resets = 0;
    const double cpu0 = process_cpu_seconds();
    for (auto _ : state) {
        const auto& b = env.step(actions[k++ % actions.size()]);
        for (int i = 0; i < n; ++i) resets += b.done[static_cast<std::size_t>(i)];
    }
    state.SetItemsProcessed(state.iterations() * n);
    state.counters["per_cpu_s"] = static_cast<double>(state.iterations() * n) / (process_cpu_seconds() - cpu0);
    state.counters["blowups"] = static_cast<double>(env.last().blowups);
    state.counters["steps_per_episode"] = resets ? static_cast<double>(state.iterations() * n) / static_cast<double>(resets) : 0.0;
}
BENCHMARK(humanoid_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);

#ifdef ELEMENTAL_HAVE_MUJOCO
mjModel* load_debian_humanoid() {
    char err[1000] = "";
    mjModel* m = mj_loadXML(debian_humanoid, nullptr, err, sizeof err);
    if (!m) throw std::runtime_error(std::string("mj_loadXML(") + debian_humanoid + "): " + err + " (apt install libmujoco-samples)");
    return m;
}

/// Writes nv_humanoid's joint, motor and contact numbers into Debian's compiled humanoid.
void apply_nv_humanoid(mjModel* m) {
    const double deg = M_PI / 180.0;
    for (const auto& jt : hm::joints) {
        const int id = mj_name2id(m, mjOBJ_JOINT, jt.name);
        if (id < 0) throw std::runtime_error(std::string("Debian's humanoid has no joint ") + jt.name);
        // Same line, possibly the opposite direction (the left shoulders): flip the range with it.
        Eigen::Vector3d axis_nv = hm::vec(jt.axis).normalized();
        const Eigen::Vector3d axis_deb(m->jnt_axis[3 * id], m->jnt_axis[3 * id + 1], m->jnt_axis[3 * id + 2]);
        const double sign = axis_nv.dot(axis_deb) < 0 ? -1.0 : 1.0;
        m->jnt_range[2 * id] = sign > 0 ? jt.lower_deg * deg : -jt.upper_deg * deg;
        m->jnt_range[2 * id + 1] = sign > 0 ? jt.upper_deg * deg : -jt.lower_deg * deg;
        m->jnt_stiffness[id] = jt.stiffness;
        const int dof = m->jnt_dofadr[id];
        m->dof_damping[dof] = jt.damping;
        m->dof_armature[dof] = jt.armature;
        for (int k = 0; k < 3; ++k) m->jnt_pos[3 * id + k] = jt.anchor[static_cast<std::size_t>(k)];
    }
    for (int a = 0; a < m->nu; ++a) {
        const int j = m->actuator_trnid[2 * a];
        for (const auto& jt : hm::joints)
            if (mj_name2id(m, mjOBJ_JOINT, jt.name) == j) m->actuator_gear[6 * a] = jt.gear;
    }
    for (int g = 0; g < m->ngeom; ++g) m->geom_friction[3 * g] = 1.0;
    m->opt.timestep = 0.0166 / 2;
}

/// Prints Debian's humanoid against ours: body masses, and every joint number that differs.
void cross_check() {
    mjModel* m = load_debian_humanoid();
    std::printf("cross-check against %s (MuJoCo %s):\n", debian_humanoid, mj_versionString());
    double ours_total = 0, deb_total = 0, worst = 0;
    for (int b = 0; b < 16; ++b) {
        const int id = mj_name2id(m, mjOBJ_BODY, hm::bodies[static_cast<std::size_t>(b)].name);
        const double ours = hm::mjcf_body_inertia(b).mass, deb = id >= 0 ? m->body_mass[id] : NAN;
        ours_total += ours;
        deb_total += deb;
        worst = std::max(worst, std::abs(ours - deb) / ours);
        std::printf("  body %-16s ours %.4f kg  Debian %.4f kg\n", hm::bodies[static_cast<std::size_t>(b)].name, ours, deb);
    }
    std::printf("  total: ours %.4f kg, Debian %.4f kg, largest body difference %.2g (relative)\n", ours_total, deb_total, worst);
    const double deg = 180.0 / M_PI;
    for (const auto& jt : hm::joints) {
        const int id = mj_name2id(m, mjOBJ_JOINT, jt.name);
        const int dof = m->jnt_dofadr[id];
        const Eigen::Vector3d axis_nv = hm::vec(jt.axis).normalized();
        const Eigen::Vector3d axis_deb(m->jnt_axis[3 * id], m->jnt_axis[3 * id + 1], m->jnt_axis[3 * id + 2]);
        double gear = NAN;
        for (int a = 0; a < m->nu; ++a)
            if (m->actuator_trnid[2 * a] == id) gear = m->actuator_gear[6 * a];
        std::string diff;
        auto note = [&](const char* what, double nv, double debian) {
            if (std::abs(nv - debian) > 1e-6) {
                char buf[128];
                std::snprintf(buf, sizeof buf, " %s %g/%g", what, nv, debian);
                diff += buf;
            }
        };
        note("lower_deg", jt.lower_deg, m->jnt_range[2 * id] * deg);
        note("upper_deg", jt.upper_deg, m->jnt_range[2 * id + 1] * deg);
        note("stiffness", jt.stiffness, m->jnt_stiffness[id]);
        note("damping", jt.damping, m->dof_damping[dof]);
        note("armature", jt.armature, m->dof_armature[dof]);
        note("anchor_z", jt.anchor[2], m->jnt_pos[3 * id + 2]);
        note("axis_dot", 1.0, axis_nv.dot(axis_deb));
        note("gear", jt.gear, gear);
        std::printf("  joint %-16s %s\n", jt.name, diff.empty() ? "same" : ("nv/Debian:" + diff).c_str());
    }
    // Kinematics: the same joint angles in both models put every body origin in the same place
    // (this checks the hinge order, axes, signs and anchors of our chain against MuJoCo's). The
    // MJCF's 0.23 deg waist and pelvis tilts, which Debian's file lacks, move the legs by a few mm.
    apply_nv_humanoid(m);
    mjData* d = mj_makeData(m);
    const tasks::humanoid_config cfg;
    tasks::humanoid w(cfg, tasks::humanoid::make_spec(cfg));
    rng g(11);
    double worst_body = 0;
    const char* worst_name = "";
    for (int trial = 0; trial < 20; ++trial) {
        std::array<double, 21> q{};
        mj_resetData(m, d);
        d->qpos[2] = 1.34;
        for (int j = 0; j < 21; ++j) {
            const auto& jt = hm::joints[static_cast<std::size_t>(j)];
            q[j] = uniform(g, static_cast<float>(jt.lower_deg), static_cast<float>(jt.upper_deg)) * M_PI / 180.0;
            const int id = mj_name2id(m, mjOBJ_JOINT, jt.name);
            const Eigen::Vector3d axis_deb(m->jnt_axis[3 * id], m->jnt_axis[3 * id + 1], m->jnt_axis[3 * id + 2]);
            d->qpos[m->jnt_qposadr[id]] = hm::vec(jt.axis).normalized().dot(axis_deb) < 0 ? -q[j] : q[j];
        }
        mj_kinematics(m, d);
        w.set_state(btVector3(0, 0, 1.34), btQuaternion::getIdentity(), q);
        for (int b = 0; b < 16; ++b) {
            const int id = mj_name2id(m, mjOBJ_BODY, hm::bodies[static_cast<std::size_t>(b)].name);
            const btVector3 ours = w.body_origin(b);
            const double e = (ours - btVector3(d->xpos[3 * id], d->xpos[3 * id + 1], d->xpos[3 * id + 2])).length();
            if (e > worst_body) {
                worst_body = e;
                worst_name = hm::bodies[static_cast<std::size_t>(b)].name;
            }
        }
    }
    std::printf("  kinematics: 20 random joint configurations, largest body-origin distance to MuJoCo's %.2g m (%s)\n",
                worst_body, worst_name);
    mj_deleteData(d);
    mj_deleteModel(m);
}

/// 64 mjData over one mjModel, split across a thread team like vec_env's worlds.
class mujoco_humanoid {
public:
    mujoco_humanoid(int n, int threads, bool nv_numbers) : n_(n), team_(threads) {
        model_ = load_debian_humanoid();
        if (nv_numbers) apply_nv_humanoid(model_);
        for (int a = 0; a < model_->nu; ++a) {
            // Action column of the actuator's joint (DOF order = file order after the free joint).
            dof_of_actuator_.push_back(model_->jnt_dofadr[model_->actuator_trnid[2 * a]] - 6);
        }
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
    ~mujoco_humanoid() {
        for (auto* d : data_) mj_deleteData(d);
        mj_deleteModel(model_);
    }
    mujoco_humanoid(const mujoco_humanoid&) = delete;
    mujoco_humanoid& operator=(const mujoco_humanoid&) = delete;

    void step(const Eigen::MatrixXf& actions) {
        team_.run([&](int t) {
            for (int i = begin(t); i < begin(t + 1); ++i) {
                mjData* d = data_[static_cast<std::size_t>(i)];
                for (int a = 0; a < model_->nu; ++a) d->ctrl[a] = actions(dof_of_actuator_[static_cast<std::size_t>(a)], i);
                mj_step(model_, d);
                mj_step(model_, d);
                if (d->qpos[2] < 0.8 || ++steps_[static_cast<std::size_t>(i)] >= 999) {
                    reset(i);
                    ++resets_;
                }
            }
        });
    }
    [[nodiscard]] long long resets() const { return resets_.load(); }

private:
    int begin(int t) const { return static_cast<int>(static_cast<long long>(n_) * t / team_.size()); }
    void reset(int i) {
        mjData* d = data_[static_cast<std::size_t>(i)];
        rng& g = rngs_[static_cast<std::size_t>(i)];
        mj_resetData(model_, d);
        d->qpos[2] = 1.34;
        for (int j = 1; j < model_->njnt; ++j) {
            const int q = model_->jnt_qposadr[j], v = model_->jnt_dofadr[j];
            d->qpos[q] = std::clamp(static_cast<double>(uniform(g, -0.2f, 0.2f)), model_->jnt_range[2 * j], model_->jnt_range[2 * j + 1]);
            d->qvel[v] = uniform(g, -0.1f, 0.1f);
        }
        steps_[static_cast<std::size_t>(i)] = 0;
    }

    int n_;
    thread_team team_;
    mjModel* model_ = nullptr;
    std::vector<mjData*> data_;
    std::vector<int> steps_;
    std::vector<rng> rngs_;
    std::vector<int> dof_of_actuator_;
    std::atomic<long long> resets_{0};
};

void run_mujoco(benchmark::State& state, bool nv_numbers) {
    if (!std::filesystem::exists(debian_humanoid)) {
        state.SkipWithError("libmujoco-samples is not installed");
        return;
    }
    const int n = static_cast<int>(state.range(0));
    mujoco_humanoid sim(n, static_cast<int>(state.range(1)), nv_numbers);
    const auto actions = random_actions(n);
    std::size_t k = 0;
    const double cpu0 = process_cpu_seconds();
    for (auto _ : state) {
        sim.step(actions[k++ % actions.size()]);
        benchmark::ClobberMemory();
    }
    state.SetItemsProcessed(state.iterations() * n);
    state.counters["per_cpu_s"] = static_cast<double>(state.iterations() * n) / (process_cpu_seconds() - cpu0);
    state.counters["steps_per_episode"] =
        sim.resets() ? static_cast<double>(state.iterations() * n) / static_cast<double>(sim.resets()) : 0.0;
}
void mujoco_humanoid_steps(benchmark::State& state) { run_mujoco(state, true); }
void mujoco_debian_humanoid_steps(benchmark::State& state) { run_mujoco(state, false); }
BENCHMARK(mujoco_humanoid_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(mujoco_debian_humanoid_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->UseRealTime()->Unit(benchmark::kMillisecond);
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
            const auto b = rate_.find("humanoid_steps" + args), m = rate_.find("mujoco_humanoid_steps" + args);
            if (b == rate_.end() || m == rate_.end()) continue;
            const double bc = cpu_rate_.at(b->first), mc = cpu_rate_.at(m->first);
            std::printf("humanoid, 64 worlds, %d thread%s: Bullet %.0f control steps/s, MuJoCo %.0f, Bullet / MuJoCo = %.2f; "
                        "per CPU second: Bullet %.0f, MuJoCo %.0f, ratio %.2f\n",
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
#ifdef ELEMENTAL_HAVE_MUJOCO
    if (std::filesystem::exists(debian_humanoid)) cross_check();
    else std::printf("%s not installed (libmujoco-samples): no MuJoCo peer\n", debian_humanoid);
#endif
    ratio_reporter reporter;
    benchmark::RunSpecifiedBenchmarks(&reporter);
    reporter.print_ratios();
    benchmark::Shutdown();
    return 0;
}
