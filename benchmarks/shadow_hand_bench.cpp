// ShadowHand stepping throughput.
//
// `shadow_hand_steps`: control steps per second of the vectorised ShadowHand with the pen
// (tasks/shadow_hand/shadow_hand.hpp: Bullet Featherstone, a fixed forearm and 24 revolute links,
// 2 physics steps of 1/120 s per 1/60 s control step at the task's 20 solver iterations over the
// 24 implicit drives (20 position drives, 4 dampers on the coupled distal joints), the speculative
// joint limits, the four tendon couplings and the object's contacts with the finger capsules, the
// palm boxes and the forearm cylinder; the 211-dim full_state observation with its fingertip
// contact wrenches, the ground-truth reward, goal resampling and resets), 64 worlds at 1 and 2
// threads, 16 sets of actions uniform in [-1, 1] applied in turn (random targets throw the object
// off the hand, so resets are frequent and included). `shadow_hand_block_steps`: the same with
// object_type "block" (IsaacGymEnvs' 5 cm cube) instead of the pen.
// `mujoco_shadow_hand_steps` (built when libmujoco-dev is installed): MuJoCo 2.2.2 on the same
// model with the pen, its MJCF generated here from the task's own numbers (tasks/shadow_hand's
// shadow_model, which came from the OpenAI hand's MJCF, so this is a close peer: the mount at
// (0, 0, 0.5) turned by euler (pi/2, 0, pi), the forearm as the task's cylinder, the 24 hinge
// bodies with their positions, thbase's tilt, axes, limits, damping, armature, masses, centres of
// mass, isotropic inertias and the same capsules and boxes; the four fixed tendons limited to
// +-0.001 m; 20 position actuators with the task's kp and force range, friction 1, no
// self-collision in the hand, gravity cancelled on the hand bodies by an applied force, the pen a
// free capsule of density 1000, the default Newton solver at 20 iterations), stepped 2 x 1/120 s
// per control step with the same targets scale(a, lower, upper) and the same reset rule (the pen
// 0.24 m from the goal position, or 600 steps) and reset ranges; physics only (no observation or
// reward), so the comparison is conservative for Bullet. MuJoCo differs where its model must: its
// tendon limit is a soft constraint (Bullet's coupling window is a hard one), its joint damper
// acts outside the actuator's force cap, its contacts are soft, it adds the armature to the
// joint-space diagonal only, and it has no joint velocity limit; the forearm is the task's
// cylinder in both, not the MJCF's convex mesh. Its pen leaves the hand more often under random
// targets (resets_per_step), and its default Euler integrator takes the gyroscopic term
// explicitly, so a pen the fingers spun fast about its axis (axial inertia about 1/100 of its
// transverse) now and then tumbles ever faster once it is off the hand, until the reset (the
// implicit integrator avoids that at about 2.3 times the cost).
// items_per_second = control steps per wall second; per_cpu_s = control steps per CPU second of
// the process (the figure to read when the machine is shared; benchmarks/step_bench.hpp);
// resets_per_step = episodes ended per control step and world. After the runs the program prints
// the Bullet / MuJoCo ratio lines (the pen) at 1 and 2 threads. The README's figures were taken on
// the project's 2-core VM while other jobs ran.
#include "step_bench.hpp"

#include <tasks/shadow_hand/shadow_hand.hpp>

#ifdef ELEMENTAL_HAVE_MUJOCO
#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <unistd.h>
#endif

#include <cstdint>
#include <vector>

using namespace elemental;
using namespace elemental::bench;

namespace {

constexpr int act_dim = tasks::shadow_hand::act_dim;

/// vec_env_steps with the episodes ended counted.
void run(benchmark::State& state, const tasks::shadow_hand::config& c) {
    const int n = static_cast<int>(state.range(0));
    vec_env<tasks::shadow_hand> env(c, {.num_envs = n, .threads = static_cast<int>(state.range(1)), .seed = 1});
    env.reset();
    std::int64_t resets = 0;
    time_steps(state, n, act_dim, [&](const Eigen::MatrixXf& a) {
        const auto& b = env.step(a);
        for (auto d : b.done) resets += d;
        benchmark::DoNotOptimize(b.obs.data());
    });
    state.counters["resets_per_step"] = static_cast<double>(resets) / static_cast<double>(state.iterations() * n);
    state.counters["blowups"] = static_cast<double>(env.last().blowups);
}

void shadow_hand_steps(benchmark::State& state) { run(state, {}); }
/// `task.lean_rows` false: Bullet's own setup of the limit and drive rows (the same numbers; #20's before/after).
void shadow_hand_bullet_rows_steps(benchmark::State& state) {
    tasks::shadow_hand::config c;
    c.lean_rows = false;
    run(state, c);
}
/// `task.sparse_solve` false: Bullet's own solver iterations over every degree of freedom of each
/// row (the same numbers; #20's before/after).
void shadow_hand_dense_solve_steps(benchmark::State& state) {
    tasks::shadow_hand::config c;
    c.physics.sparse_solve = false;
    run(state, c);
}
void shadow_hand_block_steps(benchmark::State& state) {
    tasks::shadow_hand::config c;
    c.object_type = "block";
    run(state, c);
}
BENCHMARK(shadow_hand_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(shadow_hand_bullet_rows_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(shadow_hand_dense_solve_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(shadow_hand_block_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);

#ifdef ELEMENTAL_HAVE_MUJOCO
namespace sm = elemental::tasks::shadow_model;

std::string vec3(const std::array<double, 3>& v) {
    std::ostringstream o;
    o.precision(12);
    o << v[0] << " " << v[1] << " " << v[2];
    return o.str();
}
/// A collision geom of the hand in its body's frame (MuJoCo's capsule: size "radius half-length" along local z).
std::string hand_geom(const sm::geom& g) {
    std::ostringstream o;
    o.precision(12);
    switch (g.kind) {
    case sm::geom::capsule_z:
    case sm::geom::capsule_y:
        o << "<geom class=\"hand\" type=\"capsule\" size=\"" << g.size[0] << " " << g.size[1] << "\" pos=\"" << vec3(g.pos) << "\"";
        if (g.kind == sm::geom::capsule_y) o << " quat=\"" << std::sqrt(0.5) << " " << -std::sqrt(0.5) << " 0 0\""; // Rx(-pi/2): z -> y
        o << "/>";
        break;
    case sm::geom::box: o << "<geom class=\"hand\" type=\"box\" size=\"" << vec3(g.size) << "\" pos=\"" << vec3(g.pos) << "\"/>"; break;
    case sm::geom::none: break;
    }
    return o.str();
}
/// Body j and, nested in it, the bodies whose parent it is.
void hand_body(std::ostringstream& x, int j) {
    const sm::body& B = sm::bodies[static_cast<std::size_t>(j)];
    x << "<body name=\"" << B.joint << "\" pos=\"" << vec3(B.pos) << "\"";
    if (B.tilt_y != 0) x << " quat=\"" << std::cos(0.5 * B.tilt_y) << " 0 " << std::sin(0.5 * B.tilt_y) << " 0\"";
    x << "><inertial pos=\"" << vec3(B.com) << "\" mass=\"" << B.mass << "\" diaginertia=\"" << B.inertia << " " << B.inertia << " "
      << B.inertia << "\"/><joint name=\"" << B.joint << "\" type=\"hinge\" axis=\"" << vec3(B.axis) << "\" limited=\"true\" range=\""
      << B.lower << " " << B.upper << "\" damping=\"" << B.damping << "\" armature=\"" << B.armature << "\"/>";
    for (const auto& g : B.geoms) x << hand_geom(g);
    for (int c = 0; c < sm::num_dofs; ++c)
        if (sm::bodies[static_cast<std::size_t>(c)].parent == j) hand_body(x, c);
    x << "</body>";
}

/// The task's model as MJCF (see the file's opening paragraph).
std::string shadow_mjcf() {
    const tasks::shadow_hand::config c;
    const double pi = tasks::shadow_hand::pi;
    const btVector3 start = tasks::shadow_hand::object_start(c);
    std::ostringstream x;
    x.precision(12);
    x << "<mujoco model=\"shadow_hand\"><compiler angle=\"radian\"/>"
      << "<option timestep=\"" << c.control_dt / c.substeps << "\" iterations=\"" << c.physics.solver_iterations
      << "\" gravity=\"0 0 " << c.physics.gravity_z << "\"/>"
      << "<default><geom friction=\"" << c.friction << " 0.005 0.0001\"/>"
      << "<default class=\"hand\"><geom contype=\"1\" conaffinity=\"0\"/></default></default><worldbody>"
      << "<geom type=\"plane\" size=\"1 1 0.1\" contype=\"1\" conaffinity=\"0\"/>"
      << "<body name=\"mount\" pos=\"0 0 0.5\" euler=\"" << 0.5 * pi << " 0 " << pi << "\">"
      << "<body name=\"forearm\" pos=\"" << vec3(sm::forearm_in_mount) << "\"><geom class=\"hand\" type=\"cylinder\" size=\""
      << sm::forearm_radius << " " << sm::forearm_half_length << "\" pos=\"0 " << sm::forearm_center_y << " " << sm::forearm_center_z
      << "\"/>";
    for (int j = 0; j < sm::num_dofs; ++j)
        if (sm::bodies[static_cast<std::size_t>(j)].parent < 0) hand_body(x, j);
    x << "</body></body><body name=\"pen\" pos=\"" << start.x() << " " << start.y() << " " << start.z()
      << "\"><freejoint/><geom type=\"capsule\" size=\"" << c.pen_radius << " " << c.pen_half_length << "\" density=\"" << c.pen_density
      << "\" contype=\"2\" conaffinity=\"1\"/></body></worldbody><tendon>";
    // length 0.00705 q(J0) - 0.00805 q(J1) in [-0.001, 0.001]
    for (const auto& [tip, mid] : sm::couplings)
        x << "<fixed limited=\"true\" range=\"-0.001 0.001\"><joint joint=\"" << sm::bodies[static_cast<std::size_t>(tip)].joint
          << "\" coef=\"0.00705\"/><joint joint=\"" << sm::bodies[static_cast<std::size_t>(mid)].joint << "\" coef=\"-0.00805\"/></fixed>";
    x << "</tendon><actuator>";
    for (const int j : sm::actuated) {
        const sm::body& B = sm::bodies[static_cast<std::size_t>(j)];
        x << "<position joint=\"" << B.joint << "\" kp=\"" << B.kp << "\" forcelimited=\"true\" forcerange=\"" << -B.effort << " "
          << B.effort << "\" ctrllimited=\"true\" ctrlrange=\"" << B.lower << " " << B.upper << "\"/>";
    }
    x << "</actuator></mujoco>";
    return x.str();
}

mjModel* load_shadow_mjcf() {
    const std::string path = "/tmp/elemental_shadow_hand_" + std::to_string(::getpid()) + ".xml";
    std::ofstream(path) << shadow_mjcf();
    char err[1000] = "";
    mjModel* m = mj_loadXML(path.c_str(), nullptr, err, sizeof err);
    std::remove(path.c_str());
    if (!m) throw std::runtime_error(std::string("mj_loadXML(shadow_hand): ") + err);
    return m;
}

/// The peer: the generated model, targets scale(a, lower, upper), two 1/120 s steps per control
/// step, the task's reset rule and ranges.
class mujoco_shadow {
public:
    mujoco_shadow(int n, int threads) : pool_(load_shadow_mjcf(), n, threads) {
        const mjModel* m = pool_.model();
        pen_ = mj_name2id(m, mjOBJ_BODY, "pen");
        pen_qpos_ = m->jnt_qposadr[m->body_jntadr[pen_]];
        for (int j = 0; j < sm::num_dofs; ++j) {
            const int joint = mj_name2id(m, mjOBJ_JOINT, sm::bodies[static_cast<std::size_t>(j)].joint);
            qpos_[static_cast<std::size_t>(j)] = m->jnt_qposadr[joint];
        }
        pool_.for_each_world([this](int i) { reset(i); });
    }

    void step(const Eigen::MatrixXf& actions) {
        const mjModel* m = pool_.model();
        const btVector3 goal = tasks::shadow_hand::goal_position(cfg_);
        pool_.for_each_world([&](int i) {
            mjData* d = pool_.data(i);
            for (int k = 0; k < sm::num_actuators; ++k) {
                const int j = sm::actuated[static_cast<std::size_t>(k)];
                const double lo = tasks::shadow_hand::lower(j), hi = tasks::shadow_hand::upper(j);
                d->ctrl[k] = lo + 0.5 * (static_cast<double>(actions(k, i)) + 1.0) * (hi - lo);
            }
            for (int s = 0; s < cfg_.substeps; ++s) mj_step(m, d);
            const double* p = d->xpos + 3 * pen_;
            const double dx = p[0] - goal.x(), dy = p[1] - goal.y(), dz = p[2] - goal.z();
            if (std::sqrt(dx * dx + dy * dy + dz * dz) >= cfg_.fall_distance || ++pool_.steps(i) >= cfg_.max_episode_length - 1) {
                reset(i);
                ++resets_;
            }
        });
    }
    [[nodiscard]] long long resets() const { return resets_.load(); }

private:
    /// shadow_hand::reset's ranges: joints at 0.2 U(lower, upper), each coupled J0 clamped into its
    /// tendon window, drive targets at the joints; the pen at its start + 0.01 U(-1, 1) per axis,
    /// turned randomize_rotation_pen(r0), at rest.
    void reset(int i) {
        const mjModel* m = pool_.model();
        mjData* d = pool_.data(i);
        rng& g = pool_.rng_of(i);
        mj_resetData(m, d);
        std::array<double, sm::num_dofs> q{};
        for (int j = 0; j < sm::num_dofs; ++j) {
            const double lo = tasks::shadow_hand::lower(j), hi = tasks::shadow_hand::upper(j);
            q[static_cast<std::size_t>(j)] = std::clamp(cfg_.reset_dof_pos_noise * (lo + (hi - lo) * uniform(g, 0.0f, 1.0f)), lo, hi);
        }
        for (const auto& [tip, mid] : sm::couplings) {
            const double c = cfg_.tendon_ratio * q[static_cast<std::size_t>(mid)];
            const double lo = std::max(tasks::shadow_hand::lower(tip), c - cfg_.tendon_slack);
            const double hi = std::min(tasks::shadow_hand::upper(tip), c + cfg_.tendon_slack);
            q[static_cast<std::size_t>(tip)] = std::clamp(q[static_cast<std::size_t>(tip)], lo, hi);
        }
        for (int j = 0; j < sm::num_dofs; ++j) d->qpos[qpos_[static_cast<std::size_t>(j)]] = q[static_cast<std::size_t>(j)];
        for (int k = 0; k < sm::num_actuators; ++k) d->ctrl[k] = q[static_cast<std::size_t>(sm::actuated[static_cast<std::size_t>(k)])];
        const auto n = static_cast<float>(cfg_.reset_position_noise);
        const btVector3 start = tasks::shadow_hand::object_start(cfg_);
        double* p = d->qpos + pen_qpos_; // the pen's free joint: x y z, qw qx qy qz
        p[0] = start.x() + uniform(g, -n, n);
        p[1] = start.y() + uniform(g, -n, n);
        p[2] = start.z() + uniform(g, -n, n);
        const btQuaternion r = tasks::shadow_hand::randomize_rotation_pen(uniform(g, -1.0f, 1.0f));
        p[3] = r.w();
        p[4] = r.x();
        p[5] = r.y();
        p[6] = r.z();
        // the hand's disable_gravity: an upward force m g at each body's centre of mass
        for (int b = 0; b < m->nbody; ++b)
            if (b != pen_) d->xfrc_applied[6 * b + 2] = -m->opt.gravity[2] * m->body_mass[b];
        mj_forward(m, d);
        pool_.steps(i) = 0;
    }

    const tasks::shadow_hand::config cfg_{};
    mujoco_pool pool_;
    int pen_ = -1, pen_qpos_ = -1;
    std::array<int, sm::num_dofs> qpos_{};
    std::atomic<long long> resets_{0};
};

void mujoco_shadow_hand_steps(benchmark::State& state) {
    const int n = static_cast<int>(state.range(0));
    mujoco_shadow sim(n, static_cast<int>(state.range(1)));
    time_steps(state, n, act_dim, [&](const Eigen::MatrixXf& a) { sim.step(a); });
    state.counters["resets_per_step"] = static_cast<double>(sim.resets()) / static_cast<double>(state.iterations() * n);
}
BENCHMARK(mujoco_shadow_hand_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);
#endif

} // namespace

int main(int argc, char** argv) {
    ratio_reporter reporter("shadow_hand", "shadow_hand_steps", "mujoco_shadow_hand_steps");
    return run_benchmarks(argc, argv, reporter);
}
