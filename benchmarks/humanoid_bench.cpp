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
#include "step_bench.hpp"

#include <tasks/humanoid/humanoid.hpp>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <array>
#include <memory>
#include <string>
#include <vector>

using namespace elemental;
using namespace elemental::bench;
namespace hm = elemental::tasks::humanoid_model;

namespace {

constexpr int act_dim = 21;
constexpr const char* debian_humanoid = "/usr/share/mujoco/model/humanoid/humanoid.xml";

void run_humanoid(benchmark::State& state, const tasks::humanoid_config& cfg) {
    const int n = static_cast<int>(state.range(0));
    const int threads = static_cast<int>(state.range(1));
    vec_env<tasks::humanoid> env(cfg, {.num_envs = n, .threads = threads, .seed = 1});
    env.reset();
    std::int64_t resets = 0;
    time_steps(state, n, act_dim, [&](const Eigen::MatrixXf& a) {
        const auto& b = env.step(a);
        for (int i = 0; i < n; ++i) resets += b.done[static_cast<std::size_t>(i)];
    });
    state.counters["blowups"] = static_cast<double>(env.last().blowups);
    state.counters["steps_per_episode"] = resets ? static_cast<double>(state.iterations() * n) / static_cast<double>(resets) : 0.0;
}
void humanoid_steps(benchmark::State& state) { run_humanoid(state, {}); }
BENCHMARK(humanoid_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);

/// `task.sparse_solve` false: Bullet's own solver iterations over every degree of freedom of each
/// row (the same numbers; #20's before/after).
void humanoid_dense_solve_steps(benchmark::State& state) {
    tasks::humanoid_config cfg;
    cfg.physics.sparse_solve = false;
    run_humanoid(state, cfg);
}
BENCHMARK(humanoid_dense_solve_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);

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

/// The peer: Debian's humanoid (with nv_humanoid's numbers, or as shipped), the actions as motor
/// controls in the task's DOF order, two steps per control step, the task's reset rule.
class mujoco_humanoid {
public:
    mujoco_humanoid(int n, int threads, bool nv_numbers) : pool_(model(nv_numbers), n, threads) {
        const mjModel* m = pool_.model();
        for (int a = 0; a < m->nu; ++a) {
            // Action column of the actuator's joint (DOF order = file order after the free joint).
            dof_of_actuator_.push_back(m->jnt_dofadr[m->actuator_trnid[2 * a]] - 6);
        }
        pool_.for_each_world([this](int i) { reset(i); });
    }

    void step(const Eigen::MatrixXf& actions) {
        const mjModel* m = pool_.model();
        pool_.for_each_world([&](int i) {
            mjData* d = pool_.data(i);
            for (int a = 0; a < m->nu; ++a) d->ctrl[a] = actions(dof_of_actuator_[static_cast<std::size_t>(a)], i);
            mj_step(m, d);
            mj_step(m, d);
            if (d->qpos[2] < 0.8 || ++pool_.steps(i) >= 999) {
                reset(i);
                ++resets_;
            }
        });
    }
    [[nodiscard]] long long resets() const { return resets_.load(); }

private:
    static mjModel* model(bool nv_numbers) {
        mjModel* m = load_debian_humanoid();
        if (nv_numbers) apply_nv_humanoid(m);
        return m;
    }
    void reset(int i) {
        const mjModel* m = pool_.model();
        mjData* d = pool_.data(i);
        rng& g = pool_.rng_of(i);
        mj_resetData(m, d);
        d->qpos[2] = 1.34;
        for (int j = 1; j < m->njnt; ++j) {
            const int q = m->jnt_qposadr[j], v = m->jnt_dofadr[j];
            d->qpos[q] = std::clamp(static_cast<double>(uniform(g, -0.2f, 0.2f)), m->jnt_range[2 * j], m->jnt_range[2 * j + 1]);
            d->qvel[v] = uniform(g, -0.1f, 0.1f);
        }
        pool_.steps(i) = 0;
    }

    mujoco_pool pool_;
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
    time_steps(state, n, act_dim, [&](const Eigen::MatrixXf& a) { sim.step(a); });
    state.counters["steps_per_episode"] =
        sim.resets() ? static_cast<double>(state.iterations() * n) / static_cast<double>(sim.resets()) : 0.0;
}
void mujoco_humanoid_steps(benchmark::State& state) { run_mujoco(state, true); }
void mujoco_debian_humanoid_steps(benchmark::State& state) { run_mujoco(state, false); }
BENCHMARK(mujoco_humanoid_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(mujoco_debian_humanoid_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->UseRealTime()->Unit(benchmark::kMillisecond);
#endif

} // namespace

int main(int argc, char** argv) {
    ratio_reporter reporter("humanoid", "humanoid_steps", "mujoco_humanoid_steps");
    return run_benchmarks(argc, argv, reporter, [] {
#ifdef ELEMENTAL_HAVE_MUJOCO
        if (std::filesystem::exists(debian_humanoid)) cross_check();
        else std::printf("%s not installed (libmujoco-samples): no MuJoCo peer\n", debian_humanoid);
#endif
    });
}
