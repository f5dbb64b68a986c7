#pragma once
/// \file
/// Ant, after IsaacGymEnvs' `tasks/ant.py`, `cfg/task/Ant.yaml` and `assets/mjcf/nv_ant.xml`
/// (reference/isaacgym_tasks.md), with the ELEMENTAL paper's three generalisation variants
/// (Sec. "Generalization Results") as configuration.
///
/// A torso (sphere r 0.25 with four short capsule "aux" arms) carries four legs of two capsule
/// links each (r 0.08; thigh 0.28 m, shin 0.57 m, along the diagonals), 8 revolute joints with
/// limits: hips about z in [-40, 40] deg, ankles in [30, 100] deg (legs 1, 4) or [-100, -30] deg
/// (legs 2, 3), axes as nv_ant.xml. Torque = action x 15 (gear) x power_scale, control at 1/60 s
/// with 2 physics substeps, 1000-step episodes. Observation (60, IsaacGym's order): torso height;
/// torso-frame linear velocity; torso-frame angular velocity (unscaled); yaw, roll (both wrapped to
/// [0, 2pi) as IsaacGym's get_euler_xyz), angle to target; up and heading projections; joint
/// positions scaled to [-1, 1] between their limits; joint velocities x 0.2; four foot
/// force/torque readings x 0.1 (6 each); the actions just applied. Reward, as compute_ant_reward:
///   progress + 0.5 alive + 0.1 [up_proj > 0.93] + heading (0.5 if heading_proj > 0.8 else
///   0.5 heading_proj / 0.8) - 0.005 sum a^2 - 0.05 sum |a * obs[20:28]| - 0.1 #(obs[12:20] > 0.99),
/// replaced by the death cost -2 when the torso is below 0.31 m (which also ends the episode).
/// progress = potential - previous potential with potential = -|target - torso|_xy / dt: about the
/// speed towards the target (1000, 0) in m/s. Success = mean progress (a per-step signal).
///
/// Variants (config key `variant`, which only changes the defaults of the keys it names; an
/// explicit key still wins):
///   - `reversed_obs`: `reverse_observations = true`, obs'[i] = obs[59 - i]; the layout, the
///     observation source shown to the VLM and the reward all follow.
///   - `low_gravity`: `gravity_z = -5.0` (the paper: "reduced from 9.81 to 5.00").
///   - `backward`: `target_x = -1000`: the target lies behind the ant, so progress, heading and
///     angle-to-target are measured towards -x and the task text says "backward".
///
/// Where ours differs from IsaacGym's, and why:
/// - Physics is a Featherstone btMultiBody (floating torso, 8 revolute links) on a static plane
///   instead of PhysX's reduced-coordinate articulation; joint limits are constraint rows (see
///   below); self-collision is off (IsaacGym's ant is created with a filter that disables it
///   too). Masses and inertias follow nv_ant.xml (density 5, inertia from
///   the capsule and sphere geometry: 0.49 kg torso, 0.04 kg thighs, 0.07 kg shins).
/// - The torso's collider is its sphere only (the aux capsules have mass and inertia but no
///   collider: they sit inside the sphere's footprint, and a torso that touches the ground is
///   below the 0.31 m termination height anyway). This keeps contact work to 9 cheap convex-plane
///   pairs.
/// - nv_ant.xml's joint damping 0.1 is applied as an explicit torque -0.1 qdot each substep
///   (Bullet's multibody has no joint damping in its articulated-body step). Its armature
///   (rotor inertia on each joint) has no Bullet counterpart either; we add it to the link's
///   inertia about the joint axis, which is exact for that joint's own diagonal term and slightly
///   stiffens the body's rotation about the same axis. We use 0.05 kg m^2 instead of nv_ant's
///   0.01: with 0.01 the 0.07 kg shins reach 60-80 rad/s (0.6 rad per 1/120 s substep), where
///   Bullet's explicit integration no longer conserves momentum (a flailing ant "swims" through
///   the air: metres of centre-of-mass drift in 2 s of zero gravity) and bang-bang actions blow
///   the model up in 1 of 4 episodes. At 0.05 joint speeds stay below ~60 rad/s and 64 episodes
///   of held bang-bang actions run clean (the ant still jumps 2-3 m: nv_ant's 15 N m on a 0.9 kg
///   body is that strong).
/// - Joint limits are a speculative version of btMultiBodyJointLimitConstraint
///   (`speculative_joint_limit`, sim/bullet_world.hpp; Bullet's own lets fast joints overshoot by a substep's
///   travel and never corrects deep violations), and the links' explicit gyroscopic term is off
///   (on thin light capsules spun in the air it gains energy until the model explodes). PhysX bounds
///   such speeds itself (IsaacGym's AssetOptions.max_angular_velocity, 64 rad/s by default). What still goes wrong (a joint 0.3 rad past a limit or faster than
///   `max_joint_speed` = 100 rad/s) is reported as a physics blow-up: `evaluate` returns a
///   non-finite reward, which vec_env counts, ends with a neutral reward and resets.
/// - Foot sensors: IsaacGym's force sensors sit at the origin of each foot body (the knee) and
///   report the net force on that body. Bullet's multibody has no F/T sensor, so we report the
///   ground contact force on each shin, averaged over the control step (sum of normal and both
///   friction impulses of its contact points over the substeps / control dt), in world axes, and
///   its torque about the knee (the shin's joint pivot), also in world axes. A shin in the air
///   reads zero, a loaded one about its share of the ~9 N body weight (x 0.1 in the observation).
/// - Friction 1.0 on ground and links (Ant.yaml's plane friction; Bullet multiplies the two), two
///   friction directions per contact (Bullet's multibody default has one, which lets feet slide
///   freely sideways), restitution 0, 10 solver iterations (more do not change the numbers above).
#include <elemental/sim/bullet_world.hpp>
#include <elemental/sim/source_cut.hpp>
#include <elemental/sim/task_spec.hpp>
#include <elemental/util/config.hpp>
#include <elemental/util/rng.hpp>

#include <BulletDynamics/Featherstone/btMultiBodyJointLimitConstraint.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>
#include <string_view>

namespace elemental::tasks {

/// Every constant of the task, with the reference value (Ant.yaml, nv_ant.xml) as default.
struct ant_config {
    std::string variant = "original";  ///< original | reversed_obs | low_gravity | backward
    bool reverse_observations = false; ///< obs'[i] = obs[obs_dim - 1 - i] (variant reversed_obs)
    double target_x = 1000.0;          ///< walk target (IsaacGym: (1000, 0, 0); backward: -1000)
    double target_y = 0.0;
    int max_episode_length = 1000; ///< control steps
    double control_dt = 1.0 / 60.0;
    int substeps = 2;
    double gear = 15.0;       ///< N m per unit action (nv_ant.xml motor gear)
    double power_scale = 1.0; ///< Ant.yaml powerScale
    // reward (Ant.yaml)
    double heading_weight = 0.5;
    double up_weight = 0.1;
    double alive_reward = 0.5;
    double actions_cost = 0.005;
    double energy_cost = 0.05;
    double joints_at_limit_cost = 0.1;
    double death_cost = -2.0;
    double termination_height = 0.31;
    double dof_velocity_scale = 0.2;
    double contact_force_scale = 0.1;
    // reset
    double start_height = 0.44;   ///< torso z at reset
    double init_pos_noise = 0.2;  ///< dof positions: clamp(initial + U(-r, r)) into the limits
    double init_vel_noise = 0.1;  ///< dof velocities ~ U(-r, r)
    // model
    double density = 5.0;        ///< kg/m^3 of every geom (nv_ant.xml)
    double joint_damping = 0.1;  ///< N m s/rad
    double armature = 0.05;      ///< kg m^2 added about each joint axis (nv_ant.xml: 0.01, see the file comment)
    double friction = 1.0;       ///< of the ground and of every link (Bullet multiplies them)
    /// Joint-limit rows set up with one articulated-body pass instead of Bullet's two (the same
    /// numbers; sim/bullet_world.hpp's speculative_joint_limit). false: Bullet's fillMultiBodyConstraint.
    bool lean_limit_rows = true;
    /// Collision detection without Bullet's broadphase after the first step (every Ant collider
    /// meets only the ground plane; sim/bullet_world.hpp's lean_collision_world): the same
    /// numbers. false: every step runs the bounding-box update and the overlap search.
    bool lean_collision = true;
    double max_joint_speed = 100.0; ///< rad/s; faster (or 0.3 rad past a limit) is a physics blow-up
    bullet_settings physics{};

    static ant_config from_json(const json& j) {
        ant_config c;
        config_reader r(j, "task");
        c.variant = r.string("variant", c.variant, {"original", "reversed_obs", "low_gravity", "backward"});
        // A variant changes defaults only; explicit keys below still override them.
        if (c.variant == "reversed_obs") c.reverse_observations = true;
        if (c.variant == "low_gravity") c.physics.gravity_z = -5.0;
        if (c.variant == "backward") c.target_x = -1000.0;
        c.reverse_observations = r.boolean("reverse_observations", c.reverse_observations);
        c.target_x = r.number("target_x", c.target_x, -1e6, 1e6);
        c.target_y = r.number("target_y", c.target_y, -1e6, 1e6);
        c.max_episode_length = r.number("max_episode_length", c.max_episode_length, 2, 1000000);
        c.control_dt = r.number("control_dt", c.control_dt, 1e-4, 1.0);
        c.substeps = r.number("substeps", c.substeps, 1, 100);
        c.gear = r.number("gear", c.gear, 0.0, 1e4);
        c.power_scale = r.number("power_scale", c.power_scale, 0.0, 100.0);
        c.heading_weight = r.number("heading_weight", c.heading_weight, -1e3, 1e3);
        c.up_weight = r.number("up_weight", c.up_weight, -1e3, 1e3);
        c.alive_reward = r.number("alive_reward", c.alive_reward, -1e3, 1e3);
        c.actions_cost = r.number("actions_cost", c.actions_cost, 0.0, 1e3);
        c.energy_cost = r.number("energy_cost", c.energy_cost, 0.0, 1e3);
        c.joints_at_limit_cost = r.number("joints_at_limit_cost", c.joints_at_limit_cost, 0.0, 1e3);
        c.death_cost = r.number("death_cost", c.death_cost, -1e4, 1e4);
        c.termination_height = r.number("termination_height", c.termination_height, 0.0, 10.0);
        c.dof_velocity_scale = r.number("dof_velocity_scale", c.dof_velocity_scale, 0.0, 100.0);
        c.contact_force_scale = r.number("contact_force_scale", c.contact_force_scale, 0.0, 100.0);
        c.start_height = r.number("start_height", c.start_height, 0.1, 10.0);
        c.init_pos_noise = r.number("init_pos_noise", c.init_pos_noise, 0.0, 3.0);
        c.init_vel_noise = r.number("init_vel_noise", c.init_vel_noise, 0.0, 100.0);
        c.density = r.number("density", c.density, 0.01, 1e5);
        c.joint_damping = r.number("joint_damping", c.joint_damping, 0.0, 1e3);
        c.armature = r.number("armature", c.armature, 0.0, 10.0);
        c.max_joint_speed = r.number("max_joint_speed", c.max_joint_speed, 1.0, 1e4);
        c.friction = r.number("friction", c.friction, 0.0, 10.0);
        c.lean_limit_rows = r.boolean("lean_limit_rows", c.lean_limit_rows);
        c.lean_collision = r.boolean("lean_collision", c.lean_collision);
        c.physics.gravity_z = r.number("gravity_z", c.physics.gravity_z, -100.0, 100.0);
        c.physics.solver_iterations = r.number("solver_iterations", c.physics.solver_iterations, 1, 1000);
        c.physics.sparse_solve = r.boolean("sparse_solve", c.physics.sparse_solve);
        c.physics.residual_threshold = r.number("solver_residual_threshold", c.physics.residual_threshold, 0.0, 1.0);
        r.finish();
        if (c.target_x * c.target_x + c.target_y * c.target_y < 1.0)
            throw config_error("elemental.config.range", "task.target_x, task.target_y = " + std::to_string(c.target_x) +
                                                             ", " + std::to_string(c.target_y) +
                                                             " must lie at least 1 m from the start");
        return c;
    }
};

/// One Ant world (the `World` of `vec_env`).
class ant {
public:
    using config = ant_config;
    static constexpr int obs_dim = 60;
    static constexpr int act_dim = 8;
    static constexpr int num_legs = 4;

    static task_spec make_spec(const config& c) {
        task_spec s;
        s.name = "ant";
        s.description = c.target_x < 0 ? "to make the ant run backward as fast as possible"
                                        : "to make the ant run forward as fast as possible";
        s.obs_dim = obs_dim;
        s.act_dim = act_dim;
        s.max_episode_length = c.max_episode_length;
        s.control_dt = c.control_dt;
        s.substeps = c.substeps;
        const char* joints = "order hip_1, ankle_1, hip_2, ankle_2, hip_3, ankle_3, hip_4, ankle_4 "
                             "(legs at torso-frame (+x,+y), (-x,+y), (-x,-y), (+x,-y); x is forward)";
        s.layout = {
            {"torso_height", 0, 1, "torso z (m); the episode fails below " + spec_number(c.termination_height),
             c.termination_height},
            {"torso_linear_velocity", 1, 4, "torso velocity in the torso frame (m/s), x forward, y left, z up"},
            {"torso_angular_velocity", 4, 7, "torso angular velocity in the torso frame (rad/s)"},
            {"yaw", 7, 8, "torso yaw (rad) wrapped to [0, 2pi)"},
            {"roll", 8, 9, "torso roll (rad) wrapped to [0, 2pi)"},
            {"angle_to_target", 9, 10, "atan2(target_z - z, target_x - x) - yaw (rad)"},
            {"up_projection", 10, 11, "z component of the torso's up axis (1 = upright)"},
            {"heading_projection", 11, 12,
             "cosine between the torso's forward axis and the horizontal direction to the target"},
            {"joint_positions", 12, 20, std::string("joint angles scaled to [-1, 1] between their limits, ") + joints},
            {"joint_velocities", 20, 28, std::string("joint velocities (rad/s) x 0.2, ") + joints},
            {"foot_forces", 28, 52,
             "per foot (legs 1-4 as the joints): ground contact force (N, world x y z) then "
             "its torque about the knee (N m, world x y z), all x 0.1"},
            {"previous_actions", 52, 60, std::string("the actions (torque / 15 N m) just applied, ") + joints},
        };
        if (c.reverse_observations) {
            for (auto& f : s.layout) {
                const int b = obs_dim - f.end, e = obs_dim - f.begin;
                f.begin = b;
                f.end = e;
                if (e - b > 1) f.meaning = "elements in reverse order: " + f.meaning;
            }
            std::reverse(s.layout.begin(), s.layout.end());
            // The generalisation test is whether the model reads the reversal from the code.
            s.layout_withheld = "variant reversed_obs permutes the observation; the observation code the model reads shows it";
        }
        s.success = success_kind::mean_per_step;
        s.success_name = c.target_x < 0 ? "mean progress (backward speed, m/s)" : "mean progress (forward speed, m/s)";
        s.visual = visual_demo_kind::superimposed;
        return s;
    }

    static std::string_view observation_source() {
        static const std::string src = cut_marked_source(__FILE__);
        return src;
    }
    /// The observation code as `c` runs it: the reversal flag folded into the last line, so that
    /// under reversed_obs the model reads `obs_buf[i] = o[59 - i]` (the paper's variant edits the
    /// code the model sees) and nothing else names the reversed indices.
    static std::string observation_source(const config& c) {
        std::string s(observation_source());
        const std::string flag = "cfg_.reverse_observations ? o[59 - i] : o[i]";
        if (const auto at = s.find(flag); at != std::string::npos) s.replace(at, flag.size(), c.reverse_observations ? "o[59 - i]" : "o[i]");
        return s;
    }

    ant(const config& c, const task_spec&) : cfg_(c), world_(c.physics) { build(); }

    void reset(rng& g) {
        body_->setBasePos(btVector3(0, 0, cfg_.start_height));
        body_->setWorldToBaseRot(btQuaternion::getIdentity());
        body_->setBaseVel(btVector3(0, 0, 0));
        body_->setBaseOmega(btVector3(0, 0, 0));
        const auto p = static_cast<float>(cfg_.init_pos_noise), v = static_cast<float>(cfg_.init_vel_noise);
        for (int j = 0; j < act_dim; ++j) {
            // IsaacGym's initial dof position is 0 clamped into the limits (ankles start at +-30 deg).
            const double init = std::clamp(0.0, lower_[j], upper_[j]);
            body_->setJointPos(j, std::clamp(init + uniform(g, -p, p), lower_[j], upper_[j]));
        }
        for (int j = 0; j < act_dim; ++j) body_->setJointVel(j, uniform(g, -v, v));
        body_->clearForcesAndTorques();
        sync_transforms();
        world_.clear_contacts(); // a new episode inherits no contact point or warm start
        actions_.fill(0.0f);
        foot_ft_.fill(0.0);
        blown_up_ = false;
        potential_ = prev_potential_ = -horizontal_distance_to_target() / cfg_.control_dt;
    }

    void step(const float* action) {
        for (int j = 0; j < act_dim; ++j) actions_[j] = action[j];
        std::array<double, num_legs * 6> impulse{};
        const double h = cfg_.control_dt / cfg_.substeps;
        for (int k = 0; k < cfg_.substeps; ++k) {
            body_->clearForcesAndTorques();
            for (int j = 0; j < act_dim; ++j)
                body_->addJointTorque(j, static_cast<double>(action[j]) * cfg_.gear * cfg_.power_scale -
                                             cfg_.joint_damping * body_->getJointVel(j));
            world_.step(h);
            accumulate_foot_impulses(impulse);
        }
        for (int i = 0; i < num_legs * 6; ++i) foot_ft_[i] = impulse[i] / cfg_.control_dt;
        blown_up_ = false;
        for (int j = 0; j < act_dim; ++j) {
            const double q = body_->getJointPos(j);
            blown_up_ = blown_up_ || !(std::abs(body_->getJointVel(j)) <= cfg_.max_joint_speed) ||
                        !(q >= lower_[j] - 0.3 && q <= upper_[j] + 0.3);
        }
        prev_potential_ = potential_;
        potential_ = -horizontal_distance_to_target() / cfg_.control_dt;
    }

    // <elemental:observation>
    // IsaacGym's compute_ant_observations. The torso frame: x forward, y left, z up; the target is
    // (target_x, target_y) on the ground (1000, 0 unless the task says otherwise).
    void observe(float* obs_buf) const {
        const btVector3 pos = body_->getBasePos();
        const btQuaternion world_to_torso = body_->getWorldToBaseRot();
        const btQuaternion q = world_to_torso.inverse(); // torso orientation (x, y, z, w)
        const btMatrix3x3 R(q);
        const btVector3 vel_loc = quatRotate(world_to_torso, body_->getBaseVel());
        const btVector3 angvel_loc = quatRotate(world_to_torso, body_->getBaseOmega());
        // get_euler_xyz, each angle wrapped to [0, 2pi)
        const double two_pi = 2.0 * M_PI;
        auto wrap = [two_pi](double a) { a = std::fmod(a, two_pi); return a < 0 ? a + two_pi : a; };
        const double roll = wrap(std::atan2(2.0 * (q.w() * q.x() + q.y() * q.z()),
                                            q.w() * q.w() - q.x() * q.x() - q.y() * q.y() + q.z() * q.z()));
        const double yaw = wrap(std::atan2(2.0 * (q.w() * q.z() + q.x() * q.y()),
                                           q.w() * q.w() + q.x() * q.x() - q.y() * q.y() - q.z() * q.z()));
        // As IsaacGym writes it, the walk-target angle uses the target's z (0), not its y.
        const double angle_to_target = std::atan2(0.0 - pos.z(), cfg_.target_x - pos.x()) - yaw;
        const btVector3 up_vec = R.getColumn(2), heading_vec = R.getColumn(0);
        btVector3 to_target(cfg_.target_x - pos.x(), cfg_.target_y - pos.y(), 0.0);
        to_target.normalize();

        float o[60];
        o[0] = static_cast<float>(pos.z());
        for (int k = 0; k < 3; ++k) o[1 + k] = static_cast<float>(vel_loc[k]);
        for (int k = 0; k < 3; ++k) o[4 + k] = static_cast<float>(angvel_loc[k]);
        o[7] = static_cast<float>(yaw);
        o[8] = static_cast<float>(roll);
        o[9] = static_cast<float>(angle_to_target);
        o[10] = static_cast<float>(up_vec.z());               // up_proj
        o[11] = static_cast<float>(heading_vec.dot(to_target)); // heading_proj
        for (int j = 0; j < 8; ++j) {
            // unscale(x, lower, upper) = (2x - upper - lower) / (upper - lower)
            o[12 + j] = static_cast<float>((2.0 * body_->getJointPos(j) - upper_[j] - lower_[j]) / (upper_[j] - lower_[j]));
            o[20 + j] = static_cast<float>(body_->getJointVel(j) * cfg_.dof_velocity_scale);
        }
        // 4 feet x (force x y z, torque x y z)
        for (int k = 0; k < 24; ++k) o[28 + k] = static_cast<float>(foot_ft_[k] * cfg_.contact_force_scale);
        for (int j = 0; j < 8; ++j) o[52 + j] = actions_[j];

        for (int i = 0; i < 60; ++i) obs_buf[i] = cfg_.reverse_observations ? o[59 - i] : o[i];
    }
    // </elemental:observation>

    /// Ground-truth reward of reaching `obs` (IsaacGym's compute_ant_reward); `success` is this
    /// step's progress (about the speed towards the target, m/s). Returns true when the torso fell.
    bool evaluate(const float* obs, const float* action, float& reward, float& success) const {
        if (blown_up_) {
            // vec_env's blow-up channel: a non-finite reward is counted, ends the episode with a
            // neutral reward and resets the world, so no policy is paid for broken physics.
            reward = success = std::numeric_limits<float>::quiet_NaN();
            return true;
        }
        float normal[obs_dim];
        const float* o = obs;
        if (cfg_.reverse_observations) {
            for (int i = 0; i < obs_dim; ++i) normal[i] = obs[obs_dim - 1 - i];
            o = normal;
        }
        const double progress = potential_ - prev_potential_;
        const terms t = reward_terms(o, action, progress);
        const bool fell = o[0] < cfg_.termination_height;
        reward = static_cast<float>(fell ? cfg_.death_cost : t.total);
        success = static_cast<float>(progress);
        return fell;
    }

    /// The reward's terms on a normal-order observation, for tests and reports.
    struct terms {
        double progress, alive, up, heading, actions_cost, electricity_cost, dof_at_limit, total;
    };
    [[nodiscard]] terms reward_terms(const float* o, const float* action, double progress) const {
        terms t{};
        t.progress = progress;
        t.alive = cfg_.alive_reward;
        t.heading = o[11] > 0.8f ? cfg_.heading_weight : cfg_.heading_weight * o[11] / 0.8;
        t.up = o[10] > 0.93f ? cfg_.up_weight : 0.0;
        for (int j = 0; j < act_dim; ++j) {
            t.actions_cost += static_cast<double>(action[j]) * action[j];
            t.electricity_cost += std::abs(static_cast<double>(action[j]) * o[20 + j]);
            t.dof_at_limit += o[12 + j] > 0.99f ? 1.0 : 0.0;
        }
        t.total = t.progress + t.alive + t.up + t.heading - cfg_.actions_cost * t.actions_cost -
                  cfg_.energy_cost * t.electricity_cost - cfg_.joints_at_limit_cost * t.dof_at_limit;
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
    static constexpr double torso_radius = 0.25, limb_radius = 0.08;
    static constexpr double hip_offset = 0.2;                    ///< hips at (+-0.2, +-0.2, 0)
    static constexpr double thigh_length = 0.28284271247461906;  ///< |(0.2, 0.2)|
    static constexpr double shin_length = 0.56568542494923812;   ///< |(0.4, 0.4)|
    static constexpr int ground_group = 1, ant_group = 2;

    /// Mass and principal inertia (about the axis, about a perpendicular) of a capsule of
    /// cylinder length `len`, as MuJoCo's inertiafromgeom computes them.
    struct capsule_inertia {
        double mass, axial, perpendicular;
    };
    static capsule_inertia capsule(double density, double r, double len) {
        const double mc = density * M_PI * r * r * len, ms = density * 4.0 / 3.0 * M_PI * r * r * r;
        return {mc + ms, mc * r * r / 2 + ms * 2 * r * r / 5,
                mc * (len * len / 12 + r * r / 4) + ms * (2 * r * r / 5 + len * len / 4 + 3 * len * r / 8)};
    }

    double horizontal_distance_to_target() const {
        const btVector3 p = body_->getBasePos();
        return std::hypot(cfg_.target_x - p.x(), cfg_.target_y - p.y());
    }

    void build() {
        const double rho = cfg_.density;
        // Torso: sphere plus four aux capsules from the centre to the hips, symmetric, so the
        // centre of mass is the sphere's centre and the inertia is diagonal in the torso frame.
        const double ms = rho * 4.0 / 3.0 * M_PI * std::pow(torso_radius, 3);
        const capsule_inertia aux = capsule(rho, limb_radius, thigh_length);
        double torso_mass = ms + 4 * aux.mass;
        // Each aux capsule along a diagonal: in-plane inertia averages axial and perpendicular,
        // plus the parallel-axis term of its centre at distance thigh_length / 2.
        const double d2 = thigh_length * thigh_length / 4;
        const double ixx = 2.0 / 5.0 * ms * torso_radius * torso_radius +
                           4 * (0.5 * (aux.axial + aux.perpendicular) + aux.mass * d2 / 2);
        const double izz = 2.0 / 5.0 * ms * torso_radius * torso_radius + 4 * (aux.perpendicular + aux.mass * d2);
        body_ = world_.add(std::make_unique<btMultiBody>(2 * num_legs, torso_mass, btVector3(ixx, ixx, izz), false, false));

        const capsule_inertia thigh = capsule(rho, limb_radius, thigh_length);
        const capsule_inertia shin = capsule(rho, limb_radius, shin_length);
        // Legs in IsaacGym's dof order: front-left (+,+), front-right (-,+), back-left (-,-), back-right (+,-).
        const int sx[num_legs] = {1, -1, -1, 1}, sy[num_legs] = {1, 1, -1, -1};
        const double deg = M_PI / 180.0;
        for (int leg = 0; leg < num_legs; ++leg) {
            const int hip = 2 * leg, ankle = 2 * leg + 1;
            // Link frames are yawed along the leg's diagonal, so each capsule lies on its local x
            // and its inertia is diagonal there.
            const double psi = std::atan2(sy[leg], sx[leg]);
            const btQuaternion parent_to_leg(btVector3(0, 0, 1), -psi);
            body_->setupRevolute(hip, thigh.mass,
                                 btVector3(thigh.axial, thigh.perpendicular, thigh.perpendicular + cfg_.armature), -1,
                                 parent_to_leg, btVector3(0, 0, 1),
                                 btVector3(sx[leg] * hip_offset, sy[leg] * hip_offset, 0),
                                 btVector3(thigh_length / 2, 0, 0), true);
            // nv_ant's ankle axes (-1,1,0) / (1,1,0) are +y of the leg frame for legs 1 and 4 and
            // -y for legs 2 and 3; positive angles lower legs 1 and 4, negative ones legs 2 and 3.
            const double axis_sign = (leg == 0 || leg == 3) ? 1.0 : -1.0;
            body_->setupRevolute(ankle, shin.mass,
                                 btVector3(shin.axial, shin.perpendicular + cfg_.armature, shin.perpendicular), hip,
                                 btQuaternion::getIdentity(), btVector3(0, axis_sign, 0),
                                 btVector3(thigh_length / 2, 0, 0), btVector3(shin_length / 2, 0, 0), true);
            lower_[hip] = -40 * deg;
            upper_[hip] = 40 * deg;
            lower_[ankle] = axis_sign > 0 ? 30 * deg : -100 * deg;
            upper_[ankle] = axis_sign > 0 ? 100 * deg : -30 * deg;
        }
        body_->finalizeMultiDof();
        body_->setLinearDamping(0);
        body_->setAngularDamping(0);
        body_->setMaxCoordinateVelocity(1e3);
        body_->setCanSleep(false);
        body_->setHasSelfCollision(false);
        // Bullet integrates the links' gyroscopic torque w x Iw explicitly; on these thin,
        // light capsules spun by 15 N m in the air it gains energy until the model explodes.
        body_->setUseGyroTerm(false);
        for (int j = 0; j < act_dim; ++j)
            world_.add_constraint(
                std::make_unique<speculative_joint_limit>(body_, j, lower_[j], upper_[j], cfg_.lean_limit_rows));

        auto* torso_shape = world_.own(std::make_unique<btSphereShape>(torso_radius));
        auto* thigh_shape = world_.own(std::make_unique<btCapsuleShapeX>(limb_radius, thigh_length));
        auto* shin_shape = world_.own(std::make_unique<btCapsuleShapeX>(limb_radius, shin_length));
        auto collide = [&](int link, btCollisionShape* shape) {
            auto* c = world_.add_collider(body_, link, shape, ant_group, ground_group);
            c->setFriction(cfg_.friction);
            c->setRestitution(0);
            return c;
        };
        collide(-1, torso_shape);
        for (int leg = 0; leg < num_legs; ++leg) {
            collide(2 * leg, thigh_shape);
            shins_[leg] = collide(2 * leg + 1, shin_shape);
        }
        auto* plane = world_.own(std::make_unique<btStaticPlaneShape>(btVector3(0, 0, 1), 0.0));
        btTransform at;
        at.setIdentity();
        ground_ = world_.add_static(plane, at, ground_group, ant_group);
        ground_->setFriction(cfg_.friction);
        ground_->setRestitution(0);

        auto& info = world_.dynamics().getSolverInfo();
        info.m_solverMode |= SOLVER_USE_2_FRICTION_DIRECTIONS;
        world_.set_lean_collision(cfg_.lean_collision);
        sync_transforms();
    }

    /// Adds each shin's ground contact impulse (world frame) and its moment about the knee.
    void accumulate_foot_impulses(std::array<double, num_legs * 6>& acc) {
        auto* disp = world_.dynamics().getDispatcher();
        for (int m = 0; m < disp->getNumManifolds(); ++m) {
            const btPersistentManifold* man = disp->getManifoldByIndexInternal(m);
            for (int leg = 0; leg < num_legs; ++leg) {
                const bool on_a = man->getBody0() == shins_[leg], on_b = man->getBody1() == shins_[leg];
                if (!on_a && !on_b) continue;
                const btTransform& tf = shins_[leg]->getWorldTransform();
                const btVector3 knee = tf * btVector3(-shin_length / 2, 0, 0);
                for (int p = 0; p < man->getNumContacts(); ++p) {
                    const btManifoldPoint& cp = man->getContactPoint(p);
                    // The solver applies +impulse along the normal (pointing from B to A) to body A.
                    btVector3 J = cp.m_normalWorldOnB * cp.m_appliedImpulse +
                                  cp.m_lateralFrictionDir1 * cp.m_appliedImpulseLateral1 +
                                  cp.m_lateralFrictionDir2 * cp.m_appliedImpulseLateral2;
                    if (on_b) J = -J;
                    const btVector3 at = on_a ? cp.getPositionWorldOnA() : cp.getPositionWorldOnB();
                    const btVector3 tau = (at - knee).cross(J);
                    for (int k = 0; k < 3; ++k) {
                        acc[static_cast<std::size_t>(6 * leg + k)] += J[k];
                        acc[static_cast<std::size_t>(6 * leg + 3 + k)] += tau[k];
                    }
                }
            }
        }
    }

    config cfg_;
    bullet_world world_;
    btMultiBody* body_ = nullptr;
    btRigidBody* ground_ = nullptr;
    std::array<const btCollisionObject*, num_legs> shins_{};
    std::array<double, act_dim> lower_{}, upper_{};
    std::array<float, act_dim> actions_{};
    std::array<double, num_legs * 6> foot_ft_{};
    double potential_ = 0, prev_potential_ = 0;
    bool blown_up_ = false;
};

} // namespace elemental::tasks
