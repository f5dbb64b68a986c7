#pragma once
/// \file
/// Cartpole, after IsaacGymEnvs' `tasks/cartpole.py` (reference/isaacgym_tasks.md).
///
/// A cart on a rail (prismatic joint, effort mode: force = action x 400 N) carries a pole on a
/// free revolute joint. Control at 1/60 s with 2 physics substeps. Observation: cart position,
/// cart velocity, pole angle, pole angular velocity. Reward 1 - angle^2 - 0.01|x_dot| -
/// 0.005|angle_dot|, -2 on failure (|x| > 3 or |angle| > pi/2); episodes end there or at 500
/// steps. Success = mean episode length (max 499).
///
/// Where ours differs from IsaacGym's, and why:
/// - The model is a Featherstone btMultiBody (fixed rail, cart link, pole link) instead of the
///   URDF in PhysX; cart 3 kg box 0.5 x 0.3 x 0.2 m, pole 1 kg box 0.04 x 0.05 x 1.0 m hinged
///   at its bottom end. The reference does not restate IsaacGym's inertias (its URDF has none,
///   and a pole velocity limit we do not copy), so the masses are calibrated instead: uniform
///   random actions last 27.4 steps here against IsaacGym's 25.4 (1 kg / 0.5 kg gave 15.7). The
///   reward, resets and metric are exactly the reference's.
/// - Joint damping is zero (as the reference: stiffness and damping 0), Bullet's default link
///   damping is switched off for the same reason.
#include <elemental/sim/bullet_world.hpp>
#include <elemental/sim/source_cut.hpp>
#include <elemental/sim/task_spec.hpp>
#include <elemental/util/config.hpp>
#include <elemental/util/rng.hpp>

#include <cmath>
#include <string>
#include <string_view>

namespace elemental::tasks {

/// Every constant of the task, with the reference value as default.
struct cartpole_config {
    double reset_dist = 3.0;       ///< |x| beyond this fails the episode
    double max_effort = 400.0;     ///< N per unit action
    int max_episode_length = 500;  ///< control steps
    double control_dt = 1.0 / 60.0;
    int substeps = 2;
    double init_pos_range = 0.1;   ///< dof positions ~ U(-r, r)
    double init_vel_range = 0.25;  ///< dof velocities ~ U(-r, r)
    double angle_cost = 1.0;       ///< reward = 1 - angle_cost*angle^2 - ...
    double cart_vel_cost = 0.01;
    double pole_vel_cost = 0.005;
    double failure_reward = -2.0;
    double cart_mass = 3.0;
    double pole_mass = 1.0;
    double pole_length = 1.0;
    bullet_settings physics{};
    /// Step with bullet_world::step_articulated (nothing in Cartpole collides); false runs the
    /// full stepSimulation pipeline, which gives the same trajectory ~3x slower.
    bool contact_free_step = true;

    static cartpole_config from_json(const json& j) {
        cartpole_config c;
        config_reader r(j, "task");
        c.reset_dist = r.number("reset_dist", c.reset_dist, 0.1, 100.0);
        c.max_effort = r.number("max_effort", c.max_effort, 0.0, 1e5);
        c.max_episode_length = r.number("max_episode_length", c.max_episode_length, 2, 1000000);
        c.control_dt = r.number("control_dt", c.control_dt, 1e-4, 1.0);
        c.substeps = r.number("substeps", c.substeps, 1, 100);
        c.init_pos_range = r.number("init_pos_range", c.init_pos_range, 0.0, 1.5);
        c.init_vel_range = r.number("init_vel_range", c.init_vel_range, 0.0, 10.0);
        c.angle_cost = r.number("angle_cost", c.angle_cost, 0.0, 1e3);
        c.cart_vel_cost = r.number("cart_vel_cost", c.cart_vel_cost, 0.0, 1e3);
        c.pole_vel_cost = r.number("pole_vel_cost", c.pole_vel_cost, 0.0, 1e3);
        c.failure_reward = r.number("failure_reward", c.failure_reward, -1e4, 1e4);
        c.cart_mass = r.number("cart_mass", c.cart_mass, 1e-3, 1e3);
        c.pole_mass = r.number("pole_mass", c.pole_mass, 1e-3, 1e3);
        c.pole_length = r.number("pole_length", c.pole_length, 0.05, 10.0);
        c.physics.gravity_z = r.number("gravity_z", c.physics.gravity_z, -100.0, 100.0);
        c.physics.solver_iterations = r.number("solver_iterations", c.physics.solver_iterations, 1, 1000);
        c.physics.sparse_solve = r.boolean("sparse_solve", c.physics.sparse_solve);
        c.contact_free_step = r.boolean("contact_free_step", c.contact_free_step);
        r.finish();
        return c;
    }
};

/// One Cartpole world (the `World` of `vec_env`).
class cartpole {
public:
    using config = cartpole_config;

    static task_spec make_spec(const config& c) {
        task_spec s;
        s.name = "cartpole";
        s.description = "to balance a pole on a cart so that the pole stays upright";
        s.obs_dim = 4;
        s.act_dim = 1;
        s.max_episode_length = c.max_episode_length;
        s.control_dt = c.control_dt;
        s.substeps = c.substeps;
        s.layout = {
            {"cart_position", 0, 1, "cart position along the rail (m); the episode fails beyond +-" + spec_number(c.reset_dist),
             -c.reset_dist, c.reset_dist},
            {"cart_velocity", 1, 2, "cart velocity (m/s)"},
            {"pole_angle", 2, 3, "pole angle from upright (rad); the episode fails beyond +-pi/2", -M_PI / 2, M_PI / 2},
            {"pole_angular_velocity", 3, 4, "pole angular velocity (rad/s)"},
        };
        s.success = success_kind::episode_length;
        s.success_name = "mean episode length";
        s.visual = visual_demo_kind::superimposed;
        return s;
    }

    static std::string_view observation_source() {
        static const std::string src = cut_marked_source(__FILE__);
        return src;
    }

    cartpole(const config& c, const task_spec&) : cfg_(c), world_(c.physics) {
        const double hx = 0.25, hy = 0.15, hz = 0.1;
        const double L = c.pole_length;
        body_ = world_.add(std::make_unique<btMultiBody>(2, 0.0, btVector3(0, 0, 0), true, false));
        btVector3 cart_inertia(c.cart_mass / 3.0 * (hy * hy + hz * hz), c.cart_mass / 3.0 * (hx * hx + hz * hz),
                               c.cart_mass / 3.0 * (hx * hx + hy * hy));
        body_->setupPrismatic(0, c.cart_mass, cart_inertia, -1, btQuaternion::getIdentity(), btVector3(1, 0, 0),
                              btVector3(0, 0, 2.0), btVector3(0, 0, 0), true);
        const double px = 0.02, py = 0.025, pz = L / 2;
        btVector3 pole_inertia(c.pole_mass / 3.0 * (py * py + pz * pz), c.pole_mass / 3.0 * (px * px + pz * pz),
                               c.pole_mass / 3.0 * (px * px + py * py));
        body_->setupRevolute(1, c.pole_mass, pole_inertia, 0, btQuaternion::getIdentity(), btVector3(0, 1, 0),
                             btVector3(0, 0, hz), btVector3(0, 0, L / 2), true);
        body_->finalizeMultiDof();
        body_->setLinearDamping(0);
        body_->setAngularDamping(0);
        body_->setMaxCoordinateVelocity(1e4);
        body_->setCanSleep(false);
        // Colliders exist for the renderer only: mask 0, so the broadphase pairs nothing.
        auto* cart_shape = world_.own(std::make_unique<btBoxShape>(btVector3(hx, hy, hz)));
        auto* pole_shape = world_.own(std::make_unique<btBoxShape>(btVector3(px, py, pz)));
        world_.add_collider(body_, 0, cart_shape, 1, 0);
        world_.add_collider(body_, 1, pole_shape, 1, 0);
    }

    void reset(rng& g) {
        const auto p = static_cast<float>(cfg_.init_pos_range), v = static_cast<float>(cfg_.init_vel_range);
        for (int j = 0; j < 2; ++j) {
            body_->setJointPos(j, uniform(g, -p, p));
            body_->setJointVel(j, uniform(g, -v, v));
        }
        sync_transforms();
    }

    void step(const float* action) {
        const double force = static_cast<double>(action[0]) * cfg_.max_effort;
        const double h = cfg_.control_dt / cfg_.substeps;
        for (int k = 0; k < cfg_.substeps; ++k) {
            body_->clearForcesAndTorques();
            body_->addJointTorque(0, force);
            if (cfg_.contact_free_step) world_.step_articulated(h);
            else world_.step(h);
        }
    }

    // <elemental:observation>
    // obs_buf[0] = cart position (m), obs_buf[1] = cart velocity (m/s),
    // obs_buf[2] = pole angle from upright (rad), obs_buf[3] = pole angular velocity (rad/s)
    void observe(float* obs_buf) const {
        obs_buf[0] = static_cast<float>(body_->getJointPos(0));
        obs_buf[1] = static_cast<float>(body_->getJointVel(0));
        obs_buf[2] = static_cast<float>(body_->getJointPos(1));
        obs_buf[3] = static_cast<float>(body_->getJointVel(1));
    }
    // </elemental:observation>

    /// Ground-truth reward of reaching `obs`; returns true when the episode fails.
    bool evaluate(const float* obs, const float*, float& reward, float& success) const {
        const double x = obs[0], x_dot = obs[1], angle = obs[2], angle_dot = obs[3];
        const bool failed = std::abs(x) > cfg_.reset_dist || std::abs(angle) > M_PI / 2;
        reward = failed ? static_cast<float>(cfg_.failure_reward)
                        : static_cast<float>(1.0 - cfg_.angle_cost * angle * angle - cfg_.cart_vel_cost * std::abs(x_dot) -
                                             cfg_.pole_vel_cost * std::abs(angle_dot));
        success = 0;
        return failed;
    }

    [[nodiscard]] const bullet_world& physics() const noexcept { return world_; }
    [[nodiscard]] const btMultiBody& body() const noexcept { return *body_; }
    /// Updates link transforms after joint state was set directly (renderer reads them).
    void sync_transforms() {
        btAlignedObjectArray<btQuaternion> q;
        btAlignedObjectArray<btVector3> m;
        body_->forwardKinematics(q, m);
        body_->updateCollisionObjectWorldTransforms(q, m);
    }

private:
    config cfg_;
    bullet_world world_;
    btMultiBody* body_ = nullptr;
};

} // namespace elemental::tasks
