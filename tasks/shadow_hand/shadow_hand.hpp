#pragma once
/// \file
/// ShadowHand, after IsaacGymEnvs' `tasks/shadow_hand.py` as Eureka's fork runs it
/// (`tasks/shadow_handgpt.py`, `cfg/task/ShadowHandGPT.yaml`: objectType pen) and the OpenAI hand
/// model `assets/mjcf/open_ai_assets/hand/` (reference/isaacgym_tasks.md, reference/robots.md
/// section 8): a fixed, palm-up Shadow hand (24 hinges, 20 driven, four distal joints coupled to
/// their middle joints by tendons) turns an object lying on it to a random target orientation; a
/// new target is drawn each time it is reached. The object is the pen by default (the paper's
/// numbers come from Eureka's fork, whose ShadowHand config sets objectType pen); `object_type`
/// "block" is IsaacGymEnvs' default 5 cm cube. A manipulation task: its visual demonstration is
/// four keyframes (`keyframe_fractions`: the start, the first goals reached, the end), the goal
/// drawn as a second, untouchable copy of the object beside the hand, as IsaacGym draws it.
///
/// The scene (world frame z up, robots.md 8.2, 8.7):
/// - The hand: the mount at (0, 0, 0.5) turned by its MJCF euler (pi/2, 0, pi) = Rx(pi/2) Rz(pi),
///   so the forearm runs along world -y, the palm faces up (palm -y -> world +z) at z 0.49 and
///   the fingers point along world -y. The mount and the forearm are the fixed base; 24 hinges in
///   the MJCF's DOF order: WRJ1 WRJ0, FF J3-J0, MF J3-J0, RF J3-J0, LF J4-J0, TH J4-J0, with the
///   file's body positions, axes, limits, masses, centres of mass and inertias. Gravity is off for
///   the hand (asset option disable_gravity).
/// - The pen (pen.xml): a capsule of radius 8 mm and 0.2 m between its cap centres, density 1000
///   (0.04236 kg), starting at (0, -0.39, 0.52) + 0.01 U(-1, 1) per axis, turned
///   Rx(pi/2 + 0.3 r0) Rz(pi r0) (the reference's randomize_rotation_pen, r0 used twice), so it
///   lies across the fingers' roots along the hand; at rest. The block: a 0.05 m cube of density
///   567 (0.0709 kg), starting at (0, -0.39, 0.60), turned Rx(pi r0) Ry(pi r1).
/// - The goal: orientation Rx(pi r0) Ry(pi r1), fresh r0, r1 at reset and after each success (for
///   the pen too); the position the reward reads is the object's start - 0.04 z. Drawn at that
///   position + (-0.2, -0.06, 0.12).
///
/// Actions (20, clipped to +-1) are absolute targets of the 20 driven joints (action order: DOFs
/// 0 1 2 3 4 6 7 8 10 11 12 14 15 16 17 19 20 21 22 23): target = lower + (a + 1) / 2 (upper -
/// lower), a moving average with factor 1.0 (none), clamped to the limits, held for 2 physics
/// steps of 1/120 s (control every 1/60 s). Drives: the MJCF position actuators as position drives,
/// stiffness kp (wrist 5, fingers 1 N m/rad), damping the joint's damping (wrist 0.5, fingers 0.1
/// N m s/rad), effort the actuator's forcerange (0.7245 to 4.785 N m).
/// Observation (211, full_state, the reference's order; clipped to +-5): joint positions scaled
/// to [-1, 1]; joint velocities x 0.2; joint forces x 10; the object's position, quaternion
/// (x, y, z, w), linear velocity and angular velocity x 0.2; the goal's position and quaternion;
/// the rotation from the goal to the object quat(obj) conj(quat(goal)); the five fingertip bodies'
/// (ff, mf, rf, lf, th distal) positions, quaternions, linear and angular velocities; their
/// force-torque sensors x 10; the actions. Reward (compute_hand_reward):
///   -10 |obj - goal_pos| + 1 / (rot_dist + 0.1) - 0.0002 sum a^2, + 250 when rot_dist <= the
///   tolerance (0.1 rad, doubled for the pen: 0.2; a success: the goal is resampled), + fall_penalty
///   0 when |obj - goal_pos| >= 0.24 (which ends the episode), rot_dist = 2 asin(min(|q_diff.xyz|, 1)).
/// Episodes end at a fall or after 600 steps (timeout at 599), or at max_consecutive_successes
/// goals when that is > 0 (0 by default: off). Success: IsaacGym's consecutive_successes, the
/// running average with factor 0.1 of the goals reached per finished episode
/// (success_kind::consecutive_successes; the per-step signal is the episode's goal count so far).
///
/// Where ours differs from IsaacGym's, and why:
/// - Physics: a Featherstone btMultiBody with a fixed base (mount and forearm, as
///   collapse_fixed_joints merges them) and 24 revolute links instead of PhysX's articulation (TGS,
///   8 position and 0 velocity iterations). Each Bullet link frame is its body's principal frame at
///   its centre of mass (every MJCF inertia of a moving body is isotropic, so only the armature
///   turns it); joint axes and offsets are expressed in it.
/// - Armature (wrist 0.005, fingers 0.001 kg m^2) enters as link inertia about the joint's axis,
///   as in tasks/allegro_hand: exact on that joint's own diagonal term, but the joints above it
///   with parallel axes see it too (PhysX and MuJoCo add it to the joint-space diagonal only): a
///   finger's J2 carries 0.003 of armature, WRJ0 (its axis parallel to the fingers' J2-J0,
///   partly to the thumb's and LFJ4's) about 0.019 instead of 0.005. The finger drives are
///   overdamped either way (response time about kd / kp = 0.1 s); WRJ0's damping ratio
///   kd / (2 sqrt(kp I)), with I about 0.009 kg m^2 under the reference's armature and 0.023 under
///   ours, falls from about 1.2 to about 0.7: it settles with a small overshoot.
/// - Drives: PhysX position drives are implicit; here each is one soft row in Bullet's multibody
///   solver (sim/bullet_world.hpp's `implicit_pd_drive`, backward-Euler PD) capped at the
///   actuator's forcerange (the cap bounds spring and damper together; MuJoCo caps the actuator's
///   spring only and adds the joint damping outside it). The four coupled distal joints (J0) have
///   no actuator and carry their joint damping 0.1 as a damper row (MuJoCo applies joint damping to
///   every joint; whether IsaacGym does under drive mode NONE is not in the repository, robots.md 9).
///   No joint velocity limit in the MJCF: Bullet's coordinate-velocity clamp is set to 100 rad/s
///   (PhysX's default maximum joint velocity). DOF friction (frictionloss 0.001 N m) and the
///   asset's angular_damping 0.01 are not modelled.
/// - Tendons: the four fixed tendons (length 0.00705 q(J0) - 0.00805 q(J1) limited to +-0.001 m)
///   keep q(J0) - 1.1418 q(J1) within +-0.1418 rad. Here that window is a constraint
///   (`speculative_joint_coupling`: two unilateral rows on the combination, a violation pushed out
///   in the velocity solve); IsaacGym makes the limit a spring (limit_stiffness 30, damping 0.1,
///   set by the task). Inside the window the distal joint is free, as in both references.
/// - Joint forces (obs[48:72]): IsaacGym's dof_force_tensor; here a driven joint's drive row
///   impulse of the last physics step / step, and for a coupled joint its damper's torque plus the
///   tendon's (the coupling rows' impulse / step).
/// - Force-torque sensors (obs[161:191]): IsaacGym's force sensors at the five fingertip body
///   origins; here the contact force on each fingertip link over the last physics step and its
///   torque about the body origin, in the fingertip body's frame (the joint and tendon forces the
///   PhysX sensor may also count are not included).
/// - Fingertip states (obs[96:161]): the body origins (not the tip sites), as the reference reads
///   rigid body states; linear velocity of the body origin.
/// - Collision: the MJCF's collision geoms as Bullet primitives (capsules and boxes, exact; the
///   1 mm boxes of thbase and thhub are left out), the forearm's convex mesh as a cylinder of its
///   bounding radius (robots.md 8.2: the hull fills 85% of it). Hand geoms touch the object only:
///   MuJoCo's contype/conaffinity keep hand geoms from touching each other, and the explicit
///   finger-finger pairs of shared.xml are not modelled (how IsaacGym maps them is not in the
///   repository). Friction 1.0 per shape (Bullet multiplies: 1.0 per contact), restitution 0,
///   margins 1 mm. Solver: 20 Gauss-Seidel iterations per 1/120 s physics step, two friction
///   directions, articulated warm starting, no split impulse (as tasks/allegro_hand).
/// - The goal object and the pen's coloured end caps (the block's six face plates) are drawn
///   only: static objects in no collision mask, moved with the object and to the goal.
/// - Hand reset: joints at 0.2 U(lower, upper) per DOF as the reference, then each coupled J0
///   clamped into its tendon window (IsaacGym lets the tendon spring pull it in).
/// - max_consecutive_successes > 0: IsaacGym also restarts the episode's time limit at each
///   success; vec_env owns the time limit. With the default 0 (as the reference) nothing differs.
/// - Reset order: as tasks/allegro_hand (a reached goal is replaced at the start of the next step).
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

/// Every constant of the task, with the reference value (shadow_hand.py, ShadowHandGPT.yaml) as default.
struct shadow_hand_config {
    int max_episode_length = 600;     ///< control steps (episodeLength)
    double control_dt = 0.01667;      ///< sim dt 0.01667 x controlFrequencyInv 1
    int substeps = 2;                 ///< physics steps per control step (sim substeps 2)
    double act_moving_average = 1.0;  ///< targets = f scale(a) + (1 - f) previous targets
    double vel_obs_scale = 0.2;
    double force_torque_obs_scale = 10.0;
    double obs_clip = 5.0;            ///< clipObservations
    // reward (compute_hand_reward, ShadowHandGPT.yaml)
    double dist_reward_scale = -10.0;
    double rot_reward_scale = 1.0;
    double rot_eps = 0.1;
    double action_penalty_scale = -0.0002;
    double success_tolerance = 0.1;   ///< rad; doubled for the pen (the reference's ignore_z_rot)
    double reach_goal_bonus = 250.0;
    double fall_distance = 0.24;      ///< m from the goal position: the object fell
    double fall_penalty = 0.0;
    int max_consecutive_successes = 0; ///< 0: no success-count reset
    double av_factor = 0.1;            ///< consecutive_successes' running-average factor
    // reset
    double reset_position_noise = 0.01;  ///< object start + this x U(-1, 1) per axis
    double reset_dof_pos_noise = 0.2;    ///< resetDofPosRandomInterval
    double reset_dof_vel_noise = 0.0;    ///< resetDofVelRandomInterval
    // object
    std::string object_type = "pen";     ///< "pen" (Eureka's ShadowHandGPT.yaml) or "block" (IsaacGymEnvs' default)
    double pen_radius = 0.008, pen_half_length = 0.1, pen_density = 1000.0; ///< pen.xml: capsule size 0.008 0.1
    double block_size = 0.05, block_density = 567.0;                        ///< cube_multicolor.urdf
    // tendons: 0.00705 q(J0) - 0.00805 q(J1) in [-0.001, 0.001]
    /// Joint-limit and drive rows set up with one articulated-body pass instead of Bullet's two
    /// (sim/bullet_world.hpp's fill_one_sided_limit_row; the same numbers). false: Bullet's
    /// fillMultiBodyConstraint for both.
    bool lean_rows = true;
    double tendon_ratio = 0.00805 / 0.00705;
    double tendon_slack = 0.001 / 0.00705; ///< rad of q(J0) either side of tendon_ratio q(J1)
    double max_joint_velocity = 100.0;     ///< rad/s, PhysX's default (the MJCF sets none)
    double friction = 1.0;
    double restitution = 0.0;
    bullet_settings physics{.gravity_z = -9.81, .solver_iterations = 20, .pool_size = 64};

    [[nodiscard]] bool pen() const { return object_type == "pen"; }
    /// The tolerance the reward applies (ignore_z_rot doubles it for the pen).
    [[nodiscard]] double tolerance() const { return pen() ? 2.0 * success_tolerance : success_tolerance; }

    static shadow_hand_config from_json(const json& j) {
        shadow_hand_config c;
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
        c.success_tolerance = r.number("success_tolerance", c.success_tolerance, 0.0, 1.6);
        c.reach_goal_bonus = r.number("reach_goal_bonus", c.reach_goal_bonus, -1e6, 1e6);
        c.fall_distance = r.number("fall_distance", c.fall_distance, 0.01, 10.0);
        c.fall_penalty = r.number("fall_penalty", c.fall_penalty, -1e6, 1e6);
        c.max_consecutive_successes = r.number("max_consecutive_successes", c.max_consecutive_successes, 0, 1000000);
        c.av_factor = r.number("av_factor", c.av_factor, 0.0, 1.0);
        c.reset_position_noise = r.number("reset_position_noise", c.reset_position_noise, 0.0, 0.1);
        c.reset_dof_pos_noise = r.number("reset_dof_pos_noise", c.reset_dof_pos_noise, 0.0, 1.0);
        c.reset_dof_vel_noise = r.number("reset_dof_vel_noise", c.reset_dof_vel_noise, 0.0, 10.0);
        c.object_type = r.string("object_type", c.object_type, {"pen", "block"});
        c.pen_radius = r.number("pen_radius", c.pen_radius, 0.001, 0.05);
        c.pen_half_length = r.number("pen_half_length", c.pen_half_length, 0.0, 0.3);
        c.pen_density = r.number("pen_density", c.pen_density, 1.0, 1e5);
        c.block_size = r.number("block_size", c.block_size, 0.01, 0.2);
        c.block_density = r.number("block_density", c.block_density, 1.0, 1e5);
        c.lean_rows = r.boolean("lean_rows", c.lean_rows);
        c.tendon_ratio = r.number("tendon_ratio", c.tendon_ratio, 0.0, 10.0);
        c.tendon_slack = r.number("tendon_slack", c.tendon_slack, 0.0, 3.2);
        c.max_joint_velocity = r.number("max_joint_velocity", c.max_joint_velocity, 0.1, 1e4);
        c.friction = r.number("friction", c.friction, 0.0, 10.0);
        c.restitution = r.number("restitution", c.restitution, 0.0, 1.0);
        c.physics.gravity_z = r.number("gravity_z", c.physics.gravity_z, -100.0, 100.0);
        c.physics.solver_iterations = r.number("solver_iterations", c.physics.solver_iterations, 1, 1000);
        c.physics.sparse_solve = r.boolean("sparse_solve", c.physics.sparse_solve);
        r.finish();
        return c;
    }
};

/// The OpenAI hand's numbers (robots.md 8.2, 8.3), in the MJCF's DOF order (= Bullet link order).
namespace shadow_model {

inline constexpr int num_dofs = 24;
inline constexpr int num_actuators = 20;
inline constexpr int num_fingertips = 5;

/// One collision geom in its body's frame: a capsule along the body's z (r, half length) or y,
/// or a box (half extents).
struct geom {
    enum kind_t { none, capsule_z, capsule_y, box } kind = none;
    std::array<double, 3> size{}, pos{};
};
/// One MJCF body with the hinge into it.
struct body {
    const char* joint;
    int parent;                  ///< body (= DOF) index, -1 for the forearm (the fixed base)
    std::array<double, 3> pos;   ///< body origin (= joint anchor) in the parent body's frame
    double tilt_y;               ///< the body's rotation in its parent, about y (thbase only)
    std::array<double, 3> axis;  ///< hinge axis, body frame
    double lower, upper;         ///< rad
    double damping, armature;
    double kp, effort;           ///< position actuator; kp 0: none (tendon-coupled)
    double mass;
    std::array<double, 3> com;   ///< centre of mass, body frame
    double inertia;              ///< isotropic, about the COM
    std::array<geom, 2> geoms;
};

inline constexpr geom no_geom{};
inline constexpr geom proximal{geom::capsule_z, {0.01, 0.0225, 0}, {0, 0, 0.0225}};
inline constexpr geom middle{geom::capsule_z, {0.00805, 0.0125, 0}, {0, 0, 0.0125}};
inline constexpr geom distal{geom::capsule_z, {0.00705, 0.012, 0}, {0, 0, 0.012}};
inline constexpr std::array<double, 3> x_axis{1, 0, 0}, y_axis{0, 1, 0}, origin{0, 0, 0};
inline constexpr double knuckle_range = 0.349, flex_range = 1.571;

#define ELEMENTAL_SHADOW_FINGER(NAME, PARENT, FIRST, KNUCKLE_POS, MIDDLE_COM)                                                          \
    body{NAME "J3", PARENT, KNUCKLE_POS, 0, y_axis, -knuckle_range, knuckle_range, 0.1, 0.001, 1, 0.9, 0.008, origin, 1e-5, {no_geom, no_geom}}, \
        body{NAME "J2", FIRST, origin, 0, x_axis, 0, flex_range, 0.1, 0.001, 1, 0.9, 0.014, {0, 0, 0.023}, 1e-5, {proximal, no_geom}},      \
        body{NAME "J1", FIRST + 1, {0, 0, 0.045}, 0, x_axis, 0, flex_range, 0.1, 0.001, 1, 0.7245, 0.012, MIDDLE_COM, 1e-5, {middle, no_geom}}, \
        body{NAME "J0", FIRST + 2, {0, 0, 0.025}, 0, x_axis, 0, flex_range, 0.1, 0.001, 0, 0, 0.010, {0, 0, 0.015}, 1e-5, {distal, no_geom}}

inline constexpr std::array<body, num_dofs> bodies{{
    {"WRJ1", -1, {0, 0, 0.256}, 0, y_axis, -0.489, 0.14, 0.5, 0.005, 5, 4.785, 0.3, {0.003, 0, 0.016}, 0.001,
     {geom{geom::capsule_y, {0.015, 0.01, 0}, {0, 0, 0}}, no_geom}},
    {"WRJ0", 0, {0, 0, 0.034}, 0, x_axis, -0.698, 0.489, 0.5, 0.005, 5, 2.175, 0.3, {0.006, 0, 0.036}, 0.001,
     {geom{geom::box, {0.032, 0.0111, 0.049}, {0.011, 0, 0.038}}, geom{geom::box, {0.011, 0.0111, 0.025}, {-0.032, 0, 0.014}}}},
    ELEMENTAL_SHADOW_FINGER("FF", 1, 2, (std::array<double, 3>{0.033, 0, 0.095}), (std::array<double, 3>{0, 0, 0.011})),
    ELEMENTAL_SHADOW_FINGER("MF", 1, 6, (std::array<double, 3>{0.011, 0, 0.099}), (std::array<double, 3>{0, 0, 0.012})),
    ELEMENTAL_SHADOW_FINGER("RF", 1, 10, (std::array<double, 3>{-0.011, 0, 0.095}), (std::array<double, 3>{0, 0, 0.012})),
    {"LFJ4", 1, {-0.017, 0, 0.044}, 0, {0.571, 0, 0.821}, 0, 0.785, 0.1, 0.001, 1, 0.9, 0.075, {-0.014, 0.001, 0.014}, 1e-5,
     {geom{geom::box, {0.0095, 0.0111, 0.025}, {-0.0165, 0, 0.01}}, no_geom}},
    ELEMENTAL_SHADOW_FINGER("LF", 14, 15, (std::array<double, 3>{-0.017, 0, 0.044}), (std::array<double, 3>{0, 0, 0.012})),
    {"THJ4", 1, {0.034, -0.009, 0.029}, 0.785, {0, 0, -1}, -1.047, 1.047, 0.1, 0.001, 1, 2.3722, 0.010, origin, 1e-5, {no_geom, no_geom}},
    {"THJ3", 19, origin, 0, x_axis, 0, 1.222, 0.1, 0.001, 1, 1.45, 0.016, {0, 0, 0.017}, 1e-5,
     {geom{geom::capsule_z, {0.013, 0.019, 0}, {0, 0, 0.019}}, no_geom}},
    {"THJ2", 20, {0, 0, 0.038}, 0, x_axis, -0.209, 0.209, 0.1, 0.001, 1, 0.99, 0.002, origin, 1e-5, {no_geom, no_geom}},
    {"THJ1", 21, origin, 0, y_axis, -0.524, 0.524, 0.1, 0.001, 1, 0.99, 0.016, {0, 0, 0.016}, 1e-5,
     {geom{geom::capsule_z, {0.011, 0.016, 0}, {0, 0, 0.016}}, no_geom}},
    {"THJ0", 22, {0, 0, 0.032}, 0, y_axis, -1.571, 0, 0.1, 0.001, 1, 0.81, 0.016, {0, 0, 0.016}, 1e-5,
     {geom{geom::capsule_z, {0.00918, 0.013, 0}, {0, 0, 0.013}}, no_geom}},
}};
#undef ELEMENTAL_SHADOW_FINGER

/// The driven DOFs in action order (the MJCF's actuator order).
inline constexpr std::array<int, num_actuators> actuated{0, 1, 2, 3, 4, 6, 7, 8, 10, 11, 12, 14, 15, 16, 17, 19, 20, 21, 22, 23};
/// The tendon-coupled distal joints (J0) and the middle joints (J1) they follow: ff, mf, rf, lf.
inline constexpr std::array<std::array<int, 2>, 4> couplings{{{5, 4}, {9, 8}, {13, 12}, {18, 17}}};
/// The fingertip bodies the observation reads: ffdistal, mfdistal, rfdistal, lfdistal, thdistal.
inline constexpr std::array<int, num_fingertips> fingertips{5, 9, 13, 18, 23};
/// The forearm's collision cylinder (robots.md 8.2), forearm frame: radius, half length, centre on z.
inline constexpr double forearm_radius = 0.0676, forearm_half_length = 0.114, forearm_center_z = 0.154, forearm_center_y = 0.01;
/// The forearm's origin in the mount's frame.
inline constexpr std::array<double, 3> forearm_in_mount{0, 0.01, 0};

} // namespace shadow_model

/// One ShadowHand world (the `World` of `vec_env`).
class shadow_hand {
public:
    using config = shadow_hand_config;
    static constexpr int obs_dim = 211;
    static constexpr int act_dim = 20;
    static constexpr int num_dofs = shadow_model::num_dofs;
    static constexpr double pi = 3.14159265358979323846;

    /// Where the object starts before noise: the pen at (0, -0.39, 0.52), the block at (0, -0.39, 0.60).
    [[nodiscard]] static btVector3 object_start(const config& c) { return btVector3(0.0, -0.39, c.pen() ? 0.52 : 0.60); }
    /// The goal position the reward reads: the object's start - 0.04 z.
    [[nodiscard]] static btVector3 goal_position(const config& c) { return object_start(c) - btVector3(0, 0, 0.04); }
    /// Where the goal object is drawn: goal_position + (-0.2, -0.06, 0.12).
    [[nodiscard]] static btVector3 goal_display(const config& c) { return goal_position(c) + btVector3(-0.2, -0.06, 0.12); }

    static task_spec make_spec(const config& c) {
        task_spec s;
        s.name = "shadow_hand";
        s.description = "to make the hand spin the object to a target orientation";
        s.obs_dim = obs_dim;
        s.act_dim = act_dim;
        s.max_episode_length = c.max_episode_length;
        s.control_dt = c.control_dt;
        s.substeps = c.substeps;
        const std::string dofs =
            "DOF order: 0 WRJ1 (wrist side to side), 1 WRJ0 (wrist up and down), 2-5 first finger J3 (spread), J2 (knuckle "
            "flex), J1 (middle flex), J0 (tip flex, coupled to J1 by a tendon), 6-9 middle finger, 10-13 ring finger (the "
            "same four), 14-18 little finger J4 (palm cup), J3, J2, J1, J0 (coupled), 19-23 thumb J4 (rotation towards the "
            "fingers), J3, J2, J1, J0";
        const std::string clip = "; clipped to +-" + spec_number(c.obs_clip);
        const std::string object = c.pen() ? "pen" : "block";
        const std::string start = c.pen() ? "(0, -0.39, 0.52)" : "(0, -0.39, 0.60)";
        const btVector3 g = goal_position(c);
        const std::string goal = "(" + spec_number(g.x()) + ", " + spec_number(g.y()) + ", " + spec_number(g.z()) + ")";
        s.layout = {
            {"dof_positions", 0, 24, "joint angles scaled to [-1, 1] between their limits; " + dofs},
            {"dof_velocities", 24, 48, "joint velocities (rad/s) x " + spec_number(c.vel_obs_scale) + ", same order" + clip},
            {"dof_forces", 48, 72, "joint torques (N m) x " + spec_number(c.force_torque_obs_scale) + ", same order" + clip},
            {"object_position", 72, 75,
             object + " centre (m, world x y z; the palm faces up at z 0.49, the fingers point along -y; the " + object +
                 " starts at " + start + " on the hand)"},
            {"object_orientation", 75, 79,
             object + " orientation quaternion (x, y, z, w), world frame" + std::string(c.pen() ? "; the pen's axis is its local z" : "")},
            {"object_linear_velocity", 79, 82, object + " velocity (m/s, world)" + clip},
            {"object_angular_velocity", 82, 85, object + " angular velocity (rad/s, world) x " + spec_number(c.vel_obs_scale) + clip},
            {"goal_position", 85, 88,
             "goal position (m, fixed at " + goal + "); the episode fails when the " + object + " is " +
                 spec_number(c.fall_distance) + " m or more from it"},
            {"goal_orientation", 88, 92, "target orientation quaternion (x, y, z, w), resampled each time it is reached"},
            {"object_to_goal_rotation", 92, 96,
             "quat(object) * conj(quat(goal)), (x, y, z, w): the rotation left to do; the angle 2 asin(|xyz|) <= " +
                 spec_number(c.tolerance()) + " rad is a success"},
            {"fingertip_states", 96, 161,
             "5 fingertips (first, middle, ring, little, thumb distal bodies), 13 each: position (m, world), orientation "
             "quaternion (x, y, z, w), linear velocity (m/s), angular velocity (rad/s)" + clip},
            {"fingertip_force_torques", 161, 191,
             "5 fingertips, 6 each: contact force (N) and torque (N m) on the fingertip in its own frame, x " +
                 spec_number(c.force_torque_obs_scale) + clip},
            {"actions", 191, 211,
             "the actions just applied: targets of the 20 driven joints scaled to [-1, 1] between their limits, DOFs 0 1 2 3 "
             "4 6 7 8 10 11 12 14 15 16 17 19 20 21 22 23 in that order"},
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

    shadow_hand(const config& c, const task_spec&) : cfg_(c), world_(c.physics) { build(); }

    void reset(rng& g) {
        episode_.start_trace();
        std::array<double, num_dofs> q{}, qd{};
        for (int j = 0; j < num_dofs; ++j) {
            // reset_idx: default (0) + noise x (delta_min + (delta_max - delta_min) U(0, 1))
            const double lo = lower(j), hi = upper(j);
            q[static_cast<std::size_t>(j)] = std::clamp(cfg_.reset_dof_pos_noise * (lo + (hi - lo) * uniform(g, 0.0f, 1.0f)), lo, hi);
            qd[static_cast<std::size_t>(j)] = cfg_.reset_dof_vel_noise * uniform(g, -1.0f, 1.0f);
        }
        for (const auto& [tip, mid] : shadow_model::couplings) {
            const double c = cfg_.tendon_ratio * q[static_cast<std::size_t>(mid)];
            q[static_cast<std::size_t>(tip)] =
                std::clamp(q[static_cast<std::size_t>(tip)], std::max(lower(tip), c - cfg_.tendon_slack), std::min(upper(tip), c + cfg_.tendon_slack));
        }
        const auto n = static_cast<float>(cfg_.reset_position_noise);
        const btVector3 pos = object_start(cfg_) + btVector3(uniform(g, -n, n), uniform(g, -n, n), uniform(g, -n, n));
        const float r0 = uniform(g, -1.0f, 1.0f), r1 = uniform(g, -1.0f, 1.0f);
        const btQuaternion rot = cfg_.pen() ? randomize_rotation_pen(r0) : randomize_rotation(r0, r1);
        goal_rng_.seed(g());
        set_state(q, qd, pos, rot, random_goal());
    }

    /// Puts the joints at q (velocities qd, drive targets q), the object at `object_pos` with
    /// orientation `object_rot` (x, y, z, w) at rest, and the goal at `goal_rot`; a new episode's counters.
    void set_state(const std::array<double, num_dofs>& q, const std::array<double, num_dofs>& qd, const btVector3& object_pos,
                   const btQuaternion& object_rot, const btQuaternion& goal_rot) {
        for (int j = 0; j < num_dofs; ++j) {
            const auto sj = static_cast<std::size_t>(j);
            hand_->setJointPos(j, q[sj]);
            hand_->setJointVel(j, qd[sj]);
            drives_[sj]->set_target(q[sj]);
            drives_[sj]->internalSetAppliedImpulse(0, 0);
            limits_[sj]->internalSetAppliedImpulse(0, 0);
            limits_[sj]->internalSetAppliedImpulse(1, 0);
            targets_[sj] = q[sj];
        }
        for (auto* t : tendons_) {
            t->internalSetAppliedImpulse(0, 0);
            t->internalSetAppliedImpulse(1, 0);
        }
        set_object(object_pos, object_rot);
        set_goal(goal_rot);
        hand_->clearForcesAndTorques();
        sync_transforms();
        place_marks(0, btTransform(object_rot, object_pos));
        world_.clear_contacts(); // a new episode inherits no contact point or warm start
        actions_.fill(0.0f);
        dof_force_.fill(0.0);
        for (auto& w : tip_wrench_) w.fill(0.0);
        episode_.clear_counters();
    }
    void set_object(const btVector3& pos, const btQuaternion& rot) { in_hand::place_at_rest(*object_, pos, rot); }
    /// The goal orientation (x, y, z, w); moves the drawn goal object.
    void set_goal(const btQuaternion& rot) {
        goal_rot_ = rot;
        const btTransform at(rot, goal_display(cfg_));
        goal_marker_->setWorldTransform(at);
        place_marks(1, at);
    }

    void step(const float* action) {
        // pre_physics_step: a goal reached in the last step is replaced before the action acts.
        if (episode_.reset_goal) {
            set_goal(random_goal());
            episode_.reset_goal = false;
        }
        for (int k = 0; k < act_dim; ++k) {
            const auto sk = static_cast<std::size_t>(k);
            const int j = shadow_model::actuated[sk];
            const auto sj = static_cast<std::size_t>(j);
            actions_[sk] = std::clamp(action[k], -1.0f, 1.0f);
            // scale(a, lower, upper), the moving average, then the limits
            const double scaled = lower(j) + 0.5 * (static_cast<double>(actions_[sk]) + 1.0) * (upper(j) - lower(j));
            const double target =
                std::clamp(cfg_.act_moving_average * scaled + (1.0 - cfg_.act_moving_average) * targets_[sj], lower(j), upper(j));
            targets_[sj] = target;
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
        for (std::size_t t = 0; t < tendons_.size(); ++t) {
            // rows 0 (lower bound) and 1 (upper): +-1 on J0, -+ratio on J1
            const double tension = (tendons_[t]->getAppliedImpulse(0) - tendons_[t]->getAppliedImpulse(1)) / h;
            dof_force_[static_cast<std::size_t>(shadow_model::couplings[t][0])] += tension;
            dof_force_[static_cast<std::size_t>(shadow_model::couplings[t][1])] -= cfg_.tendon_ratio * tension;
        }
        hand_->compTreeLinkVelocities(link_omega_.data(), link_vel_.data());
        read_fingertip_contacts(h);
        place_marks(0, btTransform(object_orientation(), object_->getBasePos()));
        episode_.check_blow_up(*object_, *hand_, num_dofs, lower, upper);
        // compute_hand_reward's goal test on this step's observation (evaluate reads the same).
        std::array<float, obs_dim> obs{};
        observe(obs.data());
        episode_.record(reward_terms(obs.data(), actions_.data(), cfg_));
    }

    // <elemental:observation>
    // IsaacGym's ShadowHand compute_full_state. World frame: z up; the hand is fixed palm-up at
    // z 0.49 with its fingers pointing along -y; the object lies on the hand. Quaternions are
    // (x, y, z, w). DOF order: 0 WRJ1, 1 WRJ0, 2-5 FFJ3-FFJ0, 6-9 MFJ3-MFJ0, 10-13 RFJ3-RFJ0,
    // 14-18 LFJ4-LFJ0, 19-23 THJ4-THJ0 (J0 of the four fingers is coupled to J1 by a tendon).
    // Fingertips: ffdistal, mfdistal, rfdistal, lfdistal, thdistal.
    void observe(float* obs_buf) const {
        const btVector3 object_pos = object_->getBasePos();
        const btQuaternion object_rot = object_orientation();
        const btVector3 object_linvel = object_->getBaseVel();
        const btVector3 object_angvel = object_->getBaseOmega();
        const btVector3 goal_pos = goal_position(cfg_);
        const btQuaternion goal_rot = goal_rot_;
        const btQuaternion quat_diff = object_rot * goal_rot.inverse(); // quat_mul(object_rot, quat_conjugate(goal_rot))

        float obs[211];
        for (int dof = 0; dof < 24; ++dof) {
            const double dof_pos = hand_->getJointPos(dof), dof_vel = hand_->getJointVel(dof);
            // unscale(x, lower, upper) = (2x - upper - lower) / (upper - lower)
            obs[dof] = static_cast<float>((2.0 * dof_pos - upper(dof) - lower(dof)) / (upper(dof) - lower(dof)));
            obs[24 + dof] = static_cast<float>(cfg_.vel_obs_scale * dof_vel);
            obs[48 + dof] = static_cast<float>(cfg_.force_torque_obs_scale * dof_force_[dof]);
        }
        for (int k = 0; k < 3; ++k) obs[72 + k] = static_cast<float>(object_pos[k]);
        for (int k = 0; k < 4; ++k) obs[75 + k] = static_cast<float>(object_rot[k]);
        for (int k = 0; k < 3; ++k) obs[79 + k] = static_cast<float>(object_linvel[k]);
        for (int k = 0; k < 3; ++k) obs[82 + k] = static_cast<float>(cfg_.vel_obs_scale * object_angvel[k]);
        for (int k = 0; k < 3; ++k) obs[85 + k] = static_cast<float>(goal_pos[k]);
        for (int k = 0; k < 4; ++k) obs[88 + k] = static_cast<float>(goal_rot[k]);
        for (int k = 0; k < 4; ++k) obs[92 + k] = static_cast<float>(quat_diff[k]);
        for (int tip = 0; tip < 5; ++tip) {
            const fingertip_state s = fingertip(tip);
            float* o = obs + 96 + 13 * tip;
            for (int k = 0; k < 3; ++k) o[k] = static_cast<float>(s.position[k]);
            for (int k = 0; k < 4; ++k) o[3 + k] = static_cast<float>(s.orientation[k]);
            for (int k = 0; k < 3; ++k) o[7 + k] = static_cast<float>(s.linear_velocity[k]);
            for (int k = 0; k < 3; ++k) o[10 + k] = static_cast<float>(s.angular_velocity[k]);
            for (int k = 0; k < 6; ++k) obs[161 + 6 * tip + k] = static_cast<float>(cfg_.force_torque_obs_scale * tip_wrench_[tip][k]);
        }
        for (int a = 0; a < 20; ++a) obs[191 + a] = actions_[a];

        for (int i = 0; i < 211; ++i)
            obs_buf[i] = std::clamp(obs[i], static_cast<float>(-cfg_.obs_clip), static_cast<float>(cfg_.obs_clip));
    }
    // </elemental:observation>

    /// compute_hand_reward's terms on one observation and action (tasks/in_hand_reorientation.hpp).
    using terms = in_hand::reward_terms;
    [[nodiscard]] static terms reward_terms(const float* obs, const float* action, const config& c) {
        return in_hand::compute_hand_reward(c, c.tolerance(), obs + 72, obs + 85, obs + 92, action, act_dim);
    }

    /// Ground-truth reward of reaching `obs` with `action`; the success signal is the number of
    /// goals reached in this episode so far (IsaacGym's `successes`). True when the object fell or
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
        // In front of the fingertips on the little finger's side, looking back at the palm (the forearm
        // behind the hand), the goal object beyond the thumb.
        return {.azimuth_deg = 40, .elevation_deg = 45, .fov_y_deg = 30, .margin = 0.04,
                .target = Eigen::Vector3d(-0.09, -0.40, 0.55), .distance = 0.68, .ground_z = 0.0};
    }

    // State the reward, the tests and scripted controllers read.
    /// The object's orientation (x, y, z, w).
    [[nodiscard]] btQuaternion object_orientation() const { return object_->getWorldToBaseRot().inverse(); }
    [[nodiscard]] const btVector3& object_position() const { return object_->getBasePos(); }
    [[nodiscard]] btVector3 object_velocity() const { return object_->getBaseVel(); }
    [[nodiscard]] btVector3 object_angular_velocity() const { return object_->getBaseOmega(); }
    [[nodiscard]] const btQuaternion& goal_orientation() const noexcept { return goal_rot_; }
    [[nodiscard]] int successes() const noexcept { return episode_.successes; }
    [[nodiscard]] bool goal_reset_pending() const noexcept { return episode_.reset_goal; }
    [[nodiscard]] double drive_target(int j) const { return drives_[static_cast<std::size_t>(j)]->target(); }
    [[nodiscard]] double joint_position(int j) const { return hand_->getJointPos(j); }
    [[nodiscard]] double joint_velocity(int j) const { return hand_->getJointVel(j); }
    [[nodiscard]] static double lower(int j) { return shadow_model::bodies[static_cast<std::size_t>(j)].lower; }
    [[nodiscard]] static double upper(int j) { return shadow_model::bodies[static_cast<std::size_t>(j)].upper; }
    /// World position of a point given in MJCF body j's frame (j = -1: the forearm).
    [[nodiscard]] btVector3 body_point(int j, const btVector3& p) const {
        if (j < 0) return hand_->getBasePos() + quatRotate(hand_->getWorldToBaseRot().inverse(), p);
        const auto sj = static_cast<std::size_t>(j);
        return hand_->localPosToWorld(j, principal_[sj].transpose() * (p - com_[sj]));
    }
    /// World direction of an axis given in MJCF body j's frame.
    [[nodiscard]] btVector3 body_direction(int j, const btVector3& d) const {
        if (j < 0) return quatRotate(hand_->getWorldToBaseRot().inverse(), d);
        return hand_->localDirToWorld(j, principal_[static_cast<std::size_t>(j)].transpose() * d);
    }
    /// Body j's frame in the world (its origin and the MJCF body axes).
    [[nodiscard]] btTransform body_frame(int j) const {
        const btVector3 o = body_point(j, btVector3(0, 0, 0));
        const btVector3 x = body_direction(j, btVector3(1, 0, 0)), y = body_direction(j, btVector3(0, 1, 0)),
                        z = body_direction(j, btVector3(0, 0, 1));
        const btMatrix3x3 r(x.x(), y.x(), z.x(), x.y(), y.y(), z.y(), x.z(), y.z(), z.z());
        return btTransform(r, o);
    }
    struct fingertip_state {
        btVector3 position, linear_velocity, angular_velocity;
        btQuaternion orientation;
    };
    /// Fingertip i (0 ff, 1 mf, 2 rf, 3 lf, 4 th): its distal body's origin, orientation and velocities, world frame.
    [[nodiscard]] fingertip_state fingertip(int i) const {
        const int j = shadow_model::fingertips[static_cast<std::size_t>(i)];
        const auto sj = static_cast<std::size_t>(j);
        const btTransform f = body_frame(j);
        fingertip_state s;
        s.position = f.getOrigin();
        s.orientation = f.getRotation();
        // link velocities (COM, link frame) -> world; the origin's velocity v_com + w x (origin - com)
        const btVector3 w = hand_->localDirToWorld(j, link_omega_[sj + 1]);
        const btVector3 v = hand_->localDirToWorld(j, link_vel_[sj + 1]);
        s.angular_velocity = w;
        s.linear_velocity = v + w.cross(s.position - hand_->localPosToWorld(j, btVector3(0, 0, 0)));
        return s;
    }
    /// Fingertip i's contact force (N) and torque about its origin (N m) in its body frame, last physics step.
    [[nodiscard]] const std::array<double, 6>& fingertip_wrench(int i) const { return tip_wrench_[static_cast<std::size_t>(i)]; }
    /// The tendon coupling of finger f (0 ff, 1 mf, 2 rf, 3 lf): q(J0) - ratio q(J1) and its window.
    [[nodiscard]] const speculative_joint_coupling& tendon(int f) const { return *tendons_[static_cast<std::size_t>(f)]; }
    /// Total mass of the 24 moving links (kg).
    [[nodiscard]] double hand_mass() const {
        double m = 0;
        for (int l = 0; l < num_dofs; ++l) m += hand_->getLinkMass(l);
        return m;
    }
    [[nodiscard]] double object_mass() const { return object_->getBaseMass(); }
    [[nodiscard]] const config& settings() const noexcept { return cfg_; }
    [[nodiscard]] const bullet_world& physics() const noexcept { return world_; }
    [[nodiscard]] const btMultiBody& hand() const noexcept { return *hand_; }

    /// Updates link transforms after the state was set directly (renderer, contacts and fingertips read them).
    void sync_transforms() {
        btAlignedObjectArray<btQuaternion> q;
        btAlignedObjectArray<btVector3> m;
        hand_->forwardKinematics(q, m);
        hand_->updateCollisionObjectWorldTransforms(q, m);
        object_->forwardKinematics(q, m);
        object_->updateCollisionObjectWorldTransforms(q, m);
        hand_->compTreeLinkVelocities(link_omega_.data(), link_vel_.data());
    }

    /// randomize_rotation(r0, r1) = quat_from_angle_axis(r0 pi, x) * quat_from_angle_axis(r1 pi, y).
    static btQuaternion randomize_rotation(double r0, double r1) { return in_hand::randomize_rotation(r0, r1); }
    /// randomize_rotation_pen(r0, r0, 0.3) = quat_from_angle_axis(pi / 2 + 0.3 r0, x) * quat_from_angle_axis(r0 pi, z).
    static btQuaternion randomize_rotation_pen(double r0) {
        return btQuaternion(btVector3(1, 0, 0), 0.5 * pi + 0.3 * r0) * btQuaternion(btVector3(0, 0, 1), r0 * pi);
    }

private:
    static constexpr int hand_group = 1, object_group = 2, mark_group = 4, ground_group = 8;

    /// Drawn marks on the object (c = 0) or the goal (c = 1): the pen's two end caps (red at +z,
    /// blue at -z), the block's six face plates; no body, in nobody's collision mask.
    void place_marks(int c, const btTransform& at) {
        const auto& marks = marks_[static_cast<std::size_t>(c)];
        for (std::size_t i = 0; i < marks.size(); ++i) marks[i]->setWorldTransform(at * mark_offsets_[i]);
    }

    btQuaternion random_goal() {
        const float r0 = uniform(goal_rng_, -1.0f, 1.0f), r1 = uniform(goal_rng_, -1.0f, 1.0f);
        return randomize_rotation(r0, r1);
    }

    /// Contact impulses on the five fingertip links over the last physics step: force and torque
    /// about each body origin, in the body's frame.
    void read_fingertip_contacts(double h) {
        std::array<btVector3, 5> force, torque;
        force.fill(btVector3(0, 0, 0));
        torque.fill(btVector3(0, 0, 0));
        std::array<btVector3, 5> origin;
        for (int i = 0; i < 5; ++i) origin[static_cast<std::size_t>(i)] = body_point(shadow_model::fingertips[static_cast<std::size_t>(i)], btVector3(0, 0, 0));
        auto* disp = world_.dynamics().getDispatcher();
        for (int m = 0; m < disp->getNumManifolds(); ++m) {
            const btPersistentManifold* man = disp->getManifoldByIndexInternal(m);
            for (int side = 0; side < 2; ++side) {
                const btCollisionObject* o = side == 0 ? man->getBody0() : man->getBody1();
                int tip = -1;
                for (int i = 0; i < 5; ++i)
                    if (o == tip_colliders_[static_cast<std::size_t>(i)]) tip = i;
                if (tip < 0) continue;
                for (int p = 0; p < man->getNumContacts(); ++p) {
                    const btManifoldPoint& cp = man->getContactPoint(p);
                    // The solver applies +impulse along the normal (from B to A) to body A.
                    const btVector3 J = cp.m_normalWorldOnB * cp.m_appliedImpulse + cp.m_lateralFrictionDir1 * cp.m_appliedImpulseLateral1 +
                                        cp.m_lateralFrictionDir2 * cp.m_appliedImpulseLateral2;
                    const btVector3 on_tip = side == 0 ? J : -J;
                    const btVector3 at = side == 0 ? cp.getPositionWorldOnA() : cp.getPositionWorldOnB();
                    force[static_cast<std::size_t>(tip)] += on_tip;
                    torque[static_cast<std::size_t>(tip)] += (at - origin[static_cast<std::size_t>(tip)]).cross(on_tip);
                }
            }
        }
        for (int i = 0; i < 5; ++i) {
            const auto si = static_cast<std::size_t>(i);
            const int j = shadow_model::fingertips[si];
            const btVector3 ax[3] = {body_direction(j, btVector3(1, 0, 0)), body_direction(j, btVector3(0, 1, 0)),
                                     body_direction(j, btVector3(0, 0, 1))};
            for (int k = 0; k < 3; ++k) {
                tip_wrench_[si][static_cast<std::size_t>(k)] = ax[k].dot(force[si]) / h;
                tip_wrench_[si][static_cast<std::size_t>(3 + k)] = ax[k].dot(torque[si]) / h;
            }
        }
    }

    static btMatrix3x3 to_bt(const Eigen::Matrix3d& m) {
        return btMatrix3x3(m(0, 0), m(0, 1), m(0, 2), m(1, 0), m(1, 1), m(1, 2), m(2, 0), m(2, 1), m(2, 2));
    }
    static btVector3 to_bt(const Eigen::Vector3d& v) { return btVector3(v.x(), v.y(), v.z()); }
    static Eigen::Vector3d to_eigen(const std::array<double, 3>& v) { return Eigen::Vector3d(v[0], v[1], v[2]); }

    void material(btCollisionObject* c, const btVector3& color) const {
        c->setFriction(cfg_.friction);
        c->setRestitution(cfg_.restitution);
        c->setCustomDebugColor(color);
    }
    /// Body j's collision geoms as one compound in its Bullet (principal, COM) frame, or nullptr.
    btCollisionShape* geoms_of(int j) {
        const auto& B = shadow_model::bodies[static_cast<std::size_t>(j)];
        const btMatrix3x3 to_link = principal_[static_cast<std::size_t>(j)].transpose();
        const btVector3 com = com_[static_cast<std::size_t>(j)];
        btCompoundShape* c = nullptr;
        for (const auto& g : B.geoms) {
            if (g.kind == shadow_model::geom::none) continue;
            if (!c) c = world_.own(std::make_unique<btCompoundShape>(false, 2));
            btCollisionShape* s = nullptr;
            btMatrix3x3 rot = btMatrix3x3::getIdentity();
            if (g.kind == shadow_model::geom::box) {
                s = world_.own(std::make_unique<btBoxShape>(btVector3(g.size[0], g.size[1], g.size[2])));
            } else {
                s = world_.own(std::make_unique<btCapsuleShapeZ>(g.size[0], 2 * g.size[1]));
                if (g.kind == shadow_model::geom::capsule_y) rot.setEulerZYX(0, 0, -0.5 * pi); // z -> y
            }
            s->setMargin(0.001);
            const btVector3 at(g.pos[0], g.pos[1], g.pos[2]);
            c->addChildShape(btTransform(to_link * rot, to_link * (at - com)), s);
        }
        if (c) c->setMargin(0.001);
        return c;
    }

    void build() {
        using namespace shadow_model;
        // --- the hand: the mount and the forearm are the fixed base, in the forearm's frame.
        const Eigen::Matrix3d mount_rot =
            (Eigen::AngleAxisd(0.5 * pi, Eigen::Vector3d::UnitX()) * Eigen::AngleAxisd(pi, Eigen::Vector3d::UnitZ())).toRotationMatrix();
        const Eigen::Vector3d base_pos = Eigen::Vector3d(0, 0, 0.5) + mount_rot * to_eigen(forearm_in_mount);
        hand_ = world_.add(std::make_unique<btMultiBody>(num_dofs, 4.1, btVector3(0.01, 0.01, 0.0075), true, false));
        btQuaternion base_q;
        to_bt(mount_rot).getRotation(base_q);
        hand_->setBasePos(to_bt(base_pos));
        hand_->setWorldToBaseRot(base_q.inverse());
        // Each Bullet link frame is its body's principal frame at its COM: U (columns: the
        // principal axes in the body frame) of the isotropic inertia plus the armature about the axis.
        std::array<Eigen::Matrix3d, num_dofs> U;
        for (int j = 0; j < num_dofs; ++j) {
            const auto sj = static_cast<std::size_t>(j);
            const body& B = bodies[sj];
            const Eigen::Vector3d axis = to_eigen(B.axis).normalized();
            const Eigen::Matrix3d I = B.inertia * Eigen::Matrix3d::Identity() + B.armature * axis * axis.transpose();
            Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(I);
            Eigen::Matrix3d u = es.eigenvectors();
            if (u.determinant() < 0) u.col(2) = -u.col(2);
            U[sj] = u;
            principal_[sj] = to_bt(u);
            com_[sj] = btVector3(B.com[0], B.com[1], B.com[2]);
            const Eigen::Vector3d d = es.eigenvalues().cwiseMax(1e-12);
            const Eigen::Matrix3d up = B.parent < 0 ? Eigen::Matrix3d::Identity() : U[static_cast<std::size_t>(B.parent)];
            const Eigen::Vector3d parent_com = B.parent < 0 ? Eigen::Vector3d::Zero() : to_eigen(bodies[static_cast<std::size_t>(B.parent)].com);
            const Eigen::Matrix3d body_in_parent = Eigen::AngleAxisd(B.tilt_y, Eigen::Vector3d::UnitY()).toRotationMatrix();
            // the child's Bullet frame in the parent's: v_Bp = U_p^T R_body U_c v_Bc
            const Eigen::Matrix3d child_in_parent = up.transpose() * body_in_parent * u;
            btQuaternion rot_parent_to_this;
            to_bt(Eigen::Matrix3d(child_in_parent.transpose())).getRotation(rot_parent_to_this);
            const Eigen::Vector3d axis_link = u.transpose() * axis;
            const Eigen::Vector3d parent_com_to_pivot = up.transpose() * (to_eigen(B.pos) - parent_com);
            const Eigen::Vector3d pivot_to_com = u.transpose() * to_eigen(B.com);
            hand_->setupRevolute(j, B.mass, btVector3(d.x(), d.y(), d.z()), B.parent, rot_parent_to_this, to_bt(axis_link),
                                 to_bt(parent_com_to_pivot), to_bt(pivot_to_com), true);
        }
        hand_->finalizeMultiDof();
        hand_->setLinearDamping(0);
        hand_->setAngularDamping(0);
        hand_->setMaxCoordinateVelocity(cfg_.max_joint_velocity);
        hand_->setCanSleep(false);
        hand_->setHasSelfCollision(false);
        hand_->setUseGyroTerm(false);

        const btVector3 skin(0.78, 0.62, 0.5), dark(0.2, 0.2, 0.24), tip_color(0.95, 0.55, 0.15);
        const int hand_mask = object_group;
        // the forearm: a cylinder of its hull's radius along its z
        auto* forearm = world_.own(std::make_unique<btCompoundShape>(false, 1));
        auto* cyl = world_.own(std::make_unique<btCylinderShapeZ>(btVector3(forearm_radius, forearm_radius, forearm_half_length)));
        cyl->setMargin(0.001);
        forearm->addChildShape(btTransform(btQuaternion::getIdentity(), btVector3(0, forearm_center_y, forearm_center_z)), cyl);
        forearm->setMargin(0.001);
        material(world_.add_collider(hand_, -1, forearm, hand_group, hand_mask), dark);
        for (int j = 0; j < num_dofs; ++j) {
            btCollisionShape* s = geoms_of(j);
            if (!s) continue;
            const bool tip = std::find(fingertips.begin(), fingertips.end(), j) != fingertips.end();
            auto* col = world_.add_collider(hand_, j, s, hand_group, hand_mask);
            material(col, tip ? tip_color : (j == 0 ? dark : skin));
            for (int i = 0; i < num_fingertips; ++i)
                if (fingertips[static_cast<std::size_t>(i)] == j) tip_colliders_[static_cast<std::size_t>(i)] = col;
        }
        for (int j = 0; j < num_dofs; ++j) {
            const auto sj = static_cast<std::size_t>(j);
            const body& B = bodies[sj];
            auto limit = std::make_unique<islanded<speculative_joint_limit>>(hand_, j, lower(j), upper(j), cfg_.lean_rows);
            limit->finalizeMultiDof(); // allocates the rows' impulse slots, which set_state clears
            limits_[sj] = limit.get();
            world_.add_constraint(std::move(limit));
            // a driven joint: position drive (kp, joint damping, forcerange); a coupled one: its damper
            const double effort = B.kp > 0 ? B.effort : 1e9;
            auto drive = std::make_unique<islanded<implicit_pd_drive>>(hand_, j, B.kp, B.damping, effort, cfg_.lean_rows);
            drive->finalizeMultiDof();
            drives_[sj] = drive.get();
            world_.add_constraint(std::move(drive));
        }
        for (std::size_t t = 0; t < couplings.size(); ++t) {
            auto c = std::make_unique<speculative_joint_coupling>(hand_, couplings[t][0], couplings[t][1], cfg_.tendon_ratio,
                                                                  -cfg_.tendon_slack, cfg_.tendon_slack);
            c->finalizeMultiDof();
            tendons_[t] = c.get();
            world_.add_constraint(std::move(c));
        }

        // --- the object: a free pen (capsule along its z) or block
        btCollisionShape* shape = nullptr;
        btCollisionShape* goal_shape = nullptr;
        double mass = 0;
        btVector3 inertia;
        if (cfg_.pen()) {
            const double r = cfg_.pen_radius, len = 2 * cfg_.pen_half_length, rho = cfg_.pen_density;
            const double mc = rho * pi * r * r * len, ms = rho * 4.0 / 3.0 * pi * r * r * r;
            mass = mc + ms;
            const double axial = mc * r * r / 2 + ms * 2 * r * r / 5;
            const double across = mc * (r * r / 4 + len * len / 12) + ms * (2 * r * r / 5 + len * len / 4 + 3 * len * r / 8);
            inertia = btVector3(across, across, axial);
            shape = world_.own(std::make_unique<btCapsuleShapeZ>(r, len));
            goal_shape = world_.own(std::make_unique<btCapsuleShapeZ>(r, len));
        } else {
            const double s = cfg_.block_size;
            mass = cfg_.block_density * s * s * s;
            const double i = mass * s * s / 6;
            inertia = btVector3(i, i, i);
            shape = world_.own(std::make_unique<btBoxShape>(btVector3(s / 2, s / 2, s / 2)));
            goal_shape = world_.own(std::make_unique<btBoxShape>(btVector3(s / 2, s / 2, s / 2)));
        }
        shape->setMargin(0.001);
        goal_shape->setMargin(0.001);
        object_ = world_.add(std::make_unique<btMultiBody>(0, mass, inertia, false, false));
        object_->finalizeMultiDof();
        object_->setLinearDamping(0);
        object_->setAngularDamping(0);
        object_->setMaxCoordinateVelocity(1e3);
        object_->setCanSleep(false);
        const btVector3 object_color(0.6, 0.72, 0.98); // the reference's object colour for the pen
        material(world_.add_collider(object_, -1, shape, object_group, hand_group | ground_group),
                 cfg_.pen() ? object_color : btVector3(0.2, 0.45, 0.9));
        // --- the goal object: drawn, never touched (its group is in nobody's mask, its mask is empty)
        goal_marker_ = world_.add_static(goal_shape, btTransform(btQuaternion::getIdentity(), goal_display(cfg_)), mark_group, 0);
        goal_marker_->setCustomDebugColor(cfg_.pen() ? btVector3(0.45, 0.85, 0.45) : btVector3(0.35, 0.8, 0.35));
        // --- marks that show the orientation on both
        std::vector<std::pair<btCollisionShape*, btVector3>> mark_shapes;
        if (cfg_.pen()) {
            const double cap = cfg_.pen_radius * 1.25;
            for (int end = 0; end < 2; ++end) {
                auto* sphere = world_.own(std::make_unique<btSphereShape>(cap));
                mark_offsets_.emplace_back(btQuaternion::getIdentity(), btVector3(0, 0, end ? -cfg_.pen_half_length : cfg_.pen_half_length));
                mark_shapes.emplace_back(sphere, end ? btVector3(0.15, 0.25, 0.9) : btVector3(0.9, 0.15, 0.1));
            }
        } else {
            // face plates: +x red, -x purple, +y yellow, -y white, +z pink, -z black
            const btVector3 face_colors[6] = {{0.85, 0.15, 0.1}, {0.45, 0.15, 0.6}, {0.95, 0.85, 0.1},
                                              {0.97, 0.97, 0.97}, {0.95, 0.5, 0.7}, {0.08, 0.08, 0.08}};
            const double s = cfg_.block_size, h = 0.5 * s + 0.0005, plate = 0.6 * s, thin = 0.001;
            for (int f = 0; f < 6; ++f) {
                btVector3 half(plate / 2, plate / 2, plate / 2), n(0, 0, 0);
                half[f / 2] = thin / 2;
                n[f / 2] = f % 2 ? -h : h;
                auto* plate_shape = world_.own(std::make_unique<btBoxShape>(half));
                plate_shape->setMargin(0.0002);
                mark_offsets_.emplace_back(btQuaternion::getIdentity(), n);
                mark_shapes.emplace_back(plate_shape, face_colors[f]);
            }
        }
        for (int c = 0; c < 2; ++c)
            for (const auto& [s, color] : mark_shapes) {
                btRigidBody* b = world_.add_static(s, btTransform::getIdentity(), mark_group, 0);
                b->setCustomDebugColor(color);
                marks_[static_cast<std::size_t>(c)].push_back(b);
            }
        // --- the ground, for the falling object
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
    btMultiBody* object_ = nullptr;
    btRigidBody* goal_marker_ = nullptr;
    std::array<std::vector<btRigidBody*>, 2> marks_{}; ///< drawn marks: [0] the object's, [1] the goal's
    std::vector<btTransform> mark_offsets_;             ///< each mark in its object's frame
    std::array<islanded<implicit_pd_drive>*, num_dofs> drives_{};
    std::array<islanded<speculative_joint_limit>*, num_dofs> limits_{};
    std::array<speculative_joint_coupling*, 4> tendons_{};
    std::array<const btCollisionObject*, shadow_model::num_fingertips> tip_colliders_{};
    std::array<btMatrix3x3, num_dofs> principal_{}; ///< U per link: v_body = U v_Bullet
    std::array<btVector3, num_dofs> com_{};         ///< each body's COM in its frame
    std::array<btVector3, num_dofs + 1> link_omega_{}, link_vel_{}; ///< compTreeLinkVelocities: [0] the base
    std::array<double, num_dofs> targets_{};
    std::array<double, num_dofs> dof_force_{};
    std::array<std::array<double, 6>, shadow_model::num_fingertips> tip_wrench_{};
    std::array<float, act_dim> actions_{};
    btQuaternion goal_rot_ = btQuaternion::getIdentity();
    rng goal_rng_{0};
    in_hand::goal_episode episode_;
};

} // namespace elemental::tasks
