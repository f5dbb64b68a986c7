#pragma once
/// \file
/// `run_summary`: the typed form of a run directory's summary.json, one shape for every method
/// (`elemental run --method X`), written by one writer (`write_summary`, called by `run_method`
/// once the method is done) and read back by the report and the tables through `from_json`.
///
/// Fields: what ran (task, variant, method, seed, the resolved loop config), what it learned
/// from (the demonstrations' success and episode length, the demo input), what wrote its
/// features or reward (`vlm`: backend, whether it is a language model, the call ledger), the
/// iterations and candidates of the loop methods, the best candidate (absent when none was
/// usable), and what it cost (wall seconds accumulated over resumptions, environment steps).
#include <elemental/loop/feedback.hpp>
#include <elemental/loop/results.hpp>
#include <elemental/util/config.hpp>
#include <elemental/util/run_dir.hpp>

#include <cstdint>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace elemental {

/// What wrote a run's features or reward, and what asking it cost.
struct vlm_summary {
    std::string backend = "none"; ///< "none" when no model was asked
    bool is_language_model = false;
    /// The call ledger (vlm::accounting::to_json: `calls` per call, `total`), or empty.
    json usage = json::object();

    [[nodiscard]] long calls() const {
        if (usage.contains("total") && usage["total"].is_object()) return usage["total"].value("calls", 0L);
        return 0;
    }
    [[nodiscard]] long total_long(const char* key) const {
        if (usage.contains("total") && usage["total"].is_object()) return usage["total"].value(key, 0L);
        return 0;
    }
    [[nodiscard]] double cost_usd() const {
        if (usage.contains("total") && usage["total"].is_object()) return usage["total"].value("cost_usd", 0.0);
        return 0;
    }
    [[nodiscard]] json to_json() const {
        json j = usage.is_object() ? usage : json::object();
        j["backend"] = backend;
        j["is_language_model"] = is_language_model;
        return j;
    }
    static vlm_summary from_json(const json& j) {
        vlm_summary v;
        if (!j.is_object()) return v;
        v.backend = j.value("backend", std::string("none"));
        v.is_language_model = j.value("is_language_model", false);
        v.usage = j;
        v.usage.erase("backend");
        v.usage.erase("is_language_model");
        return v;
    }
};

struct run_summary {
    std::string task, variant = "original", method;
    std::uint64_t seed = 0;
    std::string success_name;
    json config = json::object();        ///< the resolved loop config (loop_config::to_json)
    std::optional<std::string> selection; ///< loop methods: how the best candidate was chosen
    std::string demo_input = "visual";
    /// The prompts carried the observation layout block (run.prompt_layout, an addition of ours;
    /// the paper's prompt has the observation code, the task text and the demonstration).
    bool prompt_layout = false;
    std::string prompt_layout_note; ///< why a requested layout block was withheld (empty: not withheld)
    /// Which demonstration the picture and the text demonstration show (run.demo_picture_of:
    /// first, best or longest; an addition of ours beyond first).
    std::string demo_picture_of = "first";
    /// The demonstrations are the most successful of this many episodes of their policy
    /// (run.demo_best_of, or a dataset made with `elemental demos --best-of`; an addition of
    /// ours); 0: every rolled-out episode, the paper's way.
    int demo_best_of = 0;
    double demo_success = std::numeric_limits<double>::quiet_NaN();
    double demo_episode_length = 0;
    vlm_summary vlm;
    std::optional<std::vector<iteration_result>> iterations; ///< loop methods
    std::optional<candidate_result> best;                    ///< absent: no usable candidate
    std::optional<std::vector<double>> epoch_success;        ///< gt: success per training epoch
    double wall_seconds = 0;
    std::int64_t env_steps = 0; ///< training steps of the whole run

    /// Environment steps over every candidate of every iteration (loop methods).
    [[nodiscard]] std::int64_t candidate_env_steps() const {
        std::int64_t s = 0;
        if (iterations)
            for (const auto& it : *iterations)
                for (const auto& c : it.candidates) s += c.env_steps.value_or(0);
        return s;
    }
    /// Code execution rate per iteration (empty for methods that ask no model).
    [[nodiscard]] std::vector<double> code_execution_rates(bool first_try = false) const {
        std::vector<double> v;
        if (iterations)
            for (const auto& it : *iterations) v.push_back(first_try ? it.code_execution_rate_first_try : it.code_execution_rate);
        return v;
    }

    [[nodiscard]] json to_json() const {
        json j = {{"task", task},
                  {"variant", variant},
                  {"method", method},
                  {"seed", seed},
                  {"success_name", success_name},
                  {"config", config},
                  {"demo_input", demo_input},
                  {"prompt_layout", prompt_layout},
                  {"demo_success", num_or_null(demo_success)},
                  {"demo_episode_length", demo_episode_length},
                  {"vlm", vlm.to_json()},
                  {"best", best ? best->to_json() : json(nullptr)},
                  {"wall_seconds", wall_seconds},
                  {"env_steps", env_steps}};
        if (selection) j["selection"] = *selection;
        if (!prompt_layout_note.empty()) j["prompt_layout_note"] = prompt_layout_note;
        if (demo_picture_of != "first") j["demo_picture_of"] = demo_picture_of;
        if (demo_best_of != 0) j["demo_best_of"] = demo_best_of;
        if (iterations) {
            json a = json::array();
            for (const auto& it : *iterations) a.push_back(it.to_json());
            j["iterations"] = a;
        }
        if (epoch_success) j["epoch_success"] = *epoch_success;
        return j;
    }
    static run_summary from_json(const json& j) {
        if (!j.is_object()) throw io_error("elemental.io.format", "summary.json must hold a JSON object");
        run_summary s;
        s.task = j.value("task", std::string());
        s.variant = j.value("variant", std::string("original"));
        s.method = j.value("method", std::string("elemental"));
        s.seed = j.value("seed", std::uint64_t{0});
        s.success_name = j.value("success_name", std::string("success"));
        s.config = j.value("config", json::object());
        if (j.contains("selection") && j["selection"].is_string()) s.selection = j["selection"].get<std::string>();
        s.demo_input = j.value("demo_input", std::string("visual"));
        s.prompt_layout = j.value("prompt_layout", false);
        s.prompt_layout_note = j.value("prompt_layout_note", std::string());
        s.demo_picture_of = j.value("demo_picture_of", std::string("first"));
        s.demo_best_of = j.value("demo_best_of", 0);
        s.demo_success = num_from(j.value("demo_success", json()));
        s.demo_episode_length = num_from(j.value("demo_episode_length", json()));
        s.vlm = vlm_summary::from_json(j.value("vlm", json::object()));
        if (j.contains("iterations") && j["iterations"].is_array()) {
            s.iterations.emplace();
            for (const auto& it : j["iterations"]) s.iterations->push_back(iteration_result::from_json(it));
        }
        if (j.contains("best") && j["best"].is_object()) s.best = candidate_result::from_json(j["best"]);
        if (j.contains("epoch_success")) s.epoch_success = num_list(j["epoch_success"]);
        s.wall_seconds = num_from(j.value("wall_seconds", json()));
        s.env_steps = j.value("env_steps", std::int64_t{0});
        return s;
    }
    /// Reads DIR/summary.json; `[elemental.report.no_summary]` when there is none.
    static run_summary load(const run_dir& dir) {
        if (!dir.exists("summary.json"))
            throw io_error("elemental.report.no_summary",
                           dir.root().string() + " has no summary.json (is it a run directory, and has the run finished?)");
        return from_json(dir.read_json("summary.json"));
    }
};

/// What wrote a run's features or reward, in words (the summary's `vlm` and method): a VLM and
/// its model, the offline engineer (which says it is not a language model), raw observations,
/// the task's own reward. summary.md and the report both say it with these words.
inline std::string features_origin(const run_summary& s) {
    if (s.method == "irl") return "raw observations (every observation index is a feature; no model was asked)";
    if (s.method == "gt") return "the task's own reward (no model was asked)";
    if (s.method == "train") return "the task's own reward (elemental train --reward gt; no model was asked)";
    if (s.method == "random" || s.method == "bc") return "nothing: this method learns no reward";
    if (s.vlm.backend == "none") return "no model";
    return s.vlm.is_language_model ? "the VLM " + s.vlm.backend
                                   : s.vlm.backend + ", the offline engineer: deterministic, not a language model";
}

/// What `features_origin` speaks of: "Features" (ELEMENTAL, IRL), "Rewards" (EUREKA: the model
/// writes rewards), "Reward" (the single-policy methods).
inline std::string origin_subject(const run_summary& s) {
    if (s.method == "eureka") return "Rewards";
    if (s.method == "gt" || s.method == "train" || s.method == "random" || s.method == "bc") return "Reward";
    return "Features";
}

/// summary.md: what a person reads first.
inline std::string summary_markdown(const run_summary& s, const std::string& note) {
    std::ostringstream md;
    md << "# elemental run: " << s.task << " (method " << s.method << ")\n\n";
    if (!note.empty()) md << note << "\n\n";
    md << "- " << origin_subject(s) << " written by: " << features_origin(s) << "\n";
    if (s.vlm.backend != "none") {
        md << "- backend: " << s.vlm.backend;
        if (!s.vlm.is_language_model) md << " (deterministic, **not a language model**)";
        md << "\n";
    }
    if (s.selection) md << "- selection: " << *s.selection << "\n";
    md << "- seed: " << s.seed << "\n";
    if (s.prompt_layout) md << "- prompt: with the observation layout block (--prompt-layout)\n";
    if (!s.prompt_layout_note.empty()) md << "- prompt: " << s.prompt_layout_note << "\n";
    if (s.demo_best_of > 0)
        md << "- demonstrations: the most successful of " << s.demo_best_of << " episodes (an addition of ours; the paper's are rolled out as they come)\n";
    // A person's notes (an input beyond the paper's, opt-in): which reflection each one shaped.
    if (s.iterations)
        for (const auto& it : *s.iterations)
            if (!it.note.empty()) {
                const std::string first = it.note.substr(0, it.note.find('\n'));
                md << "- a person's note went into the reflection of iter_" << it.iteration << " (iter_" << it.iteration
                   << "/note.md): " << (first.size() > 120 ? first.substr(0, 117) + "..." : first)
                   << (first.size() < it.note.size() ? " ..." : "") << "\n";
            }
    if (s.best && s.best->eval) {
        const auto& e = *s.best->eval;
        if (s.best->dir != ".") md << "- best candidate: " << s.best->dir << "\n";
        if (s.best->train_final_success)
            md << "- " << s.success_name << " over the final 100 training steps (the paper's metric): "
               << feedback_number(*s.best->train_final_success) << "\n";
        md << "- " << s.success_name << " in evaluation rollouts: " << feedback_number(e.success)
           << " (demonstrations: " << feedback_number(s.demo_success) << ")\n";
        if (std::isfinite(e.reward_correlation))
            md << "- reward correlation with the ground truth: " << feedback_number(e.reward_correlation) << "\n";
    } else {
        md << "- no usable result\n";
    }
    return md.str();
}

/// The one writer of summary.json (and summary.md beside it).
inline void write_summary(const run_dir& dir, const run_summary& s, const std::string& note) {
    dir.write_json("summary.json", s.to_json());
    dir.write("summary.md", summary_markdown(s, note));
}

} // namespace elemental
