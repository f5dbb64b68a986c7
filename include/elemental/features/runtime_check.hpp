#pragma once
/// \file
/// The run-time guard on every feature batch (issue 3, item 6): a module that passed the probe
/// can still meet a state the probe never showed it. Non-finite values are replaced by 0 and
/// counted per feature; the counts go back to the model in the reflection feedback. The common
/// case (all finite) costs one vectorised pass over the batch (~0.1 ns per value).
#include <Eigen/Core>

#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

namespace elemental {

class non_finite_counter {
public:
    explicit non_finite_counter(int num_features = 0) : counts_(static_cast<std::size_t>(num_features), 0) {}

    /// Replaces non-finite entries of `out` (num_features x N) with 0; returns how many there were.
    std::int64_t apply(Eigen::MatrixXf& out) {
        // Fast path: max |x| with NaN propagation is one vectorised reduction (Eigen's
        // allFinite() is not vectorised and cost as much as a 4-feature module itself).
        if (out.size() == 0 || out.cwiseAbs().maxCoeff<Eigen::PropagateNaN>() <= std::numeric_limits<float>::max()) return 0;
        if (counts_.size() < static_cast<std::size_t>(out.rows())) counts_.resize(static_cast<std::size_t>(out.rows()), 0);
        std::int64_t bad = 0;
        for (Eigen::Index i = 0; i < out.cols(); ++i)
            for (Eigen::Index k = 0; k < out.rows(); ++k)
                if (!std::isfinite(out(k, i))) {
                    out(k, i) = 0.0f;
                    ++counts_[static_cast<std::size_t>(k)];
                    ++bad;
                }
        total_ += bad;
        return bad;
    }

    /// Non-finite values replaced so far, per feature (row).
    [[nodiscard]] const std::vector<std::int64_t>& counts() const noexcept { return counts_; }
    [[nodiscard]] std::int64_t total() const noexcept { return total_; }
    void reset() {
        std::fill(counts_.begin(), counts_.end(), 0);
        total_ = 0;
    }

private:
    std::vector<std::int64_t> counts_;
    std::int64_t total_ = 0;
};

} // namespace elemental
