#pragma once
// The grid as jobs (experiment/jobs.hpp, experiment/slurm.hpp): `elemental table ... --plan-jobs
// FILE [--candidate-jobs] [--slurm [--submit]]` writes the manifest (and the sbatch scripts);
// `elemental job FILE --index I` runs one job, `-j N` runs them all here in N processes,
// `--pending` lists the unfinished indices (for GNU parallel), `--merge` builds the tables.
#include "common.hpp"

#include <elemental/experiment/jobs.hpp>
#include <elemental/experiment/slurm.hpp>
#include <elemental/report/tables.hpp>

#include <chrono>
#include <memory>
#include <optional>

namespace elemental::cli {

/// The tables of a grid from its finished cells (what `elemental table` and `job --merge` write).
inline table_data write_grid_tables(const grid_options& g, const std::vector<grid_cell>& cells, double wall_seconds) {
    table_data d = collect_grid(g, cells);
    d.grid_wall_seconds = wall_seconds;
    write_tables(g.out, d);
    write_file_atomic(g.out / "grid.json", json{{"tasks", g.tasks}, {"rows", g.rows}, {"seeds", g.seeds}, {"budget", g.budget.spec},
                                                {"budget_name", g.budget.name}, {"vlm", g.vlm}, {"prompt_layout", g.prompt_layout},
                                                {"demo_picture_of", g.demo_picture_of}, {"demo_best_of", g.demo_best_of}}
                                                   .dump(2) + "\n");
    std::cout << tables_markdown(d) << "\ntables written to " << g.out.string() << " (tables.md, tables.html, table*.csv)\n";
    return d;
}

/// The running program (the jobs run the same binary).
inline fs::path self_exe() { return fs::read_symlink("/proc/self/exe"); }

struct plan_jobs_cli {
    std::string file;
    bool candidate_jobs = false, slurm = false, submit = false;
    std::vector<std::string> sbatch;
};

/// `elemental table ... --plan-jobs FILE`: writes the manifest (and with --slurm the scripts).
inline void plan_jobs_command(const grid_options& g, const plan_jobs_cli& p) {
    if (p.submit && !p.slurm) throw config_error("elemental.config.choice", "--submit needs --slurm");
    const job_manifest m = plan_jobs(g, p.candidate_jobs, cli_grid_tasks());
    m.save(p.file);
    int done = 0;
    for (const auto& j : m.jobs) done += job_finished(m, j) ? 1 : 0;
    std::cerr << "elemental table: " << m.jobs.size() << " jobs in " << m.stages() << " stage(s), " << done << " finished, written to "
              << p.file << " (hash " << m.hash().substr(0, 16) << ")\n";
    if (!p.slurm) return;
    const slurm_scripts s = write_slurm_scripts(m, p.file, slurm_options{p.sbatch, self_exe()});
    std::cerr << "elemental table: sbatch scripts in " << s.dir.string() << " (submit.sh submits them; logs in " << s.logs.string() << ")\n";
    if (p.submit) submit_slurm(s, std::cerr);
}

struct job_cli {
    std::string file;
    std::optional<long long> index;
    int processes = 0;
    bool merge = false, pending = false;
};

inline void register_job(CLI::App& app) {
    auto o = std::make_shared<job_cli>();
    auto* cmd = app.add_subcommand("job", "Run jobs of a manifest (elemental table --plan-jobs): one, all here, or merge their tables");
    cmd->add_option("manifest", o->file, "The manifest (JSON)")->required();
    cmd->add_option("--index", o->index, "Run this job (a Slurm array task passes $SLURM_ARRAY_TASK_ID)");
    cmd->add_option("-j,--jobs", o->processes, "Run every unfinished job here, this many processes at once, then build the tables");
    cmd->add_flag("--merge", o->merge, "Build the tables from the finished jobs");
    cmd->add_flag("--pending", o->pending, "Print the indices of the unfinished jobs, one a line (for GNU parallel)");
    cmd->callback([o] {
        const int modes = (o->index ? 1 : 0) + (o->processes ? 1 : 0) + (o->merge ? 1 : 0) + (o->pending ? 1 : 0);
        if (modes != 1) throw config_error("elemental.config.choice", "elemental job: give exactly one of --index I, -j N, --merge, --pending");
        const job_manifest m = job_manifest::load(o->file);
        if (o->pending) {
            for (const auto& j : m.jobs)
                if (!job_finished(m, j)) std::cout << j.index << "\n";
            return;
        }
        if (o->index) {
            run_job(m, *o->index, cli_grid_tasks(), std::cerr);
            return;
        }
        const auto t0 = std::chrono::steady_clock::now();
        if (o->processes) {
            const local_run_outcome r = run_jobs_locally(m, fs::absolute(o->file), self_exe(), o->processes,
                                                         fs::absolute(o->file).parent_path() / (fs::path(o->file).stem().string() + ".logs"), std::cerr);
            std::cerr << "elemental job: " << r.ran << " jobs run, " << r.skipped << " finished before, " << r.failed << " failed, " << r.blocked
                      << " not run, in " << r.seconds << " s\n";
            if (r.failed || r.blocked) {
                write_grid_tables(m.options(), m.cells(), NAN);
                throw error("elemental.jobs.failed", std::to_string(r.failed) + " jobs failed (their logs are named above); run again to retry them");
            }
        }
        int unfinished = 0;
        for (const auto& j : m.jobs) unfinished += job_finished(m, j) ? 0 : 1;
        const double wall = o->processes ? std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() : NAN;
        write_grid_tables(m.options(), m.cells(), wall);
        if (unfinished)
            throw error("elemental.jobs.unfinished", std::to_string(unfinished) + " of " + std::to_string(m.jobs.size()) +
                                                         " jobs have not finished (elemental job " + o->file + " --pending lists them); their cells show \"-\" or \"failed\"");
    });
}

} // namespace elemental::cli
