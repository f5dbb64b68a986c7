#pragma once
/// \file
/// The job manifest: the grid of `elemental table` (and, with `candidate_jobs`, the units of each
/// loop run) as independent jobs that run in one process, in local processes (`run_jobs_locally`,
/// `elemental job FILE -j N`), under GNU parallel, or as Slurm job arrays (experiment/slurm.hpp).
///
/// A manifest is one JSON file:
///
///   {"format": "elemental.jobs/1", "elemental": "0.1.0", "root": "/abs/out",
///    "grid": {tasks, rows, seeds, budget, budget_name, vlm, threads, prompt_layout, demo_picture_of, demo_best_of, candidate_jobs},
///    "jobs": [{"index", "id", "kind", "task", "variant", "row", "seed", "iteration", "sample",
///              "dir", "config", "depends", "stage", "resources": {cpus, mem_mb, minutes}}, ...],
///    "hash": sha256 of the manifest without "hash"}
///
/// - A job's `id` is a content hash of what it computes (kind, cell, unit and resolved config);
///   `depends` lists ids. `stage` is 0 for a job without dependencies, else one more than its
///   latest dependency; jobs are ordered by stage, so a stage is a contiguous index range (one
///   Slurm array per stage, each after the one before it).
/// - Kinds: `cell` runs one cell of the grid (`run_method`, exactly what `elemental table` runs
///   for it). With `candidate_jobs`, a loop cell (elemental, eureka and the ablations) becomes
///   `replies` jobs (iteration i's replies: the draft, or the reflection on iteration i - 1),
///   `candidate` jobs (one per sample, after their iteration's replies) and the cell job last,
///   which reads every unit back and writes the run's summary (loop/protocol.hpp, unit_scope).
/// - A job is finished when its result is recorded: RUN/jobs/<id>.json, written atomically
///   after the work (for a cell, also a summary of the same config finished by `elemental
///   table`; for a unit, the loop's own result file). Anything a killed job left behind is
///   either a completed unit that the run's resume trusts by design, or is redone. Re-planning
///   keeps ids stable, so finished jobs are skipped.
/// - A cell whose method fails (no usable candidate) records the failure (failed.json, as
///   `elemental table` does) and the job succeeds: the tables say "failed". A job exits non-zero
///   only when it could not record an outcome.
#include <elemental/experiment/grid.hpp>
#include <elemental/loop/protocol.hpp>
#include <elemental/run/config.hpp>
#include <elemental/run/methods.hpp>
#include <elemental/util/atomic_file.hpp>
#include <elemental/util/config.hpp>
#include <elemental/util/error.hpp>
#include <elemental/util/run_dir.hpp>
#include <elemental/util/sha256.hpp>

#include <fcntl.h>
#include <spawn.h>
#include <sys/file.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <ostream>
#include <set>
#include <string>
#include <string_view>
#include <vector>

extern char** environ;

namespace elemental {

/// The manifest format this build reads and writes, and the version of elemental that wrote it
/// (CMakeLists.txt's project VERSION); a manifest of another format or version is refused.
inline constexpr std::string_view jobs_format = "elemental.jobs/1";
inline constexpr std::string_view jobs_elemental_version = "0.1.0";

/// What one job asks of a machine (Slurm: --cpus-per-task, --mem, --time).
struct job_resources {
    int cpus = 1;
    int mem_mb = 1024;
    int minutes = 10;
    [[nodiscard]] json to_json() const { return {{"cpus", cpus}, {"mem_mb", mem_mb}, {"minutes", minutes}}; }
    static job_resources from_json(const json& j) {
        job_resources r;
        r.cpus = j.at("cpus").get<int>();
        r.mem_mb = j.at("mem_mb").get<int>();
        r.minutes = j.at("minutes").get<int>();
        return r;
    }
};

/// One job of a manifest.
struct job_spec {
    std::size_t index = 0;
    std::string id;
    std::string kind = "cell"; ///< cell | replies | candidate
    std::string task, variant = "original", row;
    std::uint64_t seed = 0;
    int iteration = -1, sample = -1; ///< the unit of a replies / candidate job
    std::string dir;                 ///< the run directory, relative to the manifest's root
    json config;                     ///< the cell's resolved config (config.json of the run)
    std::vector<std::string> depends;
    int stage = 0;
    job_resources resources;

    /// "cartpole elemental seed 42 [iter_0/sample_1]", as the logs name it.
    [[nodiscard]] std::string name() const {
        std::string n = task + (variant == "original" ? "" : "/" + variant) + " " + row + " seed " + std::to_string(seed);
        if (kind == "replies") n += " [" + unit_name(iteration) + "/replies]";
        if (kind == "candidate") n += " [" + unit_name(iteration, sample) + "]";
        return n;
    }
    /// Where the job's result is recorded, relative to the run directory.
    [[nodiscard]] std::string record() const { return "jobs/" + id + ".json"; }

    [[nodiscard]] json to_json() const {
        return {{"index", index}, {"id", id}, {"kind", kind}, {"task", task}, {"variant", variant}, {"row", row},
                {"seed", seed}, {"iteration", iteration}, {"sample", sample}, {"dir", dir}, {"config", config},
                {"depends", depends}, {"stage", stage}, {"resources", resources.to_json()}};
    }
    static job_spec from_json(const json& j) {
        job_spec s;
        s.index = j.at("index").get<std::size_t>();
        s.id = j.at("id").get<std::string>();
        s.kind = j.at("kind").get<std::string>();
        s.task = j.at("task").get<std::string>();
        s.variant = j.at("variant").get<std::string>();
        s.row = j.at("row").get<std::string>();
        s.seed = j.at("seed").get<std::uint64_t>();
        s.iteration = j.at("iteration").get<int>();
        s.sample = j.at("sample").get<int>();
        s.dir = j.at("dir").get<std::string>();
        s.config = j.at("config");
        s.depends = j.at("depends").get<std::vector<std::string>>();
        s.stage = j.at("stage").get<int>();
        s.resources = job_resources::from_json(j.at("resources"));
        return s;
    }
};

namespace jobs_detail {

/// The content hash a job is named by: what it computes, nothing about where or when.
inline std::string job_id(const job_spec& j) {
    const json what = {{"kind", j.kind}, {"task", j.task},           {"variant", j.variant}, {"row", j.row},
                       {"seed", j.seed}, {"iteration", j.iteration}, {"sample", j.sample},   {"config", j.config}};
    return sha256_hex(what.dump()).substr(0, 16);
}

/// Env steps a job trains for, from its config (the budget): what its time is estimated from.
inline double training_steps(const job_spec& j) {
    const json& loop = config_section(j.config, "loop");
    const json& ppo = config_section(j.config, "ppo");
    const double envs = loop.value("train_envs", 512), horizon = ppo.is_object() ? ppo.value("horizon", 16) : 16;
    const double candidate = loop.value("irl_iterations", 5) * loop.value("policy_epochs", 30) * envs * horizon;
    const std::string method = run_settings::from_json(config_section(j.config, "run")).method;
    if (j.kind == "replies") return 0;
    if (j.kind == "candidate") return candidate;
    if (method == "elemental" || method == "eureka") return candidate * loop.value("iterations", 3) * loop.value("samples", 3);
    if (method == "gt" || method == "irl") return candidate;
    return 0;  // random, bc: evaluation rollouts only
}

/// Resources of a job. Time: the training steps at a conservative rate per environment thread
/// (a Cartpole ELEMENTAL cell at budget small, 2.95M steps, took 4-6 min with 2 threads on the
/// shared 2-core VM at load 10, ~5k steps/s per thread; the Bullet tasks with contacts are
/// slower), times 3, plus 5 minutes for demonstrations, evaluation and the JIT. Memory: a
/// Cartpole job peaked at 160 MB there; 1 GB leaves room (README, "The grid as jobs").
inline job_resources estimate_resources(const job_spec& j) {
    job_resources r;
    const int threads = config_section(j.config, "loop").value("threads", 2);
    r.cpus = std::max(1, threads);
    const double per_thread = j.task == "cartpole" ? 5000.0 : 1000.0;
    const double seconds = training_steps(j) / (per_thread * r.cpus);
    r.minutes = 5 + static_cast<int>(std::ceil(3.0 * seconds / 60.0));
    r.mem_mb = j.task == "cartpole" ? 1024 : 2048;
    return r;
}

} // namespace jobs_detail

/// A manifest: where the grid lives, what it is, and its jobs in index order.
struct job_manifest {
    std::filesystem::path root; ///< absolute: the grid's --out
    json grid;                  ///< tasks, rows, seeds, budget, budget_name, vlm, threads, prompt_layout, demo_picture_of, demo_best_of, candidate_jobs
    std::vector<job_spec> jobs;

    [[nodiscard]] json body() const {
        json js = json::array();
        for (const auto& j : jobs) js.push_back(j.to_json());
        return {{"format", jobs_format}, {"elemental", jobs_elemental_version}, {"root", root.string()}, {"grid", grid}, {"jobs", js}};
    }
    [[nodiscard]] std::string hash() const { return sha256_hex(body().dump()); }
    [[nodiscard]] json to_json() const {
        json j = body();
        j["hash"] = hash();
        return j;
    }
    void save(const std::filesystem::path& file) const { write_file_atomic(file, to_json().dump(1) + "\n"); }

    /// Reads and checks a manifest: its format and version, then its content hash (a manifest
    /// edited by hand, or damaged, is refused rather than half trusted).
    static job_manifest load(const std::filesystem::path& file) {
        const json j = json::parse(read_file(file), nullptr, false);
        if (j.is_discarded() || !j.is_object())
            throw io_error("elemental.jobs.format", file.string() + " is not a job manifest (not a JSON object)");
        const std::string fmt = j.contains("format") && j["format"].is_string() ? j["format"].get<std::string>() : "(none)";
        const std::string ver = j.contains("elemental") && j["elemental"].is_string() ? j["elemental"].get<std::string>() : "(none)";
        if (fmt != jobs_format || ver != jobs_elemental_version)
            throw io_error("elemental.jobs.version", file.string() + " has format \"" + fmt + "\" from elemental " + ver + "; this is elemental " +
                                                         std::string(jobs_elemental_version) + " (format " + std::string(jobs_format) +
                                                         "): plan it again with this elemental (elemental table ... --plan-jobs)");
        json body = j;
        body.erase("hash");
        const std::string recorded = j.contains("hash") && j["hash"].is_string() ? j["hash"].get<std::string>() : "(none)";
        const std::string computed = sha256_hex(body.dump());
        if (recorded != computed)
            throw io_error("elemental.jobs.hash", file.string() + ": content hash " + recorded.substr(0, 16) + " does not match its contents (" +
                                                      computed.substr(0, 16) +
                                                      "): the manifest was edited or damaged; plan it again (elemental table ... --plan-jobs)");
        job_manifest m;
        try {
            m.root = j.at("root").get<std::string>();
            m.grid = j.at("grid");
            for (const auto& x : j.at("jobs")) m.jobs.push_back(job_spec::from_json(x));
        } catch (const json::exception& e) {
            throw io_error("elemental.jobs.format", file.string() + " is not a job manifest: " + e.what());
        }
        for (std::size_t i = 0; i < m.jobs.size(); ++i)
            if (m.jobs[i].index != i) throw io_error("elemental.jobs.format", file.string() + ": job " + std::to_string(i) + " has index " + std::to_string(m.jobs[i].index));
        return m;
    }

    /// Job `index`; out of range throws `[elemental.jobs.index]` with the value and the range.
    [[nodiscard]] const job_spec& at(long long index) const {
        if (index < 0 || static_cast<std::size_t>(index) >= jobs.size())
            throw config_error("elemental.jobs.index", "--index " + std::to_string(index) + " is outside [0, " +
                                                           std::to_string(static_cast<long long>(jobs.size()) - 1) + "] (the manifest has " +
                                                           std::to_string(jobs.size()) + " jobs)");
        return jobs[static_cast<std::size_t>(index)];
    }
    [[nodiscard]] const job_spec* find(const std::string& id) const {
        for (const auto& j : jobs)
            if (j.id == id) return &j;
        return nullptr;
    }
    [[nodiscard]] int stages() const {
        int n = 0;
        for (const auto& j : jobs) n = std::max(n, j.stage + 1);
        return n;
    }
    [[nodiscard]] std::filesystem::path dir_of(const job_spec& j) const { return root / j.dir; }

    /// The grid the manifest was planned from (what the tables are built with).
    [[nodiscard]] grid_options options() const {
        grid_options o;
        o.tasks = grid.at("tasks").get<std::vector<std::string>>();
        o.rows = grid.at("rows").get<std::vector<std::string>>();
        o.seeds = grid.at("seeds").get<std::vector<std::uint64_t>>();
        o.budget.name = grid.at("budget_name").get<std::string>();
        o.budget.spec = grid.at("budget");
        o.vlm = grid.at("vlm").get<std::string>();
        o.threads = grid.at("threads").get<int>();
        o.prompt_layout = grid.at("prompt_layout").get<bool>();
        o.demo_picture_of = grid.value("demo_picture_of", std::string("first")); // manifests before it: first
        o.demo_best_of = grid.value("demo_best_of", 0);                           // and 0
        o.out = root;
        return o;
    }
    /// The cells of that grid, aliases included (the tables read them all).
    [[nodiscard]] std::vector<grid_cell> cells() const {
        const grid_options o = options();
        return plan_grid(o.tasks, o.rows, o.seeds, o.vlm != "offline");
    }
};

/// Plans the jobs of a grid (`tasks`: to refuse an unknown task now). With
/// `candidate_jobs`, loop cells are split into their units (see the file comment).
inline job_manifest plan_jobs(grid_options o, bool candidate_jobs, const grid_tasks& tasks) {
    if (o.tasks.empty()) throw config_error("elemental.config.range", "--tasks is empty");
    for (const auto& t : o.tasks) tasks.check(t);
    if (o.rows.empty()) o.rows = rows_in_table_order({});
    if (o.seeds.empty() || o.seeds.size() > 100)
        throw config_error("elemental.config.range", "--seeds " + std::to_string(o.seeds.size()) + " is outside [1, 100]");
    job_manifest m;
    m.root = std::filesystem::absolute(o.out).lexically_normal();
    m.grid = {{"tasks", o.tasks}, {"rows", o.rows}, {"seeds", o.seeds}, {"budget", o.budget.spec}, {"budget_name", o.budget.name},
              {"vlm", o.vlm}, {"threads", o.threads}, {"prompt_layout", o.prompt_layout}, {"demo_picture_of", o.demo_picture_of},
              {"demo_best_of", o.demo_best_of}, {"candidate_jobs", candidate_jobs}};
    std::vector<job_spec> jobs;
    auto add = [&](job_spec j) {
        j.id = jobs_detail::job_id(j);
        for (const auto& d : j.depends)
            for (const auto& k : jobs)
                if (k.id == d) j.stage = std::max(j.stage, k.stage + 1);
        j.resources = jobs_detail::estimate_resources(j);
        jobs.push_back(std::move(j));
        return jobs.back().id;
    };
    for (const auto& c : plan_grid(o.tasks, o.rows, o.seeds, o.vlm != "offline")) {
        if (c.alias) continue;  // read from ELEMENTAL's cell by the tables
        const table_row& row = find_row(c.row);
        job_spec base;
        base.task = c.task;
        base.variant = c.variant;
        base.row = c.row;
        base.seed = c.seed;
        base.config = cell_config(c, row, o);
        base.dir = cell_dir("", c.task, c.variant, c.row, c.seed).lexically_normal().string();
        std::vector<std::string> last;
        if (candidate_jobs && (row.method == "elemental" || row.method == "eureka")) {
            const loop_config lc = loop_config::from_json(config_section(base.config, "loop"));
            for (int it = 0; it < lc.iterations; ++it) {
                job_spec r = base;
                r.kind = "replies";
                r.iteration = it;
                r.depends = last;
                const std::string rid = add(r);
                last.clear();
                for (int s = 0; s < lc.samples; ++s) {
                    job_spec cj = base;
                    cj.kind = "candidate";
                    cj.iteration = it;
                    cj.sample = s;
                    cj.depends = {rid};
                    last.push_back(add(cj));
                }
            }
        }
        base.depends = last;
        add(base);
    }
    std::stable_sort(jobs.begin(), jobs.end(), [](const job_spec& a, const job_spec& b) { return a.stage < b.stage; });
    for (std::size_t i = 0; i < jobs.size(); ++i) jobs[i].index = i;
    m.jobs = std::move(jobs);
    return m;
}

/// plan_jobs over the tasks of a task_list.
template <class Tasks>
job_manifest plan_jobs(grid_options o, bool candidate_jobs) {
    return plan_jobs(std::move(o), candidate_jobs, grid_tasks::of<Tasks>());
}

/// The recorded outcome of a job: "done", "failed" (a cell whose method failed) or "" (none).
inline std::string job_status(const job_manifest& m, const job_spec& j) {
    const std::filesystem::path dir = m.dir_of(j);
    if (!std::filesystem::exists(dir / "config.json")) return "";
    const json cfg = json::parse(read_file(dir / "config.json"), nullptr, false);
    if (cfg != j.config) return "";
    if (std::filesystem::exists(dir / j.record())) {
        const json r = json::parse(read_file(dir / j.record()), nullptr, false);
        if (r.is_object() && r.value("id", "") == j.id) return r.value("status", "");
    }
    if (j.kind == "cell" && cell_finished(dir)) return "done";  // finished by `elemental table`
    if (j.kind == "replies" && std::filesystem::exists(dir / unit_name(j.iteration) / "replies.json")) return "done";
    if (j.kind == "candidate" && std::filesystem::exists(dir / unit_name(j.iteration, j.sample) / "result.json")) return "done";
    return "";
}
inline bool job_finished(const job_manifest& m, const job_spec& j) { return job_status(m, j) == "done"; }

namespace jobs_detail {

/// An exclusive lock on a job (flock on RUN/jobs/<id>.lock), released when the process ends,
/// however it ends: two processes never run one job at once.
class job_lock {
public:
    explicit job_lock(const std::filesystem::path& file) {
        std::filesystem::create_directories(file.parent_path());
        fd_ = ::open(file.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
        if (fd_ < 0) throw io_error("elemental.io.write", "cannot create " + file.string());
        if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
            ::close(fd_);
            throw io_error("elemental.jobs.busy", file.string() + " is held: another process is running this job");
        }
    }
    job_lock(const job_lock&) = delete;
    job_lock& operator=(const job_lock&) = delete;
    ~job_lock() { ::close(fd_); }

private:
    int fd_ = -1;
};

inline std::string host_name() {
    char buf[256] = {};
    return ::gethostname(buf, sizeof buf - 1) == 0 ? std::string(buf) : std::string();
}

} // namespace jobs_detail

/// What running one job did.
struct job_outcome {
    std::string status; ///< done | failed | skipped
    double seconds = 0;
    std::string error;
};

/// Runs job `index` of `m` (its task from `tasks`): refuses one whose dependencies are not
/// finished, skips a finished one, else runs it and records its result last, atomically.
inline job_outcome run_job(const job_manifest& m, long long index, const grid_tasks& tasks, std::ostream& log) {
    const job_spec& j = m.at(index);
    const std::string head = "[job " + std::to_string(j.index) + "/" + std::to_string(m.jobs.size()) + "] " + j.name();
    for (const auto& d : j.depends) {
        const job_spec* dep = m.find(d);
        if (!dep) throw io_error("elemental.jobs.format", "job " + std::to_string(j.index) + " depends on " + d + ", which is not in the manifest");
        if (!job_finished(m, *dep))
            throw error("elemental.jobs.not_ready", "job " + std::to_string(j.index) + " (" + j.name() + ") needs job " +
                                                        std::to_string(dep->index) + " (" + dep->name() + "), which has not finished");
    }
    if (job_finished(m, j)) {
        log << head << ": done before, skipped\n";
        return {"skipped", 0, ""};
    }
    const std::filesystem::path dir = m.dir_of(j);
    const run_dir rd(dir);
    const jobs_detail::job_lock lock(dir / "jobs" / (j.id + ".lock"));
    if (rd.exists("config.json")) {
        if (rd.read_json("config.json") != j.config)
            throw config_error("elemental.table.config_changed", dir.string() + " was started with another config (budget or flags changed): use another "
                                                                               "--out, or delete that cell to recompute it");
        log << head << ": resuming\n";
    } else {
        log << head << ": running\n";
        rd.write_json("config.json", j.config);
    }
    if (j.kind == "cell" && !j.depends.empty()) {
        // The run's wall time is its jobs' (as if it had run in one process): the summary adds its own.
        double units = 0;
        for (const auto& k : m.jobs)
            if (k.dir == j.dir && k.kind != "cell" && rd.exists(k.record())) units += rd.read_json(k.record()).value("wall_seconds", 0.0);
        rd.write_json("wall.json", {{"seconds", units}});
    }
    unit_scope& scope = unit_scope::current();
    scope = {};
    if (j.kind == "replies") scope = {unit_scope::kind::replies, j.iteration, -1};
    if (j.kind == "candidate") scope = {unit_scope::kind::candidate, j.iteration, j.sample};
    const auto t0 = std::chrono::steady_clock::now();
    auto seconds = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
    job_outcome out{"done", 0, ""};
    try {
        const run_summary s = tasks.run(j.task, dir, j.config);
        if (j.kind != "cell")
            throw error("elemental.jobs.unit", j.name() + ": the run ended without reaching its unit (the manifest does not fit the run)");
        if (!s.best) throw error("elemental.run.no_candidate", "no candidate was usable");
        if (rd.exists("failed.json")) std::filesystem::remove(rd.path("failed.json"));
    } catch (const unit_scope_reached&) {
        // the unit is recorded
    } catch (const std::exception& e) {
        scope = {};
        if (j.kind != "cell") throw;  // a unit's failure breaks its run's chain: the job fails
        out = {"failed", 0, e.what()};
        log << head << ": FAILED: " << e.what() << "\n";
        rd.write_json("failed.json", {{"error", e.what()}});
    }
    scope = {};
    out.seconds = seconds();
    json rec = {{"id", j.id}, {"index", j.index}, {"kind", j.kind}, {"status", out.status}, {"wall_seconds", out.seconds},
                {"host", jobs_detail::host_name()}};
    if (!out.error.empty()) rec["error"] = out.error;
    rusage ru{};
    if (::getrusage(RUSAGE_SELF, &ru) == 0) rec["max_rss_mb"] = static_cast<double>(ru.ru_maxrss) / 1024.0;  // what --mem must cover
    if (::getrusage(RUSAGE_CHILDREN, &ru) == 0) rec["max_rss_children_mb"] = static_cast<double>(ru.ru_maxrss) / 1024.0;  // g++, probes
    for (const char* k : {"SLURM_JOB_ID", "SLURM_ARRAY_JOB_ID", "SLURM_ARRAY_TASK_ID", "SLURM_RESTART_COUNT"})
        if (std::getenv(k)) rec[k] = std::getenv(k);
    rd.write_json(j.record(), rec);
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.1f", out.seconds);
    log << head << ": " << out.status << " in " << buf << " s\n";
    return out;
}

/// run_job over the tasks of a task_list.
template <class Tasks>
job_outcome run_job(const job_manifest& m, long long index, std::ostream& log) {
    return run_job(m, index, grid_tasks::of<Tasks>(), log);
}

/// What the local runner did.
struct local_run_outcome {
    int ran = 0, failed = 0, skipped = 0, blocked = 0;
    double seconds = 0;
};

/// Runs every unfinished job of the manifest in `file` with up to `processes` at once, each as
/// `exe job FILE --index I` (a process of its own, as on a cluster; its output in
/// LOGS/job_<I>.log), a job only once its dependencies are finished. A job that fails blocks
/// the jobs that need it; the others go on.
inline local_run_outcome run_jobs_locally(const job_manifest& m, const std::filesystem::path& file, const std::filesystem::path& exe,
                                          int processes, const std::filesystem::path& logs, std::ostream& log) {
    if (processes < 1 || processes > 256)
        throw config_error("elemental.config.range", "-j " + std::to_string(processes) + " is outside [1, 256]");
    std::filesystem::create_directories(logs);
    const auto t0 = std::chrono::steady_clock::now();
    local_run_outcome out;
    std::vector<int> state(m.jobs.size(), 0);  // 0 pending, 1 running, 2 finished, 3 failed or blocked
    for (const auto& j : m.jobs)
        if (job_finished(m, j)) {
            state[j.index] = 2;
            ++out.skipped;
        }
    std::map<pid_t, std::size_t> running;
    auto index_of = [&](const std::string& id) { return m.find(id)->index; };
    for (;;) {
        for (const auto& j : m.jobs) {
            if (static_cast<int>(running.size()) >= processes) break;
            if (state[j.index] != 0) continue;
            bool ready = true, blocked = false;
            for (const auto& d : j.depends) {
                const int s = state[index_of(d)];
                ready = ready && s == 2;
                blocked = blocked || s == 3;
            }
            if (blocked) {
                state[j.index] = 3;
                ++out.blocked;
                log << "[job " << j.index << "] " << j.name() << ": not run (a job it needs failed)\n";
                continue;
            }
            if (!ready) continue;
            const std::string lf = (logs / ("job_" + std::to_string(j.index) + ".log")).string();
            posix_spawn_file_actions_t fa;
            posix_spawn_file_actions_init(&fa);
            posix_spawn_file_actions_addopen(&fa, 1, lf.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
            posix_spawn_file_actions_adddup2(&fa, 1, 2);
            const std::string e = exe.string(), f = file.string(), idx = std::to_string(j.index);
            std::vector<char*> argv = {const_cast<char*>(e.c_str()), const_cast<char*>("job"), const_cast<char*>(f.c_str()),
                                       const_cast<char*>("--index"), const_cast<char*>(idx.c_str()), nullptr};
            pid_t pid = 0;
            const int rc = posix_spawn(&pid, e.c_str(), &fa, nullptr, argv.data(), environ);
            posix_spawn_file_actions_destroy(&fa);
            if (rc != 0) throw io_error("elemental.jobs.spawn", "cannot start " + e + ": " + std::strerror(rc));
            state[j.index] = 1;
            running[pid] = j.index;
            log << "[job " << j.index << "/" << m.jobs.size() << "] " << j.name() << ": started (log " << lf << ")\n";
        }
        if (running.empty()) break;
        int status = 0;
        const pid_t pid = ::waitpid(-1, &status, 0);
        if (pid < 0) {
            if (errno == EINTR) continue;
            throw io_error("elemental.jobs.wait", std::string("waitpid: ") + std::strerror(errno));
        }
        const auto it = running.find(pid);
        if (it == running.end()) continue;
        const std::size_t i = it->second;
        running.erase(it);
        const job_spec& j = m.jobs[i];
        const bool ok = WIFEXITED(status) && WEXITSTATUS(status) == 0;
        const std::string st = job_status(m, j);
        if (ok && st == "done") {
            state[i] = 2;
            ++out.ran;
            log << "[job " << i << "] " << j.name() << ": done\n";
        } else {
            state[i] = 3;
            ++out.failed;
            log << "[job " << i << "] " << j.name() << ": FAILED ("
                << (ok ? "failure recorded" : WIFSIGNALED(status) ? "signal " + std::to_string(WTERMSIG(status)) : "exit " + std::to_string(WEXITSTATUS(status)))
                << "; see " << (logs / ("job_" + std::to_string(i) + ".log")).string() << ")\n";
        }
    }
    out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return out;
}

} // namespace elemental
