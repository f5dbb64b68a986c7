#pragma once
/// \file
/// The paper's tables from a grid of run directories (`elemental table`): which rows exist and
/// which run makes each (`table_rows`), the budgets (`table_budget`), reading a cell's
/// summary.json (`read_cell`), and rendering Table 1 (task success), Table 2 (reward
/// correlation), Table 3 (the Ant variants), the code execution rate per iteration (the paper's
/// Figure 3) and the cost per method, as Markdown, CSV and one self-contained HTML page.
///
/// Honesty rules the renderers enforce:
/// - every output states the budget, the seeds and the VLM backend; rows whose numbers depend on
///   the model are marked `[offline]` when the offline engineer (not a language model) wrote
///   them, in every format;
/// - an ablation that removes an input the offline engineer never reads (the image, the text
///   demonstration) is not rerun under it: the row shows ELEMENTAL's number marked "= ELEMENTAL"
///   and a footnote says why, instead of a difference that means nothing;
/// - a cell that failed says "failed", a cell not run says "-"; nothing is filled in.
/// Values are the best over seeds, as the paper reports, with mean +- sd beside them when there
/// is more than one seed.
#include <elemental/baselines/methods.hpp>
#include <elemental/report/html.hpp>
#include <elemental/util/atomic_file.hpp>
#include <elemental/util/config.hpp>
#include <elemental/util/error.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace elemental {

/// One row of the paper's tables and the run that makes it.
struct table_row {
    std::string id;            ///< as `--methods` names it: "no_grad_norm"
    std::string label;         ///< as the paper prints it: "w/o Gradient Normalization"
    std::string method;        ///< `elemental run --method`
    json loop;                 ///< loop settings the row changes (an ablation's flag)
    std::string demo_input = "visual";
    bool asks_model = false;   ///< its numbers depend on the VLM backend
    bool learns_reward = false; ///< reward correlation is defined (Table 2)
    bool input_unread_offline = false; ///< removes an input the offline engineer does not read
};

/// The rows of Table 1 in the paper's order.
inline const std::vector<table_row>& table_rows() {
    static const std::vector<table_row> rows = {
        {"random", "Random (LB)", "random", json::object(), "visual", false, false, false},
        {"bc", "BC", "bc", json::object(), "visual", false, false, false},
        {"irl", "IRL", "irl", json::object(), "visual", false, true, false},
        {"eureka", "EUREKA", "eureka", json::object(), "visual", true, true, false},
        {"elemental", "ELEMENTAL (Ours)", "elemental", json::object(), "visual", true, true, false},
        {"no_reflection", "w/o Self-Reflection", "elemental", json{{"reflection", false}}, "visual", true, true, false},
        {"no_grad_norm", "w/o Gradient Normalization", "elemental", json{{"normalize_gradient", false}}, "visual", true, true, false},
        {"no_weight_norm", "w/o Weight Normalization", "elemental", json{{"normalize_weights", false}}, "visual", true, true, false},
        {"no_visual", "w/o Visual Input", "elemental", json::object(), "none", true, true, true},
        {"text_demo", "w/ Text Demo", "elemental", json::object(), "text", true, true, true},
        {"random_visual", "w/ Random Visual Demo", "elemental", json::object(), "random_visual", true, true, true},
        {"gt", "GT Reward (UB)", "gt", json::object(), "visual", false, false, false},
    };
    return rows;
}

/// The row called `id`; throws `[elemental.config.choice]` listing the known ids.
inline const table_row& find_row(const std::string& id) {
    for (const auto& r : table_rows())
        if (r.id == id) return r;
    std::string known;
    for (const auto& r : table_rows()) known += (known.empty() ? "" : ", ") + r.id;
    throw config_error("elemental.config.choice", "--methods: \"" + id + "\" is not one of: all, " + known);
}

/// Rows of Table 3 and the Ant variants it compares (the paper's generalisation study).
inline const std::vector<std::string>& table3_rows() {
    static const std::vector<std::string> v = {"eureka", "elemental", "no_visual"};
    return v;
}
inline const std::vector<std::string>& ant_variants() {
    static const std::vector<std::string> v = {"original", "reversed_obs", "low_gravity", "backward"};
    return v;
}

/// A budget of the grid: config sections merged into every cell's config ("loop", "ppo", "bc",
/// "gt", "eureka"), with per-task overrides under "tasks".
struct table_budget {
    std::string name;
    json spec;

    /// The default budget: made so that `elemental table --tasks cartpole --methods all
    /// --seeds 1` runs in well under 45 minutes on a shared 2-core machine (README, "Tables"):
    /// the paper's 3 iterations x 3 samples and m = 5, with k = 16 PPO epochs of 256 worlds x 16
    /// steps per IRL iteration (80 epochs, 0.33M steps per candidate; PPO on the ground truth
    /// reaches 499 on Cartpole with that for seeds 42-44).
    static json small_spec() {
        return json::parse(R"({
          "loop": {"iterations": 3, "samples": 3, "irl_iterations": 5, "policy_epochs": 16,
                   "train_envs": 256, "eval_envs": 32},
          "bc": {"epochs": 200},
          "tasks": {
            "ant": {"loop": {"iterations": 2, "samples": 2, "irl_iterations": 3, "policy_epochs": 30,
                             "train_envs": 128, "eval_envs": 16}}
          }
        })");
    }
    /// The paper's hyperparameter table: 3 iterations, 3 samples, m = 5, k = 500.
    static json paper_spec() {
        return json::parse(R"({
          "loop": {"iterations": 3, "samples": 3, "irl_iterations": 5, "policy_epochs": 500},
          "tasks": {"ant": {"loop": {"train_envs": 128, "eval_envs": 32}}}
        })");
    }

    /// `small`, `paper`, a JSON object (inline, starting with '{') or the path of a JSON file.
    static table_budget parse(const std::string& arg) {
        table_budget b;
        if (arg == "small") {
            b.name = "small";
            b.spec = small_spec();
        } else if (arg == "paper") {
            b.name = "paper";
            b.spec = paper_spec();
        } else if (!arg.empty() && arg.front() == '{') {
            b.spec = json::parse(arg, nullptr, false);
            if (b.spec.is_discarded())
                throw config_error("elemental.config.budget", "--budget is not valid JSON: " + arg.substr(0, 200));
            b.name = "custom";
        } else if (std::filesystem::exists(arg)) {
            b.spec = read_json_file(arg);
            b.name = std::filesystem::path(arg).stem().string();
        } else {
            throw config_error("elemental.config.budget",
                               "--budget \"" + arg + "\" is not small, paper, a JSON object or a JSON file");
        }
        if (!b.spec.is_object()) throw config_error("elemental.config.budget", "--budget must be a JSON object");
        if (b.spec.contains("name") && b.spec["name"].is_string()) b.name = b.spec["name"].get<std::string>();
        for (const auto& [k, v] : b.spec.items())
            if (k != "name" && k != "tasks" && k != "loop" && k != "ppo" && k != "bc" && k != "gt" && k != "eureka")
                throw config_error("elemental.config.budget",
                                   "--budget has a key \"" + k + "\"; allowed: name, loop, ppo, bc, gt, eureka, tasks");
        return b;
    }

    /// The config sections of `task`: the defaults, then the task's overrides, key by key.
    [[nodiscard]] json sections_for(const std::string& task) const {
        json out = json::object();
        for (const char* s : {"loop", "ppo", "bc", "gt", "eureka"})
            if (spec.contains(s)) out[s] = spec[s];
        if (spec.contains("tasks") && spec["tasks"].contains(task))
            for (const auto& [k, v] : spec["tasks"][task].items()) {
                if (!out.contains(k)) out[k] = json::object();
                out[k].update(v);
            }
        return out;
    }

    /// One line per task: "cartpole: iterations 3, samples 3, ...".
    [[nodiscard]] std::string describe(const std::vector<std::string>& tasks) const {
        std::string s;
        for (const auto& t : tasks) {
            s += "  - " + t + ":";
            const json sec = sections_for(t);
            bool first = true;
            for (const auto& [name, body] : sec.items())
                for (const auto& [k, v] : body.items()) {
                    s += std::string(first ? " " : ", ") + (name == "loop" ? "" : name + ".") + k + " " + v.dump();
                    first = false;
                }
            s += "\n";
        }
        return s;
    }
};

/// One cell to run (or to alias).
struct grid_cell {
    std::string task, variant, row;
    std::uint64_t seed = 0;
    bool alias = false; ///< not run: repeats ELEMENTAL's cell (see the file comment)
};

/// The grid: Table 1/2 cells for every task and row, Table 3 cells for ant's variants.
inline std::vector<grid_cell> plan_grid(const std::vector<std::string>& tasks, const std::vector<std::string>& rows,
                                        const std::vector<std::uint64_t>& seeds, bool language_model) {
    std::vector<grid_cell> cells;
    std::set<std::string> seen;
    auto add = [&](const std::string& t, const std::string& v, const std::string& r, std::uint64_t s) {
        const bool alias = !language_model && find_row(r).input_unread_offline;
        const std::string key = t + "/" + v + "/" + r + "/" + std::to_string(s);
        if (!seen.insert(key).second) return;
        if (alias) {
            const std::string dep = t + "/" + v + "/elemental/" + std::to_string(s);
            if (seen.insert(dep).second) cells.push_back({t, v, "elemental", s, false});
        }
        cells.push_back({t, v, r, s, alias});
    };
    for (const auto& t : tasks)
        for (const auto& r : rows)
            for (auto s : seeds) add(t, "original", r, s);
    for (const auto& t : tasks) {
        if (t != "ant") continue;
        for (const auto& v : ant_variants()) {
            if (v == "original") continue;
            for (const auto& r : table3_rows())
                if (std::find(rows.begin(), rows.end(), r) != rows.end())
                    for (auto s : seeds) add(t, v, r, s);
        }
    }
    // Dependencies first: an alias reads the ELEMENTAL cell of the same task, variant and seed.
    std::stable_partition(cells.begin(), cells.end(), [](const grid_cell& c) { return !c.alias; });
    return cells;
}

/// One cell of the grid: (task, variant, row, seed) and what its run directory says.
struct cell_result {
    enum class state { done, failed, missing, alias };
    std::string task, variant = "original", row;
    std::uint64_t seed = 0;
    state status = state::missing;
    double success = NAN, episode_length = NAN, reward_correlation = NAN, wall_seconds = NAN;
    double demo_success = NAN; ///< the demonstrations' own success (what the methods learn from)
    std::int64_t env_steps = 0;
    std::string backend = "none";
    bool language_model = false;
    std::vector<double> exec_rate, exec_rate_first_try;
    std::string error; ///< why it failed
};

/// Where a cell's run directory lives under the grid's root.
inline std::filesystem::path cell_dir(const std::filesystem::path& root, const std::string& task, const std::string& variant,
                                      const std::string& row, std::uint64_t seed) {
    std::filesystem::path p = root / task;
    if (variant != "original") p /= variant;
    return p / row / ("seed" + std::to_string(seed));
}

/// A cell is finished when its summary.json has been completed by `elemental run` (stamped
/// with the wall time); anything less is resumed.
inline bool cell_finished(const std::filesystem::path& dir) {
    const auto f = dir / "summary.json";
    if (!std::filesystem::exists(f)) return false;
    const json j = json::parse(read_file(f), nullptr, false);
    return j.is_object() && j.contains("wall_seconds");
}

/// Reads a cell's result from its run directory.
inline cell_result read_cell(const std::filesystem::path& dir, cell_result c) {
    if (cell_finished(dir)) {
        const json s = read_json_file(dir / "summary.json");
        c.status = cell_result::state::done;
        if (s.contains("best") && s["best"].is_object() && s["best"].contains("eval")) {
            const json& e = s["best"]["eval"];
            c.success = num_from(e.value("success", json()));
            c.episode_length = num_from(e.value("episode_length", json()));
            c.reward_correlation = num_from(e.value("reward_correlation", json()));
        } else {
            c.status = cell_result::state::failed;
            c.error = "no usable candidate";
        }
        c.wall_seconds = num_from(s.value("wall_seconds", json()));
        c.demo_success = num_from(s.value("demo_success", json()));
        c.env_steps = s.value("env_steps", std::int64_t{0});
        if (s.contains("vlm") && s["vlm"].is_object()) {
            c.backend = s["vlm"].value("backend", std::string("none"));
            c.language_model = s["vlm"].value("is_language_model", false);
        }
        c.exec_rate = code_execution_rates(s, false);
        c.exec_rate_first_try = code_execution_rates(s, true);
    } else if (std::filesystem::exists(dir / "failed.json")) {
        c.status = cell_result::state::failed;
        const json f = read_json_file(dir / "failed.json");
        c.error = f.value("error", std::string("failed"));
    }
    return c;
}

/// Best, mean and spread over the seeds of one (task, variant, row).
struct seed_aggregate {
    int n = 0, failed = 0, missing = 0;
    bool alias = false;
    double best = NAN, mean = NAN, sd = NAN;
};

/// Everything the renderers need.
struct table_data {
    std::vector<std::string> tasks;
    std::vector<std::string> rows;        ///< row ids asked for, in table_rows() order
    std::vector<std::uint64_t> seeds;
    std::string budget_name, budget_text; ///< name and `table_budget::describe`
    std::string vlm;                      ///< the --vlm the grid ran with
    bool language_model = true;           ///< false: the offline engineer wrote the model rows
    std::vector<cell_result> cells;
    double grid_wall_seconds = NAN;       ///< this invocation's wall time (NaN when unknown)

    /// Mean success of the demonstrations the (task, variant) cells learned from (NaN if none).
    [[nodiscard]] double demo_success(const std::string& task, const std::string& variant) const {
        double sum = 0;
        int n = 0;
        for (const auto& c : cells)
            if (c.task == task && c.variant == variant && std::isfinite(c.demo_success)) {
                sum += c.demo_success;
                ++n;
            }
        return n ? sum / n : NAN;
    }

    [[nodiscard]] const cell_result* find(const std::string& task, const std::string& variant, const std::string& row,
                                          std::uint64_t seed) const {
        for (const auto& c : cells)
            if (c.task == task && c.variant == variant && c.row == row && c.seed == seed) return &c;
        return nullptr;
    }

    /// Over seeds: `metric` 0 success, 1 reward correlation, 2 wall seconds, 3 env steps.
    [[nodiscard]] seed_aggregate aggregate(const std::string& task, const std::string& variant, const std::string& row,
                                           int metric) const {
        seed_aggregate a;
        std::vector<double> v;
        for (auto seed : seeds) {
            const cell_result* c = find(task, variant, row, seed);
            if (!c || c->status == cell_result::state::missing) {
                ++a.missing;
                continue;
            }
            if (c->status == cell_result::state::failed) {
                ++a.failed;
                continue;
            }
            if (c->status == cell_result::state::alias) a.alias = true;
            const double x = metric == 0 ? c->success
                           : metric == 1 ? c->reward_correlation
                           : metric == 2 ? c->wall_seconds
                                         : static_cast<double>(c->env_steps);
            if (std::isfinite(x)) v.push_back(x);
        }
        a.n = static_cast<int>(v.size());
        if (v.empty()) return a;
        a.best = *std::max_element(v.begin(), v.end());
        double s = 0;
        for (double x : v) s += x;
        a.mean = s / a.n;
        double q = 0;
        for (double x : v) q += (x - a.mean) * (x - a.mean);
        a.sd = a.n > 1 ? std::sqrt(q / (a.n - 1)) : 0.0;
        return a;
    }
};

namespace detail {

inline std::string fmt(double v, int digits) {
    if (!std::isfinite(v)) return "-";
    char b[48];
    std::snprintf(b, sizeof b, "%.*f", digits, v);
    return b;
}

inline std::string pretty_task(const std::string& t) {
    if (t == "cartpole") return "Cartpole";
    if (t == "ant") return "Ant";
    std::string s = t;
    if (!s.empty()) s[0] = static_cast<char>(std::toupper(static_cast<unsigned char>(s[0])));
    return s;
}

inline std::string pretty_variant(const std::string& v) {
    if (v == "original") return "Ant Original";
    if (v == "reversed_obs") return "w/ Reversed Obs";
    if (v == "low_gravity") return "w/ Lighter Gravity";
    if (v == "backward") return "Ant Running Backward";
    return v;
}

/// A table as strings, rendered to Markdown or HTML alike.
struct text_table {
    std::string title;
    std::vector<std::string> header;
    std::vector<std::vector<std::string>> rows;
    std::vector<std::string> notes;

    [[nodiscard]] std::string markdown() const {
        std::ostringstream s;
        s << "## " << title << "\n\n|";
        for (const auto& h : header) s << " " << h << " |";
        s << "\n|";
        for (std::size_t i = 0; i < header.size(); ++i) s << (i ? "---:|" : "---|");
        s << "\n";
        for (const auto& r : rows) {
            s << "|";
            for (const auto& c : r) s << " " << c << " |";
            s << "\n";
        }
        if (!notes.empty()) {
            s << "\n";
            for (const auto& n : notes) s << n << "\n";
        }
        return s.str();
    }
    [[nodiscard]] std::string html() const {
        std::ostringstream s;
        s << "<h2>" << html_escape(title) << "</h2><table><tr>";
        for (const auto& h : header) s << "<th>" << html_escape(h) << "</th>";
        s << "</tr>";
        for (const auto& r : rows) {
            s << "<tr>";
            for (std::size_t i = 0; i < r.size(); ++i)
                s << (i ? "<td>" : "<td style='text-align:left'>") << html_escape(r[i]) << "</td>";
            s << "</tr>";
        }
        s << "</table>";
        for (const auto& n : notes) s << "<p class='small'>" << html_escape(n) << "</p>";
        return s.str();
    }
};

inline std::string csv_field(const std::string& s) {
    if (s.find_first_of(",\"\n") == std::string::npos) return s;
    std::string o = "\"";
    for (char c : s) o += c == '"' ? std::string("\"\"") : std::string(1, c);
    return o + "\"";
}

} // namespace detail

/// The row's label as printed: `[offline]` marks model-dependent rows the offline engineer made.
inline std::string row_label(const table_data& d, const table_row& r) {
    return r.label + (r.asks_model && !d.language_model ? " [offline]" : "");
}

/// One cell of a printed table: "best (mean +- sd)", "= ELEMENTAL: x †", "failed", "-".
inline std::string format_value(const seed_aggregate& a, int digits) {
    if (a.n == 0) return a.failed ? "failed" : "-";
    std::string s = detail::fmt(a.best, digits);
    if (a.n > 1) s += " (" + detail::fmt(a.mean, digits) + " ± " + detail::fmt(a.sd, digits) + ")";
    if (a.failed) s += " [" + std::to_string(a.failed) + " failed]";
    if (a.alias) s = "= ELEMENTAL: " + s + " †";
    return s;
}

/// The statement every output opens with: budget, seeds, backend, what the numbers are.
inline std::string table_preamble(const table_data& d) {
    std::ostringstream s;
    s << "- Budget: **" << d.budget_name << "**\n" << d.budget_text;
    s << "- Seeds: ";
    for (std::size_t i = 0; i < d.seeds.size(); ++i) s << (i ? ", " : "") << d.seeds[i];
    s << " (" << d.seeds.size() << (d.seeds.size() == 1 ? " seed" : " seeds")
      << "); a cell is the best over seeds, as the paper reports, with mean ± sd beside it when there are several.\n";
    s << "- VLM backend: **" << d.vlm << "**";
    if (!d.language_model)
        s << ". **The rows marked [offline] were made by elemental's offline engineer, which is deterministic and "
             "NOT a language model**: their numbers say how the pipeline behaves with mechanically written features "
             "(and, for EUREKA, a mechanically written reward centred on demonstration statistics, which EUREKA "
             "itself never sees), not how a VLM would do.";
    s << "\n- Success is the task's own metric, measured by evaluation rollouts of the final (best) policy: one "
         "episode per evaluation world.\n";
    if (std::isfinite(d.grid_wall_seconds)) s << "- Wall time of this invocation: " << detail::fmt(d.grid_wall_seconds / 60.0, 1) << " min.\n";
    return s.str();
}

inline std::string alias_note() {
    return "† The offline engineer does not read the visual demonstration or the text demonstration, so with it this "
           "ablation is the very same computation as ELEMENTAL (same replies, same seeds) and was not rerun; the cell "
           "repeats ELEMENTAL's number. With a VLM backend the row is a separate run.";
}

/// A table with one row per method and one column per task of `d`.
inline detail::text_table per_task_table(const table_data& d, std::string title) {
    detail::text_table t;
    t.title = std::move(title);
    t.header = {"Method"};
    for (const auto& task : d.tasks) t.header.push_back(detail::pretty_task(task));
    return t;
}

/// Table 1: task success, one column per task (Ant: the original variant).
inline detail::text_table table1(const table_data& d) {
    detail::text_table t = per_task_table(d, "Table 1: task success");
    bool alias = false;
    for (const auto& id : d.rows) {
        const auto& r = find_row(id);
        std::vector<std::string> row = {row_label(d, r)};
        for (const auto& task : d.tasks) {
            const auto a = d.aggregate(task, "original", id, 0);
            alias = alias || a.alias;
            row.push_back(format_value(a, task == "cartpole" ? 1 : 2));
        }
        t.rows.push_back(std::move(row));
    }
    std::vector<std::string> demo = {"Demonstrations (expert)"};
    for (const auto& task : d.tasks) demo.push_back(detail::fmt(d.demo_success(task, "original"), task == "cartpole" ? 1 : 2));
    t.rows.push_back(std::move(demo));
    t.notes.push_back("Demonstrations: the success of the demonstrations every method learns from (rolled out from the "
                      "task's shipped expert; mean over seeds).");
    if (alias) t.notes.push_back(alias_note());
    return t;
}

/// Table 2: Pearson correlation of the learned (or written) reward with the ground truth on the
/// final policy's states, for the rows that learn a reward.
inline detail::text_table table2(const table_data& d) {
    detail::text_table t = per_task_table(d, "Table 2: reward correlation with the ground-truth reward");
    bool alias = false;
    for (const auto& id : d.rows) {
        const auto& r = find_row(id);
        if (!r.learns_reward) continue;
        std::vector<std::string> row = {row_label(d, r)};
        for (const auto& task : d.tasks) {
            const auto a = d.aggregate(task, "original", id, 1);
            alias = alias || a.alias;
            row.push_back(format_value(a, 2));
        }
        t.rows.push_back(std::move(row));
    }
    t.notes.push_back("Random, BC and GT learn no reward and have no row here. A '-' in a row that learns a reward means the "
                      "correlation is undefined (the reward or the ground truth was constant on the policy's states).");
    if (alias) t.notes.push_back(alias_note());
    return t;
}

/// Table 3: the Ant variants (only when the grid has ant).
inline std::optional<detail::text_table> table3(const table_data& d) {
    if (std::find(d.tasks.begin(), d.tasks.end(), "ant") == d.tasks.end()) return std::nullopt;
    detail::text_table t;
    t.title = "Table 3: generalisation on the Ant variants (task success)";
    t.header = {"Method"};
    for (const auto& v : ant_variants()) t.header.push_back(detail::pretty_variant(v));
    bool alias = false;
    for (const auto& id : table3_rows()) {
        if (std::find(d.rows.begin(), d.rows.end(), id) == d.rows.end()) continue;
        std::vector<std::string> row = {row_label(d, find_row(id))};
        for (const auto& v : ant_variants()) {
            const auto a = d.aggregate("ant", v, id, 0);
            alias = alias || a.alias;
            row.push_back(format_value(a, 2));
        }
        t.rows.push_back(std::move(row));
    }
    std::vector<std::string> demo = {"Demonstrations (expert)"};
    for (const auto& v : ant_variants()) demo.push_back(detail::fmt(d.demo_success("ant", v), 2));
    t.rows.push_back(std::move(demo));
    t.notes.push_back("Demonstrations: the success of the demonstrations of each variant. A variant whose demonstrations "
                      "do not accomplish it (an expert of another variant) cannot be learned from them: read its column "
                      "with that row.");
    if (alias) t.notes.push_back(alias_note());
    return t;
}

/// Mean code execution rate at each iteration over every finished cell of a row (all tasks,
/// variants and seeds); `first_try` counts replies that passed the checks without a repair.
inline std::vector<double> mean_execution_rate(const table_data& d, const std::string& row, bool first_try) {
    std::vector<double> sum, cnt;
    for (const auto& c : d.cells) {
        if (c.row != row || c.status != cell_result::state::done) continue;
        const auto& v = first_try ? c.exec_rate_first_try : c.exec_rate;
        if (sum.size() < v.size()) {
            sum.resize(v.size(), 0.0);
            cnt.resize(v.size(), 0.0);
        }
        for (std::size_t i = 0; i < v.size(); ++i)
            if (std::isfinite(v[i])) {
                sum[i] += v[i];
                cnt[i] += 1;
            }
    }
    for (std::size_t i = 0; i < sum.size(); ++i) sum[i] = cnt[i] > 0 ? sum[i] / cnt[i] : NAN;
    return sum;
}

/// The rows whose runs ask a model for code and so have an execution rate (ELEMENTAL, EUREKA).
inline std::vector<std::string> execution_rate_rows(const table_data& d) {
    std::vector<std::string> v;
    for (const char* id : {"elemental", "eureka"})
        if (std::find(d.rows.begin(), d.rows.end(), id) != d.rows.end()) v.push_back(id);
    return v;
}

/// Figure 3 as a table: code execution rate per iteration (first try; after repairs).
inline detail::text_table execution_table(const table_data& d) {
    detail::text_table t;
    t.title = "Code execution rate per iteration (Figure 3)";
    std::size_t iters = 0;
    for (const auto& id : execution_rate_rows(d)) iters = std::max(iters, mean_execution_rate(d, id, false).size());
    t.header = {"Method"};
    for (std::size_t i = 0; i < iters; ++i) t.header.push_back("Iteration " + std::to_string(i + 1));
    for (const auto& id : execution_rate_rows(d)) {
        const auto first = mean_execution_rate(d, id, true), after = mean_execution_rate(d, id, false);
        std::vector<std::string> row = {row_label(d, find_row(id))};
        for (std::size_t i = 0; i < iters; ++i)
            row.push_back(i < first.size() ? detail::fmt(100 * first[i], 0) + "% (" + detail::fmt(100 * after[i], 0) + "%)" : "-");
        t.rows.push_back(std::move(row));
    }
    t.notes.push_back("Share of the samples of an iteration whose code compiled and passed the sandboxed probe on the first "
                      "try (in parentheses: after up to max_repairs re-prompts with the diagnostic), mean over tasks and seeds.");
    if (!d.language_model)
        t.notes.push_back("The offline engineer writes code that always compiles, so its 100% says nothing about a VLM.");
    return t;
}

/// Wall time and environment steps per method (the paper's runtime comparison).
inline detail::text_table cost_table(const table_data& d) {
    detail::text_table t =
        per_task_table(d, "Cost per run: wall minutes / million training environment steps (mean over seeds)");
    for (const auto& id : d.rows) {
        std::vector<std::string> row = {row_label(d, find_row(id))};
        for (const auto& task : d.tasks) {
            const auto w = d.aggregate(task, "original", id, 2), s = d.aggregate(task, "original", id, 3);
            if (w.n == 0) row.push_back(w.failed ? "failed" : "-");
            else if (w.alias) row.push_back("(not rerun) †");
            else row.push_back(detail::fmt(w.mean / 60.0, 1) + " / " + detail::fmt(s.mean / 1e6, 2));
        }
        t.rows.push_back(std::move(row));
    }
    t.notes.push_back("Steps count training only (evaluation rollouts are not counted; random and BC train in no "
                      "environment). Wall time counts everything a run does: demonstrations, JIT builds, training, "
                      "evaluation, pictures; on a shared machine it depends on the load.");
    return t;
}

/// Every table in one Markdown document.
inline std::string tables_markdown(const table_data& d) {
    std::ostringstream s;
    s << "# elemental: the paper's tables on our tasks\n\n" << table_preamble(d) << "\n";
    s << table1(d).markdown() << "\n" << table2(d).markdown() << "\n";
    if (auto t3 = table3(d)) s << t3->markdown() << "\n";
    if (!execution_rate_rows(d).empty()) s << execution_table(d).markdown() << "\n";
    s << cost_table(d).markdown();
    return s.str();
}

/// Long-format CSV of one metric: one line per (task, variant, row) with best, mean, sd and the
/// provenance columns (backend, language_model, budget).
inline std::string metric_csv(const table_data& d, int metric, bool variants_only = false) {
    std::ostringstream s;
    s << "task,variant,row,label,seeds,best,mean,sd,failed,same_as_elemental,vlm_backend,language_model,budget\n";
    for (const auto& task : d.tasks) {
        std::vector<std::string> variants = {"original"};
        if (variants_only) {
            if (task != "ant") continue;
            variants = ant_variants();
        }
        for (const auto& v : variants)
            for (const auto& id : d.rows) {
                const auto& r = find_row(id);
                if (metric == 1 && !r.learns_reward) continue;
                if (variants_only && std::find(table3_rows().begin(), table3_rows().end(), id) == table3_rows().end()) continue;
                const auto a = d.aggregate(task, v, id, metric);
                const bool model = r.asks_model;
                s << task << "," << v << "," << id << "," << detail::csv_field(r.label) << "," << a.n << ","
                  << detail::fmt(a.best, 4) << "," << detail::fmt(a.mean, 4) << "," << detail::fmt(a.sd, 4) << "," << a.failed
                  << "," << (a.alias ? "yes" : "no") << "," << detail::csv_field(model ? d.vlm : "none") << ","
                  << (model ? (d.language_model ? "yes" : "no (offline engineer)") : "n/a") << ","
                  << detail::csv_field(d.budget_name) << "\n";
            }
    }
    return s.str();
}

/// Execution rate per iteration as CSV.
inline std::string execution_csv(const table_data& d) {
    std::ostringstream s;
    s << "row,iteration,first_try,after_repairs,vlm_backend,language_model\n";
    for (const auto& id : execution_rate_rows(d)) {
        const auto first = mean_execution_rate(d, id, true), after = mean_execution_rate(d, id, false);
        for (std::size_t i = 0; i < after.size(); ++i)
            s << id << "," << i + 1 << "," << detail::fmt(first[i], 4) << "," << detail::fmt(after[i], 4) << ","
              << detail::csv_field(d.vlm) << "," << (d.language_model ? "yes" : "no (offline engineer)") << "\n";
    }
    return s.str();
}

/// The execution-rate chart (inline SVG): one line per method, first try and after repairs.
inline std::string execution_svg(const table_data& d) {
    std::vector<std::pair<std::string, std::vector<double>>> series;
    for (const auto& id : execution_rate_rows(d)) {
        const std::string name = find_row(id).label.substr(0, id == "elemental" ? 9 : 6) + (d.language_model ? "" : " [offl.]");
        series.emplace_back(name + " 1st", mean_execution_rate(d, id, true));
        series.emplace_back(name + " fixed", mean_execution_rate(d, id, false));
    }
    return detail::svg_lines(series, std::string("code execution rate per iteration (x: iteration 1..n)") +
                                         (d.language_model ? "" : " - offline engineer, not a language model"));
}

/// All tables on one self-contained HTML page, with the execution-rate chart.
inline std::string tables_html(const table_data& d) {
    std::ostringstream h;
    h << "<!doctype html><html><head><meta charset='utf-8'><title>elemental tables</title><style>"
         "body{font-family:sans-serif;margin:2em;max-width:1100px}table{border-collapse:collapse;margin-bottom:.5em}"
         "td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}th{background:#eee}.note{background:#fff3cd;"
         "padding:.6em;border:1px solid #e0c060}.small{font-size:90%;color:#444}</style></head><body>"
         "<h1>elemental: the paper's tables on our tasks</h1>";
    std::string pre = table_preamble(d);
    for (auto at = pre.find("**"); at != std::string::npos; at = pre.find("**")) pre.erase(at, 2);  // Markdown emphasis
    h << "<div class='note'><pre style='white-space:pre-wrap;font-family:inherit'>" << detail::html_escape(pre) << "</pre></div>";
    h << table1(d).html() << table2(d).html();
    if (auto t3 = table3(d)) h << t3->html();
    if (!execution_rate_rows(d).empty()) h << execution_table(d).html() << execution_svg(d);
    h << cost_table(d).html() << "</body></html>\n";
    return h.str();
}

/// Writes tables.md, table1/2/3.{md,csv}, execution_rate.{md,csv,svg}, cost.md and tables.html
/// under `out`.
inline void write_tables(const std::filesystem::path& out, const table_data& d) {
    write_file_atomic(out / "tables.md", tables_markdown(d));
    const std::string pre = "# elemental tables\n\n" + table_preamble(d) + "\n";
    write_file_atomic(out / "table1.md", pre + table1(d).markdown());
    write_file_atomic(out / "table1.csv", metric_csv(d, 0));
    write_file_atomic(out / "table2.md", pre + table2(d).markdown());
    write_file_atomic(out / "table2.csv", metric_csv(d, 1));
    if (auto t3 = table3(d)) {
        write_file_atomic(out / "table3.md", pre + t3->markdown());
        write_file_atomic(out / "table3.csv", metric_csv(d, 0, true));
    }
    if (!execution_rate_rows(d).empty()) {
        write_file_atomic(out / "execution_rate.md", pre + execution_table(d).markdown());
        write_file_atomic(out / "execution_rate.csv", execution_csv(d));
        // The chart alone, as an SVG file (the figure wrapper stays in the HTML page).
        const std::string fig = execution_svg(d);
        const auto a = fig.find("<svg"), e = fig.rfind("</svg>");
        if (a != std::string::npos && e != std::string::npos) write_file_atomic(out / "execution_rate.svg", fig.substr(a, e + 6 - a) + "\n");
    }
    write_file_atomic(out / "cost.md", pre + cost_table(d).markdown());
    write_file_atomic(out / "tables.html", tables_html(d));
}

} // namespace elemental
