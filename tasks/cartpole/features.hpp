#pragma once
/// \file
/// A hand-written Cartpole feature set, used by tests and examples as a known-good FeatureFn and
/// as a known-good *module*: the function between the markers is written in exactly the
/// contract the model sees (feature_api.hpp), `cartpole_features::source()` cuts it from this
/// header for the JIT path, and the host class below calls the very same function, so the two
/// can never drift.
#include <elemental/feature_api.hpp>
#include <elemental/sim/source_cut.hpp>
#include <elemental/util/error.hpp>

#include <Eigen/Core>

#include <string>
#include <vector>

namespace elemental::tasks::cartpole_hand {

// <elemental:features>
// Cartpole: obs_buf[0] cart position (m), [1] cart velocity (m/s), [2] pole angle (rad),
// [3] pole angular velocity (rad/s). Each feature is scaled to about [0, 1] on the task's range.
inline void compute_feature(const float* obs_buf, elemental::Features& f) {
    f("upright") = std::cos(obs_buf[2]);                         // 1 when the pole is vertical
    f("cart_offset") = obs_buf[0] * obs_buf[0] / 9.0f;            // (x / reset distance)^2
    f("cart_speed") = std::min(std::abs(obs_buf[1]) / 5.0f, 1.0f);
    f("pole_spin") = std::min(std::abs(obs_buf[3]) / 10.0f, 1.0f);
}
// </elemental:features>

} // namespace elemental::tasks::cartpole_hand

namespace elemental::tasks {

/// The FeatureFn over the function above (num_features x N = 4 x N).
class cartpole_features {
public:
    cartpole_features() {
        float obs[4] = {}, values[elemental::max_features] = {};
        Features f(ptrs_, values, elemental::max_features, true);
        cartpole_hand::compute_feature(obs, f);
        n_ = f.count();
        for (int k = 0; k < n_; ++k) names_.emplace_back(ptrs_[k]);
    }
    [[nodiscard]] int num_features() const noexcept { return n_; }
    [[nodiscard]] const std::vector<std::string>& names() const noexcept { return names_; }
    void compute(const Eigen::MatrixXf& obs, Eigen::MatrixXf& out) {
        if (obs.rows() != 4)
            throw config_error("elemental.features.obs_shape",
                               "cartpole features need 4 x N observations, got " + std::to_string(obs.rows()) + " rows");
        if (out.rows() != n_ || out.cols() != obs.cols()) out.resize(n_, obs.cols());
        for (Eigen::Index i = 0; i < obs.cols(); ++i) {
            Features f(ptrs_, out.col(i).data(), n_, false);
            cartpole_hand::compute_feature(obs.col(i).data(), f);
        }
    }
    /// The same function as model-contract source, for the JIT path.
    static std::string source() {
        return "#include <elemental/feature_api.hpp>\n" + cut_marked_source(__FILE__, "elemental:features");
    }

private:
    const char* ptrs_[elemental::max_features] = {};
    int n_ = 0;
    std::vector<std::string> names_;
};

} // namespace elemental::tasks
