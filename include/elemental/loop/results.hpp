#pragma once
/// \file
/// Typed results of the loops (ElementalLoop, the EUREKA loop) and of the single-policy methods:
/// what one candidate gave (`candidate_result`, written as iter_<i>/sample_<s>/result.json), what
/// one iteration gave (`iteration_result`, iter_<i>/summary.json), and how the best candidate is
/// chosen (`selection` policies). Each type has `to_json` / `from_json`; optional members are
/// written only when set, so each method's files keep their own shape.
#include <elemental/util/config.hpp>
#include <elemental/util/error.hpp>

#include <Eigen/Core>

#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace elemental {

/// JSON cannot hold NaN: store it as null, read null back as NaN.
inline json num_or_null(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }
inline double num_from(const json& j) { return j.is_number() ? j.get<double>() : std::numeric_limits<double>::quiet_NaN(); }
inline json to_json_vec(const Eigen::VectorXd& v) { return std::vector<double>(v.data(), v.data() + v.size()); }
/// Numbers of a JSON list; null (a NaN written out) reads back as NaN.
inline std::vector<double> num_list(const json& j) {
    std::vector<double> v;
    for (const auto& x : j) v.push_back(num_from(x));
    return v;
}
inline Eigen::VectorXd from_json_vec(const json& j) {
    const auto v = num_list(j);
    return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

namespace results_detail {
inline std::optional<double> opt_num(const json& j, const char* key) {
    if (!j.contains(key)) return std::nullopt;
    return num_from(j.at(key));
}
inline void put(json& j, const char* key, const std::optional<double>& v) {
    if (v) j[key] = num_or_null(*v);
}
} // namespace results_detail

/// Evaluation rollouts of a final policy (the "eval" object).
struct eval_result {
    double success = std::numeric_limits<double>::quiet_NaN(); ///< the task's success metric
    double episode_length = 0;
    /// Pearson correlation of the learned (or written) reward with the ground truth on these
    /// states; NaN where the method learns no reward.
    double reward_correlation = std::numeric_limits<double>::quiet_NaN();
    std::optional<double> reward_correlation_training; ///< ... on the last IRL step's training states
    std::optional<double> reward_correlation_learning; ///< ... on every training state of the candidate
    std::optional<double> irl_reward;     ///< mean theta . phi per step (ELEMENTAL, IRL)
    std::optional<double> written_reward; ///< mean of the model's reward per step (EUREKA)
    double gt_reward = 0;                 ///< mean ground-truth reward per step
    std::optional<double> demo_match;     ///< the feature-independent distance to the demonstrations
    int episodes = 0;

    [[nodiscard]] json to_json() const {
        json j = {{"success", num_or_null(success)},
                  {"episode_length", episode_length},
                  {"reward_correlation", num_or_null(reward_correlation)},
                  {"gt_reward", gt_reward},
                  {"episodes", episodes}};
        results_detail::put(j, "reward_correlation_training", reward_correlation_training);
        results_detail::put(j, "reward_correlation_learning", reward_correlation_learning);
        results_detail::put(j, "irl_reward", irl_reward);
        results_detail::put(j, "written_reward", written_reward);
        results_detail::put(j, "demo_match", demo_match);
        return j;
    }
    static eval_result from_json(const json& j) {
        eval_result e;
        e.success = num_from(j.value("success", json()));
        e.episode_length = num_from(j.value("episode_length", json()));
        e.reward_correlation = num_from(j.value("reward_correlation", json()));
        e.reward_correlation_training = results_detail::opt_num(j, "reward_correlation_training");
        e.reward_correlation_learning = results_detail::opt_num(j, "reward_correlation_learning");
        e.irl_reward = results_detail::opt_num(j, "irl_reward");
        e.written_reward = results_detail::opt_num(j, "written_reward");
        e.gt_reward = num_from(j.value("gt_reward", json()));
        e.demo_match = results_detail::opt_num(j, "demo_match");
        e.episodes = j.value("episodes", 0);
        return e;
    }
};

/// One attempt at building a reply: usable, or the diagnostic that went back to the model.
struct attempt_record {
    int attempt = 0;
    bool usable = false;
    std::string tag, diagnostic;

    [[nodiscard]] json to_json() const {
        json j = {{"attempt", attempt}, {"usable", usable}};
        if (!usable) {
            j["tag"] = tag;
            j["diagnostic"] = diagnostic;
        }
        return j;
    }
    static attempt_record from_json(const json& j) {
        return {j.value("attempt", 0), j.value("usable", false), j.value("tag", std::string()), j.value("diagnostic", std::string())};
    }
};

/// What one candidate (one sample of one iteration, or a single-policy method's one policy)
/// gave. `dir` is its directory relative to the run directory ("." for single-policy methods).
struct candidate_result {
    int iteration = 0, sample = 0;
    std::string dir;
    std::vector<attempt_record> attempts;
    bool usable = false, usable_first_try = false;
    std::optional<std::string> runtime_error; ///< passed its checks, failed later (its run went on)

    std::optional<std::vector<std::string>> features;   ///< ELEMENTAL / IRL: the feature names
    std::optional<std::vector<std::string>> components; ///< EUREKA: the reward's terms
    std::optional<Eigen::VectorXd> weights, demo_feature_means, policy_feature_means;
    std::optional<std::vector<std::int64_t>> nonfinite; ///< per feature: values replaced by 0
    std::optional<eval_result> eval;
    std::optional<double> train_final_success, train_final_episode_length;
    std::optional<std::int64_t> env_steps;
    std::optional<bool> diverged;
    std::optional<int> epochs;           ///< single-policy methods: PPO epochs trained
    std::optional<double> final_loss;    ///< BC: the regression loss of the last epoch
    std::optional<double> wall_seconds;  ///< EUREKA keeps its sample's wall time in the result

    /// True when the candidate has evaluation results to compare.
    [[nodiscard]] bool evaluated() const { return usable && eval.has_value(); }

    [[nodiscard]] json to_json() const {
        json j = json::object();
        if (dir != ".") {
            j["iteration"] = iteration;
            j["sample"] = sample;
            json a = json::array();
            for (const auto& x : attempts) a.push_back(x.to_json());
            j["attempts"] = a;
            j["usable"] = usable;
            j["usable_first_try"] = usable_first_try;
        }
        j["dir"] = dir;
        if (runtime_error) j["runtime_error"] = *runtime_error;
        if (features) j["features"] = *features;
        if (components) j["components"] = *components;
        if (weights) j["weights"] = to_json_vec(*weights);
        if (demo_feature_means) j["demo_feature_means"] = to_json_vec(*demo_feature_means);
        if (policy_feature_means) j["policy_feature_means"] = to_json_vec(*policy_feature_means);
        if (nonfinite) j["nonfinite"] = *nonfinite;
        if (eval) j["eval"] = eval->to_json();
        results_detail::put(j, "train_final_success", train_final_success);
        if (train_final_episode_length) j["train_final_episode_length"] = *train_final_episode_length;
        if (env_steps) j["env_steps"] = *env_steps;
        if (diverged) j["diverged"] = *diverged;
        if (epochs) j["epochs"] = *epochs;
        if (final_loss) j["final_loss"] = *final_loss;
        if (wall_seconds) j["wall_seconds"] = *wall_seconds;
        return j;
    }
    static candidate_result from_json(const json& j) {
        if (!j.is_object()) throw io_error("elemental.io.format", "a candidate result must be a JSON object, got " + j.dump().substr(0, 120));
        candidate_result c;
        c.dir = j.value("dir", std::string("."));
        c.iteration = j.value("iteration", 0);
        c.sample = j.value("sample", 0);
        for (const auto& a : j.value("attempts", json::array())) c.attempts.push_back(attempt_record::from_json(a));
        // A single-policy method's result has no attempts: it is usable when it was evaluated.
        c.usable = j.value("usable", j.contains("eval"));
        c.usable_first_try = j.value("usable_first_try", false);
        if (j.contains("runtime_error")) c.runtime_error = j["runtime_error"].get<std::string>();
        if (j.contains("features")) c.features = j["features"].get<std::vector<std::string>>();
        if (j.contains("components")) c.components = j["components"].get<std::vector<std::string>>();
        if (j.contains("weights")) c.weights = from_json_vec(j["weights"]);
        if (j.contains("demo_feature_means")) c.demo_feature_means = from_json_vec(j["demo_feature_means"]);
        if (j.contains("policy_feature_means")) c.policy_feature_means = from_json_vec(j["policy_feature_means"]);
        if (j.contains("nonfinite")) c.nonfinite = j["nonfinite"].get<std::vector<std::int64_t>>();
        if (j.contains("eval") && j["eval"].is_object()) c.eval = eval_result::from_json(j["eval"]);
        c.train_final_success = results_detail::opt_num(j, "train_final_success");
        if (j.contains("train_final_episode_length")) c.train_final_episode_length = num_from(j["train_final_episode_length"]);
        if (j.contains("env_steps")) c.env_steps = j["env_steps"].get<std::int64_t>();
        if (j.contains("diverged")) c.diverged = j["diverged"].get<bool>();
        if (j.contains("epochs")) c.epochs = j["epochs"].get<int>();
        if (j.contains("final_loss")) c.final_loss = num_from(j["final_loss"]);
        if (j.contains("wall_seconds")) c.wall_seconds = num_from(j["wall_seconds"]);
        return c;
    }
};

/// One iteration of a loop: its candidates, the best one, the code execution rates.
struct iteration_result {
    int iteration = 0;
    std::vector<candidate_result> candidates;
    int best_sample = -1; ///< -1: no usable candidate
    double code_execution_rate = 0, code_execution_rate_first_try = 0;
    /// A person's note that went into this iteration's reflection (loop/human_note.hpp); "" = none,
    /// and then absent from the JSON, so a run without notes keeps its files.
    std::string note;

    [[nodiscard]] json to_json() const {
        json c = json::array();
        for (const auto& x : candidates) c.push_back(x.to_json());
        json j = {{"iteration", iteration},
                  {"candidates", c},
                  {"best_sample", best_sample},
                  {"code_execution_rate", code_execution_rate},
                  {"code_execution_rate_first_try", code_execution_rate_first_try}};
        if (!note.empty()) j["note"] = note;
        return j;
    }
    static iteration_result from_json(const json& j) {
        iteration_result r;
        r.iteration = j.value("iteration", 0);
        for (const auto& c : j.value("candidates", json::array())) r.candidates.push_back(candidate_result::from_json(c));
        r.best_sample = j.value("best_sample", -1);
        r.code_execution_rate = num_from(j.value("code_execution_rate", json()));
        r.code_execution_rate_first_try = num_from(j.value("code_execution_rate_first_try", json()));
        r.note = j.value("note", std::string());
        return r;
    }
};

// ---------------------------------------------------------------------------------------------
// Selection among the n samples of an iteration (README, "Candidate selection"). A selection
// policy has `name` and `better(a, b)`: true when evaluated candidate a beats b.
// ---------------------------------------------------------------------------------------------

/// The smallest feature-independent distance between policy and demonstration observation
/// statistics (the default: a user with only demonstrations has nothing else).
struct select_by_demo_match {
    static constexpr const char* name = "demo_match";
    static bool better(const candidate_result& a, const candidate_result& b) {
        const double nan = std::numeric_limits<double>::quiet_NaN();
        return a.eval->demo_match.value_or(nan) < b.eval->demo_match.value_or(nan);
    }
};
/// The task's ground-truth success (the oracle EUREKA uses).
struct select_by_gt_success {
    static constexpr const char* name = "gt_success";
    static bool better(const candidate_result& a, const candidate_result& b) { return a.eval->success > b.eval->success; }
};

/// The selection called `name` as a runtime choice over the policies above.
struct selection_rule {
    std::string name = select_by_demo_match::name;
    [[nodiscard]] bool better(const candidate_result& a, const candidate_result& b) const {
        if (name == select_by_gt_success::name) return select_by_gt_success::better(a, b);
        return select_by_demo_match::better(a, b);
    }
};

} // namespace elemental
