// Adding your own task: a 2-D point mass in Bullet that must reach a goal, defined here in user
// code (not under tasks/), specialised at compile time into ElementalLoop with the offline
// feature engineer, and run for a small budget. This is the program the README's "Add your own
// task" section walks through; CI builds and runs it.
//
//   ./build/custom_task --out runs/point_mass
//
// A task is one World class (the per-world simulation; vec_env<World> vectorises it):
//   config + make_spec()          names, dimensions, control rate, observation layout
//   observation_source()          the observe() code below, shown to the VLM (cut by markers)
//   World(config, spec)           builds its Bullet world
//   reset(rng&), step(action), observe(obs), evaluate(obs, action, reward, success)
#include <elemental/demo/rollout.hpp>
#include <elemental/features/build.hpp>
#include <elemental/loop/elemental_loop.hpp>
#include <elemental/loop/jit_features.hpp>
#include <elemental/loop/reflector.hpp>
#include <elemental/rl/ppo.hpp>
#include <elemental/sim/bullet_world.hpp>
#include <elemental/sim/source_cut.hpp>
#include <elemental/vlm/offline.hpp>

#include <CLI/CLI.hpp>

#include <iostream>

namespace user {

using namespace elemental;

/// A 0.1 m puck on a plane driven by a force in x and y (two prismatic joints of a multibody),
/// starting near the origin; the goal is (goal_x, goal_y). Ground truth: minus the distance.
class point_mass {
public:
    struct config {
        double goal_x = 1.0, goal_y = 0.5;
        double max_force = 5.0; ///< N per unit action
        double damping = 0.5;   ///< viscous friction coefficient (N s / m)
        int max_episode_length = 100;
        static config from_json(const json& j) {
            config c;
            config_reader r(j, "task");
            c.goal_x = r.number("goal_x", c.goal_x, -10.0, 10.0);
            c.goal_y = r.number("goal_y", c.goal_y, -10.0, 10.0);
            c.max_force = r.number("max_force", c.max_force, 0.0, 100.0);
            c.damping = r.number("damping", c.damping, 0.0, 100.0);
            c.max_episode_length = r.number("max_episode_length", c.max_episode_length, 2, 100000);
            r.finish();
            return c;
        }
    };

    static task_spec make_spec(const config& c) {
        task_spec s;
        s.name = "point_mass";
        s.description = "to move the puck to the goal and stop there";
        s.obs_dim = 6;
        s.act_dim = 2;
        s.max_episode_length = c.max_episode_length;
        s.control_dt = 1.0 / 30.0;
        s.substeps = 2;
        s.layout = {{"position", 0, 2, "puck x, y (m)"},
                    {"velocity", 2, 4, "puck velocity x, y (m/s)"},
                    {"to_goal", 4, 6, "goal minus position, x and y (m)"}};
        s.success = success_kind::mean_per_step;
        s.success_name = "minus the distance to the goal (m)";
        return s;
    }
    static std::string_view observation_source() {
        static const std::string src = cut_marked_source(__FILE__);
        return src;
    }

    point_mass(const config& c, const task_spec& s) : cfg_(c), spec_(s) {
        body_ = world_.add(std::make_unique<btMultiBody>(2, 0.0, btVector3(0, 0, 0), true, false));
        const btVector3 inertia(0.004, 0.004, 0.004);
        body_->setupPrismatic(0, 0.05, inertia, -1, btQuaternion::getIdentity(), btVector3(1, 0, 0), btVector3(0, 0, 0.05),
                              btVector3(0, 0, 0), true);
        body_->setupPrismatic(1, 1.0, inertia, 0, btQuaternion::getIdentity(), btVector3(0, 1, 0), btVector3(0, 0, 0),
                              btVector3(0, 0, 0), true);
        body_->finalizeMultiDof();
        body_->setLinearDamping(0);
        body_->setAngularDamping(0);
        body_->setCanSleep(false);
        auto* puck = world_.own(std::make_unique<btSphereShape>(0.05));
        world_.add_collider(body_, 1, puck, 1, 0); // drawn, never collides
    }

    void reset(rng& g) {
        for (int j = 0; j < 2; ++j) {
            body_->setJointPos(j, uniform(g, -0.2f, 0.2f));
            body_->setJointVel(j, 0.0);
        }
    }
    void step(const float* a) {
        const double h = spec_.control_dt / spec_.substeps;
        for (int k = 0; k < spec_.substeps; ++k) {
            body_->clearForcesAndTorques();
            for (int j = 0; j < 2; ++j)
                body_->addJointTorque(j, cfg_.max_force * a[j] - cfg_.damping * body_->getJointVel(j));
            world_.step_articulated(h);
        }
    }

    // <elemental:observation>
    // obs_buf[0..1] = puck position x, y (m); obs_buf[2..3] = velocity (m/s);
    // obs_buf[4..5] = goal - position (m)
    void observe(float* obs_buf) const {
        const double x = body_->getJointPos(0), y = body_->getJointPos(1);
        obs_buf[0] = static_cast<float>(x);
        obs_buf[1] = static_cast<float>(y);
        obs_buf[2] = static_cast<float>(body_->getJointVel(0));
        obs_buf[3] = static_cast<float>(body_->getJointVel(1));
        obs_buf[4] = static_cast<float>(cfg_.goal_x - x);
        obs_buf[5] = static_cast<float>(cfg_.goal_y - y);
    }
    // </elemental:observation>

    bool evaluate(const float* obs, const float*, float& reward, float& success) const {
        const float d = std::hypot(obs[4], obs[5]);
        reward = -d;
        success = -d;
        return d > 5.0f; // wandered off
    }
    [[nodiscard]] const bullet_world& physics() const { return world_; }

private:
    config cfg_;
    task_spec spec_;
    bullet_world world_;
    btMultiBody* body_ = nullptr;
};

} // namespace user

int main(int argc, char** argv) {
    using namespace elemental;
    CLI::App app{"ELEMENTAL on a user-defined point-mass task (offline feature engineer)"};
    std::string out = "runs/point_mass";
    std::uint64_t seed = 42;
    app.add_option("-o,--out", out, "Run directory");
    app.add_option("-s,--seed", seed, "Seed");
    CLI11_PARSE(app, argc, argv);
    try {
        using env_t = vec_env<user::point_mass>;
        const user::point_mass::config tcfg;
        const task_spec spec = user::point_mass::make_spec(tcfg);

        // Demonstrations from a hand-written PD controller (a user's "few demonstrations").
        const policy_fn pd = [](const Eigen::MatrixXf& o, Eigen::MatrixXf& a) {
            a = (2.0f * o.bottomRows(2) - 0.8f * o.middleRows(2, 2)).cwiseMax(-1.0f).cwiseMin(1.0f);
        };
        rollout_options ro;
        ro.seed = seed;
        const demo_set demos = rollout_demos<user::point_mass>(tcfg, pd, ro);
        demo_states states;
        for (const auto& t : demos.trajectories) states.trajectories.push_back(t.next_obs);

        draft_context ctx;
        ctx.spec = &spec;
        ctx.observation_source = std::string(user::point_mass::observation_source());
        ctx.description = spec.description;
        ctx.demo_obs = demos.states();

        loop_config lcfg;
        lcfg.iterations = 2;
        lcfg.samples = 2;
        lcfg.irl.iterations = 3;
        lcfg.policy_epochs = 40;
        lcfg.train_envs = 256;
        lcfg.eval_envs = 16;
        lcfg.seed = seed;
        ppo_config pcfg;
        pcfg.minibatch_size = 1024;
        pcfg.mini_epochs = 4;

        auto backend = std::make_shared<vlm::offline_backend>(spec, states.trajectories);
        vlm_reflector reflector(backend, prompt_set::load(), demo_input::none);
        const auto build = jit_feature_builder(std::make_shared<const jit_compiler>(), spec, ctx.demo_obs);
        ElementalLoop<env_t, feature_module, ppo, vlm_reflector> loop(
            lcfg, [tcfg](int n, std::uint64_t s) { return std::make_unique<env_t>(tcfg, vec_env_options{n, 2, s}); },
            [&spec, pcfg](std::uint64_t s) { return ppo(spec.obs_dim, spec.act_dim, pcfg, s); }, build, std::move(reflector),
            ctx, states, run_dir(out));
        const json summary = loop.run();
        const double demo_success = demos.stats().mean_success;
        const double success = num_from(summary["best"]["eval"]["success"]);
        std::cout << "demonstrations: mean " << spec.success_name << " " << demo_success << "\n"
                  << "learned policy: " << success << " (best candidate " << summary["best"]["dir"].get<std::string>()
                  << ")\nrun directory: " << out << "\n";
        return std::isfinite(success) ? 0 : 1;
    } catch (const elemental::error& e) {
        std::cerr << "custom_task: " << e.what() << "\n";
        return 2;
    }
}
