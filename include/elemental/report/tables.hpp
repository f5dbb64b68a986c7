#pragma once
/// \file
/// Rendering of the experiment grid's results (experiment/grid.hpp: `table_data`): Table 1
/// (task success), Table 2 (reward correlation), Table 3 (the Ant variants), the code execution
/// rate per iteration (the paper's Figure 3) and the cost per method, as Markdown, CSV, SVG and
/// one self-contained HTML page. The honesty rules are the grid's (experiment/grid.hpp).
#include <elemental/experiment/grid.hpp>
#include <elemental/report/html_parts.hpp>
#include <elemental/util/atomic_file.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace elemental {

namespace tables_detail {

using report_detail::html_escape;

inline std::string fmt(double v, int digits) {
    if (!std::isfinite(v)) return "-";
    char b[48];
    std::snprintf(b, sizeof b, "%.*f", digits, v);
    return b;
}

/// A task's column name: the paper's spelling for its nine (BallBalance, ShadowHand, ...), else
/// each word of the snake_case name capitalised (my_task: MyTask).
inline std::string pretty_task(const std::string& t) {
    if (t == "ballbalance") return "BallBalance";
    std::string s;
    bool up = true;
    for (const char c : t) {
        if (c == '_') {
            up = true;
            continue;
        }
        s += up ? static_cast<char>(std::toupper(static_cast<unsigned char>(c))) : c;
        up = false;
    }
    return s.empty() ? t : s;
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

} // namespace tables_detail

/// The row's label as printed: `[offline]` marks model-dependent rows the offline engineer made.
inline std::string row_label(const table_data& d, const table_row& r) {
    return r.label + (r.asks_model && !d.language_model ? " [offline]" : "");
}

/// One cell of a printed table: "best (mean +- sd)", "= ELEMENTAL: x †", "failed", "-".
inline std::string format_value(const seed_aggregate& a, int digits) {
    if (a.n == 0) return a.failed ? "failed" : "-";
    std::string s = tables_detail::fmt(a.best, digits);
    if (a.n > 1) s += " (" + tables_detail::fmt(a.mean, digits) + " ± " + tables_detail::fmt(a.sd, digits) + ")";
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
             "(and, for EUREKA, a mechanically written reward from the task text and layout alone: like EUREKA it "
             "never sees the demonstrations), not how a VLM would do.";
    s << "\n- Table 1 and Table 3 report the paper's number: the task's own success metric (the reference's per-step "
         "definition) averaged over the final 100 steps of training of the selected policy; for Random and BC, which "
         "train in no environment, over the final 100 of as many steps of their policy in as many worlds. The "
         "evaluation table beside it reports deterministic evaluation rollouts of the same policy (one episode per "
         "evaluation world).\n";
    s << "- IRL update: " << (d.noise_floor_rows.empty() ? std::string("the paper's Eq. 5-6 in every row")
                                                          : "the paper's Eq. 5-6, except the rows " + d.noise_floor_rows +
                                                                " (the noise floor, an addition of ours)")
      << ".\n";
    s << "- Prompt: " << (d.prompt_layout ? "the paper's inputs plus the observation layout block (--prompt-layout, an addition of ours)"
                                          : "the paper's inputs (observation code, task text, demonstration); no layout block")
      << ".\n";
    s << "- Picture of the demonstrations: "
      << (d.demo_picture_of == "first" ? std::string("the first demonstration (trajectory 0: the default)")
          : d.demo_picture_of == "mixed" ? std::string("not the same demonstration in every cell (run.demo_picture_of differs)")
                                         : "the " + d.demo_picture_of + " demonstration (--demo-picture-of " + d.demo_picture_of +
                                               ", an addition of ours; the paper does not say which it shows)")
      << ".\n";
    s << "- Demonstrations: "
      << (d.demo_best_of == 0 ? std::string("the expert's episodes as rolled out (the paper's way)")
          : d.demo_best_of < 0 ? std::string("not selected the same way in every cell (run.demo_best_of differs)")
                               : "the most successful of " + std::to_string(d.demo_best_of) + " episodes of the expert (--demo-best-of " +
                                     std::to_string(d.demo_best_of) + ", an addition of ours; the paper's are rolled out as they come)")
      << ".\n";
    if (std::isfinite(d.grid_wall_seconds)) s << "- Wall time of this invocation: " << tables_detail::fmt(d.grid_wall_seconds / 60.0, 1) << " min.\n";
    return s.str();
}

inline std::string alias_note() {
    return "† The offline engineer does not read the visual demonstration or the text demonstration, so with it this "
           "ablation is the very same computation as ELEMENTAL (same replies, same seeds) and was not rerun; the cell "
           "repeats ELEMENTAL's number. With a VLM backend the row is a separate run.";
}

/// A table with one row per method and one column per task of `d`.
inline tables_detail::text_table per_task_table(const table_data& d, std::string title) {
    tables_detail::text_table t;
    t.title = std::move(title);
    t.header = {"Method"};
    for (const auto& task : d.tasks) t.header.push_back(tables_detail::pretty_task(task));
    return t;
}

/// Digits a task's success is printed with (episode lengths: 1; metres, m/s: 2).
inline int success_digits(const std::string& task) { return task == "cartpole" || task == "ballbalance" ? 1 : 2; }

/// A success table, one row per method and one column per task (Ant: the original variant);
/// `metric` 0 (the paper's: final 100 training steps) or 4 (evaluation rollouts).
inline tables_detail::text_table success_table(const table_data& d, std::string title, int metric) {
    tables_detail::text_table t = per_task_table(d, std::move(title));
    bool alias = false;
    for (const auto& id : d.rows) {
        const auto& r = find_row(id);
        std::vector<std::string> row = {row_label(d, r)};
        for (const auto& task : d.tasks) {
            const auto a = d.aggregate(task, "original", id, metric);
            alias = alias || a.alias;
            row.push_back(format_value(a, success_digits(task)));
        }
        t.rows.push_back(std::move(row));
    }
    if (alias) t.notes.push_back(alias_note());
    return t;
}

/// Table 1 as the paper measures it: task success averaged over the final 100 training steps.
inline tables_detail::text_table table1(const table_data& d) {
    auto t = success_table(d, "Table 1: task success (the paper's metric: mean over the final 100 training steps)", 0);
    t.notes.insert(t.notes.begin(),
                   "Episode-length tasks count a step in which no episode ends as 0, as the reference does, so a policy "
                   "that never fails reads below its episode length. The evaluation table gives the final policy's "
                   "rollouts and the demonstrations' success.");
    return t;
}

/// Table 1 on evaluation rollouts of the final policy, with the demonstrations' success.
inline tables_detail::text_table table1_eval(const table_data& d) {
    auto t = success_table(d, "Table 1 (evaluation): task success of the final policy's evaluation rollouts", 4);
    std::vector<std::string> demo = {"Demonstrations (expert)"};
    for (const auto& task : d.tasks) demo.push_back(tables_detail::fmt(d.demo_success(task, "original"), success_digits(task)));
    t.rows.push_back(std::move(demo));
    const std::string from = d.demo_best_of > 0 ? "the most successful of " + std::to_string(d.demo_best_of) +
                                                      " episodes of the task's shipped expert, --demo-best-of"
                           : d.demo_best_of < 0 ? std::string("the task's shipped expert, selected differently in different cells")
                                                : std::string("rolled out from the task's shipped expert");
    t.notes.insert(t.notes.begin(), "Deterministic actions, one episode per evaluation world. Demonstrations: the success of "
                                    "the demonstrations every method learns from (" + from + "; mean over seeds).");
    return t;
}

/// Table 2: Pearson correlation of the learned (or written) reward with the ground truth on the
/// final policy's states, for the rows that learn a reward.
inline tables_detail::text_table table2(const table_data& d) {
    tables_detail::text_table t = per_task_table(d, "Table 2: reward correlation with the ground-truth reward");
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
inline std::optional<tables_detail::text_table> table3(const table_data& d) {
    if (std::find(d.tasks.begin(), d.tasks.end(), "ant") == d.tasks.end()) return std::nullopt;
    tables_detail::text_table t;
    t.title = "Table 3: generalisation on the Ant variants (task success: mean over the final 100 training steps)";
    t.header = {"Method"};
    for (const auto& v : ant_variants()) t.header.push_back(tables_detail::pretty_variant(v));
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
    for (const auto& v : ant_variants()) demo.push_back(tables_detail::fmt(d.demo_success("ant", v), 2));
    t.rows.push_back(std::move(demo));
    t.notes.push_back("Demonstrations: the success of the demonstrations of each variant (evaluation rollouts of the "
                      "expert). A variant whose demonstrations do not accomplish it (an expert of another variant) cannot "
                      "be learned from them: read its column with that row. table3_eval.csv holds the same cells' "
                      "evaluation success.");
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
inline tables_detail::text_table execution_table(const table_data& d) {
    tables_detail::text_table t;
    t.title = "Code execution rate per iteration (Figure 3)";
    std::size_t iters = 0;
    for (const auto& id : execution_rate_rows(d)) iters = std::max(iters, mean_execution_rate(d, id, false).size());
    t.header = {"Method"};
    for (std::size_t i = 0; i < iters; ++i) t.header.push_back("Iteration " + std::to_string(i + 1));
    for (const auto& id : execution_rate_rows(d)) {
        const auto first = mean_execution_rate(d, id, true), after = mean_execution_rate(d, id, false);
        std::vector<std::string> row = {row_label(d, find_row(id))};
        for (std::size_t i = 0; i < iters; ++i)
            row.push_back(i < first.size() ? tables_detail::fmt(100 * first[i], 0) + "% (" + tables_detail::fmt(100 * after[i], 0) + "%)" : "-");
        t.rows.push_back(std::move(row));
    }
    t.notes.push_back("Share of the samples of an iteration whose code compiled and passed the sandboxed probe on the first "
                      "try (in parentheses: after up to max_repairs re-prompts with the diagnostic), mean over tasks and seeds.");
    if (!d.language_model)
        t.notes.push_back("The offline engineer writes code that always compiles, so its 100% says nothing about a VLM.");
    return t;
}

/// Wall time and environment steps per method (the paper's runtime comparison).
inline tables_detail::text_table cost_table(const table_data& d) {
    tables_detail::text_table t =
        per_task_table(d, "Cost per run: wall minutes / million training environment steps (mean over seeds)");
    for (const auto& id : d.rows) {
        std::vector<std::string> row = {row_label(d, find_row(id))};
        for (const auto& task : d.tasks) {
            const auto w = d.aggregate(task, "original", id, 2), s = d.aggregate(task, "original", id, 3);
            if (w.n == 0) row.push_back(w.failed ? "failed" : "-");
            else if (w.alias) row.push_back("(not rerun) †");
            else row.push_back(tables_detail::fmt(w.mean / 60.0, 1) + " / " + tables_detail::fmt(s.mean / 1e6, 2));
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
    s << table1(d).markdown() << "\n" << table1_eval(d).markdown() << "\n" << table2(d).markdown() << "\n";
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
                s << task << "," << v << "," << id << "," << tables_detail::csv_field(r.label) << "," << a.n << ","
                  << tables_detail::fmt(a.best, 4) << "," << tables_detail::fmt(a.mean, 4) << "," << tables_detail::fmt(a.sd, 4) << "," << a.failed
                  << "," << (a.alias ? "yes" : "no") << "," << tables_detail::csv_field(model ? d.vlm : "none") << ","
                  << (model ? (d.language_model ? "yes" : "no (offline engineer)") : "n/a") << ","
                  << tables_detail::csv_field(d.budget_name) << "\n";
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
            s << id << "," << i + 1 << "," << tables_detail::fmt(first[i], 4) << "," << tables_detail::fmt(after[i], 4) << ","
              << tables_detail::csv_field(d.vlm) << "," << (d.language_model ? "yes" : "no (offline engineer)") << "\n";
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
    return report_detail::svg_lines(series, std::string("code execution rate per iteration (x: iteration 1..n)") +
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
    h << "<div class='note'><pre style='white-space:pre-wrap;font-family:inherit'>" << report_detail::html_escape(pre) << "</pre></div>";
    h << table1(d).html() << table1_eval(d).html() << table2(d).html();
    if (auto t3 = table3(d)) h << t3->html();
    if (!execution_rate_rows(d).empty()) h << execution_table(d).html() << execution_svg(d);
    h << cost_table(d).html() << "</body></html>\n";
    return h.str();
}

/// Writes tables.md, table1/2/3.{md,csv}, table1_eval.{md,csv}, table3_eval.csv, execution_rate.{md,csv,svg}, cost.md and tables.html
/// under `out`.
inline void write_tables(const std::filesystem::path& out, const table_data& d) {
    write_file_atomic(out / "tables.md", tables_markdown(d));
    const std::string pre = "# elemental tables\n\n" + table_preamble(d) + "\n";
    write_file_atomic(out / "table1.md", pre + table1(d).markdown());
    write_file_atomic(out / "table1.csv", metric_csv(d, 0));
    write_file_atomic(out / "table1_eval.md", pre + table1_eval(d).markdown());
    write_file_atomic(out / "table1_eval.csv", metric_csv(d, 4));
    write_file_atomic(out / "table2.md", pre + table2(d).markdown());
    write_file_atomic(out / "table2.csv", metric_csv(d, 1));
    if (auto t3 = table3(d)) {
        write_file_atomic(out / "table3.md", pre + t3->markdown());
        write_file_atomic(out / "table3.csv", metric_csv(d, 0, true));
        write_file_atomic(out / "table3_eval.csv", metric_csv(d, 4, true));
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
