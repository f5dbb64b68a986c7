#pragma once
/// \file
/// Anymal, after IsaacGymEnvs' `tasks/anymal.py` and `cfg/task/Anymal.yaml` with the ANYmal C
/// URDF (reference/isaacgym_tasks.md, reference/robots.md section 5).
///
/// ANYmal C: a 26.4 kg base (the URDF's base, shells, battery, cameras, lidar and the four HAA
/// drives merged, as IsaacGym's collapse_fixed_joints merges them) and four legs of HIP (2.78 kg),
/// THIGH (3.07 kg) and SHANK (0.59 kg, the foot merged) bodies, 52.1 kg in all, on 12 hinges in
/// IsaacGym's DOF order LF, LH, RF, RH (each HAA, HFE, KFE). Every hinge is a position drive
/// (stiffness 85 N m/rad, damping 2 N m s/rad, effort limit 80 N m) towards
///   target = 0.5 x action + default angle,
/// default angles HAA +-0.03 (left +, right -), HFE 0.4 front / -0.4 hind, KFE -0.8 front / 0.8
/// hind. Control at 50 Hz (dt 0.02 s in 2 physics steps of 0.01 s; Anymal.yaml's
/// `controlFrequencyInv: 1` is not read by VecTask, so there is no decimation beyond the two
/// substeps), 2500-step (50 s) episodes. Each episode draws a command: forward speed
/// U(-2, 2) m/s, sideways speed U(-1, 1) m/s and yaw rate U(-1, 1) rad/s in the base frame.
///
/// Observation (48, IsaacGym's order, clipped to +-5): base linear velocity (base frame) x 2,
/// base angular velocity (base frame) x 0.25, projected gravity, commands x (2, 2, 0.25), joint
/// angles - default angles, joint velocities x 0.05, the actions just applied. Reward, as
/// compute_anymal_reward (scales pre-multiplied by dt):
///   lin = exp(-|cmd_xy - v_xy|^2 / 0.25) x 1.0 dt,  ang = exp(-(cmd_yaw - omega_z)^2 / 0.25) x 0.5 dt,
///   torque = sum tau^2 x (-2.5e-5) dt,              reward = max(0, lin + ang + torque).
/// The episode ends when the base touches anything (contact force > 1 N), a THIGH (the reference's
/// "knee" bodies) does, or at 2500 steps. Success = -(|cmd_xy - v_xy|^2 + (cmd_yaw - omega_z)^2),
/// a per-step signal (the Eureka metric, averaged over worlds). Reset: the base origin at
/// (0, 0, 0.62), level, at rest; joints at default x U(0.5, 1.5) each, velocities U(-0.1, 0.1);
/// a new command.
///
/// Where ours differs from IsaacGym's, and why:
/// - Physics: a Featherstone btMultiBody (floating base, 12 revolute links) instead of PhysX's
///   articulation from the URDF. Masses, centres of mass and full inertia tensors are robots.md's
///   collapsed bodies (5.1). Bullet's links take a diagonal inertia, so each body's link frame
///   is its principal frame (the base's turns 2 deg about y, a THIGH's 9 deg about x); joint axes,
///   anchors and collision shapes are expressed in those frames, so nothing is approximated. The
///   observation and the reward read the URDF base frame (x forward, y left, z up), recovered from
///   the base's principal frame by the fixed rotation between the two.
/// - Base velocity: Bullet's base velocity is that of the base's centre of mass, 2 cm from the
///   URDF base origin whose velocity PhysX reports: they differ by omega x 2 cm (4 mm/s at
///   0.2 rad/s).
/// - Drives: PhysX's position drive is implicit (backward Euler). Ours is the explicit PD torque
///   kp (target - q) - kd qdot, clamped at the URDF's 80 N m effort, applied every 0.01 s substep.
///   At these gains that is stable (the stiffest mode, a shank about its knee, 0.016 kg m^2, has
///   omega h = 0.73 and kd h / I = 1.25, inside the symplectic-Euler region) and 2.5x cheaper than
///   the implicit form as 12 soft solver rows (`implicit_drives: true`, sim/bullet_world.hpp's
///   `implicit_pd_drive`, which the config keeps for comparison). The torque of the penalty is the
///   last substep's (IsaacGym's DOF force sensors report the last substep's drive force). The
///   URDF's velocity limit (20 rad/s) is not enforced (Bullet's multibody has no per-joint bound).
/// - Collision: robots.md's primitives (5.3), each cylinder a capsule of the same radius and the
///   same straight length (IsaacGym's replace_cylinder_with_capsule; the repo does not say which
///   length it keeps). The IMU's 2.4 cm box lies inside the base box and is left out. Self-collision
///   off, as the actor's collision filter 1. Friction 1.0 on the ground and the robot (Bullet
///   multiplies the two), two friction directions, restitution 0.
/// - Contact forces for the resets: the norm of the summed contact impulses on the base (on a
///   THIGH) over the last substep / substep dt, as IsaacGym's net contact force with
///   contact_collection 1 (last substep).
/// - Joint limits: only the HAA hinges have reachable limits (-0.72 ... 0.49 rad left, mirrored
///   right), as speculative limit rows (`speculative_joint_limit`); HFE and KFE are limited at
///   +-3 pi, which no gait reaches, and get none.
/// - Projected gravity is computed as the reference writes it: quat_rotate(base_quat, gravity),
///   the gravity direction turned *by* the base orientation (legged_gym later uses the inverse,
///   the base-frame gravity). Level it reads (0, 0, -1); tilted, roll and pitch enter with the
///   opposite sign of the base-frame vector, exactly as in the observations the reference policy
///   was trained on.
/// - Reset order: IsaacGym resets at the start of the next step and applies that step's action to
///   the fresh state; vec_env resets at the end of the step that ended the episode, so the policy
///   sees the fresh state first. Episode lengths and rewards are unchanged.
#include <elemental/render/camera.hpp>
#include <elemental/sim/bullet_world.hpp>
#include <elemental/sim/source_cut.hpp>
#include <elemental/sim/task_spec.hpp>
#include <elemental/util/config.hpp>
#include <elemental/util/rng.hpp>

#include <BulletCollision/CollisionShapes/btCompoundShape.h>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <string_view>

namespace elemental::tasks {

/// Every constant of the task, with the reference value (anymal.py, Anymal.yaml, the ANYmal C URDF) as default.
struct anymal_config {
    int max_episode_length = 2500; ///< control steps (episodeLength_s 50 / dt 0.02)
    double control_dt = 0.02;
    int substeps = 2;
    double kp = 85.0;           ///< drive stiffness (N m/rad)
    double kd = 2.0;            ///< drive damping (N m s/rad)
    double max_torque = 80.0;   ///< drive effort limit (N m, the URDF's)
    double action_scale = 0.5;  ///< target = action_scale x action + default angle
    /// Drives as implicit PD solver rows (PhysX's form) instead of explicit PD torques each
    /// substep; see the file comment for why explicit is the default.
    bool implicit_drives = false;
    /// Collision detection without Bullet's broadphase after the first step (the robot's colliders
    /// meet only the ground plane; sim/bullet_world.hpp's lean_collision_world): the same numbers.
    /// false: every step runs the bounding-box update and the overlap search.
    bool lean_collision = true;
    /// Default joint angles (rad), DOF order LF, LH, RF, RH x (HAA, HFE, KFE).
    std::array<double, 12> default_angles{0.03, 0.4, -0.8, 0.03, -0.4, 0.8, -0.03, 0.4, -0.8, -0.03, -0.4, 0.8};
    // commands (randomCommandVelocityRanges)
    double command_x_low = -2.0, command_x_high = 2.0;     ///< m/s
    double command_y_low = -1.0, command_y_high = 1.0;     ///< m/s
    double command_yaw_low = -1.0, command_yaw_high = 1.0; ///< rad/s
    // reward (learn), before the dt factor
    double lin_vel_xy_reward_scale = 1.0;
    double ang_vel_z_reward_scale = 0.5;
    double torque_reward_scale = -0.000025;
    // observation scales (learn)
    double lin_vel_scale = 2.0;
    double ang_vel_scale = 0.25;
    double dof_pos_scale = 1.0;
    double dof_vel_scale = 0.05;
    double clip_observations = 5.0;
    // resets
    double contact_force_threshold = 1.0; ///< N on the base or a THIGH ends the episode
    double start_height = 0.62;           ///< base origin z at reset
    double reset_dof_scale_low = 0.5, reset_dof_scale_high = 1.5; ///< dof = default x U(low, high)
    double reset_dof_velocity = 0.1;      ///< dof velocity ~ U(-r, r)
    double friction = 1.0;
    double max_joint_speed = 200.0; ///< rad/s; faster is a physics blow-up (reset and counted)
    /// 30 solver iterations: Bullet's multibody solver does not warm-start contacts, and with 10 a
    /// standing robot's feet creep outward (static friction never converges; 17 cm in 10 s).
    bullet_settings physics{.gravity_z = -9.81, .solver_iterations = 30, .pool_size = 128};

    static anymal_config from_json(const json& j) {
        anymal_config c;
        config_reader r(j, "task");
        c.max_episode_length = r.number("max_episode_length", c.max_episode_length, 2, 1000000);
        c.control_dt = r.number("control_dt", c.control_dt, 1e-4, 1.0);
        c.substeps = r.number("substeps", c.substeps, 1, 100);
        c.kp = r.number("kp", c.kp, 0.0, 1e5);
        c.kd = r.number("kd", c.kd, 0.0, 1e4);
        c.max_torque = r.number("max_torque", c.max_torque, 0.0, 1e5);
        c.action_scale = r.number("action_scale", c.action_scale, 0.0, 10.0);
        c.implicit_drives = r.boolean("implicit_drives", c.implicit_drives);
        c.lean_collision = r.boolean("lean_collision", c.lean_collision);
        c.command_x_low = r.number("command_x_low", c.command_x_low, -10.0, 10.0);
        c.command_x_high = r.number("command_x_high", c.command_x_high, -10.0, 10.0);
        c.command_y_low = r.number("command_y_low", c.command_y_low, -10.0, 10.0);
        c.command_y_high = r.number("command_y_high", c.command_y_high, -10.0, 10.0);
        c.command_yaw_low = r.number("command_yaw_low", c.command_yaw_low, -10.0, 10.0);
        c.command_yaw_high = r.number("command_yaw_high", c.command_yaw_high, -10.0, 10.0);
        c.lin_vel_xy_reward_scale = r.number("lin_vel_xy_reward_scale", c.lin_vel_xy_reward_scale, -1e3, 1e3);
        c.ang_vel_z_reward_scale = r.number("ang_vel_z_reward_scale", c.ang_vel_z_reward_scale, -1e3, 1e3);
        c.torque_reward_scale = r.number("torque_reward_scale", c.torque_reward_scale, -1e3, 1e3);
        c.lin_vel_scale = r.number("lin_vel_scale", c.lin_vel_scale, 0.0, 100.0);
        c.ang_vel_scale = r.number("ang_vel_scale", c.ang_vel_scale, 0.0, 100.0);
        c.dof_pos_scale = r.number("dof_pos_scale", c.dof_pos_scale, 0.0, 100.0);
        c.dof_vel_scale = r.number("dof_vel_scale", c.dof_vel_scale, 0.0, 100.0);
        c.clip_observations = r.number("clip_observations", c.clip_observations, 0.0, 1e9);
        c.contact_force_threshold = r.number("contact_force_threshold", c.contact_force_threshold, 0.0, 1e6);
        c.start_height = r.number("start_height", c.start_height, 0.0, 10.0);
        c.reset_dof_scale_low = r.number("reset_dof_scale_low", c.reset_dof_scale_low, -10.0, 10.0);
        c.reset_dof_scale_high = r.number("reset_dof_scale_high", c.reset_dof_scale_high, -10.0, 10.0);
        c.reset_dof_velocity = r.number("reset_dof_velocity", c.reset_dof_velocity, 0.0, 100.0);
        c.friction = r.number("friction", c.friction, 0.0, 10.0);
        c.max_joint_speed = r.number("max_joint_speed", c.max_joint_speed, 1.0, 1e5);
        c.physics.gravity_z = r.number("gravity_z", c.physics.gravity_z, -100.0, 100.0);
        c.physics.solver_iterations = r.number("solver_iterations", c.physics.solver_iterations, 1, 1000);
        c.physics.sparse_solve = r.boolean("sparse_solve", c.physics.sparse_solve);
        r.finish();
        auto ordered = [](const char* lo_name, double lo, const char* hi_name, double hi) {
            if (lo > hi)
                throw config_error("elemental.config.range", std::string("task.") + lo_name + " = " + std::to_string(lo) +
                                                                 " must not exceed task." + hi_name + " = " +
                                                                 std::to_string(hi));
        };
        ordered("command_x_low", c.command_x_low, "command_x_high", c.command_x_high);
        ordered("command_y_low", c.command_y_low, "command_y_high", c.command_y_high);
        ordered("command_yaw_low", c.command_yaw_low, "command_yaw_high", c.command_yaw_high);
        ordered("reset_dof_scale_low", c.reset_dof_scale_low, "reset_dof_scale_high", c.reset_dof_scale_high);
        return c;
    }
};

/// One Anymal world (the `World` of `vec_env`).
class anymal {
public:
    using config = anymal_config;
    static constexpr int obs_dim = 48;
    static constexpr int act_dim = 12;
    static constexpr int num_legs = 4;
    static constexpr int num_dofs = 12;
    /// Bullet link of leg `leg` (LF, LH, RF, RH) and segment 0 HIP, 1 THIGH, 2 SHANK (= its DOF).
    [[nodiscard]] static constexpr int link(int leg, int segment) { return 3 * leg + segment; }

    static task_spec make_spec(const config& c) {
        task_spec s;
        s.name = "anymal";
        s.description = "to make the quadruped follow randomly chosen x,y, and yaw target velocities";
        s.obs_dim = obs_dim;
        s.act_dim = act_dim;
        s.max_episode_length = c.max_episode_length;
        s.control_dt = c.control_dt;
        s.substeps = c.substeps;
        const std::string joints = "order LF_HAA, LF_HFE, LF_KFE, LH_HAA, LH_HFE, LH_KFE, RF_HAA, RF_HFE, RF_KFE, "
                                   "RH_HAA, RH_HFE, RH_KFE (LF left front, LH left hind, RF right front, RH right "
                                   "hind; HAA abducts the leg about x, HFE swings it about y, KFE bends the knee)";
        const std::string clip = "; every entry clipped to +-" + spec_number(c.clip_observations);
        s.layout = {
            {"base_linear_velocity", 0, 3,
             "base velocity (m/s) in the base frame (x forward, y left, z up) x " + spec_number(c.lin_vel_scale) + clip},
            {"base_angular_velocity", 3, 6,
             "base angular velocity (rad/s) in the base frame x " + spec_number(c.ang_vel_scale)},
            {"projected_gravity", 6, 9,
             "the gravity direction (0, 0, -1) rotated by the base orientation; (0, 0, -1) when level; the episode "
             "fails when the base or a thigh touches the ground"},
            {"commands", 9, 12,
             "the target forward and sideways velocity (m/s, base frame) x " + spec_number(c.lin_vel_scale) +
                 " and the target yaw rate (rad/s) x " + spec_number(c.ang_vel_scale) +
                 "; drawn at reset from U(" + spec_number(c.command_x_low) + ", " + spec_number(c.command_x_high) +
                 "), U(" + spec_number(c.command_y_low) + ", " + spec_number(c.command_y_high) + "), U(" +
                 spec_number(c.command_yaw_low) + ", " + spec_number(c.command_yaw_high) + ")"},
            {"joint_positions", 12, 24, "joint angle - default angle (rad) x " + spec_number(c.dof_pos_scale) + ", " + joints},
            {"joint_velocities", 24, 36, "joint velocities (rad/s) x " + spec_number(c.dof_vel_scale) + ", " + joints},
            {"actions", 36, 48,
             "the actions just applied (joint target = " + spec_number(c.action_scale) + " x action + default angle), " +
                 joints},
        };
        s.success = success_kind::mean_per_step;
        s.success_name = "minus the velocity-tracking error (m^2/s^2 + rad^2/s^2)";
        s.visual = visual_demo_kind::superimposed;
        return s;
    }

    static std::string_view observation_source() {
        static const std::string src = cut_marked_source(__FILE__);
        return src;
    }

    anymal(const config& c, const task_spec&) : cfg_(c), world_(c.physics) { build(); }

    void reset(rng& g) {
        std::array<double, num_dofs> q{}, qd{};
        for (int j = 0; j < num_dofs; ++j)
            q[j] = cfg_.default_angles[j] * uniform(g, static_cast<float>(cfg_.reset_dof_scale_low),
                                                    static_cast<float>(cfg_.reset_dof_scale_high));
        const auto v = static_cast<float>(cfg_.reset_dof_velocity);
        for (int j = 0; j < num_dofs; ++j) qd[j] = uniform(g, -v, v);
        commands_[0] = uniform(g, static_cast<float>(cfg_.command_x_low), static_cast<float>(cfg_.command_x_high));
        commands_[1] = uniform(g, static_cast<float>(cfg_.command_y_low), static_cast<float>(cfg_.command_y_high));
        commands_[2] = uniform(g, static_cast<float>(cfg_.command_yaw_low), static_cast<float>(cfg_.command_yaw_high));
        set_state(btVector3(0, 0, cfg_.start_height), btQuaternion::getIdentity(), q, qd);
    }

    /// Puts the URDF base origin at `origin` with orientation `base_quat` (x, y, z, w), at rest,
    /// the joints at `q` with velocities `qd`; drive targets at the default angles, actions 0.
    void set_state(const btVector3& origin, const btQuaternion& base_quat, const std::array<double, num_dofs>& q,
                   const std::array<double, num_dofs>& qd = {}) {
        const btQuaternion principal = base_quat * base_principal_;
        body_->setWorldToBaseRot(principal.inverse());
        body_->setBasePos(origin + quatRotate(base_quat, base_com_));
        body_->setBaseVel(btVector3(0, 0, 0));
        body_->setBaseOmega(btVector3(0, 0, 0));
        for (int j = 0; j < num_dofs; ++j) {
            body_->setJointPos(j, q[j]);
            body_->setJointVel(j, qd[j]);
            drives_[j]->set_target(cfg_.default_angles[j]);
            drives_[j]->internalSetAppliedImpulse(0, 0);
        }
        body_->clearForcesAndTorques();
        sync_transforms();
        world_.clear_contacts(); // a new episode inherits no contact point or warm start
        actions_.fill(0.0f);
        torques_.fill(0.0);
        base_contact_ = knee_contact_ = 0.0;
        blown_up_ = false;
    }

    void step(const float* action) {
        for (int j = 0; j < num_dofs; ++j) {
            actions_[j] = action[j];
            drives_[j]->set_target(cfg_.action_scale * action[j] + cfg_.default_angles[j]);
        }
        const double h = cfg_.control_dt / cfg_.substeps;
        for (int s = 0; s < cfg_.substeps; ++s) {
            body_->clearForcesAndTorques();
            if (!cfg_.implicit_drives)
                for (int j = 0; j < num_dofs; ++j) {
                    const double tau = cfg_.kp * (drives_[j]->target() - body_->getJointPos(j)) - cfg_.kd * body_->getJointVel(j);
                    torques_[j] = std::clamp(tau, -cfg_.max_torque, cfg_.max_torque);
                    body_->addJointTorque(j, torques_[j]);
                }
            world_.step(h);
        }
        // Drive torques and contact forces of the last substep (contact_collection 1).
        if (cfg_.implicit_drives)
            for (int j = 0; j < num_dofs; ++j) torques_[j] = drives_[j]->getAppliedImpulse(0) / h;
        read_contacts(h);
        blown_up_ = false;
        for (int j = 0; j < num_dofs; ++j)
            blown_up_ = blown_up_ || !(std::abs(body_->getJointVel(j)) <= cfg_.max_joint_speed);
        blown_up_ = blown_up_ || !std::isfinite(body_->getBasePos().z());
    }

    // <elemental:observation>
    // IsaacGym's compute_anymal_observations. The base frame: x forward, y left, z up. commands
    // holds the target (forward velocity, sideways velocity, yaw rate) drawn at reset.
    void observe(float* obs_buf) const {
        const btQuaternion base_quat = base_orientation(); // (x, y, z, w)
        const btVector3 base_lin_vel = quatRotate(base_quat.inverse(), body_->getBaseVel()) * cfg_.lin_vel_scale;
        const btVector3 base_ang_vel = quatRotate(base_quat.inverse(), body_->getBaseOmega()) * cfg_.ang_vel_scale;
        const btVector3 gravity_vec(0, 0, -1);
        const btVector3 projected_gravity = quatRotate(base_quat, gravity_vec); // as the reference writes it
        const double commands_scale[3] = {cfg_.lin_vel_scale, cfg_.lin_vel_scale, cfg_.ang_vel_scale};

        float obs[48];
        for (int k = 0; k < 3; ++k) {
            obs[0 + k] = static_cast<float>(base_lin_vel[k]);
            obs[3 + k] = static_cast<float>(base_ang_vel[k]);
            obs[6 + k] = static_cast<float>(projected_gravity[k]);
            obs[9 + k] = static_cast<float>(commands_[k] * commands_scale[k]);
        }
        for (int j = 0; j < 12; ++j) {
            const double dof_pos = body_->getJointPos(j), dof_vel = body_->getJointVel(j);
            obs[12 + j] = static_cast<float>((dof_pos - cfg_.default_angles[j]) * cfg_.dof_pos_scale);
            obs[24 + j] = static_cast<float>(dof_vel * cfg_.dof_vel_scale);
            obs[36 + j] = actions_[j];
        }
        const auto clip = static_cast<float>(cfg_.clip_observations); // clipObservations
        for (int i = 0; i < 48; ++i) obs_buf[i] = std::clamp(obs[i], -clip, clip);
    }
    // </elemental:observation>

    /// Ground-truth reward of this step (IsaacGym's compute_anymal_reward, on the world's state:
    /// the observation's velocities are clipped at +-5 / scale, the reference's reward is not);
    /// `success` is minus the velocity-tracking error. True when the base or a thigh touched.
    bool evaluate(const float*, const float*, float& reward, float& success) const {
        if (blown_up_) {
            reward = success = std::numeric_limits<float>::quiet_NaN();
            return true;
        }
        const btQuaternion base_quat = base_orientation();
        const btVector3 v = quatRotate(base_quat.inverse(), body_->getBaseVel());
        const btVector3 w = quatRotate(base_quat.inverse(), body_->getBaseOmega());
        const terms t = reward_terms(commands_, {v.x(), v.y()}, w.z(), torques_);
        reward = static_cast<float>(t.total);
        success = static_cast<float>(-(t.lin_vel_error + t.ang_vel_error));
        return terminated();
    }

    /// The reward's terms for a command, a base-frame planar velocity, a yaw rate and the drive
    /// torques, for tests and reports.
    struct terms {
        double lin_vel_error, ang_vel_error, lin_vel_xy, ang_vel_z, torque, total;
    };
    [[nodiscard]] terms reward_terms(const std::array<double, 3>& cmd, const std::array<double, 2>& v_xy,
                                     double yaw_rate, const std::array<double, num_dofs>& tau) const {
        terms t{};
        const double dt = cfg_.control_dt;
        t.lin_vel_error = (cmd[0] - v_xy[0]) * (cmd[0] - v_xy[0]) + (cmd[1] - v_xy[1]) * (cmd[1] - v_xy[1]);
        t.ang_vel_error = (cmd[2] - yaw_rate) * (cmd[2] - yaw_rate);
        t.lin_vel_xy = std::exp(-t.lin_vel_error / 0.25) * cfg_.lin_vel_xy_reward_scale * dt;
        t.ang_vel_z = std::exp(-t.ang_vel_error / 0.25) * cfg_.ang_vel_z_reward_scale * dt;
        double sq = 0;
        for (double x : tau) sq += x * x;
        t.torque = sq * cfg_.torque_reward_scale * dt;
        t.total = std::max(0.0, t.lin_vel_xy + t.ang_vel_z + t.torque);
        return t;
    }

    /// The base or a thigh touched something with more than the threshold force in the last step.
    [[nodiscard]] bool terminated() const {
        return base_contact_ > cfg_.contact_force_threshold || knee_contact_ > cfg_.contact_force_threshold;
    }
    [[nodiscard]] double base_contact_force() const noexcept { return base_contact_; }
    [[nodiscard]] double knee_contact_force() const noexcept { return knee_contact_; } ///< the largest thigh's
    [[nodiscard]] const std::array<double, 3>& commands() const noexcept { return commands_; }
    void set_commands(const std::array<double, 3>& c) noexcept { commands_ = c; }
    [[nodiscard]] const std::array<double, num_dofs>& torques() const noexcept { return torques_; }

    /// Orientation of the URDF base frame (x forward, y left, z up) in the world, (x, y, z, w).
    [[nodiscard]] btQuaternion base_orientation() const {
        return body_->getWorldToBaseRot().inverse() * base_principal_.inverse();
    }
    /// The URDF base origin in the world (the reference's root position).
    [[nodiscard]] btVector3 base_origin() const {
        return body_->getBasePos() - quatRotate(base_orientation(), base_com_);
    }
    [[nodiscard]] double total_mass() const {
        double m = body_->getBaseMass();
        for (int l = 0; l < body_->getNumLinks(); ++l) m += body_->getLinkMass(l);
        return m;
    }
    /// Where foot `leg`'s sphere centre is in the world.
    [[nodiscard]] btVector3 foot_position(int leg) const {
        return body_->localPosToWorld(link(leg, 2), foot_local_[static_cast<std::size_t>(leg)]);
    }

    /// A view from the robot's right (the -y side), turned 20 deg towards its front and a little
/// from above; the picture frames its motion.
    [[nodiscard]] render::camera_hint camera_hint() const {
        return {.azimuth_deg = 20, .elevation_deg = 20, .fov_y_deg = 35, .margin = 0.08, .target = std::nullopt,
                .distance = std::nullopt, .ground_z = std::nullopt};
    }

    [[nodiscard]] const bullet_world& physics() const noexcept { return world_; }
    [[nodiscard]] const btMultiBody& body() const noexcept { return *body_; }
    [[nodiscard]] btMultiBody& body() noexcept { return *body_; }
    /// Updates link transforms after the state was set directly (renderer and contacts read them).
    void sync_transforms() {
        btAlignedObjectArray<btQuaternion> q;
        btAlignedObjectArray<btVector3> m;
        body_->forwardKinematics(q, m);
        body_->updateCollisionObjectWorldTransforms(q, m);
    }

private:
    static constexpr int ground_group = 1, robot_group = 2;

    /// One collapsed body of robots.md 5.1: mass, centre of mass and inertia about it, in base
    /// axes at the zero pose.
    struct body_data {
        double mass;
        std::array<double, 3> com;
        double ixx, iyy, izz, ixy, ixz, iyz;
    };
    /// robots.md 5.1, rows in Bullet link order: base, then per leg (LF, LH, RF, RH) HIP, THIGH, SHANK.
    static constexpr std::array<body_data, 13> bodies{{
        {26.3732, {-0.017794, -0.000178, 0.008504}, 0.21671, 1.7852, 1.8337, 0.009224, 0.05893, -0.000164},
        {2.781, {0.356561, 0.121394, -0.000461}, 0.0032955, 0.0049383, 0.005833, -4.453e-05, -9.791e-05, 0.0001358},
        {3.071, {0.359754, 0.218625, -0.245696}, 0.029904, 0.029564, 0.0048611, -4.429e-05, -9.448e-05, 0.004142},
        {0.58842, {0.421053, 0.293572, -0.36566}, 0.0088104, 0.010161, 0.0015498, 5.357e-05, 0.001819, -2.266e-05},
        {2.781, {-0.356663, 0.121394, -0.000461}, 0.0032955, 0.0049401, 0.0058348, -4.503e-05, -0.0001, 0.0001358},
        {3.071, {-0.359846, 0.218625, -0.245696}, 0.029904, 0.029564, 0.0048611, -4.44e-05, -0.0001148, 0.004142},
        {0.58842, {-0.421053, 0.293572, -0.36566}, 0.0088104, 0.010161, 0.0015498, -5.357e-05, -0.001819, -2.266e-05},
        {2.781, {0.356663, -0.121394, -0.000461}, 0.0032955, 0.0049401, 0.0058348, -4.503e-05, 0.0001, -0.0001358},
        {3.071, {0.359846, -0.218625, -0.245696}, 0.029904, 0.029564, 0.0048611, -4.44e-05, 0.0001148, -0.004142},
        {0.58842, {0.421053, -0.293572, -0.36566}, 0.0088104, 0.010161, 0.0015498, -5.357e-05, 0.001819, 2.266e-05},
        {2.781, {-0.356561, -0.121394, -0.000461}, 0.0032955, 0.0049383, 0.005833, -4.453e-05, 9.791e-05, -0.0001358},
        {3.071, {-0.359754, -0.218625, -0.245696}, 0.029904, 0.029564, 0.0048611, -4.429e-05, 9.448e-05, -0.004142},
        {0.58842, {-0.421053, -0.293572, -0.36566}, 0.0088104, 0.010161, 0.0015498, 5.357e-05, -0.001819, 2.266e-05},
    }};

    /// A body's principal frame: rotation R (columns = principal axes in base axes, as close to
    /// the base axes as the tensor allows) and the principal moments.
    struct principal_frame {
        Eigen::Matrix3d R;
        Eigen::Vector3d moments;
    };
    static principal_frame principal(const body_data& b) {
        Eigen::Matrix3d I;
        I << b.ixx, b.ixy, b.ixz, b.ixy, b.iyy, b.iyz, b.ixz, b.iyz, b.izz;
        const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(I);
        principal_frame f;
        // Column k: the eigenvector closest to base axis k, turned to point along it.
        std::array<bool, 3> used{};
        for (int k = 0; k < 3; ++k) {
            int best = 0;
            double best_dot = -1;
            for (int e = 0; e < 3; ++e)
                if (!used[e] && std::abs(es.eigenvectors()(k, e)) > best_dot) {
                    best = e;
                    best_dot = std::abs(es.eigenvectors()(k, e));
                }
            used[best] = true;
            Eigen::Vector3d col = es.eigenvectors().col(best);
            if (col[k] < 0) col = -col;
            f.R.col(k) = col;
            f.moments[k] = es.eigenvalues()[best];
        }
        return f;
    }
    static btQuaternion to_bt(const Eigen::Matrix3d& R) {
        const btMatrix3x3 m(R(0, 0), R(0, 1), R(0, 2), R(1, 0), R(1, 1), R(1, 2), R(2, 0), R(2, 1), R(2, 2));
        btQuaternion q;
        m.getRotation(q);
        return q;
    }
    static btVector3 to_bt(const Eigen::Vector3d& v) { return btVector3(v.x(), v.y(), v.z()); }

    /// One collision primitive of robots.md 5.3 in base coordinates at the zero pose.
    enum class shape_kind { box, capsule_x, capsule_y, capsule_z, sphere };
    struct primitive {
        shape_kind kind;
        double a, b, c; ///< box: full sizes x y z; capsule: radius, straight length; sphere: radius
        Eigen::Vector3d center;
    };

    btCollisionShape* make_shape(const primitive& p) {
        switch (p.kind) {
        case shape_kind::box: {
            auto* s = world_.own(std::make_unique<btBoxShape>(btVector3(p.a / 2, p.b / 2, p.c / 2)));
            s->setMargin(0.005);
            return s;
        }
        case shape_kind::capsule_x: return world_.own(std::make_unique<btCapsuleShapeX>(p.a, p.b));
        case shape_kind::capsule_y: return world_.own(std::make_unique<btCapsuleShape>(p.a, p.b));
        case shape_kind::capsule_z: return world_.own(std::make_unique<btCapsuleShapeZ>(p.a, p.b));
        case shape_kind::sphere: return world_.own(std::make_unique<btSphereShape>(p.a));
        }
        return nullptr;
    }

    /// A compound of `prims` in the frame of body `b` (its centre of mass, principal axes `R`).
    btCollisionShape* compound(const std::vector<primitive>& prims, const body_data& b, const Eigen::Matrix3d& R) {
        auto* c = world_.own(std::make_unique<btCompoundShape>(false, static_cast<int>(prims.size())));
        const Eigen::Vector3d com(b.com[0], b.com[1], b.com[2]);
        for (const auto& p : prims) {
            btTransform t;
            t.setRotation(to_bt(Eigen::Matrix3d(R.transpose())));
            t.setOrigin(to_bt(Eigen::Vector3d(R.transpose() * (p.center - com))));
            c->addChildShape(t, make_shape(p));
        }
        return c;
    }

    void build() {
        std::array<principal_frame, 13> frames;
        for (std::size_t i = 0; i < bodies.size(); ++i) frames[i] = principal(bodies[i]);
        const body_data& base = bodies[0];
        base_com_ = btVector3(base.com[0], base.com[1], base.com[2]);
        base_principal_ = to_bt(frames[0].R);
        body_ = world_.add(std::make_unique<btMultiBody>(num_dofs, base.mass, to_bt(frames[0].moments), false, false));

        // Legs LF, LH, RF, RH: sx = +1 front, -1 hind; sy = +1 left, -1 right (robots.md 5.2).
        const int sx[num_legs] = {1, -1, 1, -1}, sy[num_legs] = {1, 1, -1, -1};
        for (int leg = 0; leg < num_legs; ++leg) {
            const Eigen::Vector3d anchors[3] = {{sx[leg] * 0.2999, sy[leg] * 0.104, 0.0},
                                                {sx[leg] * 0.3598, sy[leg] * 0.18781, 0.0},
                                                {sx[leg] * 0.3598, sy[leg] * 0.28811, -0.285}};
            const Eigen::Vector3d axes[3] = {Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitY()};
            for (int seg = 0; seg < 3; ++seg) {
                const int l = link(leg, seg), parent = seg == 0 ? -1 : l - 1;
                const body_data& b = bodies[static_cast<std::size_t>(l + 1)];
                const body_data& pb = bodies[static_cast<std::size_t>(parent + 1)];
                const Eigen::Matrix3d& R = frames[static_cast<std::size_t>(l + 1)].R;
                const Eigen::Matrix3d& Rp = frames[static_cast<std::size_t>(parent + 1)].R;
                const Eigen::Vector3d com(b.com[0], b.com[1], b.com[2]), pcom(pb.com[0], pb.com[1], pb.com[2]);
                body_->setupRevolute(l, b.mass, to_bt(frames[static_cast<std::size_t>(l + 1)].moments), parent,
                                     to_bt(Eigen::Matrix3d(R.transpose() * Rp)),
                                     to_bt(Eigen::Vector3d(R.transpose() * axes[seg])),
                                     to_bt(Eigen::Vector3d(Rp.transpose() * (anchors[seg] - pcom))),
                                     to_bt(Eigen::Vector3d(R.transpose() * (com - anchors[seg]))), true);
            }
            const body_data& shank = bodies[static_cast<std::size_t>(link(leg, 2) + 1)];
            const Eigen::Vector3d foot(sx[leg] * 0.44775, sy[leg] * 0.30116, -0.60047);
            foot_local_[static_cast<std::size_t>(leg)] = to_bt(Eigen::Vector3d(
                frames[static_cast<std::size_t>(link(leg, 2) + 1)].R.transpose() *
                (foot - Eigen::Vector3d(shank.com[0], shank.com[1], shank.com[2]))));
        }
        body_->finalizeMultiDof();
        body_->setLinearDamping(0);
        body_->setAngularDamping(0);
        body_->setMaxCoordinateVelocity(1e3);
        body_->setCanSleep(false);
        body_->setHasSelfCollision(false);

        for (int leg = 0; leg < num_legs; ++leg) {
            const int j = link(leg, 0);
            const bool left = sy[leg] > 0;
            world_.add_constraint(std::make_unique<speculative_joint_limit>(body_, j, left ? -0.72 : -0.49, left ? 0.49 : 0.72));
        }
        for (int j = 0; j < num_dofs; ++j) {
            auto d = std::make_unique<implicit_pd_drive>(body_, j, cfg_.kp, cfg_.kd, cfg_.max_torque);
            d->finalizeMultiDof(); // allocates the row's impulse slot, which reset clears
            d->set_enabled(cfg_.implicit_drives);
            drives_[static_cast<std::size_t>(j)] = d.get();
            world_.add_constraint(std::move(d));
        }

        // Collision primitives (robots.md 5.3), cylinders as capsules.
        using K = shape_kind;
        std::vector<primitive> base_prims = {{K::box, 0.58, 0.14, 0.18, {0, 0, 0}}};
        for (int x : {1, -1})
            for (int y : {1, -1}) base_prims.push_back({K::capsule_x, 0.09, 0.145, 0, {x * 0.2175, y * 0.07, 0}});
        for (int x : {1, -1}) {
            base_prims.push_back({K::box, 0.11, 0.14, 0.18, {x * 0.4695, 0, 0}});
            for (int y : {1, -1}) base_prims.push_back({K::capsule_x, 0.09, 0.11, 0, {x * 0.4695, y * 0.07, 0}});
        }
        base_prims.push_back({K::capsule_z, 0.07, 0.12, 0, {-0.364, 0, 0.1335}});
        auto* base_collider = world_.add_collider(body_, -1, compound(base_prims, base, frames[0].R), robot_group, ground_group);
        base_collider->setCustomDebugColor(btVector3(0.85, 0.45, 0.12));
        base_collider_ = base_collider;
        for (int leg = 0; leg < num_legs; ++leg) {
            const double x = sx[leg], y = sy[leg];
            const std::vector<primitive> hip = {{K::capsule_y, 0.05, 0.14, 0, {x * 0.3598, y * 0.11781, 0}}};
            const std::vector<primitive> thigh = {{K::capsule_y, 0.065, 0.08, 0, {x * 0.3598, y * 0.22781, 0}},
                                                  {K::box, 0.075, 0.06, 0.282627, {x * 0.3598, y * 0.21781, -0.141314}},
                                                  {K::capsule_y, 0.05, 0.14, 0, {x * 0.3598, y * 0.21811, -0.285}}};
            const std::vector<primitive> shank = {{K::capsule_z, 0.0175, 0.282504, 0, {x * 0.44775, y * 0.30116, -0.453985}},
                                                  {K::sphere, 0.03, 0, 0, {x * 0.44775, y * 0.30116, -0.60047}}};
            const std::vector<primitive>* parts[3] = {&hip, &thigh, &shank};
            const btVector3 colors[3] = {{0.2, 0.2, 0.22}, {0.85, 0.45, 0.12}, {0.2, 0.2, 0.22}};
            for (int seg = 0; seg < 3; ++seg) {
                const int l = link(leg, seg);
                auto* c = world_.add_collider(body_, l, compound(*parts[seg], bodies[static_cast<std::size_t>(l + 1)],
                                                                 frames[static_cast<std::size_t>(l + 1)].R),
                                              robot_group, ground_group);
                // Left legs a shade lighter than right ones, so the picture tells them apart.
                c->setCustomDebugColor(colors[seg] * (y > 0 ? 1.0 : 0.8));
                if (seg == 1) thighs_[static_cast<std::size_t>(leg)] = c;
            }
        }
        for (int i = -1; i < body_->getNumLinks(); ++i) {
            auto* c = i < 0 ? body_->getBaseCollider() : body_->getLink(i).m_collider;
            c->setFriction(cfg_.friction);
            c->setRestitution(0);
        }
        auto* plane = world_.own(std::make_unique<btStaticPlaneShape>(btVector3(0, 0, 1), 0.0));
        btTransform at;
        at.setIdentity();
        ground_ = world_.add_static(plane, at, ground_group, robot_group);
        ground_->setFriction(cfg_.friction);
        ground_->setRestitution(0);

        auto& info = world_.dynamics().getSolverInfo();
        info.m_solverMode |= SOLVER_USE_2_FRICTION_DIRECTIONS;
        // Warm-start the drive and limit rows from the last step (as tasks/ballbalance): the
        // Gauss-Seidel pass then converges on the standing load instead of restarting from zero.
        info.m_solverMode |= SOLVER_USE_ARTICULATED_WARMSTARTING;
        info.m_articulatedWarmstartingFactor = 1.0;
        // Bullet's multibody solver has no split-impulse pass for its rows: correct in the velocity solve.
        info.m_splitImpulse = false;
        world_.set_lean_collision(cfg_.lean_collision);
        std::array<double, num_dofs> q{};
        for (int j = 0; j < num_dofs; ++j) q[j] = cfg_.default_angles[j];
        set_state(btVector3(0, 0, cfg_.start_height), btQuaternion::getIdentity(), q);
    }

    /// The norm of the summed contact impulse on the base and on each thigh over the last
    /// substep, divided by its length: IsaacGym's net contact force.
    void read_contacts(double h) {
        btVector3 base(0, 0, 0);
        std::array<btVector3, num_legs> thigh;
        thigh.fill(btVector3(0, 0, 0));
        auto* disp = world_.dynamics().getDispatcher();
        for (int m = 0; m < disp->getNumManifolds(); ++m) {
            const btPersistentManifold* man = disp->getManifoldByIndexInternal(m);
            for (int side = 0; side < 2; ++side) {
                const btCollisionObject* o = side == 0 ? man->getBody0() : man->getBody1();
                btVector3* acc = nullptr;
                if (o == base_collider_) acc = &base;
                for (int leg = 0; leg < num_legs; ++leg)
                    if (o == thighs_[static_cast<std::size_t>(leg)]) acc = &thigh[static_cast<std::size_t>(leg)];
                if (!acc) continue;
                for (int p = 0; p < man->getNumContacts(); ++p) {
                    const btManifoldPoint& cp = man->getContactPoint(p);
                    // The solver applies +impulse along the normal (from B to A) to body A.
                    btVector3 J = cp.m_normalWorldOnB * cp.m_appliedImpulse +
                                  cp.m_lateralFrictionDir1 * cp.m_appliedImpulseLateral1 +
                                  cp.m_lateralFrictionDir2 * cp.m_appliedImpulseLateral2;
                    *acc += side == 0 ? J : -J;
                }
            }
        }
        base_contact_ = base.length() / h;
        knee_contact_ = 0;
        for (const auto& t : thigh) knee_contact_ = std::max(knee_contact_, static_cast<double>(t.length()) / h);
    }

    config cfg_;
    bullet_world world_;
    btMultiBody* body_ = nullptr;
    btRigidBody* ground_ = nullptr;
    const btCollisionObject* base_collider_ = nullptr;
    std::array<const btCollisionObject*, num_legs> thighs_{};
    std::array<implicit_pd_drive*, num_dofs> drives_{};
    btVector3 base_com_{0, 0, 0};               ///< base centre of mass in the URDF base frame
    btQuaternion base_principal_ = btQuaternion::getIdentity(); ///< base principal axes in the URDF base frame
    std::array<btVector3, num_legs> foot_local_{};
    std::array<double, 3> commands_{};
    std::array<float, act_dim> actions_{};
    std::array<double, num_dofs> torques_{};
    double base_contact_ = 0, knee_contact_ = 0;
    bool blown_up_ = false;
};

} // namespace elemental::tasks
