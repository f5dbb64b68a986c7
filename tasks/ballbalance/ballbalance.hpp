#pragma once
/// \file
/// BallBalance, after IsaacGymEnvs' `tasks/ball_balance.py` and `cfg/task/BallBalance.yaml`
/// (reference/isaacgym_tasks.md, reference/robots.md section 3).
///
/// A round tray (cylinder r 0.5 m, 2 cm thick, density 100: 1.57 kg) stands on three legs at
/// headings 0, 120 and 240 deg. Each leg is two capsules (r 0.02 m, 0.36 m between the cap
/// centres, density 1000: 0.486 kg each) forming a "<" seen from the side: the upper leg hangs
/// from a passive hip hinge 1 cm under the tray rim (range +-45 deg) inward and down at 45 deg, the
/// lower leg runs from the driven knee hinge (range -70 .. 90 deg) outward and down to a foot
/// held at a fixed world point. Both hinge axes are tangential. A ball (r 0.1 m, density 200:
/// 0.838 kg) is dropped near the tray's centre. Control at 100 Hz (two physics steps of 0.005 s
/// per control step, see below), 500-step episodes.
///
/// Actions move the three knee position targets: target += dt x 20 x action (0.2 rad per step
/// at most), clamped to the knee's limits; targets return to 0 on reset. Observation (24,
/// IsaacGym's order): knee angles, knee velocities, ball position, ball velocity, then the three
/// tray-joint force/torque readings / 20 (below). Reward 1 / (1 + d) x 1 / (1 + |v_ball|) with d the
/// ball's distance to (0, 0, 0.7); the episode ends when the ball centre falls below 1.5 ball radii
/// (0.15 m) or at 500 steps. Success = mean episode length (max 499). Reset: the robot returns to
/// its start pose at rest; the ball starts at horizontal distance U(0.001, 0.5) m in a random
/// direction, height U(1, 2) m, moving towards the centre at (d - 0.001) / 0.499 x U(0, 5) m/s
/// and downward at 5 m/s.
///
/// Where ours differs from IsaacGym's, and why:
/// - Physics: a Featherstone btMultiBody (floating tray base, 6 revolute links) and a second,
///   link-free multibody for the ball, stepped by stepSimulation; IsaacGym builds the same tree
///   from generated MJCF in PhysX. Masses are the reference's; inertias are the exact solid
///   cylinder, capsule and sphere values (Bullet's own capsule inertia is a box approximation).
/// - Feet: IsaacGym pins each foot with an "attractor" (a translation-only spring of stiffness
///   5e7, damping 5e3, rotation free). Here each foot is a btMultiBodyPoint2Point to the world at
///   the same body point and world target: the rigid limit of that stiff spring, a ball joint. The
///   mechanism is then a closed loop (tray 6 + hinges 6 - feet 9 = 3 degrees of freedom, set by the
///   three knees).
/// - Solver and step: PhysX (TGS, 8 position iterations, one 0.01 s step) keeps such a loop
///   closed; Bullet's sequential-impulse solver needs help, measured with uniform random actions
///   (which swing the knees at up to 15 rad/s), 2000 steps:
///     * 1 step of 0.01 s, 20 iterations: the feet drift > 5 mm from their anchors in 75% of the
///       steps, > 2 cm in 18%, up to 10 cm (the velocity-level loop constraints drift with the
///       square of the step at these speeds, and Gauss-Seidel does not close the loop in 20 passes);
///     * 2 steps of 0.005 s, 20 iterations (the default): > 5 mm in 17%, > 2 cm in 1.6%, at most
///       3.8 cm; 4 x 0.005 s at 8 iterations: 8%, 0.05%, 2.2 cm at 1.4x the cost; 8 substeps:
///       < 1 cm always, at 3x the cost.
///   Random actions are the worst case (a balancing policy moves the knees far more slowly); the
///   tests check the feet at rest, under a tracked knee step and under the ball's impact. Also needed: Bullet's
///   articulated warm start at full strength (SOLVER_USE_ARTICULATED_WARMSTARTING, factor 1); by
///   default Gauss-Seidel restarts the joint rows from zero impulse every step and never converges
///   on the loop's static load (the legs sag unevenly, the tray tilts by ~1 mrad and a centred
///   ball rolls 1 cm in 2 s; with it the resting tray is level to 1e-8 rad). Split impulses are
///   off (the multibody solver drops the positional correction of deep violations with them on).
///   A violation that still gets out of hand (a foot 5 cm from its anchor, a joint 0.3 rad past a
///   limit) is reported as a physics blow-up (vec_env counts it, ends and resets the episode).
/// - Knee drives: PhysX's position drive (stiffness 4000 N m/rad, damping 100 N m s/rad) is
///   implicit. As an explicit torque kp (target - q) - kd qdot the model explodes at once at
///   1, 2 or 5 substeps per 0.01 s (knee speeds of 200-900 rad/s within two steps), within 20
///   steps at 10 substeps ("explicit PD" in the tests): the knee's effective inertia in the
///   closed loop is a few 0.01 kg m^2, so kd dt / I is far beyond explicit damping's stability
///   bound of 2. Bullet's stock btMultiBodyJointMotor is a hard velocity constraint whose gains
///   have no physical units, so it cannot reproduce the reference's stiffness and damping either.
///   Instead each knee drive is one soft constraint row in the multibody solver
///   (`implicit_pd_drive` in sim/bullet_world.hpp, a btMultiBodyJointMotor whose row is made
///   soft), solved with the feet, limits and contacts: the torque kp (target - q_next) -
///   kd qdot_next with q_next = q + h qdot_next, i.e. the backward-Euler PD that PhysX's drive
///   computes.
/// - Joint limits: speculative limit rows on all six hinges (`speculative_joint_limit` in
///   sim/bullet_world.hpp; Bullet's own lets the passive hips, pushed through the loop, overshoot
///   their +-45 deg by 0.2 rad). Knee targets are clamped to the knee limits, as the reference clamps them.
/// - Tray sensors: IsaacGym's three force sensors sit on the tray above each hip and report the
///   net wrench on the tray (the same force for all three; the observation then takes component
///   x of each sensor's force, and components x, y, z of each sensor's torque, as the reference's
///   indexing reads). Bullet has no force sensor; we read the joint feedback of the three tray
///   joints (the hips: btMultiBodyJointFeedback, world frame, moments about the hinge), turned
///   into the force and moment the leg exerts on the tray, in the tray's frame. So our three
///   readings are each hip's own wrench on the tray (they differ per leg and sum, with gravity
///   and the ball contact, to the tray's net wrench), not three copies of one net force. The
///   observation keeps the reference's slots: obs[12:15] = force x of hips 1-3, obs[15:18],
///   obs[18:21], obs[21:24] = torque x, y, z of hips 1-3 (hip i's reading in slot i), all / 20.
/// - Contacts: ball-tray and ball-leg contacts with friction 1.0 and restitution 0 (the generated
///   MJCF sets neither, so IsaacGym takes MuJoCo's default sliding friction 1 and PhysX's
///   restitution 0; Bullet multiplies the two bodies' values, 1 x 1 and 0 x 0). The robot does
///   not collide with itself (adjacent links touch at the hips by construction) and there is no
///   ground in the physics: the feet are pinned, and the ball ends the episode at 0.15 m, above
///   where a ground would stop it (0.1 m); the picture draws a ground. The tray collides as a
///   native cylinder (PhysX meshes it with 40 sides).
/// - Reset order: IsaacGym resets at the start of the next step (pre_physics_step) and applies
///   that step's action to the fresh state; vec_env resets at the end of the step that ended
///   the episode, so the policy sees the fresh state first. Lengths and rewards are unchanged.
#include <elemental/render/camera.hpp>
#include <elemental/sim/bullet_world.hpp>
#include <elemental/sim/source_cut.hpp>
#include <elemental/sim/task_spec.hpp>
#include <elemental/util/config.hpp>
#include <elemental/util/rng.hpp>

#include <BulletDynamics/Featherstone/btMultiBodyJointFeedback.h>
#include <BulletDynamics/Featherstone/btMultiBodyPoint2Point.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <string_view>

namespace elemental::tasks {


/// Every constant of the task, with the reference value (ball_balance.py, BallBalance.yaml) as default.
struct ballbalance_config {
    int max_episode_length = 500; ///< control steps
    double control_dt = 0.01;
    int substeps = 2; ///< physics steps per control step (IsaacGym: 1; see the file comment)
    double action_speed_scale = 20.0; ///< knee target += dt x this x action (rad)
    double kp = 4000.0;               ///< knee drive stiffness (N m/rad)
    double kd = 100.0;                ///< knee drive damping (N m s/rad)
    double max_knee_torque = 1e6;     ///< N m (the reference sets no effort limit)
    /// Apply the knee PD as an explicit torque each substep instead of the implicit drive row:
    /// for the measurement in the file comment (unstable at the reference's gains and step).
    bool explicit_pd = false;
    double target_height = 0.7;       ///< reward: distance of the ball to (0, 0, target_height)
    double sensor_scale = 1.0 / 20.0; ///< observation of the tray-joint readings
    double fall_radii = 1.5;          ///< the episode ends when ball z < fall_radii x ball radius
    // ball reset (reset_idx)
    double ball_min_dist = 0.001, ball_max_dist = 0.5;  ///< horizontal distance from the centre (m)
    double ball_min_height = 1.0, ball_max_height = 2.0; ///< m
    double ball_max_horizontal_speed = 5.0;              ///< m/s, scaled by the distance, towards the centre
    double ball_vertical_speed = -5.0;                   ///< m/s
    // model
    double friction = 1.0;
    double restitution = 0.0;
    bullet_settings physics{.gravity_z = -9.81, .solver_iterations = 20, .pool_size = 64};

    static ballbalance_config from_json(const json& j) {
        ballbalance_config c;
        config_reader r(j, "task");
        c.max_episode_length = r.number("max_episode_length", c.max_episode_length, 2, 1000000);
        c.control_dt = r.number("control_dt", c.control_dt, 1e-4, 1.0);
        c.substeps = r.number("substeps", c.substeps, 1, 100);
        c.action_speed_scale = r.number("action_speed_scale", c.action_speed_scale, 0.0, 1e3);
        c.kp = r.number("kp", c.kp, 0.0, 1e7);
        c.kd = r.number("kd", c.kd, 0.0, 1e6);
        c.max_knee_torque = r.number("max_knee_torque", c.max_knee_torque, 0.0, 1e9);
        c.explicit_pd = r.boolean("explicit_pd", c.explicit_pd);
        c.target_height = r.number("target_height", c.target_height, 0.0, 10.0);
        c.sensor_scale = r.number("sensor_scale", c.sensor_scale, 0.0, 100.0);
        c.fall_radii = r.number("fall_radii", c.fall_radii, 0.0, 100.0);
        c.ball_min_dist = r.number("ball_min_dist", c.ball_min_dist, 0.0, 0.5);
        c.ball_max_dist = r.number("ball_max_dist", c.ball_max_dist, 0.0, 0.5);
        c.ball_min_height = r.number("ball_min_height", c.ball_min_height, 0.7, 10.0);
        c.ball_max_height = r.number("ball_max_height", c.ball_max_height, 0.7, 10.0);
        c.ball_max_horizontal_speed = r.number("ball_max_horizontal_speed", c.ball_max_horizontal_speed, 0.0, 100.0);
        c.ball_vertical_speed = r.number("ball_vertical_speed", c.ball_vertical_speed, -100.0, 100.0);
        c.friction = r.number("friction", c.friction, 0.0, 10.0);
        c.restitution = r.number("restitution", c.restitution, 0.0, 1.0);
        c.physics.gravity_z = r.number("gravity_z", c.physics.gravity_z, -100.0, 100.0);
        c.physics.solver_iterations = r.number("solver_iterations", c.physics.solver_iterations, 1, 1000);
        c.physics.sparse_solve = r.boolean("sparse_solve", c.physics.sparse_solve);
        r.finish();
        if (c.ball_min_dist > c.ball_max_dist)
            throw config_error("elemental.config.range", "task.ball_min_dist = " + std::to_string(c.ball_min_dist) +
                                                             " must not exceed task.ball_max_dist = " +
                                                             std::to_string(c.ball_max_dist));
        if (c.ball_min_height > c.ball_max_height)
            throw config_error("elemental.config.range", "task.ball_min_height = " + std::to_string(c.ball_min_height) +
                                                             " must not exceed task.ball_max_height = " +
                                                             std::to_string(c.ball_max_height));
        return c;
    }
};

/// One BallBalance world (the `World` of `vec_env`).
class ballbalance {
public:
    using config = ballbalance_config;
    static constexpr int obs_dim = 24;
    static constexpr int act_dim = 3;
    static constexpr int num_legs = 3;
    // Construction constants of ball_balance.py (_create_balance_bot_asset) and what follows from them.
    static constexpr double tray_radius = 0.5, tray_thickness = 0.02, leg_radius = 0.02, ball_radius = 0.1;
    static constexpr double leg_outer_offset = tray_radius - 0.1;            ///< 0.4: hips and feet
    static constexpr double leg_length = leg_outer_offset - 2 * leg_radius;  ///< 0.36
    static constexpr double sqrt2 = 1.4142135623730951;
    static constexpr double leg_inner_offset = leg_outer_offset - leg_length / sqrt2;              ///< 0.1454: knees
    static constexpr double tray_height = leg_length * sqrt2 + 2 * leg_radius + 0.5 * tray_thickness; ///< 0.5591
    static constexpr double tray_density = 100, leg_density = 1000, ball_density = 200;

    static task_spec make_spec(const config& c) {
        task_spec s;
        s.name = "ballbalance";
        s.description = "to keep the ball on the table top without falling";
        s.obs_dim = obs_dim;
        s.act_dim = act_dim;
        s.max_episode_length = c.max_episode_length;
        s.control_dt = c.control_dt;
        s.substeps = c.substeps;
        const std::string legs = "legs 1-3 at headings 0, 120, 240 deg about the tray centre";
        const std::string scale = spec_number(c.sensor_scale);
        s.layout = {
            {"knee_positions", 0, 3, "angles of the three driven knee joints (rad), " + legs +
                                         "; limits -70 .. 90 deg; the actions move their position targets"},
            {"knee_velocities", 3, 6, "angular velocities of the three knee joints (rad/s)"},
            {"ball_position", 6, 9,
             "ball centre (m, world x y z); the tray's centre is at (0, 0, 0.56), a ball resting there is at "
             "z = 0.67; the episode fails when z < " + spec_number(c.fall_radii * ball_radius),
             -std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity()},
            {"ball_velocity", 9, 12, "ball linear velocity (m/s, world x y z)"},
            {"sensor_forces_x", 12, 15, "x component (tray frame) of the force each leg's hip joint exerts on the tray (N) x " + scale},
            {"sensor_torques_x", 15, 18, "x component (tray frame) of each hip joint's moment on the tray (N m) x " + scale},
            {"sensor_torques_y", 18, 21, "y component of each hip joint's moment on the tray (N m) x " + scale},
            {"sensor_torques_z", 21, 24, "z component of each hip joint's moment on the tray (N m) x " + scale},
        };
        s.success = success_kind::episode_length;
        s.success_name = "mean episode length";
        s.visual = visual_demo_kind::keyframes;
        return s;
    }

    static std::string_view observation_source() {
        static const std::string src = cut_marked_source(__FILE__);
        return src;
    }

    ballbalance(const config& c, const task_spec&) : cfg_(c), world_(c.physics) { build(); }

    void reset(rng& g) {
        // The robot: its start pose at rest, knee targets 0.
        body_->setBasePos(btVector3(0, 0, tray_height));
        body_->setWorldToBaseRot(btQuaternion::getIdentity());
        body_->setBaseVel(btVector3(0, 0, 0));
        body_->setBaseOmega(btVector3(0, 0, 0));
        for (int j = 0; j < 2 * num_legs; ++j) {
            body_->setJointPos(j, 0.0);
            body_->setJointVel(j, 0.0);
        }
        for (auto* d : drives_) d->set_target(0.0);
        body_->clearForcesAndTorques();
        // The ball: dropped towards the centre (reset_idx).
        const double d = uniform(g, static_cast<float>(cfg_.ball_min_dist), static_cast<float>(cfg_.ball_max_dist));
        const double heading = uniform(g, 0.0f, static_cast<float>(2 * M_PI));
        const btVector3 dir(std::cos(heading), std::sin(heading), 0);
        const double h = uniform(g, static_cast<float>(cfg_.ball_min_height), static_cast<float>(cfg_.ball_max_height));
        const double span = cfg_.ball_max_dist - cfg_.ball_min_dist;
        const double speed_scale = span > 0 ? (d - cfg_.ball_min_dist) / span : 0.0;
        const double hspeed = uniform(g, 0.0f, static_cast<float>(cfg_.ball_max_horizontal_speed));
        place_ball(btVector3(d * dir.x(), d * dir.y(), h),
                   btVector3(-speed_scale * hspeed * dir.x(), -speed_scale * hspeed * dir.y(), cfg_.ball_vertical_speed));
        for (auto& f : feedback_) f.m_reactionForces.setZero();
        sensor_.fill(sensor_reading{});
        blown_up_ = false;
    }

    /// Puts the ball at `pos` with velocity `vel` (no spin), robot unchanged; clears contacts.
    void place_ball(const btVector3& pos, const btVector3& vel) {
        ball_->setBasePos(pos);
        ball_->setWorldToBaseRot(btQuaternion::getIdentity());
        ball_->setBaseVel(vel);
        ball_->setBaseOmega(btVector3(0, 0, 0));
        ball_->clearForcesAndTorques();
        sync_transforms();
        world_.clear_contacts(); // a new episode inherits no contact point or warm start
    }

    void step(const float* action) {
        // Knee targets move at action_speed_scale rad/s per unit action, clamped to the limits.
        for (int leg = 0; leg < num_legs; ++leg) {
            const double t = drives_[leg]->target() + cfg_.control_dt * cfg_.action_speed_scale * action[leg];
            drives_[leg]->set_target(std::clamp(t, knee_lower, knee_upper));
        }
        const double h = cfg_.control_dt / cfg_.substeps;
        for (int k = 0; k < cfg_.substeps; ++k) {
            body_->clearForcesAndTorques();
            ball_->clearForcesAndTorques();
            if (cfg_.explicit_pd)
                for (int leg = 0; leg < num_legs; ++leg) {
                    const int knee = 2 * leg + 1;
                    const double tau = cfg_.kp * (drives_[leg]->target() - body_->getJointPos(knee)) -
                                       cfg_.kd * body_->getJointVel(knee);
                    body_->addJointTorque(knee, std::clamp(tau, -cfg_.max_knee_torque, cfg_.max_knee_torque));
                }
            world_.step(h);
        }
        read_sensors();
        // Broken physics (the feet torn from their anchors or a joint far past a limit) is reported
        // through vec_env's blow-up channel by `evaluate`.
        blown_up_ = foot_error() > 0.05;
        for (int j = 0; j < 2 * num_legs; ++j) {
            const double q = body_->getJointPos(j);
            const bool knee = j % 2 == 1;
            blown_up_ = blown_up_ || !(q >= (knee ? knee_lower : hip_lower) - 0.3 && q <= (knee ? knee_upper : hip_upper) + 0.3);
        }
    }

    // <elemental:observation>
    // IsaacGym's BallBalance compute_observations. World frame: z up, the tray's centre starts at
    // (0, 0, 0.559); legs 1-3 stand at headings 0, 120, 240 deg. The three "sensors" are the
    // force and moment each leg's hip joint exerts on the tray, in the tray's frame.
    void observe(float* obs_buf) const {
        const btVector3 ball_pos = ball_->getBasePos();
        const btVector3 ball_vel = ball_->getBaseVel();
        for (int leg = 0; leg < 3; ++leg) {
            const int knee = 2 * leg + 1; // dofs 1, 3, 5: the actuated knees
            obs_buf[0 + leg] = static_cast<float>(body_->getJointPos(knee));
            obs_buf[3 + leg] = static_cast<float>(body_->getJointVel(knee));
        }
        for (int k = 0; k < 3; ++k) {
            obs_buf[6 + k] = static_cast<float>(ball_pos[k]);
            obs_buf[9 + k] = static_cast<float>(ball_vel[k]);
        }
        const double scale = cfg_.sensor_scale;
        for (int leg = 0; leg < 3; ++leg) {
            const sensor_reading& s = sensor_[leg];
            obs_buf[12 + leg] = static_cast<float>(s.force[0] * scale);
            obs_buf[15 + leg] = static_cast<float>(s.torque[0] * scale);
            obs_buf[18 + leg] = static_cast<float>(s.torque[1] * scale);
            obs_buf[21 + leg] = static_cast<float>(s.torque[2] * scale);
        }
    }
    // </elemental:observation>

    /// Ground-truth reward of reaching `obs` (IsaacGym's compute_bbot_reward); returns true when
    /// the ball fell (centre below fall_radii ball radii).
    bool evaluate(const float* obs, const float*, float& reward, float& success) const {
        if (blown_up_) {
            reward = success = std::numeric_limits<float>::quiet_NaN();
            return true;
        }
        reward = static_cast<float>(reward_of(obs));
        success = 0;
        return obs[8] < cfg_.fall_radii * ball_radius;
    }

    /// 1 / (1 + |ball - (0, 0, target_height)|) x 1 / (1 + |ball velocity|).
    [[nodiscard]] double reward_of(const float* obs) const {
        const double x = obs[6], y = obs[7], z = obs[8] - cfg_.target_height;
        const double dist = std::sqrt(x * x + y * y + z * z);
        const double speed = std::sqrt(static_cast<double>(obs[9]) * obs[9] + static_cast<double>(obs[10]) * obs[10] +
                                       static_cast<double>(obs[11]) * obs[11]);
        return 1.0 / (1.0 + dist) * (1.0 / (1.0 + speed));
    }

    /// Four keyframes: the drop, the landing, mid-episode and the end.
    [[nodiscard]] std::vector<double> keyframe_fractions() const { return {0.0, 0.06, 0.4, 1.0}; }
    [[nodiscard]] render::camera_hint camera_hint() const {
        return {.azimuth_deg = 20, .elevation_deg = 28, .fov_y_deg = 35, .margin = 0.06,
                .target = Eigen::Vector3d(0, 0, 0.55), .distance = 3.4, .ground_z = 0.0};
    }

    /// Largest distance of a foot from its world anchor (m).
    [[nodiscard]] double foot_error() const {
        double e = 0;
        for (int leg = 0; leg < num_legs; ++leg) {
            const btVector3 foot = body_->localPosToWorld(2 * leg + 1, btVector3(0, 0, 0.5 * leg_length));
            e = std::max<double>(e, (foot - foot_anchor(leg)).length());
        }
        return e;
    }
    [[nodiscard]] static btVector3 foot_anchor(int leg) {
        const double a = leg_angle(leg);
        return btVector3(leg_outer_offset * std::cos(a), leg_outer_offset * std::sin(a), leg_radius);
    }
    [[nodiscard]] static double leg_angle(int leg) { return 2.0 * M_PI / 3.0 * leg; }
    [[nodiscard]] double knee_target(int leg) const { return drives_[static_cast<std::size_t>(leg)]->target(); }
    /// Total mass of the robot (kg), without the ball.
    [[nodiscard]] double robot_mass() const {
        double m = body_->getBaseMass();
        for (int l = 0; l < body_->getNumLinks(); ++l) m += body_->getLinkMass(l);
        return m;
    }
    /// One hip's force and moment on the tray (tray frame; moment about the hip hinge).
    struct sensor_reading {
        btVector3 force{0, 0, 0}, torque{0, 0, 0};
    };
    [[nodiscard]] const sensor_reading& sensor(int leg) const { return sensor_[static_cast<std::size_t>(leg)]; }

    [[nodiscard]] const bullet_world& physics() const noexcept { return world_; }
    [[nodiscard]] const btMultiBody& robot() const noexcept { return *body_; }
    [[nodiscard]] btMultiBody& robot() noexcept { return *body_; }
    [[nodiscard]] const btMultiBody& ball() const noexcept { return *ball_; }
    [[nodiscard]] btMultiBody& ball() noexcept { return *ball_; }
    /// Updates link transforms after the state was set directly (renderer and contacts read them).
    void sync_transforms() {
        btAlignedObjectArray<btQuaternion> q;
        btAlignedObjectArray<btVector3> m;
        for (btMultiBody* b : {body_, ball_}) {
            b->forwardKinematics(q, m);
            b->updateCollisionObjectWorldTransforms(q, m);
        }
    }

private:
    static constexpr double deg = M_PI / 180.0;
    static constexpr double hip_lower = -45 * deg, hip_upper = 45 * deg;
    static constexpr double knee_lower = -70 * deg, knee_upper = 90 * deg;
    static constexpr int ball_group = 1, robot_group = 2;

    /// Principal inertia (about the axis, about a perpendicular through the centre) of a solid
    /// capsule of cylinder length `len` (cylinder plus two hemispheres, as MuJoCo computes it).
    struct capsule_inertia {
        double mass, axial, perpendicular;
    };
    static capsule_inertia capsule(double density, double r, double len) {
        const double mc = density * M_PI * r * r * len, ms = density * 4.0 / 3.0 * M_PI * r * r * r;
        return {mc + ms, mc * r * r / 2 + ms * 2 * r * r / 5,
                mc * (len * len / 12 + r * r / 4) + ms * (2 * r * r / 5 + len * len / 4 + 3 * len * r / 8)};
    }

    void build() {
        const double tray_mass = tray_density * M_PI * tray_radius * tray_radius * tray_thickness;
        const double tray_ixx = tray_mass * (3 * tray_radius * tray_radius + tray_thickness * tray_thickness) / 12;
        const double tray_izz = tray_mass * tray_radius * tray_radius / 2;
        body_ = world_.add(std::make_unique<btMultiBody>(2 * num_legs, tray_mass, btVector3(tray_ixx, tray_ixx, tray_izz),
                                                         false, false));
        const capsule_inertia leg = capsule(leg_density, leg_radius, leg_length);
        const btVector3 leg_inertia(leg.perpendicular, leg.perpendicular, leg.axial);
        const double half = 0.5 * leg_length;
        for (int i = 0; i < num_legs; ++i) {
            const double a = leg_angle(i);
            // Upper leg: frame Rz(a) Ry(-135 deg) in the tray, its local z along the capsule from
            // the hip (local z = -half, under the rim) inward and down to the knee (z = +half).
            const btQuaternion upper_orientation = btQuaternion(btVector3(0, 0, 1), a) * btQuaternion(btVector3(0, 1, 0), -135 * deg);
            const btVector3 hip(leg_outer_offset * std::cos(a), leg_outer_offset * std::sin(a), -leg_radius - 0.5 * tray_thickness);
            body_->setupRevolute(2 * i, leg.mass, leg_inertia, -1, upper_orientation.inverse(), btVector3(0, 1, 0), hip,
                                 btVector3(0, 0, half), true);
            // Lower leg: frame Ry(-90 deg) in the upper leg, from the knee (its z = -half) outward
            // and down to the foot (z = +half).
            const btQuaternion lower_orientation(btVector3(0, 1, 0), -90 * deg);
            body_->setupRevolute(2 * i + 1, leg.mass, leg_inertia, 2 * i, lower_orientation.inverse(), btVector3(0, 1, 0),
                                 btVector3(0, 0, half), btVector3(0, 0, half), true);
        }
        body_->finalizeMultiDof();
        body_->setLinearDamping(0);
        body_->setAngularDamping(0);
        body_->setMaxCoordinateVelocity(1e3);
        body_->setCanSleep(false);
        body_->setHasSelfCollision(false);
        for (int i = 0; i < num_legs; ++i) body_->getLink(2 * i).m_jointFeedback = &feedback_[static_cast<std::size_t>(i)];

        for (int i = 0; i < num_legs; ++i) {
            world_.add_constraint(std::make_unique<speculative_joint_limit>(body_, 2 * i, hip_lower, hip_upper));
            world_.add_constraint(std::make_unique<speculative_joint_limit>(body_, 2 * i + 1, knee_lower, knee_upper));
            auto drive = std::make_unique<implicit_pd_drive>(body_, 2 * i + 1, cfg_.kp, cfg_.kd, cfg_.max_knee_torque);
            drive->set_enabled(!cfg_.explicit_pd);
            drives_[static_cast<std::size_t>(i)] = drive.get();
            world_.add_constraint(std::move(drive));
            auto foot = std::make_unique<btMultiBodyPoint2Point>(body_, 2 * i + 1, nullptr, btVector3(0, 0, half), foot_anchor(i));
            foot->setMaxAppliedImpulse(1e6);
            world_.add_constraint(std::move(foot));
        }

        const double ball_mass = ball_density * 4.0 / 3.0 * M_PI * ball_radius * ball_radius * ball_radius;
        const double ball_i = 0.4 * ball_mass * ball_radius * ball_radius;
        ball_ = world_.add(std::make_unique<btMultiBody>(0, ball_mass, btVector3(ball_i, ball_i, ball_i), false, false));
        ball_->finalizeMultiDof();
        ball_->setLinearDamping(0);
        ball_->setAngularDamping(0);
        ball_->setMaxCoordinateVelocity(1e3);
        ball_->setCanSleep(false);

        // Colliders: the ball meets the tray and the legs; the robot parts never meet each other.
        auto* tray_shape = world_.own(std::make_unique<btCylinderShapeZ>(btVector3(tray_radius, tray_radius, 0.5 * tray_thickness)));
        tray_shape->setMargin(0.002);
        auto* leg_shape = world_.own(std::make_unique<btCapsuleShapeZ>(leg_radius, leg_length));
        auto* ball_shape = world_.own(std::make_unique<btSphereShape>(ball_radius));
        auto material = [&](btMultiBodyLinkCollider* c, const btVector3& color) {
            c->setFriction(cfg_.friction);
            c->setRestitution(cfg_.restitution);
            c->setCustomDebugColor(color);
        };
        material(world_.add_collider(body_, -1, tray_shape, robot_group, ball_group), btVector3(0.48, 0.65, 0.8));
        for (int l = 0; l < 2 * num_legs; ++l)
            material(world_.add_collider(body_, l, leg_shape, robot_group, ball_group), btVector3(0.15, 0.2, 0.3));
        material(world_.add_collider(ball_, -1, ball_shape, ball_group, robot_group), btVector3(0.99, 0.55, 0.12));

        auto& info = world_.dynamics().getSolverInfo();
        info.m_jointFeedbackInWorldSpace = true;
        info.m_jointFeedbackInJointFrame = true;
        // Two friction directions per contact: with Bullet's multibody default of one, a ball at
        // rest gets an arbitrary friction direction and slides freely along the other.
        info.m_solverMode |= SOLVER_USE_2_FRICTION_DIRECTIONS;
        // Warm-start the joint rows (feet, drives, limits) from the last step's impulses, in
        // full: without it the loop's Gauss-Seidel restarts from zero every step, never converges
        // on the static load, and leaves a 1 mrad tilt that rolls a centred ball 1 cm in 2 s.
        info.m_solverMode |= SOLVER_USE_ARTICULATED_WARMSTARTING;
        info.m_articulatedWarmstartingFactor = 1.0;
        // Violations (limits, feet, contacts) are corrected in the velocity solve with erp:
        // Bullet's multibody solver has no split-impulse pass, so with split impulses on, the
        // correction of violations deeper than 0.04 would be dropped.
        info.m_splitImpulse = false;
        rng g(0);
        reset(g);
    }

    /// Each hip's reaction (the tray's force and moment on the upper leg, world frame, moment
    /// about the hinge), negated and turned into the tray's frame: the leg's wrench on the tray.
    void read_sensors() {
        const btQuaternion world_to_tray = body_->getWorldToBaseRot();
        for (int i = 0; i < num_legs; ++i) {
            const auto& f = feedback_[static_cast<std::size_t>(i)].m_reactionForces;
            sensor_[static_cast<std::size_t>(i)].force = -quatRotate(world_to_tray, f.m_topVec);
            sensor_[static_cast<std::size_t>(i)].torque = -quatRotate(world_to_tray, f.m_bottomVec);
        }
    }

    config cfg_;
    bullet_world world_;
    btMultiBody* body_ = nullptr;
    btMultiBody* ball_ = nullptr;
    std::array<implicit_pd_drive*, num_legs> drives_{};
    std::array<btMultiBodyJointFeedback, num_legs> feedback_{};
    std::array<sensor_reading, num_legs> sensor_{};
    bool blown_up_ = false;
};

} // namespace elemental::tasks
