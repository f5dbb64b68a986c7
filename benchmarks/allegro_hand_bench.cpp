// AllegroHand stepping throughput.
//
// `allegro_hand_steps`: control steps per second of the vectorised AllegroHand
// (tasks/allegro_hand/allegro_hand.hpp: Bullet Featherstone, a fixed palm and 16 revolute links,
// 4 physics steps of 1/120 s per 1/30 s control step at the task's solver iterations over the 16
// implicit drives, the speculative joint limits and the cube's contacts with the finger boxes; the
// 88-dim full_state observation, the ground-truth reward, goal resampling and resets), 64 worlds
// at 1 and 2 threads, 16 sets of actions uniform in [-1, 1] applied in turn (random targets drop
// the cube off the hand every ~55 steps, so resets are frequent and included). `allegro_hand_steps_10_iterations`:
// the same at 10 solver iterations instead of 20, to show what the iterations cost.
// `mujoco_allegro_hand_steps` (built when libmujoco-dev is installed): MuJoCo 2.2.2 on the same
// model, its MJCF generated here from the task's own numbers (tasks/allegro_hand's allegro_model:
// the palm fixed at the same pose with its and the mount's boxes, the 16 links with the URDF's
// origins, rpy, full inertia tensors, limits and the same collision boxes, joint damping 0.1 and
// armature 0.001, a position actuator kp 3 with force range +-0.5 per joint, the cube a free
// 6.5 cm box at density 400, friction 1, no self-collision in the hand, gravity cancelled on the
// hand links by an applied force, the default Newton solver at 20 iterations), stepped 4 x
// 1/120 s per control step with the same targets scale(a, lower, upper) and the same reset rule
// (the cube 0.24 m from the goal position, or 600 steps) and reset ranges; physics only (no
// observation or reward), so the comparison is conservative for Bullet. MuJoCo differs where its
// model must: `balanceinertia` (the URDF's link_1 tensor violates the triangle inequality), its
// joint damper acts outside the actuator's force cap, its contacts are soft, and it has no joint
// velocity limit; its cube stays on the hand longer under random targets (resets_per_step).
// items_per_second = control steps per wall second; per_cpu_s = control steps per CPU second of
// the process (the figure to read when the machine is shared); resets_per_step = episodes ended
// per control step and world. The README's figures were taken on the project's 2-core VM while
// other jobs ran.
#include <elemental/sim/vec_env.hpp>
#include <tasks/allegro_hand/allegro_hand.hpp>

#include <benchmark/benchmark.h>

#ifdef ELEMENTAL_HAVE_MUJOCO
#include <elemental/util/thread_team.hpp>
#include <mujoco/mujoco.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <unistd.h>
#endif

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
/// `task.lean_rows` false: Bullet's own setup of the limit and drive rows (the same numbers; #20's before/after).
void allegro_hand_bullet_rows_steps(benchmark::State& state) {
    tasks::allegro_hand::config c;
    c.lean_rows = false;
    run(state, c);
}
/// `task.sparse_solve` false: Bullet's own solver iterations over every degree of freedom of each
/// row (the same numbers; #20's before/after).
void allegro_hand_dense_solve_steps(benchmark::State& state) {
    tasks::allegro_hand::config c;
    c.physics.sparse_solve = false;
    run(state, c);
}
void allegro_hand_steps_10_iterations(benchmark::State& state) {
    tasks::allegro_hand::config c;
    c.physics.solver_iterations = 10;
    run(state, c);
}

#ifdef ELEMENTAL_HAVE_MUJOCO
namespace am = elemental::tasks::allegro_model;

std::string vec3(const Eigen::Vector3d& v) {
    std::ostringstream o;
    o.precision(9);
    o << v.x() << " " << v.y() << " " << v.z();
    return o.str();
}
std::string quat_wxyz(const Eigen::Matrix3d& r) {
    const Eigen::Quaterniond q(r);
    std::ostringstream o;
    o.precision(12);
    o << q.w() << " " << q.x() << " " << q.y() << " " << q.z();
    return o.str();
}
std::string box_geom(const am::box& b, const std::string& cls) {
    const Eigen::Vector3d lo(b.lo[0], b.lo[1], b.lo[2]), hi(b.hi[0], b.hi[1], b.hi[2]);
    return "<geom class=\"" + cls + "\" type=\"box\" pos=\"" + vec3(0.5 * (lo + hi)) + "\" size=\"" + vec3(0.5 * (hi - lo)) + "\"/>";
}

/// The task's model as MJCF (see the file's opening paragraph).
std::string allegro_mjcf() {
    const double pi = tasks::allegro_hand::pi;
    const Eigen::Matrix3d mount_rot = (Eigen::AngleAxisd(pi, Eigen::Vector3d::UnitY()) * Eigen::AngleAxisd(0.47 * pi, Eigen::Vector3d::UnitX()) *
                                       Eigen::AngleAxisd(pi / 4, Eigen::Vector3d::UnitZ()))
                                          .toRotationMatrix();
    const Eigen::Matrix3d palm_in_mount = am::rpy_matrix(am::mount_to_palm_rpy);
    const Eigen::Vector3d offset(am::mount_to_palm_xyz[0], am::mount_to_palm_xyz[1], am::mount_to_palm_xyz[2]);
    const Eigen::Vector3d palm_pos = Eigen::Vector3d(0, 0, 0.5) + mount_rot * offset;
    const Eigen::Vector3d mount_center(0, 0, 0.0115);
    std::ostringstream x;
    x.precision(9);
    x << "<mujoco model=\"allegro_hand\"><compiler angle=\"radian\" balanceinertia=\"true\"/>"
      << "<option timestep=\"0.008335\" iterations=\"20\" gravity=\"0 0 -9.81\"/>"
      << "<default><geom friction=\"1 0.005 0.0001\"/>"
      << "<default class=\"hand\"><geom contype=\"1\" conaffinity=\"0\"/></default></default><worldbody>"
      << "<geom type=\"plane\" size=\"1 1 0.1\" contype=\"1\" conaffinity=\"0\"/>"
      << "<body name=\"palm\" pos=\"" << vec3(palm_pos) << "\" quat=\"" << quat_wxyz(mount_rot * palm_in_mount) << "\">"
      << box_geom(am::palm_box, "hand") << "<geom class=\"hand\" type=\"box\" pos=\""
      << vec3(palm_in_mount.transpose() * (mount_center - offset)) << "\" quat=\"" << quat_wxyz(palm_in_mount.transpose())
      << "\" size=\"0.038 0.038 0.0115\"/>";
    // nested bodies: each finger's chain opens at its joint 0 and closes after its joint 3
    for (int j = 0; j < am::num_dofs; ++j) {
        const am::link& L = am::links[static_cast<std::size_t>(j)];
        x << "<body name=\"" << L.joint << "\" pos=\"" << vec3({L.xyz[0], L.xyz[1], L.xyz[2]}) << "\" quat=\""
          << quat_wxyz(am::rpy_matrix(L.rpy)) << "\"><inertial pos=\"0 0 0\" mass=\"" << L.mass << "\" fullinertia=\""
          << L.inertia[0] << " " << L.inertia[1] << " " << L.inertia[2] << " " << L.inertia[3] << " " << L.inertia[4] << " "
          << L.inertia[5] << "\"/><joint name=\"" << L.joint << "\" type=\"hinge\" axis=\"0 0 1\" limited=\"true\" range=\""
          << L.lower << " " << L.upper << "\" damping=\"0.1\" armature=\"0.001\"/>" << box_geom(L.boxes[0], "hand");
        if (L.boxes[1].hi[0] > L.boxes[1].lo[0]) x << box_geom(L.boxes[1], "hand");
        if (j % 4 == 3) x << "</body></body></body></body>";
    }
    x << "</body><body name=\"cube\" pos=\"0 -0.2 0.56\"><freejoint/><geom type=\"box\" size=\"0.0325 0.0325 0.0325\" "
         "density=\"400\" contype=\"2\" conaffinity=\"1\"/></body></worldbody><actuator>";
    for (int j = 0; j < am::num_dofs; ++j) {
        const am::link& L = am::links[static_cast<std::size_t>(j)];
        x << "<position joint=\"" << L.joint << "\" kp=\"3\" forcelimited=\"true\" forcerange=\"-0.5 0.5\" ctrllimited=\"true\" ctrlrange=\""
          << L.lower << " " << L.upper << "\"/>";
    }
    x << "</actuator></mujoco>";
    return x.str();
}

mjModel* load_allegro_mjcf() {
    const std::string path = "/tmp/elemental_allegro_hand_" + std::to_string(::getpid()) + ".xml";
    std::ofstream(path) << allegro_mjcf();
    char err[1000] = "";
    mjModel* m = mj_loadXML(path.c_str(), nullptr, err, sizeof err);
    std::remove(path.c_str());
    if (!m) throw std::runtime_error(std::string("mj_loadXML(allegro_hand): ") + err);
    return m;
}

/// n mjData over one mjModel, split across a thread team like vec_env's worlds.
class mujoco_allegro {
public:
    mujoco_allegro(int n, int threads) : n_(n), team_(threads) {
        model_ = load_allegro_mjcf();
        cube_ = mj_name2id(model_, mjOBJ_BODY, "cube");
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
    ~mujoco_allegro() {
        for (auto* d : data_) mj_deleteData(d);
        mj_deleteModel(model_);
    }
    mujoco_allegro(const mujoco_allegro&) = delete;
    mujoco_allegro& operator=(const mujoco_allegro&) = delete;

    void step(const Eigen::MatrixXf& actions) {
        team_.run([&](int t) {
            for (int i = begin(t); i < begin(t + 1); ++i) {
                mjData* d = data_[static_cast<std::size_t>(i)];
                for (int j = 0; j < am::num_dofs; ++j) {
                    const double lo = tasks::allegro_hand::lower(j), hi = tasks::allegro_hand::upper(j);
                    d->ctrl[j] = lo + 0.5 * (static_cast<double>(actions(j, i)) + 1.0) * (hi - lo);
                }
                for (int k = 0; k < 4; ++k) mj_step(model_, d);
                const double* p = d->xpos + 3 * cube_;
                const double dist = std::sqrt(p[0] * p[0] + (p[1] + 0.2) * (p[1] + 0.2) + (p[2] - 0.52) * (p[2] - 0.52));
                if (dist >= 0.24 || ++steps_[static_cast<std::size_t>(i)] >= 599) {
                    reset(i);
                    ++resets_;
                }
            }
        });
    }
    [[nodiscard]] long long resets() const { return resets_.load(); }
    [[nodiscard]] double cube_height(int i) const { return data_[static_cast<std::size_t>(i)]->xpos[3 * cube_ + 2]; }

private:
    int begin(int t) const { return static_cast<int>(static_cast<long long>(n_) * t / team_.size()); }
    void reset(int i) {
        mjData* d = data_[static_cast<std::size_t>(i)];
        rng& g = rngs_[static_cast<std::size_t>(i)];
        mj_resetData(model_, d);
        for (int j = 0; j < am::num_dofs; ++j) {
            const double lo = tasks::allegro_hand::lower(j), hi = tasks::allegro_hand::upper(j);
            d->qpos[j] = std::clamp(0.2 * (lo + (hi - lo) * uniform(g, 0.0f, 1.0f)), lo, hi);
            d->ctrl[j] = d->qpos[j];
        }
        const btQuaternion r = tasks::allegro_hand::randomize_rotation(uniform(g, -1, 1), uniform(g, -1, 1));
        double* q = d->qpos + am::num_dofs; // the cube's free joint: x y z, qw qx qy qz
        q[0] = uniform(g, -0.01f, 0.01f);
        q[1] = -0.2 + uniform(g, -0.01f, 0.01f);
        q[2] = 0.56 + uniform(g, -0.01f, 0.01f);
        q[3] = r.w();
        q[4] = r.x();
        q[5] = r.y();
        q[6] = r.z();
        // the hand's disable_gravity: an upward force m g at each link's centre of mass
        for (int b = 0; b < model_->nbody; ++b)
            if (b != cube_) d->xfrc_applied[6 * b + 2] = -model_->opt.gravity[2] * model_->body_mass[b];
        mj_forward(model_, d);
        steps_[static_cast<std::size_t>(i)] = 0;
    }

    int n_;
    thread_team team_;
    mjModel* model_ = nullptr;
    int cube_ = -1;
    std::vector<mjData*> data_;
    std::vector<int> steps_;
    std::vector<rng> rngs_;
    std::atomic<long long> resets_{0};
};

void mujoco_allegro_hand_steps(benchmark::State& state) {
    const int n = static_cast<int>(state.range(0));
    mujoco_allegro sim(n, static_cast<int>(state.range(1)));
    const auto actions = random_actions(n);
    std::size_t k = 0;
    const double cpu0 = process_cpu_seconds();
    for (auto _ : state) {
        sim.step(actions[k++ % actions.size()]);
        benchmark::ClobberMemory();
    }
    state.SetItemsProcessed(state.iterations() * n);
    state.counters["per_cpu_s"] = static_cast<double>(state.iterations() * n) / (process_cpu_seconds() - cpu0);
    state.counters["resets_per_step"] = static_cast<double>(sim.resets()) / static_cast<double>(state.iterations() * n);
}
#endif

} // namespace

BENCHMARK(allegro_hand_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(allegro_hand_bullet_rows_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(allegro_hand_dense_solve_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(allegro_hand_steps_10_iterations)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);

#ifdef ELEMENTAL_HAVE_MUJOCO
BENCHMARK(mujoco_allegro_hand_steps)->ArgNames({"worlds", "threads"})->Args({64, 1})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);
#endif

BENCHMARK_MAIN();
