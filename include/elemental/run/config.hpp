#pragma once
/// \file
/// A run's resolved configuration: the task's config file (tasks/<task>/config.json, or one a
/// user gives) with the run's choices applied: the `run` section (`run_settings`: task, method,
/// VLM, demo input, cost cap, the user's own demonstrations) and the loop overrides. The
/// resolved config is what config.json in the run directory holds; a run directory with
/// recorded work is continued only by the same configuration (`open_run`).
#include <elemental/demo/rollout.hpp>
#include <elemental/loop/elemental_loop.hpp>
#include <elemental/loop/prompts.hpp>
#include <elemental/util/config.hpp>
#include <elemental/util/config_fields.hpp>
#include <elemental/util/paths.hpp>
#include <elemental/util/run_dir.hpp>

#include <filesystem>
#include <iostream>
#include <string>

namespace elemental {

/// Section `key` of a config, or null (every reader then yields its defaults).
inline const json& config_section(const json& j, const char* key) {
    static const json null_json;
    return j.is_object() && j.contains(key) ? j.at(key) : null_json;
}

/// The `run` section: what a run is, beyond the task's and the loop's settings.
struct run_settings {
    std::string task = "cartpole";
    std::string method = "elemental"; ///< run/methods.hpp: random | bc | irl | eureka | gt | elemental
    std::string vlm = "offline";      ///< offline | openai | openai:MODEL | replay:DIR
    std::string demo_input = "visual";
    double max_cost = 0;              ///< USD; 0 = no cap
    std::string demos;                ///< a dataset directory of the user's (demo/dataset.hpp format); "" = the expert's
    std::string demo_picture;         ///< the picture of those demonstrations (PNG); "" = none
    /// Which of the expert's demonstrations the run's picture (and text demonstration) shows:
    /// first (trajectory 0, the default), best or longest (demo::picture_choice). An addition of
    /// ours: the paper does not say which demonstration its picture shows.
    std::string demo_picture_of = "first";
    /// An addition of ours (0: off, the paper's way, the expert's first demonstrations): roll
    /// out this many episodes of the expert and learn from its most successful ones (as many as
    /// the paper's five; `rollout_options::best_of`), for an expert that succeeds in only some
    /// episodes. Not for the user's own demonstrations (`demos`).
    int demo_best_of = 0;
    /// Adds the observation layout block (named index ranges, failure limits) to the model's
    /// prompts: an addition of ours, off by default (the paper's prompt has the observation code,
    /// the task text and the demonstration).
    bool prompt_layout = false;

    static const config_fields<run_settings>& fields() {
        using C = run_settings;
        static const config_fields<C> f{
            string_field<C>("task", &C::task, {}, "Task name (see `elemental tasks`)", "task"),
            string_field<C>("method", &C::method, {}, "elemental (default) | random | bc | irl | eureka | gt", "method"),
            string_field<C>("vlm", &C::vlm, {}, "offline (default) | openai | openai:MODEL | replay:DIR", "vlm"),
            string_field<C>("demo_input", &C::demo_input, {"visual", "none", "text", "random_visual"},
                            "visual (default) | none | text | random_visual (ablations)", "demo-input"),
            number_field<C>("max_cost", &C::max_cost, 0.0, 1e9,
                            "Stop cleanly once the VLM's estimated cost reaches this many USD (0 = no cap)", "max-cost"),
            string_field<C>("demos", &C::demos, {}, "Your own demonstrations: a dataset directory (README, Demonstrations)", "demos"),
            string_field<C>("demo_picture", &C::demo_picture, {}, "A PNG picture of those demonstrations (the visual input)",
                            "demo-picture"),
            string_field<C>("demo_picture_of", &C::demo_picture_of, {"first", "best", "longest"},
                            "Addition of ours: which expert demonstration the picture shows: first (default), best "
                            "(highest success) or longest",
                            "demo-picture-of"),
            number_field<C>("demo_best_of", &C::demo_best_of, 0, 100000,
                            "Addition of ours: roll out this many episodes of the expert and learn from its 5 most "
                            "successful (0: off, the first 5)",
                            "demo-best-of"),
            bool_field<C>("prompt_layout", &C::prompt_layout,
                          "Addition of ours: also give the model the observation layout block (named index ranges)",
                          "prompt-layout"),
        };
        return f;
    }
    static run_settings from_json(const json& j) {
        run_settings r = fields().read(j, "run");
        r.check();
        return r;
    }
    /// The settings that only make sense together: `demo_best_of` selects among the expert's
    /// episodes, at least as many as it keeps; it has nothing to select from in the user's own.
    void check() const {
        if (demo_best_of == 0) return;
        rollout_options ro;
        if (demo_best_of < ro.num_demos)
            throw config_error("elemental.config.range", "run.demo_best_of = " + std::to_string(demo_best_of) +
                                                             " must be 0 (off) or at least the " + std::to_string(ro.num_demos) +
                                                             " demonstrations a run keeps");
        if (!demos.empty())
            throw config_error("elemental.config.choice", "run.demo_best_of = " + std::to_string(demo_best_of) +
                                                              " selects among the expert's episodes; it cannot be used with run.demos = " +
                                                              demos);
    }
    [[nodiscard]] json to_json() const {
        json j = fields().write(*this);
        // Absent unless used, so that a run on the expert's demonstrations keeps its config.
        if (demos.empty()) j.erase("demos");
        if (demo_picture.empty()) j.erase("demo_picture");
        if (demo_picture_of == "first") j.erase("demo_picture_of");
        if (demo_best_of == 0) j.erase("demo_best_of");
        return j;
    }
    [[nodiscard]] elemental::demo_input input() const {
        using in = elemental::demo_input;
        if (demo_input == "none") return in::none;
        if (demo_input == "text") return in::text;
        if (demo_input == "random_visual") return in::random_visual;
        return in::visual;
    }
};

/// The task's config: tasks/<task>/config.json under the data root, or the file given.
inline json load_task_config(const std::string& task, const std::string& path = "") {
    json cfg;
    if (path.empty()) {
        // A task without a config file runs on its reference defaults.
        const std::filesystem::path p = data_root() / "tasks" / task / "config.json";
        cfg = std::filesystem::exists(p) ? read_json_file(p) : json::object();
    } else {
        cfg = read_json_file(path);
    }
    if (!cfg.is_object()) throw config_error("elemental.config.type", "the config of " + task + " must be a JSON object");
    return cfg;
}

/// What a caller asks for: the task config (file or already loaded), the run section, a
/// variant, loop overrides (keys of the `loop` section) and the seed.
struct run_request {
    run_settings run;
    std::string config_path;  ///< "" = tasks/<task>/config.json
    std::string variant;      ///< "" = the config's
    json loop = json::object(); ///< loop overrides
    std::uint64_t seed = 42;
};

/// The resolved config of a run: the task's config with the request applied and checked.
inline json resolve_run_config(const run_request& q) {
    json cfg = load_task_config(q.run.task, q.config_path);
    json& loop = cfg["loop"];
    if (loop.is_null()) loop = json::object();
    if (!q.variant.empty()) cfg["task"]["variant"] = q.variant;
    for (auto it = q.loop.begin(); it != q.loop.end(); ++it) loop[it.key()] = it.value();
    loop["seed"] = q.seed;
    (void)loop_config::from_json(loop);  // bad overrides fail here, before anything is written
    cfg["run"] = q.run.to_json();
    (void)run_settings::from_json(cfg["run"]);
    return cfg;
}

/// Whether a run directory holds recorded work (a finished candidate or a summary): only then
/// does its configuration guard it against another one.
inline bool has_recorded_work(const std::filesystem::path& root) {
    namespace fs = std::filesystem;
    if (fs::exists(root / "summary.json")) return true;
    std::error_code ec;
    for (auto it = fs::recursive_directory_iterator(root, ec); !ec && it != fs::recursive_directory_iterator(); it.increment(ec))
        if (it->path().filename() == "result.json") return true;
    return false;
}

/// Opens `root` for the resolved config `cfg`: a new directory gets config.json; the same
/// configuration again continues its own run; a directory with recorded work under another
/// configuration is refused (`[elemental.run.exists]`), one without any is started afresh.
inline void open_run(const std::filesystem::path& root, const json& cfg) {
    const run_dir dir(root);
    if (dir.exists("config.json")) {
        if (dir.read_json("config.json") == cfg) {
            std::cerr << "elemental: " << root.string() << " holds this run already: resuming it\n";
            return;
        }
        if (has_recorded_work(root))
            throw io_error("elemental.run.exists", root.string() + " holds a run with another configuration: use --resume " +
                                                       root.string() + " to continue it, or --out for a new directory");
        std::cerr << "elemental: " << root.string() << " held another configuration but no finished work: starting afresh\n";
        std::error_code ec;
        std::filesystem::remove_all(root / "demos", ec);
        for (const char* f : {"demo.png", "random_demo.png", "text_demo.txt", "vlm_usage.json", "wall.json"})
            std::filesystem::remove(root / f, ec);
    }
    dir.write_json("config.json", cfg);
}

/// The first iteration of the run in `root` (resolved config `cfg`) whose reflection is still to
/// be made (replies not recorded, iteration >= 1), or -1 when none is left (or the method does not
/// reflect): the iteration a note given now would shape (loop/human_note.hpp).
inline int next_reflection(const std::filesystem::path& root, const json& cfg) {
    const run_settings rs = run_settings::from_json(config_section(cfg, "run"));
    const loop_config l = loop_config::from_json(config_section(cfg, "loop"));
    if (rs.method != "elemental" || !l.reflection) return -1;
    for (int it = 1; it < l.iterations; ++it)
        if (!std::filesystem::exists(root / ("iter_" + std::to_string(it)) / "replies.json")) return it;
    return -1;
}

/// Checks that a note given with `option` (e.g. "--feedback notes.md") will shape a reflection of
/// the run in `root`; throws `[elemental.feedback.unused]` saying why not.
inline void check_note_has_a_reflection(const std::filesystem::path& root, const json& cfg, const std::string& option) {
    if (next_reflection(root, cfg) >= 0) return;
    const run_settings rs = run_settings::from_json(config_section(cfg, "run"));
    const loop_config l = loop_config::from_json(config_section(cfg, "loop"));
    std::string why;
    if (rs.method != "elemental") why = "method " + rs.method + " takes no note (only elemental's self-reflection does)";
    else if (!l.reflection) why = "the run has no self-reflection (--no-reflection)";
    else
        why = "the run has " + std::to_string(l.iterations) + " iteration(s) and no reflection left to make (add iterations: --iterations " +
              std::to_string(l.iterations + 1) + (std::filesystem::exists(root / "config.json") ? " with --resume)" : ")");
    throw config_error("elemental.feedback.unused", option + ": " + why);
}

/// The config that continues the run in `root` (resolved config `cfg`) with `iterations` in all:
/// more than it has adds iterations (every recorded unit stays and is read back, and the first
/// added iteration reflects on the last recorded one's best, as an uninterrupted run with that
/// many iterations would); fewer is refused with `[elemental.config.range]`. The caller writes it
/// to ROOT/config.json before running, so that a later --resume continues the longer run.
inline json config_with_iterations(const std::filesystem::path& root, json cfg, int iterations) {
    const loop_config before = loop_config::from_json(config_section(cfg, "loop"));
    if (iterations == before.iterations) return cfg;
    if (iterations < before.iterations)
        throw config_error("elemental.config.range", "--iterations " + std::to_string(iterations) + " with --resume " + root.string() +
                                                         ": the run has " + std::to_string(before.iterations) +
                                                         " iterations; a run is continued with more, never fewer");
    cfg["loop"]["iterations"] = iterations;
    (void)loop_config::from_json(cfg["loop"]);  // the range check
    return cfg;
}

/// The resolved config of the run in `root` (for --resume).
inline json read_run_config(const std::filesystem::path& root) {
    if (!std::filesystem::exists(root / "config.json"))
        throw io_error("elemental.run.resume", "--resume " + root.string() + ": no config.json there (not a run directory)");
    return read_json_file(root / "config.json");
}

} // namespace elemental
