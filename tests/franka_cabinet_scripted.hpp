#pragma once
// A scripted FrankaCabinet controller for the physics tests, the benchmark's sanity line and the
// scripted keyframe picture: resolved-rate inverse kinematics (damped least squares on the arm's
// 7-joint Jacobian) that brings a point between the finger pads in front of the handle, closes
// the fingers on it and pulls along +x. It writes actions as a policy would (target increments,
// clipped to +-1), so it drives the task through its own action interface.
#include <tasks/franka_cabinet/franka_cabinet.hpp>

#include <Eigen/Dense>

#include <algorithm>
#include <array>

namespace franka_script {

using elemental::tasks::franka_cabinet;

enum class phase { approach, insert, close, pull };

struct controller {
    bool close_fingers = true; ///< false: the "open fingers" sanity case (never closes them)
    phase stage = phase::approach;
    int in_stage = 0;

    /// The point that goes onto the handle: link7 (0, 0, 0.2004), 3.5 cm into the finger pads.
    static btVector3 pad_point(const franka_cabinet& w) { return w.link_point(6, btVector3(0, 0, 0.1654 + 0.035)); }
    /// The handle's centre (drawer frame (0.2923, 0, 0.00925)) plus 5 mm towards the robot.
    static btVector3 handle_point(const franka_cabinet& w) {
        const btVector3 grasp = w.drawer_grasp_position(); // drawer (0.3, 0.01, 0)
        return grasp + btVector3(-0.0077 + 0.005, -0.01, 0.00925);
    }

    void act(const franka_cabinet& w, float* action) {
        const btVector3 handle = handle_point(w);
        btVector3 goal = handle;
        double finger = 1.0; // open
        ++in_stage;
        switch (stage) {
        case phase::approach:
            goal = handle + btVector3(0.10, 0, 0);
            if ((pad_point(w) - goal).length() < 0.02 || in_stage > 200) next(phase::insert);
            break;
        case phase::insert:
            if ((pad_point(w) - goal).length() < 0.006 || in_stage > 100) next(phase::close);
            break;
        case phase::close:
            finger = close_fingers ? -1.0 : 1.0;
            if (in_stage > 10) next(phase::pull);
            break;
        case phase::pull:
            finger = close_fingers ? -1.0 : 1.0;
            goal = handle + btVector3(0.15, 0, 0);
            break;
        }
        // Orientation goal: gripper forward (hand z) along -x into the drawer, fingers opening
        // along world z (hand y up), as the reward's alignment terms ask.
        const btMatrix3x3 hand = w.link_rotation(6) * btMatrix3x3(btQuaternion(btVector3(0, 0, 1), -franka_cabinet::pi / 4));
        const btVector3 z = hand.getColumn(2), y = hand.getColumn(1);
        const btVector3 rot_err = 0.5 * (z.cross(btVector3(-1, 0, 0)) + y.cross(btVector3(0, 0, 1)));
        const btVector3 p = pad_point(w);
        const btVector3 pos_err = goal - p;
        Eigen::Matrix<double, 6, 7> J;
        for (int j = 0; j < 7; ++j) {
            const btVector3 axis = w.link_rotation(j).getColumn(2);
            const btVector3 v = axis.cross(p - w.link_origin(j));
            J.col(j) << v.x(), v.y(), v.z(), axis.x(), axis.y(), axis.z();
        }
        Eigen::Matrix<double, 6, 1> e;
        const double gain = 0.6;
        e << gain * pos_err.x(), gain * pos_err.y(), gain * pos_err.z(), gain * rot_err.x(), gain * rot_err.y(), gain * rot_err.z();
        const double lambda = 0.05;
        const Eigen::Matrix<double, 6, 6> A = J * J.transpose() + lambda * lambda * Eigen::Matrix<double, 6, 6>::Identity();
        const Eigen::Matrix<double, 7, 1> dq = J.transpose() * A.ldlt().solve(e);
        const double per_action = w.settings().action_dt * w.settings().action_scale; // 0.125 rad per unit action
        for (int j = 0; j < 7; ++j) {
            const double want = w.robot().getJointPos(j) + dq(j);
            action[j] = static_cast<float>(std::clamp((want - w.drive_target(j)) / per_action, -1.0, 1.0));
        }
        action[7] = action[8] = static_cast<float>(finger);
    }

private:
    void next(phase p) {
        stage = p;
        in_stage = 0;
    }
};

} // namespace franka_script
