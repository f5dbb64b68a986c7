// The grid as jobs (experiment/jobs.hpp, experiment/slurm.hpp), end to end through the real
// `elemental` command: a manifest run by the local runner gives the same tables and summaries as
// the sequential `elemental table`; with --candidate-jobs a run's replies and candidates are jobs
// and its summary equals the in-process run's; on a real one-node Slurm cluster (munged,
// slurmctld and slurmd started here on 127.0.0.1 by tests/slurm/local_cluster.sh), a 4-job array
// and its merge job give the local runner's tables, also after one task was cancelled mid-run
// (scancel) and the manifest submitted again, and that task then requeued mid-run (scontrol
// requeue, as a preemption does); and bad input (a manifest edited by hand or from another
// version, an index out of range, no sbatch) is one line naming the value, with a non-zero exit.
// Budgets are tiny (seconds per job): these tests check plumbing and equality, not learning.
#include <elemental/experiment/jobs.hpp>
#include <elemental/experiment/slurm.hpp>

#include <doctest/doctest.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <thread>
#include <unistd.h>

using namespace elemental;
namespace fs = std::filesystem;

#ifdef ELEMENTAL_CLI_PATH
namespace {

fs::path temp_dir(const std::string& name) {
    auto p = fs::temp_directory_path() / ("elemental_jobs_test_" + std::to_string(::getpid()) + "_" + name);
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
}

struct ran {
    int rc = 0;
    std::string out, err;
};

/// Runs `cmd` under sh, stdout and stderr to files in `dir` named after `log`.
ran sh(const std::string& cmd, const fs::path& dir, const std::string& log) {
    const fs::path o = dir / (log + ".out"), e = dir / (log + ".err");
    const int st = std::system((cmd + " > '" + o.string() + "' 2> '" + e.string() + "'").c_str());
    ran r;
    r.rc = WIFEXITED(st) ? WEXITSTATUS(st) : 128;
    r.out = fs::exists(o) ? read_file(o) : "";
    r.err = fs::exists(e) ? read_file(e) : "";
    return r;
}

const std::string cli = ELEMENTAL_CLI_PATH;
// The smallest budget: one iteration of one sample, one IRL step of one PPO epoch on 64 worlds.
const std::string smoke =
    R"('{"name": "smoke", "loop": {"iterations": 1, "samples": 1, "irl_iterations": 1, "policy_epochs": 1, "train_envs": 64, "eval_envs": 8}, "bc": {"epochs": 5}}')";
// The 4-job grid: as small, but ELEMENTAL runs 2 x 2 candidates (a few seconds: long enough to be
// caught running by scancel and scontrol requeue; the other rows do not read these two keys).
const std::string grid4 =
    R"( table --tasks cartpole --methods random,irl,elemental,gt --seeds 1 -j 1 --budget '{"name": "smoke4", "loop": {"iterations": 2, "samples": 2, "irl_iterations": 1, "policy_epochs": 1, "train_envs": 64, "eval_envs": 8}}')";

/// A table's text without its wall-time lines (the one thing that differs between two runs).
std::string without_wall_time(const std::string& text) {
    std::istringstream in(text);
    std::string line, out;
    while (std::getline(in, line))
        if (line.find("Wall time") == std::string::npos) out += line + "\n";
    return out;
}

/// The tables that hold results (cost.md and tables.html hold wall times in their cells).
void check_same_tables(const fs::path& a, const fs::path& b) {
    for (const char* f : {"table1.csv", "table1_eval.csv", "table2.csv", "table1.md", "table1_eval.md", "table2.md", "execution_rate.csv"}) {
        CAPTURE(f);
        REQUIRE(fs::exists(a / f));
        REQUIRE(fs::exists(b / f));
        CHECK(without_wall_time(read_file(a / f)) == without_wall_time(read_file(b / f)));
    }
}

/// summary.json without its wall time.
json summary_of(const fs::path& run) {
    json j = read_json_file(run / "summary.json");
    j.erase("wall_seconds");
    return j;
}

/// The first line of `text` that begins with "elemental: " (the command's error line), and how many there are.
std::pair<std::string, int> error_line(const std::string& text) {
    std::istringstream in(text);
    std::string line, first;
    int n = 0;
    while (std::getline(in, line))
        if (line.rfind("elemental: ", 0) == 0) {
            if (!n) first = line;
            ++n;
        }
    return {first, n};
}

/// A one-node Slurm cluster for the test's lifetime (stopped by PID however the test ends).
struct local_cluster {
    fs::path dir, script = fs::path(ELEMENTAL_SOURCE_DIR) / "tests/slurm/local_cluster.sh";
    std::string env;
    explicit local_cluster(fs::path d) : dir(std::move(d)) {
        const ran r = sh("bash '" + script.string() + "' start '" + dir.string() + "' 2", dir.parent_path(), "cluster_start");
        if (r.rc != 0) stop();  // whatever did start
        INFO("the Slurm daemons did not start (this test never skips): " << r.err);
        REQUIRE(r.rc == 0);
        env = "SLURM_CONF='" + (dir / "slurm.conf").string() + "' ";
    }
    ~local_cluster() { stop(); }
    void stop() const {
        if (std::system(("bash '" + script.string() + "' stop '" + dir.string() + "'").c_str()) != 0) MESSAGE("stopping the cluster failed");
    }
    [[nodiscard]] std::string squeue(const std::string& fmt) const {
        const ran r = sh(env + "squeue -h -o '" + fmt + "'", dir, "squeue");
        return r.out;
    }
    /// Waits until the queue is empty (at most `seconds`).
    void drain(int seconds) const {
        for (int i = 0; i < seconds * 5; ++i) {
            if (squeue("%i").empty()) return;
            std::this_thread::sleep_for(std::chrono::milliseconds(200));
        }
        FAIL("the Slurm queue did not drain in " << seconds << " s: " << squeue("%i %T %r"));
    }
};

} // namespace

TEST_CASE("jobs: the local runner over a manifest gives the sequential table's tables and summaries") {
    const fs::path root = temp_dir("local");
    const ran seq = sh(cli + grid4 + " --out '" + (root / "seq").string() + "'", root, "seq");
    CAPTURE(seq.err);
    REQUIRE(seq.rc == 0);

    const fs::path file = root / "par/jobs.json";
    const ran plan = sh(cli + grid4 + " --out '" + (root / "par").string() + "' --plan-jobs '" + file.string() + "'", root, "plan");
    CAPTURE(plan.err);
    REQUIRE(plan.rc == 0);
    CHECK(plan.err.find("4 jobs in 1 stage(s), 0 finished") != std::string::npos);
    const job_manifest m = job_manifest::load(file);
    REQUIRE(m.jobs.size() == 4);
    CHECK(m.jobs[0].config == read_json_file(root / "seq/cartpole/random/seed42/config.json"));  // the cell's own config

    const ran pending = sh(cli + " job '" + file.string() + "' --pending", root, "pending");
    CHECK(pending.out == "0\n1\n2\n3\n");
    const ran par = sh(cli + " job '" + file.string() + "' -j 2", root, "par");
    CAPTURE(par.err);
    REQUIRE(par.rc == 0);
    check_same_tables(root / "seq", root / "par");
    for (const char* row : {"random", "irl", "elemental", "gt"}) {
        CAPTURE(row);
        const fs::path cell = fs::path("cartpole") / row / "seed42";
        CHECK(summary_of(root / "par" / cell) == summary_of(root / "seq" / cell));
    }
    // Finished jobs are recognised: nothing is pending, a rerun runs nothing, planning again keeps the ids.
    CHECK(sh(cli + " job '" + file.string() + "' --pending", root, "pending2").out.empty());
    const ran again = sh(cli + " job '" + file.string() + "' --index 2", root, "again");
    CHECK(again.rc == 0);
    CHECK(again.err.find("done before, skipped") != std::string::npos);
    const ran replan = sh(cli + grid4 + " --out '" + (root / "par").string() + "' --plan-jobs '" + file.string() + "'", root, "replan");
    CHECK(replan.err.find("4 jobs in 1 stage(s), 4 finished") != std::string::npos);
    CHECK(job_manifest::load(file).hash() == m.hash());
    // `elemental table` on the same grid builds its tables from the finished jobs, running nothing.
    const ran table = sh(cli + grid4 + " --out '" + (root / "par").string() + "'", root, "table");
    CHECK(table.rc == 0);
    CHECK(table.err.find("0 cells run") != std::string::npos);
    check_same_tables(root / "seq", root / "par");
    fs::remove_all(root);
}

TEST_CASE("jobs: with --candidate-jobs a run's replies and candidates are jobs and its summary equals the in-process run's") {
    const fs::path root = temp_dir("candidates");
    const std::string budget =
        R"('{"name": "smoke2", "loop": {"iterations": 2, "samples": 2, "irl_iterations": 1, "policy_epochs": 2, "train_envs": 64, "eval_envs": 8}}')";
    const std::string grid = " table --tasks cartpole --methods elemental --seeds 1 -j 1 --budget " + budget;
    const ran seq = sh(cli + grid + " --out '" + (root / "seq").string() + "'", root, "seq");
    CAPTURE(seq.err);
    REQUIRE(seq.rc == 0);

    const fs::path file = root / "jobs/jobs.json";
    const ran plan = sh(cli + grid + " --out '" + (root / "jobs").string() + "' --plan-jobs '" + file.string() + "' --candidate-jobs", root, "plan");
    CAPTURE(plan.err);
    REQUIRE(plan.rc == 0);
    const job_manifest m = job_manifest::load(file);
    // replies 0 | candidates 0.0, 0.1 | replies 1 | candidates 1.0, 1.1 | the cell (summary)
    REQUIRE(m.jobs.size() == 7);
    CHECK(m.stages() == 5);
    CHECK(m.jobs[0].kind == "replies");
    CHECK(m.jobs[1].kind == "candidate");
    CHECK(m.jobs[2].kind == "candidate");
    CHECK(m.jobs[6].kind == "cell");
    // A job whose dependencies have not finished is refused, naming the job it waits for.
    const ran early = sh(cli + " job '" + file.string() + "' --index 1", root, "early");
    CHECK(early.rc != 0);
    CHECK(error_line(early.err).first.find("[elemental.jobs.not_ready] job 1") != std::string::npos);

    const ran run = sh(cli + " job '" + file.string() + "' -j 2", root, "run");
    CAPTURE(run.err);
    REQUIRE(run.rc == 0);
    const fs::path cell = "cartpole/elemental/seed42";
    CHECK(summary_of(root / "jobs" / cell) == summary_of(root / "seq" / cell));
    for (const char* f : {"iter_0/summary.json", "iter_1/summary.json", "iter_1/replies.json", "iter_1/sample_1/result.json"}) {
        CAPTURE(f);
        CHECK(read_file(root / "jobs" / cell / f) == read_file(root / "seq" / cell / f));
    }
    check_same_tables(root / "seq", root / "jobs");
    fs::remove_all(root);
}

TEST_CASE("jobs: bad input is one line naming the value and a non-zero exit") {
    const fs::path root = temp_dir("bad");
    const fs::path file = root / "jobs.json";
    const std::string plan_cmd = cli + " table --tasks cartpole --methods random --seeds 2 --budget " + smoke + " --out '" +
                                 (root / "grid").string() + "' --plan-jobs '" + file.string() + "'";
    REQUIRE(sh(plan_cmd, root, "plan").rc == 0);
    const std::string good = read_file(file);

    SUBCASE("an index out of range") {
        const ran r = sh(cli + " job '" + file.string() + "' --index 7", root, "index");
        CHECK(r.rc != 0);
        const auto [line, n] = error_line(r.err);
        CHECK(n == 1);
        CHECK(line == "elemental: [elemental.jobs.index] --index 7 is outside [0, 1] (the manifest has 2 jobs)");
    }
    SUBCASE("a manifest edited by hand") {
        std::string edited = good;
        const auto at = edited.find("\"seed\": 43");
        REQUIRE(at != std::string::npos);
        edited.replace(at, 10, "\"seed\": 44");
        write_file_atomic(file, edited);
        const ran r = sh(cli + " job '" + file.string() + "' --index 0", root, "hash");
        CHECK(r.rc != 0);
        const auto [line, n] = error_line(r.err);
        CHECK(n == 1);
        CHECK(line.find("[elemental.jobs.hash] " + file.string() + ": content hash ") != std::string::npos);
        CHECK(line.find("edited or damaged") != std::string::npos);
        CHECK_FALSE(fs::exists(root / "grid/cartpole"));  // nothing ran
    }
    SUBCASE("a manifest from another version") {
        std::string old = good;
        const auto at = old.find("\"elemental\": \"0.1.0\"");
        REQUIRE(at != std::string::npos);
        old.replace(at, 20, "\"elemental\": \"0.0.9\"");
        write_file_atomic(file, old);
        const ran r = sh(cli + " job '" + file.string() + "' --pending", root, "version");
        CHECK(r.rc != 0);
        const auto [line, n] = error_line(r.err);
        CHECK(n == 1);
        CHECK(line.find("[elemental.jobs.version] " + file.string() + " has format \"elemental.jobs/1\" from elemental 0.0.9") !=
              std::string::npos);
    }
    SUBCASE("--submit without sbatch") {
        const ran r = sh("PATH=/nonexistent-bin " + plan_cmd + " --slurm --submit", root, "nosbatch");
        CHECK(r.rc != 0);
        const auto [line, n] = error_line(r.err);
        CHECK(n == 1);
        CHECK(line.find("[elemental.slurm.no_sbatch] --submit: sbatch is not on PATH (/nonexistent-bin)") != std::string::npos);
        CHECK(fs::exists(root / "jobs.slurm/stage0.sbatch"));  // the scripts are written before
    }
    fs::remove_all(root);
}

TEST_CASE("jobs on Slurm: a 4-job array and its merge job give the local runner's tables also after a task is cancelled or requeued mid-run") {
    const fs::path root = temp_dir("slurm");
    local_cluster cluster(root / "cluster");

    const ran local = sh(cli + grid4 + " --out '" + (root / "local").string() + "' --plan-jobs '" + (root / "local/jobs.json").string() +
                             "' && " + cli + " job '" + (root / "local/jobs.json").string() + "' -j 2",
                         root, "local");
    CAPTURE(local.err);
    REQUIRE(local.rc == 0);

    const fs::path out = root / "slurm", file = out / "jobs.json";
    const std::string submit = cluster.env + cli + grid4 + " --out '" + out.string() + "' --plan-jobs '" + file.string() + "' --slurm --submit";
    const ran first = sh(submit, root, "submit1");
    CAPTURE(first.err);
    REQUIRE(first.rc == 0);
    CHECK(first.err.find("stage 0 (4 jobs, array 0-3)") != std::string::npos);
    const std::string script = read_file(out / "jobs.slurm/stage0.sbatch");
    CHECK(script.find("#SBATCH --array=0-3\n") != std::string::npos);
    CHECK(script.find("#SBATCH --cpus-per-task=1\n") != std::string::npos);
    CHECK(script.find("#SBATCH --requeue\n") != std::string::npos);

    // Cancel the ELEMENTAL cell's task once it is running and has started its work.
    const job_manifest m = job_manifest::load(file);
    std::size_t victim = 0;
    for (const auto& j : m.jobs)
        if (j.row == "elemental") victim = j.index;
    const auto array = first.err.substr(first.err.find("): job ") + 7);
    const std::string task = array.substr(0, array.find('\n')) + "_" + std::to_string(victim);
    bool cancelled = false;
    for (int i = 0; i < 600 && !cancelled; ++i) {
        if (cluster.squeue("%i %T").find(task + " RUNNING") != std::string::npos && fs::exists(out / m.jobs[victim].dir / "config.json")) {
            REQUIRE(sh(cluster.env + "scancel " + task, root, "scancel").rc == 0);
            cancelled = true;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    REQUIRE(cancelled);
    cluster.drain(180);
    CAPTURE(read_file(cluster.dir / "slurmctld.log"));
    CHECK_FALSE(job_finished(m, m.jobs[victim]));           // cancelled before its result was recorded
    CHECK_FALSE(fs::exists(out / "tables.md"));             // afterok: the merge job did not run
    for (const auto& j : m.jobs)
        if (j.index != victim) CHECK(job_finished(m, j));
    // Per-task logs.
    int logs = 0;
    for (const auto& e : fs::directory_iterator(out / "jobs.slurm/logs")) logs += e.path().filename().string().find('_') != std::string::npos;
    CHECK(logs >= 4);

    // Planning and submitting again submits only the cancelled job, then the merge. That job is
    // requeued by Slurm mid-run (as a preemption would): it starts again and resumes.
    const ran second = sh(submit, root, "submit2");
    CAPTURE(second.err);
    REQUIRE(second.rc == 0);
    CHECK(second.err.find("stage 0 (1 jobs, array " + std::to_string(victim) + ")") != std::string::npos);
    const auto array2 = second.err.substr(second.err.find("): job ") + 7);
    const std::string task2 = array2.substr(0, array2.find('\n')) + "_" + std::to_string(victim);
    const fs::path log2 = out / "jobs.slurm/logs" / (task2 + ".log");
    bool requeued = false;
    for (int i = 0; i < 600 && !requeued; ++i) {
        if (cluster.squeue("%i %T").find(task2 + " RUNNING") != std::string::npos && fs::exists(log2) &&
            read_file(log2).find(": resuming") != std::string::npos) {
            REQUIRE(sh(cluster.env + "scontrol requeue " + task2, root, "requeue").rc == 0);
            requeued = true;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    REQUIRE(requeued);
    cluster.drain(180);
    const std::string log = read_file(log2);
    CAPTURE(log);
    CHECK(log.find("DUE TO JOB REQUEUE") != std::string::npos);  // it was running when requeued
    CHECK(log.find("restart 1") != std::string::npos);
    REQUIRE(fs::exists(out / "tables.md"));
    check_same_tables(root / "local", out);
    for (const char* row : {"random", "irl", "elemental", "gt"}) {
        CAPTURE(row);
        const fs::path cell = fs::path("cartpole") / row / "seed42";
        CHECK(summary_of(out / cell) == summary_of(root / "local" / cell));
    }
    const json rec = read_json_file(out / m.jobs[victim].dir / m.jobs[victim].record());
    CHECK(rec["status"] == "done");
    CHECK(rec.contains("SLURM_ARRAY_JOB_ID"));
    CHECK(rec.value("SLURM_RESTART_COUNT", "") == "1");
    cluster.stop();  // before its directory (and the PID files in it) goes
    fs::remove_all(root);
}
#endif
