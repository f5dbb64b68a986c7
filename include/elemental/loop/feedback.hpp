#pragma once
/// \file
/// The self-reflection feedback laid out as the paper's Box 2: the demonstration's mean feature
/// values with its episode length; the learned policy's means over its last steps with the IRL
/// reward and episode length; the IRL feature weights; the analysis tips; the code-output
/// instruction. Added to Box 2: how often each feature was non-finite at run time (replaced by 0).
#include <elemental/loop/prompts.hpp>

#include <Eigen/Core>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

namespace elemental {

/// The numbers behind one feedback message.
struct feedback_data {
    std::vector<std::string> names;
    Eigen::VectorXd demo_means;   ///< per-step mean of each feature over the demonstrations
    double demo_episode_length = 0;
    Eigen::VectorXd policy_means; ///< per-step mean over the learned policy's last `eval_steps` steps
    double policy_irl_reward = 0; ///< mean of theta . phi over those steps
    double policy_episode_length = 0;
    Eigen::VectorXd weights;      ///< theta
    std::vector<std::int64_t> nonfinite; ///< per feature: values that were NaN/inf and replaced by 0
    int eval_steps = 100;
};

/// A number as the paper prints them: up to 4 significant digits, no exponent for usual values.
inline std::string feedback_number(double v) {
    if (!std::isfinite(v)) return std::isnan(v) ? "nan" : (v > 0 ? "inf" : "-inf");
    char buf[64];
    const double a = std::abs(v);
    if (a != 0 && (a < 1e-3 || a >= 1e6)) std::snprintf(buf, sizeof buf, "%.3e", v);
    else if (a >= 100) std::snprintf(buf, sizeof buf, "%.2f", v);
    else std::snprintf(buf, sizeof buf, "%.4g", v);
    return buf;
}

/// The feedback of a candidate whose function passed its checks and then failed while it was
/// used (a crash on a state the probe never showed it): Box 2 has no numbers for it, only what
/// stopped the function, with the signal and the state (features/worker.hpp).
inline std::string runtime_failure_feedback(const std::string& what) {
    return "The feature function passed its checks, but failed while the policy was being trained, so there are no "
           "feature statistics for it: " + what + "\n";
}

/// The whole reflection message (Box 2 layout, then the code-output instruction).
inline std::string format_feedback(const prompt_set& p, const feedback_data& d) {
    std::string demo = "episode_lengths: " + feedback_number(d.demo_episode_length) + "\n";
    for (std::size_t i = 0; i < d.names.size(); ++i)
        demo += d.names[i] + ": " + feedback_number(d.demo_means(static_cast<Eigen::Index>(i))) + "\n";
    std::string pol;
    for (std::size_t i = 0; i < d.names.size(); ++i)
        pol += d.names[i] + ": " + feedback_number(d.policy_means(static_cast<Eigen::Index>(i))) + "\n";
    pol += "IRL reward: " + feedback_number(d.policy_irl_reward) + "\n";
    pol += "episode_lengths: " + feedback_number(d.policy_episode_length) + "\n";
    pol += "IRL feature weights: {";
    for (std::size_t i = 0; i < d.names.size(); ++i) {
        char w[32];
        std::snprintf(w, sizeof w, "%.3f", d.weights(static_cast<Eigen::Index>(i)));
        pol += (i ? ", '" : "'") + d.names[i] + "': " + w;
    }
    pol += "}";
    demo.pop_back();  // the template puts its own line breaks around each block
    std::string notes;
    for (std::size_t i = 0; i < d.nonfinite.size() && i < d.names.size(); ++i)
        if (d.nonfinite[i] > 0)
            notes += "Feature " + d.names[i] + " was not a finite number in " + std::to_string(d.nonfinite[i]) +
                     " evaluations (replaced by 0): check it for division by zero, log of zero or overflow.\n";
    if (!notes.empty()) notes += "\n";
    return fill_template(p.reflection, {{"demo_stats", demo},
                                        {"eval_steps", std::to_string(d.eval_steps)},
                                        {"policy_stats", pol},
                                        {"runtime_notes", notes}},
                         "reflection.txt") +
           "\n" + fill_template(p.code_output, {}, "code_output.txt");
}

} // namespace elemental
