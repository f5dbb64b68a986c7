#pragma once
/// \file
/// Quadcopter, after IsaacGymEnvs' `tasks/quadcopter.py` and `cfg/task/Quadcopter.yaml`
/// (reference/isaacgym_tasks.md, reference/robots.md section 2).
///
/// A free-flying chassis (cylinder r 0.1 m, 3 cm thick, density 50: 47 g) carries four rotor arms
/// at headings 45, 135, 225, 315 deg (spheres r 1 cm at 0.1025 m, density 200) and at the end of
/// each a rotor disc (cylinder r 4 cm, 1 cm thick, density 1000: 50 g) 0.145 m from the axis;
/// total 0.2515 kg. Each arm has a pitch hinge (tangential axis) and each rotor a roll hinge
/// (radial axis), both limited to +-30 deg and driven by position targets (stiffness 1000 N m/rad,
/// damping 0). Control at 100 Hz with two physics steps of 0.005 s, 500-step episodes.
///
/// Actions (12): a[0:8] move the 8 joint targets, target += dt x 8 pi x a (0.25 rad per step at
/// most), clamped to the limits; a[8:12] move the 4 thrusts, thrust += dt x 200 x a (2 N per step
/// at most), clamped to [0, 2] N. Rotor k pushes with its thrust along its own disc normal (local
/// +z, tilting with its two hinges), applied at the disc's centre every physics step. The
/// thrusts and targets are state: they persist between steps. Observation (21): (target - position)
/// / 3 with the target (0, 0, 1), the chassis quaternion (x, y, z, w), linear velocity / 2, angular
/// velocity / pi (both world frame), the 8 joint angles. Reward, as compute_quadcopter_reward:
///   pos = 1 / (1 + d^2), d = |position - target|; up = 1 / (1 + |1 - up_z|^2);
///   spin = 1 / (1 + omega_z^2); reward = pos + pos (up + spin).
/// The episode ends when d > 3 m, the chassis is below 0.3 m, or at 500 steps. Success = minus
/// the mean distance to the target (a per-step signal). Reset: the chassis at (0, 0, 1) moved by
/// U(-1.5, 1.5) in x and y and U(-0.2, 1.5) in z, level and at rest; joints at U(-0.2, 0.2) rad, at
/// rest; thrusts 0 and joint targets at the new joint angles.
///
/// Where ours differs from IsaacGym's, and why:
/// - Physics: a Featherstone btMultiBody (floating chassis, 8 revolute links) instead of PhysX's
///   articulation from generated MJCF. Masses and inertias are the exact solid cylinder and sphere
///   values of the reference's geoms at its densities.
/// - Drives: PhysX's position drive is implicit. With the rotors' inertia about their hinges
///   (2e-5 kg m^2 about the roll axis, 1.1e-4 about the pitch axis, rotor included) the 1000 N m/rad
///   springs ring at 3000-7000 rad/s: as an explicit torque they need steps below 2 / 7000 s, 35+
///   substeps per 0.01 s. Measured with random actions: at 2 and at 20 substeps the explicit
///   springs chatter between the joint limits (a joint 1.3 and 0.8 rad away from its target;
///   tests/quadcopter_test.cpp, "drives"). Each drive is therefore one soft row in Bullet's
///   multibody solver
///   (`implicit_pd_drive` in sim/bullet_world.hpp): the backward-Euler PD torque, as PhysX's,
///   which at these gains brings a joint to its target within one 5 ms step. That needs the
///   constraint solver, so the world steps with stepSimulation rather than
///   `bullet_world::step_articulated`; nothing collides (the colliders are for the picture only,
///   with an empty collision mask, and there is no ground: the episode ends at 0.3 m).
/// - Joint limits: speculative limit rows (`speculative_joint_limit` in sim/bullet_world.hpp) at
///   +-30 deg; the targets are clamped to the same range, as the reference clamps them.
/// - Thrust: the reference sets the rotor forces once per control step and PhysX applies them
///   over the step's two substeps; here the force is recomputed before each substep along the
///   rotor's current disc normal (a force set once in the body frame also turns with the body
///   within the step in PhysX).
/// - IsaacGym clamps every body's angular speed at 4 pi rad/s (AssetOptions.max_angular_velocity);
///   we clamp the chassis's (`max_angular_velocity`), which is what a tumbling random policy
///   reaches; the hinges' own speeds are bounded by their stiff drives.
/// - Reset order: IsaacGym resets at the start of the next step and applies that step's action to
///   the fresh state; vec_env resets at the end of the step that ended the episode, so the policy
///   sees the fresh state first. Episode lengths and rewards are unchanged.
#include <elemental/render/camera.hpp>
#include <elemental/sim/bullet_world.hpp>
#include <elemental/sim/source_cut.hpp>
#include <elemental/sim/task_spec.hpp>
#include <elemental/util/config.hpp>
#include <elemental/util/rng.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <string_view>

namespace elemental::tasks {

/// Every constant of the task, with the reference value (quadcopter.py, Quadcopter.yaml) as default.
struct quadcopter_config {
    int max_episode_length = 500; ///< control steps
    double control_dt = 0.01;
    int substeps = 2;
    double dof_action_speed_scale = 8 * M_PI; ///< joint target += dt x this x action (rad)
    double thrust_action_speed_scale = 200.0; ///< thrust += dt x this x action (N)
    double max_thrust = 2.0;                  ///< N per rotor
    double kp = 1000.0;                       ///< joint drive stiffness (N m/rad)
    double kd = 0.0;                          ///< joint drive damping (N m s/rad)
    double max_joint_torque = 1e6;            ///< N m (the reference sets no effort limit)
    /// Apply the joint PD as an explicit torque each substep instead of the implicit drive row:
    /// for the measurement in the file comment (unstable at the reference's gains).
    bool explicit_pd = false;
    double max_angular_velocity = 4 * M_PI; ///< rad/s, the chassis's (IsaacGym's asset option)
    double target_x = 0.0, target_y = 0.0, target_z = 1.0;
    double max_distance = 3.0;     ///< farther from the target ends the episode
    double min_height = 0.3;       ///< lower ends the episode
    // reset
    double start_height = 1.0;
    double reset_xy_range = 1.5;                    ///< x, y += U(-r, r)
    double reset_z_low = -0.2, reset_z_high = 1.5;  ///< z += U(low, high)
    double reset_joint_range = 0.2;                 ///< joint angles ~ U(-r, r)
    bullet_settings physics{.gravity_z = -9.81, .solver_iterations = 4, .pool_size = 16};

    static quadcopter_config from_json(const json& j) {
        quadcopter_config c;
        config_reader r(j, "task");
        c.max_episode_length = r.number("max_episode_length", c.max_episode_length, 2, 1000000);
        c.control_dt = r.number("control_dt", c.control_dt, 1e-4, 1.0);
        c.substeps = r.number("substeps", c.substeps, 1, 100);
        c.dof_action_speed_scale = r.number("dof_action_speed_scale", c.dof_action_speed_scale, 0.0, 1e3);
        c.thrust_action_speed_scale = r.number("thrust_action_speed_scale", c.thrust_action_speed_scale, 0.0, 1e4);
        c.max_thrust = r.number("max_thrust", c.max_thrust, 0.0, 100.0);
        c.kp = r.number("kp", c.kp, 1e-3, 1e7);
        c.kd = r.number("kd", c.kd, 0.0, 1e6);
        c.max_joint_torque = r.number("max_joint_torque", c.max_joint_torque, 0.0, 1e9);
        c.explicit_pd = r.boolean("explicit_pd", c.explicit_pd);
        c.max_angular_velocity = r.number("max_angular_velocity", c.max_angular_velocity, 0.1, 1e4);
        c.target_x = r.number("target_x", c.target_x, -100.0, 100.0);
        c.target_y = r.number("target_y", c.target_y, -100.0, 100.0);
        c.target_z = r.number("target_z", c.target_z, 0.0, 100.0);
        c.max_distance = r.number("max_distance", c.max_distance, 0.1, 1e3);
        c.min_height = r.number("min_height", c.min_height, -1e3, 100.0);
        c.start_height = r.number("start_height", c.start_height, 0.0, 100.0);
        c.reset_xy_range = r.number("reset_xy_range", c.reset_xy_range, 0.0, 100.0);
        c.reset_z_low = r.number("reset_z_low", c.reset_z_low, -100.0, 100.0);
        c.reset_z_high = r.number("reset_z_high", c.reset_z_high, -100.0, 100.0);
        c.reset_joint_range = r.number("reset_joint_range", c.reset_joint_range, 0.0, 30.0 * M_PI / 180.0);
        c.physics.gravity_z = r.number("gravity_z", c.physics.gravity_z, -100.0, 100.0);
        c.physics.solver_iterations = r.number("solver_iterations", c.physics.solver_iterations, 1, 1000);
        c.physics.sparse_solve = r.boolean("sparse_solve", c.physics.sparse_solve);
        r.finish();
        if (c.reset_z_low > c.reset_z_high)
            throw config_error("elemental.config.range", "task.reset_z_low = " + std::to_string(c.reset_z_low) +
                                                             " must not exceed task.reset_z_high = " +
                                                             std::to_string(c.reset_z_high));
        return c;
    }
};

/// One Quadcopter world (the `World` of `vec_env`).
class quadcopter {
public:
    using config = quadcopter_config;
    static constexpr int obs_dim = 21;
    static constexpr int act_dim = 12;
    static constexpr int num_rotors = 4;
    static constexpr int num_joints = 8;
    // Construction constants of quadcopter.py (_create_quadcopter_asset).
    static constexpr double chassis_radius = 0.1, chassis_thickness = 0.03, rotor_radius = 0.04,
                            rotor_thickness = 0.01, rotor_arm_radius = 0.01;
    static constexpr double chassis_density = 50, arm_density = 200, rotor_density = 1000;
    static constexpr double arm_offset = chassis_radius + 0.25 * rotor_arm_radius;  ///< 0.1025
    static constexpr double rotor_offset = rotor_radius + 0.25 * rotor_arm_radius; ///< 0.0425

    static task_spec make_spec(const config& c) {
        task_spec s;
        s.name = "quadcopter";
        s.description = "to make the quadcopter reach and hover near a fixed position";
        s.obs_dim = obs_dim;
        s.act_dim = act_dim;
        s.max_episode_length = c.max_episode_length;
        s.control_dt = c.control_dt;
        s.substeps = c.substeps;
        const std::string target = "(" + spec_number(c.target_x) + ", " + spec_number(c.target_y) + ", " +
                                   spec_number(c.target_z) + ")";
        s.layout = {
            {"target_offset", 0, 3,
             "(target - chassis position) / 3, world x y z, target " + target +
                 " m; the episode fails when the distance exceeds " + spec_number(c.max_distance) +
                 " m or the chassis is below z = " + spec_number(c.min_height) + " m"},
            {"orientation", 3, 7, "chassis orientation quaternion (x, y, z, w); (0, 0, 0, 1) is level"},
            {"linear_velocity", 7, 10, "chassis velocity (m/s, world x y z) / 2"},
            {"angular_velocity", 10, 13, "chassis angular velocity (rad/s, world x y z) / pi"},
            {"rotor_joint_positions", 13, 21,
             "joint angles (rad, limits +-30 deg), order pitch_1, roll_1, ..., pitch_4, roll_4; rotors 1-4 "
             "at headings 45, 135, 225, 315 deg; pitch tilts a rotor about the tangential axis, roll "
             "about the radial axis"},
        };
        s.success = success_kind::mean_per_step;
        s.success_name = "minus the mean distance to the target (m)";
        s.visual = visual_demo_kind::superimposed;
        return s;
    }

    static std::string_view observation_source() {
        static const std::string src = cut_marked_source(__FILE__);
        return src;
    }

    quadcopter(const config& c, const task_spec&) : cfg_(c), world_(c.physics) { build(); }

    void reset(rng& g) {
        const auto xy = static_cast<float>(cfg_.reset_xy_range);
        const double x = uniform(g, -xy, xy), y = uniform(g, -xy, xy);
        const double z = cfg_.start_height +
                         uniform(g, static_cast<float>(cfg_.reset_z_low), static_cast<float>(cfg_.reset_z_high));
        std::array<double, num_joints> q{};
        const auto r = static_cast<float>(cfg_.reset_joint_range);
        for (auto& v : q) v = uniform(g, -r, r);
        set_state(btVector3(x, y, z), q);
    }

    /// Puts the chassis at `pos`, level and at rest, the joints at `q` at rest; thrusts 0, joint
    /// targets at `q` (the reference's reset).
    void set_state(const btVector3& pos, const std::array<double, num_joints>& q) {
        body_->setBasePos(pos);
        body_->setWorldToBaseRot(btQuaternion::getIdentity());
        body_->setBaseVel(btVector3(0, 0, 0));
        body_->setBaseOmega(btVector3(0, 0, 0));
        for (int j = 0; j < num_joints; ++j) {
            body_->setJointPos(j, q[static_cast<std::size_t>(j)]);
            body_->setJointVel(j, 0.0);
            drives_[static_cast<std::size_t>(j)]->set_target(q[static_cast<std::size_t>(j)]);
        }
        thrust_.fill(0.0);
        body_->clearForcesAndTorques();
        sync_transforms();
    }

    void step(const float* action) {
        for (int j = 0; j < num_joints; ++j) {
            auto* d = drives_[static_cast<std::size_t>(j)];
            d->set_target(std::clamp(d->target() + cfg_.control_dt * cfg_.dof_action_speed_scale * action[j],
                                     -joint_limit, joint_limit));
        }
        for (int k = 0; k < num_rotors; ++k) {
            double& t = thrust_[static_cast<std::size_t>(k)];
            t = std::clamp(t + cfg_.control_dt * cfg_.thrust_action_speed_scale * action[num_joints + k], 0.0,
                           cfg_.max_thrust);
        }
        const double h = cfg_.control_dt / cfg_.substeps;
        for (int s = 0; s < cfg_.substeps; ++s) {
            body_->clearForcesAndTorques();
            // Thrust along each rotor's disc normal, at the disc's centre (its centre of mass).
            for (int k = 0; k < num_rotors; ++k)
                body_->addLinkForce(rotor_link(k), body_->localDirToWorld(rotor_link(k), btVector3(0, 0, 1)) *
                                                      thrust_[static_cast<std::size_t>(k)]);
            if (cfg_.explicit_pd)
                for (int j = 0; j < num_joints; ++j) {
                    const double tau = cfg_.kp * (drives_[static_cast<std::size_t>(j)]->target() - body_->getJointPos(j)) -
                                       cfg_.kd * body_->getJointVel(j);
                    body_->addJointTorque(j, std::clamp(tau, -cfg_.max_joint_torque, cfg_.max_joint_torque));
                }
            world_.step(h);
            const btVector3 w = body_->getBaseOmega();
            const double speed = w.length();
            if (speed > cfg_.max_angular_velocity) body_->setBaseOmega(w * (cfg_.max_angular_velocity / speed));
        }
        blown_up_ = false;
        for (int j = 0; j < num_joints; ++j)
            blown_up_ = blown_up_ || !(std::abs(body_->getJointPos(j)) <= joint_limit + 0.3);
    }

    // <elemental:observation>
    // IsaacGym's Quadcopter compute_observations. World frame, z up; the target point is
    // (target_x, target_y, target_z) = (0, 0, 1) unless the task says otherwise.
    void observe(float* obs_buf) const {
        const btVector3 pos = body_->getBasePos();
        const btQuaternion q = body_->getWorldToBaseRot().inverse(); // chassis orientation (x, y, z, w)
        const btVector3 lin_vel = body_->getBaseVel();
        const btVector3 ang_vel = body_->getBaseOmega();
        obs_buf[0] = static_cast<float>((cfg_.target_x - pos.x()) / 3);
        obs_buf[1] = static_cast<float>((cfg_.target_y - pos.y()) / 3);
        obs_buf[2] = static_cast<float>((cfg_.target_z - pos.z()) / 3);
        obs_buf[3] = static_cast<float>(q.x());
        obs_buf[4] = static_cast<float>(q.y());
        obs_buf[5] = static_cast<float>(q.z());
        obs_buf[6] = static_cast<float>(q.w());
        for (int k = 0; k < 3; ++k) {
            obs_buf[7 + k] = static_cast<float>(lin_vel[k] / 2);
            obs_buf[10 + k] = static_cast<float>(ang_vel[k] / M_PI);
        }
        for (int j = 0; j < 8; ++j) obs_buf[13 + j] = static_cast<float>(body_->getJointPos(j));
    }
    // </elemental:observation>

    /// Ground-truth reward of reaching `obs` (IsaacGym's compute_quadcopter_reward); `success` is
    /// minus this step's distance to the target. Returns true when the episode fails.
    bool evaluate(const float* obs, const float*, float& reward, float& success) const {
        if (blown_up_) {
            reward = success = std::numeric_limits<float>::quiet_NaN();
            return true;
        }
        const terms t = reward_terms(obs);
        reward = static_cast<float>(t.total);
        success = static_cast<float>(-t.distance);
        const double z = cfg_.target_z - 3.0 * obs[2];
        return t.distance > cfg_.max_distance || z < cfg_.min_height;
    }

    /// The reward's terms on an observation, for tests and reports.
    struct terms {
        double distance, position, tilt, up, spin, total;
    };
    [[nodiscard]] terms reward_terms(const float* obs) const {
        terms t{};
        const double dx = 3.0 * obs[0], dy = 3.0 * obs[1], dz = 3.0 * obs[2];
        t.distance = std::sqrt(dx * dx + dy * dy + dz * dz);
        t.position = 1.0 / (1.0 + t.distance * t.distance);
        // up_z: the z component of the chassis's z axis, 1 - 2 (x^2 + y^2) of the quaternion.
        const double qx = obs[3], qy = obs[4];
        t.tilt = std::abs(1.0 - (1.0 - 2.0 * (qx * qx + qy * qy)));
        t.up = 1.0 / (1.0 + t.tilt * t.tilt);
        const double spin = std::abs(static_cast<double>(obs[12]) * M_PI);
        t.spin = 1.0 / (1.0 + spin * spin);
        t.total = t.position + t.position * (t.up + t.spin);
        return t;
    }

    /// The picture looks at the target point from 1.8 m: the 0.29 m quadcopter is large where it
    /// settles, and its earlier, fainter poses come in from the sides.
    [[nodiscard]] render::camera_hint camera_hint() const {
        return {.azimuth_deg = 25, .elevation_deg = 15, .fov_y_deg = 35, .margin = 0.1,
                .target = Eigen::Vector3d(cfg_.target_x, cfg_.target_y, cfg_.target_z), .distance = 1.8,
                .ground_z = std::nullopt};
    }

    [[nodiscard]] static constexpr int rotor_link(int k) { return 2 * k + 1; }
    [[nodiscard]] static double rotor_heading(int k) { return M_PI / 4 + M_PI / 2 * k; }
    [[nodiscard]] double thrust(int k) const { return thrust_[static_cast<std::size_t>(k)]; }
    [[nodiscard]] double joint_target(int j) const { return drives_[static_cast<std::size_t>(j)]->target(); }
    [[nodiscard]] double total_mass() const {
        double m = body_->getBaseMass();
        for (int l = 0; l < body_->getNumLinks(); ++l) m += body_->getLinkMass(l);
        return m;
    }
    [[nodiscard]] const bullet_world& physics() const noexcept { return world_; }
    [[nodiscard]] const btMultiBody& body() const noexcept { return *body_; }
    [[nodiscard]] btMultiBody& body() noexcept { return *body_; }
    /// Updates link transforms after the state was set directly (the renderer reads them).
    void sync_transforms() {
        btAlignedObjectArray<btQuaternion> q;
        btAlignedObjectArray<btVector3> m;
        body_->forwardKinematics(q, m);
        body_->updateCollisionObjectWorldTransforms(q, m);
    }

private:
    static constexpr double joint_limit = 30.0 * M_PI / 180.0;

    void build() {
        const double cm = chassis_density * M_PI * chassis_radius * chassis_radius * chassis_thickness;
        const double c_ixx = cm * (3 * chassis_radius * chassis_radius + chassis_thickness * chassis_thickness) / 12;
        const double c_izz = cm * chassis_radius * chassis_radius / 2;
        body_ = world_.add(std::make_unique<btMultiBody>(num_joints, cm, btVector3(c_ixx, c_ixx, c_izz), false, false));
        const double am = arm_density * 4.0 / 3.0 * M_PI * std::pow(rotor_arm_radius, 3);
        const double ai = 0.4 * am * rotor_arm_radius * rotor_arm_radius;
        const double rm = rotor_density * M_PI * rotor_radius * rotor_radius * rotor_thickness;
        const double r_ixx = rm * (3 * rotor_radius * rotor_radius + rotor_thickness * rotor_thickness) / 12;
        const double r_izz = rm * rotor_radius * rotor_radius / 2;
        for (int k = 0; k < num_rotors; ++k) {
            const double phi = rotor_heading(k);
            // Arm: frame yawed by phi (local x radial, y tangential), pitch hinge about local y at its centre.
            body_->setupRevolute(2 * k, am, btVector3(ai, ai, ai), -1, btQuaternion(btVector3(0, 0, 1), phi).inverse(),
                                 btVector3(0, 1, 0), btVector3(arm_offset * std::cos(phi), arm_offset * std::sin(phi), 0),
                                 btVector3(0, 0, 0), true);
            // Rotor: 0.0425 m further out along the arm's x, roll hinge about local x at its centre.
            body_->setupRevolute(2 * k + 1, rm, btVector3(r_ixx, r_ixx, r_izz), 2 * k, btQuaternion::getIdentity(),
                                 btVector3(1, 0, 0), btVector3(rotor_offset, 0, 0), btVector3(0, 0, 0), true);
        }
        body_->finalizeMultiDof();
        body_->setLinearDamping(0);
        body_->setAngularDamping(0); // AssetOptions.angular_damping = 0
        body_->setMaxCoordinateVelocity(1e3);
        body_->setCanSleep(false);
        body_->setHasSelfCollision(false);
        for (int j = 0; j < num_joints; ++j) {
            world_.add_constraint(std::make_unique<speculative_joint_limit>(body_, j, -joint_limit, joint_limit));
            auto drive = std::make_unique<implicit_pd_drive>(body_, j, cfg_.kp, cfg_.kd, cfg_.max_joint_torque);
            drive->set_enabled(!cfg_.explicit_pd);
            drives_[static_cast<std::size_t>(j)] = drive.get();
            world_.add_constraint(std::move(drive));
        }
        // Colliders for the picture only (empty mask: nothing collides, nothing to detect).
        auto* chassis_shape = world_.own(std::make_unique<btCylinderShapeZ>(
            btVector3(chassis_radius, chassis_radius, 0.5 * chassis_thickness)));
        auto* arm_shape = world_.own(std::make_unique<btSphereShape>(rotor_arm_radius));
        auto* rotor_shape = world_.own(std::make_unique<btCylinderShapeZ>(btVector3(rotor_radius, rotor_radius, 0.5 * rotor_thickness)));
        for (auto* s : {static_cast<btConvexInternalShape*>(chassis_shape), static_cast<btConvexInternalShape*>(rotor_shape)})
            s->setMargin(0.002);
        world_.add_collider(body_, -1, chassis_shape, 1, 0)->setCustomDebugColor(btVector3(0.8, 0.6, 0.2));
        for (int k = 0; k < num_rotors; ++k) {
            world_.add_collider(body_, 2 * k, arm_shape, 1, 0)->setCustomDebugColor(btVector3(0.1, 0.1, 0.1));
            world_.add_collider(body_, 2 * k + 1, rotor_shape, 1, 0)->setCustomDebugColor(btVector3(0.1, 0.2, 0.6));
        }
        // The target point, drawn as a small red marker (static, collides with nothing).
        auto* marker = world_.own(std::make_unique<btSphereShape>(0.03));
        btTransform at;
        at.setIdentity();
        at.setOrigin(btVector3(cfg_.target_x, cfg_.target_y, cfg_.target_z));
        world_.add_static(marker, at, 0, 0)->setCustomDebugColor(btVector3(0.85, 0.1, 0.1));

        auto& info = world_.dynamics().getSolverInfo();
        info.m_splitImpulse = false;
        info.m_solverMode |= SOLVER_USE_ARTICULATED_WARMSTARTING;
        info.m_articulatedWarmstartingFactor = 1.0;
        std::array<double, num_joints> zero{};
        set_state(btVector3(0, 0, cfg_.start_height), zero);
    }

    config cfg_;
    bullet_world world_;
    btMultiBody* body_ = nullptr;
    std::array<implicit_pd_drive*, num_joints> drives_{};
    std::array<double, num_rotors> thrust_{};
    bool blown_up_ = false;
};

} // namespace elemental::tasks
