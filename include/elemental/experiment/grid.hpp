#pragma once
/// \file
/// The experiment grid behind the paper's tables (`elemental table`): which rows exist and
/// which run makes each (`table_rows`), the budgets (`table_budget`), the cells of a grid
/// (`plan_grid`), each cell's resolved config (`cell_config`), running them (`run_grid`, over a
/// task list or a `grid_tasks`) and reading a finished cell's summary (`read_cell`) into `table_data`, which
/// report/tables.hpp renders as Table 1 (task success), Table 2 (reward correlation), Table 3
/// (the Ant variants), the code execution rate per iteration (the paper's Figure 3) and the cost
/// per method, in Markdown, CSV and one self-contained HTML page.
///
/// Honesty rules the grid and its renderers keep:
/// - every output states the budget, the seeds and the VLM backend; rows whose numbers depend on
///   the model are marked `[offline]` when the offline engineer (not a language model) wrote
///   them, in every format;
/// - an ablation that removes an input the offline engineer never reads (the image, the text
///   demonstration) is not rerun under it: the row shows ELEMENTAL's number marked "= ELEMENTAL"
///   and a footnote says why, instead of a difference that means nothing;
/// - a cell that failed says "failed", a cell not run says "-"; nothing is filled in.
/// Values are the best over seeds, as the paper reports, with mean +- sd beside them when there
/// is more than one seed.
#include <elemental/run/config.hpp>
#include <elemental/run/methods.hpp>
#include <elemental/run/summary.hpp>
#include <elemental/util/atomic_file.hpp>
#include <elemental/util/config.hpp>
#include <elemental/util/error.hpp>

#include <algorithm>
#include <chrono>
#include <iostream>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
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

/// The rows of Table 1 in the paper's order, with one row of ours after ELEMENTAL: the IRL noise
/// floor (irl_options::noise_floor), an addition measured as its own row.
inline const std::vector<table_row>& table_rows() {
    static const std::vector<table_row> rows = {
        {"random", "Random (LB)", "random", json::object(), "visual", false, false, false},
        {"bc", "BC", "bc", json::object(), "visual", false, false, false},
        {"irl", "IRL", "irl", json::object(), "visual", false, true, false},
        {"eureka", "EUREKA", "eureka", json::object(), "visual", true, true, false},
        {"elemental", "ELEMENTAL (Ours)", "elemental", json::object(), "visual", true, true, false},
        {"noise_floor", "ELEMENTAL + noise floor", "elemental", json{{"irl_noise_floor", true}}, "visual", true, true, false},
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
    /// reaches 499 on Cartpole with that for seeds 42-44), and the paper's policy network,
    /// [32, 32] ReLU. Ant: 2 iterations x 2 samples, m = 3, k = 200 epochs of 128 worlds x 16
    /// steps (1.23M steps per candidate): the least at which PPO on the ground truth, given one
    /// candidate's budget, walks (measured: 1.77 m/s over its final 100 training steps with
    /// [32, 32] ReLU, 2.25 with the task config's [128, 64, 32] ELU; README, "Ant").
    /// FrankaCabinet: the default candidate (0.33M steps) but 2 iterations x 2 samples, since a
    /// step with its 16 props' contacts costs ~700x Cartpole's (908 against 665k control steps
    /// per CPU second; README, "FrankaCabinet" and "Performance"). ShadowHand: one code sample per
    /// iteration, as the paper's hyperparameter table has it for that task (3 for the others).
    static json small_spec() {
        return json::parse(R"({
          "loop": {"iterations": 3, "samples": 3, "irl_iterations": 5, "policy_epochs": 16,
                   "train_envs": 256, "eval_envs": 32},
          "ppo": {"hidden": [32, 32], "activation": "relu"},
          "bc": {"epochs": 200},
          "tasks": {
            "ant": {"loop": {"iterations": 2, "samples": 2, "irl_iterations": 3, "policy_epochs": 200,
                             "train_envs": 128, "eval_envs": 16}},
            "franka_cabinet": {"loop": {"iterations": 2, "samples": 2, "eval_envs": 16}},
            "shadow_hand": {"loop": {"samples": 1}}
          }
        })");
    }
    /// The paper's hyperparameter table: 3 iterations, 3 samples (1 for ShadowHand), m = 5, k = 500,
    /// and its policy network for every task: fully connected [32, 32] with ReLU.
    static json paper_spec() {
        return json::parse(R"({
          "loop": {"iterations": 3, "samples": 3, "irl_iterations": 5, "policy_epochs": 500},
          "ppo": {"hidden": [32, 32], "activation": "relu"},
          "tasks": {"ant": {"loop": {"train_envs": 128, "eval_envs": 32}}, "shadow_hand": {"loop": {"samples": 1}}}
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
    /// Table 1's number, the paper's: the task's per-step success averaged over the final 100
    /// steps of training (for random and BC, of as many steps of their untrained policy).
    double success = NAN;
    /// The evaluation rollouts' success of the final (selected) policy: one episode per world.
    double eval_success = NAN;
    double episode_length = NAN, reward_correlation = NAN, wall_seconds = NAN;
    double demo_success = NAN; ///< the demonstrations' own success (what the methods learn from)
    std::int64_t env_steps = 0;
    std::string backend = "none";
    bool language_model = false;
    std::vector<double> exec_rate, exec_rate_first_try;
    bool noise_floor = false;   ///< its IRL update had the noise floor (loop.irl_noise_floor)
    bool prompt_layout = false; ///< its prompts carried the layout block (run.prompt_layout)
    std::string demo_picture_of = "first"; ///< which demonstration its picture showed (run.demo_picture_of)
    int demo_best_of = 0; ///< its demonstrations were the most successful of this many episodes (0: all)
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

/// Reads a cell's result from its run directory (its typed summary).
inline cell_result read_cell(const std::filesystem::path& dir, cell_result c) {
    if (cell_finished(dir)) {
        const run_summary s = run_summary::load(run_dir(dir));
        c.status = cell_result::state::done;
        if (s.best && s.best->eval) {
            c.success = s.best->train_final_success.value_or(NAN);
            c.eval_success = s.best->eval->success;
            c.episode_length = s.best->eval->episode_length;
            c.reward_correlation = s.best->eval->reward_correlation;
        } else {
            c.status = cell_result::state::failed;
            c.error = "no usable candidate";
        }
        c.wall_seconds = s.wall_seconds;
        c.demo_success = s.demo_success;
        c.env_steps = s.env_steps;
        c.backend = s.vlm.backend;
        c.language_model = s.vlm.is_language_model;
        c.exec_rate = s.code_execution_rates(false);
        c.exec_rate_first_try = s.code_execution_rates(true);
        c.noise_floor = s.config.is_object() && s.config.value("irl_noise_floor", false);
        c.prompt_layout = s.prompt_layout;
        c.demo_picture_of = s.demo_picture_of;
        c.demo_best_of = s.demo_best_of;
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
    std::string noise_floor_rows;         ///< labels of the rows whose IRL update had the noise floor
    bool prompt_layout = false;           ///< some cell's prompts carried the layout block
    /// Which demonstration the finished cells' pictures showed: first, best, longest, or
    /// "mixed" when the cells differ (grid_options::demo_picture_of).
    std::string demo_picture_of = "first";
    /// The finished cells' demonstrations were the most successful of this many episodes of the
    /// expert (0: the first ones, the paper's way; -1: the cells differ).
    int demo_best_of = 0;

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

    /// Over seeds: `metric` 0 success (the paper's: final 100 training steps), 1 reward
    /// correlation, 2 wall seconds, 3 env steps, 4 evaluation success.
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
                           : metric == 3 ? static_cast<double>(c->env_steps)
                                         : c->eval_success;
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

/// What `elemental table` asks for.
struct grid_options {
    std::vector<std::string> tasks{"cartpole", "ant"};
    std::vector<std::string> rows;        ///< row ids; empty = all, in table_rows() order
    std::vector<std::uint64_t> seeds{42, 43, 44};
    table_budget budget = table_budget::parse("small");
    std::filesystem::path out = "runs/table";
    std::string vlm = "offline";
    int threads = 2;
    bool plan_only = false;               ///< list the cells, run nothing
    bool prompt_layout = false;           ///< run.prompt_layout in every cell (an addition of ours)
    /// run.demo_picture_of in every cell: first (the default: trajectory 0), best or longest (an
    /// addition of ours; the paper does not say which demonstration its picture shows).
    std::string demo_picture_of = "first";
    /// run.demo_best_of in every cell (an addition of ours; 0: off, the expert's first episodes).
    int demo_best_of = 0;
};

/// The values grid_options::demo_picture_of takes; another throws `[elemental.config.choice]`
/// naming `what` (the option or key it came from).
inline void check_demo_picture_of(const std::string& v, const std::string& what) {
    // The choices are run.demo_picture_of's (run/config.hpp), so the two cannot disagree.
    const auto& fields = run_settings::fields().fields();
    const auto f = std::find_if(fields.begin(), fields.end(), [](const auto& x) { return x.key == "demo_picture_of"; });
    if (f == fields.end() || f->choices.count(v)) return;
    std::string list;
    for (const auto& c : f->choices) list += (list.empty() ? "" : ", ") + c;
    throw config_error("elemental.config.choice", what + " = \"" + v + "\" is not one of: " + list);
}

/// The row ids asked for, in table order; unknown ids throw `[elemental.config.choice]`.
inline std::vector<std::string> rows_in_table_order(const std::vector<std::string>& asked) {
    std::vector<std::string> rows;
    for (const auto& a : asked) find_row(a);
    for (const auto& r : table_rows())
        if (asked.empty() || std::find(asked.begin(), asked.end(), r.id) != asked.end()) rows.push_back(r.id);
    return rows;
}

/// The resolved config of a cell: the task's config, the row's flags and the budget.
inline json cell_config(const grid_cell& c, const table_row& row, const grid_options& o) {
    run_request q;
    q.run.task = c.task;
    q.run.vlm = o.vlm;
    q.run.method = row.method;
    q.run.demo_input = row.demo_input;
    q.run.prompt_layout = o.prompt_layout;
    q.run.demo_picture_of = o.demo_picture_of;
    q.run.demo_best_of = o.demo_best_of;
    if (c.variant != "original") q.variant = c.variant;
    q.loop["threads"] = o.threads;
    q.seed = c.seed;
    json cfg = resolve_run_config(q);
    const json sec = o.budget.sections_for(c.task);
    for (const auto& [name, body] : sec.items()) {
        if (!cfg.contains(name) || !cfg[name].is_object()) cfg[name] = json::object();
        cfg[name].update(body);
    }
    cfg["loop"].update(row.loop);  // the ablation's flag wins over the budget
    cfg["loop"]["seed"] = c.seed;
    cfg["loop"]["threads"] = o.threads;
    cfg["table"] = {{"row", row.id}, {"budget", o.budget.name}};
    return cfg;
}

/// The tables' data from the grid's finished cells (aliases read ELEMENTAL's cell).
inline table_data collect_grid(const grid_options& o, const std::vector<grid_cell>& cells) {
    table_data d;
    d.tasks = o.tasks;
    d.rows = o.rows;
    d.seeds = o.seeds;
    d.budget_name = o.budget.name;
    d.budget_text = o.budget.describe(o.tasks);
    d.vlm = o.vlm;
    d.language_model = o.vlm != "offline";
    for (const auto& c : cells) {
        cell_result base;
        base.task = c.task;
        base.variant = c.variant;
        base.row = c.row;
        base.seed = c.seed;
        if (c.alias) {
            cell_result r = read_cell(cell_dir(o.out, c.task, c.variant, "elemental", c.seed), base);
            if (r.status == cell_result::state::done) r.status = cell_result::state::alias;
            r.exec_rate.clear();
            r.exec_rate_first_try.clear();
            d.cells.push_back(r);
        } else {
            d.cells.push_back(read_cell(cell_dir(o.out, c.task, c.variant, c.row, c.seed), base));
        }
    }
    for (const auto& id : d.rows) {
        bool floor = false;
        for (const auto& c : d.cells) floor = floor || (c.row == id && c.noise_floor);
        if (floor) d.noise_floor_rows += (d.noise_floor_rows.empty() ? "" : ", ") + find_row(id).label;
    }
    bool none_read = true; // of the finished cells
    for (const auto& c : d.cells) {
        d.prompt_layout = d.prompt_layout || c.prompt_layout;
        if (c.status != cell_result::state::done && c.status != cell_result::state::alias) continue;
        if (none_read) {
            d.demo_picture_of = c.demo_picture_of;
            d.demo_best_of = c.demo_best_of;
        } else {
            if (d.demo_picture_of != c.demo_picture_of) d.demo_picture_of = "mixed";
            if (d.demo_best_of != c.demo_best_of) d.demo_best_of = -1;
        }
        none_read = false;
    }
    return d;
}

/// What running a grid did.
struct grid_outcome {
    std::vector<grid_cell> cells;
    int ran = 0, failed = 0, skipped = 0;
};

/// The tasks a grid (or a job of one) can name, resolved at run time: `check` throws
/// `[elemental.config.unknown_task]` for a name it does not know, `run` runs a cell's run
/// directory with `run_method` for the named task. `of<Tasks>()` makes one from a task_list; the
/// `elemental` command makes one from its task registry, so that the grid's own code is not
/// compiled again with every task's.
struct grid_tasks {
    std::function<void(const std::string& task)> check;
    std::function<run_summary(const std::string& task, const std::filesystem::path& dir, const json& cfg)> run;

    template <class Tasks>
    static grid_tasks of() {
        return {[](const std::string& t) { Tasks::visit(t, []<class W>(std::type_identity<W>) { return 0; }); },
                [](const std::string& t, const std::filesystem::path& dir, const json& cfg) {
                    return Tasks::visit(t, [&]<class W>(std::type_identity<W>) { return run_method<W>(dir, cfg); });
                }};
    }
};

/// Runs every unfinished cell of the grid (tasks from `tasks`): a finished cell is
/// skipped, an interrupted one resumed, a failed one (failed.json) retried, so the grid can be
/// killed and rerun at any time. A cell started with another config (a changed budget) is an
/// error naming it rather than a silent mix. Lines of progress go to `log`.
inline grid_outcome run_grid(grid_options& o, const grid_tasks& tasks, std::ostream& log) {
    if (o.tasks.empty()) throw config_error("elemental.config.range", "--tasks is empty");
    for (const auto& t : o.tasks) tasks.check(t);  // unknown task: now
    if (o.rows.empty()) o.rows = rows_in_table_order({});
    if (o.seeds.empty() || o.seeds.size() > 100)
        throw config_error("elemental.config.range", "--seeds " + std::to_string(o.seeds.size()) + " is outside [1, 100]");
    grid_outcome g;
    g.cells = plan_grid(o.tasks, o.rows, o.seeds, o.vlm != "offline");
    log << "elemental table: " << g.cells.size() << " cells under " << o.out.string() << " (budget " << o.budget.name << ", vlm "
        << o.vlm << ")\n";
    int index = 0;
    for (const auto& c : g.cells) {
        ++index;
        const std::filesystem::path dir = cell_dir(o.out, c.task, c.variant, c.row, c.seed);
        const std::string name =
            c.task + (c.variant == "original" ? "" : "/" + c.variant) + " " + c.row + " seed " + std::to_string(c.seed);
        const std::string head = "[" + std::to_string(index) + "/" + std::to_string(g.cells.size()) + "] " + name;
        if (c.alias) {
            log << head << ": not rerun (the offline engineer does not read this input; repeats ELEMENTAL)\n";
            continue;
        }
        if (cell_finished(dir)) {
            ++g.skipped;
            log << head << ": done before, skipped\n";
            continue;
        }
        const table_row& row = find_row(c.row);
        const json cfg = cell_config(c, row, o);
        if (o.plan_only) {
            log << head << ": to run in " << dir.string() << "\n";
            continue;
        }
        if (std::filesystem::exists(dir / "config.json")) {
            if (read_json_file(dir / "config.json") != cfg)
                throw config_error("elemental.table.config_changed",
                                   dir.string() + " was started with another config (budget or flags changed): use another "
                                                  "--out, or delete that cell to recompute it");
            log << head << ": resuming\n";
        } else {
            log << head << ": running\n";
            run_dir(dir).write_json("config.json", cfg);
        }
        const auto t0 = std::chrono::steady_clock::now();
        try {
            const run_summary s = tasks.run(c.task, dir, cfg);
            if (!s.best) throw error("elemental.run.no_candidate", "no candidate was usable");
            if (std::filesystem::exists(dir / "failed.json")) std::filesystem::remove(dir / "failed.json");
            ++g.ran;
        } catch (const std::exception& e) {
            ++g.failed;
            log << head << ": FAILED: " << e.what() << "\n";
            run_dir(dir).write_json("failed.json", {{"error", e.what()}});
        }
        char buf[32];
        std::snprintf(buf, sizeof buf, "%.1f", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
        log << head << ": " << buf << " s\n";
    }
    return g;
}

/// run_grid over the tasks of a task_list.
template <class Tasks>
grid_outcome run_grid(grid_options& o, std::ostream& log) {
    return run_grid(o, grid_tasks::of<Tasks>(), log);
}

} // namespace elemental
