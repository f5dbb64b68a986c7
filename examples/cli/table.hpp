#pragma once
// `elemental table --tasks cartpole,ant --methods all --seeds 3 --budget small|paper|<json>`:
// the paper's tables on our tasks with one command. Parses flags and calls the library: the
// grid (experiment/grid.hpp: every cell an ordinary run directory OUT/<task>[/<variant>]/<row>/
// seed<s>, finished cells skipped, interrupted ones resumed) and its rendering (report/tables.hpp).
#include "common.hpp"
#include "jobs.hpp"

#include <elemental/experiment/grid.hpp>
#include <elemental/report/tables.hpp>

#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <sstream>

namespace elemental::cli {

inline std::vector<std::string> split_list(const std::string& s) {
    std::vector<std::string> v;
    std::stringstream in(s);
    std::string item;
    while (std::getline(in, item, ','))
        if (!item.empty()) v.push_back(item);
    return v;
}

struct table_cli {
    std::string tasks = "cartpole,ant", methods = "all", budget = "small", out = "runs/table", vlm = "offline";
    int seeds = 3, threads = 2;
    std::uint64_t first_seed = 42;
    bool plan_only = false, prompt_layout = false, collect_only = false;
    std::string demo_picture_of = "first";
    int demo_best_of = 0;
    plan_jobs_cli jobs;
};

/// "all, or comma-separated rows: random, bc, ..." from the grid's own row table.
inline std::string methods_help() {
    std::string h = "all, or comma-separated rows:";
    for (const auto& r : table_rows()) h += (h.back() == ':' ? " " : ", ") + r.id;
    return h;
}

inline void register_table(CLI::App& app) {
    auto o = std::make_shared<table_cli>();
    auto* cmd = app.add_subcommand("table", "Reproduce the paper's tables (baselines, ablations, Ant variants) on our tasks");
    cmd->add_option("--tasks", o->tasks, "Comma-separated tasks")->capture_default_str();
    cmd->add_option("--methods", o->methods, methods_help())->capture_default_str();
    cmd->add_option("--seeds", o->seeds, "Seeds per cell (first-seed, first-seed + 1, ...)")->capture_default_str();
    cmd->add_option("--first-seed", o->first_seed, "The first seed")->capture_default_str();
    cmd->add_option("--budget", o->budget, "small (default) | paper | a JSON object | a JSON file")->capture_default_str();
    cmd->add_option("-o,--out", o->out, "Root of the grid's run directories and of the tables")->capture_default_str();
    cmd->add_option("--vlm", o->vlm, "offline (default) | openai | openai:MODEL | replay:DIR")->capture_default_str();
    cmd->add_option("-j,--threads", o->threads, "Environment threads per run")->capture_default_str();
    cmd->add_flag("--plan", o->plan_only, "List the cells that would run, run nothing");
    cmd->add_flag("--collect", o->collect_only,
                  "Run nothing: write the tables from the cells finished so far (unfinished cells read '-')");
    cmd->add_flag("--prompt-layout", o->prompt_layout,
                  "Addition of ours: give the model the observation layout block in every cell (stated in the tables)");
    cmd->add_option("--demo-picture-of", o->demo_picture_of,
                    "Addition of ours: which expert demonstration every cell's picture shows: first (default), best, longest")
        ->capture_default_str();
    cmd->add_option("--demo-best-of", o->demo_best_of,
                    "Addition of ours: every cell learns from the 5 most successful of this many expert episodes "
                    "(0: off, the first 5; stated in the tables)")
        ->capture_default_str();
    cmd->add_option("--plan-jobs", o->jobs.file, "Write the grid as a job manifest FILE (run it with elemental job FILE), run nothing");
    cmd->add_flag("--candidate-jobs", o->jobs.candidate_jobs, "With --plan-jobs: a loop cell's replies and candidates are jobs of their own");
    cmd->add_flag("--slurm", o->jobs.slurm, "With --plan-jobs: write sbatch array scripts beside FILE (FILE's stem + .slurm/)");
    cmd->add_flag("--submit", o->jobs.submit, "With --slurm: submit them with sbatch");
    cmd->add_option("--sbatch", o->jobs.sbatch, "With --slurm: an extra #SBATCH option for every script (repeatable), e.g. --partition=cpu");
    cmd->callback([o] {
        const auto t0 = std::chrono::steady_clock::now();
        if (o->seeds < 1 || o->seeds > 100)
            throw config_error("elemental.config.range", "--seeds " + std::to_string(o->seeds) + " is outside [1, 100]");
        grid_options g;
        g.tasks = split_list(o->tasks);
        g.rows = rows_in_table_order(o->methods == "all" ? std::vector<std::string>{} : split_list(o->methods));
        g.seeds.clear();
        for (int k = 0; k < o->seeds; ++k) g.seeds.push_back(o->first_seed + static_cast<std::uint64_t>(k));
        g.budget = table_budget::parse(o->budget);
        g.out = o->out;
        g.vlm = o->vlm;
        g.threads = o->threads;
        g.plan_only = o->plan_only || o->collect_only;
        g.prompt_layout = o->prompt_layout;
        check_demo_picture_of(o->demo_picture_of, "--demo-picture-of");
        g.demo_picture_of = o->demo_picture_of;
        g.demo_best_of = o->demo_best_of;
        if (const int keep = rollout_options{}.num_demos; o->demo_best_of != 0 && (o->demo_best_of < keep || o->demo_best_of > 100000))
            throw config_error("elemental.config.range", "--demo-best-of " + std::to_string(o->demo_best_of) +
                                                             " must be 0 (off) or between the " + std::to_string(keep) +
                                                             " demonstrations a run keeps and 100000");
        if (!o->jobs.file.empty()) return plan_jobs_command(g, o->jobs);
        if (o->jobs.candidate_jobs || o->jobs.slurm || o->jobs.submit)
            throw config_error("elemental.config.choice", "--candidate-jobs, --slurm and --submit need --plan-jobs FILE");
        const grid_outcome r = run_grid(g, cli_grid_tasks(), std::cerr);
        if (o->plan_only) return;
        // --collect runs nothing, so its tables state no wall time (the cells' own are in cost.md).
        const double wall = o->collect_only ? std::numeric_limits<double>::quiet_NaN()
                                            : std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        const table_data d = write_grid_tables(g, r.cells, wall);
        std::cerr << "elemental table: " << r.ran << " cells run, " << r.failed << " failed";
        if (std::isfinite(d.grid_wall_seconds)) std::cerr << ", in " << d.grid_wall_seconds << " s";
        std::cerr << "\n";
        if (r.failed) throw error("elemental.table.failed_cells", "some cells failed (failed.json in their directories); rerun to retry them");
    });
}

} // namespace elemental::cli
