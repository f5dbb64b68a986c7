#pragma once
// `elemental table --tasks cartpole,ant --methods all --seeds 3 --budget small|paper|<json>`:
// the paper's Table 1 (task success), Table 2 (reward correlation), Table 3 (Ant variants) and
// the code execution rate per iteration (Figure 3), reproduced on our tasks with one command.
//
// Every cell (task, variant, row, seed) is an ordinary `elemental run` directory under --out:
//   OUT/<task>[/<variant>]/<row>/seed<s>/
// A finished cell is skipped, an interrupted one resumed, a failed one (failed.json) retried,
// so the command can be killed and rerun at any time. A cell started with another config (a
// changed budget) is an error naming it rather than a silent mix. When the grid is done, the
// tables are printed and written to OUT (tables.md, table1/2/3.{md,csv},
// execution_rate.{md,csv,svg}, cost.md, tables.html), each stating budget, seeds and backend.
//
// With the offline backend, the ablations that remove an input the offline engineer does not
// read (no_visual, text_demo, random_visual) would repeat ELEMENTAL's computation exactly; they
// are not rerun, and the tables say so (baselines/table.hpp).
#include "run.hpp"
#include "train.hpp"

#include <elemental/baselines/table.hpp>

#include <chrono>
#include <memory>
#include <set>
#include <sstream>

namespace elemental::cli {

struct table_options {
    std::string tasks = "cartpole,ant";
    std::string methods = "all";
    int seeds = 3;
    std::uint64_t first_seed = 42;
    std::string budget = "small";
    std::string out = "runs/table";
    std::string vlm = "offline";
    int threads = 2;
    bool plan_only = false;
};

inline std::vector<std::string> split_list(const std::string& s) {
    std::vector<std::string> v;
    std::stringstream in(s);
    std::string item;
    while (std::getline(in, item, ','))
        if (!item.empty()) v.push_back(item);
    return v;
}

/// The resolved config of a cell: the task's config, the row's flags and the budget.
inline json cell_config(const grid_cell& c, const table_row& row, const table_budget& budget, const table_options& o) {
    run_options ro;
    ro.task = c.task;
    if (c.variant != "original") ro.variant = c.variant;
    ro.vlm = o.vlm;
    ro.seed = c.seed;
    ro.method = row.method;
    ro.demo_input = row.demo_input;
    ro.threads = o.threads;
    json cfg = resolve_run_config(ro);
    const json sec = budget.sections_for(c.task);
    for (const auto& [name, body] : sec.items()) {
        if (!cfg.contains(name) || !cfg[name].is_object()) cfg[name] = json::object();
        cfg[name].update(body);
    }
    cfg["loop"].update(row.loop);  // the ablation's flag wins over the budget
    cfg["loop"]["seed"] = c.seed;
    cfg["loop"]["threads"] = o.threads;
    cfg["table"] = {{"row", row.id}, {"budget", budget.name}};
    return cfg;
}

inline int run_table(const table_options& o) {
    const auto t_start = std::chrono::steady_clock::now();
    auto tasks = split_list(o.tasks);
    if (tasks.empty()) throw config_error("elemental.config.range", "--tasks is empty");
    for (const auto& t : tasks) with_task(t, []<class W>(std::type_identity<W>) { return 0; });  // unknown task: clear error now
    std::vector<std::string> rows;
    if (o.methods == "all") {
        for (const auto& r : table_rows()) rows.push_back(r.id);
    } else {
        const auto asked = split_list(o.methods);
        for (const auto& r : table_rows())  // table order, whatever order they were asked in
            if (std::find(asked.begin(), asked.end(), r.id) != asked.end()) rows.push_back(r.id);
        for (const auto& a : asked) find_row(a);
    }
    if (o.seeds < 1 || o.seeds > 100) throw config_error("elemental.config.range", "--seeds " + std::to_string(o.seeds) + " is outside [1, 100]");
    std::vector<std::uint64_t> seeds;
    for (int k = 0; k < o.seeds; ++k) seeds.push_back(o.first_seed + static_cast<std::uint64_t>(k));
    const table_budget budget = table_budget::parse(o.budget);
    const bool language_model = o.vlm != "offline";
    const fs::path root = o.out;
    const auto cells = plan_grid(tasks, rows, seeds, language_model);

    std::cerr << "elemental table: " << cells.size() << " cells under " << root.string() << " (budget " << budget.name
              << ", vlm " << o.vlm << ")\n";
    int index = 0, ran = 0, failed = 0;
    for (const auto& c : cells) {
        ++index;
        const fs::path dir = cell_dir(root, c.task, c.variant, c.row, c.seed);
        const std::string name = c.task + (c.variant == "original" ? "" : "/" + c.variant) + " " + c.row + " seed " + std::to_string(c.seed);
        const std::string head = "[" + std::to_string(index) + "/" + std::to_string(cells.size()) + "] " + name;
        if (c.alias) {
            std::cerr << head << ": not rerun (the offline engineer does not read this input; repeats ELEMENTAL)\n";
            continue;
        }
        if (cell_finished(dir)) {
            std::cerr << head << ": done before, skipped\n";
            continue;
        }
        const table_row& row = find_row(c.row);
        const json cfg = cell_config(c, row, budget, o);
        if (o.plan_only) {
            std::cerr << head << ": to run in " << dir.string() << "\n";
            continue;
        }
        if (fs::exists(dir / "config.json")) {
            const json stored = read_json_file(dir / "config.json");
            if (stored != cfg)
                throw config_error("elemental.table.config_changed",
                                   dir.string() + " was started with another config (budget or flags changed): use another "
                                                  "--out, or delete that cell to recompute it");
            std::cerr << head << ": resuming\n";
        } else {
            std::cerr << head << ": running\n";
            run_dir(dir).write_json("config.json", cfg);
        }
        const auto t0 = std::chrono::steady_clock::now();
        try {
            run_options ro;
            ro.task = c.task;
            ro.seed = c.seed;
            ro.method = row.method;
            const int rc = with_task(c.task, [&]<class W>(std::type_identity<W>) { return run_method<W>(ro, dir, cfg); });
            if (rc != 0) throw error("elemental.run.no_candidate", "no candidate was usable");
            if (fs::exists(dir / "failed.json")) fs::remove(dir / "failed.json");
            ++ran;
        } catch (const std::exception& e) {
            ++failed;
            std::cerr << head << ": FAILED: " << e.what() << "\n";
            run_dir(dir).write_json("failed.json", {{"error", e.what()}});
        }
        std::cerr << head << ": " << fixed(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 1)
                  << " s\n";
    }
    if (o.plan_only) return 0;

    table_data d;
    d.tasks = tasks;
    d.rows = rows;
    d.seeds = seeds;
    d.budget_name = budget.name;
    d.budget_text = budget.describe(tasks);
    d.vlm = o.vlm;
    d.language_model = language_model;
    for (const auto& c : cells) {
        cell_result base;
        base.task = c.task;
        base.variant = c.variant;
        base.row = c.row;
        base.seed = c.seed;
        if (c.alias) {
            cell_result r = read_cell(cell_dir(root, c.task, c.variant, "elemental", c.seed), base);
            if (r.status == cell_result::state::done) r.status = cell_result::state::alias;
            r.exec_rate.clear();
            r.exec_rate_first_try.clear();
            d.cells.push_back(r);
        } else {
            d.cells.push_back(read_cell(cell_dir(root, c.task, c.variant, c.row, c.seed), base));
        }
    }
    d.grid_wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
    write_tables(root, d);
    write_file_atomic(root / "grid.json", json{{"tasks", tasks}, {"rows", rows}, {"seeds", seeds}, {"budget", budget.spec},
                                                {"budget_name", budget.name}, {"vlm", o.vlm}}
                                                  .dump(2) + "\n");
    std::cout << tables_markdown(d) << "\ntables written to " << root.string() << " (tables.md, tables.html, table*.csv)\n";
    std::cerr << "elemental table: " << ran << " cells run, " << failed << " failed, in "
              << human_seconds(d.grid_wall_seconds) << "\n";
    return failed ? 1 : 0;
}

inline void register_table(CLI::App& app) {
    auto o = std::make_shared<table_options>();
    auto* cmd = app.add_subcommand("table", "Reproduce the paper's tables (baselines, ablations, Ant variants) on our tasks");
    cmd->add_option("--tasks", o->tasks, "Comma-separated tasks")->capture_default_str();
    cmd->add_option("--methods", o->methods,
                    "all, or comma-separated rows: random, bc, irl, eureka, elemental, no_reflection, no_grad_norm, "
                    "no_weight_norm, no_visual, text_demo, random_visual, gt")
        ->capture_default_str();
    cmd->add_option("--seeds", o->seeds, "Seeds per cell (first-seed, first-seed + 1, ...)")->capture_default_str();
    cmd->add_option("--first-seed", o->first_seed, "The first seed")->capture_default_str();
    cmd->add_option("--budget", o->budget, "small (default) | paper | a JSON object | a JSON file")->capture_default_str();
    cmd->add_option("-o,--out", o->out, "Root of the grid's run directories and of the tables")->capture_default_str();
    cmd->add_option("--vlm", o->vlm, "offline (default) | openai | openai:MODEL | replay:DIR")->capture_default_str();
    cmd->add_option("-j,--threads", o->threads, "Environment threads per run")->capture_default_str();
    cmd->add_flag("--plan", o->plan_only, "List the cells that would run, run nothing");
    cmd->callback([o] {
        const int rc = run_table(*o);
        if (rc != 0) throw error("elemental.table.failed_cells", "some cells failed (failed.json in their directories); rerun to retry them");
    });
}

} // namespace elemental::cli
