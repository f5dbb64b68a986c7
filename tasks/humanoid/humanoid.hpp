#pragma once
/// \file
/// Humanoid, after IsaacGymEnvs' `tasks/humanoid.py`, `cfg/task/Humanoid.yaml` and
/// `assets/mjcf/nv_humanoid.xml` (reference/isaacgym_tasks.md, reference/robots.md section 4).
///
/// nv_humanoid: 16 MJCF bodies of capsules and spheres at density 1000 (40.84 kg in all), a free
/// torso and 21 limited hinges in the file's order (abdomen z, y, x; right hip x, z, y, knee,
/// ankle y, x; the same on the left; right shoulder 1, 2, elbow; the same on the left), angles in
/// degrees as the file writes them, per-class joint stiffness / damping / armature, and one motor
/// per hinge: torque = action x gear x power_scale with gears 67.5 (abdomen, shoulders), 45 (hip x,
/// hip z, elbows), 135 (hip y), 90 (knees), 22.5 (ankles). Control every 0.0166 s in 2 physics
/// substeps, 1000-step episodes. The torso starts at (0, 0, 1.34), level, the joints at
/// clamp(U(-0.2, 0.2)) rad with velocities U(-0.1, 0.1) rad/s; the feet then drop 5.5 cm.
///
/// Observation (108, IsaacGym's order, not clipped): torso height; torso-frame linear velocity;
/// torso-frame angular velocity x 0.25; yaw, roll, angle to the target (each in [-pi, pi]); up
/// and heading projections; joint positions scaled to [-1, 1] between their limits; joint
/// velocities x 0.1; joint forces x 0.01; two foot force/torque readings x 0.01 (6 each, right
/// foot first); the actions just applied. Reward, as compute_humanoid_reward:
///   progress + 2 alive + 0.1 [up_proj > 0.93] + heading (0.5 if heading_proj > 0.8 else
///   0.5 heading_proj / 0.8) - 0.01 sum a^2 - 0.05 sum |a * obs[33:54]| ratio
///   - sum_{|obs[12:33]| > 0.98} 0.25 (|obs| - 0.98) / 0.02 ratio,   ratio = gear / 135,
/// replaced by the death cost -1 when the torso is below 0.8 m (which also ends the episode).
/// progress = potential - previous potential with potential = -|target - torso|_xy / dt, the
/// target at (1000, 0): about the forward speed in m/s. Success = mean progress (per step), as
/// the Eureka metric (`progress_reward.mean()`).
///
/// Where ours differs from IsaacGym's, and why:
/// - Physics: a Featherstone btMultiBody (floating torso, 21 revolute links) on a static plane
///   instead of PhysX's articulation from the MJCF. Bodies without a joint of their own are
///   merged into their parent, as a fixed joint would hold them: the head into the torso (the
///   base, 8.91 kg), each hand into its lower arm. Masses, centres of mass and full inertia
///   tensors are computed from the file's geoms at density 1000 exactly as MuJoCo does
///   (`mjcf_body_inertia`; tests compare them with robots.md 4.2). Bullet links take a diagonal
///   inertia, so every link frame is its body's principal frame, and anchors, axes and collision
///   shapes are expressed in it: nothing is approximated.
/// - Bodies with two or three hinges (lower waist, thighs, feet, upper arms) share one anchor, as
///   MuJoCo applies them in file order: the first hinges are massless links at the anchor (each
///   carries only its joint's armature about its axis), the last one carries the body. Bullet link
///   j is DOF j. Their constraints find their island through the next collider up the chain
///   (`islanded`, sim/bullet_world.hpp; Bullet's own lookup loses them and skips their rows).
/// - Armature (rotor inertia on each joint, which MuJoCo adds to the joint-space diagonal) is
///   added to the inertia of the link the joint turns, about the joint axis: exact for that
///   joint's own diagonal term, and it also adds to the couplings with the joints above it.
/// - Joint stiffness and damping: the file's per-class values act as MuJoCo applies them, a
///   passive spring towards 0 and a damper (`passive_joint_forces`). Where an explicit damper
///   would be near its stability limit (d h / I_eff >= `implicit_damping_threshold` 0.15, I_eff the
///   joint's reduced inertia at the start pose: abdomen_z, hip_z, ankles, shoulders, 11 joints) it
///   is solved implicitly as a soft solver row (sim/bullet_world.hpp's `implicit_pd_drive`,
///   target 0); elsewhere it is an explicit torque each substep. All explicit, the hip_z dampers
///   (5 N m s/rad on a leg turning about its own long axis, I_eff 0.03 kg m^2) explode the model
///   within 0.2 s; all implicit (threshold 0) costs 1.2-1.5x the step time for 1 physics blow-up per
///   64k random-action steps instead of 4. Whether IsaacGym applies them with drive mode NONE is not in the
///   repository (robots.md 4.5); `passive_joint_forces: false` drops them.
/// - Joint limits: speculative limit rows (sim/bullet_world.hpp's `speculative_joint_limit`)
///   instead of MuJoCo's soft limits (solimplimit 0 0.99 0.01) or PhysX's hard ones.
/// - Joint forces (obs[54:75]): IsaacGym's DOF force sensors report the force the joint
///   transmits along its axis. Bullet has no such sensor; we report the generalised torque
///   applied along each joint in the last substep: motor + passive spring/damper + the joint
///   limit's constraint torque (its rows' impulse / substep). Torques that contacts and the rest
///   of the body transmit through the joint's other directions are not in it.
/// - Foot sensors (obs[75:87]): IsaacGym's force sensors sit at the right_foot and left_foot body
///   origins (the ankle, 8 cm below its anchor). We report the contact force on each foot (ground
///   and self-contact: the sum of normal and both friction impulses of its contact points over the
///   substeps / control dt), in world axes, and its torque about the foot body origin, also in
///   world axes (as tasks/ant does). A foot in the air reads zero; standing, the two carry the
///   ~401 N body weight (x 0.01 in the observation).
/// - Root state: the torso position, orientation and velocities are those of the MJCF torso frame
///   (recovered from the base's centre of mass and principal frame); the linear velocity is that
///   of the torso frame's origin (v_com + omega x r; PhysX may report the torso body's centre of
///   mass, 4.6 cm lower, which differs by omega x 4.6 cm).
/// - Contact: friction 1.0 on the ground and every geom (Humanoid.yaml's plane; Bullet multiplies
///   the two), two friction directions, restitution 0. Self-collision is on (IsaacGym's actor
///   filter 0) except between a body and its parent, which MuJoCo excludes and whose capsules
///   overlap at the joints: Bullet's parent flag cannot see through the massless links, so the
///   exclusion is done with broadphase group/mask bits, one per body. MuJoCo's solref/solimp and
///   PhysX's contact offset have no counterpart.
/// - IsaacGym's asset options angular_damping 0.01 and max_angular_velocity 100 rad/s: no
///   damping is applied, and a joint faster than `max_joint_speed` (100 rad/s) or 0.3 rad past a
///   limit is reported as a physics blow-up (`evaluate` returns a non-finite reward, which vec_env
///   counts, ends with a neutral reward and resets). The links' explicit gyroscopic term is off,
///   as in tasks/ant (explicit integration of w x Iw gains energy on fast-spun light links).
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

/// Every constant of the task, with the reference value (humanoid.py, Humanoid.yaml,
/// nv_humanoid.xml) as default.
struct humanoid_config {
    int max_episode_length = 1000; ///< control steps (episodeLength)
    double control_dt = 0.0166;    ///< sim dt of Humanoid.yaml (also the potentials' dt)
    int substeps = 2;
    double power_scale = 1.0;      ///< torque = action x gear x power_scale
    double target_x = 1000.0;      ///< walk target (1000, 0, 0)
    double target_y = 0.0;
    // reward (Humanoid.yaml, compute_humanoid_reward)
    double heading_weight = 0.5;
    double up_weight = 0.1;
    double alive_reward = 2.0;
    double actions_cost = 0.01;
    double energy_cost = 0.05;
    double joints_at_limit_cost = 0.25;
    double death_cost = -1.0;
    double termination_height = 0.8;
    // observation scales
    double dof_velocity_scale = 0.1;
    double angular_velocity_scale = 0.25;
    double contact_force_scale = 0.01;
    // reset
    double start_height = 1.34;  ///< torso z at reset
    double init_pos_noise = 0.2; ///< dof positions: clamp(0 + U(-r, r)) into the limits
    double init_vel_noise = 0.1; ///< dof velocities ~ U(-r, r)
    // model
    double density = 1000.0;          ///< kg/m^3 of every geom (MuJoCo's default)
    bool passive_joint_forces = true; ///< the file's joint stiffness (towards 0) and damping, as MuJoCo applies them
    /// Limit rows and the implicit spring-damper rows set up with one articulated-body pass instead
    /// of Bullet's two, the same numbers (sim/bullet_world.hpp's `fill_one_sided_limit_row`);
    /// false: Bullet's setup for both.
    bool lean_limit_rows = true;
    /// A joint's spring-damper is an implicit solver row when damping x substep / effective
    /// inertia reaches this (explicit torques are unstable near 2), else explicit torques; 0 = all rows.
    double implicit_damping_threshold = 0.15;
    bool self_collision = true;       ///< bodies collide with all but their parent and children
    double friction = 1.0;            ///< of the ground and of every geom (Bullet multiplies them)
    double max_joint_speed = 100.0;   ///< rad/s; faster (or 0.3 rad past a limit) is a physics blow-up
    bullet_settings physics{.gravity_z = -9.81, .solver_iterations = 10, .pool_size = 128};

    static humanoid_config from_json(const json& j) {
        humanoid_config c;
        config_reader r(j, "task");
        c.max_episode_length = r.number("max_episode_length", c.max_episode_length, 2, 1000000);
        c.control_dt = r.number("control_dt", c.control_dt, 1e-4, 1.0);
        c.substeps = r.number("substeps", c.substeps, 1, 100);
        c.power_scale = r.number("power_scale", c.power_scale, 0.0, 100.0);
        c.target_x = r.number("target_x", c.target_x, -1e6, 1e6);
        c.target_y = r.number("target_y", c.target_y, -1e6, 1e6);
        c.heading_weight = r.number("heading_weight", c.heading_weight, -1e3, 1e3);
        c.up_weight = r.number("up_weight", c.up_weight, -1e3, 1e3);
        c.alive_reward = r.number("alive_reward", c.alive_reward, -1e3, 1e3);
        c.actions_cost = r.number("actions_cost", c.actions_cost, 0.0, 1e3);
        c.energy_cost = r.number("energy_cost", c.energy_cost, 0.0, 1e3);
        c.joints_at_limit_cost = r.number("joints_at_limit_cost", c.joints_at_limit_cost, 0.0, 1e3);
        c.death_cost = r.number("death_cost", c.death_cost, -1e4, 1e4);
        c.termination_height = r.number("termination_height", c.termination_height, 0.0, 10.0);
        c.dof_velocity_scale = r.number("dof_velocity_scale", c.dof_velocity_scale, 0.0, 100.0);
        c.angular_velocity_scale = r.number("angular_velocity_scale", c.angular_velocity_scale, 0.0, 100.0);
        c.contact_force_scale = r.number("contact_force_scale", c.contact_force_scale, 0.0, 100.0);
        c.start_height = r.number("start_height", c.start_height, 0.1, 10.0);
        c.init_pos_noise = r.number("init_pos_noise", c.init_pos_noise, 0.0, 3.0);
        c.init_vel_noise = r.number("init_vel_noise", c.init_vel_noise, 0.0, 100.0);
        c.density = r.number("density", c.density, 0.01, 1e5);
        c.passive_joint_forces = r.boolean("passive_joint_forces", c.passive_joint_forces);
        c.lean_limit_rows = r.boolean("lean_limit_rows", c.lean_limit_rows);
        c.implicit_damping_threshold = r.number("implicit_damping_threshold", c.implicit_damping_threshold, 0.0, 100.0);
        c.self_collision = r.boolean("self_collision", c.self_collision);
        c.friction = r.number("friction", c.friction, 0.0, 10.0);
        c.max_joint_speed = r.number("max_joint_speed", c.max_joint_speed, 1.0, 1e4);
        c.physics.gravity_z = r.number("gravity_z", c.physics.gravity_z, -100.0, 100.0);
        c.physics.solver_iterations = r.number("solver_iterations", c.physics.solver_iterations, 1, 1000);
        c.physics.sparse_solve = r.boolean("sparse_solve", c.physics.sparse_solve);
        r.finish();
        if (c.target_x * c.target_x + c.target_y * c.target_y < 1.0)
            throw config_error("elemental.config.range", "task.target_x, task.target_y = " + std::to_string(c.target_x) +
                                                             ", " + std::to_string(c.target_y) +
                                                             " must lie at least 1 m from the start");
        return c;
    }
};

/// nv_humanoid.xml's numbers (robots.md 4.1, 4.3, 4.4), in the file's body and joint order.
namespace humanoid_model {

struct mjcf_body {
    const char* name;
    int parent;                       ///< index in `bodies`, -1 for the torso
    std::array<double, 3> pos;        ///< in the parent's frame
    std::array<double, 4> quat_wxyz;  ///< as written (not normalised)
};
inline constexpr std::array<mjcf_body, 16> bodies{{
    {"torso", -1, {0, 0, 0}, {1, 0, 0, 0}},
    {"head", 0, {0, 0, 0.19}, {1, 0, 0, 0}},
    {"lower_waist", 0, {-0.01, 0, -0.26}, {1, 0, -0.002, 0}},
    {"pelvis", 2, {0, 0, -0.165}, {1, 0, -0.002, 0}},
    {"right_thigh", 3, {0, -0.1, -0.04}, {1, 0, 0, 0}},
    {"right_shin", 4, {0, 0.01, -0.403}, {1, 0, 0, 0}},
    {"right_foot", 5, {0, 0, -0.39}, {1, 0, 0, 0}},
    {"left_thigh", 3, {0, 0.1, -0.04}, {1, 0, 0, 0}},
    {"left_shin", 7, {0, -0.01, -0.403}, {1, 0, 0, 0}},
    {"left_foot", 8, {0, 0, -0.39}, {1, 0, 0, 0}},
    {"right_upper_arm", 0, {0, -0.17, 0.06}, {1, 0, 0, 0}},
    {"right_lower_arm", 10, {0.18, -0.18, -0.18}, {1, 0, 0, 0}},
    {"right_hand", 11, {0.18, 0.18, 0.18}, {1, 0, 0, 0}},
    {"left_upper_arm", 0, {0, 0.17, 0.06}, {1, 0, 0, 0}},
    {"left_lower_arm", 13, {0.18, 0.18, -0.18}, {1, 0, 0, 0}},
    {"left_hand", 14, {0.18, -0.18, 0.18}, {1, 0, 0, 0}},
}};
inline constexpr int torso = 0, head = 1, right_foot = 6, left_foot = 9, right_hand = 12, left_hand = 15;

/// A capsule from `from` to `to` (body frame), or a sphere at `from` when `sphere`.
struct mjcf_geom {
    int body;
    bool sphere;
    std::array<double, 3> from, to;
    double radius;
};
inline constexpr std::array<mjcf_geom, 19> geoms{{
    {0, false, {0, -0.07, 0}, {0, 0.07, 0}, 0.07},            // torso
    {0, false, {-0.01, -0.06, -0.12}, {-0.01, 0.06, -0.12}, 0.06}, // upper_waist
    {1, true, {0, 0, 0}, {0, 0, 0}, 0.09},                    // head
    {2, false, {0, -0.06, 0}, {0, 0.06, 0}, 0.06},            // lower_waist
    {3, false, {-0.02, -0.07, 0}, {-0.02, 0.07, 0}, 0.09},    // butt
    {4, false, {0, 0, 0}, {0, 0.01, -0.34}, 0.06},
    {5, false, {0, 0, 0}, {0, 0, -0.3}, 0.049},
    {6, false, {-0.07, -0.02, 0}, {0.14, -0.04, 0}, 0.027},   // right_right_foot
    {6, false, {-0.07, 0, 0}, {0.14, 0.02, 0}, 0.027},        // left_right_foot
    {7, false, {0, 0, 0}, {0, -0.01, -0.34}, 0.06},
    {8, false, {0, 0, 0}, {0, 0, -0.3}, 0.049},
    {9, false, {-0.07, 0.02, 0}, {0.14, 0.04, 0}, 0.027},     // left_left_foot
    {9, false, {-0.07, 0, 0}, {0.14, -0.02, 0}, 0.027},       // right_left_foot
    {10, false, {0, 0, 0}, {0.16, -0.16, -0.16}, 0.04},
    {11, false, {0.01, 0.01, 0.01}, {0.17, 0.17, 0.17}, 0.031},
    {12, true, {0, 0, 0}, {0, 0, 0}, 0.04},
    {13, false, {0, 0, 0}, {0.16, 0.16, -0.16}, 0.04},
    {14, false, {0.01, -0.01, 0.01}, {0.17, -0.17, 0.17}, 0.031},
    {15, true, {0, 0, 0}, {0, 0, 0}, 0.04},
}};

struct mjcf_joint {
    const char* name;
    int body;
    std::array<double, 3> anchor; ///< in the body frame
    std::array<double, 3> axis;   ///< as written (normalised on use)
    double lower_deg, upper_deg;
    double stiffness, damping, armature; ///< of the joint's class
    double gear;                         ///< of its motor (N m per unit action)
};
// Classes: big_stiff_joint 20 / 5 / 0.02, bigger_stiff_joint 20 / 5 / 0.01, big_joint 10 / 5 / 0.01,
// body (default) 5 / 0.1 / 0.007, small_joint 2 / 1 / 0.006.
inline constexpr std::array<mjcf_joint, 21> joints{{
    {"abdomen_z", 2, {0, 0, 0.065}, {0, 0, 1}, -45, 45, 20, 5, 0.02, 67.5},
    {"abdomen_y", 2, {0, 0, 0.065}, {0, 1, 0}, -75, 30, 20, 5, 0.01, 67.5},
    {"abdomen_x", 3, {0, 0, 0.1}, {1, 0, 0}, -35, 35, 10, 5, 0.01, 67.5},
    {"right_hip_x", 4, {0, 0, 0}, {1, 0, 0}, -45, 15, 10, 5, 0.01, 45},
    {"right_hip_z", 4, {0, 0, 0}, {0, 0, 1}, -60, 35, 10, 5, 0.01, 45},
    {"right_hip_y", 4, {0, 0, 0}, {0, 1, 0}, -120, 45, 20, 5, 0.01, 135},
    {"right_knee", 5, {0, 0, 0.02}, {0, -1, 0}, -160, 2, 5, 0.1, 0.007, 90},
    {"right_ankle_y", 6, {0, 0, 0.08}, {0, 1, 0}, -50, 50, 2, 1, 0.006, 22.5},
    {"right_ankle_x", 6, {0, 0, 0.08}, {1, 0, 0.5}, -50, 50, 2, 1, 0.006, 22.5},
    {"left_hip_x", 7, {0, 0, 0}, {-1, 0, 0}, -45, 15, 10, 5, 0.01, 45},
    {"left_hip_z", 7, {0, 0, 0}, {0, 0, -1}, -60, 35, 10, 5, 0.01, 45},
    {"left_hip_y", 7, {0, 0, 0}, {0, 1, 0}, -120, 45, 20, 5, 0.01, 135},
    {"left_knee", 8, {0, 0, 0.02}, {0, -1, 0}, -160, 2, 5, 0.1, 0.007, 90},
    {"left_ankle_y", 9, {0, 0, 0.08}, {0, 1, 0}, -50, 50, 2, 1, 0.006, 22.5},
    {"left_ankle_x", 9, {0, 0, 0.08}, {1, 0, 0.5}, -50, 50, 2, 1, 0.006, 22.5},
    {"right_shoulder1", 10, {0, 0, 0}, {2, 1, 1}, -90, 70, 10, 5, 0.01, 67.5},
    {"right_shoulder2", 10, {0, 0, 0}, {0, -1, 1}, -90, 70, 10, 5, 0.01, 67.5},
    {"right_elbow", 11, {0, 0, 0}, {0, -1, 1}, -90, 50, 2, 1, 0.006, 45},
    {"left_shoulder1", 13, {0, 0, 0}, {-2, 1, -1}, -90, 70, 10, 5, 0.01, 67.5},
    {"left_shoulder2", 13, {0, 0, 0}, {0, -1, -1}, -90, 70, 10, 5, 0.01, 67.5},
    {"left_elbow", 14, {0, 0, 0}, {0, -1, -1}, -90, 50, 2, 1, 0.006, 45},
}};
inline constexpr double max_gear = 135.0; ///< max(motor_efforts)

/// Mass, centre of mass and inertia tensor (about the COM, body axes) of a set of geoms.
struct mass_properties {
    double mass = 0;
    Eigen::Vector3d com = Eigen::Vector3d::Zero();
    Eigen::Matrix3d inertia = Eigen::Matrix3d::Zero();
};

inline Eigen::Vector3d vec(const std::array<double, 3>& a) { return {a[0], a[1], a[2]}; }

/// One geom's mass properties in its body's frame, as MuJoCo's inertiafromgeom computes them:
/// a capsule is a cylinder of the fromto length plus two hemispheres.
inline mass_properties geom_inertia(const mjcf_geom& g, double density) {
    mass_properties p;
    const double r = g.radius;
    const double ms = density * 4.0 / 3.0 * M_PI * r * r * r;
    if (g.sphere) {
        p.mass = ms;
        p.com = vec(g.from);
        p.inertia = Eigen::Matrix3d::Identity() * (0.4 * ms * r * r);
        return p;
    }
    const Eigen::Vector3d a = vec(g.from), b = vec(g.to);
    const double len = (b - a).norm();
    const Eigen::Vector3d u = (b - a) / len;
    const double mc = density * M_PI * r * r * len;
    const double axial = mc * r * r / 2 + ms * 2 * r * r / 5;
    const double perpendicular = mc * (len * len / 12 + r * r / 4) + ms * (2 * r * r / 5 + len * len / 4 + 3 * len * r / 8);
    p.mass = mc + ms;
    p.com = (a + b) / 2;
    p.inertia = perpendicular * (Eigen::Matrix3d::Identity() - u * u.transpose()) + axial * u * u.transpose();
    return p;
}

/// Sum of mass properties given in one frame (parallel-axis theorem).
inline mass_properties combine(const mass_properties& x, const mass_properties& y) {
    mass_properties s;
    s.mass = x.mass + y.mass;
    s.com = (x.mass * x.com + y.mass * y.com) / s.mass;
    auto shifted = [&](const mass_properties& p) {
        const Eigen::Vector3d d = p.com - s.com;
        return Eigen::Matrix3d(p.inertia + p.mass * (d.squaredNorm() * Eigen::Matrix3d::Identity() - d * d.transpose()));
    };
    s.inertia = shifted(x) + shifted(y);
    return s;
}

/// MJCF body `b`'s own mass properties from its geoms, in its frame (robots.md 4.2's table).
inline mass_properties mjcf_body_inertia(int b, double density = 1000.0) {
    mass_properties p;
    bool first = true;
    for (const auto& g : geoms) {
        if (g.body != b) continue;
        const mass_properties q = geom_inertia(g, density);
        p = first ? q : combine(p, q);
        first = false;
    }
    return p;
}

} // namespace humanoid_model

/// One Humanoid world (the `World` of `vec_env`).
class humanoid {
public:
    using config = humanoid_config;
    static constexpr int obs_dim = 108;
    static constexpr int act_dim = 21;
    static constexpr int num_dofs = 21;

    static task_spec make_spec(const config& c) {
        task_spec s;
        s.name = "humanoid";
        s.description = "to make the humanoid run as fast as possible";
        s.obs_dim = obs_dim;
        s.act_dim = act_dim;
        s.max_episode_length = c.max_episode_length;
        s.control_dt = c.control_dt;
        s.substeps = c.substeps;
        const std::string joints =
            "order abdomen_z, abdomen_y, abdomen_x, right_hip_x, right_hip_z, right_hip_y, right_knee, right_ankle_y, "
            "right_ankle_x, left_hip_x, left_hip_z, left_hip_y, left_knee, left_ankle_y, left_ankle_x, "
            "right_shoulder1, right_shoulder2, right_elbow, left_shoulder1, left_shoulder2, left_elbow";
        s.layout = {
            {"torso_height", 0, 1, "torso z (m); the episode fails below " + spec_number(c.termination_height),
             c.termination_height},
            {"torso_linear_velocity", 1, 4, "torso velocity in the torso frame (m/s), x forward, y left, z up"},
            {"torso_angular_velocity", 4, 7,
             "torso angular velocity in the torso frame (rad/s) x " + spec_number(c.angular_velocity_scale)},
            {"yaw", 7, 8, "torso yaw (rad) in [-pi, pi]"},
            {"roll", 8, 9, "torso roll (rad) in [-pi, pi]"},
            {"angle_to_target", 9, 10, "atan2(target_z - z, target_x - x) - yaw (rad), in [-pi, pi]"},
            {"up_projection", 10, 11, "z component of the torso's up axis (1 = upright)"},
            {"heading_projection", 11, 12,
             "cosine between the torso's forward axis and the horizontal direction to the target"},
            {"joint_positions", 12, 33, "joint angles scaled to [-1, 1] between their limits, " + joints},
            {"joint_velocities", 33, 54,
             "joint velocities (rad/s) x " + spec_number(c.dof_velocity_scale) + ", " + joints},
            {"joint_forces", 54, 75,
             "torque along each joint (motor + passive spring/damper + limit, N m) x " +
                 spec_number(c.contact_force_scale) + ", " + joints},
            {"foot_forces", 75, 87,
             "right foot then left foot: contact force (N, world x y z) then its torque about the ankle "
             "(N m, world x y z), all x " + spec_number(c.contact_force_scale)},
            {"actions", 87, 108,
             "the actions just applied (torque / gear; gears 67.5 abdomen and shoulders, 45 hip x, hip z and elbows, "
             "135 hip y, 90 knees, 22.5 ankles), " + joints},
        };
        s.success = success_kind::mean_per_step;
        s.success_name = "mean progress (forward speed, m/s)";
        s.visual = visual_demo_kind::superimposed;
        return s;
    }

    static std::string_view observation_source() {
        static const std::string src = cut_marked_source(__FILE__);
        return src;
    }

    humanoid(const config& c, const task_spec&) : cfg_(c), world_(c.physics) { build(); }

    void reset(rng& g) {
        std::array<double, num_dofs> q{}, qd{};
        const auto p = static_cast<float>(cfg_.init_pos_noise), v = static_cast<float>(cfg_.init_vel_noise);
        // IsaacGym's initial dof position is 0 clamped into the limits (0 lies inside every range).
        for (int j = 0; j < num_dofs; ++j)
            q[j] = std::clamp(std::clamp(0.0, lower_[j], upper_[j]) + uniform(g, -p, p), lower_[j], upper_[j]);
        for (int j = 0; j < num_dofs; ++j) qd[j] = uniform(g, -v, v);
        set_state(btVector3(0, 0, cfg_.start_height), btQuaternion::getIdentity(), q, qd);
    }

    /// Puts the torso frame's origin at `origin` with orientation `torso_quat` (x, y, z, w), at
    /// rest, the joints at `q` with velocities `qd`; actions, sensors and potentials restart.
    void set_state(const btVector3& origin, const btQuaternion& torso_quat, const std::array<double, num_dofs>& q,
                   const std::array<double, num_dofs>& qd = {}) {
        body_->setWorldToBaseRot((torso_quat * base_principal_).inverse());
        body_->setBasePos(origin + quatRotate(torso_quat, base_com_));
        body_->setBaseVel(btVector3(0, 0, 0));
        body_->setBaseOmega(btVector3(0, 0, 0));
        for (int j = 0; j < num_dofs; ++j) {
            body_->setJointPos(j, q[j]);
            body_->setJointVel(j, qd[j]);
        }
        for (auto* l : limits_) {
            l->internalSetAppliedImpulse(0, 0);
            l->internalSetAppliedImpulse(1, 0);
        }
        for (auto* d : passive_)
            if (d) d->internalSetAppliedImpulse(0, 0);
        body_->clearForcesAndTorques();
        sync_transforms();
        world_.clear_contacts(); // a new episode inherits no contact point or warm start
        actions_.fill(0.0f);
        dof_force_.fill(0.0);
        foot_ft_.fill(0.0);
        blown_up_ = false;
        potential_ = prev_potential_ = -horizontal_distance_to_target() / cfg_.control_dt;
    }

    void step(const float* action) {
        for (int j = 0; j < num_dofs; ++j) actions_[j] = action[j];
        std::array<double, 12> impulse{};
        const double h = cfg_.control_dt / cfg_.substeps;
        for (int k = 0; k < cfg_.substeps; ++k) {
            body_->clearForcesAndTorques();
            for (int j = 0; j < num_dofs; ++j) {
                const auto& jt = humanoid_model::joints[static_cast<std::size_t>(j)];
                double tau = static_cast<double>(action[j]) * jt.gear * cfg_.power_scale;
                if (explicit_passive_[static_cast<std::size_t>(j)])
                    tau -= jt.stiffness * body_->getJointPos(j) + jt.damping * body_->getJointVel(j);
                dof_force_[j] = tau;
                body_->addJointTorque(j, tau);
            }
            world_.step(h);
            accumulate_foot_impulses(impulse);
        }
        for (int j = 0; j < num_dofs; ++j) {
            // The limit rows' impulses of the last substep (row 0 pushes up from the lower
            // limit, row 1 down from the upper one) and the passive spring-damper's.
            auto* l = limits_[static_cast<std::size_t>(j)];
            dof_force_[j] += (l->getAppliedImpulse(0) - l->getAppliedImpulse(1)) / h;
            if (auto* d = passive_[static_cast<std::size_t>(j)]) dof_force_[j] += d->getAppliedImpulse(0) / h;
        }
        for (int i = 0; i < 12; ++i) foot_ft_[i] = impulse[i] / cfg_.control_dt;
        blown_up_ = !std::isfinite(body_->getBasePos().z());
        for (int j = 0; j < num_dofs; ++j) {
            const double q = body_->getJointPos(j);
            blown_up_ = blown_up_ || !(std::abs(body_->getJointVel(j)) <= cfg_.max_joint_speed) ||
                        !(q >= lower_[j] - 0.3 && q <= upper_[j] + 0.3);
        }
        prev_potential_ = potential_;
        potential_ = -horizontal_distance_to_target() / cfg_.control_dt;
    }

    // <elemental:observation>
    // IsaacGym's compute_humanoid_observations. The torso frame: x forward, y left, z up; the
    // target is (target_x, target_y) on the ground (1000, 0 unless the task says otherwise).
    void observe(float* obs_buf) const {
        const btVector3 torso_position = torso_origin();
        const btQuaternion torso_quat = torso_orientation(); // (x, y, z, w)
        const btVector3 velocity = torso_velocity(), ang_velocity = body_->getBaseOmega();
        const btVector3 vel_loc = quatRotate(torso_quat.inverse(), velocity);
        const btVector3 angvel_loc = quatRotate(torso_quat.inverse(), ang_velocity);
        // get_euler_xyz, then normalize_angle: each angle in [-pi, pi]
        auto normalize_angle = [](double a) { return std::atan2(std::sin(a), std::cos(a)); };
        const double x = torso_quat.x(), y = torso_quat.y(), z = torso_quat.z(), w = torso_quat.w();
        const double roll = normalize_angle(std::atan2(2.0 * (w * x + y * z), w * w - x * x - y * y + z * z));
        const double yaw = normalize_angle(std::atan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z));
        // As IsaacGym writes it, the walk-target angle uses the target's z (0), not its y.
        const double angle_to_target =
            normalize_angle(std::atan2(0.0 - torso_position.z(), cfg_.target_x - torso_position.x()) - yaw);
        const btMatrix3x3 R(torso_quat);
        const btVector3 up_vec = R.getColumn(2), heading_vec = R.getColumn(0);
        btVector3 to_target(cfg_.target_x - torso_position.x(), cfg_.target_y - torso_position.y(), 0.0);
        to_target.normalize();

        float obs[108];
        obs[0] = static_cast<float>(torso_position.z());
        for (int k = 0; k < 3; ++k) obs[1 + k] = static_cast<float>(vel_loc[k]);
        for (int k = 0; k < 3; ++k) obs[4 + k] = static_cast<float>(angvel_loc[k] * cfg_.angular_velocity_scale);
        obs[7] = static_cast<float>(yaw);
        obs[8] = static_cast<float>(roll);
        obs[9] = static_cast<float>(angle_to_target);
        obs[10] = static_cast<float>(up_vec.z());                // up_proj
        obs[11] = static_cast<float>(heading_vec.dot(to_target)); // heading_proj
        for (int j = 0; j < 21; ++j) {
            const double dof_pos = body_->getJointPos(j), dof_vel = body_->getJointVel(j);
            // unscale(x, lower, upper) = (2x - upper - lower) / (upper - lower)
            obs[12 + j] = static_cast<float>((2.0 * dof_pos - upper_[j] - lower_[j]) / (upper_[j] - lower_[j]));
            obs[33 + j] = static_cast<float>(dof_vel * cfg_.dof_velocity_scale);
            obs[54 + j] = static_cast<float>(dof_force_[j] * cfg_.contact_force_scale);
        }
        // right foot, left foot x (force x y z, torque x y z)
        for (int k = 0; k < 12; ++k) obs[75 + k] = static_cast<float>(foot_ft_[k] * cfg_.contact_force_scale);
        for (int j = 0; j < 21; ++j) obs[87 + j] = actions_[j];

        for (int i = 0; i < 108; ++i) obs_buf[i] = obs[i];
    }
    // </elemental:observation>

    /// Ground-truth reward of reaching `obs` (IsaacGym's compute_humanoid_reward); `success` is
    /// this step's progress (about the forward speed, m/s). Returns true when the torso fell.
    bool evaluate(const float* obs, const float* action, float& reward, float& success) const {
        if (blown_up_) {
            // vec_env's blow-up channel: a non-finite reward is counted, ends the episode with a
            // neutral reward and resets the world, so no policy is paid for broken physics.
            reward = success = std::numeric_limits<float>::quiet_NaN();
            return true;
        }
        const double progress = potential_ - prev_potential_;
        const terms t = reward_terms(obs, action, progress);
        const bool fell = obs[0] < cfg_.termination_height;
        reward = static_cast<float>(fell ? cfg_.death_cost : t.total);
        success = static_cast<float>(progress);
        return fell;
    }

    /// The reward's terms on an observation, for tests and reports.
    struct terms {
        double progress, alive, up, heading, actions_cost, electricity_cost, dof_at_limit_cost, total;
    };
    [[nodiscard]] terms reward_terms(const float* o, const float* action, double progress) const {
        terms t{};
        t.progress = progress;
        t.alive = cfg_.alive_reward;
        t.heading = o[11] > 0.8f ? cfg_.heading_weight : cfg_.heading_weight * o[11] / 0.8;
        t.up = o[10] > 0.93f ? cfg_.up_weight : 0.0;
        for (int j = 0; j < num_dofs; ++j) {
            const double motor_effort_ratio = humanoid_model::joints[static_cast<std::size_t>(j)].gear / humanoid_model::max_gear;
            const double a = action[j], pos = std::abs(static_cast<double>(o[12 + j]));
            t.actions_cost += a * a;
            t.electricity_cost += std::abs(a * o[33 + j]) * motor_effort_ratio;
            if (std::abs(o[12 + j]) > 0.98f)
                t.dof_at_limit_cost += cfg_.joints_at_limit_cost * (pos - 0.98) / 0.02 * motor_effort_ratio;
        }
        t.total = t.progress + t.alive + t.up + t.heading - cfg_.actions_cost * t.actions_cost -
                  cfg_.energy_cost * t.electricity_cost - t.dof_at_limit_cost;
        return t;
    }

    /// potential - previous potential of the last step (what `evaluate` reports as progress).
    [[nodiscard]] double progress() const noexcept { return potential_ - prev_potential_; }
    [[nodiscard]] double joint_lower(int j) const { return lower_[static_cast<std::size_t>(j)]; }
    [[nodiscard]] double joint_upper(int j) const { return upper_[static_cast<std::size_t>(j)]; }
    /// Total mass of the model (kg).
    [[nodiscard]] double total_mass() const {
        double m = body_->getBaseMass();
        for (int l = 0; l < body_->getNumLinks(); ++l) m += body_->getLinkMass(l);
        return m;
    }
    /// Orientation of the MJCF torso frame in the world, (x, y, z, w).
    [[nodiscard]] btQuaternion torso_orientation() const {
        return body_->getWorldToBaseRot().inverse() * base_principal_.inverse();
    }
    /// The MJCF torso frame's origin in the world (IsaacGym's root position).
    [[nodiscard]] btVector3 torso_origin() const {
        return body_->getBasePos() - quatRotate(torso_orientation(), base_com_);
    }
    /// Velocity of the torso frame's origin (world axes).
    [[nodiscard]] btVector3 torso_velocity() const {
        return body_->getBaseVel() + body_->getBaseOmega().cross(torso_origin() - body_->getBasePos());
    }
    /// Where MJCF body `b`'s frame origin is in the world (after `sync_transforms` or a step).
    [[nodiscard]] btVector3 body_origin(int b) const {
        const part& p = parts_[static_cast<std::size_t>(part_of_[static_cast<std::size_t>(b)])];
        const btVector3 local = body_in_part_[static_cast<std::size_t>(b)];
        return p.link < 0 ? body_->localPosToWorld(-1, local) : body_->localPosToWorld(p.link, local);
    }
    [[nodiscard]] const std::array<double, num_dofs>& dof_forces() const noexcept { return dof_force_; }
    /// Joint j's spring-damper is an implicit solver row (else an explicit torque, or none).
    [[nodiscard]] bool implicit_passive(int j) const { return passive_[static_cast<std::size_t>(j)] != nullptr; }
    /// Joint j's effective inertia at the start pose (kg m^2), which decides `implicit_passive`.
    [[nodiscard]] double effective_inertia(int j) const { return effective_inertia_[static_cast<std::size_t>(j)]; }

    /// A view from the robot's right (the -y side), turned 20 deg towards its front, a little from above.
    [[nodiscard]] render::camera_hint camera_hint() const {
        return {.azimuth_deg = 20, .elevation_deg = 15, .fov_y_deg = 35, .margin = 0.08, .target = std::nullopt,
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
    static constexpr int ground_group = 1;

    /// A rigid part of the Bullet model: MJCF bodies merged (torso + head, lower arm + hand), the
    /// Bullet link that carries them (-1 = base), their collider.
    struct part {
        int link = -1;
        int mjcf_parent_part = -1;
        btMultiBodyLinkCollider* collider = nullptr;
    };

    double horizontal_distance_to_target() const {
        const btVector3 p = torso_origin();
        return std::hypot(cfg_.target_x - p.x(), cfg_.target_y - p.y());
    }

    static btVector3 to_bt(const Eigen::Vector3d& v) { return btVector3(v.x(), v.y(), v.z()); }
    static btMatrix3x3 to_bt(const Eigen::Matrix3d& R) {
        return btMatrix3x3(R(0, 0), R(0, 1), R(0, 2), R(1, 0), R(1, 1), R(1, 2), R(2, 0), R(2, 1), R(2, 2));
    }
    static btQuaternion rotation_of(const Eigen::Matrix3d& R) {
        btQuaternion q;
        to_bt(R).getRotation(q);
        return q;
    }

    /// Principal frame of an inertia tensor: columns = principal axes (each turned towards the
    /// frame axis it is closest to), and the principal moments.
    static std::pair<Eigen::Matrix3d, Eigen::Vector3d> principal(const Eigen::Matrix3d& I) {
        const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(I);
        Eigen::Matrix3d R;
        Eigen::Vector3d moments;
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
            R.col(k) = col;
            moments[k] = es.eigenvalues()[best];
        }
        if (R.determinant() < 0) R.col(2) = -R.col(2);
        return {R, moments};
    }

    void build() {
        using namespace humanoid_model;
        // World frames of the MJCF bodies at the start pose (torso at the origin, level; the
        // height is set by set_state), all joints at 0.
        std::array<Eigen::Matrix3d, 16> body_R;
        std::array<Eigen::Vector3d, 16> body_p;
        for (std::size_t b = 0; b < bodies.size(); ++b) {
            const auto& mb = bodies[b];
            const Eigen::Quaterniond q(mb.quat_wxyz[0], mb.quat_wxyz[1], mb.quat_wxyz[2], mb.quat_wxyz[3]);
            const Eigen::Matrix3d local = q.normalized().toRotationMatrix();
            if (mb.parent < 0) {
                body_R[b] = local;
                body_p[b] = vec(mb.pos);
            } else {
                const auto pb = static_cast<std::size_t>(mb.parent);
                body_R[b] = body_R[pb] * local;
                body_p[b] = body_p[pb] + body_R[pb] * vec(mb.pos);
            }
        }
        // Parts: a body with joints starts one; head and hands join their parent's.
        std::array<bool, 16> has_joint{};
        for (const auto& j : joints) has_joint[static_cast<std::size_t>(j.body)] = true;
        part_of_.fill(-1);
        std::array<mass_properties, 16> part_mass; // world axes, world COM, at the start pose
        std::array<std::vector<int>, 16> part_bodies;
        int num_parts = 0;
        for (std::size_t b = 0; b < bodies.size(); ++b) {
            const int p = (b == 0 || has_joint[b]) ? num_parts++ : part_of_[static_cast<std::size_t>(bodies[b].parent)];
            part_of_[b] = p;
            part_bodies[static_cast<std::size_t>(p)].push_back(static_cast<int>(b));
            mass_properties m = mjcf_body_inertia(static_cast<int>(b), cfg_.density);
            m.com = body_p[b] + body_R[b] * m.com;
            m.inertia = body_R[b] * m.inertia * body_R[b].transpose();
            auto& pm = part_mass[static_cast<std::size_t>(p)];
            pm = part_bodies[static_cast<std::size_t>(p)].size() == 1 ? m : combine(pm, m);
        }
        // The last joint of each part's body carries the part; the ones before are massless.
        std::array<int, 16> last_joint;
        last_joint.fill(-1);
        for (int j = 0; j < num_dofs; ++j) last_joint[static_cast<std::size_t>(joints[static_cast<std::size_t>(j)].body)] = j;
        for (std::size_t b = 0; b < bodies.size(); ++b)
            if (has_joint[b]) parts_[static_cast<std::size_t>(part_of_[b])].link = last_joint[b];
        for (std::size_t b = 1; b < bodies.size(); ++b)
            if (has_joint[b]) parts_[static_cast<std::size_t>(part_of_[b])].mjcf_parent_part = part_of_[static_cast<std::size_t>(bodies[b].parent)];

        // Link frames: world rotation W (columns = link axes) and origin c (its COM).
        std::array<Eigen::Matrix3d, num_dofs> W;
        std::array<Eigen::Vector3d, num_dofs> c;
        std::array<Eigen::Vector3d, num_dofs> moments;
        std::array<double, num_dofs> mass{};
        std::array<int, num_dofs> parent{};
        const auto base_frame = principal(part_mass[0].inertia);
        const Eigen::Matrix3d W_base = base_frame.first;
        const Eigen::Vector3d c_base = part_mass[0].com;
        for (int j = 0; j < num_dofs; ++j) {
            const auto& jt = joints[static_cast<std::size_t>(j)];
            const auto b = static_cast<std::size_t>(jt.body);
            const Eigen::Vector3d axis = body_R[b] * vec(jt.axis).normalized();
            axes_world_[static_cast<std::size_t>(j)] = axis;
            anchors_world_[static_cast<std::size_t>(j)] = body_p[b] + body_R[b] * vec(jt.anchor);
            const bool first_of_body = j == 0 || joints[static_cast<std::size_t>(j - 1)].body != jt.body;
            if (first_of_body) {
                const int pp = part_of_[static_cast<std::size_t>(bodies[b].parent)];
                parent[j] = parts_[static_cast<std::size_t>(pp)].link;
            } else {
                parent[j] = j - 1;
            }
            if (last_joint[b] == j) {
                mass_properties pm = part_mass[static_cast<std::size_t>(part_of_[b])];
                pm.inertia += jt.armature * axis * axis.transpose();
                const auto f = principal(pm.inertia);
                W[j] = f.first;
                moments[j] = f.second;
                c[j] = pm.com;
                mass[j] = pm.mass;
            } else {
                // Massless: x along the joint axis, carrying only the joint's armature.
                Eigen::Vector3d yv = axis.unitOrthogonal(), zv = axis.cross(yv);
                W[j].col(0) = axis;
                W[j].col(1) = yv;
                W[j].col(2) = zv;
                moments[j] = Eigen::Vector3d(jt.armature, 1e-7, 1e-7);
                c[j] = anchors_world_[static_cast<std::size_t>(j)];
                mass[j] = 0.0;
            }
            lower_[j] = jt.lower_deg * M_PI / 180.0;
            upper_[j] = jt.upper_deg * M_PI / 180.0;
        }
        base_principal_ = rotation_of(W_base);
        base_com_ = to_bt(c_base);
        body_ = world_.add(std::make_unique<btMultiBody>(num_dofs, part_mass[0].mass, to_bt(base_frame.second), false, false));
        for (int j = 0; j < num_dofs; ++j) {
            const int p = parent[j];
            const Eigen::Matrix3d& Wp = p < 0 ? W_base : W[static_cast<std::size_t>(p)];
            const Eigen::Vector3d& cp = p < 0 ? c_base : c[static_cast<std::size_t>(p)];
            const Eigen::Vector3d& pivot = anchors_world_[static_cast<std::size_t>(j)];
            const Eigen::Matrix3d& Wi = W[static_cast<std::size_t>(j)];
            body_->setupRevolute(j, mass[j], to_bt(moments[j]), p, rotation_of(Eigen::Matrix3d(Wi.transpose() * Wp)),
                                 to_bt(Eigen::Vector3d(Wi.transpose() * axes_world_[static_cast<std::size_t>(j)])),
                                 to_bt(Eigen::Vector3d(Wp.transpose() * (pivot - cp))),
                                 to_bt(Eigen::Vector3d(Wi.transpose() * (c[static_cast<std::size_t>(j)] - pivot))), true);
        }
        body_->finalizeMultiDof();
        body_->setLinearDamping(0);
        body_->setAngularDamping(0);
        body_->setMaxCoordinateVelocity(1e3);
        body_->setCanSleep(false);
        body_->setHasSelfCollision(cfg_.self_collision);
        // Bullet integrates the links' gyroscopic torque w x Iw explicitly; on light links spun
        // fast in the air it gains energy (tasks/ant).
        body_->setUseGyroTerm(false);
        for (int j = 0; j < num_dofs; ++j) {
            auto l = std::make_unique<islanded<speculative_joint_limit>>(body_, j, lower_[j], upper_[j], cfg_.lean_limit_rows);
            l->finalizeMultiDof(); // allocates the rows' impulse slots, which reset clears
            limits_[static_cast<std::size_t>(j)] = l.get();
            world_.add_constraint(std::move(l));
        }
        // The file's joint springs (rest angle 0) and dampers, solved implicitly: as explicit
        // torques the damper of a hip_z (5 N m s/rad on the leg turning about its own long axis,
        // ~0.02 kg m^2) has d h / I > 2 at h = 8.3 ms and the model explodes within 0.2 s.
        // Effective inertia of each joint at the start pose: the reduced inertia I_sub I_rest /
        // (I_sub + I_rest) of the two sides it turns against each other, about its axis, plus
        // its armature. Where the explicit damper's d h / I stays below the threshold, the
        // spring-damper is an explicit torque (cheaper: each row costs an articulated-body pass).
        auto about_axis = [&](int p, const Eigen::Vector3d& a, const Eigen::Vector3d& n) {
            const mass_properties& m = part_mass[static_cast<std::size_t>(p)];
            return n.dot(m.inertia * n) + m.mass * (m.com - a).cross(n).squaredNorm();
        };
        auto below = [&](int link, int j) { // link is j or a descendant of j
            for (; link >= 0; link = parent[static_cast<std::size_t>(link)])
                if (link == j) return true;
            return false;
        };
        const double h = cfg_.control_dt / cfg_.substeps;
        for (int j = 0; j < num_dofs; ++j) {
            const auto& jt = joints[static_cast<std::size_t>(j)];
            const Eigen::Vector3d& n = axes_world_[static_cast<std::size_t>(j)];
            const Eigen::Vector3d& a = anchors_world_[static_cast<std::size_t>(j)];
            double sub = 0, rest = 0;
            for (int p = 0; p < num_parts; ++p)
                (below(parts_[static_cast<std::size_t>(p)].link, j) ? sub : rest) += about_axis(p, a, n);
            effective_inertia_[static_cast<std::size_t>(j)] = sub * rest / (sub + rest) + jt.armature;
            explicit_passive_[static_cast<std::size_t>(j)] =
                cfg_.passive_joint_forces && cfg_.implicit_damping_threshold > 0 &&
                jt.damping * h / effective_inertia_[static_cast<std::size_t>(j)] < cfg_.implicit_damping_threshold;
        }
        if (cfg_.passive_joint_forces)
            for (int j = 0; j < num_dofs; ++j) {
                if (explicit_passive_[static_cast<std::size_t>(j)]) continue;
                const auto& jt = joints[static_cast<std::size_t>(j)];
                auto d = std::make_unique<islanded<implicit_pd_drive>>(body_, j, jt.stiffness, jt.damping, 1e9,
                                                                       cfg_.lean_limit_rows);
                d->finalizeMultiDof(); // allocates the row's impulse slot, which reset clears
                d->set_target(0.0);
                passive_[static_cast<std::size_t>(j)] = d.get();
                world_.add_constraint(std::move(d));
            }

        // Colliders: one compound per part, its geoms in the part's link frame; one broadphase
        // bit per part, masking out the part's parent and children (MuJoCo's parent filter).
        for (int p = 0; p < num_parts; ++p) {
            const int link = parts_[static_cast<std::size_t>(p)].link;
            const Eigen::Matrix3d& Wl = link < 0 ? W_base : W[static_cast<std::size_t>(link)];
            const Eigen::Vector3d& cl = link < 0 ? c_base : c[static_cast<std::size_t>(link)];
            auto* shape = world_.own(std::make_unique<btCompoundShape>(false, 4));
            for (const auto& g : geoms) {
                const auto b = static_cast<std::size_t>(g.body);
                if (part_of_[b] != p) continue;
                const Eigen::Vector3d a = body_p[b] + body_R[b] * vec(g.from);
                btTransform t;
                t.setIdentity();
                if (g.sphere) {
                    t.setOrigin(to_bt(Eigen::Vector3d(Wl.transpose() * (a - cl))));
                    shape->addChildShape(t, world_.own(std::make_unique<btSphereShape>(g.radius)));
                } else {
                    const Eigen::Vector3d e = body_p[b] + body_R[b] * vec(g.to);
                    const Eigen::Vector3d u = Wl.transpose() * (e - a).normalized();
                    t.setOrigin(to_bt(Eigen::Vector3d(Wl.transpose() * ((a + e) / 2 - cl))));
                    t.setRotation(shortestArcQuat(btVector3(0, 0, 1), to_bt(u)));
                    shape->addChildShape(t, world_.own(std::make_unique<btCapsuleShapeZ>(g.radius, (e - a).norm())));
                }
            }
            int mask = ground_group;
            if (cfg_.self_collision)
                for (int o = 0; o < num_parts; ++o)
                    if (o != p && parts_[static_cast<std::size_t>(o)].mjcf_parent_part != p &&
                        parts_[static_cast<std::size_t>(p)].mjcf_parent_part != o)
                        mask |= part_bit(o);
            auto* col = world_.add_collider(body_, link, shape, part_bit(p), mask);
            col->setFriction(cfg_.friction);
            col->setRestitution(0);
            col->setCustomDebugColor(btVector3(0.97, 0.38, 0.06)); // IsaacGym's humanoid colour
            parts_[static_cast<std::size_t>(p)].collider = col;
        }
        // Body origins in their part's link frame (for body_origin).
        for (std::size_t b = 0; b < bodies.size(); ++b) {
            const int link = parts_[static_cast<std::size_t>(part_of_[b])].link;
            const Eigen::Matrix3d& Wl = link < 0 ? W_base : W[static_cast<std::size_t>(link)];
            const Eigen::Vector3d& cl = link < 0 ? c_base : c[static_cast<std::size_t>(link)];
            body_in_part_[b] = to_bt(Eigen::Vector3d(Wl.transpose() * (body_p[b] - cl)));
        }
        feet_[0] = parts_[static_cast<std::size_t>(part_of_[right_foot])].collider;
        feet_[1] = parts_[static_cast<std::size_t>(part_of_[left_foot])].collider;
        num_parts_ = num_parts;

        auto* plane = world_.own(std::make_unique<btStaticPlaneShape>(btVector3(0, 0, 1), 0.0));
        btTransform at;
        at.setIdentity();
        int all_parts = 0;
        for (int p = 0; p < num_parts; ++p) all_parts |= part_bit(p);
        ground_ = world_.add_static(plane, at, ground_group, all_parts);
        ground_->setFriction(cfg_.friction);
        ground_->setRestitution(0);

        auto& info = world_.dynamics().getSolverInfo();
        info.m_solverMode |= SOLVER_USE_2_FRICTION_DIRECTIONS;
        // Warm-start the limit rows from the last step (as tasks/anymal).
        info.m_solverMode |= SOLVER_USE_ARTICULATED_WARMSTARTING;
        info.m_articulatedWarmstartingFactor = 1.0;
        // Bullet's multibody solver has no split-impulse pass for its rows: correct in the velocity solve.
        info.m_splitImpulse = false;
        set_state(btVector3(0, 0, cfg_.start_height), btQuaternion::getIdentity(), {});
    }

    static int part_bit(int p) { return 1 << (p + 1); }

    /// Adds each foot's contact impulse (world frame) and its moment about the foot body origin.
    void accumulate_foot_impulses(std::array<double, 12>& acc) {
        const btVector3 origins[2] = {body_origin(humanoid_model::right_foot), body_origin(humanoid_model::left_foot)};
        auto* disp = world_.dynamics().getDispatcher();
        for (int m = 0; m < disp->getNumManifolds(); ++m) {
            const btPersistentManifold* man = disp->getManifoldByIndexInternal(m);
            for (int f = 0; f < 2; ++f) {
                const bool on_a = man->getBody0() == feet_[f], on_b = man->getBody1() == feet_[f];
                if (!on_a && !on_b) continue;
                for (int p = 0; p < man->getNumContacts(); ++p) {
                    const btManifoldPoint& cp = man->getContactPoint(p);
                    // The solver applies +impulse along the normal (pointing from B to A) to body A.
                    btVector3 J = cp.m_normalWorldOnB * cp.m_appliedImpulse +
                                  cp.m_lateralFrictionDir1 * cp.m_appliedImpulseLateral1 +
                                  cp.m_lateralFrictionDir2 * cp.m_appliedImpulseLateral2;
                    if (on_b) J = -J;
                    const btVector3 at = on_a ? cp.getPositionWorldOnA() : cp.getPositionWorldOnB();
                    const btVector3 tau = (at - origins[f]).cross(J);
                    for (int k = 0; k < 3; ++k) {
                        acc[static_cast<std::size_t>(6 * f + k)] += J[k];
                        acc[static_cast<std::size_t>(6 * f + 3 + k)] += tau[k];
                    }
                }
            }
        }
    }

    config cfg_;
    bullet_world world_;
    btMultiBody* body_ = nullptr;
    btRigidBody* ground_ = nullptr;
    std::array<part, 16> parts_{};
    std::array<int, 16> part_of_{};
    std::array<btVector3, 16> body_in_part_{};
    int num_parts_ = 0;
    std::array<const btCollisionObject*, 2> feet_{};
    std::array<speculative_joint_limit*, num_dofs> limits_{};
    std::array<implicit_pd_drive*, num_dofs> passive_{}; ///< implicit spring-dampers (null: explicit or none)
    std::array<bool, num_dofs> explicit_passive_{};
    std::array<double, num_dofs> effective_inertia_{};
    std::array<Eigen::Vector3d, num_dofs> axes_world_{}, anchors_world_{};
    btVector3 base_com_{0, 0, 0};                               ///< torso+head COM in the torso frame
    btQuaternion base_principal_ = btQuaternion::getIdentity(); ///< base principal axes in the torso frame
    std::array<double, num_dofs> lower_{}, upper_{};
    std::array<float, act_dim> actions_{};
    std::array<double, num_dofs> dof_force_{};
    std::array<double, 12> foot_ft_{};
    double potential_ = 0, prev_potential_ = 0;
    bool blown_up_ = false;
};

} // namespace elemental::tasks
