// Your own task in your own code: a World class (a 2-D puck driven to a goal), demonstrations
// from your own controller, and one call that runs ELEMENTAL on them (README, "Add your own
// task"; CI runs it): ./build/custom_task --out runs/point_mass
#include <elemental/run/methods.hpp>
#include <elemental/sim/bullet_world.hpp>
#include <elemental/sim/source_cut.hpp>

#include <CLI/CLI.hpp>

namespace user {
using namespace elemental;

/// A puck on two prismatic joints, force = 5 N x action minus viscous friction; goal (1, 0.5).
class point_mass {
public:
    struct config {
        double goal_x = 1.0, goal_y = 0.5, max_force = 5.0, damping = 0.5;
        static config from_json(const json& j) {
            config c;  // every constant from the task's config, range-checked, reference values as defaults
            config_reader r(j, "task");
            c.goal_x = r.number("goal_x", c.goal_x, -10.0, 10.0), c.goal_y = r.number("goal_y", c.goal_y, -10.0, 10.0);
            return r.finish(), c;
        }
    };
    static task_spec make_spec(const config&) {
        task_spec s;
        s.name = "point_mass";
        s.description = "to move the puck to the goal and stop there";
        s.obs_dim = 6;
        s.act_dim = 2;
        s.max_episode_length = 100;
        s.control_dt = 1.0 / 30.0;
        s.substeps = 2;
        s.layout = {{"position", 0, 2, "puck x, y (m)"}, {"velocity", 2, 4, "puck velocity x, y (m/s)"},
                    {"to_goal", 4, 6, "goal minus position, x and y (m)"}};
        s.success = success_kind::mean_per_step;
        s.success_name = "minus the distance to the goal (m)";
        return s;
    }
    static std::string_view observation_source() { return cut_marked_source_once(__FILE__); }
    point_mass(const config& c, const task_spec&) : cfg_(c) {
        body_ = world_.add(std::make_unique<btMultiBody>(2, 0.0, btVector3(0, 0, 0), true, false));
        const btVector3 inertia(0.004, 0.004, 0.004), z(0, 0, 0);
        body_->setupPrismatic(0, 0.05, inertia, -1, btQuaternion::getIdentity(), btVector3(1, 0, 0), btVector3(0, 0, 0.05), z, true);
        body_->setupPrismatic(1, 1.0, inertia, 0, btQuaternion::getIdentity(), btVector3(0, 1, 0), z, z, true);
        body_->finalizeMultiDof();
        body_->setCanSleep(false);
        world_.add_collider(body_, 1, world_.own(std::make_unique<btSphereShape>(0.05)), 1, 0);  // drawn, never collides
    }
    void reset(rng& g) {
        for (int j = 0; j < 2; ++j) body_->setJointPos(j, uniform(g, -0.2f, 0.2f));
        for (int j = 0; j < 2; ++j) body_->setJointVel(j, 0.0);
    }
    void step(const float* a) {
        for (int k = 0; k < 2; ++k) {
            body_->clearForcesAndTorques();
            for (int j = 0; j < 2; ++j) body_->addJointTorque(j, cfg_.max_force * a[j] - cfg_.damping * body_->getJointVel(j));
            world_.step_articulated(1.0 / 60.0);
        }
    }
    // <elemental:observation>
    // obs_buf[0..1] = puck position x, y (m); obs_buf[2..3] = velocity (m/s); obs_buf[4..5] = goal - position (m)
    void observe(float* obs_buf) const {
        const double x = body_->getJointPos(0), y = body_->getJointPos(1);
        const double v[6] = {x, y, body_->getJointVel(0), body_->getJointVel(1), cfg_.goal_x - x, cfg_.goal_y - y};
        for (int i = 0; i < 6; ++i) obs_buf[i] = static_cast<float>(v[i]);
    }
    // </elemental:observation>
    bool evaluate(const float* obs, const float*, float& reward, float& success) const {
        reward = success = -std::hypot(obs[4], obs[5]);
        return reward < -5.0f;  // wandered off
    }
    [[nodiscard]] const bullet_world& physics() const { return world_; }

private:
    config cfg_;
    bullet_world world_;
    btMultiBody* body_ = nullptr;
};
} // namespace user

int main(int argc, char** argv) try {
    using namespace elemental;
    CLI::App app{"ELEMENTAL on a user-defined point-mass task (offline feature engineer)"};
    std::string out = "runs/point_mass";
    app.add_option("-o,--out", out, "Run directory");
    CLI11_PARSE(app, argc, argv);
    // Your demonstrations (here a PD controller's), saved in the dataset format; then one call.
    const policy_fn pd = [](const Eigen::MatrixXf& o, Eigen::MatrixXf& a) {
        a = (2.0f * o.bottomRows(2) - 0.8f * o.middleRows(2, 2)).cwiseMax(-1.0f).cwiseMin(1.0f);
    };
    save_demos(out + "_demos", rollout_demos<user::point_mass>({}, pd, rollout_options{}));
    run_request q;
    q.run.task = "point_mass";
    q.run.demos = out + "_demos";
    q.loop = {{"iterations", 2}, {"samples", 2}, {"irl_iterations", 3}, {"policy_epochs", 40}, {"train_envs", 256}, {"eval_envs", 16}};
    const json cfg = resolve_run_config(q);
    open_run(out, cfg);  // a new run, or the same one resumed
    const run_summary s = run_method<user::point_mass>(out, cfg);
    std::cout << run_dir(out).read("summary.md") << "run directory: " << out << "\n";
    return s.best ? 0 : 1;
} catch (const elemental::error& e) {
    return std::cerr << "custom_task: " << e.what() << "\n", 2;
}
