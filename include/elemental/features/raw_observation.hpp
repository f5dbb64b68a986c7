#pragma once
/// \file
/// The IRL-on-raw-observations baseline's FeatureFn: every observation index is a feature, named
/// from the task's declared layout (`pole_angle`, or `dof_pos[3]` inside a wider field; `obs[i]`
/// where the layout is silent).
#include <elemental/sim/task_spec.hpp>

#include <Eigen/Core>

#include <string>
#include <vector>

namespace elemental {

class raw_observation_features {
public:
    explicit raw_observation_features(const task_spec& spec) {
        names_.reserve(static_cast<std::size_t>(spec.obs_dim));
        for (int i = 0; i < spec.obs_dim; ++i) {
            const obs_field* f = spec.field_of(i);
            if (f == nullptr) names_.push_back("obs[" + std::to_string(i) + "]");
            else if (f->end - f->begin == 1) names_.push_back(f->name);
            else names_.push_back(f->name + "[" + std::to_string(i - f->begin) + "]");
        }
    }
    [[nodiscard]] int num_features() const noexcept { return static_cast<int>(names_.size()); }
    [[nodiscard]] const std::vector<std::string>& names() const noexcept { return names_; }
    /// out = obs (num_features x N).
    void compute(const Eigen::MatrixXf& obs, Eigen::MatrixXf& out) const { out = obs; }

private:
    std::vector<std::string> names_;
};

} // namespace elemental
