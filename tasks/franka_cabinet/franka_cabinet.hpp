#pragma once
/// \file
/// FrankaCabinet, after IsaacGymEnvs' `tasks/franka_cabinet.py` and `cfg/task/FrankaCabinet.yaml`
/// (reference/isaacgym_tasks.md, reference/robots.md section 6): a fixed-base Franka Panda opens
/// the top drawer of a cabinet. The first manipulation task: its visual demonstration is four
/// keyframes (approach, grasp, pull, open) picked from the demonstration's drawer and gripper
/// progress (`keyframe_fractions`).
///
/// The scene (world frame z up, robots.md 6.3-6.5):
/// - Franka Panda, link0 at (1, 0, 0) turned 180 deg about z (it faces -x, the cabinet): 7
///   revolute arm joints and 2 prismatic fingers with the URDF's origins, axes and limits (DOF
///   order 0-6 arm, 7 left finger, 8 right finger). The hand is merged into link7 (IsaacGym's
///   collapse_fixed_joints). Gravity is off for the robot (asset option disable_gravity).
/// - The cabinet (root at (0, 0, 0.4), fixed): carcass, the top drawer on a prismatic joint along
///   +x (towards the robot), range 0 .. 0.4 m, damping 10 N s/m (the task's override), its bar
///   handle; the bottom drawer and the two doors as fixed parts of the carcass (below).
/// - 16 boxes of 8 cm (0.2048 kg each) in a 4 x 4 grid in the top drawer (numProps 16).
///
/// Actions (9, clipped to +-1) move the position targets of the 9 drives:
/// target += speed_scale x (1/60) x action x 7.5 (speed_scale 1 for the arm, 0.1 for the fingers),
/// clamped to the joint limits. Drives: stiffness 400 N m/rad, damping 80 N m s/rad (arm; effort
/// limits 87, 87, 87, 87, 12, 12, 12 N m), 1e6 N/m and 100 N s/m (fingers, 200 N).
/// Observation (23, the reference's order): the 9 dof positions scaled to [-1, 1] between their
/// limits, the 9 dof velocities x 0.1, the vector from the gripper's grasp point to the handle's
/// grasp point, the drawer's opening and its speed; clipped to +-5. Reward: the reference's
/// compute_franka_reward (`reward_of`). The episode ends when the drawer is open beyond 0.39 m
/// (success) or at 500 steps. Success: the fraction of episodes that opened the drawer
/// (success_kind::episode_success: IsaacGym's `successes` flag read when an episode resets).
///
/// Where ours differs from IsaacGym's, and why:
/// - Masses and inertias: the URDF has none; PhysX fills each collision hull at 1000 kg/m^3. We
///   use those hull-volume numbers as robots.md 6.2 derives them (masses, hull COMs, the diagonal
///   of the hull inertia about the COM; link7 and the hand merged: 1.155 kg), 19.7 kg in all.
///   Bullet's multibody link takes a diagonal inertia in the link's frame, so the products of
///   inertia (at most 0.0059 kg m^2, link5's Iyz; 0.0011 on the merged hand) are dropped. With
///   gravity off they only shape the arm's response under the stiff drives. Drawer: 5.333 kg
///   (hull-based, with its handle), COM at the drawer frame's origin (a prismatic child of a fixed
///   base never rotates, so only its mass matters).
/// - Gravity compensation: IsaacGym disables gravity for the Franka actor; Bullet's gravity is
///   per world, so each physics step adds -m g at every robot link's COM, which cancels it exactly.
///   The cabinet and the props keep gravity.
/// - Drives: PhysX position drives are implicit; at these gains (kd dt / I far above 2 on the
///   0.022 kg fingers) an explicit PD at 1/60 s is unstable. Each drive is one soft row in
///   Bullet's multibody solver (`implicit_pd_drive`, sim/bullet_world.hpp: the backward-Euler PD
///   PhysX computes), capped at the effort limit. The drawer's damping is the same row with zero
///   stiffness. The URDF velocity limits (2.175 / 2.61 rad/s, 0.2 m/s) and the cabinet's armature
///   0.005 are not modelled (Bullet has no per-joint velocity cap; 0.005 kg beside a 5.3 kg drawer).
/// - Joint limits: speculative limit rows (`speculative_joint_limit`) on all 9 robot joints;
///   Bullet's own limit constraint on the drawer.
/// - Collision geometry: PhysX uses each link's convex hull; here each Franka link is one box of
///   its collision mesh's bounding box (robots.md 6.2; the hand a box in the hand frame, each
///   finger a 2.1 x 2.65 x 5.4 cm box), which is larger than the rounded links (the arm can touch
///   the cabinet a little earlier than in PhysX). The cabinet's convex pieces are boxes of their
///   bounding boxes (slabs, panels, drawer walls and floor, the handle as one 16.7 x 3.9 x 2.4 cm
///   block: PhysX also fills the non-convex handle mesh to its hull). Robot and cabinet have no
///   self-collision (IsaacGym's filter 1 on the robot; the cabinet's drawer overlaps its top slab
///   by construction).
/// - The bottom drawer and the two doors (IsaacGym DOFs 0-2, passive, damping 10) are fixed here:
///   the task never reads them and a policy that opens the top drawer does not touch them. The
///   door knobs are not modelled. The observation reads only the top drawer, as the reference's.
/// - Contact: friction 1.0 on every shape (Bullet multiplies the two shapes' values: 1), restitution
///   0; margins 1 mm. Measured with the grasp-and-pull test (tests/franka_cabinet_test.cpp): a
///   scripted grasp holds the handle through a 0.39 m pull; with open fingers the drawer stays shut.
/// - Solver: 20 iterations at one 1/60 s step per control step (PhysX: TGS, 12 position and 1
///   velocity iteration at 0.0166 s). The reference's control step is 0.0166 s while the action
///   integration uses 1/60 s; both are kept.
/// - Reset order: IsaacGym resets at the start of the next step and applies that step's action
///   to the fresh state; vec_env resets at the end of the step that ended the episode. Lengths and
///   rewards are unchanged.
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
#include <vector>

namespace elemental::tasks {

/// Every constant of the task, with the reference value (franka_cabinet.py, FrankaCabinet.yaml) as default.
struct franka_cabinet_config {
    int max_episode_length = 500; ///< control steps (episodeLength)
    double control_dt = 0.0166;   ///< sim dt, one physics step per control step
    int substeps = 1;
    double action_dt = 1.0 / 60.0;  ///< the hard-coded dt of the target integration
    double action_scale = 7.5;      ///< actionScale
    double finger_speed_scale = 0.1; ///< speed_scale of the two fingers (the arm's is 1)
    double dof_vel_scale = 0.1;      ///< dofVelocityScale
    double obs_clip = 5.0;           ///< clipObservations
    double start_noise = 0.25;       ///< reset: default + start_noise x U(-0.5, 0.5) per dof
    // drives (franka_cabinet.py, _create_envs)
    double arm_stiffness = 400.0, arm_damping = 80.0;
    double finger_stiffness = 1.0e6, finger_damping = 100.0, finger_effort = 200.0;
    double drawer_damping = 10.0;
    // reward (compute_franka_reward, FrankaCabinet.yaml)
    double dist_reward_scale = 2.0;
    double rot_reward_scale = 0.5;
    double around_handle_reward_scale = 0.25;
    double open_reward_scale = 7.5;
    double finger_dist_reward_scale = 5.0;
    double action_penalty_scale = 0.01;
    double dist_x_offset = 0.04;  ///< "bad style": a finger more than this past the handle (x)
    double success_opening = 0.39; ///< drawer opening (m) that ends the episode as a success
    int num_props = 16;            ///< 0 or 16 (numProps)
    // contact
    double friction = 1.0;
    double restitution = 0.0;
    bullet_settings physics{.gravity_z = -9.81, .solver_iterations = 20, .pool_size = 128};

    static franka_cabinet_config from_json(const json& j) {
        franka_cabinet_config c;
        config_reader r(j, "task");
        c.max_episode_length = r.number("max_episode_length", c.max_episode_length, 2, 1000000);
        c.control_dt = r.number("control_dt", c.control_dt, 1e-4, 1.0);
        c.substeps = r.number("substeps", c.substeps, 1, 100);
        c.action_dt = r.number("action_dt", c.action_dt, 0.0, 1.0);
        c.action_scale = r.number("action_scale", c.action_scale, 0.0, 1e3);
        c.finger_speed_scale = r.number("finger_speed_scale", c.finger_speed_scale, 0.0, 10.0);
        c.dof_vel_scale = r.number("dof_vel_scale", c.dof_vel_scale, 0.0, 10.0);
        c.obs_clip = r.number("obs_clip", c.obs_clip, 0.0, 1e9);
        c.start_noise = r.number("start_noise", c.start_noise, 0.0, 10.0);
        c.arm_stiffness = r.number("arm_stiffness", c.arm_stiffness, 0.0, 1e8);
        c.arm_damping = r.number("arm_damping", c.arm_damping, 0.0, 1e8);
        c.finger_stiffness = r.number("finger_stiffness", c.finger_stiffness, 0.0, 1e9);
        c.finger_damping = r.number("finger_damping", c.finger_damping, 0.0, 1e8);
        c.finger_effort = r.number("finger_effort", c.finger_effort, 0.0, 1e6);
        c.drawer_damping = r.number("drawer_damping", c.drawer_damping, 0.0, 1e6);
        c.dist_reward_scale = r.number("dist_reward_scale", c.dist_reward_scale, -1e3, 1e3);
        c.rot_reward_scale = r.number("rot_reward_scale", c.rot_reward_scale, -1e3, 1e3);
        c.around_handle_reward_scale = r.number("around_handle_reward_scale", c.around_handle_reward_scale, -1e3, 1e3);
        c.open_reward_scale = r.number("open_reward_scale", c.open_reward_scale, -1e3, 1e3);
        c.finger_dist_reward_scale = r.number("finger_dist_reward_scale", c.finger_dist_reward_scale, -1e3, 1e3);
        c.action_penalty_scale = r.number("action_penalty_scale", c.action_penalty_scale, -1e3, 1e3);
        c.dist_x_offset = r.number("dist_x_offset", c.dist_x_offset, 0.0, 1.0);
        c.success_opening = r.number("success_opening", c.success_opening, 0.0, 0.4);
        c.num_props = r.number("num_props", c.num_props, 0, 16);
        if (c.num_props != 0 && c.num_props != 16)
            throw config_error("elemental.config.range",
                               "task.num_props = " + std::to_string(c.num_props) + " must be 0 or 16 (a 4 x 4 grid)");
        c.friction = r.number("friction", c.friction, 0.0, 10.0);
        c.restitution = r.number("restitution", c.restitution, 0.0, 1.0);
        c.physics.gravity_z = r.number("gravity_z", c.physics.gravity_z, -100.0, 100.0);
        c.physics.solver_iterations = r.number("solver_iterations", c.physics.solver_iterations, 1, 1000);
        c.physics.sparse_solve = r.boolean("sparse_solve", c.physics.sparse_solve);
        r.finish();
        return c;
    }
};

/// One FrankaCabinet world (the `World` of `vec_env`).
class franka_cabinet {
public:
    using config = franka_cabinet_config;
    static constexpr int obs_dim = 23;
    static constexpr int act_dim = 9;
    static constexpr int num_dofs = 9;
    static constexpr int num_arm_dofs = 7;
    static constexpr int left_finger = 7, right_finger = 8; ///< link (= dof) indices
    static constexpr double pi = 3.14159265358979323846;

    // panda URDF limits, efforts and the task's default pose (robots.md 6.1, 6.3)
    static constexpr std::array<double, num_dofs> dof_lower = {-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175,
                                                               -2.8973, 0.0, 0.0};
    static constexpr std::array<double, num_dofs> dof_upper = {2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525,
                                                               2.8973, 0.04, 0.04};
    static constexpr std::array<double, num_arm_dofs> arm_effort = {87, 87, 87, 87, 12, 12, 12};
    static constexpr std::array<double, num_dofs> default_dof_pos = {1.157, -1.066, -0.155, -2.239, -1.841,
                                                                     1.003, 0.469,  0.035,  0.035};
    /// The cabinet's root and the top drawer's joint origin in the cabinet frame (robots.md 6.4).
    static constexpr double cabinet_z = 0.4;
    static constexpr double drawer_joint_x = 0.0515, drawer_joint_z = 0.3172;
    static constexpr double drawer_lower = 0.0, drawer_upper = 0.4;
    static constexpr double drawer_mass = 5.333;
    static constexpr double prop_size = 0.08, prop_density = 400.0;

    static task_spec make_spec(const config& c) {
        task_spec s;
        s.name = "franka_cabinet";
        s.description = "to open the cabinet door";
        s.obs_dim = obs_dim;
        s.act_dim = act_dim;
        s.max_episode_length = c.max_episode_length;
        s.control_dt = c.control_dt;
        s.substeps = c.substeps;
        const std::string clip = "; clipped to +-" + spec_number(c.obs_clip);
        s.layout = {
            {"dof_positions", 0, 9,
             "Franka joint positions scaled to [-1, 1] between their limits: 0-6 the arm joints (shoulder to wrist), "
             "7-8 the two fingers (-1 closed, +1 open 4 cm each)" + clip},
            {"dof_velocities", 9, 18, "Franka joint velocities (rad/s, m/s for the fingers) x " + spec_number(c.dof_vel_scale) + clip},
            {"to_target", 18, 21,
             "vector from the gripper's grasp point to the grasp point on the top drawer's handle (m, world x y z; the "
             "robot stands at x = 1 facing -x, the drawer opens towards +x)" + clip},
            {"drawer_position", 21, 22,
             "top drawer opening (m), 0 closed .. 0.4; the episode ends as a success beyond " + spec_number(c.success_opening)},
            {"drawer_velocity", 22, 23, "top drawer opening speed (m/s)" + clip},
        };
        s.success = success_kind::episode_success;
        s.success_name = "drawer-open rate";
        s.visual = visual_demo_kind::keyframes;
        return s;
    }

    static std::string_view observation_source() {
        static const std::string src = cut_marked_source(__FILE__);
        return src;
    }

    franka_cabinet(const config& c, const task_spec&) : cfg_(c), world_(c.physics) { build(); }

    void reset(rng& g) {
        // Keep the finished episode's progress for the keyframes (a vec_env resets a world at
        // the end of the step that ended its episode, before the picture is drawn).
        if (!trace_.empty()) last_trace_.swap(trace_);
        trace_.clear();
        // The robot: default pose + start_noise x U(-0.5, 0.5), clamped; at rest; targets there.
        for (int j = 0; j < num_dofs; ++j) {
            const double q = std::clamp(default_dof_pos[j] + cfg_.start_noise * (uniform(g, 0.0f, 1.0f) - 0.5),
                                        dof_lower[j], dof_upper[j]);
            set_dof(j, q, 0.0);
        }
        set_drawer(0.0, 0.0);
        robot_->clearForcesAndTorques();
        cabinet_->clearForcesAndTorques();
        reset_props();
        sync_transforms();
        world_.clear_contacts(); // a new episode inherits no contact point or warm start
        blown_up_ = false;
    }

    /// Sets dof j to position q, velocity qd, and its drive's target to q.
    void set_dof(int j, double q, double qd) {
        robot_->setJointPos(j, q);
        robot_->setJointVel(j, qd);
        drives_[static_cast<std::size_t>(j)]->set_target(q);
    }
    /// Sets the top drawer's opening and speed (call sync_transforms after).
    void set_drawer(double pos, double vel) {
        cabinet_->setJointPos(0, pos);
        cabinet_->setJointVel(0, vel);
    }

    void step(const float* action) {
        for (int j = 0; j < num_dofs; ++j) {
            const double a = std::clamp(static_cast<double>(action[j]), -1.0, 1.0);
            const double speed_scale = j < num_arm_dofs ? 1.0 : cfg_.finger_speed_scale;
            auto* d = drives_[static_cast<std::size_t>(j)];
            d->set_target(std::clamp(d->target() + speed_scale * cfg_.action_dt * a * cfg_.action_scale, dof_lower[j], dof_upper[j]));
        }
        const double h = cfg_.control_dt / cfg_.substeps;
        const btVector3 g = world_.dynamics().getGravity();
        for (int k = 0; k < cfg_.substeps; ++k) {
            robot_->clearForcesAndTorques();
            // disable_gravity on the Franka: cancel the world's gravity at every link's COM.
            for (int l = 0; l < robot_->getNumLinks(); ++l) robot_->addLinkForce(l, -g * robot_->getLinkMass(l));
            world_.step(h);
        }
        const double drawer = cabinet_->getJointPos(0);
        blown_up_ = !std::isfinite(drawer) || drawer < drawer_lower - 0.05 || drawer > drawer_upper + 0.05;
        for (int j = 0; j < num_dofs && !blown_up_; ++j) {
            const double q = robot_->getJointPos(j);
            blown_up_ = !std::isfinite(q) || q < dof_lower[j] - 0.3 || q > dof_upper[j] + 0.3;
        }
        trace_.push_back({static_cast<float>(drawer), static_cast<float>(handle_distance()), fingers_around_handle()});
    }

    // <elemental:observation>
    // IsaacGym's FrankaCabinet compute_observations. World frame: z up; the Franka stands at
    // (1, 0, 0) facing -x; the cabinet's top drawer opens towards +x. dof 0-6: arm joints, dof
    // 7-8: fingers. The grasp points: between the Franka's finger joints, and on the drawer handle.
    void observe(float* obs_buf) const {
        const btVector3 franka_grasp_pos = franka_grasp_position();
        const btVector3 drawer_grasp_pos = drawer_grasp_position();
        const btVector3 to_target = drawer_grasp_pos - franka_grasp_pos;
        for (int dof = 0; dof < 9; ++dof) {
            const double q = robot_->getJointPos(dof);
            const double dof_pos_scaled = 2.0 * (q - dof_lower[dof]) / (dof_upper[dof] - dof_lower[dof]) - 1.0;
            obs_buf[dof] = static_cast<float>(dof_pos_scaled);
            obs_buf[9 + dof] = static_cast<float>(robot_->getJointVel(dof) * cfg_.dof_vel_scale);
        }
        for (int k = 0; k < 3; ++k) obs_buf[18 + k] = static_cast<float>(to_target[k]);
        obs_buf[21] = static_cast<float>(cabinet_->getJointPos(0)); // top drawer opening (m)
        obs_buf[22] = static_cast<float>(cabinet_->getJointVel(0)); // its speed (m/s)
        for (int i = 0; i < 23; ++i)
            obs_buf[i] = std::clamp(obs_buf[i], static_cast<float>(-cfg_.obs_clip), static_cast<float>(cfg_.obs_clip));
    }
    // </elemental:observation>

    /// What the reward reads beyond the observation (IsaacGym's compute_franka_reward arguments),
    /// world frame: the two grasp points and frames, the finger link origins, the drawer opening.
    struct grasp_state {
        btVector3 franka_grasp_pos{0, 0, 0}, drawer_grasp_pos{0, 0, 0};
        btVector3 gripper_forward{0, 0, 1}, gripper_up{0, 1, 0}; ///< grasp-frame +z, +y
        btVector3 drawer_inward{-1, 0, 0}, drawer_up{0, 0, 1};   ///< drawer-frame -x, +z
        btVector3 lfinger_pos{0, 0, 0}, rfinger_pos{0, 0, 0};
        double drawer_pos = 0;
    };
    [[nodiscard]] grasp_state grasp() const {
        grasp_state s;
        s.franka_grasp_pos = franka_grasp_position();
        s.drawer_grasp_pos = drawer_grasp_position();
        const btMatrix3x3 grasp_rot = link_rotation(6) * btMatrix3x3(btQuaternion(btVector3(0, 0, 1), -pi / 4));
        s.gripper_forward = grasp_rot.getColumn(2);
        s.gripper_up = grasp_rot.getColumn(1);
        const btMatrix3x3 drawer_rot = cabinet_->localFrameToWorld(0, btMatrix3x3::getIdentity());
        s.drawer_inward = -drawer_rot.getColumn(0);
        s.drawer_up = drawer_rot.getColumn(2);
        s.lfinger_pos = link_origin(left_finger);
        s.rfinger_pos = link_origin(right_finger);
        s.drawer_pos = cabinet_->getJointPos(0);
        return s;
    }

    /// compute_franka_reward on one state and action.
    [[nodiscard]] static double reward_of(const grasp_state& s, const float* action, const config& c) {
        const double d = (s.franka_grasp_pos - s.drawer_grasp_pos).length();
        double dist_reward = 1.0 / (1.0 + d * d);
        dist_reward *= dist_reward;
        if (d <= 0.02) dist_reward *= 2;
        const double dot1 = s.gripper_forward.dot(s.drawer_inward); // forward axes aligned
        const double dot2 = s.gripper_up.dot(s.drawer_up);          // up axes aligned
        auto sign = [](double x) { return static_cast<double>((x > 0) - (x < 0)); };
        const double rot_reward = 0.5 * (sign(dot1) * dot1 * dot1 + sign(dot2) * dot2 * dot2);
        const double hz = s.drawer_grasp_pos.z();
        const bool around = s.lfinger_pos.z() > hz && s.rfinger_pos.z() < hz;
        const double around_handle_reward = around ? 0.5 : 0.0;
        const double finger_dist_reward =
            around ? (0.04 - std::abs(s.lfinger_pos.z() - hz)) + (0.04 - std::abs(s.rfinger_pos.z() - hz)) : 0.0;
        double action_penalty = 0;
        for (int j = 0; j < act_dim; ++j) action_penalty += static_cast<double>(action[j]) * action[j];
        const double open_reward = s.drawer_pos * around_handle_reward + s.drawer_pos;
        double r = c.dist_reward_scale * dist_reward + c.rot_reward_scale * rot_reward +
                   c.around_handle_reward_scale * around_handle_reward + c.open_reward_scale * open_reward +
                   c.finger_dist_reward_scale * finger_dist_reward - c.action_penalty_scale * action_penalty;
        if (s.drawer_pos > 0.01) r += 0.5;
        if (s.drawer_pos > 0.2) r += around_handle_reward;
        if (s.drawer_pos > 0.39) r += 2.0 * around_handle_reward;
        // "prevent bad style in opening drawer": a finger past the handle towards the cabinet
        const double past = s.drawer_grasp_pos.x() - c.dist_x_offset;
        if (s.lfinger_pos.x() < past || s.rfinger_pos.x() < past) r = -1.0;
        return r;
    }

    /// Ground-truth reward of reaching the current state with `action`; success (1) and the end
    /// of the episode once the drawer is open beyond success_opening.
    bool evaluate(const float*, const float* action, float& reward, float& success) const {
        if (blown_up_) {
            reward = success = std::numeric_limits<float>::quiet_NaN();
            return true;
        }
        const grasp_state s = grasp();
        reward = static_cast<float>(reward_of(s, action, cfg_));
        const bool opened = s.drawer_pos > cfg_.success_opening;
        success = opened ? 1.0f : 0.0f;
        return opened;
    }

    /// Four keyframes at the stages of the last finished episode (the current one if none):
    /// approach (half-way to the grasp), grasp (the step before the drawer starts to move, or
    /// the closest approach if it never does), pull (the drawer half as open as it gets), open
    /// (the last step). Fractions of the episode's steps.
    [[nodiscard]] std::vector<double> keyframe_fractions() const {
        const auto& tr = last_trace_.empty() ? trace_ : last_trace_;
        const int n = static_cast<int>(tr.size());
        if (n < 4) return {0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0};
        float max_open = 0;
        for (const auto& p : tr) max_open = std::max(max_open, p.drawer);
        int grasp_t = 0;
        if (max_open > 0.02f) {
            while (grasp_t < n - 1 && tr[static_cast<std::size_t>(grasp_t)].drawer < 0.01f) ++grasp_t;
            grasp_t = std::max(grasp_t - 1, 0);
        } else {
            for (int t = 1; t < n; ++t)
                if (tr[static_cast<std::size_t>(t)].handle_distance < tr[static_cast<std::size_t>(grasp_t)].handle_distance) grasp_t = t;
        }
        int pull_t = grasp_t;
        while (pull_t < n - 1 && tr[static_cast<std::size_t>(pull_t)].drawer < 0.5f * max_open) ++pull_t;
        const int last = n - 1;
        grasp_t = std::clamp(grasp_t, 1, last - 2);
        pull_t = std::clamp(pull_t, grasp_t + 1, last - 1);
        const int approach_t = grasp_t / 2;
        // Frame t of the picture is the state after step t (frame 0 = the reset state).
        auto frac = [&](int t) { return static_cast<double>(t + 1) / n; };
        return {approach_t == 0 ? 0.0 : frac(approach_t), frac(grasp_t), frac(pull_t), 1.0};
    }
    [[nodiscard]] render::camera_hint camera_hint() const {
        return {.azimuth_deg = 38, .elevation_deg = 26, .fov_y_deg = 35, .margin = 0.04,
                .target = Eigen::Vector3d(0.55, 0.0, 0.55), .distance = 2.6, .ground_z = 0.0};
    }

    // Kinematics the reward, the tests and scripted controllers read.
    /// World position of a point given in robot link l's URDF frame (l = -1: link0).
    [[nodiscard]] btVector3 link_point(int l, const btVector3& p) const {
        return robot_->localPosToWorld(l, p - com_[static_cast<std::size_t>(l + 1)]);
    }
    [[nodiscard]] btVector3 link_origin(int l) const { return link_point(l, btVector3(0, 0, 0)); }
    [[nodiscard]] btMatrix3x3 link_rotation(int l) const { return robot_->localFrameToWorld(l, btMatrix3x3::getIdentity()); }
    /// The grasp point on the robot: link7 frame (0, 0.04, 0.1654) (robots.md 6.3).
    [[nodiscard]] btVector3 franka_grasp_position() const { return link_point(6, btVector3(0, 0.04, 0.1654)); }
    /// The grasp point on the drawer: drawer frame (0.3, 0.01, 0).
    [[nodiscard]] btVector3 drawer_grasp_position() const {
        return cabinet_->localPosToWorld(0, btVector3(0.3, 0.01, 0));
    }
    [[nodiscard]] double handle_distance() const { return (franka_grasp_position() - drawer_grasp_position()).length(); }
    /// The reference's around-handle test: left finger above, right finger below the handle point.
    [[nodiscard]] bool fingers_around_handle() const {
        const double hz = drawer_grasp_position().z();
        return link_origin(left_finger).z() > hz && link_origin(right_finger).z() < hz;
    }
    [[nodiscard]] double drawer_opening() const { return cabinet_->getJointPos(0); }
    [[nodiscard]] double drive_target(int j) const { return drives_[static_cast<std::size_t>(j)]->target(); }
    [[nodiscard]] const btVector3& prop_position(int i) const { return props_[static_cast<std::size_t>(i)]->getBasePos(); }
    [[nodiscard]] int num_props() const noexcept { return static_cast<int>(props_.size()); }
    [[nodiscard]] const config& settings() const noexcept { return cfg_; }

    [[nodiscard]] const bullet_world& physics() const noexcept { return world_; }
    [[nodiscard]] const btMultiBody& robot() const noexcept { return *robot_; }
    [[nodiscard]] btMultiBody& robot() noexcept { return *robot_; }
    [[nodiscard]] const btMultiBody& cabinet() const noexcept { return *cabinet_; }
    /// Updates link transforms after the state was set directly (renderer and contacts read them).
    void sync_transforms() {
        btAlignedObjectArray<btQuaternion> q;
        btAlignedObjectArray<btVector3> m;
        robot_->forwardKinematics(q, m);
        robot_->updateCollisionObjectWorldTransforms(q, m);
        cabinet_->forwardKinematics(q, m);
        cabinet_->updateCollisionObjectWorldTransforms(q, m);
        for (btMultiBody* p : props_) {
            p->forwardKinematics(q, m);
            p->updateCollisionObjectWorldTransforms(q, m);
        }
    }

private:
    struct progress_point {
        float drawer, handle_distance;
        bool around;
    };
    static constexpr int robot_group = 1, cabinet_group = 2, prop_group = 4, ground_group = 8, base_group = 16;

    /// URDF data of one Franka link: the joint into it (origin in the parent frame, roll of its
    /// rpy: every arm joint's rpy is (roll, 0, 0)), and its hull-volume mass properties.
    struct link_data {
        btVector3 origin;
        double roll;
        double mass;
        btVector3 com, inertia;       ///< COM in the link frame; diagonal inertia about it
        btVector3 box_min, box_max;   ///< collision mesh bounding box, link frame
    };
    static std::array<link_data, 8> franka_links() {
        // robots.md 6.1 (joints) and 6.2 (hull masses, COMs, inertia diagonals, bounding boxes);
        // entry 0 is link0 (the base), 7 is link7 with the hand merged (its box is link7's own).
        return {{
            {{0, 0, 0}, 0, 2.9965, {-0.0292, -0.0009, 0.0566}, {0.009052, 0.01169, 0.01207}, {-0.1541, -0.0946, 0.0}, {0.0716, 0.0947, 0.1400}},
            {{0, 0, 0.333}, 0, 2.9752, {0, -0.0313, -0.0694}, {0.01762, 0.01526, 0.00712}, {-0.0550, -0.1294, -0.1920}, {0.0552, 0.0552, 0.0550}},
            {{0, 0, 0}, -pi / 2, 3.0043, {0, -0.0703, 0.0312}, {0.01801, 0.007195, 0.01563}, {-0.0552, -0.1940, -0.0551}, {0.0550, 0.0552, 0.1295}},
            {{0, -0.316, 0}, pi / 2, 2.3285, {0.0443, 0.0249, -0.0381}, {0.007409, 0.008937, 0.007488}, {-0.0546, -0.0549, -0.1210}, {0.1376, 0.1112, 0.0552}},
            {{0.0825, 0, 0}, pi / 2, 2.3740, {-0.0386, 0.0395, 0.0247}, {0.007723, 0.007644, 0.009286}, {-0.1376, -0.0552, -0.0552}, {0.0551, 0.1240, 0.1111}},
            {{-0.0825, 0.384, 0}, -pi / 2, 3.4192, {-0.0001, 0.0384, -0.1100}, {0.02984, 0.02713, 0.007731}, {-0.0550, -0.0551, -0.2646}, {0.0551, 0.1299, 0.0522}},
            {{0, 0, 0}, pi / 2, 1.4354, {0.0510, 0.0069, 0.0062}, {0.00232, 0.003542, 0.004316}, {-0.0480, -0.0514, -0.0440}, {0.1322, 0.0817, 0.0563}},
            {{0.088, 0, 0}, pi / 2, 1.1550, {0.0038, 0.0038, 0.1109}, {0.002644, 0.002644, 0.002922}, {-0.0440, -0.0440, 0.0520}, {0.0813, 0.0812, 0.1068}},
        }};
    }

    btBoxShape* box(const btVector3& lo, const btVector3& hi) {
        auto* b = world_.own(std::make_unique<btBoxShape>(0.5 * (hi - lo)));
        b->setMargin(0.001);
        return b;
    }
    /// A compound of boxes (min, max corners in a frame whose origin is `origin` in the body's
    /// COM frame, rotated by `rot`).
    struct piece {
        btVector3 lo, hi;
    };
    btCompoundShape* boxes(const std::vector<piece>& pieces, const btTransform& frame) {
        auto* c = world_.own(std::make_unique<btCompoundShape>(false, static_cast<int>(pieces.size())));
        for (const auto& p : pieces) {
            btTransform t = frame * btTransform(btQuaternion::getIdentity(), 0.5 * (p.lo + p.hi));
            c->addChildShape(t, box(p.lo, p.hi));
        }
        c->setMargin(0.001);
        return c;
    }
    void material(btMultiBodyLinkCollider* c, const btVector3& color) const {
        c->setFriction(cfg_.friction);
        c->setRestitution(cfg_.restitution);
        c->setCustomDebugColor(color);
    }

    void build() {
        const auto L = franka_links();
        // --- the Franka: fixed base link0 at (1, 0, 0), yaw 180 deg.
        robot_ = world_.add(std::make_unique<btMultiBody>(num_dofs, L[0].mass, L[0].inertia, true, false));
        const btQuaternion base_rot(btVector3(0, 0, 1), pi);
        com_[0] = btVector3(0, 0, 0); // the fixed base's frame is link0's frame
        robot_->setBasePos(btVector3(1.0, 0, 0));
        robot_->setWorldToBaseRot(base_rot.inverse());
        for (int l = 1; l <= 7; ++l) {
            const link_data& d = L[static_cast<std::size_t>(l)];
            com_[static_cast<std::size_t>(l)] = d.com;
            const btQuaternion joint_rot(btVector3(1, 0, 0), d.roll); // child frame in the parent's
            robot_->setupRevolute(l - 1, d.mass, d.inertia, l - 2, joint_rot.inverse(), btVector3(0, 0, 1),
                                  d.origin - com_[static_cast<std::size_t>(l - 1)], d.com, true);
        }
        // Fingers: in link7's frame at (0, 0, 0.1654) turned Rz(-45 deg) (the hand's frame plus
        // 0.0584 along z), sliding along +y (left) and -y (right) of that frame.
        const double finger_mass = 0.0220;
        const btVector3 finger_inertia(5.7e-6, 5.5e-6, 1.7e-6);
        const btQuaternion hand_rot(btVector3(0, 0, 1), -pi / 4);
        for (int f = 0; f < 2; ++f) {
            const double side = f == 0 ? 1.0 : -1.0;
            const btVector3 c(0, side * 0.0120, 0.0238);
            com_[static_cast<std::size_t>(8 + f)] = c;
            robot_->setupPrismatic(7 + f, finger_mass, finger_inertia, 6, hand_rot.inverse(), btVector3(0, side, 0),
                                   btVector3(0, 0, 0.1654) - com_[7], c, true);
        }
        robot_->finalizeMultiDof();
        robot_->setLinearDamping(0);
        robot_->setAngularDamping(0);
        robot_->setMaxCoordinateVelocity(1e3);
        robot_->setCanSleep(false);
        robot_->setHasSelfCollision(false);

        const btVector3 white(0.86, 0.86, 0.88), dark(0.2, 0.22, 0.25), finger_color(0.95, 0.45, 0.1);
        const int robot_mask = cabinet_group | prop_group | ground_group;
        // link0 stands on the ground: it meets only the props.
        material(world_.add_collider(robot_, -1, boxes({{L[0].box_min, L[0].box_max}}, btTransform::getIdentity()),
                                     base_group, prop_group),
                 white);
        for (int l = 1; l <= 7; ++l) {
            const link_data& d = L[static_cast<std::size_t>(l)];
            const btTransform to_link(btQuaternion::getIdentity(), -d.com);
            std::vector<piece> p = {{d.box_min, d.box_max}};
            btCompoundShape* shape = boxes(p, to_link);
            if (l == 7) // the hand, in the hand frame: link7 (0, 0, 0.107), Rz(-45 deg)
                shape->addChildShape(to_link * btTransform(hand_rot, btVector3(0, 0, 0.107)) *
                                         btTransform(btQuaternion::getIdentity(), btVector3(0, -0.0018, 0.02005)),
                                     box({-0.0316, -0.1040, -0.0259}, {0.0316, 0.1004, 0.0660}));
            material(world_.add_collider(robot_, l - 1, shape, robot_group, robot_mask), l % 2 ? white : dark);
        }
        for (int f = 0; f < 2; ++f) {
            const double side = f == 0 ? 1.0 : -1.0;
            const btTransform to_link(btQuaternion::getIdentity(), -com_[static_cast<std::size_t>(8 + f)]);
            const btVector3 lo(-0.0105, side > 0 ? -0.0001 : -0.0264, 0.0001), hi(0.0105, side > 0 ? 0.0264 : 0.0001, 0.0538);
            material(world_.add_collider(robot_, 7 + f, boxes({{lo, hi}}, to_link), robot_group, robot_mask), finger_color);
        }
        for (int j = 0; j < num_dofs; ++j) {
            const bool arm = j < num_arm_dofs;
            world_.add_constraint(std::make_unique<speculative_joint_limit>(robot_, j, dof_lower[j], dof_upper[j]));
            auto drive = std::make_unique<implicit_pd_drive>(robot_, j, arm ? cfg_.arm_stiffness : cfg_.finger_stiffness,
                                                             arm ? cfg_.arm_damping : cfg_.finger_damping,
                                                             arm ? arm_effort[static_cast<std::size_t>(j)] : cfg_.finger_effort);
            drives_[static_cast<std::size_t>(j)] = drive.get();
            world_.add_constraint(std::move(drive));
        }

        // --- the cabinet: fixed carcass at (0, 0, 0.4), the top drawer on a prismatic joint.
        cabinet_ = world_.add(std::make_unique<btMultiBody>(1, 0.0, btVector3(0, 0, 0), true, false));
        cabinet_->setBasePos(btVector3(0, 0, cabinet_z));
        cabinet_->setWorldToBaseRot(btQuaternion::getIdentity());
        const btVector3 drawer_origin(drawer_joint_x, 0, drawer_joint_z);
        // inertia of the drawer's 0.533 x 0.764 x 0.129 m envelope (a prismatic child of a fixed
        // base never rotates: only the mass acts)
        const double ex = 0.533, ey = 0.764, ez = 0.129;
        const btVector3 drawer_inertia(drawer_mass * (ey * ey + ez * ez) / 12, drawer_mass * (ex * ex + ez * ez) / 12,
                                       drawer_mass * (ex * ex + ey * ey) / 12);
        cabinet_->setupPrismatic(0, drawer_mass, drawer_inertia, -1, btQuaternion::getIdentity(), btVector3(1, 0, 0),
                                 drawer_origin, btVector3(0, 0, 0), true);
        cabinet_->finalizeMultiDof();
        cabinet_->setLinearDamping(0);
        cabinet_->setAngularDamping(0);
        cabinet_->setMaxCoordinateVelocity(1e3);
        cabinet_->setCanSleep(false);
        cabinet_->setHasSelfCollision(false);
        const btVector3 handle_lo(0.2727, -0.0835, -0.0029), handle_hi(0.3119, 0.0835, 0.0214);
        // carcass pieces (robots.md 6.4, cabinet frame), the bottom drawer as its solid hull with
        // its handle, and the two doors as one panel each
        const btVector3 bottom_drawer(drawer_joint_x, 0, 0.18795);
        std::vector<piece> carcass = {
            {{-0.3050, -0.3843, 0.3728}, {0.3312, 0.3857, 0.4053}},  // top slab
            {{-0.3083, -0.3843, -0.3843}, {0.3051, 0.3857, -0.3514}}, // bottom slab
            {{-0.3083, -0.3843, -0.3620}, {-0.2752, 0.3857, 0.3800}}, // back panel
            {{-0.2839, -0.3843, -0.3620}, {0.3126, -0.3578, 0.3820}}, // side panels
            {{-0.2839, 0.3592, -0.3620}, {0.3126, 0.3857, 0.3820}},
            {bottom_drawer + btVector3(-0.2599, -0.3818, -0.0643), bottom_drawer + btVector3(0.2732, 0.3818, 0.0645)},
            {bottom_drawer + handle_lo, bottom_drawer + handle_hi},
            {{0.3059, 0.0, -0.3834}, {0.3260, 0.3815, 0.1245}}, // right door (hinge at y 0.3757)
            {{0.3059, -0.3815, -0.3834}, {0.3260, 0.0, 0.1245}}, // left door
        };
        const btVector3 wood(0.78, 0.62, 0.42), drawer_color(0.93, 0.8, 0.6), handle_color(0.15, 0.15, 0.18);
        material(world_.add_collider(cabinet_, -1, boxes(carcass, btTransform::getIdentity()), cabinet_group,
                                     robot_group | prop_group),
                 wood);
        std::vector<piece> drawer = {
            {{0.2460, -0.3818, -0.0643}, {0.2732, 0.3818, 0.0645}},   // front panel
            {{-0.2599, -0.3531, -0.0452}, {-0.2453, 0.3532, 0.0455}}, // back wall
            {{-0.2532, -0.3534, -0.0467}, {0.2542, -0.3386, 0.0470}}, // side walls
            {{-0.2532, 0.3386, -0.0467}, {0.2542, 0.3534, 0.0470}},
            {{-0.2532, -0.3444, -0.0452}, {0.2542, 0.3446, -0.04036}}, // floor (top face at -0.04036)
        };
        auto* drawer_shape = boxes(drawer, btTransform::getIdentity());
        drawer_shape->addChildShape(btTransform(btQuaternion::getIdentity(), 0.5 * (handle_lo + handle_hi)), box(handle_lo, handle_hi));
        material(world_.add_collider(cabinet_, 0, drawer_shape, cabinet_group, robot_group | prop_group), drawer_color);
        (void)handle_color;
        world_.add_constraint(std::make_unique<btMultiBodyJointLimitConstraint>(cabinet_, 0, drawer_lower, drawer_upper));
        // The drawer's damping: the implicit drive row with zero stiffness.
        world_.add_constraint(std::make_unique<implicit_pd_drive>(cabinet_, 0, 0.0, cfg_.drawer_damping, 1e9));

        // --- 16 boxes in the top drawer, a 4 x 4 grid 9 cm apart, bottoms 0.4 mm above its floor.
        const double prop_mass = prop_density * prop_size * prop_size * prop_size;
        const double prop_i = prop_mass * prop_size * prop_size / 6;
        auto* prop_shape = box(btVector3(-0.04, -0.04, -0.04), btVector3(0.04, 0.04, 0.04));
        const btVector3 prop_colors[4] = {{0.85, 0.25, 0.2}, {0.25, 0.6, 0.3}, {0.25, 0.4, 0.85}, {0.9, 0.75, 0.2}};
        for (int i = 0; i < cfg_.num_props; ++i) {
            btMultiBody* p = world_.add(std::make_unique<btMultiBody>(0, prop_mass, btVector3(prop_i, prop_i, prop_i), false, false));
            p->finalizeMultiDof();
            p->setLinearDamping(0);
            p->setAngularDamping(0);
            p->setMaxCoordinateVelocity(1e3);
            p->setCanSleep(false);
            material(world_.add_collider(p, -1, prop_shape, prop_group, robot_group | cabinet_group | prop_group | ground_group | base_group),
                     prop_colors[i % 4]);
            props_.push_back(p);
        }
        // --- the ground (add_ground), for the props and the arm
        auto* ground = world_.own(std::make_unique<btStaticPlaneShape>(btVector3(0, 0, 1), 0.0));
        btRigidBody* g = world_.add_static(ground, btTransform::getIdentity(), ground_group, prop_group | robot_group);
        g->setFriction(cfg_.friction);
        g->setRestitution(cfg_.restitution);

        auto& info = world_.dynamics().getSolverInfo();
        info.m_solverMode |= SOLVER_USE_2_FRICTION_DIRECTIONS;
        info.m_solverMode |= SOLVER_USE_ARTICULATED_WARMSTARTING;
        info.m_articulatedWarmstartingFactor = 1.0;
        info.m_splitImpulse = false;
        rng g0(0);
        reset(g0);
    }

    void reset_props() {
        static constexpr double offsets[4] = {-0.135, -0.045, 0.045, 0.135};
        for (int i = 0; i < num_props(); ++i) {
            btMultiBody* p = props_[static_cast<std::size_t>(i)];
            p->setBasePos(btVector3(drawer_joint_x + offsets[i / 4], offsets[i % 4], cabinet_z + drawer_joint_z));
            p->setWorldToBaseRot(btQuaternion::getIdentity());
            p->setBaseVel(btVector3(0, 0, 0));
            p->setBaseOmega(btVector3(0, 0, 0));
            p->clearForcesAndTorques();
        }
    }
    config cfg_;
    bullet_world world_;
    btMultiBody* robot_ = nullptr;
    btMultiBody* cabinet_ = nullptr;
    std::vector<btMultiBody*> props_;
    std::array<implicit_pd_drive*, num_dofs> drives_{};
    std::array<btVector3, num_dofs + 1> com_{}; ///< COM in each robot link's URDF frame (0: link0)
    std::vector<progress_point> trace_, last_trace_;
    bool blown_up_ = false;
};

} // namespace elemental::tasks
