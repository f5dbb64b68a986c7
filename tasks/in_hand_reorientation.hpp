#pragma once
/// \file
/// What IsaacGymEnvs' in-hand reorientation tasks (allegro_hand.py, shadow_hand.py) share, for
/// tasks/allegro_hand and tasks/shadow_hand: compute_hand_reward's terms, the randomize_rotation
/// sampler of goal orientations, the keyframes chosen from an episode's goal progress, and the
/// episode's goal bookkeeping (goal_episode).
#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <LinearMath/btQuaternion.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace elemental::tasks::in_hand {

/// compute_hand_reward's terms on one observation and action.
struct reward_terms {
    double goal_dist = 0, rot_dist = 0, dist_rew = 0, rot_rew = 0, action_penalty = 0, total = 0;
    bool goal_reached = false, fell = false;
};

/// compute_hand_reward: -dist_reward_scale |obj - goal| + rot_reward_scale / (rot_dist + rot_eps)
/// + action_penalty_scale sum a^2, + reach_goal_bonus when rot_dist <= tolerance, + fall_penalty
/// when |obj - goal| >= fall_distance; rot_dist = 2 asin(min(|q_diff.xyz|, 1)). `object_pos` and
/// `goal_pos` point at 3 floats, `quat_diff` at quat(obj) conj(quat(goal)) (x, y, z, w). Config
/// carries the task's constants under the reference's names.
template <class Config>
[[nodiscard]] reward_terms compute_hand_reward(const Config& c, double tolerance, const float* object_pos, const float* goal_pos,
                                               const float* quat_diff, const float* action, int act_dim) {
    reward_terms t;
    const double dx = object_pos[0] - goal_pos[0], dy = object_pos[1] - goal_pos[1], dz = object_pos[2] - goal_pos[2];
    t.goal_dist = std::sqrt(dx * dx + dy * dy + dz * dz);
    const double qx = quat_diff[0], qy = quat_diff[1], qz = quat_diff[2];
    t.rot_dist = 2.0 * std::asin(std::min(std::sqrt(qx * qx + qy * qy + qz * qz), 1.0));
    t.dist_rew = t.goal_dist * c.dist_reward_scale;
    t.rot_rew = 1.0 / (std::abs(t.rot_dist) + c.rot_eps) * c.rot_reward_scale;
    for (int j = 0; j < act_dim; ++j) t.action_penalty += static_cast<double>(action[j]) * action[j];
    t.total = t.dist_rew + t.rot_rew + t.action_penalty * c.action_penalty_scale;
    t.goal_reached = std::abs(t.rot_dist) <= tolerance;
    if (t.goal_reached) t.total += c.reach_goal_bonus;
    t.fell = t.goal_dist >= c.fall_distance;
    if (t.fell) t.total += c.fall_penalty;
    return t;
}

/// randomize_rotation(r0, r1) = quat_from_angle_axis(r0 pi, x) * quat_from_angle_axis(r1 pi, y).
inline btQuaternion randomize_rotation(double r0, double r1) {
    constexpr double pi = 3.14159265358979323846;
    return btQuaternion(btVector3(1, 0, 0), r0 * pi) * btQuaternion(btVector3(0, 1, 0), r1 * pi);
}

/// One step of an episode: the rotation left to do and the goals reached so far.
struct progress_point {
    float rot_dist;
    int successes;
};

/// Four keyframes of an episode's progress: the start, the first two goals reached (half-way to
/// the first and the first when only one is reached), and the last step; evenly spaced when no
/// goal is reached. Fractions of the episode's steps (frame t is the state after step t).
[[nodiscard]] inline std::vector<double> goal_keyframes(const std::vector<progress_point>& tr) {
    const int n = static_cast<int>(tr.size());
    if (n < 4) return {0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0};
    std::vector<int> reached;
    for (int t = 0; t < n; ++t)
        if (tr[static_cast<std::size_t>(t)].successes > (t ? tr[static_cast<std::size_t>(t - 1)].successes : 0)) reached.push_back(t);
    const int last = n - 1;
    int a = last / 3, b = 2 * last / 3;
    if (reached.size() >= 2) {
        a = reached[0];
        b = reached[1];
    } else if (reached.size() == 1) {
        b = reached[0];
        a = b / 2;
    }
    b = std::clamp(b, 2, last - 1);
    a = std::clamp(a, 1, b - 1);
    // Frame t of the picture is the state after step t (frame 0 = the reset state).
    auto frac = [&](int t) { return static_cast<double>(t + 1) / n; };
    return {0.0, frac(a), frac(b), 1.0};
}

/// The goal bookkeeping of a hand's episode, as both reference tasks keep it: the goals reached
/// (IsaacGym's `successes`), a goal to resample before the next action (`reset_goal_buf`), a
/// blown-up state, and the progress the keyframes are chosen from.
struct goal_episode {
    int successes = 0;
    bool reset_goal = false;
    bool blown_up = false;
    std::vector<progress_point> trace, last_trace; ///< this episode's steps, and the last finished one's

    /// At a reset: keep the finished episode's progress for the keyframes (vec_env resets a world
    /// at the end of the step that ended its episode, before the picture is drawn).
    void start_trace() {
        if (!trace.empty()) last_trace.swap(trace);
        trace.clear();
    }
    /// A new episode's counters (set_state).
    void clear_counters() {
        successes = 0;
        reset_goal = false;
        blown_up = false;
    }
    /// After a step: compute_hand_reward's goal test on its observation (what evaluate reads).
    void record(const reward_terms& t) {
        if (t.goal_reached) {
            ++successes;
            reset_goal = true;
        }
        trace.push_back({static_cast<float>(t.rot_dist), successes});
    }
    /// After a step: the blow-up test of `object` and the hand's `num_dofs` joints (outside their
    /// limits by more than 0.3 rad, or not finite).
    template <class Lower, class Upper>
    void check_blow_up(const btMultiBody& object, const btMultiBody& hand, int num_dofs, Lower lower, Upper upper) {
        const btVector3& p = object.getBasePos();
        blown_up = !(std::isfinite(p.x()) && std::isfinite(p.y()) && std::isfinite(p.z())) || object.getBaseVel().length() > 50.0;
        for (int j = 0; j < num_dofs && !blown_up; ++j) {
            const double qj = hand.getJointPos(j);
            blown_up = !std::isfinite(qj) || qj < lower(j) - 0.3 || qj > upper(j) + 0.3;
        }
    }
    /// The World's evaluate: the reward of `terms_of()` (compute_hand_reward on the step's
    /// observation and action), the goals reached so far as the success signal; true when the
    /// object fell or `max_successes` (if > 0) goals were reached. A blown-up state answers
    /// through vec_env's blow-up channel: a non-finite reward is counted, ends the episode with
    /// a neutral reward and resets the world.
    template <class TermsOf>
    bool evaluate(TermsOf&& terms_of, int max_successes, float& reward, float& success) const {
        if (blown_up) {
            reward = success = std::numeric_limits<float>::quiet_NaN();
            return true;
        }
        const reward_terms t = terms_of();
        reward = static_cast<float>(t.total);
        success = static_cast<float>(successes);
        return t.fell || (max_successes > 0 && successes >= max_successes);
    }
    /// Four keyframes of the last finished episode (the current one if none): goal_keyframes.
    [[nodiscard]] std::vector<double> keyframes() const { return goal_keyframes(last_trace.empty() ? trace : last_trace); }
};

/// Puts a free object at `pos` with orientation `rot` (x, y, z, w), at rest.
inline void place_at_rest(btMultiBody& object, const btVector3& pos, const btQuaternion& rot) {
    object.setBasePos(pos);
    object.setWorldToBaseRot(rot.inverse());
    object.setBaseVel(btVector3(0, 0, 0));
    object.setBaseOmega(btVector3(0, 0, 0));
    object.clearForcesAndTorques();
}

} // namespace elemental::tasks::in_hand
