#pragma once
/// \file
/// A task added the way README's "Add your own task" says, and nothing more: this folder, one
/// line in a task list (tests/tasks/all.hpp), and demonstrations of the user's own (a linear
/// controller, written by `elemental demos --policy linear:...` and given with `--demos`). No
/// expert is committed. tests/custom_task_cli_test.cpp runs `elemental run` and `elemental
/// report` on it.
///
/// An inverted pendulum on a fixed hinge: a 1 kg, 0.6 m pole, torque = 10 N m x action, control
/// at 1/50 s. Observation: angle from upright (rad), angular velocity (rad/s). Reward 1 - angle^2
/// - 0.01 velocity^2; the episode fails beyond +-1 rad and ends at 200 steps. Success = mean
/// episode length.
#include <elemental/sim/bullet_world.hpp>
#include <elemental/sim/source_cut.hpp>
#include <elemental/sim/task_spec.hpp>
#include <elemental/util/config.hpp>
#include <elemental/util/rng.hpp>

#include <cmath>
#include <string>
#include <string_view>

namespace user_tasks {

class pendulum {
public:
    struct config {
        double max_torque = 10.0; ///< N m per unit action
        double fail_angle = 1.0;  ///< rad
        int max_episode_length = 200;
        static config from_json(const elemental::json& j) {
            config c;
            elemental::config_reader r(j, "task");
            c.max_torque = r.number("max_torque", c.max_torque, 0.0, 1000.0);
            c.fail_angle = r.number("fail_angle", c.fail_angle, 0.1, 3.0);
            c.max_episode_length = r.number("max_episode_length", c.max_episode_length, 2, 100000);
            r.finish();
            return c;
        }
    };

    static elemental::task_spec make_spec(const config& c) {
        elemental::task_spec s;
        s.name = "pendulum";
        s.description = "to keep a pendulum upright on its hinge";
        s.obs_dim = 2;
        s.act_dim = 1;
        s.max_episode_length = c.max_episode_length;
        s.control_dt = 1.0 / 50.0;
        s.substeps = 2;
        s.layout = {{"angle", 0, 1, "pole angle from upright (rad)", -c.fail_angle, c.fail_angle},
                    {"angular_velocity", 1, 2, "pole angular velocity (rad/s)"}};
        s.success = elemental::success_kind::episode_length;
        s.success_name = "mean episode length";
        return s;
    }
    static std::string_view observation_source() {
        static const std::string src = elemental::cut_marked_source(__FILE__);
        return src;
    }

    pendulum(const config& c, const elemental::task_spec& s) : cfg_(c), spec_(s) {
        const double m = 1.0, half = 0.3;
        body_ = world_.add(std::make_unique<btMultiBody>(1, 0.0, btVector3(0, 0, 0), true, false));
        body_->setupRevolute(0, m, btVector3(m * half * half / 3, m * half * half / 3, 1e-3), -1, btQuaternion::getIdentity(),
                             btVector3(0, 1, 0), btVector3(0, 0, 1.0), btVector3(0, 0, half), true);
        body_->finalizeMultiDof();
        body_->setLinearDamping(0);
        body_->setAngularDamping(0);
        body_->setCanSleep(false);
        world_.add_collider(body_, 0, world_.own(std::make_unique<btBoxShape>(btVector3(0.03, 0.03, half))), 1, 0);
    }

    void reset(elemental::rng& g) {
        body_->setJointPos(0, elemental::uniform(g, -0.3f, 0.3f));
        body_->setJointVel(0, elemental::uniform(g, -0.2f, 0.2f));
        btAlignedObjectArray<btQuaternion> q;
        btAlignedObjectArray<btVector3> v;
        body_->forwardKinematics(q, v);
        body_->updateCollisionObjectWorldTransforms(q, v);
    }
    void step(const float* action) {
        const double h = spec_.control_dt / spec_.substeps;
        for (int k = 0; k < spec_.substeps; ++k) {
            body_->clearForcesAndTorques();
            body_->addJointTorque(0, cfg_.max_torque * action[0]);
            world_.step_articulated(h);
        }
    }

    // <elemental:observation>
    // obs_buf[0] = pole angle from upright (rad), obs_buf[1] = pole angular velocity (rad/s)
    void observe(float* obs_buf) const {
        obs_buf[0] = static_cast<float>(body_->getJointPos(0));
        obs_buf[1] = static_cast<float>(body_->getJointVel(0));
    }
    // </elemental:observation>

    bool evaluate(const float* obs, const float*, float& reward, float& success) const {
        const bool failed = std::abs(obs[0]) > cfg_.fail_angle;
        reward = failed ? -1.0f : 1.0f - obs[0] * obs[0] - 0.01f * obs[1] * obs[1];
        success = 0;
        return failed;
    }
    [[nodiscard]] const elemental::bullet_world& physics() const { return world_; }

private:
    config cfg_;
    elemental::task_spec spec_;
    elemental::bullet_world world_;
    btMultiBody* body_ = nullptr;
};

} // namespace user_tasks
