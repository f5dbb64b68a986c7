#pragma once
/// \file
/// AllegroHand, after IsaacGymEnvs' `tasks/allegro_hand.py`, `cfg/task/AllegroHand.yaml` and
/// `assets/urdf/kuka_allegro_description/allegro_touch_sensor.urdf` (reference/isaacgym_tasks.md,
/// reference/robots.md section 7): a fixed, palm-up Allegro right hand turns a 6.5 cm cube lying
/// on its fingers to a random target orientation; a new target is drawn each time it is reached.
/// A manipulation task: its visual demonstration is four keyframes (`keyframe_fractions`: the
/// start, the first goals reached, the end), with the goal shown as a second, untouchable cube
/// beside the hand (as IsaacGym draws it); both cubes carry coloured face plates.
///
/// The scene (world frame z up, robots.md 7.3):
/// - The hand: mount at (0, 0, 0.5) turned Ry(pi) Rx(0.47 pi) Rz(pi/4), so the palm (merged with
///   the mount, fixed) lies palm-up with the fingers pointing along world -y (5.4 deg downhill).
///   16 revolute joints in IsaacGym's DOF order: index 0-3, middle 4-7, ring 8-11, thumb 12-15,
///   with the URDF's origins, rpy, axes (each child frame's z) and limits. Gravity is off for the
///   hand (asset option disable_gravity).
/// - The cube (cube_multicolor_allegro.urdf): 0.065 m, density 400 (0.10985 kg), a free body,
///   starting at (0, -0.2, 0.56) + 0.01 U(-1, 1) per axis, turned Rx(pi r0) Ry(pi r1), at rest.
/// - The goal: orientation Rx(pi r0) Ry(pi r1), fresh r0, r1 at reset and after each success; the
///   position the reward reads is fixed at (0, -0.2, 0.52). Drawn at (-0.2, -0.26, 0.64).
///
/// Actions (16, clipped to +-1) are absolute joint targets: target = scale(a, lower, upper) =
/// lower + (a + 1) / 2 (upper - lower), a moving average with factor 1.0 (none), clamped to the
/// limits, held for 2 x 2 physics steps of 1/120 s (control every 1/30 s). Drives: stiffness 3 N m/rad,
/// damping 0.1 N m s/rad, effort 0.5 N m on all 16 joints, armature 0.001 kg m^2.
/// Observation (88, full_state, the reference's order; clipped to +-5): joint positions scaled to
/// [-1, 1]; joint velocities x 0.2; joint forces x 10; the cube's position, quaternion (x, y, z, w),
/// linear velocity and angular velocity x 0.2; the goal's position and quaternion; the rotation
/// from the goal to the cube quat(obj) conj(quat(goal)); the actions. Reward (compute_hand_reward):
///   -10 |obj - goal_pos| + 1 / (rot_dist + 0.1) - 0.0002 sum a^2, + 250 when rot_dist <= 0.1
///   (a success: the goal is resampled), + fall_penalty 0 when |obj - goal_pos| >= 0.24 (which
///   ends the episode), rot_dist = 2 asin(min(|q_diff.xyz|, 1)).
/// Episodes end at a fall or after 600 steps (timeout at 599), or at max_consecutive_successes
/// goals when that is > 0 (0 by default: off). Success: IsaacGym's consecutive_successes, the
/// running average with factor 0.1 of the goals reached per finished episode
/// (success_kind::consecutive_successes; the per-step signal is the episode's goal count so far).
///
/// Where ours differs from IsaacGym's, and why:
/// - Physics: a Featherstone btMultiBody with a fixed base (the palm and the mount merged, as
///   collapse_fixed_joints) and 16 revolute links instead of PhysX's articulation (TGS, 8 position
///   and 0 velocity iterations). Each link_3 carries its merged touch-sensor tip (mass and inertia
///   summed, both about the link origin, as the URDF writes them).
/// - Inertia: the URDF's full link tensors (products of inertia included) plus the armature 0.001
///   about the joint's axis are diagonalised, and each Bullet link frame is that link's principal
///   frame (every COM is at its link origin, so only the axes turn); joint axes, offsets and
///   collision boxes are expressed in it, so nothing of the tensor is dropped. The armature enters
///   as link inertia about the joint axis: exact on that joint's own diagonal term, but it also adds
///   to the inertia the joints above it see (PhysX adds it to the joint-space diagonal only): a
///   finger's joints 1-3 have parallel axes, so joint 1 carries 0.003 kg m^2 of armature and joint
///   2 0.002 instead of 0.001 each, and those joints accelerate more slowly than the reference's
///   under the same capped drive (joint 0, whose axis is across theirs, is not affected).
/// - Drives: PhysX position drives are implicit; here each is one soft row in Bullet's multibody
///   solver (sim/bullet_world.hpp's `implicit_pd_drive`, the same backward-Euler PD) capped at the
///   effort 0.5 N m (like PhysX's drive, the cap bounds spring and damper together). The URDF's
///   velocity limit 6.283 rad/s is Bullet's per-multibody coordinate-velocity clamp, applied after
///   each physics step's unconstrained update (contact and drive impulses within the step may pass
///   it; PhysX clamps in its solver). Without it random targets spin the fingers at a mean 6.4
///   rad/s (MuJoCo's peer in benchmarks/, whose damper is not capped: 3.7). The DOF friction
///   0.01 N m and the asset's angular_damping 0.01 are not modelled (Bullet has no per-joint
///   friction; 0.01 N m is 2% of the effort). Joint limits: speculative limit rows (`speculative_joint_limit`).
///   The links' explicit gyroscopic term is off, as in tasks/ant and tasks/humanoid (explicit
///   integration of w x Iw gains energy on fast-spun light links; these weigh 12-60 g).
/// - Joint forces (obs[32:48]): IsaacGym's dof_force_tensor reports the drive's force; here the
///   drive row's impulse of the last physics step / step (the drive torque, |.| <= 0.5 N m).
/// - Collision geometry: PhysX gives each link one convex hull of its mesh; here each link is the
///   box of its collision mesh's bounding box (robots.md 7.1; link_3 the union of two boxes, its
///   own and the sensor tip's; the palm and the mount one box each), which is larger than the
///   rounded hulls, so the cube touches the fingers a little earlier and rolls on flat faces.
///   No self-collision inside the hand (the hand's own filters are not in the repository; the boxes
///   of neighbouring links overlap at the joints by construction). The cube is a box, exact.
/// - Contact: friction `friction` 1.0 on every shape (the task sets none; 1.0 is IsaacGym's
///   default shape friction [I]; Bullet multiplies the two shapes' values: 1.0 per contact),
///   restitution 0, collision margins 1 mm (PhysX: contact offset 2 mm, rest offset 0). Solver:
///   `solver_iterations` 20 Gauss-Seidel iterations per 1/120 s physics step (PhysX TGS: 8
///   position, 0 velocity iterations), two friction directions, articulated warm starting, no
///   split impulse. Measured in tests/allegro_hand_test.cpp ("rests still"): the cube dropped from
///   the reference's start pose on the open hand (the reference's palm-up orientation, all joints 0,
///   thumb_joint_0 at its lower limit) settles 4 mm downhill within 0.5 s and then moves 0.08 mm and
///   turns 0.0015 rad in 2 s at 20 iterations (10 iterations: 0.07 mm, 0.0040 rad); per-shape
///   friction 0.5 (0.25 per contact) holds it as well, 0.3 (0.09 per contact, below tan 5.4 deg =
///   0.095) lets it slide 3 cm down the fingers onto the tip pads. 20 iterations cost 19% of the
///   step rate against 10 (1.11k vs 1.36k control steps/s, benchmarks/allegro_hand_bench.cpp); they
///   are kept for the drives, which couple along each finger's chain. MuJoCo's peer model (the
///   bench's generated MJCF, its soft contacts) puts the resting cube within 1.1 mm of ours
///   (y -0.2054, z 0.5303 against -0.2044, 0.5307). Curling joints 1 and 2 of the three fingers under the cube
///   to 0.8 rad in 1 s turns it 1.9 rad towards the palm ("curling the three fingers").
/// - The goal cube and the six coloured plates on the faces of both cubes (as cube_multicolor's
///   coloured faces, so the keyframes show orientations) are drawn only: static objects in no
///   collision mask, moved to the cube after each step and to the goal when it changes.
/// - Block mass: 0.10985 kg (the URDF's density 400, which IsaacGym's loader reads); 0.2746 kg if
///   it used its default 1000 kg/m^3 (robots.md 9 leaves it open); `object_density` sets it.
/// - Hand reset: IsaacGym samples each joint at 0.2 U(lower, upper) and lets its limit constraint
///   push the samples of thumb_joint_0 that fall below its lower limit 0.279 back; here they are
///   clamped into the limits at the reset.
/// - max_consecutive_successes > 0: IsaacGym also restarts the episode's time limit at each
///   success; vec_env owns the time limit and counts from the episode's start. With the default 0
///   (as the reference) nothing differs.
/// - Reset order: IsaacGym resets at the start of the next step and applies that step's action to
///   the fresh state; vec_env resets at the end of the step that ended the episode. A reached
///   goal is resampled at the start of the next step, as the reference does, so the observation
///   of the success step still shows the goal just reached.
#include <elemental/render/camera.hpp>
#include <elemental/sim/bullet_world.hpp>
#include <elemental/sim/source_cut.hpp>
#include <elemental/sim/task_spec.hpp>
#include <elemental/util/config.hpp>
#include <elemental/util/rng.hpp>
#include <tasks/in_hand_reorientation.hpp>

#include <BulletCollision/CollisionShapes/btCompoundShape.h>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace elemental::tasks {

/// Every constant of the task, with the reference value (allegro_hand.py, AllegroHand.yaml) as default.
struct allegro_hand_config {
    int max_episode_length = 600;     ///< control steps (episodeLength)
    double control_dt = 2 * 0.01667;  ///< sim dt 0.01667 x controlFrequencyInv 2
    int substeps = 4;                 ///< physics steps per control step: 2 substeps x controlFrequencyInv 2
    double act_moving_average = 1.0;  ///< targets = f scale(a) + (1 - f) previous targets
    double vel_obs_scale = 0.2;
    double force_torque_obs_scale = 10.0;
    double obs_clip = 5.0;            ///< clipObservations
    // reward (compute_hand_reward, AllegroHand.yaml)
    double dist_reward_scale = -10.0;
    double rot_reward_scale = 1.0;
    double rot_eps = 0.1;
    double action_penalty_scale = -0.0002;
    double success_tolerance = 0.1;   ///< rad
    double reach_goal_bonus = 250.0;
    double fall_distance = 0.24;      ///< m from the goal position: the cube fell
    double fall_penalty = 0.0;
    int max_consecutive_successes = 0; ///< 0: no success-count reset
    double av_factor = 0.1;            ///< consecutive_successes' running-average factor
    // reset
    double reset_position_noise = 0.01;     ///< cube start + this x U(-1, 1) per axis
    double reset_dof_pos_noise = 0.2;       ///< resetDofPosRandomInterval
    double reset_dof_vel_noise = 0.0;       ///< resetDofVelRandomInterval
    bool random_object_rotation = true;     ///< the reference's Rx(pi r0) Ry(pi r1) start orientation
    /// Joint-limit and drive rows set up with one articulated-body pass instead of Bullet's two
    /// (sim/bullet_world.hpp's fill_one_sided_limit_row; the same numbers). false: Bullet's
    /// fillMultiBodyConstraint for both.
    bool lean_rows = true;
    // drives (DOF properties set by the task)
    double stiffness = 3.0, damping = 0.1, effort = 0.5, armature = 0.001;
    double max_joint_velocity = 6.283; ///< rad/s, the URDF's velocity limit (all 16 joints)
    // object and contact
    double object_size = 0.065;
    double object_density = 400.0;
    double friction = 1.0;
    double restitution = 0.0;
    bullet_settings physics{.gravity_z = -9.81, .solver_iterations = 20, .pool_size = 64};

    static allegro_hand_config from_json(const json& j) {
        allegro_hand_config c;
        config_reader r(j, "task");
        c.max_episode_length = r.number("max_episode_length", c.max_episode_length, 2, 1000000);
        c.control_dt = r.number("control_dt", c.control_dt, 1e-4, 1.0);
        c.substeps = r.number("substeps", c.substeps, 1, 100);
        c.act_moving_average = r.number("act_moving_average", c.act_moving_average, 0.0, 1.0);
        c.vel_obs_scale = r.number("vel_obs_scale", c.vel_obs_scale, 0.0, 100.0);
        c.force_torque_obs_scale = r.number("force_torque_obs_scale", c.force_torque_obs_scale, 0.0, 1000.0);
        c.obs_clip = r.number("obs_clip", c.obs_clip, 0.0, 1e9);
        c.dist_reward_scale = r.number("dist_reward_scale", c.dist_reward_scale, -1e4, 1e4);
        c.rot_reward_scale = r.number("rot_reward_scale", c.rot_reward_scale, -1e4, 1e4);
        c.rot_eps = r.number("rot_eps", c.rot_eps, 1e-6, 10.0);
        c.action_penalty_scale = r.number("action_penalty_scale", c.action_penalty_scale, -1e3, 1e3);
        c.success_tolerance = r.number("success_tolerance", c.success_tolerance, 0.0, 3.2);
        c.reach_goal_bonus = r.number("reach_goal_bonus", c.reach_goal_bonus, -1e6, 1e6);
        c.fall_distance = r.number("fall_distance", c.fall_distance, 0.01, 10.0);
        c.fall_penalty = r.number("fall_penalty", c.fall_penalty, -1e6, 1e6);
        c.max_consecutive_successes = r.number("max_consecutive_successes", c.max_consecutive_successes, 0, 1000000);
        c.av_factor = r.number("av_factor", c.av_factor, 0.0, 1.0);
        c.reset_position_noise = r.number("reset_position_noise", c.reset_position_noise, 0.0, 0.1);
        c.reset_dof_pos_noise = r.number("reset_dof_pos_noise", c.reset_dof_pos_noise, 0.0, 1.0);
        c.reset_dof_vel_noise = r.number("reset_dof_vel_noise", c.reset_dof_vel_noise, 0.0, 10.0);
        c.random_object_rotation = r.boolean("random_object_rotation", c.random_object_rotation);
        c.lean_rows = r.boolean("lean_rows", c.lean_rows);
        c.stiffness = r.number("stiffness", c.stiffness, 0.0, 1e4);
        c.damping = r.number("damping", c.damping, 0.0, 1e3);
        c.effort = r.number("effort", c.effort, 0.0, 1e3);
        c.armature = r.number("armature", c.armature, 0.0, 1.0);
        c.max_joint_velocity = r.number("max_joint_velocity", c.max_joint_velocity, 0.1, 1e3);
        c.object_size = r.number("object_size", c.object_size, 0.01, 0.2);
        c.object_density = r.number("object_density", c.object_density, 1.0, 1e5);
        c.friction = r.number("friction", c.friction, 0.0, 10.0);
        c.restitution = r.number("restitution", c.restitution, 0.0, 1.0);
        c.physics.gravity_z = r.number("gravity_z", c.physics.gravity_z, -100.0, 100.0);
        c.physics.solver_iterations = r.number("solver_iterations", c.physics.solver_iterations, 1, 1000);
        c.physics.sparse_solve = r.boolean("sparse_solve", c.physics.sparse_solve);
        r.finish();
        return c;
    }
};

/// allegro_touch_sensor.urdf's numbers (robots.md 7.1, 7.2), in IsaacGym's DOF order.
namespace allegro_model {

inline constexpr int num_dofs = 16;

struct box {
    std::array<double, 3> lo, hi; ///< bounding box of a collision mesh, link frame
};
/// One URDF link with the joint into it.
struct link {
    const char* joint;
    int parent;                       ///< link index, -1 for the palm
    std::array<double, 3> xyz, rpy;   ///< joint origin in the parent link's frame
    double lower, upper;              ///< rad
    double mass;
    std::array<double, 6> inertia;    ///< ixx, iyy, izz, ixy, ixz, iyz about the link origin (= its COM)
    std::array<box, 2> boxes;         ///< the second is empty (lo = hi) except on link_3 (the sensor tip)
};

inline constexpr std::array<double, 6> link0_inertia = {1.01667e-6, 6.47677e-7, 1.01667e-6, 0, 0, 0};
inline constexpr std::array<double, 6> link1_inertia = {7.95654e-5, 2.47089e-5, 7.95654e-5, 1.7199e-5, 8.75875e-6, 2.41313e-5};
inline constexpr std::array<double, 6> link2_inertia = {2.63979e-5, 1.34949e-5, 2.63979e-5, 6.67968e-6, 4.78363e-6, 9.372e-6};
/// link_3 + its biotac tip (9.68e-7 on the diagonal, identity offset)
inline constexpr std::array<double, 6> link3_inertia = {4.701248e-6 + 9.68e-7, 3.649312e-6 + 9.68e-7, 4.701248e-6 + 9.68e-7,
                                                        1.255968e-6, 1.2936e-6, 1.7622e-6};
inline constexpr box no_box = {{0, 0, 0}, {0, 0, 0}};
inline constexpr box base_box = {{-0.0098, -0.0135, -0.0157}, {0.0098, 0.0135, 0.0063}};
inline constexpr box proximal_box = {{-0.0088, -0.0147, -0.0142}, {0.0628, 0.0098, 0.0142}};
inline constexpr box medial_box = {{-0.0063, -0.0147, -0.0142}, {0.0472, 0.0098, 0.0142}};
inline constexpr box sensor_box = {{-0.0063, -0.0100, -0.0137}, {0.0370, 0.0085, 0.0137}};
inline constexpr box tip_box = {{0.0324, -0.0042, -0.0070}, {0.0622, 0.0150, 0.0071}};
inline constexpr double finger_lower = -0.279244, finger_upper = 1.727825, spread = 0.558489;
inline constexpr double half_pi = 1.57075; ///< as the URDF writes it

/// index (0-3), middle (4-7), ring (8-11), thumb (12-15): IsaacGym's depth-first, alphabetical order.
inline constexpr std::array<link, num_dofs> links{{
    {"index_joint_0", -1, {0.0514302, -0.03632, -0.0113}, {3.1415, -half_pi, -0.0872639}, -spread, spread, 0.0119, link0_inertia, {base_box, no_box}},
    {"index_joint_1", 0, {0, 0, 0}, {3.1415, -half_pi, half_pi}, finger_lower, finger_upper, 0.065, link1_inertia, {proximal_box, no_box}},
    {"index_joint_2", 1, {0.054, 0, 0}, {0, 0, 0}, finger_lower, finger_upper, 0.0355, link2_inertia, {medial_box, no_box}},
    {"index_joint_3", 2, {0.0384, 0, 0}, {0, 0, 0}, finger_lower, finger_upper, 0.0306, link3_inertia, {sensor_box, tip_box}},
    {"middle_joint_0", -1, {0.0537375, 0.0087771, -0.0113}, {3.1415, -half_pi, 0}, -spread, spread, 0.0119, link0_inertia, {base_box, no_box}},
    {"middle_joint_1", 4, {0, 0, 0}, {3.1415, -half_pi, half_pi}, finger_lower, finger_upper, 0.065, link1_inertia, {proximal_box, no_box}},
    {"middle_joint_2", 5, {0.054, 0, 0}, {0, 0, 0}, finger_lower, finger_upper, 0.0355, link2_inertia, {medial_box, no_box}},
    {"middle_joint_3", 6, {0.0384, 0, 0}, {0, 0, 0}, finger_lower, finger_upper, 0.0306, link3_inertia, {sensor_box, tip_box}},
    {"ring_joint_0", -1, {0.0514302, 0.0538749, -0.0113}, {3.1415, -half_pi, 0.0872639}, -spread, spread, 0.0119, link0_inertia, {base_box, no_box}},
    {"ring_joint_1", 8, {0, 0, 0}, {3.1415, -half_pi, half_pi}, finger_lower, finger_upper, 0.065, link1_inertia, {proximal_box, no_box}},
    {"ring_joint_2", 9, {0.054, 0, 0}, {0, 0, 0}, finger_lower, finger_upper, 0.0355, link2_inertia, {medial_box, no_box}},
    {"ring_joint_3", 10, {0.0384, 0, 0}, {0, 0, 0}, finger_lower, finger_upper, 0.0306, link3_inertia, {sensor_box, tip_box}},
    {"thumb_joint_0", -1, {-0.0367482, -0.0081281, -0.0295}, {-half_pi, -half_pi, 1.4834861}, 0.279244, half_pi, 0.0176,
     {1.89273e-5, 1.43008e-5, 1.89273e-5, 7.16716e-6, 5.35568e-6, 6.8068e-6}, {box{{-0.0080, -0.0375, -0.0325}, {0.0260, 0.0080, 0.0108}}, no_box}},
    {"thumb_joint_1", 12, {0.005, 0, 0}, {half_pi, 0, 0}, -0.331603, 1.151883, 0.0119,
     {4.24251e-6, 4.52363e-6, 4.24251e-6, 1.032087e-6, 1.603525e-6, 1.44808e-6}, {box{{-0.0135, -0.0098, 0.0397}, {0.0135, 0.0098, 0.0617}}, no_box}},
    {"thumb_joint_2", 13, {0, 0, 0.0554}, {3.1415, -half_pi, 0}, finger_lower, finger_upper, 0.038,
     {4.3044e-5, 1.44452e-5, 4.3044e-5, 9.57068e-6, 5.1205e-6, 1.342825e-5}, {box{{-0.0088, -0.0147, -0.0142}, {0.0577, 0.0098, 0.0142}}, no_box}},
    {"thumb_joint_3", 14, {0.0514, 0, 0}, {0, 0, 0}, finger_lower, 1.762731, 0.0388 + 0.021,
     {3.29223e-5 + 9.68e-7, 1.47493e-5 + 9.68e-7, 3.29223e-5 + 9.68e-7, 8.042076e-6, 5.2283e-6, 1.1283525e-5},
     {box{{-0.0100, -0.0137, -0.0143}, {0.0520, 0.0096, 0.0141}}, box{{0.0476, -0.0044, -0.0071}, {0.0771, 0.0147, 0.0071}}}},
}};

/// The palm's and the mount's collision boxes (robots.md 7.1), each in its own frame.
inline constexpr box palm_box = {{-0.0579, -0.0499, -0.0983}, {0.0423, 0.0674, 0.0}};
inline constexpr box mount_box = {{-0.038, -0.038, 0}, {0.038, 0.038, 0.023}};
/// allegro_mount_joint (fixed): the palm's frame in the mount's.
inline constexpr std::array<double, 3> mount_to_palm_xyz = {-0.008219, -0.02063, 0.08086};
inline constexpr std::array<double, 3> mount_to_palm_rpy = {0, -1.5708, 0.785398};
/// The far end of each sensor tip along its link_3's x (robots.md 7.2's fingertip ends).
inline constexpr double finger_tip_x = 0.0622, thumb_tip_x = 0.0771;

/// URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll).
inline Eigen::Matrix3d rpy_matrix(const std::array<double, 3>& rpy) {
    return (Eigen::AngleAxisd(rpy[2], Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(rpy[1], Eigen::Vector3d::UnitY()) *
            Eigen::AngleAxisd(rpy[0], Eigen::Vector3d::UnitX()))
        .toRotationMatrix();
}
inline Eigen::Matrix3d inertia_matrix(const std::array<double, 6>& i) {
    Eigen::Matrix3d m;
    m << i[0], i[3], i[4], i[3], i[1], i[5], i[4], i[5], i[2];
    return m;
}

} // namespace allegro_model

/// One AllegroHand world (the `World` of `vec_env`).
class allegro_hand {
public:
    using config = allegro_hand_config;
    static constexpr int obs_dim = 88;
    static constexpr int act_dim = 16;
    static constexpr int num_dofs = allegro_model::num_dofs;
    static constexpr double pi = 3.14159265358979323846;
    /// Where the cube starts (before noise), and the goal position the reward reads (start - 0.04 z).
    static inline const btVector3 object_start{0.0, -0.2, 0.56};
    static inline const btVector3 goal_position{0.0, -0.2, 0.52};
    /// Where the goal cube is drawn: goal_position + (-0.2, -0.06, 0.12).
    static inline const btVector3 goal_display{-0.2, -0.26, 0.64};

    static task_spec make_spec(const config& c) {
        task_spec s;
        s.name = "allegro_hand";
        s.description = "to make the hand spin the object to a target orientation";
        s.obs_dim = obs_dim;
        s.act_dim = act_dim;
        s.max_episode_length = c.max_episode_length;
        s.control_dt = c.control_dt;
        s.substeps = c.substeps;
        const std::string joints =
            "order index 0-3, middle 4-7, ring 8-11, thumb 12-15 (joint 0 of a finger spreads it sideways, joints 1-3 "
            "curl it towards the palm side; thumb 0 swings the thumb about the palm's long axis towards the fingers, 1-3 bend it)";
        const std::string clip = "; clipped to +-" + spec_number(c.obs_clip);
        s.layout = {
            {"dof_positions", 0, 16, "joint angles scaled to [-1, 1] between their limits, " + joints},
            {"dof_velocities", 16, 32, "joint velocities (rad/s) x " + spec_number(c.vel_obs_scale) + ", " + joints + clip},
            {"dof_forces", 32, 48, "drive torque of each joint (N m, at most " + spec_number(c.effort) + ") x " +
                                       spec_number(c.force_torque_obs_scale) + clip},
            {"object_position", 48, 51,
             "cube centre (m, world x y z; the palm faces up at z 0.5, the fingers point along -y; the cube starts at "
             "(0, -0.2, 0.56) on the fingers)"},
            {"object_orientation", 51, 55, "cube orientation quaternion (x, y, z, w), world frame"},
            {"object_linear_velocity", 55, 58, "cube velocity (m/s, world)" + clip},
            {"object_angular_velocity", 58, 61, "cube angular velocity (rad/s, world) x " + spec_number(c.vel_obs_scale) + clip},
            {"goal_position", 61, 64,
             "goal position (m, fixed at (0, -0.2, 0.52)); the episode fails when the cube is " +
                 spec_number(c.fall_distance) + " m or more from it"},
            {"goal_orientation", 64, 68, "target orientation quaternion (x, y, z, w), resampled each time it is reached"},
            {"object_to_goal_rotation", 68, 72,
             "quat(cube) * conj(quat(goal)), (x, y, z, w): the rotation left to do; the angle 2 asin(|xyz|) <= " +
                 spec_number(c.success_tolerance) + " rad is a success"},
            {"actions", 72, 88, "the actions just applied: joint targets scaled to [-1, 1] between the limits, " + joints},
        };
        s.success = success_kind::consecutive_successes;
        s.success_av_factor = c.av_factor;
        s.success_name = "consecutive successes";
        s.visual = visual_demo_kind::keyframes;
        return s;
    }

    static std::string_view observation_source() {
        static const std::string src = cut_marked_source(__FILE__);
        return src;
    }

    allegro_hand(const config& c, const task_spec&) : cfg_(c), world_(c.physics) { build(); }

    void reset(rng& g) {
        episode_.start_trace();
        std::array<double, num_dofs> q{}, qd{};
        for (int j = 0; j < num_dofs; ++j) {
            // reset_idx: default (0) + noise x (delta_min + (delta_max - delta_min) U(0, 1))
            const double lo = lower(j), hi = upper(j);
            q[j] = std::clamp(cfg_.reset_dof_pos_noise * (lo + (hi - lo) * uniform(g, 0.0f, 1.0f)), lo, hi);
            qd[j] = cfg_.reset_dof_vel_noise * uniform(g, -1.0f, 1.0f);
        }
        const auto n = static_cast<float>(cfg_.reset_position_noise);
        const btVector3 pos = object_start + btVector3(uniform(g, -n, n), uniform(g, -n, n), uniform(g, -n, n));
        const float r0 = uniform(g, -1.0f, 1.0f), r1 = uniform(g, -1.0f, 1.0f);
        const btQuaternion rot = cfg_.random_object_rotation ? randomize_rotation(r0, r1) : btQuaternion::getIdentity();
        goal_rng_.seed(g());
        set_state(q, qd, pos, rot, random_goal());
    }

    /// Puts the joints at q (velocities qd, targets q), the cube at `object_pos` with orientation
    /// `object_rot` (x, y, z, w) at rest, and the goal at `goal_rot`; a new episode's counters.
    void set_state(const std::array<double, num_dofs>& q, const std::array<double, num_dofs>& qd, const btVector3& object_pos,
                   const btQuaternion& object_rot, const btQuaternion& goal_rot) {
        for (int j = 0; j < num_dofs; ++j) {
            hand_->setJointPos(j, q[j]);
            hand_->setJointVel(j, qd[j]);
            drives_[static_cast<std::size_t>(j)]->set_target(q[j]);
            drives_[static_cast<std::size_t>(j)]->internalSetAppliedImpulse(0, 0);
            limits_[static_cast<std::size_t>(j)]->internalSetAppliedImpulse(0, 0);
            limits_[static_cast<std::size_t>(j)]->internalSetAppliedImpulse(1, 0);
            prev_targets_[static_cast<std::size_t>(j)] = q[j];
        }
        set_object(object_pos, object_rot);
        set_goal(goal_rot);
        hand_->clearForcesAndTorques();
        sync_transforms();
        place_plates(0, btTransform(object_rot, object_pos));
        world_.clear_contacts(); // a new episode inherits no contact point or warm start
        actions_.fill(0.0f);
        dof_force_.fill(0.0);
        episode_.clear_counters();
    }
    void set_object(const btVector3& pos, const btQuaternion& rot) { in_hand::place_at_rest(*cube_, pos, rot); }
    /// The goal orientation (x, y, z, w); moves the drawn goal cube.
    void set_goal(const btQuaternion& rot) {
        goal_rot_ = rot;
        goal_marker_->setWorldTransform(btTransform(rot, goal_display));
        place_plates(1, btTransform(rot, goal_display));
    }

    void step(const float* action) {
        // pre_physics_step: a goal reached in the last step is replaced before the action acts.
        if (episode_.reset_goal) {
            set_goal(random_goal());
            episode_.reset_goal = false;
        }
        for (int j = 0; j < num_dofs; ++j) {
            const auto sj = static_cast<std::size_t>(j);
            actions_[sj] = std::clamp(action[j], -1.0f, 1.0f);
            // scale(a, lower, upper), the moving average, then the limits
            const double scaled = lower(j) + 0.5 * (static_cast<double>(actions_[sj]) + 1.0) * (upper(j) - lower(j));
            const double target = std::clamp(cfg_.act_moving_average * scaled + (1.0 - cfg_.act_moving_average) * prev_targets_[sj],
                                             lower(j), upper(j));
            prev_targets_[sj] = target;
            drives_[sj]->set_target(target);
        }
        const double h = cfg_.control_dt / cfg_.substeps;
        const btVector3 g = world_.dynamics().getGravity();
        for (int k = 0; k < cfg_.substeps; ++k) {
            hand_->clearForcesAndTorques();
            // disable_gravity on the hand: cancel the world's gravity at every link's COM.
            for (int l = 0; l < num_dofs; ++l) hand_->addLinkForce(l, -g * hand_->getLinkMass(l));
            world_.step(h);
        }
        for (int j = 0; j < num_dofs; ++j) dof_force_[static_cast<std::size_t>(j)] = drives_[static_cast<std::size_t>(j)]->getAppliedImpulse(0) / h;
        place_plates(0, btTransform(object_orientation(), cube_->getBasePos()));
        episode_.check_blow_up(*cube_, *hand_, num_dofs, lower, upper);
        // compute_hand_reward's goal test on this step's observation (evaluate reads the same).
        std::array<float, obs_dim> obs{};
        observe(obs.data());
        episode_.record(reward_terms(obs.data(), actions_.data(), cfg_));
    }

    // <elemental:observation>
    // IsaacGym's AllegroHand compute_full_state. World frame: z up; the hand is fixed palm-up at
    // z 0.5 with its fingers pointing along -y; the cube lies on the fingers. Quaternions are
    // (x, y, z, w). DOF order: index 0-3, middle 4-7, ring 8-11, thumb 12-15.
    void observe(float* obs_buf) const {
        const btVector3 object_pos = cube_->getBasePos();
        const btQuaternion object_rot = object_orientation();
        const btVector3 object_linvel = cube_->getBaseVel();
        const btVector3 object_angvel = cube_->getBaseOmega();
        const btVector3 goal_pos = goal_position;
        const btQuaternion goal_rot = goal_rot_;
        const btQuaternion quat_diff = object_rot * goal_rot.inverse(); // quat_mul(object_rot, quat_conjugate(goal_rot))

        float obs[88];
        for (int dof = 0; dof < 16; ++dof) {
            const double dof_pos = hand_->getJointPos(dof), dof_vel = hand_->getJointVel(dof);
            // unscale(x, lower, upper) = (2x - upper - lower) / (upper - lower)
            obs[dof] = static_cast<float>((2.0 * dof_pos - upper(dof) - lower(dof)) / (upper(dof) - lower(dof)));
            obs[16 + dof] = static_cast<float>(cfg_.vel_obs_scale * dof_vel);
            obs[32 + dof] = static_cast<float>(cfg_.force_torque_obs_scale * dof_force_[dof]);
        }
        for (int k = 0; k < 3; ++k) obs[48 + k] = static_cast<float>(object_pos[k]);
        for (int k = 0; k < 4; ++k) obs[51 + k] = static_cast<float>(object_rot[k]);
        for (int k = 0; k < 3; ++k) obs[55 + k] = static_cast<float>(object_linvel[k]);
        for (int k = 0; k < 3; ++k) obs[58 + k] = static_cast<float>(cfg_.vel_obs_scale * object_angvel[k]);
        for (int k = 0; k < 3; ++k) obs[61 + k] = static_cast<float>(goal_pos[k]);
        for (int k = 0; k < 4; ++k) obs[64 + k] = static_cast<float>(goal_rot[k]);
        for (int k = 0; k < 4; ++k) obs[68 + k] = static_cast<float>(quat_diff[k]);
        for (int dof = 0; dof < 16; ++dof) obs[72 + dof] = actions_[dof];

        for (int i = 0; i < 88; ++i)
            obs_buf[i] = std::clamp(obs[i], static_cast<float>(-cfg_.obs_clip), static_cast<float>(cfg_.obs_clip));
    }
    // </elemental:observation>

    /// compute_hand_reward's terms on one observation and action (tasks/in_hand_reorientation.hpp).
    using terms = in_hand::reward_terms;
    [[nodiscard]] static terms reward_terms(const float* obs, const float* action, const config& c) {
        return in_hand::compute_hand_reward(c, c.success_tolerance, obs + 48, obs + 61, obs + 68, action, act_dim);
    }

    /// Ground-truth reward of reaching `obs` with `action`; the success signal is the number of
    /// goals reached in this episode so far (IsaacGym's `successes`). True when the cube fell or
    /// max_consecutive_successes (if > 0) goals were reached.
    bool evaluate(const float* obs, const float* action, float& reward, float& success) const {
        return episode_.evaluate([&] { return reward_terms(obs, action, cfg_); }, cfg_.max_consecutive_successes, reward, success);
    }

    /// Four keyframes of the last finished episode (the current one if none): the start, the
    /// first two goals reached (half-way to the first and the first when only one is reached),
    /// and the last step; evenly spaced when no goal is reached. Fractions of the episode's steps.
    [[nodiscard]] std::vector<double> keyframe_fractions() const {
        return episode_.keyframes();
    }
    [[nodiscard]] render::camera_hint camera_hint() const {
        return {.azimuth_deg = 150, .elevation_deg = 45, .fov_y_deg = 30, .margin = 0.04,
                .target = Eigen::Vector3d(-0.08, -0.17, 0.55), .distance = 0.75, .ground_z = 0.0};
    }

    // State the reward, the tests and scripted controllers read.
    /// The cube's orientation (x, y, z, w).
    [[nodiscard]] btQuaternion object_orientation() const { return cube_->getWorldToBaseRot().inverse(); }
    [[nodiscard]] const btVector3& object_position() const { return cube_->getBasePos(); }
    [[nodiscard]] btVector3 object_velocity() const { return cube_->getBaseVel(); }
    [[nodiscard]] btVector3 object_angular_velocity() const { return cube_->getBaseOmega(); }
    [[nodiscard]] const btQuaternion& goal_orientation() const noexcept { return goal_rot_; }
    [[nodiscard]] int successes() const noexcept { return episode_.successes; }
    [[nodiscard]] bool goal_reset_pending() const noexcept { return episode_.reset_goal; }
    [[nodiscard]] double drive_target(int j) const { return drives_[static_cast<std::size_t>(j)]->target(); }
    [[nodiscard]] double joint_position(int j) const { return hand_->getJointPos(j); }
    [[nodiscard]] static double lower(int j) { return allegro_model::links[static_cast<std::size_t>(j)].lower; }
    [[nodiscard]] static double upper(int j) { return allegro_model::links[static_cast<std::size_t>(j)].upper; }
    /// World position of a point given in URDF link j's frame (j = -1: the palm).
    [[nodiscard]] btVector3 link_point(int j, const btVector3& p) const {
        if (j < 0) return hand_->getBasePos() + quatRotate(hand_->getWorldToBaseRot().inverse(), p);
        return hand_->localPosToWorld(j, principal_[static_cast<std::size_t>(j)].transpose() * p);
    }
    /// World direction of an axis given in URDF link j's frame.
    [[nodiscard]] btVector3 link_direction(int j, const btVector3& d) const {
        return hand_->localDirToWorld(j, principal_[static_cast<std::size_t>(j)].transpose() * d);
    }
    /// The far end of finger f's sensor tip (0 index, 1 middle, 2 ring, 3 thumb).
    [[nodiscard]] btVector3 fingertip(int f) const {
        return link_point(4 * f + 3, btVector3(f == 3 ? allegro_model::thumb_tip_x : allegro_model::finger_tip_x, 0, 0));
    }
    /// Total mass of the 16 moving links (kg).
    [[nodiscard]] double finger_mass() const {
        double m = 0;
        for (int l = 0; l < num_dofs; ++l) m += hand_->getLinkMass(l);
        return m;
    }
    [[nodiscard]] double object_mass() const { return cube_->getBaseMass(); }
    [[nodiscard]] const config& settings() const noexcept { return cfg_; }
    [[nodiscard]] const bullet_world& physics() const noexcept { return world_; }
    [[nodiscard]] const btMultiBody& hand() const noexcept { return *hand_; }

    /// Updates link transforms after the state was set directly (renderer and contacts read them).
    void sync_transforms() {
        btAlignedObjectArray<btQuaternion> q;
        btAlignedObjectArray<btVector3> m;
        hand_->forwardKinematics(q, m);
        hand_->updateCollisionObjectWorldTransforms(q, m);
        cube_->forwardKinematics(q, m);
        cube_->updateCollisionObjectWorldTransforms(q, m);
    }

    /// randomize_rotation(r0, r1) = quat_from_angle_axis(r0 pi, x) * quat_from_angle_axis(r1 pi, y).
    static btQuaternion randomize_rotation(double r0, double r1) { return in_hand::randomize_rotation(r0, r1); }

private:
    static constexpr int hand_group = 1, object_group = 2, goal_group = 4, ground_group = 8;

    /// Six coloured plates on the faces of the cube (c = 0) or of the goal cube (c = 1), as the
    /// reference's cube_multicolor: drawn only (no body, in nobody's collision mask), moved with it.
    void place_plates(int c, const btTransform& at) {
        const double h = 0.5 * cfg_.object_size + 0.0005;
        for (int f = 0; f < 6; ++f) {
            btVector3 n(0, 0, 0);
            n[f / 2] = f % 2 ? -h : h;
            plates_[static_cast<std::size_t>(6 * c + f)]->setWorldTransform(at * btTransform(btQuaternion::getIdentity(), n));
        }
    }

    btQuaternion random_goal() {
        const float r0 = uniform(goal_rng_, -1.0f, 1.0f), r1 = uniform(goal_rng_, -1.0f, 1.0f);
        return randomize_rotation(r0, r1);
    }

    static btMatrix3x3 to_bt(const Eigen::Matrix3d& m) {
        return btMatrix3x3(m(0, 0), m(0, 1), m(0, 2), m(1, 0), m(1, 1), m(1, 2), m(2, 0), m(2, 1), m(2, 2));
    }
    static btVector3 to_bt(const std::array<double, 3>& v) { return btVector3(v[0], v[1], v[2]); }

    /// A compound of the boxes (min, max corners in URDF frame F) in a body frame B with
    /// v_B = to_body v_F.
    btCompoundShape* boxes(const std::vector<allegro_model::box>& pieces, const btMatrix3x3& to_body) {
        auto* c = world_.own(std::make_unique<btCompoundShape>(false, static_cast<int>(pieces.size())));
        for (const auto& p : pieces) {
            const btVector3 lo = to_bt(p.lo), hi = to_bt(p.hi);
            auto* b = world_.own(std::make_unique<btBoxShape>(0.5 * (hi - lo)));
            b->setMargin(0.001);
            c->addChildShape(btTransform(to_body, to_body * (0.5 * (lo + hi))), b);
        }
        c->setMargin(0.001);
        return c;
    }
    void material(btCollisionObject* c, const btVector3& color) const {
        c->setFriction(cfg_.friction);
        c->setRestitution(cfg_.restitution);
        c->setCustomDebugColor(color);
    }

    void build() {
        using namespace allegro_model;
        // --- the hand: the palm (merged with the mount) is the fixed base, in the palm's frame.
        const Eigen::Quaterniond mount_rot_e = Eigen::AngleAxisd(pi, Eigen::Vector3d::UnitY()) *
                                               Eigen::AngleAxisd(0.47 * pi, Eigen::Vector3d::UnitX()) *
                                               Eigen::AngleAxisd(pi / 4, Eigen::Vector3d::UnitZ());
        const Eigen::Matrix3d mount_rot = mount_rot_e.toRotationMatrix();
        const Eigen::Vector3d mount_pos(0, 0, 0.5);
        const Eigen::Matrix3d palm_in_mount = rpy_matrix(mount_to_palm_rpy);
        const Eigen::Vector3d palm_offset(mount_to_palm_xyz[0], mount_to_palm_xyz[1], mount_to_palm_xyz[2]);
        const Eigen::Matrix3d palm_rot = mount_rot * palm_in_mount;
        const Eigen::Vector3d palm_pos = mount_pos + mount_rot * palm_offset;

        hand_ = world_.add(std::make_unique<btMultiBody>(num_dofs, 0.4654, btVector3(1e-4, 1e-4, 1e-4), true, false));
        btQuaternion palm_q;
        to_bt(palm_rot).getRotation(palm_q);
        hand_->setBasePos(btVector3(palm_pos.x(), palm_pos.y(), palm_pos.z()));
        hand_->setWorldToBaseRot(palm_q.inverse());
        // Each Bullet link frame is its link's principal frame: U (columns: the principal axes in
        // the URDF link frame), inertia diagonal D, the armature added about the joint's z first.
        std::array<Eigen::Matrix3d, num_dofs> U;
        for (int j = 0; j < num_dofs; ++j) {
            const link& L = links[static_cast<std::size_t>(j)];
            Eigen::Matrix3d I = inertia_matrix(L.inertia);
            I(2, 2) += cfg_.armature;
            Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(I);
            Eigen::Matrix3d u = es.eigenvectors();
            if (u.determinant() < 0) u.col(2) = -u.col(2);
            U[static_cast<std::size_t>(j)] = u;
            principal_[static_cast<std::size_t>(j)] = to_bt(u);
            const Eigen::Vector3d d = es.eigenvalues().cwiseMax(1e-9);
            const Eigen::Matrix3d up = L.parent < 0 ? Eigen::Matrix3d::Identity() : U[static_cast<std::size_t>(L.parent)];
            // the child's principal frame in the parent's: v_Bp = U_p^T R_joint U_c v_Bc
            const Eigen::Matrix3d child_in_parent = up.transpose() * rpy_matrix(L.rpy) * u;
            btQuaternion rot_parent_to_this;
            to_bt(Eigen::Matrix3d(child_in_parent.transpose())).getRotation(rot_parent_to_this);
            const Eigen::Vector3d axis = u.transpose() * Eigen::Vector3d::UnitZ();
            const Eigen::Vector3d offset = up.transpose() * Eigen::Vector3d(L.xyz[0], L.xyz[1], L.xyz[2]);
            hand_->setupRevolute(j, L.mass, btVector3(d.x(), d.y(), d.z()), L.parent, rot_parent_to_this,
                                 btVector3(axis.x(), axis.y(), axis.z()), btVector3(offset.x(), offset.y(), offset.z()),
                                 btVector3(0, 0, 0), true);
        }
        hand_->finalizeMultiDof();
        hand_->setLinearDamping(0);
        hand_->setAngularDamping(0);
        hand_->setMaxCoordinateVelocity(cfg_.max_joint_velocity); // clamps every joint speed after each step's update
        hand_->setCanSleep(false);
        hand_->setHasSelfCollision(false);
        hand_->setUseGyroTerm(false);

        const btVector3 black(0.12, 0.12, 0.14), white(0.92, 0.92, 0.9), tip_color(0.95, 0.55, 0.15);
        const int hand_mask = object_group;
        // the palm and the mount (the mount's box in the palm's frame)
        auto* palm = boxes({palm_box}, btMatrix3x3::getIdentity());
        const Eigen::Matrix3d mount_in_palm = palm_in_mount.transpose();
        const Eigen::Vector3d mount_center(0.5 * (mount_box.lo[0] + mount_box.hi[0]), 0.5 * (mount_box.lo[1] + mount_box.hi[1]),
                                           0.5 * (mount_box.lo[2] + mount_box.hi[2]));
        const Eigen::Vector3d mount_at = mount_in_palm * (mount_center - palm_offset);
        auto* mount = world_.own(std::make_unique<btBoxShape>(btVector3(0.038, 0.038, 0.0115)));
        mount->setMargin(0.001);
        palm->addChildShape(btTransform(to_bt(mount_in_palm), btVector3(mount_at.x(), mount_at.y(), mount_at.z())), mount);
        material(world_.add_collider(hand_, -1, palm, hand_group, hand_mask), black);
        for (int j = 0; j < num_dofs; ++j) {
            const link& L = links[static_cast<std::size_t>(j)];
            std::vector<box> pieces = {L.boxes[0]};
            if (L.boxes[1].hi[0] > L.boxes[1].lo[0]) pieces.push_back(L.boxes[1]);
            const btMatrix3x3 to_body = principal_[static_cast<std::size_t>(j)].transpose();
            const bool tip = j % 4 == 3;
            material(world_.add_collider(hand_, j, boxes(pieces, to_body), hand_group, hand_mask), tip ? tip_color : (j % 2 ? white : black));
        }
        for (int j = 0; j < num_dofs; ++j) {
            auto limit = std::make_unique<speculative_joint_limit>(hand_, j, lower(j), upper(j), cfg_.lean_rows);
            limit->finalizeMultiDof(); // allocates the rows' impulse slots, which set_state clears
            limits_[static_cast<std::size_t>(j)] = limit.get();
            world_.add_constraint(std::move(limit));
            auto drive = std::make_unique<implicit_pd_drive>(hand_, j, cfg_.stiffness, cfg_.damping, cfg_.effort, cfg_.lean_rows);
            drive->finalizeMultiDof();
            drives_[static_cast<std::size_t>(j)] = drive.get();
            world_.add_constraint(std::move(drive));
        }

        // --- the cube: a free box
        const double s = cfg_.object_size, mass = cfg_.object_density * s * s * s, i = mass * s * s / 6;
        cube_ = world_.add(std::make_unique<btMultiBody>(0, mass, btVector3(i, i, i), false, false));
        cube_->finalizeMultiDof();
        cube_->setLinearDamping(0);
        cube_->setAngularDamping(0);
        cube_->setMaxCoordinateVelocity(1e3);
        cube_->setCanSleep(false);
        auto* cube_shape = world_.own(std::make_unique<btBoxShape>(btVector3(s / 2, s / 2, s / 2)));
        cube_shape->setMargin(0.001);
        material(world_.add_collider(cube_, -1, cube_shape, object_group, hand_group | ground_group), btVector3(0.2, 0.45, 0.9));
        // --- the goal cube: drawn, never touched (its group is in nobody's mask, its mask is empty)
        auto* goal_shape = world_.own(std::make_unique<btBoxShape>(btVector3(s / 2, s / 2, s / 2)));
        goal_shape->setMargin(0.001);
        goal_marker_ = world_.add_static(goal_shape, btTransform(btQuaternion::getIdentity(), goal_display), goal_group, 0);
        goal_marker_->setCustomDebugColor(btVector3(0.35, 0.8, 0.35));
        // face plates: +x red, -x purple, +y yellow, -y white, +z pink, -z black, on both cubes
        const btVector3 face_colors[6] = {{0.85, 0.15, 0.1}, {0.45, 0.15, 0.6}, {0.95, 0.85, 0.1},
                                          {0.97, 0.97, 0.97}, {0.95, 0.5, 0.7}, {0.08, 0.08, 0.08}};
        const double plate = 0.6 * s, thin = 0.001;
        for (int f = 0; f < 6; ++f) {
            btVector3 half(plate / 2, plate / 2, plate / 2);
            half[f / 2] = thin / 2;
            auto* shape = world_.own(std::make_unique<btBoxShape>(half));
            shape->setMargin(0.0002);
            for (int c = 0; c < 2; ++c) {
                btRigidBody* b = world_.add_static(shape, btTransform::getIdentity(), goal_group, 0);
                b->setCustomDebugColor(face_colors[f]);
                plates_[static_cast<std::size_t>(6 * c + f)] = b;
            }
        }
        // --- the ground (add_ground), for the falling cube
        auto* ground = world_.own(std::make_unique<btStaticPlaneShape>(btVector3(0, 0, 1), 0.0));
        btRigidBody* gr = world_.add_static(ground, btTransform::getIdentity(), ground_group, object_group);
        gr->setFriction(cfg_.friction);
        gr->setRestitution(cfg_.restitution);

        auto& info = world_.dynamics().getSolverInfo();
        info.m_solverMode |= SOLVER_USE_2_FRICTION_DIRECTIONS;
        info.m_solverMode |= SOLVER_USE_ARTICULATED_WARMSTARTING;
        info.m_articulatedWarmstartingFactor = 1.0;
        info.m_splitImpulse = false;
        rng g0(0);
        reset(g0);
    }

    config cfg_;
    bullet_world world_;
    btMultiBody* hand_ = nullptr;
    btMultiBody* cube_ = nullptr;
    btRigidBody* goal_marker_ = nullptr;
    std::array<btRigidBody*, 12> plates_{}; ///< drawn face plates: 0-5 the cube's, 6-11 the goal's
    std::array<implicit_pd_drive*, num_dofs> drives_{};
    std::array<speculative_joint_limit*, num_dofs> limits_{};
    std::array<btMatrix3x3, num_dofs> principal_{}; ///< U per link: v_URDF = U v_Bullet
    std::array<double, num_dofs> prev_targets_{};
    std::array<double, num_dofs> dof_force_{};
    std::array<float, num_dofs> actions_{};
    btQuaternion goal_rot_ = btQuaternion::getIdentity();
    rng goal_rng_{0};
    in_hand::goal_episode episode_;
};

} // namespace elemental::tasks
