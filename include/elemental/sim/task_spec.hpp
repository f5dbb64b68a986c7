#pragma once
/// \file
/// The compile-time description of a task: names, dimensions, control rate, the observation
/// layout (index ranges with their meaning, which the offline feature engineer and the prompts
/// read), how success is measured and which kind of visual demonstration it gets.
#include <Eigen/Core>

#include <cmath>
#include <cstdint>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

namespace elemental {

/// One named slice obs[begin, end) of the observation vector.
struct obs_field {
    std::string name;    ///< snake_case, e.g. "pole_angle"
    int begin = 0;       ///< first index
    int end = 0;         ///< one past the last index
    std::string meaning; ///< units and scaling, as shown to the model
    /// Where the task fails: an episode ends as a failure once a value of this field leaves
    /// [fail_below, fail_above] (infinite: no such limit). `meaning` says it in words for the
    /// model; these numbers let programs (the offline feature engineer) scale by the task's range.
    double fail_below = -std::numeric_limits<double>::infinity();
    double fail_above = std::numeric_limits<double>::infinity();
};

/// A number as a field's `meaning` states it ("3", "0.31"): the shortest default stream form.
inline std::string spec_number(double v) {
    std::ostringstream o;
    o << v;
    return o.str();
}

/// How the paper's "task success" is computed from steps (reference/isaacgym_tasks.md).
enum class success_kind {
    episode_length, ///< mean length of the episodes that end in a step (Cartpole, BallBalance)
    mean_per_step,  ///< mean over worlds of a per-step signal (Ant: progress, about m/s)
    /// the episodes' success flags: the world's success signal at its last step is 1 or 0
    /// (FrankaCabinet: the drawer opened). Training reports the reference's carried value
    /// (`success_signal`); evaluation the fraction of its episodes that succeeded.
    episode_success,
    /// IsaacGym's hand tasks (AllegroHand, ShadowHand): the world's success signal is the number
    /// of goals reached so far in its episode (`successes`); the metric is the running average
    /// over finished episodes, `cons = av sum(successes * resets) / num_resets + (1 - av) cons_prev`
    /// in every step in which episodes end (av = `task_spec::success_av_factor`), carried
    /// otherwise (`success_signal`); evaluation reports the mean goals per episode.
    consecutive_successes,
};

/// Which visual demonstration a task gets (DESIGN.md, "Demonstrations and pictures").
enum class visual_demo_kind { superimposed, keyframes };

struct task_spec {
    std::string name;        ///< as on the command line, e.g. "cartpole"
    std::string description; ///< the task text given to the model
    int obs_dim = 0;
    int act_dim = 0;
    int max_episode_length = 0; ///< control steps; timeouts end at max_episode_length - 1
    double control_dt = 0.0;    ///< seconds per control step
    int substeps = 1;           ///< physics steps per control step
    std::vector<obs_field> layout;
    success_kind success = success_kind::episode_length;
    std::string success_name; ///< e.g. "mean episode length"
    visual_demo_kind visual = visual_demo_kind::superimposed;
    /// consecutive_successes only: the running average's factor (IsaacGym's av_factor, 0.1).
    double success_av_factor = 0.1;
    /// Non-empty: the layout block is never put in a prompt, even with run.prompt_layout, and this
    /// says why (e.g. a variant that permutes the observation: the observation code shows it).
    std::string layout_withheld;

    /// The field that holds index i, or nullptr.
    [[nodiscard]] const obs_field* field_of(int i) const {
        for (const auto& f : layout)
            if (i >= f.begin && i < f.end) return &f;
        return nullptr;
    }
};

/// What one vectorised step returns. Buffers are owned by the environment and reused, so a
/// step allocates nothing.
struct step_batch {
    /// obs_dim x N: what the policy sees next (post-reset for worlds that reset in this step).
    Eigen::MatrixXf obs;
    /// obs_dim x N: the state this step reached, before any reset. Rewards and features of a
    /// step read this one (DESIGN.md: the terminal observation for worlds that reset).
    Eigen::MatrixXf next_obs;
    Eigen::VectorXf reward;  ///< the task's ground-truth reward of this step
    Eigen::VectorXf success; ///< per-world per-step success signal (mean_per_step tasks)
    std::vector<std::uint8_t> done;    ///< the episode ended in this step (failure or timeout)
    std::vector<std::uint8_t> timeout; ///< ended by the time limit only (for value bootstrap)
    std::vector<int> episode_length;   ///< length of the episode that ended (where done)
    std::int64_t blowups = 0;          ///< physics blow-ups detected and reset so far (cumulative)

    void resize(int obs_dim, int n) {
        obs.setZero(obs_dim, n);
        next_obs.setZero(obs_dim, n);
        reward.setZero(n);
        success.setZero(n);
        done.assign(static_cast<std::size_t>(n), 0);
        timeout.assign(static_cast<std::size_t>(n), 0);
        episode_length.assign(static_cast<std::size_t>(n), 0);
    }
    [[nodiscard]] int size() const { return static_cast<int>(done.size()); }
};

/// The paper's Table 1 averages a task's per-step success over the final 100 steps of training
/// ("average task success rate of the final-100 steps during training"), as IsaacGym's
/// observer averages `consecutive_successes` over its last 100 values.
inline constexpr int success_window_steps = 100;

/// This step's success value as the reference defines it (reference/isaacgym_tasks.md, success
/// metric table): for mean_per_step tasks the mean over worlds of the per-step signal; for
/// episode_length tasks the mean length of the episodes that end in this step, and 0 for a step
/// in which no episode ends (IsaacGym's Cartpole and BallBalance: "else zeros"); for
/// episode_success tasks the fraction of the episodes ending in this step that succeeded (NaN
/// when none ends; the training window uses `success_signal`, which carries the value on as the
/// reference does); for consecutive_successes the mean goal count of the episodes ending in this
/// step (NaN when none ends; `success_signal` averages it as the reference does).
inline double step_success(const task_spec& spec, const step_batch& b) {
    if (spec.success == success_kind::mean_per_step) return static_cast<double>(b.success.mean());
    if (spec.success == success_kind::episode_success || spec.success == success_kind::consecutive_successes) {
        double hits = 0;
        int ended = 0;
        for (int i = 0; i < b.size(); ++i)
            if (b.done[static_cast<std::size_t>(i)]) {
                hits += b.success[i];
                ++ended;
            }
        return ended ? hits / ended : std::numeric_limits<double>::quiet_NaN();
    }
    double sum = 0;
    int n = 0;
    for (int i = 0; i < b.size(); ++i)
        if (b.done[static_cast<std::size_t>(i)]) {
            sum += b.episode_length[static_cast<std::size_t>(i)];
            ++n;
        }
    return n ? sum / n : 0.0;
}

/// The per-step success value of a training run as IsaacGym's task computes it, step after step:
/// `step_success` for every kind but episode_success, whose reference value carries over the
/// steps (FrankaCabinet, reference/isaacgym_tasks.md: `cs = where(reset, successes * reset,
/// cs_prev).mean()`): each world contributes its success if its episode ended in this step and
/// the previous step's value otherwise, so a step in which no episode ends repeats the last
/// value, and the value starts at 0. consecutive_successes (AllegroHand, reference/isaacgym_tasks.md:
/// `cons = where(num_resets > 0, av * sum(successes * resets) / num_resets + (1 - av) * cons_prev,
/// cons_prev)`) also starts at 0 and carries over the steps in which no episode ends. One signal
/// follows one stream of steps (a training run, its continued episodes included); `reset()`
/// starts it again with the worlds.
struct success_signal {
    double carried = 0.0; ///< the previous step's value (episode_success, consecutive_successes)

    double step(const task_spec& spec, const step_batch& b) {
        if (spec.success == success_kind::consecutive_successes) {
            double finished = 0;
            int resets = 0;
            for (int i = 0; i < b.size(); ++i)
                if (b.done[static_cast<std::size_t>(i)]) {
                    finished += b.success[i];
                    ++resets;
                }
            if (resets > 0)
                carried = spec.success_av_factor * finished / resets + (1.0 - spec.success_av_factor) * carried;
            return carried;
        }
        if (spec.success != success_kind::episode_success) return step_success(spec, b);
        const int n = b.size();
        if (n == 0) return carried;
        double hits = 0;
        int ended = 0;
        for (int i = 0; i < n; ++i)
            if (b.done[static_cast<std::size_t>(i)]) {
                hits += b.success[i];
                ++ended;
            }
        carried = (hits + static_cast<double>(n - ended) * carried) / n;
        return carried;
    }
    void reset() noexcept { carried = 0.0; }
};

} // namespace elemental
