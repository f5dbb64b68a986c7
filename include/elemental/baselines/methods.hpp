#pragma once
/// \file
/// The pieces every method of `elemental run --method` shares (DESIGN.md: "Baselines (random,
/// BC, IRL on raw observations, EUREKA, ground-truth reward) reuse the same parts"):
///
/// | method    | what learns                                  | reward it trains on           |
/// |-----------|----------------------------------------------|-------------------------------|
/// | random    | nothing: uniform actions in [-1, 1]           | -                             |
/// | bc        | PPO's actor, regressed on demo actions (bc.hpp)| -                           |
/// | irl       | approximate MaxEnt IRL on raw observations    | theta . obs                  |
/// | eureka    | the model writes the reward (eureka.hpp)      | the written reward            |
/// | gt        | PPO                                           | the task's own reward         |
/// | elemental | ELEMENTAL (loop/elemental_loop.hpp)           | theta . phi(s), phi by the model |
///
/// Every method writes `summary.json` in one shape, which `elemental table` reads:
/// `method`, `task`, `variant`, `seed`, `vlm.backend`, `vlm.is_language_model`,
/// `best.eval.{success, episode_length, reward_correlation}` (null where no reward is learned),
/// `wall_seconds`, `env_steps` (all training and evaluation steps of the run) and, for the
/// methods that ask a model, `iterations[i].code_execution_rate`.
#include <elemental/loop/elemental_loop.hpp>
#include <elemental/util/config.hpp>

#include <cstdint>
#include <string>
#include <vector>

namespace elemental {

/// The methods of `elemental run --method`, in the order of the paper's Table 1.
inline const std::vector<std::string>& method_names() {
    static const std::vector<std::string> v = {"random", "bc", "irl", "eureka", "elemental", "gt"};
    return v;
}

/// Throws `[elemental.config.choice]` naming `m` when it is not a method.
inline void check_method(const std::string& m) {
    for (const auto& n : method_names())
        if (n == m) return;
    std::string known;
    for (const auto& n : method_names()) known += (known.empty() ? "" : ", ") + n;
    throw config_error("elemental.config.choice", "--method \"" + m + "\" is not one of: " + known);
}

/// Environment steps of a loop-shaped summary: the sum over every candidate of every iteration
/// (the best candidate's own count is in best.env_steps).
inline std::int64_t total_env_steps(const json& summary) {
    std::int64_t steps = 0;
    if (!summary.contains("iterations") || !summary["iterations"].is_array()) return steps;
    for (const auto& it : summary["iterations"])
        if (it.contains("candidates"))
            for (const auto& c : it["candidates"])
                if (c.contains("env_steps") && c["env_steps"].is_number()) steps += c["env_steps"].get<std::int64_t>();
    return steps;
}

/// Completes a method's summary to the shared shape: method, seed, accumulated wall time, and
/// env_steps (summed over candidates when the method did not set it).
inline json stamp_summary(json summary, const std::string& method, std::uint64_t seed, double wall_seconds) {
    summary["method"] = method;
    summary["seed"] = seed;
    summary["wall_seconds"] = wall_seconds;
    if (!summary.contains("env_steps") || !summary["env_steps"].is_number()) summary["env_steps"] = total_env_steps(summary);
    if (!summary.contains("vlm") || !summary["vlm"].is_object())
        summary["vlm"] = {{"backend", "none"}, {"is_language_model", false}};
    return summary;
}

/// Code execution rate per iteration of a loop-shaped summary (empty for methods without a
/// model): `first_try` counts a candidate usable only when its first reply passed the checks.
inline std::vector<double> code_execution_rates(const json& summary, bool first_try = false) {
    std::vector<double> v;
    if (!summary.contains("iterations") || !summary["iterations"].is_array()) return v;
    const char* key = first_try ? "code_execution_rate_first_try" : "code_execution_rate";
    for (const auto& it : summary["iterations"]) v.push_back(num_from(it.value(key, json())));
    return v;
}

} // namespace elemental
